"""A guide in docs/ run as written: its files written, its commands run, its output found.

The guide is parsed, not copied: a ```json block after ``<!-- file: NAME -->`` is
written to NAME; each ``$ pbd ...`` line of a ```console block is run (in order) and
must exit 0, or the code an ``<!-- exit: N -->`` before the block gives; every other
line of the block must appear in that command's output (``...`` stands for any text
within the line; a line of ``...`` alone marks lines left out). So a guide and the code
cannot drift.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from typer.testing import CliRunner

from pbd.cli import app

BLOCK = re.compile(r"(?:<!-- (file|exit): (\S+) -->\n)?```(\w+)\n(.*?)```", re.S)


@dataclass
class Command:
    line: str
    exit_code: int
    shown: list[str] = field(default_factory=list)


def guide_actions(text: str) -> list[tuple[str, object]]:
    """("file", (name, text)) and ("run", Command) in the guide's order."""
    actions: list[tuple[str, object]] = []
    for marker, value, lang, body in BLOCK.findall(text):
        if marker == "file":
            assert lang == "json", f"a file block must be json, not {lang}"
            actions.append(("file", (value, body)))
        elif lang == "console":
            code = int(value) if marker == "exit" else 0
            for line in body.splitlines():
                if line.startswith("$ "):
                    actions.append(("run", Command(line[2:], code)))
                elif line.strip():
                    assert actions and actions[-1][0] == "run", f"output before a command: {line}"
                    actions[-1][1].shown.append(line)
    return actions


def appears(shown: str, output: str) -> bool:
    """Whether one shown line is in the output, ``...`` matching anything within a line."""
    pattern = ".*?".join(re.escape(part) for part in shown.split("..."))
    return re.search(pattern, output) is not None


def run_guide(guide: Path, workdir: Path) -> None:
    """Every file and command of ``guide``, in ``workdir`` (the current directory)."""
    runner = CliRunner()
    for kind, action in guide_actions(guide.read_text()):
        if kind == "file":
            name, body = action
            (workdir / name).write_text(body)
            continue
        result = runner.invoke(app, shlex.split(action.line)[1:])
        output = result.stdout + result.stderr
        assert result.exit_code == action.exit_code, (action.line, output)
        for line in action.shown:
            assert appears(line, output), f"{action.line}\nshown: {line}\nprinted:\n{output}"
