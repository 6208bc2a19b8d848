"""The clearance geometry: exact where it claims to be, a lower bound where it says so.

Two brute forces keep the separating-axis test honest: sampled points of one
box against the exact point-to-box distance of the other (an upper bound of
the distance), and the support functions of both boxes along thousands of
directions (the signed clearance is the largest gap along any direction).
Coal's GJK/EPA, where installed (it comes with Pinocchio), is the exact peer.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from pbd import geometry
from pbd.cell.clearance import (
    CONTACT_ALLOWANCE,
    FRANKA_HAND,
    RESTING_TOLERANCE,
    TABLE,
    Box,
    Held,
    Obstacle,
    Query,
    box_gaps,
    closed_width,
    interpolate,
    object_box,
    resting_on,
    sweep_fractions,
)

FLIP = geometry.axis_angle((1, 0, 0), math.pi)
"""A TCP looking straight down (z into the table), as the examples grasp."""
TABLE_TOP = Obstacle.table(1.2, 1.0, 0.45, 0.0)


def _gap(a: Box, b: Box) -> float:
    """The signed clearance of two boxes through the vectorised test."""
    return float(
        box_gaps(
            a.pose[None, None, :3, :3],
            a.pose[None, None, :3, 3],
            np.array([a.size]) / 2,
            b.pose[None, :3, :3],
            b.pose[None, :3, 3],
            np.array([b.size]) / 2,
        )[0, 0, 0]
    )


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return geometry.quat_to_matrix(*q)


def _random_box(rng: np.random.Generator, spread: float) -> Box:
    size = tuple(rng.uniform(0.01, 0.12, size=3))
    return Box(size, geometry.transform(_random_rotation(rng), rng.uniform(-spread, spread, 3)))


def _vertices(box: Box) -> np.ndarray:
    half = np.array(box.size) / 2
    corners = np.array(list(itertools.product((-1, 1), repeat=3))) * half
    return corners @ box.pose[:3, :3].T + box.pose[:3, 3]


def _point_distance(box: Box, points: np.ndarray) -> np.ndarray:
    """Exact signed distance of points to a box (negative inside: minus the depth)."""
    local = (points - box.pose[:3, 3]) @ box.pose[:3, :3]
    q = np.abs(local) - np.array(box.size) / 2
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def _sample_points(box: Box, n: int = 9) -> np.ndarray:
    ticks = np.linspace(-0.5, 0.5, n)
    grid = np.array(list(itertools.product(ticks, repeat=3))) * np.array(box.size)
    return grid @ box.pose[:3, :3].T + box.pose[:3, 3]


def _directions(n: int = 20000) -> np.ndarray:
    """Nearly uniform unit vectors (a Fibonacci sphere)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


def _largest_directional_gap(a: Box, b: Box, directions: np.ndarray) -> float:
    """max over u of (min over A of x.u - max over B of x.u): the signed clearance, sampled."""
    pa, pb = _vertices(a) @ directions.T, _vertices(b) @ directions.T
    return float(np.max(pa.min(axis=0) - pb.max(axis=0)))


# -- the box test ---------------------------------------------------------------------------


def test_aligned_boxes_apart_face_to_face_give_the_exact_distance() -> None:
    a = Box((0.1, 0.1, 0.1), geometry.transform(None, (0.0, 0.0, 0.0)))
    b = Box((0.1, 0.2, 0.1), geometry.transform(None, (0.13, 0.05, 0.0)))
    assert _gap(a, b) == pytest.approx(0.03)


def test_aligned_boxes_overlapping_give_the_exact_penetration_depth() -> None:
    a = Box((0.1, 0.1, 0.1), geometry.transform(None, (0.0, 0.0, 0.0)))
    b = Box((0.1, 0.1, 0.1), geometry.transform(None, (0.09, 0.02, 0.0)))
    assert _gap(a, b) == pytest.approx(-0.01)


def test_corner_to_corner_the_clearance_is_a_lower_bound_of_the_distance() -> None:
    a = Box((0.1, 0.1, 0.1), np.eye(4))
    b = Box((0.1, 0.1, 0.1), geometry.transform(None, (0.12, 0.12, 0.12)))
    assert _gap(a, b) == pytest.approx(0.02)  # the true distance is 0.02 * sqrt(3)


@pytest.mark.parametrize("seed", range(40))
def test_random_boxes_agree_with_both_brute_forces(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = _random_box(rng, 0.08), _random_box(rng, 0.08)
    gap = _gap(a, b)
    directional = _largest_directional_gap(a, b, _directions())
    point_min = min(
        _point_distance(b, _sample_points(a)).min(), _point_distance(a, _sample_points(b)).min()
    )
    if gap < 0.0:  # exact: no direction separates them by more, and sampling gets close
        assert gap >= directional - 1e-9
        assert gap == pytest.approx(directional, abs=2e-3)
    else:  # a lower bound of the distance, which sampled points bound from above
        assert gap <= point_min + 1e-9
    if point_min < -1e-9:  # a sampled point inside the other box: they do overlap
        assert gap < 0.0


@pytest.mark.parametrize("seed", range(40))
def test_moving_a_box_by_less_than_the_depth_never_separates_it(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    depth = 0.0
    while depth <= 0.0:  # draw until the boxes overlap
        a, b = _random_box(rng, 0.03), _random_box(rng, 0.03)
        depth = -_gap(a, b)
    for u in _directions(200):
        moved = Box(a.size, geometry.transform(a.pose[:3, :3], a.pose[:3, 3] + 0.99 * depth * u))
        assert _gap(moved, b) < 0.0


def _coal_signed_distance(coal, a: Box, b: Box) -> float:
    shapes = [
        (coal.Box(*box.size), coal.Transform3s(box.pose[:3, :3], box.pose[:3, 3])) for box in (a, b)
    ]
    return coal.distance(*shapes[0], *shapes[1], coal.DistanceRequest(), coal.DistanceResult())


def test_random_boxes_agree_with_coal_gjk_and_epa() -> None:
    """Coal (the FCL successor Pinocchio ships) computes exact distances and depths."""
    coal = pytest.importorskip("coal")
    overlapping = 0
    for seed in range(300):
        rng = np.random.default_rng(1000 + seed)
        a, b = _random_box(rng, 0.08), _random_box(rng, 0.08)
        gap, exact = _gap(a, b), _coal_signed_distance(coal, a, b)
        if gap < 0.0:
            overlapping += 1
            assert gap == pytest.approx(exact, abs=1e-7)
        else:
            assert exact / math.sqrt(3) - 1e-9 <= gap <= exact + 1e-9
    assert 30 < overlapping < 270  # both branches exercised


def test_parallel_edges_do_not_make_a_spurious_axis() -> None:
    a = Box((0.1, 0.1, 0.1), np.eye(4))
    b = Box((0.1, 0.1, 0.1), geometry.transform(geometry.axis_angle((0, 0, 1), 1e-9), (0.2, 0, 0)))
    assert _gap(a, b) == pytest.approx(0.1)


# -- the gripper, the held object and the rules ------------------------------------------------


def _looking_down_at(x: float, y: float, z: float) -> np.ndarray:
    return geometry.transform(FLIP, (x, y, z))


def test_the_fingers_straddle_a_box_at_the_opening_width_with_the_exact_gap() -> None:
    box = Obstacle.object("part#1", (0.03, 0.05, 0.04), np.eye(4))  # 50 mm across y
    query = Query([box])
    tcp = _looking_down_at(0.0, 0.0, 0.02)
    assert query.clearance(tcp, 0.07).min_m == pytest.approx(0.01)  # 10 mm each side
    assert query.clearance(tcp, 0.04).min_m == pytest.approx(-0.005)
    hit = query.clearance(tcp, 0.04)
    assert hit.collides and hit.part == "gripper" and hit.obstacle == "part#1"


def test_the_grasped_object_may_be_touched_by_the_fingers_within_the_allowance() -> None:
    box = Obstacle.object("part#1", (0.03, 0.05, 0.04), np.eye(4))
    tcp = _looking_down_at(0.0, 0.0, 0.02)
    grasping = Query([box], grasping="part#1")
    pressing = 0.05 - 2 * 0.9 * CONTACT_ALLOWANCE
    assert not grasping.clearance(tcp, pressing).collides
    assert grasping.clearance(tcp, 0.05 - 2 * 1.1 * CONTACT_ALLOWANCE).collides
    assert Query([box]).clearance(tcp, pressing).collides  # not for a box it does not grasp


def test_the_hand_body_gets_no_allowance_on_the_grasped_object() -> None:
    box = Obstacle.object("part#1", (0.03, 0.05, 0.04), np.eye(4))
    hand_low = FRANKA_HAND.flange_to_tcp - FRANKA_HAND.hand[2]  # TCP to the hand's face
    tcp = _looking_down_at(0.0, 0.0, 0.04 - hand_low - 0.0005)  # hand 0.5 mm into the top
    c = Query([box], grasping="part#1").clearance(tcp, 0.07)
    assert c.collides and c.min_m == pytest.approx(-0.0005)


def _held_tray() -> Held:
    """A 120 x 60 x 25 mm tray held at its mid-height, as the examples teach it."""
    return Held("tray#1", (0.12, 0.06, 0.025), geometry.invert(_looking_down_at(0, 0, 0.0125)))


def test_a_held_object_below_the_table_is_as_deep_as_its_bottom() -> None:
    tcp = _looking_down_at(0.4, 0.0, 0.0125 - 0.05)  # tray bottom 50 mm under the top
    c = Query([TABLE_TOP], held=_held_tray(), support=TABLE).clearance(tcp, 0.06)
    assert c.collides and c.part == "tray#1" and c.obstacle == TABLE
    assert c.min_m == pytest.approx(-0.05)
    assert c.describe() == "tray#1 would be 50.0 mm inside the table"


def test_a_held_object_may_rest_on_its_support_within_the_tolerance_only() -> None:
    held = _held_tray()
    resting = Query([TABLE_TOP], held=held, support=TABLE)
    loose = Query([TABLE_TOP], held=held)
    for depth, allowed in ((0.0, True), (0.9 * RESTING_TOLERANCE, True), (0.003, False)):
        tcp = _looking_down_at(0.4, 0.0, 0.0125 - depth)
        assert resting.clearance(tcp, 0.06).collides is not allowed
    assert loose.clearance(_looking_down_at(0.4, 0.0, 0.0125 - 0.001), 0.06).collides
    assert resting.clearance(_looking_down_at(0.4, 0.0, 0.0125), 0.06).describe() == (
        "tray#1 would touch the table"
    )
    fingertips_low = _looking_down_at(0.4, 0.0, 0.01)  # they reach 9.5 mm past the TCP
    assert Query([TABLE_TOP]).clearance(fingertips_low, 0.06).describe() == (
        "the gripper would be 0.5 mm clear of the table"
    )


def test_a_held_object_inside_another_objects_footprint_collides() -> None:
    plate = Obstacle.object("plate#20", (0.22, 0.1, 0.01), geometry.transform(None, (0.4, 0.18, 0)))
    tcp = _looking_down_at(0.4, 0.18, 0.0125)  # "on the table", but the plate is there
    c = Query([TABLE_TOP, plate], held=_held_tray(), support=TABLE).clearance(tcp, 0.06)
    assert c.obstacle == "plate#20" and c.min_m == pytest.approx(-0.01)


def test_ignored_obstacles_are_not_checked() -> None:
    box = Obstacle.object("part#1", (0.1, 0.1, 0.1), np.eye(4))
    tcp = _looking_down_at(0.0, 0.0, 0.05)
    assert Query([box]).clearance(tcp, 0.02).collides
    assert Query([box], ignore={"part#1"}).clearance(tcp, 0.02).min_m == math.inf


def test_the_table_is_only_under_its_rectangle() -> None:
    beyond = _looking_down_at(1.2, 0.0, -0.02)  # past the table's edge at x = 1.05
    assert not Query([TABLE_TOP]).clearance(beyond, 0.08).collides


# -- swept segments ------------------------------------------------------------------------------


def test_a_sweep_catches_an_obstacle_between_two_clear_poses() -> None:
    wall = Obstacle.object("wall#1", (0.01, 0.4, 0.3), geometry.transform(None, (0.5, 0.0, 0.1)))
    start, goal = _looking_down_at(0.3, 0.0, 0.2), _looking_down_at(0.7, 0.0, 0.2)
    query = Query([wall])
    assert not query.clearance(start, 0.08).collides
    assert not query.clearance(goal, 0.08).collides
    c = query.swept(start, goal, 0.08)
    assert c.collides and c.obstacle == "wall#1" and 0.3 < c.at < 0.7


def test_no_corner_of_the_gripper_or_its_load_moves_more_than_a_step_between_samples() -> None:
    start = _looking_down_at(0.3, 0.0, 0.2)
    goal = geometry.transform(FLIP @ geometry.axis_angle((0, 0, 1), 1.0), (0.4, 0.05, 0.1))
    query = Query([TABLE_TOP], held=_held_tray())
    reach = query.reach(0.06)
    poses = interpolate(start, goal, sweep_fractions(start, goal, reach))
    assert np.allclose(poses[0], start) and np.allclose(poses[-1], goal)
    boxes = [*FRANKA_HAND.boxes(0.06), object_box(_held_tray().size, _held_tray().tcp_T_object)]
    corners = np.concatenate([_vertices(b) for b in boxes])  # in the TCP frame
    assert np.linalg.norm(corners, axis=1).max() <= reach + 1e-12
    world = np.einsum("sij,cj->sci", poses[:, :3, :3], corners) + poses[:, None, :3, 3]
    moved = np.linalg.norm(np.diff(world, axis=0), axis=-1)
    assert moved.max() <= 0.002 + 1e-9
    assert moved.max() > 0.0015  # and not needlessly finer


def test_interpolation_turns_about_one_axis_even_by_half_a_turn() -> None:
    start = np.eye(4)
    goal = geometry.transform(geometry.axis_angle((0, 1, 0), math.pi), (0.1, 0, 0))
    middle = interpolate(start, goal, np.array([0.5]))[0]
    assert geometry.rotation_angle(np.eye(3), middle[:3, :3]) == pytest.approx(math.pi / 2)
    assert np.allclose(middle[:3, :3] @ middle[:3, :3], goal[:3, :3])
    assert np.allclose(middle[:3, 3], (0.05, 0, 0))


# -- helpers -------------------------------------------------------------------------------------


def test_closed_width_is_the_objects_extent_across_the_fingers() -> None:
    yawed = geometry.transform(geometry.axis_angle((0, 0, 1), math.pi / 2))
    assert closed_width((0.12, 0.06, 0.025), np.eye(4)) == pytest.approx(0.06)
    assert closed_width((0.12, 0.06, 0.025), yawed) == pytest.approx(0.12)


def test_resting_on_finds_the_highest_top_face_under_the_bottom() -> None:
    plate = Obstacle.object("plate#20", (0.22, 0.1, 0.01), geometry.transform(None, (0.4, 0.18, 0)))
    on_plate = geometry.transform(None, (0.45, 0.2, 0.0105))
    assert resting_on((0.12, 0.06, 0.025), on_plate, [TABLE_TOP, plate]) == "plate#20"
    on_table = geometry.transform(None, (0.2, -0.2, 0.0))
    assert resting_on((0.12, 0.06, 0.025), on_table, [TABLE_TOP, plate]) == TABLE
    floating = geometry.transform(None, (0.2, -0.2, 0.05))
    assert resting_on((0.12, 0.06, 0.025), floating, [TABLE_TOP, plate]) is None
