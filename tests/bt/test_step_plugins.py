"""A step type from another package, through the ``pbd.steps`` entry point group.

The test writes a small installed package into a temporary directory (its code
and a ``dist-info`` with ``entry_points.txt``, as pip leaves it) and puts that
directory on the import path: ``pbd validate``, ``pbd compile`` and ``pbd schema``
then know its ``Screw`` step. Nothing is downloaded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pbd.cli import app
from pbd.dsl.schema import render_schemas
from pbd.dsl.step_plugins import ENTRY_POINT_GROUP, StepPluginError, installed_steps

from .helpers import EXAMPLES

SCREW_PACKAGE = '''\
"""Acme's screwing primitive for pbd: turn the held part about the TCP's z axis."""

from typing import Literal

from pydantic import Field

from pbd import geometry
from pbd.bt.primitives.base import Phase, Primitive
from pbd.cell.interfaces import PoseGoal
from pbd.dsl.step_registry import StepKind
from pbd.dsl.steps import StepBase


class Screw(StepBase):
    """Turn the TCP about its own z axis (a held screw, a bayonet cap)."""

    type: Literal["Screw"]
    angle: float = Field(description="rad, positive counter-clockwise about TCP z")
    timeout: float = Field(10.0, gt=0)


class ScrewBehaviour(Primitive):
    kind = "Screw"

    def plan(self):
        tcp = self.ctx.cell.arm.tcp_pose()
        target = tcp @ geometry.transform(geometry.axis_angle((0, 0, 1), self.step.angle), None)
        return [self.motion("turning", lambda: PoseGoal(target, 0.001, 0.005, 0.2))]


SCREW = StepKind(
    Screw,
    behaviour=ScrewBehaviour,
    detail=lambda step: f"{step.angle:g} rad",
    example={"type": "Screw", "angle": 3.14},
)
'''


def _install(root: Path, package: str, code: str, entry_points: str) -> Path:
    """A package as pip installs it: its module and a dist-info naming its entry points."""
    (root / f"{package}.py").write_text(code, encoding="utf-8")
    info = root / f"{package}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {package}\nVersion: 1.0\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(entry_points, encoding="utf-8")
    return root


@pytest.fixture
def screw_installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "acme_screw", SCREW_PACKAGE, "[pbd.steps]\nscrew = acme_screw:SCREW\n")
    monkeypatch.syspath_prepend(str(site))
    return site


def _task(tmp_path: Path) -> Path:
    task = {
        "schema_version": 1,
        "name": "fasten",
        "steps": [
            {"type": "Move", "configuration": "home"},
            {"type": "Screw", "name": "fasten the cap", "angle": 3.14},
            {"type": "Screw", "angle": -1.5},
            {"type": "Sequence", "name": "loosen", "steps": [{"type": "Screw", "angle": -0.5}]},
        ],
    }
    path = tmp_path / "fasten.json"
    path.write_text(json.dumps(task, indent=2), encoding="utf-8")
    return path


def test_validate_and_compile_see_the_plugin_step(screw_installed: Path, tmp_path: Path) -> None:
    assert "Screw" in installed_steps().names
    task = _task(tmp_path)
    validated = CliRunner().invoke(app, ["validate", str(task)])
    assert validated.exit_code == 0, validated.output
    compiled = CliRunner().invoke(app, ["compile", str(task)])
    assert compiled.exit_code == 0, compiled.output
    lines = compiled.stdout.splitlines()
    assert "    <Screw> fasten the cap  @/steps/1" in lines
    assert "    <Screw> Screw -1.5 rad  @/steps/2" in lines
    assert "        <Screw> Screw -0.5 rad  @/steps/3/steps/0" in lines  # inside a composite


def test_the_plugin_step_is_checked_like_any_other(screw_installed: Path, tmp_path: Path) -> None:
    task = _task(tmp_path)
    data = json.loads(task.read_text())
    data["steps"][2] = {"type": "Screw", "angel": 1.0}
    data["steps"][3]["steps"].append({"type": "Scerw", "angle": 1.0})
    task.write_text(json.dumps(data, indent=2))
    result = CliRunner().invoke(app, ["validate", "--format", "json", str(task)])
    assert result.exit_code == 1
    found = {
        (d["code"], d["pointer"]) for d in json.loads(result.stdout)["files"][0]["diagnostics"]
    }
    assert found == {
        ("missing-field", "/steps/2/angle"),
        ("unknown-field", "/steps/2/angel"),
        ("step-type", "/steps/3/steps/1/type"),
    }
    assert "did you mean 'Screw'" in result.stdout


def test_the_task_schema_gains_the_plugin_step(screw_installed: Path) -> None:
    schema = json.loads(render_schemas()["task.schema.json"])
    shipped = json.loads((EXAMPLES.parent / "schemas" / "task.schema.json").read_text())
    assert set(schema["$defs"]) == {*shipped["$defs"], "Screw"}
    mapping = schema["$defs"]["Sequence"]["properties"]["steps"]["items"]["discriminator"]
    assert mapping["mapping"]["Screw"] == "#/$defs/Screw"


def test_without_the_plugin_the_shipped_schemas_are_unchanged() -> None:
    shipped = EXAMPLES.parent / "schemas" / "task.schema.json"
    assert render_schemas()["task.schema.json"] == shipped.read_text(encoding="utf-8")


def test_a_broken_entry_point_is_a_clear_error() -> None:
    broken = metadata.EntryPoint("broken", "acme_missing:SCREW", ENTRY_POINT_GROUP)
    with pytest.raises(StepPluginError, match=r"'broken' .* cannot be loaded: ModuleNotFoundError"):
        installed_steps([broken])
    not_a_kind = metadata.EntryPoint("odd", "os:sep", ENTRY_POINT_GROUP)
    with pytest.raises(StepPluginError, match="is a str, expected a StepKind"):
        installed_steps([not_a_kind])


def test_the_cli_exits_2_on_a_broken_plugin(tmp_path: Path) -> None:
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "acme_broken", "raise RuntimeError('no licence')\n",
             "[pbd.steps]\nbroken = acme_broken:SCREW\n")  # fmt: skip
    task = _task(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(site)}
    done = subprocess.run(
        [sys.executable, "-c", "from pbd.cli import main; main()", "validate", str(task)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert "entry point 'broken' (acme_broken:SCREW)" in done.stderr
    assert "RuntimeError: no licence" in done.stderr
