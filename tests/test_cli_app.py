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


def test_the_command_table_says_what_each_command_module_registers() -> None:
    from pbd.cli import COMMANDS, load_command

    for name, (_, short_help) in COMMANDS.items():
        command = load_command(name)
        assert command.name == name
        assert command.get_short_help_str(limit=1000).startswith(short_help), name


HEAVY = ("pinocchio", "cv2", "numba", "scipy", "viser", "pbd.perception", "pbd.control",
         "pbd.view", "pbd.bt", "pbd.cell")  # fmt: skip


def _modules_after(*argv: str) -> set[str]:
    """The modules a ``pbd`` command imported (run in a fresh interpreter)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        f"sys.argv = ['pbd', *{list(argv)!r}]\n"
        "from pbd.cli import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('\\n'.join(sorted(sys.modules)), file=sys.stderr)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return set(done.stderr.split())


def test_help_and_validating_a_task_import_no_robot_camera_or_viewer_stack(tmp_path) -> None:
    """``pbd --help`` and ``pbd validate TASK`` sit in save hooks: they load what they use."""
    from pathlib import Path

    task = Path(__file__).resolve().parents[1] / "examples" / "wafer_tray_stacking.json"
    for argv in (["--help"], ["validate", str(task)]):
        loaded = _modules_after(*argv)
        assert "pbd.dsl" in loaded or argv == ["--help"]
        heavy = sorted(m for m in loaded if m.split(".")[0] in HEAVY or m.startswith(HEAVY))
        assert not heavy, (argv, heavy[:10])


def test_the_front_door_exports_the_integrators_api_on_first_use() -> None:
    import subprocess
    import sys

    code = (
        "import sys, pbd\n"
        "assert 'pbd.bt.engine' not in sys.modules\n"
        "names = {n: getattr(pbd, n) for n in pbd.__all__[1:]}\n"
        "from pbd.bt.engine import Engine\n"
        "assert names['Engine'] is Engine and callable(names['validate_paths'])\n"
        "try:\n    pbd.Nothing\nexcept AttributeError as exc:\n    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stdout.strip() == "module 'pbd' has no attribute 'Nothing'"
