"""Scene memory: permanence, outlier jumps, confidence, lost, held objects, events."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.geometry import axis_angle, transform
from pbd.perception import ObjectObservation, SceneEvent, SceneMemory


def obs(x: float, stamp: float, instance: str = "tray#1", yaw: float = 0.0) -> ObjectObservation:
    return ObjectObservation(
        instance, "wafer_tray", transform(axis_angle([0, 0, 1], yaw), (x, 0.2, 0.0)), stamp, (3,)
    )


@pytest.fixture
def events() -> list[SceneEvent]:
    return []


@pytest.fixture
def memory(events: list[SceneEvent]) -> SceneMemory:
    return SceneMemory(on_event=events.append, lost_after_s=30.0)


def test_first_observation_appears_and_is_remembered(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    est = memory.get("tray#1")
    assert est is not None and est.seen_count == 1 and not est.held and not est.lost
    assert est.pose[0, 3] == pytest.approx(0.1)
    assert [e.kind for e in events] == ["appeared"]
    assert memory.get("tray#2") is None


def test_permanence_returns_last_pose_and_its_age(memory):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([], now=12.0)  # out of view for 11 s
    est = memory.get("tray#1")
    assert est.pose[0, 3] == pytest.approx(0.1)
    assert est.age(12.0) == pytest.approx(11.0)
    assert not est.lost


def test_small_move_is_believed_at_once(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([obs(0.11, 2.0)], now=2.0)  # 10 mm < 20 mm threshold
    est = memory.get("tray#1")
    assert est.pose[0, 3] == pytest.approx(0.11)
    assert est.seen_count == 2 and est.confidence > 0.5
    assert [e.kind for e in events] == ["appeared", "moved"]


def test_noise_below_the_move_event_threshold_raises_no_event(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([obs(0.1004, 2.0)], now=2.0)
    assert [e.kind for e in events] == ["appeared"]


def test_outlier_jump_is_not_believed_until_confirmed(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([obs(0.3, 2.0)], now=2.0)
    assert memory.get("tray#1").pose[0, 3] == pytest.approx(0.1)
    memory.update([obs(0.3005, 3.0)], now=3.0)  # second consistent sighting: believed
    assert memory.get("tray#1").pose[0, 3] == pytest.approx(0.3005)
    assert [e.kind for e in events] == ["appeared", "moved"]


def test_inconsistent_outliers_never_confirm_each_other(memory):
    memory.update([obs(0.1, 1.0)], now=1.0)
    for i, x in enumerate((0.3, 0.5, 0.7, 0.9)):
        memory.update([obs(x, 2.0 + i)], now=2.0 + i)
    assert memory.get("tray#1").pose[0, 3] == pytest.approx(0.1)


def test_rotation_jump_counts_as_outlier(memory):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([obs(0.1, 2.0, yaw=0.5)], now=2.0)
    assert memory.get("tray#1").pose[:3, :3] == pytest.approx(np.eye(3))


def test_a_good_sighting_clears_a_pending_jump(memory):
    mem = SceneMemory(confirmations=2)
    mem.update([obs(0.1, 1.0)], now=1.0)
    mem.update([obs(0.3, 2.0)], now=2.0)
    mem.update([obs(0.1, 3.0)], now=3.0)
    mem.update([obs(0.3, 4.0)], now=4.0)  # would have confirmed without the reset
    assert mem.get("tray#1").pose[0, 3] == pytest.approx(0.1)


def test_expected_but_unseen_object_loses_confidence_then_is_lost(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    c0 = memory.get("tray#1").confidence
    memory.mark_not_seen(["tray#1"], now=2.0)
    assert memory.get("tray#1").confidence < c0
    memory.mark_not_seen(["tray#1"], now=3.0)
    est = memory.get("tray#1")
    assert est.lost and est.pose[0, 3] == pytest.approx(0.1)  # still queryable
    assert [e.kind for e in events] == ["appeared", "lost"]
    memory.mark_not_seen(["tray#1"], now=4.0)
    assert [e.kind for e in events].count("lost") == 1


def test_lost_object_seen_elsewhere_reappears_without_confirmation(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([], now=40.0)  # unseen longer than lost_after_s
    assert memory.get("tray#1").lost
    memory.update([obs(0.5, 41.0)], now=41.0)
    est = memory.get("tray#1")
    assert not est.lost and est.pose[0, 3] == pytest.approx(0.5)
    assert [e.kind for e in events] == ["appeared", "lost", "appeared"]


def test_held_object_moves_with_the_tcp_and_ignores_sightings(memory, events):
    memory.update([obs(0.1, 1.0)], now=1.0)
    world_T_tcp = transform(None, (0.1, 0.2, 0.15))
    tcp_T_object = np.linalg.inv(world_T_tcp) @ memory.get("tray#1").pose
    memory.attach("tray#1", tcp_T_object)
    moved_tcp = transform(axis_angle([0, 0, 1], 0.4), (0.4, -0.1, 0.3))
    memory.update_held(moved_tcp, now=2.0)
    est = memory.get("tray#1")
    assert est.held
    assert est.pose == pytest.approx(moved_tcp @ tcp_T_object)
    memory.update([obs(0.1, 2.5)], now=2.5)  # e.g. a stale sighting of the old spot
    assert memory.get("tray#1").pose == pytest.approx(moved_tcp @ tcp_T_object)
    memory.mark_not_seen(["tray#1"], now=3.0)
    memory.update([], now=100.0)
    assert not memory.get("tray#1").lost
    placed = transform(None, (0.4, -0.1, 0.0))
    memory.detach("tray#1", placed, now=4.0)
    est = memory.get("tray#1")
    assert not est.held and est.pose == pytest.approx(placed) and est.pose_stamp == 4.0
    assert events[-1].kind == "moved" and events[-1].stamp == 4.0


def test_a_held_object_is_where_the_grasp_put_it_in_the_hand_however_the_arm_moved(memory):
    """Its world pose is carried with the TCP of the last update; an arm that moved on
    since (a real one, within a tick) still holds it where it was grasped."""
    memory.update([obs(0.1, 1.0)], now=1.0)
    world_T_tcp = transform(None, (0.1, 0.2, 0.15))
    tcp_T_object = np.linalg.inv(world_T_tcp) @ memory.get("tray#1").pose
    memory.attach("tray#1", tcp_T_object)
    memory.update_held(world_T_tcp, now=2.0)
    moved_on = transform(None, (0.1, 0.2, 0.158))  # 8 mm further up, not yet updated
    est = memory.get("tray#1")
    assert est.tcp_T_object(moved_on) == pytest.approx(tcp_T_object)
    assert np.linalg.inv(moved_on) @ est.pose != pytest.approx(tcp_T_object)
    memory.detach("tray#1", transform(None, (0.4, 0.0, 0.0)), now=3.0)
    placed = memory.get("tray#1")
    assert placed.in_hand is None
    assert placed.tcp_T_object(moved_on) == pytest.approx(np.linalg.inv(moved_on) @ placed.pose)


def test_instances_are_filtered_by_type_and_sorted(memory):
    memory.update(
        [
            obs(0.1, 1.0, "tray#2"),
            obs(0.2, 1.0, "tray#1"),
            ObjectObservation("cup#1", "cup", np.eye(4), 1.0),
        ],
        now=1.0,
    )
    assert [e.instance_id for e in memory.instances()] == ["cup#1", "tray#1", "tray#2"]
    assert [e.instance_id for e in memory.instances("wafer_tray")] == ["tray#1", "tray#2"]
    memory.forget("cup#1")
    assert memory.get("cup#1") is None


def test_attach_unknown_instance_is_an_error(memory):
    with pytest.raises(KeyError, match="tray#9"):
        memory.attach("tray#9", np.eye(4))


def test_confirmations_must_be_positive():
    with pytest.raises(ValueError):
        SceneMemory(confirmations=0)


def test_by_default_age_alone_never_loses_an_object():
    memory = SceneMemory()
    memory.update([obs(0.1, 1.0)], now=1.0)
    memory.update([], now=1e6)
    assert not memory.get("tray#1").lost
