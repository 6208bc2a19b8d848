"""A printed calibration board of AprilTags (an AprilGrid), its layout and its print.

The layout is Kalibr's AprilGrid: ``rows`` x ``cols`` tags whose black squares are
``tag_size_m`` wide, ``spacing`` x ``tag_size_m`` apart. The board frame has its origin
at the bottom-left corner of the bottom-left tag's black square, x along the rows, y up
the columns, z out of the printed face; tag ids run from ``first_id`` along x, then up
(Kalibr's numbering). Every tag contributes its four black-square corners, so the
board's points come from the same detector and edge refit the perceiver uses, and one
tag hidden or misread costs four points, not the board.

The print is at true scale: a vector PDF (points of 1/72 inch, so a printer at 100 %
keeps every edge exact) or a PNG whose ``pHYs`` chunk states its dots per inch. Both
carry a 50 mm scale bar to check the print with a ruler.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from pbd.geometry import Matrix, transform
from pbd.perception.pose import square_points
from pbd.perception.sim_camera import TAG_DICTIONARIES, SimObject, TagFace, tag_texture

_MM_PER_INCH = 25.4
_PT_PER_M = 72.0 / 0.0254
_SCALE_BAR_M = 0.05


@dataclass(frozen=True)
class AprilGrid:
    """Kalibr-style AprilGrid (defaults fit an A4 sheet: 6 x 6 tags of 24 mm)."""

    rows: int = 6
    cols: int = 6
    tag_size_m: float = 0.024
    spacing: float = 0.3
    family: str = "tag36h11"
    first_id: int = 0

    def __post_init__(self) -> None:
        if self.rows < 2 or self.cols < 2:
            raise ValueError(f"a board needs at least 2 x 2 tags, got {self.rows} x {self.cols}")
        if self.tag_size_m <= 0.0:
            raise ValueError(f"tag size must be positive, got {self.tag_size_m}")
        if self.spacing < 0.25:
            # Each tag's white ring is one cell (1/8 of 36h11's square) wide on each side.
            raise ValueError(
                f"spacing must be at least 0.25 (the tags' white rings), got {self.spacing}"
            )
        if self.family not in TAG_DICTIONARIES:
            raise ValueError(
                f"unknown tag family {self.family!r}; known: {sorted(TAG_DICTIONARIES)}"
            )
        count = cv2.aruco.getPredefinedDictionary(TAG_DICTIONARIES[self.family][0]).bytesList.shape[
            0
        ]
        if self.first_id < 0 or self.first_id + self.rows * self.cols > count:
            raise ValueError(
                f"ids {self.first_id}..{self.first_id + self.rows * self.cols - 1} "
                f"are not all in {self.family} (0..{count - 1})"
            )

    @property
    def ids(self) -> range:
        return range(self.first_id, self.first_id + self.rows * self.cols)

    @property
    def pitch_m(self) -> float:
        """Centre-to-centre distance of neighbouring tags."""
        return self.tag_size_m * (1.0 + self.spacing)

    @property
    def extent_m(self) -> tuple[float, float]:
        """Width and height of the black squares' hull (the measured area)."""
        return (
            self.cols * self.pitch_m - self.spacing * self.tag_size_m,
            self.rows * self.pitch_m - self.spacing * self.tag_size_m,
        )

    def board_T_tag(self, tag_id: int) -> Matrix:
        """Pose of a tag in the board frame."""
        if tag_id not in self.ids:
            raise ValueError(f"tag {tag_id} is not on this board ({self.ids[0]}..{self.ids[-1]})")
        k = tag_id - self.first_id
        row, col = divmod(k, self.cols)
        half = self.tag_size_m / 2.0
        return transform(None, (col * self.pitch_m + half, row * self.pitch_m + half, 0.0))

    def object_points(self, tag_id: int) -> np.ndarray:
        """The tag's black-square corners TL, TR, BR, BL (4, 3) in the board frame."""
        pose = self.board_T_tag(tag_id)
        return square_points(self.tag_size_m) + pose[:3, 3]

    def describe(self) -> str:
        return (
            f"AprilGrid {self.rows}x{self.cols} {self.family}, "
            f"tags {self.tag_size_m * 1e3:g} mm, spacing {self.spacing:g}, "
            f"ids {self.ids[0]}-{self.ids[-1]}"
        )

    # ------------------------------------------------------------------ sim and print
    def sim_object(
        self,
        world_T_board: Matrix,
        margin: float = 1.0,
        thickness_m: float = 0.003,
        grey: float = 235.0,
    ) -> SimObject:
        """The board as the simulated camera renders it: a thin white plate with the tags
        on its face, ``margin`` tag widths of white around the grid."""
        w, h = self.extent_m
        pad = margin * self.tag_size_m
        centre = transform(None, (w / 2.0, h / 2.0, -thickness_m))
        tags = [
            TagFace(
                i,
                self.tag_size_m,
                transform(None, (0.0, 0.0, thickness_m))
                @ _shift(-w / 2.0, -h / 2.0)
                @ self.board_T_tag(i),
                self.family,
            )
            for i in self.ids
        ]
        return SimObject(
            (w + 2 * pad, h + 2 * pad, thickness_m), world_T_board @ centre, tags, grey
        )

    def page_m(self, margin_m: float = 0.015) -> tuple[float, float]:
        """Paper size of the print: the grid, its margins and the scale bar below it."""
        w, h = self.extent_m
        return w + 2 * margin_m, h + 2 * margin_m + 0.012

    def to_png(self, dpi: float = 300.0) -> bytes:
        """The print as a grey PNG at ``dpi`` dots per inch (stated in its pHYs chunk)."""
        if dpi < 72.0:
            raise ValueError(f"dpi must be at least 72, got {dpi}")
        px_per_m = dpi / (_MM_PER_INCH * 1e-3)
        pw, ph = self.page_m()
        img = np.full((round(ph * px_per_m), round(pw * px_per_m)), 255, np.uint8)
        for x, y, w, h in self._black_rects():
            # Page y grows upwards; image rows grow downwards.
            x0, x1 = round(x * px_per_m), round((x + w) * px_per_m)
            y0, y1 = round((ph - y - h) * px_per_m), round((ph - y) * px_per_m)
            img[y0:y1, x0:x1] = 0
        ok, buf = cv2.imencode(".png", img)
        if not ok:
            raise RuntimeError("OpenCV could not encode the board as PNG")
        return png_with_scale(buf.tobytes(), px_per_m)

    def to_pdf(self) -> bytes:
        """The print as a one-page vector PDF at true scale (print at 100 %, no fitting)."""
        pw, ph = self.page_m()
        ops = ["0 g"]
        for x, y, w, h in self._black_rects():
            ops.append(
                f"{x * _PT_PER_M:.3f} {y * _PT_PER_M:.3f} {w * _PT_PER_M:.3f} "
                f"{h * _PT_PER_M:.3f} re f"
            )
        text = f"{self.describe()} - print at 100 %; the bar is 50 mm"
        ops.append(
            f"BT /F1 7 Tf {0.015 * _PT_PER_M + (_SCALE_BAR_M + 0.005) * _PT_PER_M:.2f} "
            f"{0.008 * _PT_PER_M:.2f} Td ({_pdf_text(text)}) Tj ET"
        )
        return _pdf(pw * _PT_PER_M, ph * _PT_PER_M, "\n".join(ops))

    def _black_rects(self) -> list[tuple[float, float, float, float]]:
        """Black cells and the scale bar as page rectangles (x, y, w, h in metres, origin
        at the page's bottom-left)."""
        margin = 0.015
        bar_space = 0.012
        cells = TAG_DICTIONARIES[self.family][1] + 2  # the black square in cells
        cell = self.tag_size_m / cells
        rects = []
        for tag_id in self.ids:
            tex = tag_texture(self.family, tag_id)[1:-1, 1:-1]  # without the white ring
            cx, cy = self.board_T_tag(tag_id)[:2, 3]
            left = margin + cx - self.tag_size_m / 2.0
            top = margin + bar_space + cy + self.tag_size_m / 2.0
            for r in range(cells):
                c = 0
                while c < cells:  # runs of black cells along a row: fewer rectangles
                    if tex[r, c] > 127:
                        c += 1
                        continue
                    start = c
                    while c < cells and tex[r, c] <= 127:
                        c += 1
                    rects.append(
                        (left + start * cell, top - (r + 1) * cell, (c - start) * cell, cell)
                    )
        rects.append((margin, 0.004, _SCALE_BAR_M, 0.002))
        return rects


def _shift(x: float, y: float) -> Matrix:
    return transform(None, (x, y, 0.0))


def png_with_scale(png: bytes, px_per_m: float) -> bytes:
    """Insert a pHYs chunk (pixels per metre) after the PNG's IHDR chunk."""
    ihdr_end = 8 + 4 + 4 + 13 + 4
    ppm = round(px_per_m)
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    return png[:ihdr_end] + chunk + png[ihdr_end:]


def _pdf_text(text: str) -> str:
    return text.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")


def _pdf(width_pt: float, height_pt: float, content: str) -> bytes:
    """A minimal one-page PDF 1.4 with Helvetica for its one line of text."""
    stream = content.encode("latin-1")
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {width_pt:.3f} {height_pt:.3f}] "
            f"/Resources << /Font << /F1 5 0 R >> >> /Contents 4 0 R >>"
        ).encode(),
        b"<< /Length " + str(len(stream)).encode() + b" >>\nstream\n" + stream + b"\nendstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>",
    ]
    out = bytearray(b"%PDF-1.4\n")
    offsets = []
    for k, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{k} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    for off in offsets:
        out += f"{off:010d} 00000 n \n".encode()
    out += (
        f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n"
    ).encode()
    return bytes(out)
