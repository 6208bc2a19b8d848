"""Sub-pixel refinement of a tag's four corners by fitting its four outer edges.

A 40 mm tag at 1 m is ~22 px wide; 1 mm of depth there is 0.02 px of apparent
size, finer than any backend's corners (pupil-apriltags: ~0.09 px rms on exact
renders). So each outer edge of the black square is fitted to the real pixels
around it — those within the black border on one side and the white ring on the
other, clear of the corners (the band is found per edge through the tag's
homography, so it stays right under perspective). Each pixel is modelled exactly
as what a camera integrates: a straight black/white step, blurred by a Gaussian
of width ``sigma`` and box-filtered by the pixel square. The five unknowns per
edge (offset, angle, black, white, sigma) are found by damped Gauss-Newton. No
interpolation, so no sampling-phase bias; a model
that is exact for the clean and the blurred image, so no bias from where the
band happens to sit. Corners are the intersections of adjacent fitted lines.

An edge whose fit leaves ``max_shift_px``, turns by more than 0.1 rad or finds
too little contrast is refused, and that tag keeps its input corners with the status
``"refused"``: its quad disagrees with its own pixels (measured: pupil-apriltags'
decimated, blurred quad search sometimes lands 1.5-2 px off on small blurred tags).

The per-pixel work (four error functions per pixel and iteration, ~1,300 pixels per
frame of four tags) runs compiled (numba): as numpy array operations the refit cost
1.9 ms a frame, nearly all of it call overhead on arrays this small; compiled, 0.5 ms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import cv2
import numpy as np
from numba import njit

from pbd.spd import solve_spd

REFINED, TOO_SMALL, REFUSED = "refined", "too_small", "refused"
_STATUS = (TOO_SMALL, REFUSED, REFINED)  # the kernel's status codes 0, 1, 2
_ITERATIONS = 4  # Gauss-Newton steps: from the blur's moment estimate, 3 reach ~1e-4 px
_MIN_CONTRAST = 8.0
_MIN_PIXELS = 12
_ACROSS = 7  # lattice rows across an edge (spacing <= 0.75 px for a 2 x 2.5 px band)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_INV_SQRT_2 = 1.0 / math.sqrt(2.0)
_SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]], np.float32)
_MIDS = (_SQUARE + np.roll(_SQUARE, -1, axis=0)) / 2.0
_IDENTITY = np.arange(256, dtype=np.uint8)


def refine_corners(
    gray: np.ndarray,
    quads: Sequence[np.ndarray],
    cells: Sequence[int],
    *,
    max_band_px: float = 2.5,
    max_pixels_per_edge: int = 120,
    max_shift_px: float = 1.0,
    response: np.ndarray | None = None,
) -> tuple[list[np.ndarray], list[str]]:
    """Refined (4, 2) corners per quad (``cells``: black-square width in cells, 8 for
    36h11) and a status per quad: ``"refined"``; ``"too_small"`` (cells too small or
    edges out of the image to fit: corners returned unchanged); ``"refused"`` (the
    pixels disagree with the quad by more than ``max_shift_px``: corners unchanged,
    and the quad is suspect).

    ``response`` (256 grey levels, uint8) maps each pixel before the fit, e.g. a gamma
    camera's inverse curve: the same fit as on ``cv2.LUT(gray, response)``, but only
    the few thousand pixels the edges read are mapped, not the whole frame."""
    img = np.ascontiguousarray(gray)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(
            f"refine_corners needs an 8-bit grey image, got {img.dtype} of shape {img.shape}"
        )
    lut = _IDENTITY if response is None else np.ascontiguousarray(response)
    if lut.shape != (256,) or lut.dtype != np.uint8:
        raise ValueError(
            f"response must be 256 uint8 grey levels, got {lut.dtype} of shape {lut.shape}"
        )
    if not lut.flags.writeable:
        lut = lut.copy()  # a read-only array is another type to numba: a compile mid-run
    out = [np.asarray(q, dtype=float).copy() for q in quads]
    if not out:
        return out, []
    q = np.array(out)  # (T, 4, 2)
    # Where the first data cell starts (inside) and the white ring ends (outside), at
    # each edge's middle, through the tag's homography.
    inner, outer = np.empty_like(q), np.empty_like(q)
    for t, (quad, n_cells) in enumerate(zip(q, cells, strict=True)):
        hom = cv2.getPerspectiveTransform(_SQUARE, quad.astype(np.float32))
        probed = cv2.perspectiveTransform(_probes(n_cells), hom)[0]
        inner[t], outer[t] = probed[:4], probed[4:]
    corners, codes = _refine_quads(
        img, lut, q, inner, outer, max_band_px, max(max_pixels_per_edge // _ACROSS, 4), max_shift_px
    )
    status = [_STATUS[c] for c in codes]
    for t, st in enumerate(status):
        if st == REFINED:
            out[t] = corners[t]
    return out, status


@lru_cache(maxsize=8)
def _probes(n_cells: int) -> np.ndarray:
    """Edge midpoints of the first data cell and of the white ring's outer edge, in the
    unit square of a tag ``n_cells`` wide: the same for every tag of a family."""
    probes = np.concatenate((_MIDS * (1.0 - 2.0 / n_cells), _MIDS * (1.0 + 2.0 / n_cells)))
    probes = probes[None].astype(np.float32)
    probes.flags.writeable = False
    return probes


@njit(cache=True)
def _refine_quads(
    img: np.ndarray,
    lut: np.ndarray,
    quads: np.ndarray,
    inner: np.ndarray,
    outer: np.ndarray,
    max_band_px: float,
    n_along: int,
    max_shift_px: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Fit every edge of every quad (pixels read through ``lut``); corners (T, 4, 2) and
    a status code per quad."""
    n_tags = quads.shape[0]
    corners = quads.copy()
    codes = np.zeros(n_tags, np.int64)
    lines = np.empty((4, 3))  # per edge: unit normal (x, y) and offset, n . p = offset
    for t in range(n_tags):
        centre = np.empty(2)
        for i in range(2):
            centre[i] = (quads[t, 0, i] + quads[t, 1, i] + quads[t, 2, i] + quads[t, 3, i]) / 4.0
        fitted = believed = 0
        for j in range(4):
            state = _fit_quad_edge(
                img,
                lut,
                quads[t, j],
                quads[t, (j + 1) % 4],
                centre,
                inner[t, j],
                outer[t, j],
                max_band_px,
                n_along,
                max_shift_px,
                lines[j],
            )
            fitted += state >= 1
            believed += state == 2
        if fitted < 4:
            continue  # TOO_SMALL
        codes[t] = 1  # REFUSED unless every edge fits and the corners stay close
        if believed < 4:
            continue
        worst = 0.0
        for j in range(4):
            a, b = lines[(j + 3) % 4], lines[j]  # corner j is where edge j - 1 meets edge j
            det = a[0] * b[1] - b[0] * a[1]
            corners[t, j, 0] = (a[2] * b[1] - b[2] * a[1]) / det
            corners[t, j, 1] = (a[0] * b[2] - b[0] * a[2]) / det
            worst = max(
                worst,
                abs(corners[t, j, 0] - quads[t, j, 0]),
                abs(corners[t, j, 1] - quads[t, j, 1]),
            )
        if math.isfinite(worst) and worst <= 2.0 * max_shift_px:
            codes[t] = 2
    return corners, codes


@njit(cache=True)
def _fit_quad_edge(
    img: np.ndarray,
    lut: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    centre: np.ndarray,
    inner: np.ndarray,
    outer: np.ndarray,
    max_band_px: float,
    n_along: int,
    max_shift_px: float,
    line: np.ndarray,
) -> int:
    """Fit the edge from corner ``a`` to ``b`` into ``line``: 0 too few pixels to fit,
    1 fitted but refused, 2 fitted and believed.

    The candidate pixels are a lattice laid along the edge, between the first data cell
    (``inner``) and the end of the white ring (``outer``), clear of the corners, rounded
    to real pixel centres and taken once each."""
    h, w = img.shape
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    tx, ty = (b[0] - a[0]) / length, (b[1] - a[1]) / length
    mx, my = (a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0
    nx, ny = ty, -tx
    if nx * (mx - centre[0]) + ny * (my - centre[1]) < 0.0:
        nx, ny = -nx, -ny  # outward
    band_in = min(max_band_px, 0.75 * (nx * (mx - inner[0]) + ny * (my - inner[1])))
    band_out = min(max_band_px, 0.75 * (nx * (outer[0] - mx) + ny * (outer[1] - my)))
    half_len = length / 2.0 - max(band_in, band_out) - 1.0
    if min(band_in, band_out) < 0.9 or half_len < 2.0:
        return 0
    lin = np.empty(n_along * _ACROSS, np.int64)
    k = 0
    for iu in range(n_along):
        along = half_len * (-1.0 + 2.0 * iu / (n_along - 1))
        for iv in range(_ACROSS):
            across = -band_in + (band_in + band_out) * iv / (_ACROSS - 1)
            px = min(max(np.rint(mx + along * tx + across * nx), 0.0), w - 1.0)
            py = min(max(np.rint(my + along * ty + across * ny), 0.0), h - 1.0)
            lin[k] = int(py) * w + int(px)
            k += 1
    lin.sort()
    x, y, v = np.empty(k), np.empty(k), np.empty(k)
    n = 0
    for i in range(k):
        if i > 0 and lin[i] == lin[i - 1]:
            continue
        rx, ry = lin[i] % w - mx, lin[i] // w - my
        d = rx * nx + ry * ny
        if -band_in <= d <= band_out and abs(rx * tx + ry * ty) <= half_len:
            x[n], y[n], v[n] = rx, ry, lut[img[lin[i] // w, lin[i] % w]]
            n += 1
    if n < _MIN_PIXELS:
        return 0
    theta, offset, ok = _fit_edge(x[:n], y[:n], v[:n], nx, ny, max_shift_px)
    line[0], line[1] = math.cos(theta), math.sin(theta)
    line[2] = offset + line[0] * mx + line[1] * my
    return 2 if ok else 1


@njit(cache=True)
def _fit_edge(
    x: np.ndarray, y: np.ndarray, v: np.ndarray, nx: float, ny: float, max_shift_px: float
) -> tuple[float, float, bool]:
    """Damped Gauss-Newton for one edge: the fitted normal's angle, its offset from the
    edge's midpoint, and whether the fit is believed.

    ``x``, ``y`` are pixel centres relative to the edge's midpoint, ``v`` their values,
    ``(nx, ny)`` the quad's outward normal. The unknowns are (offset, angle, black,
    white, blur); the blur starts from the width of the transition, so that few
    iterations suffice (:func:`_initial_levels`)."""
    fa, fb = max(abs(nx), 1e-3), max(abs(ny), 1e-3)
    h1, h2, area = (fa + fb) / 2.0, (fa - fb) / 2.0, fa * fb
    theta0 = math.atan2(ny, nx)
    theta, c = theta0, 0.0
    b, w, sigma = _initial_levels(x, y, v, nx, ny, fa, fb)
    jtj, jtr, jac = np.empty((5, 5)), np.empty(5), np.empty(5)
    for _ in range(_ITERATIONS):
        ct, st = math.cos(theta), math.sin(theta)
        jtj[:] = 0.0
        jtr[:] = 0.0
        amp = w - b
        for m in range(len(x)):
            d = x[m] * ct + y[m] * st - c
            prof, slope, dsig = _pixel_profile(d, h1, h2, sigma, area)
            r = v[m] - b - amp * prof
            jac[0], jac[1] = -amp * slope, amp * slope * (y[m] * ct - x[m] * st)
            jac[2], jac[3], jac[4] = 1.0 - prof, prof, amp * dsig
            for i in range(5):
                jtr[i] += jac[i] * r
                for j in range(i, 5):
                    jtj[i, j] += jac[i] * jac[j]
        for i in range(5):
            jtj[i, i] = jtj[i, i] * (1.0 + 1e-3) + 1e-9
            for j in range(i):
                jtj[i, j] = jtj[j, i]  # solve_spd reads the lower triangle
        step = solve_spd(jtj, jtr)
        c += min(max(step[0], -0.5), 0.5)
        theta += min(max(step[1], -0.05), 0.05)
        b += step[2]
        w += step[3]
        sigma = min(max(sigma + min(max(step[4], -0.3), 0.3), 0.02), 5.0)
    ok = (
        math.isfinite(c)
        and abs(c) <= max_shift_px
        and abs(theta - theta0) < 0.1
        and w - b >= _MIN_CONTRAST
    )
    return theta, c, ok


@njit(cache=True)
def _initial_levels(
    x: np.ndarray, y: np.ndarray, v: np.ndarray, nx: float, ny: float, fa: float, fb: float
) -> tuple[float, float, float]:
    """Black and white levels (means clear of the edge) and the blur, from the width of
    the transition, so Gauss-Newton starts near them.

    For a step blurred to a profile ``p`` of total width ``s`` (Gaussian blur and pixel
    box combined, variances adding), ``∫ p (1 - p) dd = s / √π``; the band's pixels
    sample ``d`` evenly, so the integral is their mean of ``p (1 - p)`` times the band's
    width."""
    sum_b = sum_w = 0.0
    n_b = n_w = 0
    d_min, d_max = np.inf, -np.inf
    for m in range(len(x)):
        d = x[m] * nx + y[m] * ny
        d_min, d_max = min(d_min, d), max(d_max, d)
        if d < -0.8:
            sum_b += v[m]
            n_b += 1
        elif d > 0.8:
            sum_w += v[m]
            n_w += 1
    b, w = sum_b / max(n_b, 1), sum_w / max(n_w, 1)
    spread = 0.0
    for m in range(len(x)):
        p = min(max((v[m] - b) / max(w - b, 1.0), 0.0), 1.0)
        spread += p * (1.0 - p)
    width = math.sqrt(math.pi) * spread / len(x) * (d_max - d_min)
    sigma = math.sqrt(min(max(width * width - (fa * fa + fb * fb) / 12.0, 0.02**2), 25.0))
    return b, w, sigma


@njit(cache=True)
def _pixel_profile(
    d: float, h1: float, h2: float, sigma: float, area: float
) -> tuple[float, float, float]:
    """Value (0 black … 1 white), slope and sigma-derivative of a pixel whose centre is
    ``d`` px outside a straight edge: the step blurred by ``sigma`` and box-filtered by
    the pixel square, whose footprint across the edge is two boxes of widths ``fa``, ``fb``
    (|cos|, |sin| of the edge normal; ``h1, h2 = (fa ± fb) / 2``, ``area = fa fb``).

    The box filters make the value a signed sum, over the footprint's four breakpoints
    ``x``, of the blurred step's second antiderivative ``((x² + σ²) Φ + x σ φ) / 2``;
    its first antiderivative ``x Φ + σ φ`` gives the slope and ``σ Φ`` the derivative in
    ``σ`` (``Φ``, ``φ``: the normal CDF and density of ``x / σ``)."""
    value = slope = dsigma = 0.0
    for k in range(4):
        x = d + (h1, h2, -h2, -h1)[k]
        sign = 1.0 if k == 0 or k == 3 else -1.0
        z = x / sigma
        cdf = 0.5 * (1.0 + math.erf(z * _INV_SQRT_2))
        sigma_pdf = sigma * _INV_SQRT_2PI * math.exp(-0.5 * z * z)
        first = x * cdf + sigma_pdf
        value += sign * 0.5 * (x * first + sigma * sigma * cdf)
        slope += sign * first
        dsigma += sign * cdf
    return value / area, slope / area, sigma * dsigma / area
