"""A camera frame with what perception made of it drawn on top, for people to check.

Known tags are outlined in green with the instance they name, tags of no known
object type in orange with their id, tags decoded and not used in red with why, so
a user sees at a glance which objects a viewpoint covers, which tags the cell's
object types do not know, and which the detector saw but did not trust.
"""

from __future__ import annotations

import cv2
import numpy as np

from pbd.perception.perceive import PerceptionResult

KNOWN = (60, 200, 60)  # BGR
UNKNOWN = (0, 140, 255)
REJECTED = (60, 60, 230)


def draw_detections(gray: np.ndarray, result: PerceptionResult) -> np.ndarray:
    """A BGR copy of ``gray`` with each detected tag's outline and name drawn."""
    image = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR) if gray.ndim == 2 else gray.copy()
    for tag in result.tags:
        _outline(image, tag.detection.corners, tag.mount.instance_id, KNOWN)
    for d in result.unknown:
        _outline(image, d.corners, f"? {d.family}:{d.tag_id}", UNKNOWN)
    for d, why in result.rejected:
        _outline(image, d.corners, f"x {d.tag_id}: {why}", REJECTED)
    return image


def _outline(image: np.ndarray, corners: np.ndarray, text: str, colour) -> None:
    pts = np.round(corners).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(image, [pts], isClosed=True, color=colour, thickness=2, lineType=cv2.LINE_AA)
    cv2.circle(image, tuple(int(v) for v in pts[0, 0]), 3, colour, -1, cv2.LINE_AA)  # first corner
    x, y = np.min(corners, axis=0)
    org = (int(x), max(12, int(y) - 6))
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
