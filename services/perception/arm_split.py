"""Splitting arm regions: one bare arm's skin into upper arm, forearm and hand by the way along
the arm, and crossed arms into their two forearms (`split_by_major_axis`, the paper's method).

The way along the arm is the geodesic distance over the visible depth surface (Dijkstra on a
subsampled pixel graph, 3-D edge lengths) from the pixel nearest the shoulder joint, compared
with the Drillis-Contini segment lengths. Camera frame, metres; pure numpy/scipy.
"""

from __future__ import annotations

import cv2
import numpy as np


def surface_geodesic(
    region: np.ndarray,
    points: np.ndarray,
    seed_rc: tuple[int, int],
    *,
    step: int = 2,
    fx: float = 525.0,
) -> np.ndarray:
    """Geodesic distance (m) over the visible surface from `seed_rc` to every pixel of `region`.

    region (h, w) bool; points (h, w, 3) metres (NaN = no depth: such pixels get their
    neighbours' depth via the graph, their own edges cost the 2-D step at the region's depth).
    Computed on a `step`-subsampled grid with 8-neighbour edges weighted by 3-D length; pixels
    take the value of their subsampled cell. Unreached pixels get +inf.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = region.shape
    # Kinect depth is quantised (2 cm steps at 2.7 m): raw neighbour differences would double
    # the path length, so the graph uses depth smoothed over ~1.5 cm (normalised convolution).
    z = points[..., 2]
    ok = np.isfinite(z) & region
    zf = np.where(ok, z, 0).astype(np.float32)
    sig = max(1.0, 0.015 * fx / max(float(np.nanmedian(z[ok])) if ok.any() else 1.5, 0.3))
    num = cv2.GaussianBlur(zf, (0, 0), sig)
    den = cv2.GaussianBlur(ok.astype(np.float32), (0, 0), sig)
    zs = np.where(den > 1e-3, num / np.maximum(den, 1e-3), np.nan)
    scale = zs / np.where(ok, z, np.nan)
    P = (points * scale[..., None])[::step, ::step]
    sub = region[::step, ::step]
    idx = -np.ones(sub.shape, np.int64)
    nodes = np.nonzero(sub)
    n = nodes[0].size
    out = np.full((h, w), np.inf)
    if n == 0:
        return out
    idx[nodes] = np.arange(n)
    z_fill = float(np.nanmedian(P[..., 2][sub])) if np.isfinite(P[..., 2][sub]).any() else 1.5
    rows, cols, wts = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        W = sub.shape[1]
        a = idx[: sub.shape[0] - dy, max(0, -dx) : W - max(0, dx)]
        b = idx[dy:, max(0, dx) : W + min(0, dx)]
        ok = (a >= 0) & (b >= 0)
        ia, ib = a[ok], b[ok]
        pa, pb = P[nodes[0][ia], nodes[1][ia]], P[nodes[0][ib], nodes[1][ib]]
        d = np.linalg.norm(pa - pb, axis=1)
        flat = np.hypot(dy, dx) * step * z_fill / fx
        d = np.where(np.isfinite(d), np.minimum(d, 6 * flat), flat)
        rows.append(ia)
        cols.append(ib)
        wts.append(d + 1e-6)
    g = coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    sr, sc = seed_rc[0] // step, seed_rc[1] // step
    if idx[sr, sc] < 0:
        d2 = (nodes[0] - sr) ** 2 + (nodes[1] - sc) ** 2
        start = int(np.argmin(d2))
    else:
        start = int(idx[sr, sc])
    dist = dijkstra(g, directed=False, indices=start)
    cell = np.full(sub.shape, np.inf)
    cell[nodes] = dist
    up = np.repeat(np.repeat(cell, step, axis=0), step, axis=1)[:h, :w]
    out[region] = up[region]
    return out


def split_arm(
    region: np.ndarray,
    points: np.ndarray,
    shoulder: np.ndarray,
    upper_len: float,
    fore_len: float,
    *,
    fx: float = 525.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split one arm's skin region into (bare upper arm, forearm, hand) masks.

    The region pixel nearest the shoulder joint (3,) is the proximal end; geodesic distance over
    the arm's surface from it, plus the straight distance still to the shoulder (the part under
    the sleeve), measures the way along the arm: upper arm up to `upper_len`, forearm up to
    `upper_len + fore_len`, hand beyond.
    """
    ok = region & np.isfinite(points[..., 2])
    if ok.sum() < 10:
        return np.zeros_like(region), region.copy(), np.zeros_like(region)
    rr, cc = np.nonzero(ok)
    d = np.linalg.norm(points[rr, cc] - shoulder, axis=1)
    k = int(np.argmin(d))
    step = int(np.clip(round(np.sqrt(ok.sum() / 400.0)), 1, 6))
    g = surface_geodesic(region, points, (int(rr[k]), int(cc[k])), step=step, fx=fx)
    # The first visible point is at most at the elbow (an occluded elbow makes d[k] too long).
    along = g + min(float(d[k]), upper_len)
    upper = region & (along < upper_len)
    fore = region & (along >= upper_len) & (along < upper_len + fore_len)
    hand = region & (along >= upper_len + fore_len) & np.isfinite(along)
    return upper, fore, hand


def split_by_major_axis(region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a region ((h, w) bool) along its moment ellipse's major axis: (upper, lower) masks."""
    ys, xs = np.nonzero(region)
    if xs.size < 3:
        return region.copy(), np.zeros_like(region)
    mx, my = xs.mean(), ys.mean()
    cov = np.cov(np.stack([xs - mx, ys - my]))
    w, v = np.linalg.eigh(cov)
    major = v[:, 1]
    normal = np.array([-major[1], major[0]])
    if normal[1] > 0:  # make the normal point up (image -y)
        normal = -normal
    side = (xs - mx) * normal[0] + (ys - my) * normal[1] > 0
    upper = np.zeros_like(region)
    lower = np.zeros_like(region)
    upper[ys[side], xs[side]] = True
    lower[ys[~side], xs[~side]] = True
    return upper, lower
