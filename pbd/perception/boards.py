"""The calibration boards people already own: a chessboard and a ChArUco board.

Both are found with OpenCV's own detectors (``findChessboardCornersSB`` with its
accuracy flag, ``CharucoDetector``), which refine the corners to a fraction of a pixel,
and both give :class:`~pbd.perception.calibration.BoardView` s that
:func:`~pbd.perception.calibration.calibrate` solves as it solves the AprilGrid's
(:mod:`.board`). A chessboard must be seen whole (every inner corner, or the view is
skipped); a ChArUco board's markers name its corners, so a view that shows part of it
counts, which is what fills an image's corners with points.

The board frame is OpenCV's: x along the first row of squares, y down the printed page,
origin at the board's top-left outer corner (a chessboard's first inner corner is at one
square from it on both axes), z into the board. :func:`render_board` draws a board as a
camera would see it (through the camera's distortion, supersampled), so the whole path
can be checked against known intrinsics.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from pbd.geometry import Matrix
from pbd.perception.board import png_with_scale
from pbd.perception.camera import CameraModel
from pbd.perception.detector import as_gray

#: ChArUco dictionaries by OpenCV's names (the ones printed board generators offer).
CHARUCO_DICTIONARIES = {
    name: getattr(cv2.aruco, name)
    for name in (
        "DICT_4X4_50",
        "DICT_4X4_100",
        "DICT_4X4_250",
        "DICT_5X5_50",
        "DICT_5X5_100",
        "DICT_5X5_250",
        "DICT_6X6_50",
        "DICT_6X6_250",
        "DICT_7X7_50",
        "DICT_APRILTAG_36h11",
    )
}
#: The fewest ChArUco corners a view needs to count: two rows of four (a plane's pose
#: needs four points in general position; fewer corners also mean a poorer refinement).
MIN_CHARUCO_CORNERS = 8


@dataclass(frozen=True)
class BoardView:
    """The board's points found in one image."""

    name: str
    object_points: np.ndarray  # (N, 3) board frame, metres
    image_points: np.ndarray  # (N, 2) pixels
    tag_ids: tuple[int, ...]  # the AprilGrid's tags; a chessboard's or ChArUco's corners

    @classmethod
    def empty(cls, name: str = "") -> BoardView:
        """The view of an image where the board was not found."""
        return cls(name, np.zeros((0, 3)), np.zeros((0, 2)), ())


#: A corner's sub-pixel window reaches this share of the way from the corner to the
#: nearest other edge (measured on renders, ``benchmarks/calibration.py``: 0.5 and 0.7
#: alike, 0.04-0.05 px RMS against 0.12-0.14 px from the detectors alone).
WINDOW_REACH = 0.7
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)


def _refine(gray: np.ndarray, pix: np.ndarray, clear: float) -> np.ndarray:
    """Corners refined by ``cornerSubPix`` in a window sized to the board in this view.

    ``clear`` is the share of a square around a corner that holds only the two squares'
    edges (half of it on a chessboard; on a ChArUco board the gap to the markers). The
    detectors' own corners are 0.12-0.14 px RMS off on renders (measured, against 0.04
    from OpenCV's tutorial path of ``cornerSubPix`` on ``findChessboardCorners``); the
    window is the clear share of the view's median corner spacing, so that it never
    reaches a marker or the next corner."""
    if len(pix) < 2:
        return pix
    gaps = np.linalg.norm(pix[:, None, :] - pix[None, :, :], axis=2)
    np.fill_diagonal(gaps, np.inf)
    square_px = float(np.median(gaps.min(axis=1)))
    half = int(np.clip(round(WINDOW_REACH * clear * square_px), 2, 10))
    corners = pix.astype(np.float32).reshape(-1, 1, 2)
    return cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), _SUBPIX).reshape(-1, 2)


def _check_squares(squares_x: int, squares_y: int, square_m: float) -> None:
    if squares_x < 3 or squares_y < 3:
        raise ValueError(f"a board needs at least 3 x 3 squares, got {squares_x} x {squares_y}")
    if squares_x > 40 or squares_y > 40:
        raise ValueError(f"at most 40 squares a side, got {squares_x} x {squares_y}")
    if not 0.002 <= square_m <= 0.5:
        raise ValueError(f"square size must be 0.002-0.5 m, got {square_m:g}")


@dataclass(frozen=True)
class Chessboard:
    """A chessboard of ``squares_x`` x ``squares_y`` squares of ``square_m``."""

    squares_x: int = 9
    squares_y: int = 6
    square_m: float = 0.025

    def __post_init__(self) -> None:
        _check_squares(self.squares_x, self.squares_y, self.square_m)

    @property
    def pattern(self) -> tuple[int, int]:
        """Inner corners per row and per column (OpenCV's ``patternSize``)."""
        return self.squares_x - 1, self.squares_y - 1

    @property
    def min_points(self) -> int:
        """A chessboard counts only whole: every inner corner."""
        return self.pattern[0] * self.pattern[1]

    @cached_property
    def corner_points(self) -> np.ndarray:
        """Inner corners (N, 3) in the board frame, row by row from the top left."""
        nx, ny = self.pattern
        grid = np.array([(1 + i, 1 + j, 0.0) for j in range(ny) for i in range(nx)], float)
        return grid * np.array([self.square_m, self.square_m, 1.0])

    def find(self, gray: np.ndarray, name: str = "") -> BoardView:
        """Every inner corner, or none (OpenCV's sector-based detector, refined)."""
        img = as_gray(gray)
        flags = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCornersSB(img, self.pattern, flags=flags)
        if not ok:
            return BoardView.empty(name)
        pix = _refine(img, np.asarray(corners, float).reshape(-1, 2), 0.5).astype(float)
        return BoardView(name, self.corner_points.copy(), pix, tuple(range(len(pix))))

    def describe(self) -> str:
        return f"chessboard {self.squares_x}x{self.squares_y} squares of {self.square_m * 1e3:g} mm"

    def texture(self, px_per_square: int) -> np.ndarray:
        """The printed board, one white square of margin around it (8-bit grey)."""
        sx, sy = self.squares_x + 2, self.squares_y + 2
        cells = np.full((sy, sx), 255, np.uint8)
        for j in range(self.squares_y):
            for i in range(self.squares_x):
                if (i + j) % 2 == 0:
                    cells[j + 1, i + 1] = 0
        return np.kron(cells, np.ones((px_per_square, px_per_square), np.uint8))


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board: ``squares_x`` x ``squares_y`` chessboard squares of ``square_m``,
    an aruco marker of ``marker_m`` in every white square. ``legacy`` is the layout of
    OpenCV before 4.6 (boards with an even number of rows differ)."""

    squares_x: int = 7
    squares_y: int = 5
    square_m: float = 0.03
    marker_m: float = 0.022
    dictionary: str = "DICT_5X5_100"
    legacy: bool = False

    def __post_init__(self) -> None:
        _check_squares(self.squares_x, self.squares_y, self.square_m)
        if not 0.0 < self.marker_m < self.square_m:
            raise ValueError(
                f"marker size must be below the square size ({self.square_m:g} m), "
                f"got {self.marker_m:g}"
            )
        if self.dictionary not in CHARUCO_DICTIONARIES:
            raise ValueError(
                f"unknown dictionary {self.dictionary!r} "
                f"(one of {', '.join(sorted(CHARUCO_DICTIONARIES))})"
            )
        markers = (self.squares_x * self.squares_y) // 2
        size = cv2.aruco.getPredefinedDictionary(CHARUCO_DICTIONARIES[self.dictionary])
        if markers > len(size.bytesList):
            raise ValueError(
                f"{self.dictionary} has {len(size.bytesList)} markers, the board needs {markers}"
            )

    @cached_property
    def _board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(CHARUCO_DICTIONARIES[self.dictionary])
        board = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary
        )
        board.setLegacyPattern(self.legacy)
        return board

    @cached_property
    def _detector(self) -> cv2.aruco.CharucoDetector:
        params = cv2.aruco.CharucoParameters()
        params.minMarkers = 1  # a corner between two squares counts once one marker names it
        return cv2.aruco.CharucoDetector(self._board, params)

    @property
    def min_points(self) -> int:
        return min(MIN_CHARUCO_CORNERS, (self.squares_x - 1) * (self.squares_y - 1))

    def find(self, gray: np.ndarray, name: str = "") -> BoardView:
        """The corners the markers in view name (OpenCV's ChArUco detector, refined)."""
        img = as_gray(gray)
        corners, ids, _, _ = self._detector.detectBoard(img)
        if ids is None or len(ids) == 0:
            return BoardView.empty(name)
        ids = np.asarray(ids).reshape(-1)
        obj = np.asarray(self._board.getChessboardCorners(), float)[ids]
        clear = (self.square_m - self.marker_m) / (2.0 * self.square_m)
        pix = _refine(img, np.asarray(corners, float).reshape(-1, 2), clear).astype(float)
        return BoardView(name, obj, pix, tuple(int(i) for i in ids))

    def describe(self) -> str:
        legacy = ", legacy layout" if self.legacy else ""
        return (
            f"ChArUco {self.squares_x}x{self.squares_y} squares of {self.square_m * 1e3:g} mm, "
            f"markers {self.marker_m * 1e3:g} mm {self.dictionary}{legacy}"
        )

    def texture(self, px_per_square: int) -> np.ndarray:
        """The printed board, one white square of margin around it (8-bit grey)."""
        w, h = self.squares_x * px_per_square, self.squares_y * px_per_square
        image = self._board.generateImage((w, h), marginSize=0, borderBits=1)
        return cv2.copyMakeBorder(image, *(px_per_square,) * 4, cv2.BORDER_CONSTANT, value=255)


CalibrationBoard = Chessboard | CharucoBoard

_RAYS: dict[tuple, np.ndarray] = {}


def _rays(camera: CameraModel, supersample: int) -> np.ndarray:
    """Normalised ray (x, y) of every sub-pixel sample of ``camera``'s image (cached:
    undistorting a few million points is the slow part of a render)."""
    key = (camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
           camera.distortion, supersample)  # fmt: skip
    if key not in _RAYS:
        s = supersample
        u = (np.arange(camera.width * s) + 0.5) / s - 0.5
        v = (np.arange(camera.height * s) + 0.5) / s - 0.5
        px = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 1, 2)
        rays = cv2.undistortPoints(px, camera.matrix, camera.dist_coeffs)
        _RAYS.clear()
        _RAYS[key] = rays.reshape(camera.height * s, camera.width * s, 2)
    return _RAYS[key]


def render_board(
    board: CalibrationBoard,
    camera: CameraModel,
    camera_T_board: Matrix,
    *,
    supersample: int = 3,
    background: float = 110.0,
    rng: np.random.Generator | None = None,
    noise_sigma: float = 2.0,
) -> np.ndarray:
    """The board as ``camera`` sees it from ``camera_T_board``: every sub-pixel sample's
    ray (through the distortion) met with the board's plane, the print read there, the
    samples averaged to pixels; light sensor noise when ``rng`` is given."""
    px_per_square = 64
    texture = board.texture(px_per_square).astype(np.float32) * (200.0 / 255.0) + 25.0
    px_per_m = px_per_square / board.square_m
    rays = _rays(camera, supersample)
    d = np.concatenate((rays, np.ones((*rays.shape[:2], 1))), axis=2)
    rotation, origin = camera_T_board[:3, :3], camera_T_board[:3, 3]
    normal = rotation[:, 2]
    depth = (normal @ origin) / (d @ normal)  # where each ray meets the board's plane
    points = d * depth[..., None] - origin
    xy = points @ rotation[:, :2]  # board-frame x, y of every sample
    # Texture pixel (0, 0) covers the margin square's corner at (-square, -square).
    map_x = ((xy[..., 0] + board.square_m) * px_per_m - 0.5).astype(np.float32)
    map_y = ((xy[..., 1] + board.square_m) * px_per_m - 0.5).astype(np.float32)
    behind = depth <= 0.0
    map_x[behind] = map_y[behind] = -1e6
    fine = cv2.remap(
        texture, map_x, map_y, cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=background,
    )  # fmt: skip
    image = cv2.resize(fine, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    if rng is not None:
        image = image + rng.normal(0.0, noise_sigma, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def print_png(board: CalibrationBoard, dpi: float = 300.0) -> bytes:
    """The board as a grey PNG at ``dpi`` dots per inch (stated in its pHYs chunk, so a
    print at 100 % has the squares' true size), one white square of margin around it."""
    if dpi < 72.0:
        raise ValueError(f"dpi must be at least 72, got {dpi}")
    px_per_square = max(round(board.square_m * dpi / 0.0254), 8)
    ok, buf = cv2.imencode(".png", board.texture(px_per_square))
    if not ok:
        raise RuntimeError("OpenCV could not encode the board as PNG")
    return png_with_scale(buf.tobytes(), px_per_square / board.square_m)
