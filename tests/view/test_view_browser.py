"""A headless Chromium loads the viewer and renders the scene (not a blank page).

Needs Debian's chromium at /usr/bin/chromium (skipped with a reason otherwise).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pbd.view.server import ViewerServer

from .chromium import CHROMIUM, Chromium

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed at /usr/bin/chromium"
)


def scene_coverage(image: np.ndarray) -> float:
    """Share of the 3D view's middle that differs from the page background."""
    background = np.median(image[5:40, 400:800].reshape(-1, 3), axis=0)
    scene = image[150:700, 300:900].reshape(-1, 3).astype(int)
    return float(np.any(np.abs(scene - background) > 30, axis=1).mean())


def test_chromium_renders_the_cell(viewer: ViewerServer, tmp_path: Path) -> None:
    browser = Chromium(tmp_path / "profile", viewer.url)
    try:
        # up to 2 min: software WebGL on a loaded 2-core machine can take most of one
        image = browser.wait_for_render(lambda im: scene_coverage(im) > 0.15, timeout=120.0)
        connected = bool(viewer.server.get_clients())
    finally:
        browser.close()
    cv2.imwrite(str(tmp_path / "view.png"), image)
    assert image.shape[:2] == (800, 1280)
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 200, f"only {len(colours)} colours: a blank page?"
    coverage = scene_coverage(image)
    assert coverage > 0.15, f"only {coverage:.0%} of the scene area differs from the background"
    assert connected, "the page never connected to the viewer"
