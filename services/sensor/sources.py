"""Frame sources of the sensor service: one protocol for synthetic, recorded and live frames.

    src = open_source("synthetic", seed=3, fps=30)       # or "session:PATH", "realsense",
    for frame in src: ...                                 #    "k4a", "openni2"

Every source yields `SourceFrame`s: colour (H, W, 3) uint8 BGR and depth (H, W) uint16 mm
registered to it, timestamps on the source's own clock (session/synthetic: seconds from the
start; devices: the device clock). Sources do not pace themselves to real time except devices,
which block on the hardware; the service paces by `time_s`.

The vertical from an empty scene: services.geometry.vertical.estimate_gravity.
"""

from __future__ import annotations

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
