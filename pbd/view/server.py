"""The live viewer: one viser server showing one cell, its task and its run.

``ViewerServer`` composes the scene graph (:mod:`pbd.view.scene`), the
run's controls (:mod:`pbd.view.run_controls`: an operator input of the
engine), the run's status, tree and camera panels (:mod:`pbd.view.status`,
:mod:`pbd.view.run_panel`), the virtual handheld
controller (:mod:`pbd.view.teleop`) and the frame editor
(:mod:`pbd.view.editor_panel`). It binds 127.0.0.1 unless told otherwise:
the page can move the robot, move frames and save files, so exposing it is a
decision. Given a ``secret`` (the CLI makes one for any other address), only
browsers paired with it may act (:mod:`pbd.view.access`); viewing stays open.

Threading: ``update()`` may be called from the engine's loop thread (at
~30 Hz of wall time); viser's own threads run the GUI callbacks. Nothing
here blocks on the browser.
"""

from __future__ import annotations

import contextlib
import io
import logging
import socket
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import viser

from pbd.auth import SessionSecret, is_loopback
from pbd.cell.interfaces import Cell
from pbd.dsl.objects import ObjectType
from pbd.dsl.workspace import ObjectDef, ResolvedTask
from pbd.geometry import Matrix
from pbd.motion.scene import Body
from pbd.operator import OperatorRequest, RunState
from pbd.perception.depth import frame_cloud
from pbd.view.access import ViewerAccess, pairing_url
from pbd.view.editor_panel import FrameEditorPanel
from pbd.view.frame_editor import FrameEditor
from pbd.view.run_controls import RunControls
from pbd.view.run_panel import RunPanel
from pbd.view.scene import CellScene, Memory
from pbd.view.status import TreeStatus
from pbd.view.teleop import GizmoTeleopSource

log = logging.getLogger(__name__)
CLOUD_PERIOD_S = 0.5
"""Wall seconds between point clouds sent (a 640x480 cloud at stride 4 is 230 kB)."""

__all__ = ["QuietHandshakes", "ViewerServer", "check_bindable", "is_loopback"]


class QuietHandshakes(logging.Filter):
    """Turn websockets' "opening handshake failed" into a debug record.

    A browser opens speculative connections and closes some before sending a
    request; websockets logs each as an error with a traceback, which would land
    in the terminal of ``pbd run --view``. Nothing failed on the viewer's side.
    (viser filters these out too, but only once it has served its first HTTP
    request: the first page load's connections come before.)
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() == "opening handshake failed":
            record.levelno, record.levelname = logging.DEBUG, "DEBUG"
            record.exc_info = record.exc_text = None
        return True


def check_bindable(host: str) -> None:
    """Raise OSError if no socket can be bound on ``host`` (viser would retry forever)."""
    for family, kind, proto, _, address in socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM):
        with socket.socket(family, kind, proto) as probe:
            probe.bind(address)
            return


class ViewerServer:
    """A browser view of a cell; start() serves it, update() refreshes it."""

    def __init__(
        self,
        cell: Cell,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        objects: Mapping[str, ObjectDef] | None = None,
        task: ResolvedTask | None = None,
        urdf: Path | None = None,
        obstacles: Sequence[Body] = (),
        clock: Callable[[], float] = time.monotonic,
        refresh_hz: float = 30.0,
        secret: SessionSecret | None = None,
    ) -> None:
        """``obstacles``: the cell's static bodies (``pbd.cell.cell_file.static_bodies``,
        the motion scene's own), handed in so the view draws the geometry the planner and
        the guard check against, not a copy read from the cell file again here."""
        self.cell = cell
        self.access = ViewerAccess(secret)
        self.host = host
        self.port = port
        self.task = task
        self.urdf = urdf
        self.obstacles = list(obstacles)
        self.clock = clock
        self.refresh_period = 1.0 / refresh_hz
        self._next_refresh = -float("inf")
        self._defs: dict[str, ObjectDef] = dict(objects or {})
        if task is not None:
            self._defs.update(task.objects)
        self.status = TreeStatus(task=task.task.name if task is not None else "")
        self.memory: Memory | None = None
        self.server: viser.ViserServer | None = None
        self.scene: CellScene | None = None
        self.teleop: GizmoTeleopSource | None = None
        self.editor: FrameEditorPanel | None = None
        self.controls: RunControls | None = None
        self.run_panel: RunPanel | None = None
        self.engine: Any = None
        self._status_md: Any = None
        self._status_version = -1
        self._notes_md: Any = None
        self._notes = ""
        self._next_cloud = -float("inf")

    # -- lifecycle ------------------------------------------------------------------
    def start(self) -> None:
        """Bind, build the scene and the panels; returns at once (viser serves in threads).

        Raises OSError when ``host`` cannot be bound (not an address of this machine).
        """
        if self.server is not None:
            return
        check_bindable(self.host)
        handshakes = logging.getLogger("websockets.server")
        if not any(isinstance(f, QuietHandshakes) for f in handshakes.filters):
            handshakes.addFilter(QuietHandshakes())
        if not is_loopback(self.host):
            log.info("viewer bound to %s (not loopback): reachable from other hosts", self.host)
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner on stdout
            server = viser.ViserServer(host=self.host, port=self.port, verbose=False,
                                       label="pbd")  # fmt: skip
        self.server = server
        self.port = server.get_port()
        self.access.attach(server)
        table = self.cell.table
        server.initial_camera.position = (table.center_x + 0.95, table.center_y - 0.85, 0.75)
        server.initial_camera.look_at = (table.center_x - 0.15, table.center_y, 0.15)
        self.scene = CellScene(server, self.cell, objects=self._frame_types(), urdf=self.urdf,
                               obstacles=self.obstacles)  # fmt: skip
        self.controls = RunControls(server, self.access)
        with server.gui.add_folder("Run status"):
            self._status_md = server.gui.add_markdown(self.status.markdown())
        self.run_panel = RunPanel(server, self.clock)
        self.teleop = GizmoTeleopSource(server, initial_pose=self.cell.arm.tcp_pose(),
                                        clock=self.clock, access=self.access)  # fmt: skip
        self.editor = FrameEditorPanel(server, FrameEditor(self._defs), self._locate,
                                       on_saved=self._frame_saved, access=self.access)  # fmt: skip
        self.update()
        log.info("viewer serving %s", self.url)

    def stop(self) -> None:
        """Close the server (idempotent)."""
        if self.server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                self.server.stop()
            self.server = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    @property
    def pairing_url(self) -> str:
        """The URL that opens the page paired (the plain URL when no pairing is required)."""
        secret = self.access.secret
        return self.url if secret is None else pairing_url(self.url, secret)

    # -- the run --------------------------------------------------------------------
    def attach_engine(self, engine: Any) -> None:
        """Follow a ``pbd.bt.engine.Engine``: its events, scene memory and task frames.

        The engine's loop (or any thread) then calls :meth:`update` at ~30 Hz.
        """
        engine.subscribe(self.status)
        engine.add_operator(self)
        engine.eyes.watch(self._on_frame)
        self.engine = engine
        self.memory = engine.memory
        if self.task is None:
            self.task = engine.task
            self._defs.update(engine.task.objects)
            if self.scene is not None:
                self.scene.objects = self._frame_types()
            if self.editor is not None:
                self.editor.editor.objects.update(engine.task.objects)
                self.editor.refresh_frames()
        if self.server is not None:
            self.update()

    def update(self) -> None:
        """Refresh the robot, objects, frames, memory ghosts and tree panel (cheap)."""
        if self.scene is None:
            return
        self.scene.update(self.memory)
        engine = self.engine
        if engine is not None:
            self.controls.refresh(engine.status, engine.question)
            self.run_panel.update(engine.tree_rows())
        if self.status.version != self._status_version:
            self._status_version = self.status.version
            self._status_md.content = self.status.markdown()

    @property
    def notes(self) -> str:
        """The notes panel's text (see :meth:`show_notes`)."""
        return self._notes

    def show_notes(self, title: str, lines: Sequence[str]) -> None:
        """A panel of plain lines a session keeps current (``pbd teach``: where the hand
        is, what is missing); unchanged text is not sent again."""
        text = "\n".join(lines)
        if self.server is None or text == self._notes:
            return
        self._notes = text
        body = "```\n" + text + "\n```"
        if self._notes_md is None:
            with self.server.gui.add_folder(title):
                self._notes_md = self.server.gui.add_markdown(body)
        else:
            self._notes_md.content = body

    def update_if_due(self) -> bool:
        """``update()`` if a refresh period (wall clock) has passed; call it after every tick.

        A simulated run ticks far faster than a browser redraws; this keeps the
        viewer's cost to ~30 refreshes per second of wall time whatever the tick rate.
        """
        now = self.clock()
        if now < self._next_refresh:
            return False
        # fixed rate, but no burst to catch up after a stall
        self._next_refresh += self.refresh_period
        if self._next_refresh <= now:
            self._next_refresh = now + self.refresh_period
        self.update()
        return True

    def poll(self, state: RunState) -> list[OperatorRequest]:
        """The Run controls' clicks since the last poll: the viewer is an operator input
        (:class:`pbd.operator.OperatorInput`) of the engine it is attached to."""
        return [] if self.controls is None else list(self.controls.poll(state))

    def _on_frame(self, image: Any, result: Any) -> None:
        if self.run_panel is not None:
            self.run_panel.on_frame(image, result)
        now = self.clock()
        if self.scene is None or now < self._next_cloud:
            return
        frame = getattr(getattr(self.engine, "eyes", None), "last_frame", None)
        cloud = frame_cloud(frame, self.cell.camera.model)
        if cloud is not None:
            self._next_cloud = now + CLOUD_PERIOD_S
            self.scene.show_cloud(cloud.points, cloud.grey)

    def node_names(self) -> list[str]:
        """Every node of the scene graph (for tests and integrators)."""
        return [] if self.scene is None else self.scene.node_names()

    # -- internals ------------------------------------------------------------------
    def _frame_types(self) -> dict[str, ObjectType]:
        """Types whose taught frames are drawn: the task's, else every known type."""
        names = self.task.objects.keys() if self.task is not None else self._defs.keys()
        return {n: self._defs[n].type for n in names if n in self._defs}

    def _locate(self, object_type: str) -> Matrix | None:
        if self.memory is not None:
            for est in self.memory.instances():
                if est.object_type == object_type:
                    return est.pose
            return None
        truth = self.cell.truth
        for obj in sorted(truth.objects() if truth else [], key=lambda o: o.instance_id):
            if obj.object_type == object_type:
                return obj.pose
        return None

    def _frame_saved(self, name: str, otype: ObjectType) -> None:
        if name in self._defs:
            self._defs[name] = ObjectDef(otype, self._defs[name].file, self._defs[name].pointer)
        if self.scene is not None:
            self.scene.objects = self._frame_types()
