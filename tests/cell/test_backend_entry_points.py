"""Backends are found by entry point: the registry imports none, a third party's package
is found as pbd's own are, and a cell file naming no installed backend is refused."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from pbd.cli import app

from .rigs import EXAMPLES

ACME = '''
from pbd.cell.registry import Backend
from pbd.cell.sim.build import build_sim_cell

BUILT = []


def build(cell, objects, base_dir):
    """A backend of another package (here it drives pbd's simulator, renamed)."""
    BUILT.append(cell.settings["acme"]["arm"])
    built = build_sim_cell(cell, objects, base_dir)
    built.name = "acme:" + built.name
    return built


BACKEND = Backend(build=build)
'''


def _python(code: str, env: dict | None = None) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
        env={**os.environ, **(env or {})},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_registry_lists_the_backends_without_importing_one() -> None:
    out = _python(
        "import sys\n"
        "from pbd.cell.registry import installed_backends\n"
        "print(installed_backends())\n"
        "print(sorted(m for m in sys.modules if m.startswith(('pbd.cell.sim', "
        "'pbd.cell.franka', 'pbd.cell.ros2'))))\n"
    )
    assert out.splitlines() == ["('franka', 'ros2', 'sim')", "[]"]


def test_a_third_party_backend_is_found_by_its_entry_point(tmp_path: Path) -> None:
    site = tmp_path / "site"
    (site / "acme_cell").mkdir(parents=True)
    (site / "acme_cell" / "__init__.py").write_text(ACME, encoding="utf-8")
    info = site / "acme_cell-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: acme-cell\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pbd.backends]\nacme = acme_cell:BACKEND\n")
    cell = json.loads((EXAMPLES / "cells" / "sim_panda.json").read_text(encoding="utf-8"))
    cell.update(backend="acme", settings={"acme": {"arm": "ur5e-on-rtde"}})
    path = EXAMPLES / "cells" / f"acme_{os.getpid()}.json"  # beside it: its includes resolve
    path.write_text(json.dumps(cell), encoding="utf-8")
    try:
        out = _python(
            "from pathlib import Path\n"
            "import acme_cell\n"
            "from pbd.bt.engine import load_cell\n"
            "from pbd.cell.registry import installed_backends, open_cell\n"
            f"cell_file, objects, _ = load_cell(Path({str(path)!r}))\n"
            f"cell = open_cell(cell_file, objects, Path({str(path.parent)!r}))\n"
            "print(installed_backends(), cell.name, acme_cell.BUILT)\n"
            "cell.close()\n",
            env={"PYTHONPATH": str(site)},
        )
    finally:
        path.unlink()
    assert out.strip() == "('acme', 'franka', 'ros2', 'sim') acme:sim_panda ['ur5e-on-rtde']"


def test_a_cell_file_naming_no_installed_backend_is_refused_where_it_says_so(
    tmp_path: Path,
) -> None:
    cell = json.loads((EXAMPLES / "cells" / "sim_panda.json").read_text(encoding="utf-8"))
    cell["backend"] = "acme"
    cell["objects"] = []
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(cell, indent=2), encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 1
    assert "no backend 'acme' is installed (installed: franka, ros2, sim)" in result.output
    assert "/backend" in result.output
