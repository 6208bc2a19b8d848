"""The viewer's gizmo (``pbd.view``) as a teaching input: its buttons in this vocabulary.

The gizmo is in the world frame and reports its latest state on every read
(the browser is the device; a still gizmo is a still hand). Its "grasp",
"release" and "waypoint" buttons close, open and capture the next keyframe.
"""

from __future__ import annotations

from pbd.teach.buttons import VIEWER_BUTTONS
from pbd.teach.sources import StreamStats, TeleopSample


class ViewerInput:
    """Wraps ``pbd.view.teleop.GizmoTeleopSource`` (anything with its ``read()``)."""

    def __init__(self, gizmo) -> None:
        self.gizmo = gizmo

    @property
    def stats(self) -> StreamStats:
        """Browser actions refused for want of pairing, counted as unauthenticated messages."""
        access = getattr(self.gizmo, "access", None)
        return StreamStats(unauthenticated=access.refused if access is not None else 0)

    def read(self) -> TeleopSample | None:
        s = self.gizmo.read()
        if s is None:
            return None
        pressed = frozenset(VIEWER_BUTTONS.get(b, b) for b in s.buttons)
        return TeleopSample(s.pose, pressed, s.engaged, s.stamp)
