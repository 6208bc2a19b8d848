"""Object permanence through pixels: the sim camera, the real detector and the memory."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import invert, transform
from pbd.perception import (
    Perceiver,
    SceneEvent,
    SceneMemory,
    SimCameraSource,
    SimScene,
    SimTable,
    TagTable,
    expected_visible,
)

from .scenes import TOP, box, look_down, mount


class Cell:
    """Just enough of a sim cell: a mutable scene, an in-hand camera pose and a clock."""

    def __init__(self, objects):
        self.objects = dict(objects)
        self.camera_pose = look_down(0.0, 0.0, 0.45)
        self.t = 0.0

    def scene(self) -> SimScene:
        return SimScene(table=SimTable(), objects=list(self.objects.values()))

    def clock(self) -> float:
        self.t += 0.1
        return self.t


@pytest.fixture
def world(camera, sim):
    cell = Cell({"tray#1": box(1, -0.05, 0.0, 0.3), "tray#2": box(2, 0.06, 0.02, -1.0)})
    source = SimCameraSource(sim, cell.scene, lambda: cell.camera_pose, cell.clock)
    table = TagTable([mount(1, "tray#1"), mount(2, "tray#2")])
    events: list[SceneEvent] = []
    memory = SceneMemory(on_event=events.append)
    perceiver = Perceiver(camera, table)

    def look(at_pose=None):
        if at_pose is not None:
            cell.camera_pose = at_pose
        image, stamp = source.read()
        priors = {e.instance_id: e.pose for e in memory.instances()}
        result = perceiver.perceive(image, cell.camera_pose, stamp, priors)
        memory.update(result.observations, stamp)
        seen = {o.instance_id for o in result.observations}
        expected = expected_visible(camera, cell.camera_pose, table, memory.instances())
        memory.mark_not_seen([i for i in expected if i not in seen], stamp)
        return result

    return cell, memory, events, look


def test_out_of_view_objects_keep_their_last_pose_and_come_back(world):
    cell, memory, events, look = world
    look()
    assert [e.kind for e in events] == ["appeared", "appeared"]
    before = memory.get("tray#1").pose
    look(look_down(0.8, 0.5, 0.45))  # nothing in view
    est = memory.get("tray#1")
    assert est.pose == pytest.approx(before) and not est.lost and est.age(cell.t) > 0.0
    # Move towards the last known pose, look, and the estimate is fresh again.
    target = memory.get("tray#1").pose
    look(look_down(target[0, 3], target[1, 3], 0.3))
    est = memory.get("tray#1")
    assert est.age(cell.t) == pytest.approx(0.0) and est.seen_count == 2
    true_tag = cell.objects["tray#1"].world_T_object @ TOP
    assert np.linalg.norm((est.pose @ TOP)[:3, 3] - true_tag[:3, 3]) < 3e-4


def test_a_moved_object_is_believed_after_confirmation(world):
    cell, memory, events, look = world
    look()
    old = memory.get("tray#1").pose.copy()
    cell.objects["tray#1"] = box(1, -0.11, -0.03, 0.3)  # someone moved it by ~7 cm
    look()
    assert memory.get("tray#1").pose == pytest.approx(old)  # an outlier, not yet believed
    look()
    new = memory.get("tray#1").pose
    assert np.linalg.norm(new[:3, 3] - cell.objects["tray#1"].world_T_object[:3, 3]) < 1e-3
    assert [e.kind for e in events if e.instance_id == "tray#1"] == ["appeared", "moved"]


def test_an_object_that_is_not_where_it_was_is_reported_lost(world):
    cell, memory, events, look = world
    look()
    del cell.objects["tray#2"]
    last = memory.get("tray#2").pose
    look(look_down(last[0, 3], last[1, 3], 0.35))
    assert not memory.get("tray#2").lost  # one miss lowers confidence only
    look()
    est = memory.get("tray#2")
    assert est.lost and est.pose == pytest.approx(last)
    assert events[-1].kind == "lost" and events[-1].instance_id == "tray#2"
    assert not memory.get("tray#1").lost


def test_held_object_moves_with_the_tcp_and_is_found_where_it_was_placed(world):
    cell, memory, events, look = world
    look()
    world_T_tcp = memory.get("tray#2").pose @ transform(None, (0.0, 0.0, 0.04))
    tcp_T_object = invert(world_T_tcp) @ memory.get("tray#2").pose
    memory.attach("tray#2", tcp_T_object)
    # Carry it: the sim moves the box with the gripper; the memory follows the TCP.
    for x in np.linspace(0.06, 0.15, 4):
        world_T_tcp = transform(None, (x, 0.02, 0.07))
        true_pose = world_T_tcp @ tcp_T_object
        obj = cell.objects["tray#2"]
        cell.objects["tray#2"] = type(obj)(obj.size_xyz, true_pose, obj.tags)
        memory.update_held(world_T_tcp, cell.t)
        assert memory.get("tray#2").pose == pytest.approx(true_pose)
        look()  # the in-hand camera may see it: sightings do not tear it off the TCP
        assert memory.get("tray#2").pose == pytest.approx(true_pose)
    placed = transform(None, (0.15, 0.02, 0.0))
    cell.objects["tray#2"] = type(obj)(obj.size_xyz, placed, obj.tags)
    memory.detach("tray#2", placed, cell.t)
    n_events = len(events)
    look()
    est = memory.get("tray#2")
    assert np.linalg.norm(est.pose[:3, 3] - placed[:3, 3]) < 1e-3  # no jump: believed at once
    assert all(e.kind != "moved" for e in events[n_events:])
