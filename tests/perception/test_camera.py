"""Camera model: calibration files (OpenCV, ROS), projection and its pixel-centre convention."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from pbd.geometry import transform
from pbd.perception import CalibrationError, CameraModel, load_camera

K = np.array([[610.5, 0.0, 321.2], [0.0, 612.25, 238.7], [0.0, 0.0, 1.0]])
D = np.array([0.11, -0.23, 0.001, -0.002, 0.05])

ROS_YAML = """image_width: 640
image_height: 480
camera_name: wrist
camera_matrix:
  rows: 3
  cols: 3
  data: [610.5, 0.0, 321.2, 0.0, 612.25, 238.7, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.11, -0.23, 0.001, -0.002, 0.05]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [610.5, 0.0, 321.2, 0.0, 0.0, 612.25, 238.7, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def _check(cam: CameraModel) -> None:
    assert (cam.width, cam.height) == (640, 480)
    assert cam.matrix == pytest.approx(K)
    assert np.array(cam.distortion) == pytest.approx(D)


def test_opencv_filestorage_yaml_and_json(tmp_path):
    for suffix in (".yaml", ".json"):
        path = tmp_path / f"calib{suffix}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", D.reshape(1, 5))
        fs.release()
        _check(load_camera(path))


def test_ros_camera_info_yaml(tmp_path):
    path = tmp_path / "wrist.yaml"
    path.write_text(ROS_YAML)
    _check(load_camera(path))


def test_ros_camera_info_message_json_with_hand_eye(tmp_path):
    mount = transform(None, (0.0, 0.05, 0.08))
    path = tmp_path / "info.json"
    path.write_text(
        json.dumps(
            {
                "width": 640,
                "height": 480,
                "k": K.ravel().tolist(),
                "d": D.tolist(),
                "distortion_model": "plumb_bob",
                "flange_T_camera": mount.tolist(),
            }
        )
    )
    cam = load_camera(path)
    _check(cam)
    assert cam.flange_T_camera == pytest.approx(mount)
    override = transform(None, (0.1, 0.0, 0.0))
    assert load_camera(path, flange_T_camera=override).flange_T_camera == pytest.approx(override)


def test_fisheye_and_broken_files_are_refused_with_the_file_name(tmp_path):
    fisheye = tmp_path / "fish.yaml"
    fisheye.write_text(ROS_YAML.replace("plumb_bob", "equidistant"))
    with pytest.raises(CalibrationError, match=r"fish\.yaml.*equidistant"):
        load_camera(fisheye)
    missing = tmp_path / "nok.json"
    missing.write_text(json.dumps({"width": 640, "height": 480}))
    with pytest.raises(CalibrationError, match=r"nok\.json.*camera_matrix"):
        load_camera(missing)
    with pytest.raises(CalibrationError, match="cannot read"):
        load_camera(tmp_path / "absent.yaml")
    garbage = tmp_path / "garbage.json"
    garbage.write_text("{not json")
    with pytest.raises(CalibrationError, match="garbage"):
        load_camera(garbage)


def test_ideal_camera_puts_the_principal_point_between_the_centre_pixels():
    cam = CameraModel.ideal(640, 480, np.deg2rad(60))
    assert (cam.cx, cam.cy) == (319.5, 239.5)
    # A ray along the optical axis lands on the image centre; the image spans -0.5..w-0.5.
    assert cam.project(np.array([[0.0, 0.0, 1.0]]))[0] == pytest.approx([319.5, 239.5])
    edge = np.array([[np.tan(np.deg2rad(30)), 0.0, 1.0]])
    assert cam.project(edge)[0, 0] == pytest.approx(639.5)


def test_projection_matches_opencv_and_undistortion_inverts_it():
    cam = CameraModel(640, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2], tuple(D))
    pts = np.array([[0.05, -0.03, 0.5], [-0.2, 0.1, 0.8], [0.0, 0.0, 1.0]])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    px = cam.project(pts)
    assert px == pytest.approx(ref.reshape(-1, 2))
    ideal = CameraModel(640, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2]).project(pts)
    assert cam.undistort_pixels(px) == pytest.approx(ideal, abs=1e-3)


def test_sees_and_world_pose_from_the_flange():
    mount = transform(None, (0.0, 0.0, 0.1))
    cam = CameraModel.ideal(640, 480, np.deg2rad(60), flange_T_camera=mount)
    assert cam.sees(np.array([0.0, 0.0, 0.5]))
    assert not cam.sees(np.array([0.0, 0.0, -0.5]))
    assert not cam.sees(np.array([1.0, 0.0, 0.5]))
    flange = transform(None, (1.0, 2.0, 3.0))
    assert cam.world_T_camera(flange)[:3, 3] == pytest.approx([1.0, 2.0, 3.1])


def test_invalid_models_are_rejected():
    with pytest.raises(ValueError):
        CameraModel(0, 480, 500, 500, 320, 240)
    with pytest.raises(ValueError):
        CameraModel(640, 480, -1, 500, 320, 240)
    with pytest.raises(ValueError):
        CameraModel(640, 480, 500, 500, 320, 240, (0.1, 0.2, 0.3))
