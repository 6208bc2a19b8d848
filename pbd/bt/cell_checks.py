"""A cell file's robot checked against the robot itself: model, frames, joints.

The cell-file model (``pbd.dsl.cell``) checks every number against physical
ranges, but it cannot load robots. This check does, with the loader the cell
is built with, so what validates is what runs: the model is a built-in name or
a URDF that loads with its ``tcp_frame`` and ``joints``, and the named
configurations (``home`` among them) fit it (:mod:`pbd.bt.joint_checks`).
Every miss is a located error of the cell file.
It runs as an extra check of :func:`pbd.dsl.validate.validate_paths` from
``pbd validate`` and :func:`pbd.bt.engine.load_cell`.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from pathlib import Path

from pbd.bt.joint_checks import configuration_check
from pbd.cell.robots import builtin_names, load_robot
from pbd.dsl.cell import CellFile
from pbd.dsl.diagnostics import has_errors, pointer_join
from pbd.dsl.loader import LoadedFile
from pbd.dsl.workspace import Workspace


def cell_checks(cell_path: Path) -> Callable[[Workspace], None]:
    """An extra check for :func:`pbd.dsl.validate.validate_paths` (skips non-cell files)."""

    configurations = configuration_check([], cell_path)

    def check(ws: Workspace) -> None:
        lf = ws.load(cell_path)
        if isinstance(lf.model, CellFile):
            check_world_frames(lf, lf.model)
            check_obstacles(lf, lf.model, cell_path.parent)
            check_robot(lf, lf.model)
            if not has_errors(lf.diagnostics):  # a warning does not stop the checks
                configurations(ws)

    return check


def check_world_frames(lf: LoadedFile, cell: CellFile) -> None:
    """The robot base and the registrations are poses in the world (the cell reads them so)."""
    written = [
        ("/robot/base/frame", cell.robot.base.frame),
        *(
            (
                pointer_join("/registrations", name, "world_T_input", "frame"),
                reg.world_T_input.frame,
            )
            for name, reg in cell.registrations.items()
        ),
        *(
            (f"/scene/obstacles/{i}/pose/frame", obstacle.pose.frame)
            for i, obstacle in enumerate(cell.scene.obstacles)
        ),
    ]
    for pointer, frame in written:
        if frame != "world":
            lf.diag("error", "frame", f"expected a pose in 'world', found {frame!r}", pointer)


def check_obstacles(lf: LoadedFile, cell: CellFile, base: Path) -> None:
    """Every obstacle has its own name (errors and the viewer name it), and every mesh
    obstacle names a file that exists and loads as a mesh with volume."""
    from pbd.motion.shapes import MeshProblem, load_mesh_hull

    first: dict[str, int] = {}
    for i, obstacle in enumerate(cell.scene.obstacles):
        if obstacle.name in first:
            lf.diag(
                "error",
                "duplicate",
                f"obstacle {obstacle.name!r} is already /scene/obstacles/{first[obstacle.name]}",
                f"/scene/obstacles/{i}/name",
            )
        first.setdefault(obstacle.name, i)
        shape = obstacle.shape
        if shape.type != "mesh":
            continue
        pointer = f"/scene/obstacles/{i}/shape/file"
        path = base / shape.file
        if not path.is_file():
            lf.diag("error", "missing-file", f"no mesh file {str(path)!r}", pointer)
            continue
        try:
            load_mesh_hull(path, (shape.scale.x, shape.scale.y, shape.scale.z))
        except MeshProblem as problem:
            lf.diag("error", "mesh", f"cannot use {str(path)!r} as a mesh: {problem}", pointer)


def check_robot(lf: LoadedFile, cell: CellFile) -> None:
    """Report at ``lf`` what of the cell's robot block does not match the robot."""
    robot = _load(lf, cell)
    if robot is None:
        return


def _load(lf: LoadedFile, cell: CellFile):
    """The cell's robot model, or None with the reason reported where it lies."""
    spec = cell.robot
    names = builtin_names()
    if spec.model in names:
        robot = load_robot(spec.model, lf.path.parent)
        if spec.tcp_frame is not None and spec.tcp_frame != robot.tcp_frame:
            lf.diag(
                "error",
                "robot-frame",
                f"the built-in {spec.model}'s TCP frame is {robot.tcp_frame!r}, found "
                f"{spec.tcp_frame!r} (tcp_frame is for URDF models)",
                "/robot/tcp_frame",
            )
        if spec.joints is not None and spec.joints != robot.joint_names:
            lf.diag(
                "error",
                "robot-joints",
                f"the built-in {spec.model}'s arm joints are {robot.joint_names} (joints is "
                "for URDF models)",
                "/robot/joints",
            )
        return robot
    if not _is_file(lf.path.parent / spec.model):
        close = difflib.get_close_matches(spec.model, names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        lf.diag(
            "error",
            "robot-model",
            f"robot model {spec.model!r} is neither a built-in robot ({', '.join(names)}) nor "
            f"a URDF file (a path relative to the cell file){hint}",
            "/robot/model",
        )
        return None
    if spec.tcp_frame is None:
        lf.diag("error", "robot-frame", "a URDF model needs 'tcp_frame'", "/robot/tcp_frame")
        return None
    try:
        return load_robot(spec.model, lf.path.parent, tcp_frame=spec.tcp_frame, joints=spec.joints)
    except Exception as exc:  # a user's URDF reaches Pinocchio's parser: report any failure
        message = str(exc)
        field, code = _URDF_FIELDS.get(message.split(" ", 1)[0], ("model", "robot-model"))
        if "kinematic order" in message:
            field, code = "joints", "robot-joints"
        lf.diag("error", code, f"cannot load the URDF: {message}", pointer_join("/robot", field))
        return None


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte
        return False


# The first word of RobotModel.from_urdf's messages -> the field they are about.
_URDF_FIELDS = {"frame": ("tcp_frame", "robot-frame"), "unknown": ("joints", "robot-joints")}
