"""AprilTag detection backends, returning corners in one convention.

Every backend returns :class:`TagDetection` corners in OpenCV pixel coordinates
(centre of the top-left pixel at ``(0, 0)``), ordered top-left, top-right,
bottom-right, bottom-left as the tag is read — the order of
:func:`pbd.perception.sim_camera.tag_corners` and ``SOLVEPNP_IPPE_SQUARE``.

The backend was chosen by measurement on rendered images with known corners
(``benchmarks/perception.py``, ``corner_offsets_640x480``: 40 random poses, 0.2-0.8 m):

==================================  ================  ===========  ========
backend                             mean offset (px)  radial (px)  rms (px)
==================================  ================  ===========  ========
pupil-apriltags as shipped          (+0.50, +0.49)    0.00         0.71
aruco, no refinement                (0.00, 0.00)      -0.56        0.71
aruco, CORNER_REFINE_APRILTAG       (+0.42, +0.43)    -0.01        0.61
aruco, CORNER_REFINE_SUBPIX         (-0.01, -0.01)    -0.20        0.35
pupil, half pixel subtracted        (-0.01, -0.01)    0.01         0.09
==================================  ================  ===========  ========

pupil-apriltags puts pixel centres at ``(0.5, 0.5)``; subtracting that half pixel
makes it the most accurate, so it is the default (:class:`AprilTagDetector`).
Plain aruco corners sit half a pixel inside the true ones (its AprilTag refinement
moves them out but inherits the AprilTag code's half-pixel offset); the aruco
backend (:class:`ArucoTagDetector`) uses sub-pixel refinement instead.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import ClassVar, Protocol

import cv2
import numpy as np
import pupil_apriltags

from pbd.perception.sim_camera import TAG_DICTIONARIES


@dataclass(frozen=True)
class TagDetection:
    """One decoded tag in one image (corners in the module's convention)."""

    family: str
    tag_id: int
    corners: np.ndarray  # (4, 2) float64 pixels: TL, TR, BR, BL as the tag is read
    hamming: int = 0
    decision_margin: float = 0.0


class TagDetector(Protocol):
    """What ``perceive`` needs from a backend."""

    def detect(self, gray: np.ndarray) -> list[TagDetection]: ...


def as_gray(image: np.ndarray) -> np.ndarray:
    """Contiguous 8-bit grey image (BGR is converted; other depths are refused)."""
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        raise ValueError(f"expected an 8-bit image, got {img.dtype}")
    return np.ascontiguousarray(img)


class _SafeDetector(pupil_apriltags.Detector):
    """pupil-apriltags with its destructor's order fixed.

    pupil-apriltags 1.0.4 frees the tag families before the detector, whose destroy
    still reads them: an intermittent segfault at garbage collection or exit (known
    upstream: pupil-labs/apriltags#46, duckietown/lib-dt-apriltags#33). The C
    ``apriltag_detector_destroy`` clears the families first, so destroy it first.
    """

    def __del__(self) -> None:
        ptr = getattr(self, "tag_detector_ptr", None)
        if ptr is None:
            return
        self.tag_detector_ptr = None
        self.libc.apriltag_detector_destroy.restype = None
        self.libc.apriltag_detector_destroy(ptr)
        for family, tf in self.tag_families.items():
            destroy = getattr(self.libc, f"{family}_destroy")
            destroy.restype = None
            destroy(tf)

    def detections(self, gray: np.ndarray) -> list[tuple[str, int, int, float, np.ndarray]]:
        """``(family, tag id, hamming, decision margin, corners)`` of every tag in a
        contiguous 8-bit image, corners (4, 2) as pupil reports them.

        What pupil's ``detect`` returns, without its overheads: the C image is a view of
        ``gray`` (pupil copies the frame into a new C image), and only these fields are
        read (pupil copies each tag's homography and centre into a Python object too).
        Measured: up to 0.1 ms a 640x480 frame."""
        if gray.ndim != 2 or gray.dtype != np.uint8 or not gray.flags.c_contiguous:
            raise ValueError("detections needs a contiguous 8-bit grey image (see as_gray)")
        height, width = gray.shape
        image = pupil_apriltags.bindings._ImageU8(
            width, height, width, gray.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8))
        )
        lib = self.libc
        lib.apriltag_detector_detect.restype = ctypes.POINTER(pupil_apriltags.bindings._ZArray)
        found = lib.apriltag_detector_detect(self.tag_detector_ptr, ctypes.byref(image))
        try:
            n = found.contents.size
            pointers = (
                (ctypes.POINTER(pupil_apriltags.bindings._ApriltagDetection) * n).from_address(
                    found.contents.data
                )
                if n
                else ()
            )
            out = []
            for ptr in pointers:
                det = ptr.contents
                out.append(
                    (
                        det.family.contents.name.decode(),
                        det.id,
                        det.hamming,
                        det.decision_margin,
                        np.ctypeslib.as_array(det.p).copy(),
                    )
                )
            return out
        finally:
            lib.apriltag_detections_destroy.restype = None
            lib.apriltag_detections_destroy(found)


class _QuadThreshParams(ctypes.Structure):
    """libapriltag's ``apriltag_quad_thresh_params`` (apriltag.h), which pupil-apriltags
    does not expose."""

    _fields_ = [
        ("min_cluster_pixels", ctypes.c_int),
        ("max_nmaxima", ctypes.c_int),
        ("critical_rad", ctypes.c_float),
        ("cos_critical_rad", ctypes.c_float),
        ("max_line_fit_mse", ctypes.c_float),
        ("min_white_black_diff", ctypes.c_int),
        ("deglitch", ctypes.c_int),
    ]


class _DetectorHead(ctypes.Structure):
    """The head of libapriltag's ``apriltag_detector`` (apriltag.h), up to ``qtp``."""

    _fields_ = [
        ("nthreads", ctypes.c_int),
        ("quad_decimate", ctypes.c_float),
        ("quad_sigma", ctypes.c_float),
        ("refine_edges", ctypes.c_int),
        ("decode_sharpening", ctypes.c_double),
        ("debug", ctypes.c_int),
        ("qtp", _QuadThreshParams),
    ]


def _quad_thresh_params(detector: _SafeDetector) -> _QuadThreshParams:
    """The live quad-threshold parameters of a pupil detector, checked against the
    library's defaults first, so that a different struct layout fails loudly instead of
    writing into the wrong field."""
    ptr = ctypes.cast(detector.tag_detector_ptr, ctypes.POINTER(_DetectorHead))
    qtp = ptr.contents.qtp
    if (qtp.min_cluster_pixels, qtp.max_nmaxima, qtp.min_white_black_diff) != (5, 10, 5):
        raise RuntimeError(
            "libapriltag's detector struct is not the layout pbd knows "
            "(apriltag 3.1): cannot set its quad-threshold parameters"
        )
    return qtp


class AprilTagDetector:
    """pupil-apriltags backend with the measured half-pixel corner correction.

    ``min_white_black_diff`` is libapriltag's threshold-stage contrast floor (grey
    levels, its default 5): a region whose local max - min is below it is left out of
    the quad search. On noisy frames the default lets the noise through as thousands of
    speckle components that the clustering stage then sorts; a higher floor skips them
    (see :class:`~pbd.perception.perceive.Perceiver` for the measurement).
    """

    #: pupil-apriltags reports corners with pixel centres at (0.5, 0.5): measured +0.50 px.
    CORNER_OFFSET_PX = 0.5
    # pupil's corner order is (TR, TL, BL, BR) as the tag is read: reorder to TL, TR, BR, BL.
    _ORDER = np.array([1, 0, 3, 2])

    def __init__(
        self,
        families: Sequence[str] = ("tag36h11",),
        *,
        nthreads: int = 1,
        quad_decimate: float = 1.0,
        quad_sigma: float = 0.0,
        decode_sharpening: float = 0.25,
        max_hamming: int = 1,
        min_decision_margin: float = 15.0,
        min_white_black_diff: int = 5,
    ) -> None:
        unknown = set(families) - set(TAG_DICTIONARIES)
        if unknown:
            raise ValueError(f"unknown tag families {sorted(unknown)}")
        if quad_decimate != 1.5 and (quad_decimate < 1.0 or quad_decimate != int(quad_decimate)):
            # Measured: the AprilTag library finds nothing at e.g. 1.25 (only 1.5 is special).
            raise ValueError(
                f"quad_decimate must be 1.5 or a whole number >= 1, got {quad_decimate}"
            )
        if not 0 <= min_white_black_diff <= 255:
            raise ValueError(
                f"min_white_black_diff must be a grey level 0-255, got {min_white_black_diff}"
            )
        self.max_hamming = max_hamming
        self.min_decision_margin = min_decision_margin
        self.rejected: list[tuple[TagDetection, str]] = []
        """What the last ``detect`` decoded and did not keep, with why."""
        self._detector = _SafeDetector(
            families=" ".join(families),
            nthreads=nthreads,
            quad_decimate=quad_decimate,
            quad_sigma=quad_sigma,
            refine_edges=1,
            decode_sharpening=decode_sharpening,
        )
        if min_white_black_diff != 5:
            _quad_thresh_params(self._detector).min_white_black_diff = min_white_black_diff

    def detect(self, gray: np.ndarray) -> list[TagDetection]:
        """The tags decoded within the bit and margin limits; the others, with why, are
        ``rejected`` until the next call."""
        kept: list[TagDetection] = []
        self.rejected = []
        for family, tag_id, hamming, margin, corners in self._detector.detections(as_gray(gray)):
            det = TagDetection(
                family, tag_id, corners[self._ORDER] - self.CORNER_OFFSET_PX, hamming, margin
            )
            if hamming > self.max_hamming:
                why = f"{hamming} bits corrected (at most {self.max_hamming})"
                self.rejected.append((det, why))
            elif margin < self.min_decision_margin:
                why = f"decision margin {margin:.0f} (at least {self.min_decision_margin:g})"
                self.rejected.append((det, why))
            else:
                kept.append(det)
        return kept


class ArucoTagDetector:
    """OpenCV aruco backend for AprilTag dictionaries (sub-pixel refinement by default)."""

    _REFINEMENT: ClassVar[dict[str, int]] = {
        "none": cv2.aruco.CORNER_REFINE_NONE,
        "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
        "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    }

    def __init__(
        self, families: Sequence[str] = ("tag36h11",), *, refinement: str = "subpix"
    ) -> None:
        if refinement not in self._REFINEMENT:
            raise ValueError(f"refinement must be one of {sorted(self._REFINEMENT)}")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = self._REFINEMENT[refinement]
        self._detectors = []
        for family in families:
            if family not in TAG_DICTIONARIES:
                raise ValueError(f"unknown tag family {family!r}")
            dictionary = cv2.aruco.getPredefinedDictionary(TAG_DICTIONARIES[family][0])
            self._detectors.append((family, cv2.aruco.ArucoDetector(dictionary, params)))

    def detect(self, gray: np.ndarray) -> list[TagDetection]:
        img = as_gray(gray)
        out = []
        for family, detector in self._detectors:
            corners, ids, _ = detector.detectMarkers(img)
            if ids is None:
                continue
            for c, i in zip(corners, ids.reshape(-1), strict=True):
                out.append(TagDetection(family, int(i), np.asarray(c, dtype=float).reshape(4, 2)))
        return out


#: The smallest quad :class:`QuadCandidates` proposes: four sides of 8 px (the smallest
#: window the perceiver searches, ``RESCUE_MIN_PX``).
MIN_PERIMETER_PX = 32.0


class QuadCandidates:
    """Every dark quadrilateral in an image that could be a tag: the ones OpenCV aruco
    decoded, and the ones it could not.

    OpenCV aruco's contour stage (adaptive thresholds, polygon fits), with threshold
    windows of 3 and 13 px (its default adds 23 px, for large markers, which the
    perceiver's coarse pass finds anyway) and a looser polygon fit (5 %, see below):
    measured on camera-like renders (``benchmarks/perception.py``, ``first_look``), it
    proposes a quad for every visible tag of 16 px and more that full-resolution AprilTag
    finds, at 2-3 ms of CPU a 640x480 frame, where AprilTag's full-resolution quad search
    takes 15-30 ms on the same noisy JPEGs. Its decodes are checked again here
    (:func:`code_distance`, at most ``max_hamming`` bits off, as :class:`AprilTagDetector`
    accepts); what fails the check and what it could not decode are where the
    :class:`~pbd.perception.perceive.Perceiver` looks again with AprilTag at full
    resolution, in a small window each.
    """

    def __init__(self, family: str = "tag36h11", *, max_hamming: int = 1) -> None:
        if family not in TAG_DICTIONARIES:
            raise ValueError(f"unknown tag family {family!r}")
        self.family = family
        self.max_hamming = max_hamming
        self._dictionary = cv2.aruco.getPredefinedDictionary(TAG_DICTIONARIES[family][0])
        params = cv2.aruco.DetectorParameters()
        params.adaptiveThreshWinSizeMax = 13  # windows 3 and 13 (step 10)
        # A small blurred tag's contour is rounded: fitted at aruco's default 3 % of its
        # perimeter it keeps more than four vertices and is dropped (measured: 16 px tags
        # turned 45° on camera-like frames); 5 % keeps it a quad.
        params.polygonalApproxAccuracyRate = 0.05
        # AprilTag reads tags whose white ring touches the image border; so must this.
        params.minDistanceToBorder = 0
        self._params = params
        self._detector = cv2.aruco.ArucoDetector(self._dictionary, params)
        self._frame_side = 0

    def find(self, gray: np.ndarray) -> tuple[list[TagDetection], list[np.ndarray]]:
        """Aruco's decodes, not yet checked (corners as aruco gives them: about half a
        pixel inside, for the edge refit to fix), and the (4, 2) corners of every quad it
        could not decode."""
        gray = as_gray(gray)
        self._fit_perimeter_floor(max(gray.shape))
        corners, ids, rejected = self._detector.detectMarkers(gray)
        decoded = [
            TagDetection(self.family, int(i), np.asarray(c, dtype=float).reshape(4, 2))
            for c, i in zip(corners, () if ids is None else ids.ravel(), strict=True)
        ]
        return decoded, [np.asarray(q, dtype=float).reshape(4, 2) for q in rejected]

    def _fit_perimeter_floor(self, frame_side: int) -> None:
        """Hold aruco's smallest quad at ``MIN_PERIMETER_PX`` whatever the frame's size.

        aruco drops contours shorter than a fraction of the frame's longer side (3 % by
        default): 19 px of perimeter at 640 px, 58 px (a 14 px tag) at 1920, 121 px (a
        30 px tag) on a 4032 px photograph, so the larger the image the more of its small
        tags never became candidates. Measured on real photographs downscaled to 3-64 px
        tags and framed at 1920x1440 (``benchmarks/perception_real.py``): 18 of the 28
        tags the same pipeline finds in the unframed images; with the floor in pixels, 28.
        """
        if frame_side != self._frame_side:
            self._params.minMarkerPerimeterRate = MIN_PERIMETER_PX / frame_side
            self._detector.setDetectorParameters(self._params)
            self._frame_side = frame_side

    def check(self, gray: np.ndarray, detection: TagDetection) -> TagDetection | None:
        """The decode with its :func:`code_distance` as ``hamming``, or None past
        ``max_hamming``."""
        distance = code_distance(
            as_gray(gray), detection.corners, self._dictionary, detection.tag_id
        )
        return replace(detection, hamming=distance) if distance <= self.max_hamming else None


def code_distance(
    gray: np.ndarray, corners: np.ndarray, dictionary: cv2.aruco.Dictionary, tag_id: int
) -> int:
    """Bits by which the tag at ``corners`` (TL, TR, BR, BL of the black square) differs
    from ``tag_id``'s code: each data cell is read at its centre (bilinear) against the
    midpoint of the black border and the white ring around it."""
    n = dictionary.markerSize
    cells = n + 2  # the black border is one cell wide
    data = (np.array([(1 + j, 1 + i) for i in range(n) for j in range(n)]) + 0.5) / cells
    ring_in, ring_out = _ring(0, cells - 1) / cells, _ring(-1, cells) / cells
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], np.float32)
    hom = cv2.getPerspectiveTransform(unit, np.asarray(corners, np.float32))
    pts = np.vstack((data, ring_in, ring_out)).astype(np.float32)
    px = cv2.perspectiveTransform(pts[None], hom)[0]
    values = cv2.remap(
        gray,
        px[:, 0].reshape(1, -1),
        px[:, 1].reshape(1, -1),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).reshape(-1)
    values = values.astype(float)
    black = values[n * n : n * n + len(ring_in)].mean()
    white = values[n * n + len(ring_in) :].mean()
    if white - black < 8.0:
        return n * n
    bits = (values[: n * n] > (black + white) / 2.0).astype(np.uint8).reshape(n, n)
    return int(dictionary.getDistanceToId(bits, tag_id, False))


def _ring(lo: int, hi: int) -> np.ndarray:
    """Centres of the cells on the boundary of the square of cells ``lo..hi`` (cell units)."""
    ks = np.arange(lo, hi + 1)
    edge = [(k, e) for k in ks for e in (lo, hi)] + [(e, k) for k in ks[1:-1] for e in (lo, hi)]
    return np.array(edge, dtype=float) + 0.5


def make_detector(
    backend: str = "apriltag", families: Sequence[str] = ("tag36h11",), **options: object
) -> TagDetector:
    """Detector by name: ``"apriltag"`` (pupil-apriltags, default) or ``"aruco"``."""
    if backend == "apriltag":
        return AprilTagDetector(families, **options)  # type: ignore[arg-type]
    if backend == "aruco":
        return ArucoTagDetector(families, **options)  # type: ignore[arg-type]
    raise ValueError(f"unknown detector backend {backend!r} (apriltag, aruco)")
