"""The vertical: a unit "down" vector in the camera frame, given or found from the floor.

`vertical(gravity)` normalises a sensor's gravity vector (or assumes a level camera);
`estimate_gravity(depth_mm, intrinsics)` finds it from a depth image of the empty scene by
fitting the floor plane. Camera frame: OpenCV (x right, y down, z forward), metres; depth (H, W)
uint16 millimetres, 0 = no reading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .camera import Intrinsics


def vertical(gravity: np.ndarray | None) -> np.ndarray:
    """(3,) float64 unit down vector: `gravity` normalised, or image +y when None.

    Raises ValueError for a zero or non-finite vector."""
    if gravity is None:
        return np.array([0.0, 1.0, 0.0])
    g = np.asarray(gravity, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(g))
    if not np.isfinite(n) or n < 1e-6:
        raise ValueError(f"gravity: must be a non-zero 3-vector, got {gravity}")
    return g / n


def _points_and_normals(depth_mm: np.ndarray, k: Intrinsics, stride: int, half: int = 3):
    """(N, 3) float64 points (m) and (N, 3) unit local normals (central differences over
    +-`half` samples) of the valid pixels of every `stride`-th row and column."""
    # float64 here (not Intrinsics.backproject's float32): cross products of small differences
    # of nearby points lose the plane's orientation in single precision.
    d = depth_mm[::stride, ::stride].astype(np.float64) / 1000.0
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w] * stride
    p = np.stack([(u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d], -1)
    du = np.zeros_like(p)
    dv = np.zeros_like(p)
    du[:, half:-half] = p[:, 2 * half :] - p[:, : -2 * half]
    dv[half:-half] = p[2 * half :] - p[: -2 * half]
    n = np.cross(du, dv)
    ok = d > 0
    for sh in ((0, half), (0, -half), (half, 0), (-half, 0)):  # all four neighbours valid
        ok &= np.roll(d, sh, axis=(0, 1)) > 0
    nn = np.linalg.norm(n, axis=-1)
    ok &= nn > 1e-12
    ok[:half] = ok[-half:] = False
    ok[:, :half] = ok[:, -half:] = False
    return p[ok], n[ok] / nn[ok][:, None]


def estimate_gravity(
    depth_mm: np.ndarray,
    intrinsics: Intrinsics | Mapping,
    *,
    max_tilt_deg: float = 30.0,
    min_fraction: float = 0.04,
    iterations: int = 300,
    stride: int = 4,
    seed: int = 0,
) -> np.ndarray | None:
    """(3,) unit "down" in the camera frame from the floor in a depth image, or None.

    RANSAC finds planes whose normal is within `max_tilt_deg` of the camera's y axis and that
    hold at least `min_fraction` of the points (inlier band grows with z^2 like Kinect noise);
    of those the lowest (farthest below the camera: the floor, not a table top) wins; when
    only a ceiling is seen its normal serves. Planes are refined by least squares.
    depth_mm: (H, W) uint16 millimetres; intrinsics: an Intrinsics or a mapping with its keys;
    seed: the RANSAC draws.
    """
    if depth_mm.ndim != 2 or depth_mm.dtype != np.uint16:
        raise ValueError("depth_mm must be a 2-D uint16 array")
    pts, normals = _points_and_normals(depth_mm, Intrinsics.from_mapping(intrinsics), stride)
    cos_max = math.cos(math.radians(max_tilt_deg))
    keep = (pts[:, 2] > 0.4) & (pts[:, 2] < 6.0) & (np.abs(normals[:, 1]) > cos_max)
    pts, normals = pts[keep], normals[keep]
    if len(pts) < 50:
        return None
    rng = np.random.default_rng(seed)
    tol = 0.01 + 0.0025 * pts[:, 2] ** 2
    need = min_fraction * keep.size
    found: list[tuple[float, np.ndarray, np.ndarray]] = []
    remaining = np.ones(len(pts), bool)
    for _ in range(3):  # up to three horizontal planes: floor, table tops, shelves
        idx = np.flatnonzero(remaining)
        if len(idx) < need:
            break
        best, best_in = None, None
        tri = idx[rng.integers(0, len(idx), (iterations, 3))]
        for a, b, c in tri:
            n = np.cross(pts[b] - pts[a], pts[c] - pts[a])
            nn = np.linalg.norm(n)
            if nn < 1e-9:
                continue
            n = n / nn
            if abs(n[1]) < cos_max:
                continue
            inl = remaining & (np.abs((pts - pts[a]) @ n) < tol) & (np.abs(normals @ n) > 0.94)
            if best_in is None or inl.sum() > best_in.sum():
                best, best_in = n, inl
        if best is None or best_in.sum() < need:
            break
        for _ in range(2):  # least-squares refinement on the inliers
            p = pts[best_in]
            c = p.mean(axis=0)
            n = np.linalg.svd(p - c, full_matrices=False)[2][2]
            best_in = remaining & (np.abs((pts - c) @ n) < tol) & (np.abs(normals @ n) > 0.94)
        remaining &= ~best_in
        if abs(n[1]) < cos_max or best_in.sum() < need:
            continue
        if n[1] < 0:
            n = -n  # the camera is roughly upright: down is along +y
        found.append((float(n @ c), n, best_in))  # height of the camera above the plane
    if not found:
        return None
    return max(found, key=lambda f: f[0])[1]
