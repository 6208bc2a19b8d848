"""Located diagnostics: what every check in the language reports.

A diagnostic names the file, the JSON pointer and the line:column it maps to,
so a person can jump to it and a machine can aggregate it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Diagnostic:
    """One finding about one place in one file."""

    severity: Severity
    code: str
    message: str
    file: str
    pointer: str = ""
    line: int = 1
    column: int = 1

    def format_text(self) -> str:
        """``file:line:col: error[CODE]: message (at /json/pointer)``."""
        where = f" (at {self.pointer})" if self.pointer else " (at /)"
        return (
            f"{self.file}:{self.line}:{self.column}: "
            f"{self.severity}[{self.code}]: {self.message}{where}"
        )

    def as_json(self) -> dict:
        """The machine-readable form used by ``--format json``."""
        data = asdict(self)
        data.pop("file")
        return data


def has_errors(diagnostics: list[Diagnostic], *, strict: bool = False) -> bool:
    """Whether these diagnostics make a file invalid (warnings count when strict)."""
    return any(d.severity == "error" or strict for d in diagnostics)


def pointer_join(base: str, *parts: str | int) -> str:
    """Extend a JSON pointer, escaping ``~`` and ``/`` as RFC 6901 says."""
    out = base
    for part in parts:
        out += "/" + str(part).replace("~", "~0").replace("/", "~1")
    return out
