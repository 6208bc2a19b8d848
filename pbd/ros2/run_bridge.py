"""A run as ROS 2 topics: what :class:`~pbd.ros2.cell_bridge.CellBridge` publishes of
the cell and the scene memory, with the running steps' target frames as the taught
frames, every run event on ``/pbd/events`` and the tree on ``/pbd/tree``
(std_msgs/String, latched: the tree with each node's status, when it changes).

The bridge knows the run only through :class:`RunView` (the engine satisfies it), so
this package stays free of the task language and the tree.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from pbd.geometry import Matrix
from pbd.ros2 import qos
from pbd.ros2.cell_bridge import CellBridge, Cloud
from pbd.ros2.msgs import String
from pbd.ros2.node import Node
from pbd.ros2.tf import WORLD, Stamp, TfBroadcaster, stamped

if TYPE_CHECKING:
    from pbd.motion.scene import Body

__all__ = ["WORLD", "RunBridge", "RunView", "TfBroadcaster", "stamped"]
"""``WORLD``, ``TfBroadcaster`` and ``stamped`` stay importable from here
(``benchmarks/ros2.py`` does); they live in :mod:`pbd.ros2.tf`."""


class RunView(Protocol):
    """What the bridge reads of a run (``pbd.bt.engine.Engine`` has all of it)."""

    cell: Any
    memory: Any

    def subscribe(self, listener: Callable[[Any], None]) -> None: ...

    def ascii_tree(self) -> str: ...

    def target_frames(self) -> dict[str, Matrix]: ...


class RunBridge:
    """Publishes one run; call :meth:`update` after each tick (the CLI does)."""

    def __init__(
        self,
        node: Node,
        run: RunView,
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
        self.run = run
        self.cell_bridge = CellBridge(
            node,
            run.cell,
            run.memory,
            joint_states=joint_states,
            stamp=stamp,
            obstacles=obstacles,
            cloud=cloud,
        )
        self._tree = node.publisher("/pbd/tree", String, qos.latched())
        self._last_tree = ""
        run.subscribe(self.cell_bridge.publish_event)

    def event_subscribers(self) -> int:
        """Subscriptions matched with ``/pbd/events`` so far."""
        return self.cell_bridge.event_subscribers()

    def update(self) -> None:
        """Joint states, TF (the running steps' targets among it), objects, the tree."""
        self.cell_bridge.update(self.run.target_frames())
        tree = self.run.ascii_tree()
        if tree != self._last_tree:
            self._last_tree = tree
            self._tree.publish(String(tree))
