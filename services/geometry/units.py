"""Depth units: every frame source hands depth on in millimetres (uint16, 1 mm per unit).

Recordings and devices store depth in their own unit (`depth_scale`, metres per stored unit:
0.001 for millimetres, 0.0001 for a tenth of a millimetre, a RealSense's own scale); the
source converts once, with `depth_to_mm`, and nothing above it rescales again.
"""

from __future__ import annotations

import math

import numpy as np

#: metres per unit of the depth every source yields (1 mm)
DEPTH_SCALE_MM = 0.001
#: the largest depth a uint16 millimetre image holds (65.535 m)
MAX_DEPTH_MM = 65535


def depth_to_mm(raw: np.ndarray, depth_scale_m: float) -> np.ndarray:
    """(H, W) uint16 millimetres of a depth image stored at `depth_scale_m` metres per unit.

    raw: (H, W) integer or float array, 0 = no reading (so are NaN, inf and negative values).
    Values are rounded to the nearest millimetre (ties to even) and clipped to MAX_DEPTH_MM; a
    reading that rounds to 0 mm becomes "no reading". At 1 mm per unit a uint16 image is
    returned as it is (no copy). Raises ValueError for a scale that is not a finite number > 0.
    """
    if isinstance(depth_scale_m, bool) or not isinstance(depth_scale_m, int | float | np.number):
        raise ValueError(f"depth_scale: must be a number, got {depth_scale_m!r}")
    scale = float(depth_scale_m)
    if not math.isfinite(scale) or scale <= 0:
        raise ValueError(f"depth_scale: must be finite and > 0 m per unit, got {depth_scale_m!r}")
    d = np.asarray(raw)
    if d.dtype.kind not in "uif":
        raise ValueError(f"depth: expected an integer or float image, got {d.dtype}")
    if d.dtype == np.uint16 and abs(scale - DEPTH_SCALE_MM) <= 1e-12:
        return d
    mm = d.astype(np.float64) * (scale * 1000.0)
    mm[~np.isfinite(mm)] = 0.0  # NaN and inf: no return, as devices and point clouds mean them
    return np.clip(np.rint(mm), 0, MAX_DEPTH_MM).astype(np.uint16)
