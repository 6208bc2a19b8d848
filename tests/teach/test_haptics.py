"""Contact and pressure rendered on the haptic controller (simulator on a pty) while teaching."""

from __future__ import annotations

import time

import numpy as np

from pbd.devices.haptic import HapticController
from pbd.devices.sim.haptic import HapticSimulator
from pbd.teach.haptics import HapticFeedback
from pbd.teach.session import TeachSession
from pbd.teach.sources import ScriptSource

from .helpers import EXAMPLES, sim_cell, tray_demo


def test_contact_is_felt_while_the_grasp_holds_and_stops_after():
    sim = HapticSimulator()
    url = sim.serve("pty")
    cell, objects = sim_cell(EXAMPLES)
    try:
        with HapticController(url) as controller:
            script = tray_demo(cell)
            source = ScriptSource(script.lines, cell.clock.now)
            session = TeachSession(cell, objects, source)  # no library: nothing saved
            feedback = HapticFeedback(controller)
            feedback.attach(session)
            felt = []

            def watch(s):
                if s.grip is not None and feedback.last is not None:
                    felt.append(feedback.last.intensity)

            session.tick_listeners.append(watch)
            released = False
            while not source.finished:
                session.tick()
                if session.actions and session.actions[-1].kind == "place":
                    released = True
                    break
            assert released
            # while holding: cues streamed, intensity from the pressure vs fragility
            assert len(felt) > 20 and max(felt) > 0.3
            deadline = time.monotonic() + 2.0
            while sim.stream_updates < feedback.sent and time.monotonic() < deadline:
                time.sleep(0.01)
            assert sim.stream_updates == feedback.sent > 20
            for _ in range(20):
                session.tick()
            assert feedback.last is None
            assert not np.any(sim.amplitudes())
            assert feedback.errors == 0
    finally:
        cell.close()
        sim.stop()
