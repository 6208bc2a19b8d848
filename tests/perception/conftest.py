"""Fixtures for the perception tests: a 640x480 camera, its sim camera, a two-box scene."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.perception import CameraModel, SimCamera, SimScene, SimTable

from .scenes import box


@pytest.fixture
def camera() -> CameraModel:
    return CameraModel.ideal(640, 480, np.deg2rad(60.0))


@pytest.fixture
def sim(camera: CameraModel) -> SimCamera:
    return SimCamera(camera, tag_supersample_px=768)


@pytest.fixture
def two_boxes() -> SimScene:
    return SimScene(table=SimTable(), objects=[box(1, -0.05, 0.0, 0.3), box(2, 0.06, 0.02, -1.0)])
