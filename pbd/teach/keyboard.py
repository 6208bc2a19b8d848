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

from pbd.geometry import interpolate, rotation_angle
from pbd.teach import buttons as B
from pbd.teach.sources import TeleopSample, apply_delta

SPEED_LEVELS = ((0.001, 0.005), (0.005, 0.02), (0.02, 0.05), (0.05, 0.1))
"""(metres, radians) per key press at each speed level."""
FEED_M, FEED_RAD = 0.02, 0.2
"""The most the reported pose moves in one sample: a press (or a burst of auto-repeat,
or an assist's goal) farther than this is fed out over several samples, so no press is
taken for a controller glitch (the teleoperator refuses jumps of 50 mm / 0.5 rad)."""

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
    "b": B.ASSIST_ABOVE, "x": B.ASSIST_DOWN, "t": B.ASSIST_TARGET, "y": B.ASSIST_YAW,
    "h": B.ASSIST_HOME,
}  # fmt: skip
CLUTCH_KEY = " "
FASTER, SLOWER = "+", "-"

HELP = (
    "space clutch | w/s x  a/d y  r/f z | u/o roll  i/k pitch  j/l yaw | +/- speed",
    "1-6 keyframe  n next | c close  v open | p perceive | S save | q quit",
    "assist: b above the part (holding: up)  x down to it (holding: onto the target)",
    "        t above the target (again: the next; after the release: up)  y yaw  h home",
)
"""The key help, one line each (the terminal shows them under the events)."""


class KeyboardSource:
    """Keys in, teleoperation samples out (``handle_key`` from the terminal loop)."""

    def __init__(self, clock: Callable[[], float], *, speed_level: int = 1) -> None:
        self._clock = clock
        self.pose = np.eye(4)
        """Where the keys have put the virtual controller."""
        self.reported = np.eye(4)
        """Where the last sample said it is (on its way to ``pose``)."""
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

    def go_to(self, pose: np.ndarray) -> None:
        """Put the virtual controller at ``pose`` (an assist), fed out as presses are."""
        self.pose = np.array(pose, dtype=float)

    @property
    def arrived(self) -> bool:
        """Whether the samples have caught up with the keys."""
        return bool(np.allclose(self.reported, self.pose, atol=1e-12))

    def read(self) -> TeleopSample | None:
        pressed = frozenset(self._pending)
        self._pending.clear()
        self.reported = feed(self.reported, self.pose)
        return TeleopSample(self.reported.copy(), pressed, self.engaged, self._clock())


def feed(reported: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``reported`` moved toward ``goal`` by at most ``FEED_M`` and ``FEED_RAD``."""
    distance = float(np.linalg.norm(goal[:3, 3] - reported[:3, 3]))
    angle = rotation_angle(reported[:3, :3], goal[:3, :3])
    share = min(1.0, FEED_M / max(distance, 1e-12), FEED_RAD / max(angle, 1e-12))
    if share >= 1.0:
        return np.array(goal, dtype=float)
    return interpolate(reported, goal, np.array([share]))[0]
