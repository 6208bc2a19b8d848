"""The terminal keyboard as a teleoperation source: 6D jog, speed steps, clutch, buttons.

A key press jogs a virtual controller by one step in the world frame (the
terminal's auto-repeat makes a held key a steady motion); the step size has
four speed levels. The virtual pose goes through the same clutch and
multiplexer as a real controller's, so jogging with the clutch released
does not move the robot. While the terminal is alive the keyboard is a
present device: ``read()`` reports its state every poll (its heartbeat), and
the input timeout applies to the terminal going away, not to a pause
between key presses.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pbd.teach import buttons as B
from pbd.teach.sources import TeleopSample, apply_delta

SPEED_LEVELS = ((0.001, 0.005), (0.005, 0.02), (0.02, 0.05), (0.05, 0.1))
"""(metres, radians) per key press at each speed level."""

TRANSLATE = {
    "w": (1, 0, 0), "s": (-1, 0, 0),
    "a": (0, 1, 0), "d": (0, -1, 0),
    "r": (0, 0, 1), "f": (0, 0, -1),
}  # fmt: skip
ROTATE = {
    "u": (1, 0, 0), "o": (-1, 0, 0),
    "i": (0, 1, 0), "k": (0, -1, 0),
    "j": (0, 0, 1), "l": (0, 0, -1),
}  # fmt: skip
BUTTON_KEYS = {
    "1": "pre_grasp", "2": "grasp", "3": "post_grasp",
    "4": "pre_place", "5": "place", "6": "post_place",
    "n": B.NEXT_KEYFRAME, "c": B.CLOSE, "v": B.OPEN, "p": B.PERCEIVE,
    "S": B.SAVE, "g": B.REGISTER_POINT,
}  # fmt: skip
CLUTCH_KEY = " "
FASTER, SLOWER = "+", "-"

HELP = (
    "space clutch | w/s x  a/d y  r/f z | u/o roll  i/k pitch  j/l yaw | +/- speed | "
    "1-6 keyframe  n next | c close  v open | p perceive | S save | q quit"
)


class KeyboardSource:
    """Keys in, teleoperation samples out (``handle_key`` from the terminal loop)."""

    def __init__(self, clock: Callable[[], float], *, speed_level: int = 1) -> None:
        self._clock = clock
        self.pose = np.eye(4)
        self.engaged = False
        self.speed_level = int(np.clip(speed_level, 0, len(SPEED_LEVELS) - 1))
        self._pending: set[str] = set()

    @property
    def step(self) -> tuple[float, float]:
        """(m, rad) per press at the current speed level."""
        return SPEED_LEVELS[self.speed_level]

    def handle_key(self, key: str) -> bool:
        """Apply one key; False if the key means nothing to the keyboard source."""
        lin, ang = self.step
        if key in TRANSLATE:
            self.pose = apply_delta(self.pose, np.multiply(TRANSLATE[key], lin), (0.0, 0.0, 0.0))
        elif key in ROTATE:
            self.pose = apply_delta(self.pose, (0.0, 0.0, 0.0), np.multiply(ROTATE[key], ang))
        elif key == CLUTCH_KEY:
            self.engaged = not self.engaged
        elif key == FASTER:
            self.speed_level = min(self.speed_level + 1, len(SPEED_LEVELS) - 1)
        elif key == SLOWER:
            self.speed_level = max(self.speed_level - 1, 0)
        elif key in BUTTON_KEYS:
            self._pending.add(BUTTON_KEYS[key])
        else:
            return False
        return True

    def read(self) -> TeleopSample | None:
        pressed = frozenset(self._pending)
        self._pending.clear()
        return TeleopSample(self.pose.copy(), pressed, self.engaged, self._clock())
