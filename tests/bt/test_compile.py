"""``pbd compile``: the tree a task compiles to, as stable text and as Graphviz dot."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pbd.bt.compiler import Compiler
from pbd.bt.render import render_tree
from pbd.cli import app
from pbd.dsl.validate import load_task

from .helpers import EXAMPLES, STACKING, TENDING

STACKING_TREE = """\
[sequence] wafer_tray_stacking
    <Move> start at home  @/steps/0
    <Move> rise to the survey pose  @/steps/1
    <Perceive> survey the table  @/steps/2
    [for-each] stack every tray  @/steps/3
        [sequence] stack every tray body  @/steps/3
            [retry] Retry x2  @/steps/3/steps/0
                [sequence] Retry x2 body  @/steps/3/steps/0
                    <Grasp> Grasp $tray  @/steps/3/steps/0/steps/0
                    <Place> Place $tray on stack_plate  @/steps/3/steps/0/steps/1
    [sequence] return home  @/steps/4
        <Move> Move clear_above  @tasks/go_home.json#/steps/0
        <Move> Move home  @tasks/go_home.json#/steps/1
"""


def _compile(*args: str):
    result = CliRunner().invoke(app, ["compile", *args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


def test_compile_text_is_the_golden_tree() -> None:
    result = _compile(str(EXAMPLES / STACKING))
    assert result.exit_code == 0, result.output
    assert result.stdout == STACKING_TREE


def test_ascii_flag_prints_the_same_tree() -> None:
    assert _compile(str(EXAMPLES / STACKING), "--ascii").stdout == STACKING_TREE


def test_compile_is_repeatable() -> None:
    """Two compilations of one task render the same text (no ids, no ordering by hash)."""
    resolved, _ = load_task(EXAMPLES / TENDING)
    first = render_tree(Compiler(None).compile(resolved))
    again = render_tree(Compiler(None).compile(load_task(EXAMPLES / TENDING)[0]))
    assert first == again
    assert "    [fallback] grasp the tray  @/steps/3" in first.splitlines()


def test_dot_file_is_written(tmp_path: Path) -> None:
    dot = tmp_path / "out" / "stacking.dot"
    result = _compile(str(EXAMPLES / STACKING), "--dot", str(dot))
    assert result.exit_code == 0, result.output
    assert result.stdout == ""  # --dot alone writes the file and prints nothing
    text = dot.read_text()
    assert text.lstrip().startswith(("digraph", "strict digraph"))
    for label in ("start at home", "survey the table", "Grasp $tray", "Move clear_above"):
        assert label in text
    assert text.count("->") == len(STACKING_TREE.splitlines()) - 1  # one edge per child


@pytest.mark.skipif(shutil.which("dot") is None, reason="needs Graphviz (.ci/run installs it)")
def test_svg_is_rendered_by_graphviz(tmp_path: Path) -> None:
    svg = tmp_path / "stacking.svg"
    result = _compile(str(EXAMPLES / STACKING), "--svg", str(svg))
    assert result.exit_code == 0, result.output
    text = svg.read_text()
    assert "<svg" in text and "survey the table" in text and "Move clear_above" in text


def test_svg_without_graphviz_is_a_usage_error_and_writes_nothing(
    tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no dot here
    svg = tmp_path / "stacking.svg"
    result = _compile(str(EXAMPLES / STACKING), "--svg", str(svg))
    assert result.exit_code == 2
    assert "--svg needs Graphviz's 'dot' program" in result.output
    assert not svg.exists()


def test_compile_of_a_missing_file_is_a_usage_error(tmp_path: Path) -> None:
    result = _compile(str(tmp_path / "nope.json"))
    assert result.exit_code == 2
    assert "no such file" in result.output
