"""The conformance rigs: one cell per backend, built once per module (the sim backend
starts device simulators on ptys) and reset by commands between tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .rigs import RIGS, Rig


@pytest.fixture(scope="module", params=sorted(RIGS))
def backend_rig(request: pytest.FixtureRequest) -> Iterator[Rig]:
    rig = RIGS[request.param]()
    try:
        yield rig
    finally:
        rig.cell.close()
        rig.stop()
