"""Candidates without an empty-scene model: every depth reading above the floor plane.

A recording need not have background/ (the session format makes it optional), and then there is
no empty scene to learn the mixture model (background.py) from: the participant may be in view
from the first frame. The readings more than `min_height_m` above the floor are then the
candidates. The floor, which joins everything that stands on it, is gone, and the persons stage
(persons.py: cuts at depth jumps, connected components, a head-and-shoulders fit of each
component's top) picks the people out of what is left, as it does out of the mixture model's
candidates. Walls and furniture stay candidates, so a person touching a piece of furniture can
be grouped with it: an empty-scene model is the better source wherever there is one.

Camera frame, metres; depth in millimetres (uint16, 0 = no reading).
"""

from __future__ import annotations

import numpy as np

from services.geometry.camera import Intrinsics


class FloorForeground:
    """Readings above the floor of one camera. min_height_m: how far above the floor plane a
    reading must be (m): the floor's own depth noise stays out (Kinect v1: ~1.5 cm at 2.5 m),
    a shoe's upper and everything above it is in."""

    def __init__(self, camera: Intrinsics, *, min_height_m: float = 0.06) -> None:
        if not min_height_m >= 0:
            raise ValueError(f"min_height_m: must be >= 0, got {min_height_m}")
        self.camera = camera
        self.min_height_m = float(min_height_m)
        self._along: tuple[tuple[float, float, float], np.ndarray] | None = None

    def __call__(self, depth_mm: np.ndarray, down: np.ndarray, floor_m: float | None) -> np.ndarray:
        """(H, W) bool candidates of `depth_mm` (H, W): readings whose distance along `down`
        ((3,) unit, camera frame) is more than min_height_m short of the floor's `floor_m` (m,
        geometry.floor.floor_distance); every reading when floor_m is None (no floor in view)."""
        d = np.asarray(depth_mm)
        valid = d > 0
        if floor_m is None:
            return valid
        along = self._along_down(d.shape, down)
        limit_mm = (float(floor_m) - self.min_height_m) * 1e3
        return valid & (along * d < limit_mm)

    def _along_down(self, shape: tuple[int, int], down: np.ndarray) -> np.ndarray:
        """(H, W) float32: each pixel's ray (z = 1, the camera's ray_x and ray_y) dotted with
        `down`, so that a reading's distance along the vertical is this times its depth. Kept
        for the last `down`."""
        if tuple(shape) != self.camera.shape:
            raise ValueError(f"depth_mm: shape {tuple(shape)} is not {self.camera.shape}")
        key = tuple(float(v) for v in np.asarray(down, float))
        if self._along is not None and self._along[0] == key:
            return self._along[1]
        k = self.camera
        along = k.ray_x[None, :] * np.float32(key[0]) + k.ray_y[:, None] * np.float32(key[1])
        along = (along + np.float32(key[2])).astype(np.float32)
        self._along = (key, along)
        return along
