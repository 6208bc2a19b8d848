"""The certification report as one self-contained HTML page (inline SVG, no scripts).

Where a person would rather look than read: the placement error histogram (seen
and true), the cycle time histogram, success by perturbation magnitude, and the
failures by step with the commands that replay them. Nothing is loaded from
anywhere: the page opens from a file, a mail attachment or a CI artefact.
"""

from __future__ import annotations

import html
from collections.abc import Sequence

import numpy as np

from pbd.certify.report import truth_note
from pbd.dsl.certification import CertificationReport, Distribution

WIDTH, HEIGHT, PAD = 520, 200, 36
BINS = 20

_STYLE = """
body{font:14px/1.45 system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222}
h1{font-size:1.4em}h2{font-size:1.1em;margin-top:1.6em}
.big{font-size:2em;font-weight:600}.muted{color:#666}
table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}
code{background:#f4f4f4;padding:1px 4px;font-size:12px}.plots{display:flex;flex-wrap:wrap;gap:1.5em}
svg text{font:11px system-ui,sans-serif;fill:#333}
"""


def _axes(title: str, x_label: str, lo: float, hi: float, top: int) -> list[str]:
    plot_w, plot_h = WIDTH - 2 * PAD, HEIGHT - 2 * PAD
    parts = [
        f'<text x="{WIDTH / 2}" y="14" text-anchor="middle">{html.escape(title)}</text>',
        f'<line x1="{PAD}" y1="{PAD + plot_h}" x2="{PAD + plot_w}" y2="{PAD + plot_h}" '
        'stroke="#333"/>',
        f'<line x1="{PAD}" y1="{PAD}" x2="{PAD}" y2="{PAD + plot_h}" stroke="#333"/>',
        f'<text x="{PAD}" y="{HEIGHT - 8}">{lo:.3g}</text>',
        f'<text x="{PAD + plot_w}" y="{HEIGHT - 8}" text-anchor="end">{hi:.3g}</text>',
        f'<text x="{WIDTH / 2}" y="{HEIGHT - 8}" text-anchor="middle">'
        f"{html.escape(x_label)}</text>",
        f'<text x="{PAD - 4}" y="{PAD + 4}" text-anchor="end">{top}</text>',
        f'<text x="{PAD - 4}" y="{PAD + plot_h}" text-anchor="end">0</text>',
    ]
    return parts


def histogram_svg(
    series: Sequence[tuple[str, Sequence[float], str]], title: str, x_label: str
) -> str:
    """Overlaid histograms of (name, values, colour) on one shared set of bins."""
    values = [v for _, vs, _ in series for v in vs if np.isfinite(v)]
    if not values:
        return f"<p class=muted>{html.escape(title)}: no data</p>"
    lo, hi = min(values), max(values)
    hi = hi if hi > lo else lo + 1e-9
    edges = np.linspace(lo, hi, BINS + 1)
    counts = [np.histogram([v for v in vs if np.isfinite(v)], edges)[0] for _, vs, _ in series]
    top = max(int(c.max()) for c in counts) or 1
    plot_w, plot_h = WIDTH - 2 * PAD, HEIGHT - 2 * PAD
    bar = plot_w / BINS
    parts = _axes(title, x_label, lo, hi, top)
    for k, ((name, _, colour), c) in enumerate(zip(series, counts, strict=True)):
        for i, n in enumerate(c):
            h = plot_h * n / top
            parts.append(
                f'<rect x="{PAD + i * bar:.1f}" y="{PAD + plot_h - h:.1f}" width="{bar - 1:.1f}" '
                f'height="{h:.1f}" fill="{colour}" fill-opacity="0.55"/>'
            )
        parts.append(
            f'<rect x="{WIDTH - PAD - 110}" y="{22 + 14 * k}" width="10" height="10" '
            f'fill="{colour}"/><text x="{WIDTH - PAD - 96}" y="{31 + 14 * k}">'
            f"{html.escape(name)}</text>"
        )
    return _svg(parts)


def magnitude_svg(report: CertificationReport) -> str:
    """Success rate per perturbation-magnitude bin (bar height), trials written on each."""
    bins = report.by_magnitude
    if not bins:
        return "<p class=muted>success by magnitude: no data</p>"
    plot_w, plot_h = WIDTH - 2 * PAD, HEIGHT - 2 * PAD
    bar = plot_w / len(bins)
    parts = _axes(
        "success rate by perturbation magnitude", "magnitude (rms of standardised draws)",
        bins[0].low, bins[-1].high, 1,
    )  # fmt: skip
    for i, b in enumerate(bins):
        if b.trials == 0:
            continue
        rate = b.successes / b.trials
        h = plot_h * rate
        colour = "#2a7" if rate >= 0.95 else ("#e90" if rate >= 0.7 else "#c33")
        parts.append(
            f'<rect x="{PAD + i * bar + 2:.1f}" y="{PAD + plot_h - h:.1f}" width="{bar - 4:.1f}" '
            f'height="{h:.1f}" fill="{colour}"><title>{b.successes}/{b.trials}</title></rect>'
            f'<text x="{PAD + (i + 0.5) * bar:.1f}" y="{PAD + plot_h - h - 3:.1f}" '
            f'text-anchor="middle">{b.successes}/{b.trials}</text>'
        )
    return _svg(parts)


def _svg(parts: list[str]) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
        f'viewBox="0 0 {WIDTH} {HEIGHT}">' + "".join(parts) + "</svg>"
    )


def _dist_row(name: str, d: Distribution, scale: float, unit: str) -> str:
    if not d.count:
        return f"<tr><td>{name}</td><td colspan=4 class=muted>none</td></tr>"
    cells = "".join(f"<td>{v * scale:.3f} {unit}</td>" for v in (d.median, d.p95, d.worst))
    return f"<tr><td>{name}</td>{cells}<td>{d.count}</td></tr>"


def render_html(report: CertificationReport) -> str:
    """The whole page."""
    e = html.escape
    ran = [t for t in report.entries if t.outcome != "error"]
    if report.success_rate is None or report.confidence_95 is None:
        headline = "no trial ran"
    else:
        low, high = report.confidence_95
        headline = (
            f"{report.success_rate:.1%} <span class=muted>({report.successes}/{report.trials}; "
            f"95 % CI {low:.1%} – {high:.1%})</span>"
        )
    seen = [v * 1000 for t in ran for v in t.placement_error_m]
    true = [v * 1000 for t in ran for v in t.true_placement_error_m]
    cycles = [t.cycle_time_s for t in ran if t.outcome == "success"]
    failures = "".join(
        f"<tr><td>{g.count}</td><td><code>{e(g.pointer or '-')}</code><br>{e(g.step or '')}</td>"
        f"<td>{e(g.reason)}</td><td>{e(', '.join(map(str, g.seeds[:20])))}"
        f"{' …' if len(g.seeds) > 20 else ''}</td><td><code>{e(g.replay)}</code></td></tr>"
        for g in report.failures
    )
    x = report.execution
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>certification: {e(report.task)}</title><style>{_STYLE}</style></head><body>
<h1>Certification of <code>{e(report.task)}</code> on <code>{e(report.cell)}</code></h1>
<p>perturbation <b>{e(report.spec.name)}</b> — {e(report.spec.description)}</p>
<p class=big>{headline}</p>
{f"<p>{report.errors} trial(s) could not run and are not counted.</p>" if report.errors else ""}
<h2>Distributions</h2>
<table><tr><th></th><th>median</th><th>p95</th><th>worst</th><th>n</th></tr>
{_dist_row("placement error, seen", report.placement_error_m, 1000, "mm")}
{_dist_row("placement error, sim truth", report.true_placement_error_m, 1000, "mm")}
{_dist_row("cycle time (successes)", report.cycle_time_s, 1, "s")}</table>
{f"<p>{e(truth_note(report))}.</p>" if report.successes_truth_beyond_tolerance else ""}
<div class=plots>
{histogram_svg([("seen", seen, "#36c"), ("sim truth", true, "#c63")], "placement error", "mm")}
{histogram_svg([("successes", cycles, "#2a7")], "cycle time", "s (simulated)")}
{magnitude_svg(report)}
</div>
<h2>Failures by step and reason</h2>
{
        f"<table><tr><th>n</th><th>step</th><th>reason</th><th>seeds</th><th>replay</th></tr>{failures}</table>"
        if failures
        else "<p>none</p>"
    }
<h2>Execution</h2>
<p>{e(x.backend)}, {x.workers} worker(s): {x.wall_time_s:.1f} s wall,
{x.trials_per_minute:.1f} trials/min{
        f", {x.worker_retries} trial(s) re-run after a worker died" if x.worker_retries else ""
    }.</p>
</body></html>
"""
