"""The visual primitives of a URDF, per link, for drawing the robot.

The shipped URDFs describe their links with boxes, cylinders and spheres (no
meshes), so the viewer draws those primitives at the link poses the
controller's own kinematics compute (``RobotModel.link_poses``): what the
browser shows is exactly the arm the controller moves, with no second URDF
parser or kinematic tree to drift from it. Meshes are skipped (logged once).

:func:`load_mesh` reads a mesh file (STL, OBJ, DAE) for drawing, with Coal's
loader (Assimp): the reader the collision checks use (:mod:`pbd.motion.shapes`),
so the viewer draws the triangles the checks took the convex hull of.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import coal
import numpy as np

from pbd import geometry
from pbd.geometry import Matrix

log = logging.getLogger(__name__)

ShapeKind = Literal["box", "cylinder", "sphere"]

DEFAULT_COLOR = (0.8, 0.8, 0.8)


@dataclass(frozen=True)
class LinkShape:
    """One visual primitive of a link: ``link_T_shape``, size in metres, colour 0..1.

    ``size`` is (x, y, z) for a box, (radius, length) for a cylinder (axis z),
    (radius,) for a sphere.
    """

    link: str
    kind: ShapeKind
    size: tuple[float, ...]
    link_T_shape: Matrix
    color: tuple[float, float, float]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Matrix:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return (
        geometry.axis_angle((0, 0, 1), yaw)
        @ geometry.axis_angle((0, 1, 0), pitch)
        @ geometry.axis_angle((1, 0, 0), roll)
    )


def _floats(text: str | None, count: int, default: float = 0.0) -> list[float]:
    if text is None:
        return [default] * count
    values = [float(v) for v in text.split()]
    if len(values) != count:
        raise ValueError(f"expected {count} numbers, found {text!r}")
    return values


def _origin(element: ET.Element) -> Matrix:
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = _floats(origin.get("xyz"), 3)
    rpy = _floats(origin.get("rpy"), 3)
    return geometry.transform(rpy_matrix(*rpy), xyz)


def _materials(root: ET.Element) -> dict[str, tuple[float, float, float]]:
    out = {}
    for mat in root.findall("material"):
        color = mat.find("color")
        if color is not None and mat.get("name"):
            r, g, b, _ = _floats(color.get("rgba"), 4, 1.0)
            out[mat.attrib["name"]] = (r, g, b)
    return out


def _color(visual: ET.Element, named: dict[str, tuple[float, float, float]]):
    mat = visual.find("material")
    if mat is None:
        return DEFAULT_COLOR
    color = mat.find("color")
    if color is not None:
        r, g, b, _ = _floats(color.get("rgba"), 4, 1.0)
        return (r, g, b)
    return named.get(mat.get("name", ""), DEFAULT_COLOR)


def load_link_shapes(path: Path) -> list[LinkShape]:
    """Every box, cylinder and sphere ``<visual>`` of a URDF, in file order."""
    root = ET.parse(path).getroot()
    named = _materials(root)
    shapes: list[LinkShape] = []
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            geom = visual.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            prim = geom[0]
            pose = _origin(visual)
            color = _color(visual, named)
            name = link.attrib["name"]
            if prim.tag == "box":
                size = tuple(_floats(prim.get("size"), 3))
                shapes.append(LinkShape(name, "box", size, pose, color))
            elif prim.tag == "cylinder":
                size = (float(prim.attrib["radius"]), float(prim.attrib["length"]))
                shapes.append(LinkShape(name, "cylinder", size, pose, color))
            elif prim.tag == "sphere":
                size = (float(prim.attrib["radius"]),)
                shapes.append(LinkShape(name, "sphere", size, pose, color))
            else:
                log.info("%s: link %s has a %s visual; not drawn", path.name, name, prim.tag)
    return shapes


def finger_axes(path: Path, arm_joints: list[str]) -> dict[str, np.ndarray]:
    """Child link -> unit axis (in the link's frame) of every prismatic joint off the arm.

    A parallel gripper's fingers each slide half the opening along their axis.
    """
    out: dict[str, np.ndarray] = {}
    for joint in ET.parse(path).getroot().findall("joint"):
        if joint.get("type") != "prismatic" or joint.get("name") in arm_joints:
            continue
        child = joint.find("child")
        axis_el = joint.find("axis")
        if child is None:
            continue
        axis = np.array(_floats(axis_el.get("xyz") if axis_el is not None else None, 3, 0.0))
        if not np.any(axis):
            axis = np.array([1.0, 0.0, 0.0])  # the URDF default
        out[child.attrib["link"]] = axis / np.linalg.norm(axis)
    return out


def load_mesh(path: Path, scale: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(vertices N x 3 in m, triangles M x 3 vertex indices) of a mesh file, scaled.

    Raises ValueError with the loader's reason when the file does not load.
    """
    try:
        mesh = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
    except Exception as exc:  # Assimp's reasons arrive as RuntimeError text
        raise ValueError(f"{path}: {str(exc).strip().splitlines()[-1]}") from exc
    vertices = np.asarray(mesh.vertices(), dtype=np.float32).reshape(-1, 3)
    triangles = [mesh.tri_indices(i) for i in range(mesh.num_tris)]
    faces = np.array([(t[0], t[1], t[2]) for t in triangles], dtype=np.uint32).reshape(-1, 3)
    return vertices, faces
