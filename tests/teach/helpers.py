"""Scripted demonstrations: TCP waypoints -> the controller poses a person would make."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from examples_copy import copy_examples_to

from pbd import geometry
from pbd.bt.engine import load_cell
from pbd.cell.registry import open_cell
from pbd.teach.sources import ScriptLine

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def copy_examples(tmp: Path) -> Path:
    """A private copy of the examples (tests write into the object library)."""
    dst = tmp / "examples"
    copy_examples_to(dst)
    return dst


def sim_cell(examples: Path, name: str = "sim_panda"):
    cell_path = examples / "cells" / f"{name}.json"
    cell_file, objects, _ = load_cell(cell_path)
    return open_cell(cell_file, objects, cell_path.parent), objects


class DemoScript:
    """Builds a teleoperation script that drives the TCP through world poses.

    The controller starts at identity when the clutch engages with the TCP at
    ``tcp0``; the clutch maps controller motion onto the TCP one to one, so
    the controller pose for a TCP pose ``T`` is (p_T - p0, R_T R0^T).
    """

    def __init__(self, tcp0: np.ndarray, rate_hz: float = 50.0) -> None:
        self.tcp0 = np.array(tcp0)
        self.dev = np.eye(4)
        self.lines: list[ScriptLine] = []
        self.t = 0.0
        self.dt = 1.0 / rate_hz
        self.engaged = False
        self.emit()

    def device_for(self, tcp: np.ndarray) -> np.ndarray:
        d = np.eye(4)
        d[:3, 3] = tcp[:3, 3] - self.tcp0[:3, 3]
        d[:3, :3] = tcp[:3, :3] @ self.tcp0[:3, :3].T
        return d

    def emit(self, buttons: frozenset[str] = frozenset()) -> None:
        line = ScriptLine(round(self.t, 6), self.dev.copy(), None, self.engaged, buttons)
        self.lines.append(line)

    def clutch(self, engaged: bool) -> None:
        self.engaged = engaged
        self.emit()

    def wait(self, seconds: float) -> None:
        for _ in range(round(seconds / self.dt)):
            self.t += self.dt
            self.emit()

    def press(self, *buttons: str) -> None:
        self.t += self.dt
        self.emit(frozenset(buttons))

    def move_device(self, goal: np.ndarray, speed: float = 0.08) -> None:
        start = self.dev.copy()
        dist = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
        rel = goal[:3, :3] @ start[:3, :3].T
        angle = geometry.rotation_angle(np.eye(3), rel)
        n = max(1, int(np.ceil(max(dist / speed, angle / 0.5) / self.dt)))
        axis = None
        if angle > 1e-9:
            w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
            axis = w / np.linalg.norm(w)
        for k in range(1, n + 1):
            s = k / n
            self.dev = np.eye(4)
            self.dev[:3, 3] = start[:3, 3] + s * (goal[:3, 3] - start[:3, 3])
            rot = np.eye(3) if axis is None else geometry.axis_angle(axis, s * angle)
            self.dev[:3, :3] = rot @ start[:3, :3]
            self.t += self.dt
            self.emit()

    def move_tcp(self, tcp: np.ndarray, speed: float = 0.08, settle: float = 1.2) -> None:
        self.move_device(self.device_for(tcp), speed)
        self.wait(settle)

    def write(self, path: Path) -> Path:
        with path.open("w", encoding="utf-8") as f:
            for line in self.lines:
                x, y, z, w = geometry.matrix_to_quat(line.pose[:3, :3])
                p = line.pose[:3, 3]
                obj = {
                    "t": line.t,
                    "pose": {
                        "position": {"x": p[0], "y": p[1], "z": p[2]},
                        "orientation": {"x": x, "y": y, "z": z, "w": w},
                    },
                    "clutch": line.engaged,
                }
                if line.buttons:
                    obj["buttons"] = sorted(line.buttons)
                f.write(json.dumps(obj) + "\n")
        return path


DOWN = geometry.axis_angle((1.0, 0.0, 0.0), np.pi)
"""TCP z pointing down (the taught tray grasp's attitude)."""
SURVEY = geometry.transform(DOWN, (0.45, 0.05, 0.62))
TAUGHT_GRASP = {
    "pre_grasp": geometry.transform(DOWN, (0.0, 0.0, 0.09)),
    "grasp": geometry.transform(DOWN, (0.0, 0.0, 0.013)),
    "post_grasp": geometry.transform(DOWN, (0.0, 0.0, 0.08)),
}
"""object_T_tcp the scripted technician demonstrates (differs from the shipped file)."""
TAUGHT_PLACE = {
    "pre_place": geometry.transform(None, (0.0, 0.0, 0.07)),
    "place": geometry.transform(None, (0.0, 0.0, 0.01)),
    "post_place": geometry.transform(None, (0.0, 0.0, 0.07)),
}
"""target_T_object on the stack plate."""
LOOK_WHILE_CARRYING = (-0.1, 0.0, 0.2)
GLANCE = (0.0, 0.0, 0.35)
"""Where the technician's hand passes on the way to the part, from the target (world)."""
"""Where the scripted technician presses perceive while carrying: beside and above the
target (the world offset from it). The held tray fills the in-hand camera's view there,
as it did in the demonstration this reproduces."""


def tray_demo(
    cell, tray: str = "wafer_tray#1", plate: str = "stack_plate#20", *, place: bool = True
) -> DemoScript:
    """Survey, perceive, grasp the tray, place it on the plate, save (buttons by name)."""
    return pick_place_demo(cell, tray, plate, TAUGHT_GRASP, TAUGHT_PLACE if place else None)


def pick_place_demo(
    cell,
    instance: str,
    target: str,
    grasp: dict[str, np.ndarray],
    place: dict[str, np.ndarray] | None,
    *,
    close_wait: float = 1.0,
    survey: bool = True,
    look_while_carrying: bool = False,
) -> DemoScript:
    """Survey, perceive, grasp ``instance`` at the ``grasp`` frames (object_T_tcp), place
    it on ``target`` at the ``place`` frames (target_T_object; None: only lift), save.

    ``close_wait``: seconds between the close and the lift (the fingers close at 20 mm/s).
    ``survey=False``: no survey and no perceive, as people give a demonstration: a glance
    over the target on the way (``GLANCE`` above it), then straight to the part;
    ``look_while_carrying``: a perceive pressed beside the target while carrying.
    """
    script = DemoScript(cell.arm.tcp_pose())
    script.clutch(True)
    if survey:
        script.move_tcp(SURVEY, speed=0.12, settle=0.4)
        script.press("perceive")
    else:
        glance = geometry.transform(None, GLANCE) @ cell.truth.pose(target)
        script.move_tcp(geometry.transform(DOWN, glance[:3, 3]), speed=0.12, settle=0.4)
    obj = cell.truth.pose(instance)
    for name in ("pre_grasp", "grasp"):
        script.move_tcp(obj @ grasp[name], speed=0.1 if name == "pre_grasp" else 0.04)
        script.press(name)
    script.press("close")
    script.wait(close_wait)
    script.move_tcp(obj @ grasp["post_grasp"], speed=0.04)
    script.press("post_grasp")
    if place is None:
        script.press("save")
        script.wait(0.1)
        return script
    tcp_T_obj = geometry.invert(grasp["grasp"])
    world_T_target = cell.truth.pose(target)
    if look_while_carrying:
        beside = geometry.transform(None, LOOK_WHILE_CARRYING) @ world_T_target
        script.move_tcp(beside @ geometry.transform(None, (0.0, 0.0, 0.02)) @ tcp_T_obj, speed=0.1)
        script.press("perceive")
    for name in ("pre_place", "place"):
        speed = 0.1 if name == "pre_place" else 0.04
        script.move_tcp(world_T_target @ place[name] @ tcp_T_obj, speed=speed)
        script.press(name)
    script.press("open")
    script.wait(0.8)
    script.move_tcp(world_T_target @ place["post_place"] @ tcp_T_obj, speed=0.04)
    script.press("post_place")
    script.press("save")
    script.wait(0.1)
    return script


ASSISTED_KEYS = (
    (" ", "engaged"), ("b", "arrived"), ("1", "keyframe"), ("x", "arrived"), ("2", "keyframe"),
    ("c", "pressure"), ("b", "arrived"), ("3", "keyframe"), ("p", "perceive"),
    ("t", "arrived"), ("4", "keyframe"), ("x", "arrived"), ("5", "keyframe"), ("v", "open"),
    ("t", "arrived"), ("6", "keyframe"), ("S", "saved"),
)  # fmt: skip
"""Teaching one part from scratch with the assistive keys, and the event each key waits
for: clutch, above the part, pre-grasp, down to it, grasp, close (holding), up,
post-grasp, a perceive while carrying, above the target, pre-place, down onto it,
place, open, up, post-place, save."""


def press_keys(session, keyboard, keys, limit: float = 20.0) -> tuple[int, float]:
    """Press each key and tick until its event comes (at most ``limit`` s of cell time
    each); returns the presses and the robot time they took."""
    clock = session.cell.clock
    start = clock.now()
    heard: list = []
    session.listeners.append(heard.append)
    try:
        for key, event in keys:
            heard.clear()
            keyboard.handle_key(key)
            deadline = clock.now() + limit
            while not any(e.kind == event for e in heard):
                if clock.now() > deadline:
                    raise AssertionError(f"key {key!r}: no {event!r} event; {heard[-3:]}")
                session.tick()
    finally:
        session.listeners.remove(heard.append)
    return len(keys), clock.now() - start
