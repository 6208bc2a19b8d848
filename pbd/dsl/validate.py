"""The validation entry points used by the CLI and by embedding applications."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from pbd.dsl.diagnostics import Diagnostic, has_errors
from pbd.dsl.step_registry import StepRegistry
from pbd.dsl.workspace import ResolvedTask, Workspace

ExtraCheck = Callable[[Workspace], None]
"""A check that needs more than the files (e.g. reachability on a cell)."""


@dataclass
class FileReport:
    """The outcome for one file."""

    file: str
    valid: bool
    diagnostics: list[Diagnostic]

    def as_json(self) -> dict:
        return {
            "file": self.file,
            "valid": self.valid,
            "diagnostics": [d.as_json() for d in self.diagnostics],
        }


class InvalidFiles(Exception):
    """Raised by :func:`load_task` when a task (or a file it uses) is invalid."""

    def __init__(self, reports: list[FileReport]) -> None:
        self.reports = reports
        lines = [d.format_text() for r in reports for d in r.diagnostics if d.severity == "error"]
        super().__init__("\n".join(lines) or "invalid input")


def validate_paths(
    paths: Iterable[Path],
    *,
    strict: bool = False,
    workspace: Workspace | None = None,
    extra_checks: Iterable[ExtraCheck] = (),
) -> list[FileReport]:
    """Validate files and everything they include; one report per file touched."""
    ws = workspace or Workspace()
    given = [ws.load(p, str(p)) for p in paths]
    for lf in given:
        ws.check(lf)
    for extra in extra_checks:
        extra(ws)
    ordered = list(dict.fromkeys([*given, *ws.files.values()]))
    reports = []
    for lf in ordered:
        diags = sorted(lf.diagnostics, key=lambda d: (d.line, d.column, d.code))
        reports.append(FileReport(lf.display, not has_errors(diags, strict=strict), diags))
    return reports


def load_task(
    path: Path, *, strict: bool = False, steps: StepRegistry | None = None
) -> tuple[ResolvedTask, list[FileReport]]:
    """Load a task for running; raise :class:`InvalidFiles` if anything is invalid.

    ``steps``: the step types the task may use (default: the built-in and installed ones).
    """
    ws = Workspace(steps=steps)
    reports = validate_paths([path], strict=strict, workspace=ws)
    if not all(r.valid for r in reports):
        raise InvalidFiles(reports)
    lf = ws.load(path)
    resolved = ws.resolve_task(lf)
    if resolved is None:  # a valid file that is not a task
        raise InvalidFiles(
            [
                FileReport(
                    lf.display,
                    False,
                    [lf.diag("error", "kind", f"expected a task file, found a {lf.kind} file")],
                )
            ]
        )
    return resolved, reports
