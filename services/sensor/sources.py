"""Frame sources of the sensor service: one protocol for synthetic, recorded and live frames.

    src = open_source("synthetic", seed=3, fps=30)       # or "session:PATH", "realsense",
    for frame in src: ...                                 #    "k4a", "openni2"

Every source yields `SourceFrame`s: colour (H, W, 3) uint8 BGR and depth (H, W) uint16 mm
registered to it, timestamps on the source's own clock (session/synthetic: seconds from the
start; devices: the device clock). Sources do not pace themselves to real time except devices,
which block on the hardware; the service paces by `time_s`.

`estimate_gravity` finds the vertical from a depth image of the empty scene (floor plane).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from .session_format import SessionReader


@dataclass
class SyntheticTruth:
    """Ground truth of a synthetic frame: labels (H, W) uint8 (TRUTH_LABELS), the pose truth
    (world.FrameTruth) and the Kinect joints (name -> (3,) camera frame metres)."""

    labels: np.ndarray
    pose: object
    joints: dict[str, np.ndarray]


@dataclass
class SourceFrame:
    """One RGB-D frame from a source (see module docstring). gravity: unit down (3,) in the
    camera frame, or None when unknown."""

    index: int
    time_s: float
    color_bgr: np.ndarray
    depth_mm: np.ndarray
    intrinsics: dict
    gravity: np.ndarray | None = None
    truth: SyntheticTruth | None = None


@runtime_checkable
class FrameSource(Protocol):
    """What the sensor service needs from a source."""

    intrinsics: dict
    fps: float

    def __iter__(self) -> Iterator[SourceFrame]: ...

    def background_frames(self, n: int) -> list[np.ndarray]: ...

    def close(self) -> None: ...


class SyntheticSource:
    """Frames of a SyntheticWorld; with `loop` the script repeats (time keeps increasing)."""

    def __init__(
        self,
        *,
        seed: int = 0,
        fps: float = 30.0,
        script: str | Path | None = None,
        seconds: float = 120.0,
        loop: bool = True,
        gravity: bool = True,
    ):
        from .world import SyntheticWorld

        self.world = SyntheticWorld(
            seed, fps, seconds=seconds, script=script, write_gravity=gravity
        )
        self.fps, self.loop = float(fps), loop
        self.intrinsics = self.world.intrinsics
        self.gravity = self.world.gravity if gravity else None

    def __iter__(self) -> Iterator[SourceFrame]:
        n, k = len(self.world), 0
        while True:
            for i in range(n):
                f = self.world.render(i)
                yield SourceFrame(
                    k * n + i,
                    (k * n + i) / self.fps,
                    f.color_bgr,
                    f.depth_mm,
                    self.intrinsics,
                    self.gravity,
                    SyntheticTruth(f.labels, f.truth, f.joints),
                )
            k += 1
            if not self.loop:
                return

    def background_frames(self, n: int) -> list[np.ndarray]:
        return self.world.background_frames(n)

    def close(self) -> None:
        pass


class SessionSource:
    """Frames of a recorded session folder; bad frames are skipped (logged) by default."""

    def __init__(self, path: str | Path, *, loop: bool = False, on_error: str = "skip"):
        self.reader = SessionReader(path, on_error=on_error)
        self.fps, self.loop = self.reader.meta.fps, loop
        self.intrinsics = self.reader.intrinsics
        self.gravity = self.reader.gravity
        self._truth = self.reader.truth()
        self._joints = self.reader.joints()

    def __iter__(self) -> Iterator[SourceFrame]:
        n = len(self.reader)
        span = n / self.fps
        k = 0
        while True:
            for f in self.reader:
                truth = None
                if f.labels is not None or self._truth is not None:
                    truth = SyntheticTruth(
                        f.labels,
                        (self._truth or {}).get(f.index),
                        (self._joints or {}).get(f.index, {}),
                    )
                yield SourceFrame(
                    f.index + k * n,
                    f.timestamp_s + k * span,
                    f.color_bgr,
                    f.depth_mm,
                    self.intrinsics,
                    self.gravity,
                    truth,
                )
            k += 1
            if not self.loop or n == 0:
                return

    def background_frames(self, n: int) -> list[np.ndarray]:
        return self.reader.background()[:n]

    def close(self) -> None:
        pass


SOURCE_KINDS: tuple[str, ...] = ("synthetic", "session:PATH", "realsense", "k4a", "openni2")


def open_source(spec: str, **opts) -> FrameSource:
    """Open a source by spec: "synthetic" (seed, fps, script, seconds, loop, gravity),
    "session:PATH" (loop, on_error), "realsense" / "k4a" / "openni2" (see devices.py).

    Raises ValueError for an unknown spec or option, devices.DeviceUnavailable when a device
    backend or device is missing, session_format.SessionFormatError for a bad session."""
    try:
        if spec == "synthetic":
            return SyntheticSource(**opts)
        if spec.startswith("session:"):
            return SessionSource(spec[len("session:") :], **opts)
        if spec in ("realsense", "k4a", "openni2"):
            from . import devices

            cls = {
                "realsense": devices.RealSenseSource,
                "k4a": devices.K4ASource,
                "openni2": devices.OpenNI2Source,
            }[spec]
            return cls(**opts)
    except TypeError as exc:
        raise ValueError(f"source {spec!r}: bad option ({exc})") from None
    raise ValueError(f"source must be one of {', '.join(SOURCE_KINDS)}, got {spec!r}")


# --- vertical from the floor ------------------------------------------------------------


def backproject(depth_mm: np.ndarray, intrinsics: dict, *, stride: int = 1) -> np.ndarray:
    """(N, 3) camera-frame points (metres) of the valid pixels, every `stride`-th row/column."""
    d = depth_mm[::stride, ::stride].astype(np.float64) / 1000.0
    v, u = np.nonzero(d)
    z = d[v, u]
    u, v = u * stride, v * stride
    return np.stack(
        [
            (u - intrinsics["cx"]) / intrinsics["fx"] * z,
            (v - intrinsics["cy"]) / intrinsics["fy"] * z,
            z,
        ],
        axis=1,
    )


def _points_and_normals(depth_mm: np.ndarray, intr: dict, stride: int, k: int = 3):
    """(N, 3) points and (N, 3) unit local normals (central differences over +-k samples)."""
    d = depth_mm[::stride, ::stride].astype(np.float64) / 1000.0
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w] * stride
    p = np.stack([(u - intr["cx"]) / intr["fx"] * d, (v - intr["cy"]) / intr["fy"] * d, d], -1)
    du = np.zeros_like(p)
    dv = np.zeros_like(p)
    du[:, k:-k] = p[:, 2 * k :] - p[:, : -2 * k]
    dv[k:-k] = p[2 * k :] - p[: -2 * k]
    n = np.cross(du, dv)
    ok = d > 0
    for sh in ((0, k), (0, -k), (k, 0), (-k, 0)):  # all four neighbours must be valid
        ok &= np.roll(d, sh, axis=(0, 1)) > 0
    nn = np.linalg.norm(n, axis=-1)
    ok &= nn > 1e-12
    ok[:k] = ok[-k:] = False
    ok[:, :k] = ok[:, -k:] = False
    return p[ok], n[ok] / nn[ok][:, None]


def estimate_gravity(
    depth_mm: np.ndarray,
    intrinsics: dict,
    *,
    max_tilt_deg: float = 30.0,
    min_fraction: float = 0.04,
    iterations: int = 300,
    stride: int = 4,
    seed: int = 0,
) -> np.ndarray | None:
    """Unit "down" (3,) in the camera frame from the floor in a depth image, or None.

    RANSAC finds planes whose normal is within `max_tilt_deg` of the camera's y axis and that
    hold at least `min_fraction` of the points (inlier band grows with z^2 like Kinect noise);
    of those the lowest (farthest below the camera: the floor, not a table top) wins; when
    only a ceiling is seen its normal serves. Planes are refined by least squares. depth_mm : (H,
    W) uint16; intrinsics: fx, fy, cx, cy.
    """
    if depth_mm.ndim != 2 or depth_mm.dtype != np.uint16:
        raise ValueError("depth_mm must be a 2-D uint16 array")
    pts, normals = _points_and_normals(depth_mm, intrinsics, stride)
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
