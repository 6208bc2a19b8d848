"""The cell's scene graph in viser: robot, table, obstacles, objects, frames and memory.

Node names (stable; tests and integrators query them):

* ``/table``; ``/robot/<link>`` with ``/robot/<link>/shape<i>`` children;
* ``/obstacles/<name>``: each static obstacle (a box or a cylinder at its centre, a
  mesh at its origin), semi-transparent so the arm behind it shows, with a
  ``label`` child;
* ``/tcp`` and ``/camera`` (optical frame, with ``/camera/frustum``);
* ``/objects/<instance>`` (ground truth of the simulated world) with ``box``,
  ``tag<k>`` (textured quad) and ``label`` children;
* ``/frames/<instance>/{pre_grasp,grasp,post_grasp}``: the taught TCP poses
  of a task object, drawn at the instance's current pose;
* ``/frames/<target>/<object type>/{pre_place,place,post_place}``: where the
  taught placement puts an object of that type on the target instance;
* ``/memory/<instance>``: the scene memory's last known pose, a ghost box
  shown when the instance is out of view, fading with age (red when lost);
* ``/depth/points``: the latest depth frame's coloured point cloud (a camera that
  delivers depth), in world coordinates.

Frames come from the scene memory when one is given (what the robot
believes), else from the world (the cell's initial poses). ``update()`` sends
a node's pose only when it changed, so a static scene costs no traffic.
"""

from __future__ import annotations

import logging
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import viser

from pbd import geometry
from pbd.cell.interfaces import Cell, TrueObject
from pbd.dsl.objects import ObjectType
from pbd.geometry import Matrix
from pbd.motion.scene import Body
from pbd.motion.shapes import Box, Cylinder
from pbd.view.poses import to_viser
from pbd.view.tags import tag_image
from pbd.view.urdf_shapes import LinkShape, finger_axes, load_link_shapes, load_mesh

GRASP_KEYS = ("pre_grasp", "grasp", "post_grasp")
PLACE_KEYS = ("pre_place", "place", "post_place")
FRESH_S = 1.0
"""An instance seen within this many seconds counts as in view: no ghost."""
FADE_S = 30.0
"""Ghost opacity halves roughly every ``FADE_S * ln 2`` seconds of age."""

OBSTACLE_RGB = (150, 158, 170)
OBSTACLE_OPACITY = 0.45
"""Obstacles are a neutral grey-blue, see-through: they are context, and the arm or an
object behind a wall must still show."""

log = logging.getLogger(__name__)
CLOUD = "/depth/points"
CLOUD_POINT_M = 0.003
"""Drawn size of a point, m (a 640x480 frame at stride 4 is 19 200 points)."""

FRESH_RGB = (255, 190, 40)
STALE_RGB = (150, 150, 150)
_PALETTE = [(90, 140, 200), (200, 140, 60), (110, 170, 110), (170, 110, 170), (200, 90, 90)]


class Memory(Protocol):
    """What the viewer reads of a scene memory (``pbd.perception.SceneMemory``).

    A protocol, so ``pbd.view`` needs no import of perception (architecture).
    """

    def instances(self) -> list[Any]: ...


@dataclass(frozen=True)
class Instance:
    """Where an object instance is (or is believed to be)."""

    instance_id: str
    object_type: str
    pose: Matrix


def type_color(object_type: str) -> tuple[int, int, int]:
    """A stable colour per object type (same in every run and process)."""
    return _PALETTE[zlib.crc32(object_type.encode()) % len(_PALETTE)]


def ghost_style(age_s: float, lost: bool) -> tuple[bool, float, tuple[int, int, int]]:
    """(visible, opacity, colour) of a memory ghost ``age_s`` seconds after it was seen."""
    if not lost and age_s < FRESH_S:
        return False, 0.0, (255, 190, 40)
    opacity = round(max(0.12, 0.6 * math.exp(-age_s / FADE_S)), 2)
    if lost:
        return True, opacity, (220, 60, 60)
    fade = min(1.0, age_s / (4 * FADE_S))
    r, g, b = (int(a + (z - a) * fade) for a, z in zip(FRESH_RGB, STALE_RGB, strict=True))
    return True, opacity, (r, g, b)


FrameTable = dict[str, list[tuple[str, Matrix]]]
"""object type -> (node name suffix, instance_T_frame) of every frame drawn on its instances."""


def frame_table(objects: Mapping[str, ObjectType]) -> FrameTable:
    """The taught frames to draw on each type's instances, as matrices (built once)."""
    table: FrameTable = {}
    for name, otype in objects.items():
        if otype.grasp is not None:
            g = otype.grasp
            poses = (g.pre_grasp, g.grasp, g.post_grasp)
            table.setdefault(name, []).extend(
                (key, p.matrix()) for key, p in zip(GRASP_KEYS, poses, strict=True)
            )
        for target, place in otype.place_on.items():
            poses = (place.pre_place, place.place, place.post_place)
            table.setdefault(target, []).extend(
                (f"{name}/{key}", p.matrix()) for key, p in zip(PLACE_KEYS, poses, strict=True)
            )
    return table


def grasp_frames(instances: Iterable[Instance], table: FrameTable) -> dict[str, Matrix]:
    """World poses of every taught grasp and place frame, by scene node name."""
    out: dict[str, Matrix] = {}
    for inst in instances:
        for suffix, local in table.get(inst.object_type, ()):
            out[f"/frames/{inst.instance_id}/{suffix}"] = inst.pose @ local
    return out


class _Poser:
    """Sends a node's pose only when it changed (viser sends every assignment)."""

    def __init__(self) -> None:
        self._last: dict[str, Matrix] = {}

    def set(self, name: str, handle: viser.SceneNodeHandle, pose: Matrix) -> None:
        last = self._last.get(name)
        if last is not None and float(np.abs(last - pose).max()) <= 1e-6:
            return
        self._last[name] = pose.copy()
        handle.wxyz, handle.position = to_viser(pose)

    def forget(self, name: str) -> None:
        self._last.pop(name, None)


class CellScene:
    """Builds the scene of one cell in a viser server and keeps it up to date."""

    def __init__(
        self,
        server: viser.ViserServer,
        cell: Cell,
        *,
        objects: Mapping[str, ObjectType],
        urdf: Path | None = None,
        obstacles: Sequence[Body] = (),
    ) -> None:
        """``obstacles``: the static bodies of the cell's scene model (world poses; a
        box's or cylinder's pose is its centre), drawn once: they never move. Only
        bodies of kind ``obstacle`` are drawn here: the table and the objects have
        their own nodes."""
        self.server = server
        self.cell = cell
        self.objects = objects
        self.obstacles = [b for b in obstacles if b.kind == "obstacle"]
        self._shapes: list[LinkShape] = load_link_shapes(urdf) if urdf is not None else []
        joints = cell.arm.model.joint_names
        self._fingers = finger_axes(urdf, joints) if urdf is not None else {}
        self._poser = _Poser()
        self._links: dict[str, viser.SceneNodeHandle] = {}
        self._object_nodes: dict[str, viser.SceneNodeHandle] = {}
        self._frames: dict[str, viser.SceneNodeHandle] = {}
        self._ghosts: dict[str, viser.BoxHandle] = {}
        self._ghost_style: dict[str, tuple] = {}
        self._tcp: viser.FrameHandle | None = None
        self._camera: viser.FrameHandle | None = None
        self._cloud: Any = None
        self._build()

    @property
    def objects(self) -> dict[str, ObjectType]:
        """Types whose taught frames are drawn; assigning rebuilds the frame table."""
        return self._objects_types

    @objects.setter
    def objects(self, objects: Mapping[str, ObjectType]) -> None:
        self._objects_types = dict(objects)
        self._table = frame_table(self._objects_types)

    # -- building -----------------------------------------------------------------
    def _build(self) -> None:
        scene = self.server.scene
        table = self.cell.table
        scene.add_box(
            "/table",
            color=(205, 190, 165),
            dimensions=(table.size_x, table.size_y, 0.02),
            position=(table.center_x, table.center_y, -0.01),
        )
        for body in self.obstacles:
            self._build_obstacle(body)
        self._build_robot()
        self._tcp = scene.add_frame("/tcp", axes_length=0.08, axes_radius=0.004)
        self._camera = scene.add_frame("/camera", axes_length=0.05, axes_radius=0.003)
        view = self.cell.camera.model
        scene.add_camera_frustum(
            "/camera/frustum",
            fov=2.0 * math.atan(view.height / (2.0 * view.fy)),
            aspect=view.width / view.height,
            scale=0.06,
            thickness=0.002,
            color=(40, 40, 160),
        )
        for obj in self._true_objects():
            self._build_object(obj.instance_id, obj.object_type, obj.size, obj.tags)

    def _build_robot(self) -> None:
        scene = self.server.scene
        links = self.cell.arm.model.link_poses(self.cell.arm.state().q)
        for link in links:
            self._links[link] = scene.add_frame(f"/robot/{link}", show_axes=False)
        for i, shape in enumerate(self._shapes):
            if shape.link not in links:
                continue
            name = f"/robot/{shape.link}/shape{i}"
            wxyz, position = to_viser(shape.link_T_shape)
            color = tuple(int(255 * c) for c in shape.color)
            if shape.kind == "box":
                scene.add_box(name, color=color, dimensions=shape.size, wxyz=wxyz,
                              position=position)  # fmt: skip
            elif shape.kind == "cylinder":
                scene.add_cylinder(name, radius=shape.size[0], height=shape.size[1], color=color,
                                   wxyz=wxyz, position=position)  # fmt: skip
            else:
                scene.add_icosphere(name, radius=shape.size[0], color=color, position=position)
        if not self._shapes:  # no URDF geometry: a sphere at every link origin
            for link in links:
                scene.add_icosphere(f"/robot/{link}/shape0", radius=0.03, color=(200, 200, 200))

    def _build_obstacle(self, body: Body) -> None:
        """One obstacle at its world pose; a mesh that does not load is logged, not drawn
        (``pbd validate`` reports it with its location)."""
        scene = self.server.scene
        name = f"/obstacles/{body.name}"
        wxyz, position = to_viser(body.pose)
        style = {"color": OBSTACLE_RGB, "opacity": OBSTACLE_OPACITY, "wxyz": wxyz,
                 "position": position}  # fmt: skip
        shape = body.shape
        if isinstance(shape, Box):
            scene.add_box(name, dimensions=shape.size, **style)
        elif isinstance(shape, Cylinder):
            scene.add_cylinder(name, radius=shape.radius, height=shape.length, **style)
        else:
            try:
                vertices, faces = load_mesh(shape.path, shape.scale)
            except ValueError as problem:
                log.warning("obstacle %s not drawn: %s", body.name, problem)
                return
            scene.add_mesh_simple(name, vertices, faces, side="double", **style)
        scene.add_label(f"{name}/label", body.name)

    def _build_object(self, instance_id: str, object_type: str, size, tags) -> None:
        scene = self.server.scene
        base = f"/objects/{instance_id}"
        self._object_nodes[instance_id] = scene.add_frame(base, show_axes=False)
        scene.add_box(f"{base}/box", color=type_color(object_type), dimensions=tuple(size),
                      position=(0.0, 0.0, size[2] / 2))  # fmt: skip
        for k, tag in enumerate(tags):
            image, ratio = tag_image(tag.family, tag.tag_id)
            lift = geometry.transform(translation=(0.0, 0.0, 0.0008))
            wxyz, position = to_viser(tag.object_T_tag @ lift)
            width = tag.size * ratio
            scene.add_image(f"{base}/tag{k}", image, render_width=width, render_height=width,
                            wxyz=wxyz, position=position)  # fmt: skip
        ids = ", ".join(str(t.tag_id) for t in tags)
        scene.add_label(f"{base}/label", f"{instance_id} (tag {ids})",
                        position=(0.0, 0.0, size[2] + 0.02))  # fmt: skip

    # -- updating -----------------------------------------------------------------
    def update(self, memory: Memory | None = None) -> None:
        """Move every node to the cell's current state (and the memory's belief)."""
        arm = self.cell.arm
        half_opening = self.cell.gripper.status().width_m / 2.0
        for link, pose in arm.model.link_poses(arm.state().q).items():
            handle = self._links.get(link)
            if handle is None:
                continue
            world = arm.world_T_base @ pose
            axis = self._fingers.get(link)
            if axis is not None:  # locked at 0 by the controller: open as the gripper is
                world = world @ geometry.transform(translation=axis * half_opening)
            self._poser.set(f"/robot/{link}", handle, world)
        self._poser.set("/tcp", self._tcp, arm.tcp_pose())
        self._poser.set("/camera", self._camera, self.cell.camera.pose())
        truth = self._true_objects()
        for obj in truth:
            self._poser.set(f"/objects/{obj.instance_id}", self._object_nodes[obj.instance_id],
                            obj.pose)  # fmt: skip
        if memory is None:
            believed = [Instance(o.instance_id, o.object_type, o.pose) for o in truth]
        else:
            estimates = memory.instances()
            believed = [Instance(e.instance_id, e.object_type, e.pose) for e in estimates]
            self._update_ghosts(estimates)
        self._update_frames(grasp_frames(believed, self._table))

    def _update_frames(self, frames: dict[str, Matrix]) -> None:
        scene = self.server.scene
        for name in [n for n in self._frames if n not in frames]:
            self._frames.pop(name).remove()
            self._poser.forget(name)
        for name, pose in frames.items():
            handle = self._frames.get(name)
            if handle is None:
                handle = scene.add_frame(name, axes_length=0.035, axes_radius=0.0025,
                                         origin_radius=0.004)  # fmt: skip
                self._frames[name] = handle
            self._poser.set(name, handle, pose)

    def _update_ghosts(self, estimates) -> None:
        scene = self.server.scene
        now = self.cell.clock.now()
        for est in estimates:
            name = f"/memory/{est.instance_id}"
            handle = self._ghosts.get(est.instance_id)
            if handle is None:
                size = self._size_of(est.object_type)
                handle = scene.add_box(name, color=(255, 190, 40), dimensions=tuple(size),
                                       opacity=0.5, visible=False)  # fmt: skip
                self._ghosts[est.instance_id] = handle
            center = est.pose @ geometry.transform(translation=(0, 0, handle.dimensions[2] / 2))
            self._poser.set(name, handle, center)
            style = ghost_style(0.0 if est.held else est.age(now), est.lost)
            if self._ghost_style.get(est.instance_id) != style:
                self._ghost_style[est.instance_id] = style
                handle.visible, handle.opacity, handle.color = style

    def _true_objects(self) -> list[TrueObject]:
        """What the simulator says is there (nothing on a real cell: the memory shows it)."""
        truth = self.cell.truth
        return truth.objects() if truth is not None else []

    def _size_of(self, object_type: str) -> tuple[float, float, float]:
        otype = self._objects_types.get(object_type)
        if otype is None:
            return (0.05, 0.05, 0.05)
        d = otype.dimensions
        return (d.x, d.y, d.z)

    def show_cloud(self, points: np.ndarray, grey: np.ndarray) -> None:
        """``/depth/points``: the latest depth frame's world points, in their grey (world
        coordinates: a top-level node, not under the moving ``/camera``)."""
        colors = np.repeat(np.asarray(grey, np.uint8)[:, None], 3, axis=1)
        points = np.asarray(points, np.float32)
        if self._cloud is None:
            self._cloud = self.server.scene.add_point_cloud(
                CLOUD, points, colors, point_size=CLOUD_POINT_M, precision="float32"
            )
        else:
            self._cloud.points, self._cloud.colors = points, colors

    # -- queries ------------------------------------------------------------------
    def node_names(self) -> list[str]:
        """Every node of the server's scene graph, sorted."""
        return sorted(self.server.scene._handle_from_node_name)
