"""Shared fixtures of the teach tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pbd.control.realtime import single_threaded_blas


@pytest.fixture(scope="session", autouse=True)
def _single_threaded_blas() -> Iterator[None]:
    """The sim's 500 Hz control steps, as the CLI runs them (see docs/control.md)."""
    with single_threaded_blas():
        yield
