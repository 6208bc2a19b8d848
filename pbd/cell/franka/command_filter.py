"""The jerk-limited command filter: whatever the control law asks, a signal Franka accepts.

The arm controller's joint velocities may step (a new goal, a hold); libfranka
rejects a commanded signal whose velocity, acceleration or jerk exceeds the
interface limits. Ruckig's velocity interface turns each requested velocity
into the time-optimal jerk-limited path toward it, one 1 ms cycle at a time,
so the command sent is continuous up to its jerk by construction.
"""

from __future__ import annotations

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

from pbd.cell.franka.limits import CYCLE_S, JointLimits


class JerkLimitedFilter:
    """Velocity commands of one arm, filtered to the limits (state: velocity, acceleration)."""

    def __init__(self, limits: JointLimits, cycle_s: float = CYCLE_S) -> None:
        n = len(limits.dq_max)
        self.limits = limits
        self._otg = Ruckig(n, cycle_s)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.max_velocity = list(limits.dq_max)
        self._inp.max_acceleration = list(limits.ddq_max)
        self._inp.max_jerk = list(limits.dddq_max)
        self._dq_max = np.asarray(limits.dq_max)
        self.reset()

    def reset(self) -> None:
        """Start from rest (a new motion starts at zero velocity and acceleration)."""
        n = len(self.limits.dq_max)
        self.velocity = np.zeros(n)
        self.acceleration = np.zeros(n)
        self._inp.current_position = [0.0] * n
        self._inp.current_velocity = [0.0] * n
        self._inp.current_acceleration = [0.0] * n
        self._inp.target_acceleration = [0.0] * n

    def step(self, target: np.ndarray) -> np.ndarray:
        """The command for the next cycle on the way to ``target`` (rad/s)."""
        inp = self._inp
        inp.target_velocity = list(np.clip(target, -self._dq_max, self._dq_max))
        result = self._otg.update(inp, self._out)
        if result not in (Result.Working, Result.Finished):
            raise RuntimeError(f"command filter failed: {result}")
        out = self._out
        self.velocity = np.array(out.new_velocity)
        self.acceleration = np.array(out.new_acceleration)
        inp.current_position = [0.0] * len(self.velocity)  # positions are not tracked
        inp.current_velocity = out.new_velocity
        inp.current_acceleration = out.new_acceleration
        return self.velocity

    def at_rest(self) -> bool:
        """Whether the command is zero in velocity and acceleration (a motion may end)."""
        return not np.any(self.velocity) and not np.any(self.acceleration)
