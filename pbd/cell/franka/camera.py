"""A real cell's camera: frames from a source opened by URL, posed by the arm.

The source is the cell file's ``camera.device``: an OpenCV/V4L2 device index
(``"0"``) or path (``/dev/video0``), a folder of images, or a video file (the
last two replay recordings, e.g. to check a calibration), or a RealSense
(``realsense://SERIAL``), whose depth, aligned to the image, each frame carries when the
camera block asks for it (``depth``). Intrinsics are the camera block's. A frame is
stamped on the cell's clock and carries the camera's pose at that stamp (hand-eye mount
on the arm's frame).
"""

from __future__ import annotations

from collections.abc import Callable

from pbd.cell.errors import CellError
from pbd.cell.interfaces import CameraMount, Frame
from pbd.geometry import Matrix
from pbd.perception.camera import CameraModel
from pbd.perception.sources import DepthSource, FrameSource, SourceError

NO_DEPTH = "camera.depth is set, but the camera's device delivers no depth (realsense:// does)"


class SourceCamera:
    """The cell's :class:`~pbd.cell.interfaces.Camera` over a frame source."""

    def __init__(
        self,
        source: FrameSource | None,
        model: CameraModel,
        mount: CameraMount,
        frame_pose: Callable[[str], Matrix],
        clock: Callable[[], float],
        *,
        depth: bool = False,
    ) -> None:
        """``depth``: every frame carries the source's depth (a :class:`DepthSource`)."""
        self.depth = depth
        self.source = source
        self.model = model
        self.mount = mount
        self._frame_pose = frame_pose
        self._clock = clock

    def pose(self) -> Matrix:
        return self._frame_pose(self.mount.frame) @ self.mount.frame_T_camera

    def capture(self) -> Frame:
        if self.source is None:
            raise CellError("this cell has no camera source: set camera.device in the cell file")
        world_T_camera = self.pose()
        stamp = self._clock()
        depth = None
        try:
            if not self.depth:
                image, _ = self.source.read()
            elif isinstance(self.source, DepthSource):
                image, depth, _ = self.source.read_depth()
            else:
                raise CellError(NO_DEPTH)
        except SourceError as exc:
            raise CellError(f"camera: {exc}") from exc
        return Frame(image, stamp, world_T_camera, depth=depth)

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
