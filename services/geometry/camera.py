"""Pinhole camera intrinsics: back-projection of depth images and projection of points.

    K = Intrinsics.from_mapping(meta)          # any mapping with width, height, fx, fy, cx, cy
    pts = K.backproject(depth_mm, box)         # (h, w, 3) float32 metres, NaN = no reading
    uv = K.project(pts.reshape(-1, 3))         # (N, 2) pixels

Camera frame: OpenCV (x right, y down, z forward), metres. Pixels: u = column, v = row, integer
values at pixel centres, so u = fx * x / z + cx. Depth: (H, W) uint16 millimetres, 0 = no
reading (sources convert other units once, see `units.depth_to_mm`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

#: The keys a mapping must hold to describe a camera (extra keys, e.g. depth_scale, are ignored).
INTRINSICS_KEYS: tuple[str, ...] = ("width", "height", "fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth image registered to its colour image.

    width, height: image size (pixels); fx, fy: focal lengths (pixels); cx, cy: principal
    point (pixels, column and row). Validated on construction (ValueError naming the field).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
                raise ValueError(f"intrinsics: {name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
                raise ValueError(f"intrinsics: {name} must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v) or (name in ("fx", "fy") and v <= 0):
                raise ValueError(f"intrinsics: {name} must be finite and fx, fy > 0, got {v!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_mapping(cls, m: Intrinsics | Mapping) -> Intrinsics:
        """An Intrinsics from itself or from a mapping with INTRINSICS_KEYS (others ignored).

        Raises ValueError naming the first missing or bad key."""
        if isinstance(m, Intrinsics):
            return m
        if not isinstance(m, Mapping):
            raise ValueError(
                f"intrinsics: expected a mapping or Intrinsics, got {type(m).__name__}"
            )
        for k in INTRINSICS_KEYS:
            if k not in m:
                raise ValueError(f"intrinsics: missing {k!r}")
        vals = {}
        for k in INTRINSICS_KEYS:
            v = m[k]
            if (
                k in ("width", "height")
                and isinstance(v, float | np.floating)
                and float(v).is_integer()
            ):
                v = int(v)  # JSON and TOML readers may give 640.0
            vals[k] = v
        return cls(**vals)

    def as_dict(self) -> dict[str, int | float]:
        """{"width", "height", "fx", "fy", "cx", "cy"}: the plain form messages and files carry."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the images these intrinsics describe."""
        return (self.height, self.width)

    @cached_property
    def ray_x(self) -> np.ndarray:
        """(width,) float32 (u - cx) / fx per column: x / z of the ray through each column."""
        r = ((np.arange(self.width) - self.cx) / self.fx).astype(np.float32)
        r.flags.writeable = False
        return r

    @cached_property
    def ray_y(self) -> np.ndarray:
        """(height,) float32 (v - cy) / fy per row: y / z of the ray through each row."""
        r = ((np.arange(self.height) - self.cy) / self.fy).astype(np.float32)
        r.flags.writeable = False
        return r

    def backproject(
        self, depth_mm: np.ndarray, box: tuple[int, int, int, int] | None = None
    ) -> np.ndarray:
        """(h, w, 3) float32 camera-frame points (metres) of a depth image or a box of it.

        depth_mm: (height, width) uint16 millimetres, 0 = no reading (NaN in all three
        coordinates of the result). box: (x0, y0, x1, y1) pixels, half-open, clipped to the
        image; None = the whole image.
        """
        d = np.asarray(depth_mm)
        if d.shape != self.shape:
            raise ValueError(f"depth_mm: shape {d.shape} is not {self.shape} (height, width)")
        if box is None:
            x0, y0, x1, y1 = 0, 0, self.width, self.height
        else:
            if len(box) != 4:
                raise ValueError(f"box: expected (x0, y0, x1, y1), got {box!r}")
            x0, y0 = max(0, int(box[0])), max(0, int(box[1]))
            x1, y1 = min(self.width, int(box[2])), min(self.height, int(box[3]))
            x1, y1 = max(x0, x1), max(y0, y1)
        z = d[y0:y1, x0:x1].astype(np.float32) * np.float32(1e-3)
        z[z <= 0] = np.nan
        return np.stack([z * self.ray_x[None, x0:x1], z * self.ray_y[y0:y1, None], z], axis=2)

    def project(self, points_m: np.ndarray) -> np.ndarray:
        """(..., 2) float64 pixels (u, v) of (..., 3) camera-frame points (metres).

        Points at z <= 0 (behind the camera or on its plane) give NaN."""
        p = np.asarray(points_m, dtype=np.float64)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points_m: expected (..., 3), got shape {p.shape}")
        z = np.where(p[..., 2] > 0, p[..., 2], np.nan)
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], -1)
