"""The certification report from trial entries: rate, interval, distributions, groups.

The success rate's interval is Wilson's score interval: unlike the normal
approximation it stays inside [0, 1] and is honest at the small trial counts and
near-100 % rates a certification has (20 of 20 successes is not "100 % ± 0").
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Sequence

import numpy as np

from pbd.dsl.certification import (
    CertificationReport,
    Distribution,
    Execution,
    FailureGroup,
    MagnitudeBin,
    TrialEntry,
)
from pbd.dsl.perturbation import PRESETS, PerturbationFile

Z_95 = 1.959963984540054
"""The standard normal quantile of a two-sided 95 % interval."""
MAGNITUDE_BINS = 5


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``trials`` > 0)."""
    if trials <= 0:
        raise ValueError("the Wilson interval needs at least one trial")
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def distribution(values: Sequence[float]) -> Distribution:
    """Median, 95th percentile and worst of a sample (NaNs, from unseen objects, excluded)."""
    data = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if data.size == 0:
        return Distribution(count=0)
    return Distribution(
        count=int(data.size),
        median=float(np.median(data)),
        p95=float(np.percentile(data, 95)),
        worst=float(data.max()),
    )


def replay_command(task: str, cell: str, spec_ref: str, seed: int) -> str:
    """The ``pbd run`` command that replays trial ``seed``."""
    return shlex.join(
        ["pbd", "run", task, "--cell", cell, "--seed", str(seed), "--perturb", spec_ref, "--yes"]
    )


def failure_groups(
    entries: Sequence[TrialEntry], task: str, cell: str, spec_ref: str
) -> list[FailureGroup]:
    """Failed trials grouped by (step pointer, reason), largest group first."""
    groups: dict[tuple[str | None, str], list[TrialEntry]] = {}
    for e in entries:
        if e.outcome == "failure":
            groups.setdefault((e.pointer, e.reason), []).append(e)
    ordered = sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0][0] or "", kv[0][1]))
    return [
        FailureGroup(
            pointer=pointer,
            step=members[0].step,
            reason=reason,
            count=len(members),
            seeds=[m.seed for m in members],
            replay=replay_command(task, cell, spec_ref, members[0].seed),
        )
        for (pointer, reason), members in ordered
    ]


def magnitude_bins(entries: Sequence[TrialEntry], bins: int = MAGNITUDE_BINS) -> list[MagnitudeBin]:
    """Trials and successes by perturbation magnitude, in equal-width bins."""
    ran = [e for e in entries if e.outcome != "error"]
    if not ran:
        return []
    top = max(e.magnitude for e in ran)
    if top <= 0.0:
        return [MagnitudeBin(low=0.0, high=0.0, trials=len(ran),
                             successes=sum(e.outcome == "success" for e in ran))]  # fmt: skip
    width = top / bins
    out = []
    for i in range(bins):
        low, high = i * width, (i + 1) * width
        inside = [e for e in ran if min(int(e.magnitude / width), bins - 1) == i]
        successes = sum(e.outcome == "success" for e in inside)
        out.append(MagnitudeBin(low=low, high=high, trials=len(inside), successes=successes))
    return out


def spec_reference(spec: PerturbationFile, given: str) -> str:
    """How a command names the spec: the preset's name, or the file as given."""
    return spec.name if PRESETS.get(spec.name) == spec else given


def build_report(
    task: str,
    cell: str,
    spec: PerturbationFile,
    spec_ref: str,
    entries: Sequence[TrialEntry],
    execution: Execution,
) -> CertificationReport:
    """The report of finished trials (``task``, ``cell``: the paths as the user gave them)."""
    ordered = sorted(entries, key=lambda e: e.seed)
    ran = [e for e in ordered if e.outcome != "error"]
    successes = sum(e.outcome == "success" for e in ran)
    return CertificationReport(
        task=task,
        cell=cell,
        spec=spec,
        trials=len(ran),
        successes=successes,
        errors=len(ordered) - len(ran),
        success_rate=successes / len(ran) if ran else None,
        confidence_95=list(wilson_interval(successes, len(ran))) if ran else None,
        placement_error_m=distribution([v for e in ran for v in e.placement_error_m]),
        true_placement_error_m=distribution([v for e in ran for v in e.true_placement_error_m]),
        successes_truth_beyond_tolerance=sum(
            e.outcome == "success" and e.truth_beyond_tolerance > 0 for e in ran
        ),
        cycle_time_s=distribution([e.cycle_time_s for e in ran if e.outcome == "success"]),
        failures=failure_groups(ordered, task, cell, spec_ref),
        by_magnitude=magnitude_bins(ordered),
        entries=ordered,
        execution=execution,
    )


def truth_note(report: CertificationReport) -> str:
    """Why a success can have a sim-truth error over the tolerance, and how many did."""
    n = report.successes_truth_beyond_tolerance
    return (
        f"{n} of {report.successes} successes ({n / max(report.successes, 1):.0%}) placed a "
        "part the camera saw within its tolerance and the sim's truth puts beyond it: a "
        "placement is judged on what the camera sees after the release, as on the real "
        "cell, where there is no truth; the gap is the camera's error"
    )


def summary(report: CertificationReport) -> str:
    """The report for a person (the end of ``pbd certify``'s output)."""
    lines = [f"certified {report.task} on {report.cell} against {report.spec.name}"]
    if report.success_rate is None or report.confidence_95 is None:
        lines.append(f"  no trial ran ({report.errors} could not run)")
    else:
        low, high = report.confidence_95
        lines.append(
            f"  success {report.successes}/{report.trials} = {report.success_rate:.1%} "
            f"(95 % CI {low:.1%} - {high:.1%})"
        )
    for label, d, scale, unit in (
        ("placement error (seen)", report.placement_error_m, 1000, "mm"),
        ("placement error (sim truth)", report.true_placement_error_m, 1000, "mm"),
        ("cycle time (successes)", report.cycle_time_s, 1, "s"),
    ):
        if d.count:
            lines.append(
                f"  {label}: median {d.median * scale:.2f}, p95 {d.p95 * scale:.2f}, "
                f"worst {d.worst * scale:.2f} {unit} (n={d.count})"
            )
    if report.successes_truth_beyond_tolerance:
        lines.append(f"  {truth_note(report)}")
    if report.errors:
        lines.append(f"  {report.errors} trial(s) could not run (not counted)")
    for g in report.failures:
        where = f"{g.pointer} ({g.step})" if g.pointer else "(no step)"
        seeds = ", ".join(map(str, g.seeds[:8])) + (" ..." if len(g.seeds) > 8 else "")
        lines.append(f"  {g.count} x {where}: {g.reason}  [seeds {seeds}]")
        lines.append(f"      replay: {g.replay}")
    x = report.execution
    lines.append(
        f"  {x.backend}, {x.workers} worker(s): {x.wall_time_s:.1f} s wall, "
        f"{x.trials_per_minute:.1f} trials/min"
    )
    return "\n".join(lines)
