"""What a real camera does to the light between the lens and the file.

The renderer (:mod:`.sim_camera`) produces the scene's radiance as grey levels; a real
camera then blurs it (motion during the exposure, defocus), darkens the corners
(vignetting), scales it (exposure), adds photon shot noise and read noise, encodes it
with a gamma curve, quantises it to 8 bits and compresses it (JPEG from a webcam or a
still, a block-DCT video codec from a stream). :class:`ImageModel` applies these in
that physical order, so tests and benchmarks can see what a detector tuned on clean
renders loses on photographs.

Motion blur needs the scene, not just the image: :meth:`SimCamera.render` averages
renders along the camera's twist over the exposure (``exposure_s``), so the blur varies
across the image as real motion blur does. :func:`motion_poses` gives those poses.

Video compression uses OpenCV's own FFmpeg encoder. The OpenCV wheels carry no H.264
encoder (``avc1`` fails to open here), so ``"mpeg4"`` uses MPEG-4 Part 2 (``mp4v``): the
same family of 8x8 block-DCT intra coding with quantisation that H.264's I-frames apply
at this bitrate class; a one-frame clip is written and read back, so every frame is an
intra frame.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from pbd.geometry import Matrix, axis_angle, transform

COMPRESSIONS = ("none", "jpeg", "mpeg4")


@dataclass(frozen=True)
class ImageModel:
    """Camera degradations, each off at its default (the identity on an 8-bit image).

    Values are grey levels of an 8-bit image unless stated otherwise.
    """

    #: Gain on the radiance before the sensor (0.6: under-exposed; > 1 clips the whites).
    exposure: float = 1.0
    #: Encoding exponent: ``out = 255 (in / 255) ** (1 / gamma)`` (2.2: an sRGB-like curve).
    gamma: float = 1.0
    #: Relative fall-off at the image corners (``cos⁴``-like; 0.3: corners at 70 %).
    vignetting: float = 0.0
    #: Radius (px) of the defocus disc (the pillbox point-spread function of a lens).
    defocus_px: float = 0.0
    #: Electrons at full white: photon shot noise has variance ``signal * 255 / full_well``
    #: grey levels²; 0 turns it off (a small phone sensor: ~3000, a machine camera: 10000+).
    full_well: float = 0.0
    #: Read noise (rms grey levels), signal-independent.
    read_noise: float = 0.0
    #: Shutter time (s) for motion blur; the twist comes with each render.
    exposure_s: float = 0.0
    #: ``"none"``, ``"jpeg"`` (``quality`` 0..100) or ``"mpeg4"`` (a one-frame video clip).
    compression: str = "none"
    quality: int = 90

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, got {self.compression!r}")
        for name in ("exposure", "gamma"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("vignetting", "defocus_px", "full_well", "read_noise", "exposure_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.vignetting < 1.0:
            raise ValueError(f"vignetting must be in [0, 1), got {self.vignetting}")
        if not 0 <= self.quality <= 100:
            raise ValueError(f"quality must be in 0..100, got {self.quality}")

    def with_(self, **changes: object) -> ImageModel:
        """A copy with some fields changed."""
        return replace(self, **changes)  # type: ignore[arg-type]

    def optics(self, radiance: np.ndarray) -> np.ndarray:
        """Defocus and vignetting of a float radiance image (grey levels)."""
        out = np.asarray(radiance, dtype=np.float32)
        if self.defocus_px > 0.0:
            out = cv2.filter2D(out, -1, pillbox(self.defocus_px), borderType=cv2.BORDER_REPLICATE)
        if self.vignetting > 0.0:
            out = out * _vignette(out.shape, self.vignetting)
        return out

    def sensor(self, radiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Exposure, shot and read noise, gamma, 8-bit quantisation and compression."""
        signal = np.clip(
            np.asarray(radiance, dtype=np.float32) * np.float32(self.exposure), 0.0, 255.0
        )
        variance = np.zeros_like(signal)
        if self.full_well > 0.0:
            variance += signal * np.float32(255.0 / self.full_well)
        if self.read_noise > 0.0:
            variance += np.float32(self.read_noise**2)
        if self.full_well > 0.0 or self.read_noise > 0.0:
            signal = signal + np.sqrt(variance) * rng.standard_normal(
                signal.shape, dtype=np.float32
            )
        signal = np.clip(signal, 0.0, 255.0)
        if self.gamma != 1.0:
            signal = 255.0 * (signal / np.float32(255.0)) ** np.float32(1.0 / self.gamma)
        return compress(np.rint(signal).astype(np.uint8), self.compression, self.quality)

    def apply(self, radiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Everything but motion blur (which needs the scene): radiance → 8-bit image."""
        return self.sensor(self.optics(radiance), rng)


#: Camera-like conditions of the benchmark and the tests: an indoor webcam-class camera
#: (JPEG 80, shot noise at 4000 e⁻ full well plus 2 levels of read noise, slightly out of
#: focus, 25 % vignetting, gamma 2.2 under-exposed to 0.8, 8 ms shutter) and the same
#: camera streaming video (MPEG-4 intra frames instead of JPEG).
CAMERA_LIKE = ImageModel(
    exposure=0.8,
    gamma=2.2,
    vignetting=0.25,
    defocus_px=0.7,
    full_well=4000.0,
    read_noise=2.0,
    exposure_s=0.008,
    compression="jpeg",
    quality=80,
)
CAMERA_LIKE_VIDEO = CAMERA_LIKE.with_(compression="mpeg4")


def pillbox(radius_px: float) -> np.ndarray:
    """Normalised disc kernel of ``radius_px`` with anti-aliased rim (4x supersampled)."""
    r = max(float(radius_px), 1e-3)
    half = math.ceil(r)
    k = 4
    n = (2 * half + 1) * k
    coords = (np.arange(n) + 0.5) / k - (half + 0.5)
    xx, yy = np.meshgrid(coords, coords)
    inside = (xx**2 + yy**2 <= r * r).astype(np.float32)
    kernel = inside.reshape(2 * half + 1, k, 2 * half + 1, k).sum(axis=(1, 3))
    if kernel.sum() == 0.0:  # radius below the sampling: a delta
        kernel[half, half] = 1.0
    return kernel / kernel.sum()


def _vignette(shape: tuple[int, ...], falloff: float) -> np.ndarray:
    """Gain map ``1 - falloff * (r / r_corner)**4``-shaped as ``cos⁴`` of the field angle."""
    h, w = shape[:2]
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((x - (w - 1) / 2.0) ** 2 + (y - (h - 1) / 2.0) ** 2) / (
        ((w - 1) / 2.0) ** 2 + ((h - 1) / 2.0) ** 2
    )
    # cos⁴(θ) with tan θ ∝ r, scaled so the corner gain is 1 - falloff.
    t2 = ((1.0 - falloff) ** -0.5 - 1.0) * r2
    return (1.0 / (1.0 + t2) ** 2).astype(np.float32)


def compress(image: np.ndarray, compression: str, quality: int = 90) -> np.ndarray:
    """Round-trip an 8-bit grey image through an encoder and back."""
    if compression == "none":
        return image
    if compression == "jpeg":
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise RuntimeError("OpenCV could not JPEG-encode the image")
        return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    if compression == "mpeg4":
        return _video_round_trip(image)
    raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")


def _video_round_trip(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "frame.mp4")
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (w, h), True)
        if not writer.isOpened():
            raise RuntimeError("OpenCV's video encoder (mp4v) is not available")
        writer.write(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        writer.release()
        capture = cv2.VideoCapture(path)
        ok, frame = capture.read()
        capture.release()
    if not ok:
        raise RuntimeError("OpenCV could not read back its own mp4v clip")
    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)


def motion_poses(
    world_T_camera: Matrix,
    twist: np.ndarray,
    exposure_s: float,
    focal_px: float,
    near_m: float = 0.2,
) -> list[Matrix]:
    """Camera poses over the exposure, centred on ``world_T_camera``.

    ``twist`` is ``(vx, vy, vz, wx, wy, wz)`` in the camera frame (m/s, rad/s), held
    constant over the shutter time. Enough poses that consecutive ones move the image by
    at most half a pixel for points as near as ``near_m`` (at least 2, at most 32)."""
    tw = np.asarray(twist, dtype=float).reshape(6)
    v, w = tw[:3], tw[3:]
    travel_px = focal_px * exposure_s * (np.linalg.norm(w) + np.linalg.norm(v) / near_m)
    n = int(np.clip(math.ceil(2.0 * travel_px) + 1, 2, 32))
    poses = []
    for t in np.linspace(-exposure_s / 2.0, exposure_s / 2.0, n):
        angle = float(np.linalg.norm(w) * t)
        rot = axis_angle(w, angle) if angle != 0.0 else np.eye(3)
        poses.append(np.asarray(world_T_camera, dtype=float) @ transform(rot, v * t))
    return poses
