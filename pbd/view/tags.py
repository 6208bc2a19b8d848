"""AprilTag images for the textured quads drawn on the objects.

OpenCV ships the AprilTag families' codes (``cv2.aruco``); the quad shows
the black square the detector reads plus its one-cell white ring, so a
person can compare the view with the printed tag. Families OpenCV lacks
(the circle and standard families) get a plain black square with the id.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

_DICTIONARIES = {
    "tag36h11": (cv2.aruco.DICT_APRILTAG_36h11, 6),
    "tag25h9": (cv2.aruco.DICT_APRILTAG_25h9, 5),
    "tag16h5": (cv2.aruco.DICT_APRILTAG_16h5, 4),
}


@lru_cache(maxsize=256)
def tag_image(family: str, tag_id: int, px_per_cell: int = 8) -> tuple[np.ndarray, float]:
    """RGB image of a tag with its white ring, and its width over the black square's."""
    entry = _DICTIONARIES.get(family)
    if entry is None:
        cells = 8
        square = np.zeros((cells * px_per_cell,) * 2, np.uint8)
    else:
        dict_id, bits = entry
        dictionary = cv2.aruco.getPredefinedDictionary(dict_id)
        cells = bits + 2
        if not 0 <= tag_id < dictionary.bytesList.shape[0]:
            square = np.zeros((cells * px_per_cell,) * 2, np.uint8)
        else:
            square = cv2.aruco.generateImageMarker(
                dictionary, tag_id, cells * px_per_cell, borderBits=1
            )
    ring = px_per_cell
    padded = cv2.copyMakeBorder(square, ring, ring, ring, ring, cv2.BORDER_CONSTANT, value=255)
    rgb = np.repeat(padded[:, :, None], 3, axis=2)
    rgb.setflags(write=False)
    return rgb, (cells + 2) / cells
