"""``pbd validate`` and ``pbd schema``: exit codes, the text line format, the JSON report.

Most cases run the typer app in-process (CliRunner); a few run the installed
console script, to prove that no traceback reaches a user for bad input.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from examples_copy import copy_examples_to
from typer.testing import CliRunner

from pbd.cli import app
from pbd.dsl.schema import render_schemas

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LINE = re.compile(
    r"^(?P<file>.+?):(?P<line>\d+):(?P<column>\d+): (?P<severity>error|warning)"
    r"\[(?P<code>[a-z0-9-]+)\]: (?P<message>.+) \(at (?P<pointer>/[^)]*)\)$"
)
UNIT_W = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.1}


@pytest.fixture
def examples(tmp_path: Path) -> Path:
    root = tmp_path / "examples"
    copy_examples_to(root)
    return root


def _edit(path: Path, change) -> Path:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data, indent=2))
    return path


def _run(*args: str | Path):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


def _lines(stdout: str) -> list[re.Match]:
    matches = [LINE.match(line) for line in stdout.splitlines()]
    assert all(matches), stdout
    return matches  # type: ignore[return-value]


# -- the Done-when damages ------------------------------------------------------------------


def _deleted_field(root: Path) -> Path:
    return _edit(root / "wafer_tray_stacking.json", lambda d: d.pop("name"))


def _non_unit_quaternion(root: Path) -> Path:
    move = {
        "type": "Move",
        "pose": {
            "frame": "base",
            "position": {"x": 0.4, "y": 0.0, "z": 0.3},
            "orientation": UNIT_W,
        },
    }
    return _edit(root / "wafer_tray_stacking.json", lambda d: d["steps"].append(move))


def _dangling_object(root: Path) -> Path:
    grasp = {"type": "Grasp", "object": "nothing"}
    return _edit(root / "wafer_tray_stacking.json", lambda d: d["steps"].append(grasp))


def _truncated(root: Path) -> Path:
    path = root / "wafer_tray_stacking.json"
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    return path


def _pre_grasp_off_axis(root: Path) -> Path:
    def change(d):
        d["objects"][0]["grasp"]["pre_grasp"]["position"]["x"] = 0.01

    _edit(root / "objects" / "trays.json", change)
    return root / "wafer_tray_stacking.json"


DAMAGES = {
    "deleted-field": (_deleted_field, "missing-field", "wafer_tray_stacking.json"),
    "non-unit-quaternion": (_non_unit_quaternion, "quaternion", "wafer_tray_stacking.json"),
    "dangling-object": (_dangling_object, "unknown-object", "wafer_tray_stacking.json"),
    "truncated": (_truncated, "json-syntax", "wafer_tray_stacking.json"),
    "pre-grasp-off-axis": (_pre_grasp_off_axis, "pre-grasp-axis", "trays.json"),
}


@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_task_exits_1_with_a_located_message(examples, damage):
    make, code, where = DAMAGES[damage]
    result = _run("validate", make(examples))
    assert result.exit_code == 1
    errors = [m for m in _lines(result.stdout) if m["severity"] == "error"]
    assert [m["code"] for m in errors] == [code]
    assert Path(errors[0]["file"]).name == where
    assert int(errors[0]["line"]) >= 1 and int(errors[0]["column"]) >= 1
    assert "1 invalid" in result.stderr


def _console_script() -> Path:
    script = Path(sys.executable).with_name("pbd")
    assert script.exists(), "the package must be installed (pip install -e .)"
    return script


def _subprocess(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(_console_script()), *map(str, args)], capture_output=True, text=True, timeout=60
    )


def test_console_script_on_every_damage_at_once(tmp_path):
    damaged = []
    for name, (make, _, _) in sorted(DAMAGES.items()):
        root = tmp_path / name / "examples"
        copy_examples_to(root)
        damaged.append(make(root))
    proc = _subprocess("validate", *damaged)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    found = {m["code"] for m in _lines(proc.stdout)}
    assert found == {code for _, code, _ in DAMAGES.values()}
    assert f"{len(DAMAGES)} invalid" in proc.stderr


def test_console_script_exit_codes_for_valid_and_missing(tmp_path):
    ok = _subprocess("validate", EXAMPLES / "wafer_tray_stacking.json")
    assert (ok.returncode, ok.stdout) == (0, "")
    missing = _subprocess("validate", tmp_path / "nope.json")
    assert missing.returncode == 2
    assert missing.stderr.strip() == f"error: {tmp_path / 'nope.json'}: no such file"
    assert "Traceback" not in missing.stderr


# -- exit codes and formats -------------------------------------------------------------------


def test_valid_files_exit_0_and_print_no_diagnostics():
    files = sorted(EXAMPLES.rglob("*.json"))
    result = _run("validate", *files)
    assert result.exit_code == 0
    assert result.stdout == ""
    assert re.fullmatch(
        r"\d+ files? checked( \(and \d+ included: .*\))?: all valid; "
        r"0 error\(s\), 0 warning\(s\)\n",
        result.stderr,
    )


def test_exact_text_line(examples):
    path = _dangling_object(examples)
    steps = json.loads(path.read_text())["steps"]
    text = path.read_text()
    at = text.rindex('"object": "nothing"')
    line, column = text.count("\n", 0, at) + 1, at - text.rfind("\n", 0, at)
    library = json.loads((examples / "objects" / "trays.json").read_text())
    known = ", ".join(sorted(o["name"] for o in library["objects"]))
    result = _run("validate", path)
    assert result.stdout.splitlines() == [
        f"{path}:{line}:{column}: error[unknown-object]: object 'nothing' is not defined "
        f"(known types: {known}) (at /steps/{len(steps) - 1}/object)"
    ]


def test_a_syntax_error_points_at_the_root(examples):
    path = _truncated(examples)
    (m,) = _lines(_run("validate", path).stdout)
    assert m["pointer"] == "/" and m["code"] == "json-syntax"


def test_json_report_shape(examples):
    bad = _dangling_object(examples)
    result = _run("validate", "--format", "json", bad)
    assert result.exit_code == 1
    report = json.loads(result.stdout)
    assert list(report) == ["files"]
    files = {Path(f["file"]).name: f for f in report["files"]}
    assert set(files) == {"wafer_tray_stacking.json", "trays.json", "go_home.json"}
    for f in report["files"]:
        assert set(f) == {"file", "valid", "diagnostics"}
        for d in f["diagnostics"]:
            assert set(d) == {"severity", "code", "message", "pointer", "line", "column"}
    task = files["wafer_tray_stacking.json"]
    assert task["valid"] is False
    (d,) = task["diagnostics"]
    assert (d["severity"], d["code"]) == ("error", "unknown-object")
    assert d["pointer"].endswith("/object")
    assert isinstance(d["line"], int) and isinstance(d["column"], int)
    assert files["trays.json"] == {
        "file": files["trays.json"]["file"],
        "valid": True,
        "diagnostics": [],
    }


def test_json_report_of_valid_files():
    result = _run("validate", "--format", "json", EXAMPLES / "sort_parts.json")
    assert result.exit_code == 0
    report = json.loads(result.stdout)
    assert all(f["valid"] and f["diagnostics"] == [] for f in report["files"])


def _warning_only(root: Path) -> Path:
    alone = {"type": "Fallback", "alternatives": [{"type": "Wait", "duration": 1.0}]}
    return _edit(root / "wafer_tray_stacking.json", lambda d: d["steps"].append(alone))


def test_warnings_pass_unless_strict(examples):
    path = _warning_only(examples)
    loose = _run("validate", path)
    assert loose.exit_code == 0
    assert [m["severity"] for m in _lines(loose.stdout)] == ["warning"]
    assert "all valid; 0 error(s), 1 warning(s)" in loose.stderr
    strict = _run("validate", "--strict", path)
    assert strict.exit_code == 1
    assert "1 invalid" in strict.stderr
    report = json.loads(_run("validate", "--strict", "--format", "json", path).stdout)
    assert report["files"][0]["valid"] is False


def test_a_missing_file_is_a_usage_error_even_beside_valid_ones(tmp_path):
    result = _run("validate", EXAMPLES / "sort_parts.json", tmp_path / "nope.json")
    assert result.exit_code == 2
    assert result.stderr == f"error: {tmp_path / 'nope.json'}: no such file\n"
    assert result.stdout == ""


def test_a_directory_is_not_a_file(tmp_path):
    assert _run("validate", tmp_path).exit_code == 2


@pytest.mark.parametrize(
    "args", [["validate"], ["validate", "--format", "xml", "x.json"], ["validate", "--nope", "x"]]
)
def test_usage_errors_exit_2(args):
    assert _run(*args).exit_code == 2


# -- pbd schema -------------------------------------------------------------------------------


def test_schema_writes_the_rendered_schemas(tmp_path):
    out = tmp_path / "schemas"
    result = _run("schema", "--out", out)
    assert result.exit_code == 0
    rendered = render_schemas()
    assert sorted(p.name for p in out.iterdir()) == sorted(rendered)
    for name, text in rendered.items():
        assert (out / name).read_text() == text
    wrote = [line.split(": ", 1)[1] for line in result.stderr.splitlines()]
    assert sorted(Path(p).name for p in wrote) == sorted(rendered)


def test_schema_into_an_unwritable_place_is_a_usage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = _run("schema", "--out", blocker / "sub")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: cannot write schemas into")
    assert len(result.stderr.strip().splitlines()) == 1


# -- --cell -----------------------------------------------------------------------------------


def test_cell_option_checks_the_cell_file_too():
    cell = EXAMPLES / "cells" / "sim_panda.json"
    task = EXAMPLES / "wafer_tray_stacking.json"
    result = _run("validate", "--format", "json", task, "--cell", cell)
    assert result.exit_code == 0, result.stdout
    files = {Path(f["file"]).resolve(): f["valid"] for f in json.loads(result.stdout)["files"]}
    assert files[cell.resolve()] is True
    assert files[task.resolve()] is True


def test_a_missing_cell_file_is_a_usage_error(tmp_path):
    result = _run("validate", EXAMPLES / "wafer_tray_stacking.json", "--cell", tmp_path / "c.json")
    assert result.exit_code == 2
    assert result.stderr == f"error: {tmp_path / 'c.json'}: no such file\n"


def test_cell_check_of_a_task_with_a_broken_library_does_not_crash(examples):
    """Regression: reachability ran on a task whose library failed, and raised."""
    _edit(examples / "objects" / "trays.json", lambda d: d["objects"][0].pop("dimensions"))
    cell = examples / "cells" / "sim_panda.json"
    result = _run("validate", examples / "wafer_tray_stacking.json", "--cell", cell)
    assert result.exit_code == 1
    codes = {m["code"] for m in _lines(result.stdout)}
    assert codes == {"include-invalid", "missing-field"}


def test_cell_option_with_an_unknown_robot_is_a_located_error_not_a_traceback(examples):
    """Regression: reachability loaded the robot 'pandaa' and raised ValueError."""
    cell = _edit(examples / "cells" / "sim_panda.json", lambda d: d["robot"].update(model="pandaa"))
    proc = _subprocess("validate", examples / "wafer_tray_stacking.json", "--cell", cell)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    errors = [m for m in _lines(proc.stdout) if m["severity"] == "error"]
    assert [(m["code"], m["pointer"], Path(m["file"])) for m in errors] == [
        ("robot-model", "/robot/model", cell)
    ]


def test_a_cell_file_alone_gets_the_robot_checks(examples):
    home = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571]
    cell = _edit(
        examples / "cells" / "sim_panda.json",
        lambda d: d.update(configurations={"home": {"joints": home}}),
    )
    result = _run("validate", "--format", "json", cell)
    assert result.exit_code == 1
    reports = {Path(f["file"]): f for f in json.loads(result.stdout)["files"]}
    assert [d["code"] for d in reports[cell]["diagnostics"]] == ["joint-count"]
    assert reports[cell]["diagnostics"][0]["message"].endswith(
        "expected 7 joint positions for panda, found 6"
    )


# -- folders, includes, flags -------------------------------------------------------------


def test_a_folder_stands_for_its_json_files(examples: Path) -> None:
    result = _run("validate", examples / "cells")
    assert result.exit_code == 0, result.output
    cells = sorted(p.name for p in (examples / "cells").glob("*.json"))
    assert result.stderr.startswith(f"{len(cells)} files checked (and ")
    broken = _edit(
        examples / "cells" / "sim_panda.json",
        lambda d: d["robot"]["base"].update(orientation=UNIT_W),
    )
    bad = _run("validate", examples / "cells")
    assert bad.exit_code == 1 and str(broken) in bad.stdout
    empty = examples / "empty"
    empty.mkdir()
    nothing = _run("validate", empty)
    assert nothing.exit_code == 2
    assert nothing.stderr == f"error: {empty}: a folder with no .json files\n"


def test_the_summary_names_the_included_files(examples: Path) -> None:
    result = _run("validate", examples / "wafer_tray_stacking.json")
    assert result.exit_code == 0
    assert result.stderr == (
        f"1 file checked (and 2 included: {examples / 'objects' / 'trays.json'}, "
        f"{examples / 'tasks' / 'go_home.json'}): all valid; 0 error(s), 0 warning(s)\n"
    )
    alone = _run("validate", examples / "objects" / "trays.json")
    assert alone.stderr == "1 file checked: all valid; 0 error(s), 0 warning(s)\n"


def test_strict_is_shown_as_a_flag_and_takes_no_value(examples: Path) -> None:
    help_text = _run("validate", "--help").stdout
    strict = next(line for line in help_text.splitlines() if "--strict" in line)
    assert "<bool>" not in strict and strict.split() == ["--strict", "warnings", "fail", "too"]
    cell = next(line for line in help_text.splitlines() if line.strip().startswith("--cell"))
    assert "<path>" in cell
    given = _run("validate", "--strict", examples / "wafer_tray_stacking.json")
    assert given.exit_code == 0, given.output


def test_a_type_the_task_and_the_cell_define_differently_is_a_warning(examples):
    """The task's own copy of the tray library, edited: a run uses the task's; validate
    with --cell says so at the task's definition, naming the cell's file."""
    mine = examples / "objects" / "my_trays.json"
    shutil.copy(examples / "objects" / "trays.json", mine)
    _edit(mine, lambda d: d["objects"][0]["grasp"]["gripper"].update(force=7.0))
    task = _edit(
        examples / "wafer_tray_stacking.json",
        lambda d: d.update(objects=[{"include": "objects/my_trays.json"}]),
    )
    result = _run("validate", task, "--cell", examples / "cells" / "sim_panda.json")
    assert result.exit_code == 0, result.stdout
    [warning] = [m for m in _lines(result.stdout) if m["code"] == "type-defined-twice"]
    assert warning["file"].endswith("my_trays.json") and warning["pointer"] == "/objects/0"
    assert "cell's" in warning["message"] and "objects/trays.json" in warning["message"]
    same = _run("validate", EXAMPLES / "wafer_tray_stacking.json", "--cell",
                EXAMPLES / "cells" / "sim_panda.json")  # fmt: skip
    assert "type-defined-twice" not in same.stdout
