"""A teach session as ROS 2 topics: what :class:`~pbd.ros2.cell_bridge.CellBridge`
publishes of the cell and the scene memory, with the session's taught frames, and
every operator event on ``/pbd/events`` (``{"time", "kind", "message"}``).

The taught frames (``world`` -> ``taught/<name>``, docs/ros2.md): each keyframe
captured so far (``taught/pre_grasp`` ... ``taught/post_place``: the TCP pose it was
captured at), the object being taught (``taught/object``: its pose the grasp
keyframes are taken against) and the place target (``taught/target``: its pose the
place keyframes are taken against). The bridge reads the session through
:class:`TeachView` (``pbd.teach.session.TeachSession`` has all of it), so this package
stays free of ``pbd.teach``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from pbd.geometry import Matrix
from pbd.ros2.cell_bridge import CellBridge, Cloud
from pbd.ros2.node import Node
from pbd.ros2.tf import Stamp

if TYPE_CHECKING:
    from pbd.motion.scene import Body


class _Keyframe(Protocol):
    world_T_tcp: Matrix


class TeachView(Protocol):
    """What the bridge reads of a teach session."""

    cell: Any

    @property
    def memory(self) -> Any: ...

    @property
    def keyframes(self) -> Mapping[str, _Keyframe]: ...

    @property
    def grasp_object_pose(self) -> Matrix | None: ...

    @property
    def place_target_pose(self) -> Matrix | None: ...

    @property
    def listeners(self) -> list[Callable[[Any], None]]: ...

    @property
    def tick_listeners(self) -> list[Callable[[Any], None]]: ...


def taught_frames(session: TeachView) -> dict[str, Matrix]:
    """The session's taught frames in world, by name (without the ``taught/`` prefix)."""
    frames = {name: kf.world_T_tcp for name, kf in session.keyframes.items()}
    if session.grasp_object_pose is not None:
        frames["object"] = session.grasp_object_pose
    if session.place_target_pose is not None:
        frames["target"] = session.place_target_pose
    return frames


class TeachBridge:
    """Publishes one teach session: it listens to the session's events and ticks."""

    def __init__(
        self,
        node: Node,
        session: TeachView,
        *,
        obstacles: Sequence[Body] = (),
        joint_states: bool = True,
        stamp: Stamp = time.time,
        cloud: Callable[[], Cloud | None] | None = None,
    ) -> None:
        """``obstacles``: the cell's static bodies, published once as ``obstacle/<name>``
        frames and markers; the caller builds them (``pbd.cell.cell_file.static_bodies``),
        so this package reads no cell file. ``cloud``: the latest depth frame's points
        (:class:`~pbd.ros2.cell_bridge.CellBridge`)."""
        self.node = node
        self.session = session
        self.cell_bridge = CellBridge(
            node,
            session.cell,
            session.memory,
            joint_states=joint_states,
            stamp=stamp,
            obstacles=obstacles,
            cloud=cloud,
        )
        session.listeners.append(self.cell_bridge.publish_event)
        session.tick_listeners.append(lambda _session: self.update())

    def update(self) -> None:
        """Joint states, TF (the taught frames among it) and the objects."""
        self.cell_bridge.update(taught_frames(self.session))
