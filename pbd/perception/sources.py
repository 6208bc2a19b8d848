"""Image sources behind one small interface: ``read() -> (image, stamp)``.

A real camera, a recorded image folder or video (replay, for checking a
calibration offline) and the simulated camera all look alike to the perception
loop. Every source takes an injectable clock so stamps follow simulated time in
tests and wall time on a cell. ``read`` raises :class:`EndOfStream` when a replay
is exhausted and :class:`SourceError` when a device fails.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from pbd.perception.sim_camera import SimCamera, SimScene

Clock = Callable[[], float]
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm")


class SourceError(RuntimeError):
    """A source that cannot deliver images (missing device, unreadable file)."""


class EndOfStream(SourceError):
    """A replay source has no more images."""


class FrameSource(Protocol):
    def read(self) -> tuple[np.ndarray, float]: ...

    def close(self) -> None: ...


@runtime_checkable
class DepthSource(FrameSource, Protocol):
    """A source that also measures depth, aligned to its image (metres along the optical
    axis, NaN where nothing was measured)."""

    def read_depth(self) -> tuple[np.ndarray, np.ndarray, float]: ...


class OpenCVCamera:
    """A V4L2/USB camera through ``cv2.VideoCapture`` (grey images, stamped on arrival)."""

    def __init__(
        self,
        index: int = 0,
        *,
        width: int | None = None,
        height: int | None = None,
        clock: Clock = time.monotonic,
    ) -> None:
        self._cap = cv2.VideoCapture(index)
        if not self._cap.isOpened():
            raise SourceError(f"cannot open camera device {index}")
        if width:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        self._clock = clock
        self._index = index

    def read(self) -> tuple[np.ndarray, float]:
        ok, frame = self._cap.read()
        if not ok:
            raise SourceError(f"camera device {self._index} returned no frame")
        return _gray(frame), self._clock()

    def close(self) -> None:
        self._cap.release()


class ImageFolder:
    """Replays the images of a folder (or a single image file) in name order.

    Stamps are ``start + i / fps`` so a replay is deterministic.
    """

    def __init__(self, path: str | Path, *, fps: float = 30.0, start: float = 0.0) -> None:
        p = Path(path)
        if p.is_file():
            files = [p]
        elif p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        else:
            raise SourceError(f"{p}: no such image file or folder")
        if not files:
            raise SourceError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)})")
        self._files = files
        self._fps = fps
        self._start = start
        self._i = 0

    def read(self) -> tuple[np.ndarray, float]:
        if self._i >= len(self._files):
            raise EndOfStream("image folder exhausted")
        f = self._files[self._i]
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise SourceError(f"{f}: not a readable image")
        stamp = self._start + self._i / self._fps
        self._i += 1
        return img, stamp

    def close(self) -> None:
        self._i = len(self._files)


class VideoFile:
    """Replays a video file; stamps are the container's presentation times (s)."""

    def __init__(self, path: str | Path) -> None:
        if not Path(path).is_file():
            raise SourceError(f"{path}: no such video file")
        self._cap = cv2.VideoCapture(str(path))
        if not self._cap.isOpened():
            raise SourceError(f"{path}: not a readable video")

    def read(self) -> tuple[np.ndarray, float]:
        ok, frame = self._cap.read()
        if not ok:
            raise EndOfStream("video exhausted")
        # After a read, POS_MSEC is the presentation time of the frame just decoded.
        return _gray(frame), self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0

    def close(self) -> None:
        self._cap.release()


class SimCameraSource:
    """The simulated camera as a source: renders the current scene from the current pose.

    ``scene`` and ``world_T_camera`` are callables so the sim cell supplies live state
    (objects moved by the robot, the in-hand camera following the arm).
    """

    def __init__(
        self,
        camera: SimCamera,
        scene: Callable[[], SimScene],
        world_T_camera: Callable[[], np.ndarray],
        clock: Clock,
    ) -> None:
        self._camera = camera
        self._scene = scene
        self._pose = world_T_camera
        self._clock = clock

    def read(self) -> tuple[np.ndarray, float]:
        return self._camera.render(self._scene(), self._pose()), self._clock()

    def close(self) -> None:
        """Nothing to release."""


def open_source(
    device: str, base_dir: Path, width: int | None = None, height: int | None = None
) -> FrameSource:
    """The frame source a URL names: an OpenCV/V4L2 device index (``"0"``) or path
    (``/dev/video0``), a folder of images or a video file (replays), a RealSense
    (``realsense://SERIAL``, or a recording of one, :mod:`pbd.perception.realsense`); a
    relative path is taken from ``base_dir`` (a cell file's folder for its
    ``camera.device``)."""
    if device.startswith("realsense://"):
        from pbd.perception.realsense import RealSenseCamera

        return RealSenseCamera(device, width=width, height=height)
    if device.isdigit():
        return OpenCVCamera(int(device), width=width, height=height)
    path = Path(device) if Path(device).is_absolute() else base_dir / device
    if path.is_dir():
        return ImageFolder(path)
    if str(path).startswith("/dev/"):
        return OpenCVCamera(str(path), width=width, height=height)  # type: ignore[arg-type]
    if path.is_file():
        return VideoFile(path)
    raise SourceError(f"camera device {device!r}: no such device, folder or video file")


def _gray(frame: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
