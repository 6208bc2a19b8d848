"""The jerk-limited command filter: whatever the control law asks, a signal Franka accepts.

The arm controller's joint velocities may step (a new goal, a hold); libfranka
rejects a commanded signal whose velocity, acceleration or jerk exceeds the
interface limits. Ruckig's velocity interface turns each requested velocity
into the time-optimal jerk-limited path toward it, one 1 ms cycle at a time,
so the command sent is continuous up to its jerk by construction.

It runs every robot cycle, so it works on plain lists of floats: numpy's
per-call overhead on a 7-vector costs more than Ruckig's own update.
"""

from __future__ import annotations

from collections.abc import Sequence

from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

from pbd.cell.franka.limits import CYCLE_S, JointLimits

_OK = (Result.Working, Result.Finished)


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
        self.dq_max: tuple[float, ...] = tuple(float(v) for v in limits.dq_max)
        self._zeros = [0.0] * n
        self.reset()

    def reset(self) -> None:
        """Start from rest (a new motion starts at zero velocity and acceleration)."""
        self._inp.current_position = self._zeros
        self._inp.target_acceleration = self._zeros
        self.start_from(self._zeros, self._zeros)

    def start_from(self, velocity: Sequence[float], acceleration: Sequence[float]) -> None:
        """Continue from the command last sent (which another filter may have made)."""
        self.velocity, self.acceleration = velocity, acceleration
        self._inp.current_velocity = velocity
        self._inp.current_acceleration = acceleration

    def step(self, target: Sequence[float]) -> list[float]:
        """The command for the next cycle on the way to ``target`` (rad/s, clipped to the
        velocity limit)."""
        inp = self._inp
        inp.target_velocity = [
            -m if v < -m else (m if v > m else v) for v, m in zip(target, self.dq_max, strict=True)
        ]
        out = self._out
        result = self._otg.update(inp, out)
        if result not in _OK:
            raise RuntimeError(f"command filter failed: {result}")
        out.pass_to_input(inp)
        inp.current_position = self._zeros  # positions are not tracked
        self.velocity = velocity = out.new_velocity
        self.acceleration = out.new_acceleration
        return velocity

    def at_rest(self) -> bool:
        """Whether the command is zero in velocity and acceleration (a motion may end)."""
        return not any(self.velocity) and not any(self.acceleration)
