"""The floor's distance below the camera, from an empty-scene depth frame.

Camera frame: OpenCV (x right, y down, z forward), metres; depth (H, W) uint16 millimetres,
0 = no reading.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .camera import Intrinsics


def floor_distance(
    depth_mm: np.ndarray,
    intrinsics: Intrinsics | Mapping,
    down: np.ndarray,
    *,
    min_share: float = 0.05,
) -> float | None:
    """Distance (m) from the camera to the floor plane along `down` ((3,) unit vector).

    The farthest well-populated 1-cm bin of p . down over the lower 40 % of the image (every
    second column); None when no bin holds `min_share` of those points (no floor in view)."""
    k = Intrinsics.from_mapping(intrinsics)
    d = np.asarray(depth_mm)
    h, w = d.shape
    r0 = int(0.6 * h)
    z = d[r0:, ::2].astype(np.float64) * 1e-3
    v, u = np.mgrid[r0:h, 0:w:2]
    ok = z > 0
    if ok.sum() < 100:
        return None
    x = (u[ok] - k.cx) / k.fx * z[ok]
    y = (v[ok] - k.cy) / k.fy * z[ok]
    hgt = x * down[0] + y * down[1] + z[ok] * down[2]
    hist, edges = np.histogram(hgt, bins=np.arange(0.2, 3.0, 0.01))
    good = np.nonzero(hist >= min_share * ok.sum())[0]
    if good.size == 0:
        return None
    top = int(good.max())
    lo, hi = edges[max(top - 1, 0)], edges[min(top + 2, len(edges) - 1)]
    sel = (hgt >= lo) & (hgt < hi)
    return float(np.median(hgt[sel]))
