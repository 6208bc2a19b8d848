"""Fixtures of the DSL tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from .helpers import copy_examples


@pytest.fixture
def examples(tmp_path: Path) -> Path:
    """A private, writable copy of ``examples/``."""
    return copy_examples(tmp_path)
