"""Camera model: pinhole intrinsics, OpenCV distortion, image size and the in-hand mount.

Frames and conventions (stated once, used everywhere in ``pbd.perception``):

* camera optical frame: origin at the projection centre, **z forward, x right,
  y down** (REP-103 ``*_optical_frame``);
* pixel coordinates follow OpenCV: the centre of the top-left pixel is ``(0, 0)``
  and pixel ``(i, j)`` covers ``[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5]``; so an
  ideal 640x480 camera has ``cx = 319.5, cy = 239.5``;
* ``flange_T_camera`` is the hand-eye transform (robot flange → camera optical frame),
  so ``world_T_camera = world_T_flange @ flange_T_camera``.

Calibration files: OpenCV ``FileStorage`` YAML/JSON (``camera_matrix``,
``distortion_coefficients``, ``image_width``, ``image_height``) and ROS
``camera_info`` YAML (``camera_matrix: {rows, cols, data}`` …) or its message form
(``width``, ``height``, ``k``/``K``, ``d``/``D``). Only the OpenCV (plumb_bob /
rational_polynomial) distortion model is accepted: a fisheye file is refused
rather than silently mis-projected.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pbd.geometry import Matrix

_OPENCV_MODELS = {"plumb_bob", "rational_polynomial", "opencv", ""}


class CalibrationError(ValueError):
    """A calibration file that cannot be read as a camera model (message names the file)."""


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, distortion and mount of one camera (SI units, pixels for intrinsics)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()
    flange_T_camera: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if len(self.distortion) not in (0, 4, 5, 8, 12, 14):
            raise ValueError(
                f"OpenCV distortion has 4, 5, 8, 12 or 14 terms, got {len(self.distortion)}"
            )
        mount = np.asarray(self.flange_T_camera, dtype=float)
        if mount.shape != (4, 4):
            raise ValueError("flange_T_camera must be a 4x4 matrix")
        object.__setattr__(self, "flange_T_camera", mount)

    @classmethod
    def ideal(cls, width: int, height: int, hfov_rad: float, **kw: Any) -> CameraModel:
        """Square-pixel, distortion-free camera with the principal point at the image centre."""
        f = (width / 2.0) / np.tan(hfov_rad / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, **kw)

    @property
    def matrix(self) -> Matrix:
        """3x3 intrinsic matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """Distortion vector in OpenCV order (k1, k2, p1, p2[, k3, ...]); zeros if none."""
        return np.array(self.distortion if self.distortion else (0.0,) * 5, dtype=float)

    @property
    def has_distortion(self) -> bool:
        return any(abs(c) > 0.0 for c in self.distortion)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) of camera-frame points (N, 3), distortion included."""
        pts = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        if not self.has_distortion:
            z = pts[:, 2]
            return np.column_stack(
                (self.fx * pts[:, 0] / z + self.cx, self.fy * pts[:, 1] / z + self.cy)
            )
        px, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), self.matrix, self.dist_coeffs)
        return px.reshape(-1, 2)

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Ideal (distortion-free) pixel coordinates of measured pixels, same K."""
        px = np.asarray(pixels, dtype=float).reshape(-1, 1, 2)
        if not self.has_distortion:
            return px.reshape(-1, 2)
        return cv2.undistortPoints(px, self.matrix, self.dist_coeffs, P=self.matrix).reshape(-1, 2)

    def sees(self, point_cam: np.ndarray, margin_px: float = 0.0) -> bool:
        """Whether a camera-frame point is in front of the camera and inside the image."""
        p = np.asarray(point_cam, dtype=float).reshape(3)
        if p[2] <= 1e-6:
            return False
        u, v = self.project(p[None])[0]
        return bool(
            -0.5 + margin_px <= u <= self.width - 0.5 - margin_px
            and -0.5 + margin_px <= v <= self.height - 0.5 - margin_px
        )

    def world_T_camera(self, world_T_flange: np.ndarray) -> Matrix:
        """Camera pose from the flange pose (forward kinematics x hand-eye)."""
        return np.asarray(world_T_flange, dtype=float) @ self.flange_T_camera


# --------------------------------------------------------------------------- loading
def load_camera(path: str | Path, flange_T_camera: np.ndarray | None = None) -> CameraModel:
    """Camera model from an OpenCV or ROS calibration file (YAML or JSON).

    ``flange_T_camera`` overrides a ``flange_T_camera`` 4x4 entry in the file; without
    either the mount is the identity.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot read calibration file ({exc.strerror})") from exc
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else _read_yaml(text)
    except (ValueError, cv2.error) as exc:
        raise CalibrationError(f"{p}: not a readable calibration file ({exc})") from exc
    if not isinstance(data, dict):
        raise CalibrationError(f"{p}: expected a mapping at the top level")
    try:
        return _from_mapping(data, flange_T_camera)
    except (KeyError, ValueError, TypeError) as exc:
        raise CalibrationError(f"{p}: {exc}") from exc


def _from_mapping(data: dict[str, Any], flange_T_camera: np.ndarray | None) -> CameraModel:
    width = _first(data, "image_width", "width", "imageWidth")
    height = _first(data, "image_height", "height", "imageHeight")
    k = _matrix(_first(data, "camera_matrix", "K", "k", "cameraMatrix", "intrinsics"), 9)
    model = str(data.get("distortion_model", "")).lower()
    if model not in _OPENCV_MODELS:
        raise ValueError(
            f"distortion model {model!r} is not the OpenCV model (plumb_bob, rational_polynomial)"
        )
    d_raw = _first(
        data, "distortion_coefficients", "D", "d", "distCoeffs", "dist_coeffs", default=[]
    )
    dist = tuple(float(x) for x in _matrix(d_raw, None))
    mount = flange_T_camera
    if mount is None and "flange_T_camera" in data:
        mount = _matrix(data["flange_T_camera"], 16).reshape(4, 4)
    if len(dist) > 0 and not any(dist):
        dist = ()
    return CameraModel(
        width=int(width),
        height=int(height),
        fx=float(k[0]),
        fy=float(k[4]),
        cx=float(k[2]),
        cy=float(k[5]),
        distortion=dist,
        flange_T_camera=np.eye(4) if mount is None else np.asarray(mount, dtype=float),
    )


def _first(data: dict[str, Any], *keys: str, default: Any = None) -> Any:
    for key in keys:
        if key in data:
            return data[key]
    if default is not None:
        return default
    raise KeyError(f"missing {keys[0]!r} (also looked for {', '.join(keys[1:])})")


def _matrix(node: Any, size: int | None) -> np.ndarray:
    """Flat float array from a list, a ``{rows, cols, data}`` mapping or a nested list."""
    if isinstance(node, dict):
        node = node.get("data", node.get("values"))
        if node is None:
            raise ValueError("matrix mapping without 'data'")
    arr = np.asarray(node, dtype=float).reshape(-1)
    if size is not None and arr.size != size:
        raise ValueError(f"expected {size} matrix entries, got {arr.size}")
    return arr


def _read_yaml(text: str) -> dict[str, Any]:
    """Parse a calibration YAML with OpenCV's reader (it needs its ``%YAML:1.0`` header)."""
    if not text.lstrip().startswith("%YAML"):
        text = "%YAML:1.0\n---\n" + text
    fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    try:
        root = fs.root()
        return {name: _node_value(root.getNode(name)) for name in root.keys()}  # noqa: SIM118 (FileNode)
    finally:
        fs.release()


def _node_value(node: cv2.FileNode) -> Any:
    if node.isMap():
        if node.getNode("dt").isString() and node.getNode("data").isSeq():
            return node.mat().reshape(-1).tolist()
        return {name: _node_value(node.getNode(name)) for name in node.keys()}  # noqa: SIM118 (FileNode)
    if node.isSeq():
        return [_node_value(node.at(i)) for i in range(node.size())]
    if node.isString():
        return node.string()
    if node.isNone():
        return None
    return node.real()
