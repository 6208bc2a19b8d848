"""Sub-pixel refinement of a tag's four corners by fitting its four outer edges.

A 40 mm tag at 1 m is ~22 px wide; 1 mm of depth there is 0.02 px of apparent
size, finer than any backend's corners (pupil-apriltags: ~0.09 px rms on exact
renders). So each outer edge of the black square is fitted to the real pixels
around it — those within the black border on one side and the white ring on the
other, clear of the corners (the band is found per edge through the tag's
homography, so it stays right under perspective). Each pixel is modelled exactly
as what a camera integrates: a straight black/white step, blurred by a Gaussian
of width ``sigma`` and box-filtered by the pixel square. The five unknowns per
edge (offset, angle, black, white, sigma) are found by damped Gauss-Newton, all
edges of all tags at once. No interpolation, so no sampling-phase bias; a model
that is exact for the clean and the blurred image, so no bias from where the
band happens to sit. Corners are the intersections of adjacent fitted lines.

An edge whose fit leaves ``max_shift_px``, turns by more than 0.1 rad or finds
too little contrast is refused, and that tag keeps its input corners with the status
``"refused"``: its quad disagrees with its own pixels (measured: pupil-apriltags'
decimated, blurred quad search sometimes lands 1.5-2 px off on small blurred tags).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

REFINED, TOO_SMALL, REFUSED = "refined", "too_small", "refused"
_ITERATIONS = 4
_MIN_CONTRAST = 8.0
_MIN_PIXELS = 12
_ACROSS = 7  # lattice rows across an edge (spacing <= 0.75 px for a 2 x 2.5 px band)
_PAIRS = np.triu_indices(5)
_SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]], np.float32)
_MIDS = (_SQUARE + np.roll(_SQUARE, -1, axis=0)) / 2.0


def refine_corners(
    gray: np.ndarray,
    quads: Sequence[np.ndarray],
    cells: Sequence[int],
    *,
    max_band_px: float = 2.5,
    max_pixels_per_edge: int = 120,
    max_shift_px: float = 1.0,
) -> tuple[list[np.ndarray], list[str]]:
    """Refined (4, 2) corners per quad (``cells``: black-square width in cells, 8 for
    36h11) and a status per quad: ``"refined"``; ``"too_small"`` (cells too small or
    edges out of the image to fit: corners returned unchanged); ``"refused"`` (the
    pixels disagree with the quad by more than ``max_shift_px``: corners unchanged,
    and the quad is suspect)."""
    out = [np.asarray(q, dtype=float).copy() for q in quads]
    status = [TOO_SMALL] * len(out)
    if not out:
        return out, status
    img = np.asarray(gray)
    h, w = img.shape[:2]
    q = np.array(out)  # (T, 4, 2)
    n_tags = len(q)
    a, b = q, np.roll(q, -1, axis=1)  # edge j runs from corner j to corner j + 1
    length = np.linalg.norm(b - a, axis=2)
    tangent = (b - a) / length[..., None]
    normal = np.stack((tangent[..., 1], -tangent[..., 0]), axis=2)
    mid = (a + b) / 2.0
    outward = np.sign(np.einsum("tjk,tjk->tj", normal, mid - q.mean(axis=1, keepdims=True)))
    normal *= outward[..., None]
    # Where the first data cell starts (inside) and the white ring ends (outside).
    inner, outer = np.empty_like(mid), np.empty_like(mid)
    for t, (quad, n_cells) in enumerate(zip(q, cells, strict=True)):
        hom = cv2.getPerspectiveTransform(_SQUARE, quad.astype(np.float32))
        probes = np.concatenate((_MIDS * (1.0 - 2.0 / n_cells), _MIDS * (1.0 + 2.0 / n_cells)))
        probed = cv2.perspectiveTransform(probes[None].astype(np.float32), hom)[0]
        inner[t], outer[t] = probed[:4], probed[4:]
    band_in = np.minimum(max_band_px, 0.75 * np.einsum("tjk,tjk->tj", normal, mid - inner))
    band_out = np.minimum(max_band_px, 0.75 * np.einsum("tjk,tjk->tj", normal, outer - mid))
    half_len = length / 2.0 - np.maximum(band_in, band_out) - 1.0
    usable = (np.minimum(band_in, band_out) >= 0.9) & (half_len >= 2.0)
    # Candidate pixels: a lattice laid along each edge, rounded to real pixel centres.
    n_along = max(max_pixels_per_edge // _ACROSS, 4)
    u = np.linspace(-1.0, 1.0, n_along)
    v = np.linspace(0.0, 1.0, _ACROSS)
    along = half_len[..., None, None] * u[:, None]  # (T, 4, L, 1)
    across = (-band_in[..., None, None] + (band_in + band_out)[..., None, None] * v)  # (T,4,1,A)
    pts = (mid[:, :, None, None, :] + along[..., None] * tangent[:, :, None, None, :]
           + across[..., None] * normal[:, :, None, None, :])
    n_edges = n_tags * 4
    ij = np.rint(pts.reshape(n_edges, -1, 2)).astype(np.int64)
    lin = np.sort(np.clip(ij[..., 1], 0, h - 1) * w + np.clip(ij[..., 0], 0, w - 1), axis=1)
    first = np.ones(lin.shape, bool)
    first[:, 1:] = lin[:, 1:] != lin[:, :-1]
    py, px = np.divmod(lin, w)
    mid_e, nrm_e, tan_e = mid.reshape(-1, 2), normal.reshape(-1, 2), tangent.reshape(-1, 2)
    rx, ry = px - mid_e[:, :1], py - mid_e[:, 1:]
    d = rx * nrm_e[:, :1] + ry * nrm_e[:, 1:]
    t_along = rx * tan_e[:, :1] + ry * tan_e[:, 1:]
    keep = (first & (d >= -band_in.reshape(-1, 1)) & (d <= band_out.reshape(-1, 1))
            & (np.abs(t_along) <= half_len.reshape(-1, 1)) & usable.reshape(-1, 1))
    counts = keep.sum(axis=1)
    fitted = np.flatnonzero(counts >= _MIN_PIXELS)
    if fitted.size == 0:
        return out, status
    keep = keep[fitted]
    idx = np.repeat(np.arange(fitted.size), counts[fitted])
    lines = _fit_edges(rx[fitted][keep], ry[fitted][keep], img.ravel()[lin[fitted][keep]]
                       .astype(float), idx, nrm_e[fitted], max_shift_px)
    edge_lines: dict[int, tuple[np.ndarray, float]] = {}
    for e, line in zip(fitted, lines, strict=True):
        if line is not None:
            edge_lines[int(e)] = (line[0], line[1] + float(line[0] @ mid_e[e]))
    fitted_set = {int(e) for e in fitted}
    for t in range(n_tags):
        if not all(4 * t + j in fitted_set for j in range(4)):
            continue  # stays TOO_SMALL
        status[t] = REFUSED
        if not all(4 * t + j in edge_lines for j in range(4)):
            continue
        refined = np.array([_intersect(edge_lines[4 * t + (j - 1) % 4], edge_lines[4 * t + j])
                            for j in range(4)])
        if np.all(np.isfinite(refined)) and np.max(np.abs(refined - out[t])) <= 2 * max_shift_px:
            out[t] = refined
            status[t] = REFINED
    return out, status


def _intersect(l1: tuple[np.ndarray, float], l2: tuple[np.ndarray, float]) -> np.ndarray:
    """Point on both lines ``n . x = offset`` (Cramer's rule)."""
    (a1, b1), c1 = l1
    (a2, b2), c2 = l2
    det = a1 * b2 - a2 * b1
    return np.array([(c1 * b2 - c2 * b1) / det, (a1 * c2 - a2 * c1) / det])


def _erf(x: np.ndarray) -> np.ndarray:
    """Abramowitz-Stegun 7.1.26 (|error| < 1.5e-7): numpy has no erf."""
    sign = np.sign(x)
    a = np.abs(x)
    t = 1.0 / (1.0 + 0.3275911 * a)
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027
                                                                         + t * 1.061405429))))
    return sign * (1.0 - poly * np.exp(-a * a))


def _antiderivatives(x: np.ndarray, sigma: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A Gaussian-blurred unit step at ``x``, its first and second antiderivatives
    (the second's derivative in ``sigma`` is ``sigma`` times the step)."""
    z = x / sigma
    cdf = 0.5 * (1.0 + _erf(z / np.sqrt(2.0)))
    pdf = np.exp(-0.5 * z * z) / np.sqrt(2.0 * np.pi)
    first = x * cdf + sigma * pdf
    second = 0.5 * (x * x + sigma * sigma) * cdf + 0.5 * x * sigma * pdf
    return cdf, first, second


def _edge_profile(d: np.ndarray, fa: np.ndarray, fb: np.ndarray, sigma: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value (0 black … 1 white), slope and sigma-derivative of a pixel whose centre is
    ``d`` px outside a straight edge: the step blurred by ``sigma`` and box-filtered by
    the pixel square, whose footprint across the edge is two boxes of widths ``fa``, ``fb``
    (|cos|, |sin| of the edge normal)."""
    h1, h2 = (fa + fb) / 2.0, (fa - fb) / 2.0
    cdf, first, second = _antiderivatives(np.stack((d + h1, d + h2, d - h2, d - h1)), sigma)
    signs = np.array([1.0, -1.0, -1.0, 1.0])[:, None]
    area = fa * fb
    return ((signs * second).sum(0) / area, (signs * first).sum(0) / area,
            sigma * (signs * cdf).sum(0) / area)


def _fit_edges(x: np.ndarray, y: np.ndarray, v: np.ndarray, idx: np.ndarray,
               normals0: np.ndarray, max_shift_px: float) -> list[tuple[np.ndarray, float] | None]:
    """Batched damped Gauss-Newton; returns per edge (unit normal, offset) or None."""
    n_edges = len(normals0)
    starts = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    theta0 = np.arctan2(normals0[:, 1], normals0[:, 0])
    theta = theta0.copy()
    fa = np.maximum(np.abs(normals0[:, 0]), 1e-3)[idx]
    fb = np.maximum(np.abs(normals0[:, 1]), 1e-3)[idx]
    c = np.zeros(n_edges)
    sigma = np.full(n_edges, 0.3)
    d0 = x * normals0[idx, 0] + y * normals0[idx, 1]
    inside = d0 < -0.8
    outside = d0 > 0.8
    b = np.bincount(idx, v * inside, n_edges) / np.maximum(np.bincount(idx, inside, n_edges), 1)
    w = np.bincount(idx, v * outside, n_edges) / np.maximum(np.bincount(idx, outside, n_edges), 1)
    for _ in range(_ITERATIONS):
        ct, st = np.cos(theta)[idx], np.sin(theta)[idx]
        d = x * ct + y * st - c[idx]
        t = -x * st + y * ct
        si = sigma[idx]
        prof, slope, dsigma = _edge_profile(d, fa, fb, si)
        amp = (w - b)[idx]
        r = v - (b[idx] + amp * prof)
        jac = np.stack(
            (-amp * slope, amp * slope * t, 1.0 - prof, prof, amp * dsigma),
            axis=1,
        )
        sums = np.add.reduceat(
            np.concatenate((jac[:, _PAIRS[0]] * jac[:, _PAIRS[1]], jac * r[:, None]), axis=1),
            starts, axis=0)
        jtj = np.empty((n_edges, 5, 5))
        jtj[:, _PAIRS[0], _PAIRS[1]] = sums[:, :15]
        jtj[:, _PAIRS[1], _PAIRS[0]] = sums[:, :15]
        jtr = sums[:, 15:]
        diag = np.einsum("eii->ei", jtj)
        damped = jtj + np.einsum("ei,ij->eij", 1e-3 * diag + 1e-9, np.eye(5))
        step = np.linalg.solve(damped, jtr[..., None])[..., 0]
        c += np.clip(step[:, 0], -0.5, 0.5)
        theta += np.clip(step[:, 1], -0.05, 0.05)
        b += step[:, 2]
        w += step[:, 3]
        sigma = np.clip(sigma + np.clip(step[:, 4], -0.3, 0.3), 0.02, 5.0)
    out: list[tuple[np.ndarray, float] | None] = []
    for e in range(n_edges):
        ok = (np.isfinite(c[e]) and abs(c[e]) <= max_shift_px and abs(theta[e] - theta0[e]) < 0.1
              and w[e] - b[e] >= _MIN_CONTRAST)
        out.append((np.array([np.cos(theta[e]), np.sin(theta[e])]), float(c[e])) if ok else None)
    return out
