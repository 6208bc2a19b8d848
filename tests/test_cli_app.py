"""The ``pbd`` command itself: ``--version`` and the help of flags."""

from __future__ import annotations

from importlib.metadata import version

from typer.testing import CliRunner

import pbd
from pbd.cli import app

runner = CliRunner()


def test_version_prints_the_installed_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout == f"pbd {pbd.__version__}\n"
    assert pbd.__version__ == version("pbd")


def test_no_flag_is_shown_as_taking_a_value() -> None:
    """Help shows ``--json`` alone, never ``--json <bool>`` (a value it would not take)."""
    for command in (["run"], ["compile"], ["perceive"], ["validate"], ["teach"], ["view"]):
        result = runner.invoke(app, [*command, "--help"])
        assert result.exit_code == 0, command
        assert "<bool>" not in result.stdout, command
