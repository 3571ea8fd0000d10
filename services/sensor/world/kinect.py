"""Kinect v1 sensor model: what the depth and colour cameras make of the geometric truth.

Depth (structured light, 7.5 cm projector baseline):
- disparity quantisation: depth is 1/(integer disparity), a step of ~2.85e-3 z^2 m (z in m),
  with sub-step noise of `disparity_noise` steps before rounding;
- projector shadow: a surface the projector cannot see (beside an object's edge, on the far
  side from the projector) has no reading;
- holes: pixels at depth discontinuities drop out at random, as do IR-absorbing surfaces
  (hair, dark clothes; per-material probability, spatially clustered) and grazing surfaces;
- range: readings outside [min_range, max_range] are 0; an 8-pixel band at the left edge has no
  depth (the registration border of a Kinect).
Colour: exposure and white balance drift slowly (seeded sinusoids), Gaussian sensor noise.

Random fields come from a noise bank drawn once per session; a frame takes a seeded random
window of it, so frames are random-access and deterministic at a few milliseconds each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .primitives import Intrinsics

BASELINE_M = 0.075
STEP_INV_M = 2.85e-3  # quantisation step of 1/z (1/m): dz = z^2 * 2.85e-3
_PAD = 48


@dataclass(frozen=True)
class KinectParams:
    """Sensor model parameters (see module docstring)."""

    disparity_noise: float = 0.35
    min_range: float = 0.5
    max_range: float = 4.5
    edge_hole_prob: float = 0.45
    edge_jump: float = 0.04  # relative depth jump that marks an edge
    colour_noise: float = 2.2  # 8-bit grey levels, std
    exposure_drift: float = 0.06  # relative
    wb_drift: float = 0.04  # relative per channel
    left_border: int = 8


class KinectModel:
    """Turns a geometric composite into Kinect-like uint16 depth and uint8 colour.

    rng : np.random.Generator for the session's noise bank; frames are then seeded by index.
    """

    def __init__(
        self, intr: Intrinsics, rng: np.random.Generator, params: KinectParams | None = None
    ):
        self.intr = intr
        self.p = params or KinectParams()
        h, w = intr.height + _PAD, intr.width + _PAD
        self._gauss = rng.standard_normal((h, w)).astype(np.float32)
        self._uni = rng.random((h, w)).astype(np.float32)
        low = rng.random((h // 8 + 1, w // 8 + 1)).astype(np.float32)
        low = cv2.resize(low, (w, h), interpolation=cv2.INTER_CUBIC)
        self._blob = np.clip((low - low.mean()) / (low.std() * 3.4) + 0.5, 0, 1).astype(np.float32)
        self._cnoise = (rng.standard_normal((h, w, 3)) * self.p.colour_noise).astype(np.float32)
        self._phase = rng.uniform(0, 2 * math.pi, 8)
        self._seed = int(rng.integers(2**31))
        u = np.arange(intr.width, dtype=np.float32)
        self._u = np.broadcast_to(u[None, :], (intr.height, intr.width))

    def _win(self, bank: np.ndarray, frame: int, k: int) -> np.ndarray:
        r = np.random.default_rng([self._seed, frame, k])
        oy, ox = r.integers(0, _PAD, 2)
        return bank[oy : oy + self.intr.height, ox : ox + self.intr.width]

    def shadow_mask(self, z: np.ndarray) -> np.ndarray:
        """(H, W) bool: points the projector (at +x of the camera) cannot see.

        A point is shadowed when a nearer point to its right maps to a projector column at or
        left of its own (projector column u_p = u - f b / z must increase along a row)."""
        with np.errstate(divide="ignore"):
            up = self._u[: z.shape[0]] - np.float32(self.intr.fx * BASELINE_M) / z
        up = np.where(np.isfinite(z), up, np.float32(np.inf))
        rmin = np.minimum.accumulate(up[:, ::-1], axis=1)[:, ::-1]
        right = np.empty_like(rmin)
        right[:, :-1] = rmin[:, 1:]
        right[:, -1] = np.inf
        return up > right + 0.5

    def edge_mask(self, z: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels next to a relative depth jump larger than `edge_jump`."""
        zf = np.where(np.isfinite(z), z, 10.0).astype(np.float32)
        mx = cv2.dilate(zf, np.ones((3, 3), np.uint8))
        mn = cv2.erode(zf, np.ones((3, 3), np.uint8))
        return (mx - mn) > self.p.edge_jump * mn

    def depth(
        self,
        z: np.ndarray,
        ir_dropout: np.ndarray,
        frame: int,
        *,
        static_holes: np.ndarray | None = None,
    ) -> np.ndarray:
        """Depth (H, W) uint16 millimetres (0 = no reading) from true z (H, W) float32 metres.

        ir_dropout : (H, W) float32 probability of a missing reading per surface.
        static_holes : optional precomputed (H, W) float32 hole probability of the room
        (shadows and edges of furniture), replacing the full-image edge/shadow pass.
        """
        p = self.p
        hole = np.maximum(ir_dropout, 0.0)
        if static_holes is not None:
            hole = np.maximum(hole, static_holes)
        clumped = self._win(self._blob, frame, 0)
        uni = self._win(self._uni, frame, 1)
        missing = clumped < hole * 0.9
        missing |= uni < hole * 0.1
        with np.errstate(divide="ignore"):
            inv = np.float32(1.0) / z
        inv = inv + self._win(self._gauss, frame, 2) * np.float32(p.disparity_noise * STEP_INV_M)
        q = np.maximum(np.rint(inv * np.float32(1.0 / STEP_INV_M)), 1.0)
        zq = np.float32(STEP_INV_M) * q
        mm = np.float32(1000.0) / zq
        ok = (mm >= p.min_range * 1000) & (mm <= p.max_range * 1000) & ~missing
        out = np.where(ok, mm + 0.5, 0).astype(np.uint16)
        out[:, : p.left_border] = 0
        return out

    def holes(self, z: np.ndarray, frame: int) -> np.ndarray:
        """(H, W) float32 hole probability from shadows (1) and depth edges (edge_hole_prob)."""
        hp = self.edge_mask(z).astype(np.float32) * np.float32(self.p.edge_hole_prob)
        hp[self.shadow_mask(z)] = 1.0
        return hp

    def colour(self, colour: np.ndarray, frame: int, time_s: float) -> np.ndarray:
        """Colour (H, W, 3) uint8 BGR from shaded albedo (H, W, 3) float32 0..1."""
        ph = self._phase
        expo = 1.0 + self.p.exposure_drift * math.sin(0.21 * time_s + ph[0])
        wb = [
            1.0 + self.p.wb_drift * math.sin((0.13 + 0.03 * c) * time_s + ph[1 + c])
            for c in range(3)
        ]
        gain = (np.array(wb) * expo * 255.0).astype(np.float32)
        img = colour * gain + self._win(self._cnoise, frame, 3)
        return np.clip(img, 0, 255).astype(np.uint8)
