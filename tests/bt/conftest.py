"""Fixtures of the engine tests: each module gets its own copy of the examples."""

from __future__ import annotations

from pathlib import Path

import pytest

from .helpers import copy_examples


@pytest.fixture(scope="module")
def examples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private, writable copy of ``examples/``, shared by the tests of one module."""
    return copy_examples(tmp_path_factory.mktemp("bt"))
