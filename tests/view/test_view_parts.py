"""The viewer's pure parts: URDF primitives, poses, tag images, ghosts and the tree panel."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pbd import geometry
from pbd.bt.context import Event
from pbd.control.robot import builtin_urdf_path
from pbd.view.poses import from_viser, to_viser
from pbd.view.scene import Instance, frame_table, ghost_style, grasp_frames
from pbd.view.status import TreeStatus
from pbd.view.tags import tag_image
from pbd.view.urdf_shapes import load_link_shapes, rpy_matrix


def test_panda_urdf_primitives() -> None:
    shapes = load_link_shapes(builtin_urdf_path("panda"))
    assert len(shapes) == 11
    base = shapes[0]
    assert (base.link, base.kind, base.size) == ("panda_link0", "cylinder", (0.08, 0.14))
    np.testing.assert_allclose(base.link_T_shape[:3, 3], (0, 0, 0.07))
    hand = next(s for s in shapes if s.link == "panda_hand")
    assert hand.kind == "box" and hand.size == (0.05, 0.2, 0.06)
    assert hand.color == pytest.approx((0.92, 0.92, 0.92))
    link2 = next(s for s in shapes if s.link == "panda_link2")
    # rpy = (pi/2, 0, 0): the cylinder's axis (z) points along -y of the link
    np.testing.assert_allclose(link2.link_T_shape[:3, 2], (0, -1, 0), atol=1e-12)


def test_rpy_is_urdf_fixed_axis_order() -> None:
    r = rpy_matrix(0.1, 0.2, 0.3)
    expected = (
        geometry.axis_angle((0, 0, 1), 0.3)
        @ geometry.axis_angle((0, 1, 0), 0.2)
        @ geometry.axis_angle((1, 0, 0), 0.1)
    )
    np.testing.assert_allclose(r, expected)


def test_viser_pose_round_trip_puts_w_first() -> None:
    pose = geometry.transform(geometry.axis_angle((0, 0, 1), math.pi / 2), (1.0, 2.0, 3.0))
    wxyz, position = to_viser(pose)
    assert wxyz == pytest.approx((math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)))
    assert position == (1.0, 2.0, 3.0)
    np.testing.assert_allclose(from_viser(wxyz, position), pose, atol=1e-12)


def test_tag_image_has_the_white_ring_and_the_code() -> None:
    image, ratio = tag_image("tag36h11", 1)
    assert image.shape == (80, 80, 3) and ratio == pytest.approx(10 / 8)
    assert np.all(image[:8] == 255) and np.all(image[8:16, 8:72] == 0)  # ring, black border
    inner = image[16:64, 16:64]
    assert 0 < (inner == 0).mean() < 1  # the code's bits
    assert not np.array_equal(tag_image("tag36h11", 2)[0], image)
    plain, _ = tag_image("tagStandard41h12", 5)
    assert np.all(plain[8:-8, 8:-8] == 0)  # no OpenCV dictionary: a black square


def test_ghosts_fade_with_age_and_turn_red_when_lost() -> None:
    assert ghost_style(0.2, lost=False)[0] is False  # in view: no ghost
    visible, young, colour_young = ghost_style(2.0, lost=False)
    _, old, colour_old = ghost_style(120.0, lost=False)
    assert visible and young > old >= 0.12
    assert colour_young != colour_old
    assert ghost_style(0.0, lost=True)[2] == (220, 60, 60)


def test_grasp_and_place_frames_follow_the_instance(tmp_path) -> None:
    from pathlib import Path

    from pbd.view.frame_editor import object_defs

    defs = object_defs(Path(__file__).resolve().parents[2] / "examples/cells/sim_panda.json")
    types = {n: d.type for n, d in defs.items()}
    pose = geometry.transform(geometry.axis_angle((0, 0, 1), 0.7), (0.4, 0.1, 0.0))
    frames = grasp_frames(
        [Instance("wafer_tray#4", "wafer_tray", pose), Instance("stack_plate#20", "stack_plate",
                                                                pose)],
        frame_table(types),
    )  # fmt: skip
    g = types["wafer_tray"].grasp
    np.testing.assert_allclose(frames["/frames/wafer_tray#4/grasp"], pose @ g.grasp.matrix())
    place = types["wafer_tray"].place_on["stack_plate"].place.matrix()
    np.testing.assert_allclose(frames["/frames/stack_plate#20/wafer_tray/place"], pose @ place)
    assert "/frames/stack_plate#20/grasp" not in frames  # the plate has no grasp


def test_tree_status_counts_steps() -> None:
    status = TreeStatus()
    for event in (
        Event("run_started", 0.0, label="demo"),
        Event("step_started", 0.1, "/steps/0", "home"),
        Event("step_succeeded", 0.5, "/steps/0", "home"),
        Event("step_started", 0.6, "/steps/1", "grasp tray"),
        Event("step_failed", 0.9, "/steps/1", "grasp tray", "no stable closure"),
        Event("step_retried", 0.9, "/steps/1", "grasp tray"),
        Event("step_started", 1.0, "/steps/1", "grasp tray"),
    ):
        status(event)
    assert status.current_step() == "grasp tray (/steps/1)"
    assert (status.successes, status.failures, status.retries) == (1, 1, 1)
    text = status.markdown()
    assert "demo" in text and "no stable closure" in text
    version = status.version
    status(Event("run_finished", 2.0, label="demo", message="failure"))
    assert status.version > version and status.run == "failure" and status.current_step() == ""


def test_finger_axes_are_the_grippers_prismatic_joints() -> None:
    from pbd.control.robot import RobotModel
    from pbd.view.urdf_shapes import finger_axes

    arm = RobotModel.builtin("panda").joint_names
    axes = finger_axes(builtin_urdf_path("panda"), arm)
    assert set(axes) == {"panda_leftfinger", "panda_rightfinger"}
    np.testing.assert_allclose(axes["panda_leftfinger"], (0, 1, 0))
    np.testing.assert_allclose(axes["panda_rightfinger"], (0, -1, 0))
    assert finger_axes(builtin_urdf_path("ur5e"), RobotModel.builtin("ur5e").joint_names) == {}
