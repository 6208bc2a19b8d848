"""Intel RealSense cameras through librealsense (``pyrealsense2``): the colour image with
depth aligned to it.

``realsense://SERIAL`` opens the camera with that serial number, ``realsense://`` the
first one connected; ``realsense:///path/to/recording.db3`` replays a librealsense
recording (what ``rs-record`` and the RealSense Viewer write), frame by frame and as fast
as it is read. Depth is aligned to the colour image by librealsense's own ``align``, so
it shares the colour stream's intrinsics (those of the cell file's camera block); it is
delivered in metres (the device's depth units, read from the device, times the raw
values), NaN where the camera measured nothing.

The package is the ``realsense`` extra (``pip install -e '.[realsense]'``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pbd.perception.camera import CameraModel
from pbd.perception.sources import EndOfStream, SourceError

SCHEME = "realsense://"
WAIT_MS = 5000
"""How long a frame may take to arrive before the camera counts as stalled, ms."""
FPS = 30


def _library() -> Any:
    try:
        import pyrealsense2
    except ImportError as exc:
        raise SourceError("realsense:// needs pyrealsense2: pip install -e '.[realsense]'") from exc
    return pyrealsense2


class RealSenseCamera:
    """Colour and aligned depth from a RealSense camera or a recording of one."""

    def __init__(
        self,
        url: str,
        *,
        width: int | None = None,
        height: int | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``url``: ``realsense://SERIAL``, ``realsense://`` or ``realsense:///file.db3``;
        ``width``/``height``: the colour stream's size (a recording keeps its own)."""
        if not url.startswith(SCHEME):
            raise SourceError(f"{url!r} is not a realsense:// address")
        rs = _library()
        target = url[len(SCHEME) :]
        self.url = url
        self._clock = clock
        self._rs = rs
        self._pipeline = rs.pipeline()
        config = rs.config()
        self._replay = target.startswith("/")
        if self._replay:
            if not Path(target).is_file():
                raise SourceError(f"{url}: no such recording")
            config.enable_device_from_file(target, repeat_playback=False)
        else:
            serials = [d.get_info(rs.camera_info.serial_number) for d in rs.context().devices]
            if (target and target not in serials) or not serials:
                connected = ", ".join(serials) or "none"
                which = f"with serial {target}" if target else "connected"
                raise SourceError(f"{url}: no RealSense {which} (connected: {connected})")
            if target:
                config.enable_device(target)
            config.enable_stream(rs.stream.depth, rs.format.z16, FPS)
            if width and height:
                config.enable_stream(rs.stream.color, width, height, rs.format.bgr8, FPS)
            else:
                config.enable_stream(rs.stream.color, rs.format.bgr8, FPS)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            which = f"with serial {target}" if target and not self._replay else "to open"
            raise SourceError(f"{url}: no RealSense {which} ({exc})") from exc
        device = profile.get_device()
        if self._replay:
            device.as_playback().set_real_time(False)
        self.depth_scale = float(device.first_depth_sensor().get_depth_scale())
        """Metres per raw depth unit, as the device (or the recording) states it."""
        color = profile.get_stream(rs.stream.color).as_video_stream_profile()
        self.intrinsics = _camera_model(rs, color.get_intrinsics())
        """The colour stream's intrinsics: the aligned depth's too."""
        self._align = rs.align(rs.stream.color)

    def read(self) -> tuple[np.ndarray, float]:
        image, _, stamp = self.read_depth()
        return image, stamp

    def read_depth(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(grey image, depth in metres aligned to it, stamp) of the next frame pair (a set
        missing one of them, as a camera starting up may send, is waited past)."""
        deadline = time.monotonic() + WAIT_MS / 1000.0
        while True:
            left = max(1, int((deadline - time.monotonic()) * 1000.0))
            try:
                frames = self._pipeline.wait_for_frames(left)
            except RuntimeError as exc:
                if self._replay:
                    raise EndOfStream(f"{self.url}: recording exhausted") from exc
                raise SourceError(f"{self.url}: no frame within {WAIT_MS} ms ({exc})") from exc
            aligned = self._align.process(frames)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if color and depth:
                break
            if time.monotonic() > deadline:
                raise SourceError(f"{self.url}: no frame with both colour and depth")
        raw = np.asanyarray(depth.get_data())
        metres = raw.astype(np.float32) * np.float32(self.depth_scale)
        metres[raw == 0] = np.nan
        return _grey(self._rs, color), metres, self._clock()

    def close(self) -> None:
        self._pipeline.stop()


def _grey(rs: Any, frame: Any) -> np.ndarray:
    """The colour frame as an 8-bit grey image, whatever its format."""
    pixels = np.asanyarray(frame.get_data())
    fmt = frame.get_profile().format()
    if pixels.ndim == 2:
        return np.ascontiguousarray(pixels)
    code = cv2.COLOR_RGB2GRAY if fmt == rs.format.rgb8 else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(pixels, code)


def _camera_model(rs: Any, intrinsics: Any) -> CameraModel:
    """A librealsense intrinsics block as a pinhole model: its coefficients where they
    are Brown-Conrady (OpenCV's own model), none otherwise."""
    coeffs = tuple(float(c) for c in intrinsics.coeffs)
    brown = intrinsics.model == rs.distortion.brown_conrady and any(c != 0.0 for c in coeffs)
    return CameraModel(
        intrinsics.width,
        intrinsics.height,
        float(intrinsics.fx),
        float(intrinsics.fy),
        float(intrinsics.ppx),
        float(intrinsics.ppy),
        coeffs if brown else (),
    )
