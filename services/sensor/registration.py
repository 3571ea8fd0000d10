"""Registration of a depth image to a colour camera's pixel grid.

Each valid depth pixel is back-projected with the depth intrinsics, moved into the colour
camera frame (p_c = R p_d + T) and projected with the colour intrinsics; where several land on
one colour pixel the nearest wins (z-buffer). Units: depth in millimetres, T in metres.
"""

from __future__ import annotations

import cv2
import numpy as np

from services.geometry.camera import Intrinsics


def _k(name: str, k) -> np.ndarray:
    k = np.asarray(k, float)
    if k.shape != (3, 3) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"{name} must be a 3x3 camera matrix with positive focal lengths")
    return k


def translation_m(t) -> np.ndarray:
    """(3,) translation in metres; a vector longer than 1 is taken to be millimetres."""
    t = np.asarray(t, float).reshape(3)
    return t / 1000.0 if np.linalg.norm(t) > 1.0 else t


def register_depth(
    depth_mm: np.ndarray,
    k_depth,
    k_color,
    rotation,
    translation,
    out_shape: tuple[int, int],
    *,
    fill_cracks: bool = True,
) -> np.ndarray:
    """Depth (H_c, W_c) uint16 mm on the colour grid, 0 where nothing maps.

    depth_mm : (H_d, W_d) uint16 millimetres, 0 = no reading. k_depth, k_color : (3, 3).
    rotation : (3, 3), translation : (3,) metres (or mm, see translation_m); depth -> colour.
    fill_cracks : fill single-pixel gaps left by the forward mapping with the nearest
    neighbouring depth when most of the 3x3 neighbourhood is valid.
    """
    if depth_mm.ndim != 2 or depth_mm.dtype != np.uint16:
        raise ValueError(
            f"depth_mm must be a 2-D uint16 array, got {depth_mm.dtype} {depth_mm.shape}"
        )
    kd, kc = _k("k_depth", k_depth), _k("k_color", k_color)
    r = np.asarray(rotation, float)
    if r.shape != (3, 3):
        raise ValueError("rotation must be 3x3")
    t = translation_m(translation)
    h, w = int(out_shape[0]), int(out_shape[1])
    v, u = np.nonzero(depth_mm)
    z = depth_mm[v, u].astype(np.float64) / 1000.0
    x = (u - kd[0, 2]) / kd[0, 0] * z
    y = (v - kd[1, 2]) / kd[1, 1] * z
    p = r @ np.stack([x, y, z]) + t[:, None]
    ok = p[2] > 1e-3
    p = p[:, ok]
    colour = Intrinsics(w, h, kc[0, 0], kc[1, 1], kc[0, 2], kc[1, 2])
    uv = np.rint(colour.project(p.T)).astype(np.int64)
    uc, vc = uv[:, 0], uv[:, 1]
    inside = (uc >= 0) & (uc < w) & (vc >= 0) & (vc < h)
    zc = np.rint(p[2, inside] * 1000.0).clip(1, 65535).astype(np.int32)
    flat = np.full(h * w, 65536, np.int32)
    np.minimum.at(flat, vc[inside] * w + uc[inside], zc)
    flat[flat == 65536] = 0
    out = flat.reshape(h, w).astype(np.uint16)
    if fill_cracks:
        valid = (out > 0).astype(np.uint8)
        n = cv2.boxFilter(valid, cv2.CV_16U, (3, 3), normalize=False)
        near = cv2.erode(np.where(out > 0, out, 65535).astype(np.uint16), np.ones((3, 3), np.uint8))
        hole = (out == 0) & (n >= 5)
        out[hole] = near[hole]
    return out
