"""Control layer: robot model, task-space PID, QP differential IK, loop, multiplexer.

Data flow of one 1 kHz step: measured joints ``q`` -> :class:`RobotModel`
(TCP pose + Jacobian) -> :class:`TaskSpacePID` (twist) -> optional
:class:`ControlMultiplexer` (source arbitration, safety filter) ->
:class:`DifferentialIK` (joint velocities within limits, posture in the
nullspace). Imports nothing of ``pbd.dsl``, ``pbd.bt`` or ``pbd.cell``.
See ``docs/control.md``.
"""

from pbd.control.controller import JointController, PoseController
from pbd.control.ik import DifferentialIK, IKSolution, PseudoinverseIK, braking_bounds
from pbd.control.loop import ControlLoop, LoopStats, SimulatedClock, WallClock
from pbd.control.multiplexer import ControlMultiplexer, MuxEvent, SourceKind
from pbd.control.pid import FAST_GAINS, SLOW_GAINS, PIDGains, TaskSpacePID, pose_error
from pbd.control.reach import IKResult, solve_ik
from pbd.control.realtime import single_threaded_blas
from pbd.control.robot import RobotModel, builtin_names
from pbd.control.safety import SafetyFilter, SafetyLimits

__all__ = [
    "FAST_GAINS",
    "SLOW_GAINS",
    "ControlLoop",
    "ControlMultiplexer",
    "DifferentialIK",
    "IKResult",
    "IKSolution",
    "JointController",
    "LoopStats",
    "MuxEvent",
    "PIDGains",
    "PoseController",
    "PseudoinverseIK",
    "RobotModel",
    "SafetyFilter",
    "SafetyLimits",
    "SimulatedClock",
    "SourceKind",
    "TaskSpacePID",
    "WallClock",
    "braking_bounds",
    "builtin_names",
    "pose_error",
    "single_threaded_blas",
    "solve_ik",
]
