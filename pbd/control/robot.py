"""Robot model: a URDF loaded with Pinocchio, reduced to the arm's joints.

The controller only ever sees the arm: joints that are not named (e.g. the
Panda's fingers) are locked at a fixed position with Pinocchio's reduced model,
so every vector in ``pbd.control`` has exactly ``nq`` entries in
``joint_names`` order. Limits come from the URDF (``<limit lower upper
velocity>`` plus the pbd extension attribute ``acceleration``, which standard
parsers ignore) and may be overridden at load time.

A model owns one Pinocchio ``Data`` scratch buffer: it is cheap and
allocation-light, but not thread-safe (give each thread its own model).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pbd.geometry import Matrix

Vector = NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

TOOL_FRAME = "tool"
"""The robot-independent tool frame every built-in robot has (ROS-Industrial ``tool0``).

Origin on the flange face, on its axis; z out of the flange (away from the arm);
x the vendor's flange x axis (the Panda's ``panda_link8`` x, the UR's ``tool0`` x).
The camera mount and the TCP of a cell are given in this frame, so one cell file
fits every built-in arm.
"""

TCP_FRAME = "tcp"
"""The frame added to a built-in model at ``tool_T_tcp`` (the cell's gripper TCP)."""

FRANKA_HAND_TCP: Matrix = np.array(
    [
        [math.cos(-math.pi / 4), -math.sin(-math.pi / 4), 0.0, 0.0],
        [math.sin(-math.pi / 4), math.cos(-math.pi / 4), 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.1034],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
"""tool_T_tcp of the Franka Hand: 0.1034 m out of the flange, -45 deg about z."""


@dataclass(frozen=True)
class _Builtin:
    """A shipped description: where its tool frame is, its arm joints, its ready pose."""

    urdf: str
    tool_parent: str
    """The URDF frame the tool frame coincides with (checked in tests/control)."""
    joints: list[str]
    home: list[float]


_BUILTIN: dict[str, _Builtin] = {
    "panda": _Builtin(
        "panda.urdf",
        "panda_link8",
        [f"panda_joint{i}" for i in range(1, 8)],
        [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4],
    ),
    "ur5e": _Builtin(
        "ur5e.urdf",
        "tool0",
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ],
        [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0],
    ),
}


def builtin_names() -> list[str]:
    """Names accepted by :meth:`RobotModel.builtin`."""
    return sorted(_BUILTIN)


def builtin_urdf_path(name: str) -> Path:
    """Path of a shipped URDF (package data under ``pbd/robots/``)."""
    if name not in _BUILTIN:
        raise ValueError(f"unknown robot {name!r}; shipped robots: {', '.join(builtin_names())}")
    return Path(str(resources.files("pbd") / "robots" / _BUILTIN[name].urdf))


def _urdf_accelerations(path: Path) -> dict[str, float]:
    """``acceleration`` attributes of ``<joint><limit>`` (pbd extension), by joint name."""
    out: dict[str, float] = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None and "acceleration" in limit.attrib:
            out[joint.attrib["name"]] = float(limit.attrib["acceleration"])
    return out


def _override(
    base: Vector, value: ArrayLike | Mapping[str, float] | None, names: list[str], what: str
) -> Vector:
    """Apply an override given as a full vector or as ``{joint_name: value}``."""
    if value is None:
        return base
    out = base.copy()
    if isinstance(value, Mapping):
        for name, v in value.items():
            if name not in names:
                raise ValueError(f"{what} override names unknown joint {name!r}")
            out[names.index(name)] = float(v)
        return out
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1:
        return np.full_like(base, float(arr[0]))
    if arr.size != base.size:
        raise ValueError(f"{what} override has {arr.size} values, the arm has {base.size} joints")
    return arr.copy()


def _add_frame(model: pin.Model, name: str, parent: str, parent_T_frame: Matrix) -> None:
    """Attach an operational frame rigidly to an existing frame of the model."""
    if model.existFrame(name):
        raise ValueError(f"frame {name!r} already exists in the model")
    if not model.existFrame(parent):
        raise ValueError(f"frame {parent!r} not in the model (needed for {name!r})")
    pid = model.getFrameId(parent)
    ref = model.frames[pid]
    placement = ref.placement * pin.SE3(np.asarray(parent_T_frame, dtype=float))
    model.addFrame(pin.Frame(name, ref.parentJoint, pid, placement, pin.FrameType.OP_FRAME))


class RobotModel:
    """Kinematics and limits of one arm (the joints the controller drives)."""

    def __init__(
        self,
        model: pin.Model,
        tcp_frame: str,
        flange_frame: str,
        q_min: Vector,
        q_max: Vector,
        v_max: Vector,
        a_max: Vector,
        home: Vector,
        name: str = "robot",
        urdf: Path | None = None,
    ) -> None:
        self.model = model
        self.urdf = urdf
        """The URDF the model came from (its collision geometry: :mod:`pbd.motion`)."""
        self.data = model.createData()
        self.name = name
        self.nq = int(model.nq)
        self.joint_names: list[str] = [str(n) for n in model.names[1:]]
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self.v_max = np.asarray(v_max, dtype=float)
        self.a_max = np.asarray(a_max, dtype=float)
        self.tcp_frame = tcp_frame
        self.flange_frame = flange_frame
        self._tcp_id = self._frame_id(tcp_frame)
        self._flange_id = self._frame_id(flange_frame)
        for label, arr in (
            ("q_min", self.q_min),
            ("q_max", self.q_max),
            ("v_max", self.v_max),
            ("a_max", self.a_max),
        ):
            if arr.shape != (self.nq,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{label} must be {self.nq} finite values, got {arr}")
        if np.any(self.q_min >= self.q_max):
            raise ValueError("every joint needs q_min < q_max")
        if np.any(self.v_max <= 0) or np.any(self.a_max <= 0):
            raise ValueError("velocity and acceleration limits must be positive")
        self.home = np.clip(np.asarray(home, dtype=float), self.q_min, self.q_max)
        self._body_ids = {
            f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY
        }

    # ------------------------------------------------------------------ loading
    @classmethod
    def builtin(
        cls,
        name: str = "panda",
        *,
        tool_T_tcp: Matrix | None = None,
        home: Sequence[float] | None = None,
    ) -> RobotModel:
        """A shipped robot: ``"panda"`` (7-DoF Franka Panda-class) or ``"ur5e"`` (6-DoF).

        Its flange frame is :data:`TOOL_FRAME`; its TCP is the frame :data:`TCP_FRAME`
        at ``tool_T_tcp`` (default :data:`FRANKA_HAND_TCP`), so the same gripper
        sits at the same place on every built-in arm.
        """
        path = builtin_urdf_path(name)
        spec = _BUILTIN[name]
        tcp = FRANKA_HAND_TCP if tool_T_tcp is None else np.asarray(tool_T_tcp, dtype=float)
        return cls.from_urdf(
            path,
            TCP_FRAME,
            joints=spec.joints,
            flange_frame=TOOL_FRAME,
            home=spec.home if home is None else home,
            name=name,
            extra_frames=[(TOOL_FRAME, spec.tool_parent, np.eye(4)), (TCP_FRAME, TOOL_FRAME, tcp)],
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tcp_frame: str,
        joints: list[str] | None = None,
        *,
        flange_frame: str | None = None,
        locked: Mapping[str, float] | None = None,
        q_min: ArrayLike | Mapping[str, float] | None = None,
        q_max: ArrayLike | Mapping[str, float] | None = None,
        v_max: ArrayLike | Mapping[str, float] | None = None,
        a_max: ArrayLike | Mapping[str, float] | None = None,
        default_acceleration: float = 10.0,
        home: Sequence[float] | None = None,
        name: str | None = None,
        extra_frames: Sequence[tuple[str, str, Matrix]] = (),
    ) -> RobotModel:
        """Load any URDF; ``joints`` (default: every movable joint) are the arm.

        Joints not listed are locked at ``locked[name]`` (default: 0 clipped into
        their limits). ``a_max`` falls back to the URDF ``acceleration``
        attribute, then to ``default_acceleration`` (rad/s² or m/s²).
        ``home`` defaults to the middle of the position range. ``extra_frames``
        are ``(name, parent frame, parent_T_frame)`` added in order (a tool, a TCP).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"cannot load URDF {path}: {exc}") from exc
        movable = [str(n) for n in full.names[1:]]
        for jid in range(1, full.njoints):
            if full.joints[jid].nq != 1 or full.joints[jid].nv != 1:
                raise ValueError(
                    f"joint {full.names[jid]!r} has nq={full.joints[jid].nq}; only 1-DoF "
                    "revolute/prismatic joints are supported (give continuous joints limits)"
                )
        arm = list(movable) if joints is None else list(joints)
        unknown = [j for j in arm if j not in movable]
        if unknown:
            raise ValueError(f"unknown joints {unknown}; the URDF has {movable}")
        locked = dict(locked or {})
        q_lock = np.zeros(full.nq)
        lock_ids = []
        for jid in range(1, full.njoints):
            jname = str(full.names[jid])
            if jname in arm:
                continue
            idx = full.joints[jid].idx_q
            lo, hi = full.lowerPositionLimit[idx], full.upperPositionLimit[idx]
            q_lock[idx] = float(np.clip(locked.get(jname, 0.0), lo, hi))
            lock_ids.append(jid)
        model = pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full
        # Keep the caller's joint order: the reduced model orders joints by tree.
        order = [str(n) for n in model.names[1:]]
        if order != arm:
            raise ValueError(f"list the arm joints in kinematic order: {order}")
        accel_urdf = _urdf_accelerations(path)
        a_base = np.array([accel_urdf.get(j, default_acceleration) for j in arm], dtype=float)
        lo = _override(np.array(model.lowerPositionLimit, dtype=float), q_min, arm, "q_min")
        hi = _override(np.array(model.upperPositionLimit, dtype=float), q_max, arm, "q_max")
        vel = _override(np.array(model.velocityLimit, dtype=float), v_max, arm, "v_max")
        acc = _override(a_base, a_max, arm, "a_max")
        model.lowerPositionLimit[:] = lo
        model.upperPositionLimit[:] = hi
        model.velocityLimit[:] = vel
        for frame_name, parent, parent_T_frame in extra_frames:
            _add_frame(model, frame_name, parent, parent_T_frame)
        start = np.asarray(home, dtype=float) if home is not None else 0.5 * (lo + hi)
        if start.shape != (len(arm),):
            raise ValueError(f"home needs {len(arm)} values")
        return cls(
            model,
            tcp_frame,
            flange_frame or tcp_frame,
            lo,
            hi,
            vel,
            acc,
            start,
            name=name or path.stem,
            urdf=path.resolve(),
        )

    def _frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            names = sorted({f.name for f in self.model.frames})
            raise ValueError(f"frame {frame!r} not in the model; frames: {', '.join(names)}")
        return int(self.model.getFrameId(frame))

    # --------------------------------------------------------------- kinematics
    def kinematics(self, q: Vector) -> tuple[Matrix, Matrix]:
        """TCP pose (4x4, base frame) and its 6xn Jacobian in one kinematics pass.

        Jacobian reference frame: LOCAL_WORLD_ALIGNED — rows are the linear
        velocity of the TCP point and the angular velocity, both in base-frame
        axes, i.e. the twist ``[vx, vy, vz, wx, wy, wz]`` the PID commands.
        """
        pin.computeJointJacobians(self.model, self.data, q)
        pose = pin.updateFramePlacement(self.model, self.data, self._tcp_id).homogeneous
        jac = pin.getFrameJacobian(self.model, self.data, self._tcp_id, _LWA)
        return pose, jac

    def fk(self, q: Vector) -> Matrix:
        """TCP pose in the robot base frame (4x4)."""
        return self.frame_pose(q, self.tcp_frame)

    def frame_pose(self, q: Vector, frame: str) -> Matrix:
        """Pose of any model frame (e.g. the flange to mount a camera) in the base frame."""
        fid = self._tcp_id if frame == self.tcp_frame else self._frame_id(frame)
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def jacobian(self, q: Vector) -> Matrix:
        """6xn TCP Jacobian, LOCAL_WORLD_ALIGNED (base-frame axes, at the TCP point)."""
        return self.kinematics(np.asarray(q, dtype=float))[1]

    def link_poses(self, q: Vector) -> dict[str, Matrix]:
        """Base-frame pose of every link (URDF body) for a viewer."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return {n: self.data.oMf[i].homogeneous for n, i in self._body_ids.items()}

    def within_limits(self, q: Vector, tol: float = 0.0) -> bool:
        """Whether ``q`` lies inside the position limits (widened by ``tol``)."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, nq={self.nq}, tcp={self.tcp_frame!r})"
