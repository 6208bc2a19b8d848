"""The viewer's run panel in-process: which controls apply when, the tree and camera
panels following a run, placements in the status, and the controls' pairing rule
(clicks over viser's real wire protocol)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbd.auth import SessionSecret
from pbd.bt.engine import Engine
from pbd.operator import Command, Question, RunState
from pbd.view.run_controls import enabled
from pbd.view.run_panel import KNOWN_RGB

from .conftest import make_viewer
from .wire import WireClient, wait_for

SORTING, SORTING_CELL = "sort_parts.json", "cells/sim_sorting.json"


def test_only_the_controls_that_apply_are_enabled() -> None:
    q = Question("/steps/0", "Confirm operator", "Ready?")

    def on(status: str, question: Question | None = None) -> set[str]:
        return {c.value for c in Command if enabled(c, status, question)}

    assert on("ready") == {"start", "stop"}
    assert on("running") == {"pause", "stop"}
    assert on("running", q) == {"yes", "no", "pause", "stop"}
    assert on("paused", q) == {"resume", "stop"}
    assert on("success") == on("failure") == on("stopped") == set()


def test_tree_camera_and_placements_follow_the_run(examples: Path) -> None:
    engine = Engine.load(examples / SORTING, examples / SORTING_CELL, auto_confirm=True)
    viewer = make_viewer(examples, engine)
    viewer.attach_engine(engine)
    try:
        perceived = lambda: any(  # noqa: E731
            r.pointer == "/steps/3" and r.status == "success" for r in engine.records()
        )
        while not perceived():
            engine.tick()
        viewer.update()
        panel = viewer.run_panel
        caption = panel.caption.content
        assert caption == "5 tag(s): bin_a#121, bin_b#122, part_a#101, part_a#102, part_b#111"
        green = np.all(panel.image.image == np.array(KNOWN_RGB, np.uint8), axis=-1)
        assert green.sum() > 200  # the tags' outlines
        tree = panel.tree.content.splitlines()
        assert "✔   <Perceive> Perceive part_a, part_b, bin_a, bin_b  @/steps/3" in tree
        assert any(line.startswith("▶   [for-each] ForEach part_a") for line in tree)
        while not engine.ctx.placements:
            engine.tick()
        viewer.update()
        status = viewer._status_md.content
        error_mm = engine.ctx.placements[0].error_m * 1000
        assert f"| {engine.ctx.placements[0].object} | {error_mm:.2f} mm |" in status
    finally:
        viewer.stop()
        engine.close()


def test_only_a_paired_browser_can_press_the_run_controls(examples: Path) -> None:
    secret = SessionSecret.generate()
    viewer = make_viewer(examples, secret=secret)
    state = RunState("ready", None)
    intruder = WireClient(viewer.port)
    owner = WireClient(viewer.port, f"/?token={secret.token}")
    try:
        start = viewer.controls.buttons[Command.START]._impl.uuid
        intruder.click(start)
        assert wait_for(lambda: viewer.access.refused >= 1)
        assert viewer.poll(state) == []
        owner.click(start)
        pressed: list = []
        assert wait_for(lambda: pressed.extend(viewer.poll(state)) or bool(pressed))
        assert [(r.command, r.by) for r in pressed] == [(Command.START, "viewer")]
    finally:
        intruder.close()
        owner.close()
        viewer.stop()
