"""Simulated camera: renders a table, boxes and AprilTag faces into real pixels.

The sim cell runs the same detector on these images as the real cell does on a
real camera, so the renderer must not flatter the detector: geometry is the
exact pinhole projection of :class:`~pbd.perception.camera.CameraModel`, with the
OpenCV pixel-centre convention (centre of the top-left pixel at ``(0, 0)``), and
lens distortion applied by remapping.

Anti-aliasing is by supersampling with exact coverage: each primitive is drawn into
a patch at ``k`` times the resolution and box-filtered down (``INTER_AREA``) together
with its coverage, which serves as alpha over what is already drawn, so a pixel's
value is the mean of ``k**2`` point samples at sub-pixel centres. Tags are drawn with
``warpPerspective(INTER_NEAREST)`` of the one-texel-per-cell bitmap, which decides per
sample centre which cell (if any) it falls on; ``k`` adapts to the tag's size on
screen (``tag_supersample_px // size``, 3 to 16), so small far tags are sampled finest.
Box faces use ``supersample`` and ``fillConvexPoly``, whose inclusive spans make a
polygon half a (supersampled) pixel too large on each side — harmless there, as no
measurement uses a face's outline; the table is drawn straight in for speed.

Scene frames: the world is z-up. A :class:`SimObject` is a box whose frame sits at
the centre of its bottom face (x, y horizontal, z up), so ``z = table height``
puts it on the table. A :class:`TagFace` frame is at the tag centre, x right and
y up as the printed tag is read, z out of the printed face; ``size_m`` is the
edge of the black square (the AprilTag convention), the one-cell white ring
around it is drawn too. Occlusion is the painter's algorithm (boxes far to near),
right for boxes that do not interpenetrate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from pbd.geometry import Matrix, invert
from pbd.perception.camera import CameraModel
from pbd.perception.image_model import ImageModel, motion_poses
from pbd.perception.pose import square_points

TAG_DICTIONARIES = {
    "tag36h11": (cv2.aruco.DICT_APRILTAG_36h11, 6),
    "tag36h10": (cv2.aruco.DICT_APRILTAG_36h10, 6),
    "tag25h9": (cv2.aruco.DICT_APRILTAG_25h9, 5),
    "tag16h5": (cv2.aruco.DICT_APRILTAG_16h5, 4),
}

_NEAR_M = 0.01
_COVERAGE = np.zeros(256, np.float32)  # per tag mark: 0 outside, 1 black, 2 white
_COVERAGE[1:3] = 1.0
_LIGHT = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
# Box faces: outward normal axis and the four corner sign patterns, counter-clockwise
# seen from outside.
_FACES = (
    ((0, 0, 1), ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1))),
    ((0, 0, -1), ((-1, -1, 0), (-1, 1, 0), (1, 1, 0), (1, -1, 0))),
    ((1, 0, 0), ((1, -1, 0), (1, 1, 0), (1, 1, 1), (1, -1, 1))),
    ((-1, 0, 0), ((-1, -1, 0), (-1, -1, 1), (-1, 1, 1), (-1, 1, 0))),
    ((0, 1, 0), ((-1, 1, 0), (-1, 1, 1), (1, 1, 1), (1, 1, 0))),
    ((0, -1, 0), ((-1, -1, 0), (1, -1, 0), (1, -1, 1), (-1, -1, 1))),
)


@dataclass(frozen=True)
class TagFace:
    """An AprilTag printed on an object (or on the world, for free tags)."""

    tag_id: int
    size_m: float
    object_T_tag: np.ndarray = field(default_factory=lambda: np.eye(4))
    family: str = "tag36h11"


@dataclass(frozen=True)
class SimObject:
    """A box of ``size_xyz`` (m) at ``world_T_object`` (bottom-face centre) with tags."""

    size_xyz: tuple[float, float, float]
    world_T_object: np.ndarray
    tags: Sequence[TagFace] = ()
    grey: float = 170.0


@dataclass(frozen=True)
class SimTable:
    """The horizontal table top: a rectangle at height ``height_m`` in the world."""

    height_m: float = 0.0
    size_xy: tuple[float, float] = (2.0, 2.0)
    centre_xy: tuple[float, float] = (0.0, 0.0)
    grey: float = 110.0


@dataclass(frozen=True)
class SimScene:
    """Everything the simulated camera can see; independent of any cell model."""

    table: SimTable | None = None
    objects: Sequence[SimObject] = ()
    tags: Sequence[TagFace] = ()  # free tags: ``object_T_tag`` is ``world_T_tag``


@lru_cache(maxsize=4096)
def tag_texture(family: str, tag_id: int) -> np.ndarray:
    """Tag bitmap, one texel per cell, with its white one-cell ring (uint8 0/255)."""
    try:
        dict_id, bits = TAG_DICTIONARIES[family]
    except KeyError:
        raise ValueError(
            f"unknown tag family {family!r}; known: {sorted(TAG_DICTIONARIES)}"
        ) from None
    dictionary = cv2.aruco.getPredefinedDictionary(dict_id)
    if not 0 <= tag_id < dictionary.bytesList.shape[0]:
        raise ValueError(f"tag id {tag_id} is not in {family}")
    marker = cv2.aruco.generateImageMarker(dictionary, tag_id, bits + 2, borderBits=1)
    tex = cv2.copyMakeBorder(marker, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=255)
    tex.setflags(write=False)
    return tex


def tag_corners(tag: TagFace) -> np.ndarray:
    """Black-square corners (4, 3) in the tag frame: top-left, top-right, bottom-right,
    bottom-left as the tag is read (the order of OpenCV's ``SOLVEPNP_IPPE_SQUARE``)."""
    return square_points(tag.size_m)


class SimCamera:
    """Renders grey-scale images of a :class:`SimScene` as seen by ``camera``."""

    def __init__(
        self,
        camera: CameraModel,
        *,
        supersample: int = 2,
        tag_supersample_px: int = 384,
        noise_sigma: float = 0.0,
        blur_sigma_px: float = 0.0,
        contrast: float = 1.0,
        black: float = 25.0,
        white: float = 230.0,
        background: float = 60.0,
        rng: np.random.Generator | None = None,
        image_model: ImageModel | None = None,
    ) -> None:
        if supersample < 1:
            raise ValueError("supersample must be >= 1")
        self.camera = camera
        self.supersample = supersample
        self.tag_supersample_px = tag_supersample_px
        self.noise_sigma = noise_sigma
        self.blur_sigma_px = blur_sigma_px
        self.contrast = contrast
        self.black = black
        self.white = white
        self.background = background
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.image_model = image_model
        c = camera
        self._remap = None
        self._ray_grid: np.ndarray | None = None
        if c.has_distortion:
            # Each (distorted) output pixel samples the ideal image where its ray lands.
            grid = np.mgrid[0 : c.height, 0 : c.width][::-1].reshape(2, -1).T.astype(float)
            ideal = c.undistort_pixels(grid).reshape(c.height, c.width, 2).astype(np.float32)
            self._remap = (ideal[..., 0], ideal[..., 1])
        m, w, h = 1.0, c.width, c.height
        # Frustum (one pixel larger than the image) as half-spaces a.p + d >= 0, camera frame.
        self._clip_planes = np.array(
            [
                [0.0, 0.0, 1.0, -_NEAR_M],
                [c.fx, 0.0, c.cx + m, 0.0],
                [-c.fx, 0.0, (w - 1 + m) - c.cx, 0.0],
                [0.0, c.fy, c.cy + m, 0.0],
                [0.0, -c.fy, (h - 1 + m) - c.cy, 0.0],
            ]
        )

    def render(
        self, scene: SimScene, world_T_camera: np.ndarray, twist: np.ndarray | None = None
    ) -> np.ndarray:
        """Image (height, width) uint8 of ``scene`` from the camera at ``world_T_camera``.

        ``twist`` (camera frame ``vx, vy, vz, wx, wy, wz``, m/s and rad/s) is the camera's
        velocity during the exposure: with an ``image_model`` whose ``exposure_s`` is set,
        the image is the mean of renders along it (motion blur that varies across the image
        as real motion blur does)."""
        model = self.image_model
        if (
            model is not None
            and model.exposure_s > 0.0
            and twist is not None
            and np.any(np.asarray(twist, dtype=float) != 0.0)
        ):
            poses = motion_poses(
                world_T_camera, twist, model.exposure_s, max(self.camera.fx, self.camera.fy)
            )
            img = self._radiance(scene, poses[0])
            for pose in poses[1:]:
                img += self._radiance(scene, pose)
            img /= np.float32(len(poses))
        else:
            img = self._radiance(scene, world_T_camera)
        return self._finish(img)

    def render_depth(self, scene: SimScene, world_T_camera: np.ndarray) -> np.ndarray:
        """Depth (height, width) float32, metres along the optical axis, aligned to
        :meth:`render`'s image (the same faces through the same camera, distortion
        included); NaN where no surface is. Exact per pixel centre: each pixel's ray met
        with each face's rectangle, the nearest kept (a z-buffer), no noise."""
        cam_T_world = invert(np.asarray(world_T_camera, dtype=float))
        c = self.camera
        depth = np.full((c.height, c.width), np.inf, np.float32)
        if scene.table is not None:
            t = scene.table
            sx, sy = t.size_xy[0] / 2.0, t.size_xy[1] / 2.0
            x0, y0 = t.centre_xy
            corners = np.array([[x0 - sx, y0 - sy], [x0 + sx, y0 - sy],
                                [x0 + sx, y0 + sy], [x0 - sx, y0 + sy]])  # fmt: skip
            self._depth_face(depth, np.column_stack((corners, np.full(4, t.height_m))),
                             cam_T_world)  # fmt: skip
        for obj in scene.objects:
            half = np.array([obj.size_xyz[0] / 2.0, obj.size_xyz[1] / 2.0, obj.size_xyz[2]])
            w_T_o = np.asarray(obj.world_T_object, dtype=float)
            for _, signs in _FACES:
                world = (np.array(signs, dtype=float) * half) @ w_T_o[:3, :3].T + w_T_o[:3, 3]
                self._depth_face(depth, world, cam_T_world)
        depth[np.isinf(depth)] = np.nan
        return depth

    def _rays(self) -> np.ndarray:
        """Each output pixel centre's ray (x/z, y/z, 1) in the camera frame, (h, w, 3),
        through the camera's distortion."""
        if self._ray_grid is None:
            c = self.camera
            u, v = np.meshgrid(np.arange(c.width, dtype=float), np.arange(c.height, dtype=float))
            ideal = c.undistort_pixels(np.column_stack((u.ravel(), v.ravel())))
            self._ray_grid = np.dstack(
                ((ideal[:, 0] - c.cx) / c.fx, (ideal[:, 1] - c.cy) / c.fy, np.ones(u.size))
            ).reshape(c.height, c.width, 3)
        return self._ray_grid

    def _depth_face(self, depth: np.ndarray, world: np.ndarray, cam_T_world: Matrix) -> None:
        """Write a rectangular face's depth (corners in order) where it is nearer than
        what is there: every pixel of its image's bounding box whose ray meets the
        rectangle."""
        c = self.camera
        cam = world @ cam_T_world[:3, :3].T + cam_T_world[:3, 3]
        if np.all(cam[:, 2] <= _NEAR_M):
            return
        x0, y0, x1, y1 = 0, 0, c.width, c.height
        if np.all(cam[:, 2] > _NEAR_M):  # its edges' image bounds it (distortion bends them)
            edges = np.concatenate([cam[i] + np.linspace(0, 1, 9)[:, None] * (cam[(i + 1) % 4]
                                    - cam[i]) for i in range(4)])  # fmt: skip
            px = c.project(edges)
            x0, y0 = np.maximum(np.floor(px.min(axis=0)).astype(int) - 2, 0)
            x1, y1 = np.minimum(np.ceil(px.max(axis=0)).astype(int) + 3, (c.width, c.height))
            if x1 <= x0 or y1 <= y0:
                return
        e1, e2 = cam[1] - cam[0], cam[3] - cam[0]
        normal = np.cross(e1, e2)
        normal /= np.linalg.norm(normal)
        ray = self._rays()[y0:y1, x0:x1]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (normal @ cam[0]) / (ray @ normal)
            hit = ray * z[..., None] - cam[0]
            a, b = hit @ e1 / (e1 @ e1), hit @ e2 / (e2 @ e2)
        on_face = (a >= 0.0) & (a <= 1.0) & (b >= 0.0) & (b <= 1.0) & (z > _NEAR_M)
        region = depth[y0:y1, x0:x1]
        region[on_face] = np.minimum(region[on_face], z[on_face].astype(np.float32))

    def _radiance(self, scene: SimScene, world_T_camera: np.ndarray) -> np.ndarray:
        """The scene's grey levels (float32) before any camera effect."""
        cam_T_world = invert(np.asarray(world_T_camera, dtype=float))
        img = np.full((self.camera.height, self.camera.width), self.background, np.float32)
        if scene.table is not None:
            self._draw_table(img, scene.table, cam_T_world)
        for tag in scene.tags:
            self._draw_tag(img, tag, cam_T_world @ tag.object_T_tag)
        cam_pos = np.asarray(world_T_camera, dtype=float)[:3, 3]

        def distance(obj: SimObject) -> float:
            centre = obj.world_T_object[:3, :3] @ [0.0, 0.0, obj.size_xyz[2] / 2.0]
            return float(np.linalg.norm(obj.world_T_object[:3, 3] + centre - cam_pos))

        for obj in sorted(scene.objects, key=distance, reverse=True):
            self._draw_box(img, obj, cam_T_world)
            for tag in obj.tags:
                self._draw_tag(img, tag, cam_T_world @ obj.world_T_object @ tag.object_T_tag)
        return img

    # ----------------------------------------------------------------- drawing
    def _draw_table(self, img: np.ndarray, table: SimTable, cam_T_world: Matrix) -> None:
        sx, sy = table.size_xy[0] / 2.0, table.size_xy[1] / 2.0
        x0, y0 = table.centre_xy
        corners = np.array(
            [[x0 - sx, y0 - sy], [x0 + sx, y0 - sy], [x0 + sx, y0 + sy], [x0 - sx, y0 + sy]]
        )
        world = np.column_stack((corners, np.full(4, table.height_m)))
        normal_cam = cam_T_world[:3, 2]
        if normal_cam @ (cam_T_world[:3, :3] @ world[0] + cam_T_world[:3, 3]) >= 0.0:
            return  # looking at the underside
        self._fill(
            img,
            world,
            cam_T_world,
            table.grey * self._shade(np.array([0.0, 0.0, 1.0])),
            supersample=1,
        )

    def _draw_box(self, img: np.ndarray, obj: SimObject, cam_T_world: Matrix) -> None:
        half = np.array([obj.size_xyz[0] / 2.0, obj.size_xyz[1] / 2.0, obj.size_xyz[2]])
        w_T_o = np.asarray(obj.world_T_object, dtype=float)
        c_T_o = cam_T_world @ w_T_o
        for axis, signs in _FACES:
            pts_obj = np.array(signs, dtype=float) * half
            pts_cam = pts_obj @ c_T_o[:3, :3].T + c_T_o[:3, 3]
            normal_cam = c_T_o[:3, :3] @ np.array(axis, dtype=float)
            if normal_cam @ pts_cam.mean(axis=0) >= 0.0:
                continue  # back face
            world = pts_obj @ w_T_o[:3, :3].T + w_T_o[:3, 3]
            grey = obj.grey * self._shade(w_T_o[:3, :3] @ np.array(axis, dtype=float))
            self._fill(img, world, cam_T_world, grey)

    def _roi(self, px: np.ndarray) -> tuple[int, int, int, int] | None:
        w, h = self.camera.width, self.camera.height
        x0 = max(int(np.floor(px[:, 0].min() + 0.5)), 0)
        y0 = max(int(np.floor(px[:, 1].min() + 0.5)), 0)
        x1 = min(int(np.floor(px[:, 0].max() + 0.5)) + 1, w)
        y1 = min(int(np.floor(px[:, 1].max() + 0.5)) + 1, h)
        return None if x1 <= x0 or y1 <= y0 else (x0, y0, x1, y1)

    @staticmethod
    def _patch_map(k: int, x0: int, y0: int) -> np.ndarray:
        """Output pixel coordinates → coordinates in a k-times supersampled patch at (x0, y0)."""
        return np.array(
            [[k, 0.0, k * (0.5 - x0) - 0.5], [0.0, k, k * (0.5 - y0) - 0.5], [0.0, 0.0, 1.0]]
        )

    @staticmethod
    def _composite(
        img: np.ndarray,
        roi: tuple[int, int, int, int],
        value_hi: np.ndarray | float,
        alpha_hi: np.ndarray,
    ) -> None:
        """Box-filter a supersampled patch down and lay it over ``img`` ("over" operator);
        an array ``value_hi`` is premultiplied by the coverage ``alpha_hi`` already."""
        x0, y0, x1, y1 = roi
        size = (x1 - x0, y1 - y0)
        alpha = cv2.resize(alpha_hi, size, interpolation=cv2.INTER_AREA)
        if isinstance(value_hi, np.ndarray):
            value = cv2.resize(value_hi, size, interpolation=cv2.INTER_AREA)
        else:
            value = np.float32(value_hi) * alpha
        region = img[y0:y1, x0:x1]
        region *= 1.0 - alpha
        region += value

    def _fill(
        self,
        img: np.ndarray,
        world: np.ndarray,
        cam_T_world: Matrix,
        grey: float,
        supersample: int | None = None,
    ) -> None:
        """Flat polygon; ``supersample=1`` draws it straight in (the table: large, its
        outline rarely in view and never measured)."""
        cam = world @ cam_T_world[:3, :3].T + cam_T_world[:3, 3]
        poly = _clip(cam, self._clip_planes)
        if len(poly) < 3:
            return
        px = self.camera.matrix @ poly.T
        px = (px[:2] / px[2]).T
        roi = self._roi(px)
        if roi is None:
            return
        k = self.supersample if supersample is None else supersample
        grey = float(np.clip(grey, 0.0, 255.0))
        shift = 4
        if k == 1:
            cv2.fillConvexPoly(
                img, np.round(px * (1 << shift)).astype(np.int32), grey, cv2.LINE_8, shift
            )
            return
        x0, y0, x1, y1 = roi
        pk = (np.column_stack((px, np.ones(len(px)))) @ self._patch_map(k, x0, y0).T)[:, :2]
        mask = np.zeros(((y1 - y0) * k, (x1 - x0) * k), np.float32)
        cv2.fillConvexPoly(
            mask, np.round(pk * (1 << shift)).astype(np.int32), 1.0, cv2.LINE_8, shift
        )
        self._composite(img, roi, grey, mask)

    def _draw_tag(self, img: np.ndarray, tag: TagFace, cam_T_tag: Matrix) -> None:
        tex = tag_texture(tag.family, tag.tag_id)
        n = tex.shape[0]
        cell = tag.size_m / (n - 2)
        half = n * cell / 2.0
        outer = np.array(
            [[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]]
        )
        cam = outer @ cam_T_tag[:3, :3].T + cam_T_tag[:3, 3]
        if np.any(cam[:, 2] < _NEAR_M) or cam_T_tag[:3, 2] @ cam_T_tag[:3, 3] >= 0.0:
            return  # behind the camera or seen from the back
        px = self.camera.matrix @ cam.T
        px = (px[:2] / px[2]).T
        roi = self._roi(px)
        if roi is None:
            return
        x0, y0, x1, y1 = roi
        k = int(np.clip(self.tag_supersample_px // max(x1 - x0, y1 - y0), 3, 16))
        texel_to_tag = np.array(
            [
                [cell, 0.0, cell * (0.5 - n / 2.0)],
                [0.0, -cell, cell * (n / 2.0 - 0.5)],
                [0.0, 0.0, 1.0],
            ]
        )
        plane = np.column_stack((cam_T_tag[:3, 0], cam_T_tag[:3, 1], cam_T_tag[:3, 3]))
        h = self._patch_map(k, x0, y0) @ self.camera.matrix @ plane @ texel_to_tag
        size = ((x1 - x0) * k, (y1 - y0) * k)
        # Levels 1..2 mark the tag, 0 the outside: one warp gives value and coverage.
        marks = np.where(tex > 127, 2, 1).astype(np.uint8)
        hi = cv2.warpPerspective(
            marks, h, size, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        premultiplied = np.zeros(256, np.float32)
        premultiplied[1:3] = self.black, self.white
        self._composite(img, roi, cv2.LUT(hi, premultiplied), cv2.LUT(hi, _COVERAGE))

    def _shade(self, normal_world: np.ndarray) -> float:
        return 0.55 + 0.45 * max(0.0, float(normal_world @ _LIGHT))

    def _finish(self, img: np.ndarray) -> np.ndarray:
        out = img
        if self._remap is not None:
            out = cv2.remap(
                out,
                self._remap[0],
                self._remap[1],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
        if self.contrast != 1.0:
            mid = (self.black + self.white) / 2.0
            out = mid + (out - mid) * np.float32(self.contrast)
        if self.blur_sigma_px > 0.0:
            out = cv2.GaussianBlur(out, (0, 0), self.blur_sigma_px)
        if self.noise_sigma > 0.0:
            out = out + self.rng.normal(0.0, self.noise_sigma, out.shape).astype(np.float32)
        if self.image_model is not None:
            return self.image_model.apply(out, self.rng)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _clip(poly: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex 3D polygon by half-spaces ``a.p + d >= 0``."""
    pts = list(poly)
    for a0, a1, a2, d in planes:
        if not pts:
            break
        a = np.array([a0, a1, a2])
        out = []
        for i, p in enumerate(pts):
            q = pts[(i + 1) % len(pts)]
            dp, dq = a @ p + d, a @ q + d
            if dp >= 0.0:
                out.append(p)
            if (dp >= 0.0) != (dq >= 0.0):
                out.append(p + (q - p) * (dp / (dp - dq)))
        pts = out
    return np.array(pts).reshape(-1, 3)
