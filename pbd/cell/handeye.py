"""Hand-eye capture: drive a cell's arm through views of a fixed board, one image each.

The board lies still where the camera sees it from the arm's starting pose. One first
look places it roughly in the world (through the stated mount, which is what is being
measured, so only to a centimetre or so); views are then planned around that estimate:
the camera 0.28-0.42 m from the board's centre, tilted up to 35° about varied horizontal
axes and turned about its optical axis, since AX = XB needs rotations about different
axes. A view is kept for the move only if the whole board stays in the image, the TCP
target lies in the safety box and the arm's inverse kinematics reaches it. At each view
the arm settles, then the cell gives one frame and the pose of the camera's mount frame
(forward kinematics at that moment): a :class:`~pbd.perception.handeye_pairs.RecordedView`.
A pair needs the arm at rest, not at its target: an arm that stops short (a joint limit
binding) still gives a view, measured where it stopped.

Only the cell interface is used, so the same capture runs on the sim and a real arm.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pbd.cell.interfaces import Cell, GoalRejected, JointGoal, PoseGoal
from pbd.cell.robots import reach
from pbd.geometry import Matrix, axis_angle, invert, transform
from pbd.perception.board import AprilGrid
from pbd.perception.camera import CameraModel
from pbd.perception.detector import AprilTagDetector
from pbd.perception.handeye import HandEyeFailed
from pbd.perception.handeye_pairs import PosePair, RecordedView, pair_from_view

Progress = Callable[[str], None]
DISTANCE_M = (0.28, 0.42)
MAX_TILT_DEG = 35.0
MAX_SPIN_DEG = 60.0
MOVE_TIMEOUT_S = 10.0
REST_TIMEOUT_S = 2.0
SETTLE_S = 0.3
POLL_S = 0.05


@dataclass
class Capture:
    """The views taken, and the planned views that were not, with why."""

    views: list[RecordedView] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def look_at_board(
    cell: Cell, board: AprilGrid, detector: AprilTagDetector | None = None
) -> tuple[RecordedView, PosePair]:
    """One view from where the arm is now, and its pair; HandEyeFailed if the board is
    not seen well from here."""
    view = take_view(cell, "start")
    pair = pair_from_view(view, board, cell.camera.model, detector)
    if isinstance(pair, str):
        raise HandEyeFailed(
            f"the board is not seen from the arm's starting pose ({pair}): put the board "
            "where the camera sees it, or start from a configuration (--start) that does"
        )
    return view, pair


def take_view(cell: Cell, name: str) -> RecordedView:
    """A frame and the mount frame's pose in the robot base, from the arm at rest."""
    frame = cell.camera.capture()
    world_T_mount = cell.arm.frame_pose(cell.camera.mount.frame)
    return RecordedView(name, frame.image, invert(cell.arm.world_T_base) @ world_T_mount)


def plan_views(
    world_T_board: Matrix,
    board: AprilGrid,
    camera: CameraModel,
    start_world_T_camera: Matrix,
    count: int,
    *,
    seed: int = 0,
    accept: Callable[[Matrix], str | None] = lambda _pose: None,
    attempts_per_view: int = 20,
) -> tuple[list[Matrix], Counter[str]]:
    """Up to ``count`` camera poses (world) looking at the board, each accepted by
    ``accept`` (None: fine, else why not); and how often each refusal occurred."""
    rng = np.random.default_rng(seed)
    w, h = board.extent_m
    centre = world_T_board @ np.array([w / 2.0, h / 2.0, 0.0, 1.0])
    normal = world_T_board[:3, 2]
    # Looking down the board's normal, turned like the starting view about its axis.
    down = _look_along(-normal, start_world_T_camera[:3, 0])
    poses: list[Matrix] = []
    refused: Counter[str] = Counter()
    for _ in range(count * attempts_per_view):
        if len(poses) == count:
            break
        axis = down @ np.array([*rng.normal(size=2), 0.0])
        tilt = axis_angle(axis, math.radians(rng.uniform(0.3, 1.0) * MAX_TILT_DEG))
        spin = axis_angle([0.0, 0.0, 1.0], math.radians(rng.uniform(-1, 1) * MAX_SPIN_DEG))
        rotation = tilt @ down @ spin
        eye = centre[:3] - rotation[:, 2] * rng.uniform(*DISTANCE_M)
        pose = transform(rotation, eye)
        why = _board_in_view(pose, world_T_board, board, camera) or accept(pose)
        if why is None:
            poses.append(pose)
        else:
            refused[why] += 1
    return poses, refused


def capture_views(
    cell: Cell,
    board: AprilGrid,
    count: int = 12,
    *,
    seed: int = 0,
    start: np.ndarray | None = None,
    progress: Progress = lambda _msg: None,
    detector: AprilTagDetector | None = None,
) -> Capture:
    """Move to ``start`` (joints) if given, look at the board, then take ``count``
    planned views; the start view is one of them."""
    if start is not None:
        short = _move(cell, JointGoal(np.asarray(start, dtype=float)))
        progress("at the start configuration" + (f", {short}" if short else ""))
    first, pair = look_at_board(cell, board, detector)
    world_T_board = cell.camera.pose() @ pair.camera_T_board
    progress(f"board seen from the start: {pair.tags} tags, {pair.rms_px:.2f} px RMS")
    targets, refused = plan_views(
        world_T_board,
        board,
        cell.camera.model,
        cell.camera.pose(),
        count - 1,
        seed=seed,
        accept=lambda pose: _reachable(cell, pose),
    )
    out = Capture([first])
    if len(targets) < count - 1:
        reasons = ", ".join(f"{n} x {why}" for why, n in refused.most_common())
        out.skipped["planning"] = f"{len(targets)} of {count - 1} views planned ({reasons})"
    for k, camera_target in enumerate(targets, start=1):
        name = f"view{k:02d}"
        try:
            short = _move(cell, PoseGoal(_tcp_target(cell, camera_target)))
        except GoalRejected as exc:
            out.skipped[name] = f"goal rejected: {exc}"
            continue
        out.views.append(take_view(cell, name))
        progress(f"{name} ({k}/{len(targets)}): taken" + (f", {short}" if short else ""))
    return out


def _move(cell: Cell, goal: PoseGoal | JointGoal) -> str | None:
    """Go to ``goal`` and come to rest; None when there, else how far it stopped short."""
    arm, clock = cell.arm, cell.clock
    arm.set_goal(goal)
    deadline = clock.now() + MOVE_TIMEOUT_S
    while not arm.progress().arrived:
        if clock.now() > deadline:
            p = arm.progress()
            arm.hold()
            rest_by = clock.now() + REST_TIMEOUT_S
            while not arm.at_rest() and clock.now() < rest_by:
                clock.wait(POLL_S)
            clock.wait(SETTLE_S)
            return (
                f"stopped {p.position_error * 1e3:.1f} mm, "
                f"{math.degrees(p.orientation_error):.2f}° short of the target"
            )
        clock.wait(POLL_S)
    clock.wait(SETTLE_S)
    return None


def _tcp_target(cell: Cell, world_T_camera: Matrix) -> Matrix:
    """The TCP pose that puts the camera at ``world_T_camera`` through the stated mount."""
    mount = cell.camera.mount
    mount_T_tcp = invert(cell.arm.frame_pose(mount.frame)) @ cell.arm.tcp_pose()
    return world_T_camera @ invert(mount.frame_T_camera) @ mount_T_tcp


def _reachable(cell: Cell, world_T_camera: Matrix) -> str | None:
    target = _tcp_target(cell, world_T_camera)
    lo, hi = cell.safety.workspace_min, cell.safety.workspace_max
    if np.any(target[:3, 3] < lo) or np.any(target[:3, 3] > hi):
        return "TCP target outside the safety box"
    ik = reach(cell.robot, cell.arm.world_T_base, target)
    return None if ik.success else "out of the arm's reach"


def _board_in_view(
    world_T_camera: Matrix, world_T_board: Matrix, board: AprilGrid, camera: CameraModel
) -> str | None:
    """None if the board with a tag's margin around it projects into the image."""
    w, h = board.extent_m
    pad = board.tag_size_m
    corners = np.array([[x, y, 0.0, 1.0] for x in (-pad, w + pad) for y in (-pad, h + pad)])
    in_camera = (invert(world_T_camera) @ world_T_board @ corners.T).T[:, :3]
    if all(camera.sees(p, margin_px=8.0) for p in in_camera):
        return None
    return "the board would not be whole in the image"


def _look_along(forward: np.ndarray, right_hint: np.ndarray) -> Matrix:
    """Rotation of a camera (z forward, x right, y down) looking along ``forward``."""
    z = forward / np.linalg.norm(forward)
    x = right_hint - z * float(right_hint @ z)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
