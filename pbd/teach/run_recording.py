"""``pbd run --record``: a task run as the same rosbag2 MCAP as a teach recording.

The streams of :class:`~pbd.teach.recorder.Recorder` (joints, TCP and
``/tf``, ``/tf_static``, gripper, camera frames, detections) every engine
tick, the tactile pressure while a Grasp watches it, and the run's events on
``/task/events`` (``pbd_msgs/msg/Event``: kind, step pointer, label,
message, data). The task and cell files are attachments. The file is closed
when the run finishes (success, failure or stop); until then it is kill -9 safe.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from pbd.bt.context import Event
from pbd.bt.engine import Engine
from pbd.teach.recorder import Recorder

EVENTS_TOPIC = "/task/events"


def record_run(
    engine: Engine,
    path: Path,
    *,
    files: Iterable[Path] = (),
    metadata: dict[str, str] | None = None,
) -> Recorder:
    """Record ``engine``'s run into ``path`` from now until it finishes."""
    rec = Recorder(path, metadata=metadata, files=files, library="pbd-run")
    cell = engine.cell
    names = list(cell.arm.model.joint_names)
    objects = engine.ctx.objects
    sizes = {n: (o.dimensions.x, o.dimensions.y, o.dimensions.z) for n, o in objects.items()}
    seen: dict[str, object] = {"observations": engine.eyes.last_observations}
    rec.write_base(cell)

    def sample(e: Engine) -> None:
        if rec.closed:
            return
        t = e.cell.clock.now()
        rec.sample_cell(e.cell, names, e.eyes)
        tactile = e.cell.tactile
        if tactile is not None and tactile.limit is not None:  # a Grasp watches the squeeze
            rec.write_pressure(t, tactile.pressure())
        if e.eyes.last_observations is not seen["observations"]:
            seen["observations"] = e.eyes.last_observations
            rec.write_detections(t, e.eyes.last_observations, sizes)

    def on_event(ev: Event) -> None:
        if rec.closed:
            return
        rec.write_event(
            ev.time, ev.kind, ev.message, topic=EVENTS_TOPIC, step=ev.pointer, label=ev.label,
            values=ev.data,
        )  # fmt: skip
        if ev.kind == "run_finished":
            sample(engine)
            rec.close()

    engine.tick_listeners.append(sample)
    engine.subscribe(on_event)
    return rec
