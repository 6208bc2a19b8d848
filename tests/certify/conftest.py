"""Shared fixtures: the one-tray tasks, the gripper spec, and the pool's reports of them
(computed once: the Ray tests compare against the same reports)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pbd.certify.run import certify
from pbd.certify.trial import load_spec
from pbd.dsl.certification import CertificationReport

from .helpers import one_tray_examples

TRIALS = 6
LOOSE_GRIPPER = {
    "schema_version": 1,
    "kind": "perturbation",
    "name": "loose-gripper",
    "description": "a gripper whose force is up to 8 % off",
    "gripper": {"force_scale": {"distribution": "uniform", "scale": 0.08}},
}


@pytest.fixture(scope="session")
def certify_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("certify")


@pytest.fixture(scope="session")
def robust(certify_dir: Path) -> tuple[Path, Path]:
    return one_tray_examples(certify_dir)


@pytest.fixture(scope="session")
def fragile(certify_dir: Path) -> tuple[Path, Path]:
    return one_tray_examples(certify_dir, fragile=True)


@pytest.fixture(scope="session")
def spec_file(certify_dir: Path) -> Path:
    path = certify_dir / "loose_gripper.json"
    path.write_text(json.dumps(LOOSE_GRIPPER, indent=2) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def fragile_pool(fragile, spec_file) -> CertificationReport:
    task, cell = fragile
    return certify(task, cell, load_spec(str(spec_file)), trials=TRIALS, workers=2)


@pytest.fixture(scope="session")
def robust_pool(robust, spec_file) -> CertificationReport:
    task, cell = robust
    return certify(task, cell, load_spec(str(spec_file)), trials=TRIALS, workers=2)
