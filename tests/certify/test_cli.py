"""`pbd certify` and `pbd run --seed --perturb`: reports, exit codes, replays."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from typer.testing import CliRunner

from pbd.cli import app

from .conftest import LOOSE_GRIPPER
from .helpers import REPO

SCHEMA = json.loads((REPO / "schemas" / "certification.schema.json").read_text())


def invoke(*args: object):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_certify_writes_a_valid_json_report_and_a_self_contained_html(robust, tmp_path):
    task, cell = robust
    out, page = tmp_path / "r.json", tmp_path / "r.html"
    result = invoke(
        "certify", task, "--cell", cell, "--trials", 2, "--workers", 1, "--preset", "nominal",
        "--json", out, "--html", page,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "success 2/2 = 100.0%" in result.output
    report = json.loads(out.read_text())
    assert list(Draft202012Validator(SCHEMA).iter_errors(report)) == []
    assert report["trials"] == 2 and report["spec"]["name"] == "nominal"
    assert [e["seed"] for e in report["entries"]] == [0, 1]
    html = page.read_text()
    assert (
        html.count("<svg") >= 3 and "<script" not in html and "http" not in html.split("xmlns")[0]
    )


def test_a_failing_certification_exits_1_and_names_the_replay(fragile, spec_file, fragile_pool):
    task, cell = fragile
    failed = next(e for e in fragile_pool.entries if e.outcome == "failure")
    result = invoke(
        "certify", task, "--cell", cell, "--trials", 1, "--first-seed", failed.seed,
        "--workers", 1, "--spec", spec_file,
    )  # fmt: skip
    assert result.exit_code == 1, result.output
    assert f"--seed {failed.seed} --perturb {spec_file}" in result.output
    assert failed.pointer in result.output


def test_pbd_run_with_seed_and_perturb_replays_the_trial(
    fragile, spec_file, fragile_pool, tmp_path
):
    task, cell = fragile
    for entry in fragile_pool.entries[:2]:
        out = tmp_path / f"run{entry.seed}.json"
        result = invoke(
            "run", task, "--cell", cell, "--seed", entry.seed, "--perturb", spec_file,
            "--yes", "--json", out,
        )  # fmt: skip
        run = json.loads(out.read_text())
        assert result.exit_code == (0 if entry.outcome == "success" else 1), result.output
        assert [p["error_m"] for p in run["placements"]] == entry.placement_error_m
        if entry.outcome == "failure":
            assert entry.message in run["failure"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--preset", "windy"], "unknown preset 'windy'"),
        (["--preset", "harsh", "--spec", "x.json"], "not both"),
        (["--workers", "2", "--ray", "auto"], "--workers sizes the local pool"),
        (["--ray", "10.0.0.1:6379"], "--ray takes auto or ray://HOST:PORT"),
        (["--spec", "missing.json"], "missing.json: no such file"),
    ],
)
def test_usage_errors_exit_2_before_any_trial(robust, args, message):
    task, cell = robust
    result = invoke("certify", task, "--cell", cell, "--trials", 1, *args)
    assert result.exit_code == 2
    assert message in result.output


def test_a_bad_spec_file_is_reported_located_with_exit_1(robust, tmp_path: Path):
    task, cell = robust
    bad = dict(LOOSE_GRIPPER, gripper={"force_scale": {"distribution": "cauchy", "scale": -1}})
    spec = tmp_path / "bad.json"
    spec.write_text(json.dumps(bad, indent=2) + "\n")
    result = invoke("certify", task, "--cell", cell, "--trials", 1, "--spec", spec)
    assert result.exit_code == 1
    assert "/gripper/force_scale/distribution" in result.output
    assert "/gripper/force_scale/scale" in result.output
    assert f"{spec}:" in result.output
