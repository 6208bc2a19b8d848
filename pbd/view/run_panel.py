"""What the viewer shows of a run besides the 3D scene: the behaviour tree with
each node's status, and the camera's last perceived frame with its detections.

The tree comes from the engine (``engine.tree_rows()``: depth, kind, label,
pointer, status of every node), the frame from the engine's perception
(``engine.eyes.watch``), both read on the engine's thread when the viewer
refreshes. The detections are drawn by :mod:`pbd.perception.overlay`, the same
drawing ``pbd perceive --image`` writes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import cv2
import numpy as np
import viser

from pbd.perception.overlay import KNOWN, draw_detections

ICONS = {"SUCCESS": "✔", "FAILURE": "✘", "RUNNING": "▶", "INVALID": "·"}
"""A node's status as the tree shows it (``INVALID``: not run yet, or reset)."""
CAMERA_PERIOD_S = 0.25
"""The camera image is sent at most this often (wall time): a JPEG is ~30 kB."""
KNOWN_RGB = KNOWN[::-1]
"""The outline colour of a known object's tag in the panel's RGB image."""


def tree_markdown(rows: Iterable[Any]) -> str:
    """The tree as a code block: one line per node, status icon first, indented by depth."""
    lines = [
        f"{ICONS.get(row.status, '?')} {'  ' * row.depth}{row.kind} {row.label}"
        + (f"  @{row.pointer}" if row.pointer else "")
        for row in rows
    ]
    return "```\n" + "\n".join(lines) + "\n```" if lines else "No task"


class RunPanel:
    """The *Behaviour tree* and *Camera* panels of a run."""

    def __init__(self, server: viser.ViserServer, clock: Callable[[], float]) -> None:
        self.clock = clock
        self._frame: tuple[np.ndarray, Any] | None = None
        self._frames = 0
        self._shown_frames = 0
        self._next_image = -float("inf")
        self._tree_text = ""
        with server.gui.add_folder("Behaviour tree"):
            self.tree = server.gui.add_markdown("No task")
        with server.gui.add_folder("Camera"):
            self.caption = server.gui.add_markdown("No frame perceived yet")
            self.image = server.gui.add_image(np.zeros((48, 64, 3), np.uint8), format="jpeg")

    def on_frame(self, image: np.ndarray, result: Any) -> None:
        """A perceived frame (``CellPerception.watch``'s callback): kept for the next refresh."""
        self._frame = (image, result)
        self._frames += 1

    def update(self, rows: Iterable[Any]) -> None:
        """Redraw the tree if a status changed; send the newest frame if one is due."""
        text = tree_markdown(rows)
        if text != self._tree_text:
            self._tree_text = text
            self.tree.content = text
        now = self.clock()
        if self._frame is None or self._frames == self._shown_frames or now < self._next_image:
            return
        image, result = self._frame
        self._shown_frames, self._next_image = self._frames, now + CAMERA_PERIOD_S
        self.image.image = cv2.cvtColor(draw_detections(image, result), cv2.COLOR_BGR2RGB)
        seen = sorted({t.mount.instance_id for t in result.tags})
        self.caption.content = (
            f"{len(result.detections)} tag(s): {', '.join(seen) or 'no known object'}"
            + (f"; {len(result.unknown)} unknown" if result.unknown else "")
        )
