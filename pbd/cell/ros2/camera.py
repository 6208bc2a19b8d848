"""A ROS 2 camera (``sensor_msgs/Image`` + ``CameraInfo``) as the cell's Camera.

Intrinsics are the cell file's calibration; the camera's ``CameraInfo`` must
agree on the image size (a driver streaming another resolution would make
every pose wrong). A frame's pose is the arm's at the image's stamp, from the
joint state of that instant (waited for when the image comes first).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cv2
import numpy as np

from pbd.cell.errors import CellError
from pbd.cell.interfaces import CameraMount, Frame
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.ros2 import qos
from pbd.ros2.msgs import CameraInfo, Image, seconds
from pbd.ros2.node import Node

GREY = {"mono8": None, "rgb8": cv2.COLOR_RGB2GRAY, "bgr8": cv2.COLOR_BGR2GRAY}
"""Encodings pbd reads, and how each becomes the grey image perception takes."""


def grey_image(msg: Image) -> np.ndarray:
    """The image as an HxW uint8 array; raises CellError for an encoding pbd cannot read."""
    if msg.encoding not in GREY:
        raise CellError(f"camera image encoding {msg.encoding!r} is not one of {', '.join(GREY)}")
    channels = 1 if msg.encoding == "mono8" else 3
    if msg.step < msg.width * channels or len(msg.data) < msg.step * msg.height:
        raise CellError(
            f"camera image of {len(msg.data)} bytes does not hold {msg.height} rows of "
            f"{msg.step} bytes"
        )
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=msg.step * msg.height)
    pixels = rows.reshape(msg.height, msg.step)[:, : msg.width * channels]
    code = GREY[msg.encoding]
    if code is None:
        return pixels.copy()
    return cv2.cvtColor(pixels.reshape(msg.height, msg.width, 3), code)


class Ros2Camera:
    """Frames from an image topic, each posed by the arm at its stamp."""

    def __init__(
        self,
        node: Node,
        image_topic: str,
        info_topic: str,
        model: CameraModel,
        mount: CameraMount,
        frame_pose_at: Callable[[str, float], Matrix],
        to_cell_time: Callable[[float], float],
        now: Callable[[], float],
        reach: Callable[[float], None],
        period_s: float,
        timeout_s: float = 5.0,
    ) -> None:
        """``reach(t)`` returns once the arm's state at cell time ``t`` is in (a frame
        can arrive before the joint state of its instant); waiting for a frame lets
        time pass ``period_s`` at a time."""
        self.model = model
        self.mount = mount
        self.image_topic = image_topic
        self._frame_pose_at = frame_pose_at
        self._to_cell_time = to_cell_time
        self._now = now
        self._reach = reach
        self._period = period_s
        self.timeout_s = timeout_s
        self._image: Image | None = None
        self._info: CameraInfo | None = None
        node.subscription(image_topic, Image, self._on_image, qos.sensor_data(2), latest_only=True)
        node.subscription(
            info_topic, CameraInfo, self._on_info, qos.sensor_data(2), latest_only=True
        )

    def _on_image(self, msg: Image) -> None:
        self._image = msg

    def _on_info(self, msg: CameraInfo) -> None:
        self._info = msg

    def pose(self) -> Matrix:
        return self._frame_pose_at(self.mount.frame, self._now()) @ self.mount.frame_T_camera

    def _check_info(self) -> None:
        info = self._info
        if info is not None and (info.width, info.height) != (self.model.width, self.model.height):
            raise CellError(
                f"the camera streams {info.width}x{info.height} images; the cell file is "
                f"calibrated for {self.model.width}x{self.model.height}"
            )

    def capture(self) -> Frame:
        """The first image stamped at or after now (a fresh view, not one from before)."""
        since = self._now()
        deadline = time.monotonic() + self.timeout_s
        while True:
            msg = self._image
            if msg is not None and self._to_cell_time(seconds(msg.header.stamp)) >= since:
                break
            if time.monotonic() > deadline:
                raise CellError(f"no new image on {self.image_topic} for {self.timeout_s:g} s")
            self._reach(self._now() + self._period)
        self._check_info()
        image = grey_image(msg)
        if image.shape != (self.model.height, self.model.width):
            raise CellError(
                f"camera image is {image.shape[1]}x{image.shape[0]}; the cell file is "
                f"calibrated for {self.model.width}x{self.model.height}"
            )
        stamp = self._to_cell_time(seconds(msg.header.stamp))
        self._reach(stamp)
        world_T_camera = self._frame_pose_at(self.mount.frame, stamp) @ self.mount.frame_T_camera
        return Frame(image, stamp, world_T_camera)
