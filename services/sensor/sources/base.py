"""What every frame source shares: the frame type, the source protocol and the one registry of
source names.

Every source yields `SourceFrame`s: colour (H, W, 3) uint8 BGR and depth (H, W) uint16
millimetres registered to it (a source that stores or receives another unit converts it once,
with services.geometry.units.depth_to_mm), timestamps on the source's own clock
(session/synthetic: seconds from the start; devices: the device clock). Sources do not pace
themselves to real time except devices, which block on the hardware; the service paces by
`time_s`.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np


class DeviceUnavailable(RuntimeError):
    """The device backend package or the device itself is missing (one-line message)."""


@dataclass
class SyntheticTruth:
    """Ground truth of a synthetic frame: labels (H, W) uint8 (TRUTH_LABELS), the pose truth
    (world.FrameTruth) and the Kinect joints (name -> (3,) camera frame metres)."""

    labels: np.ndarray
    pose: object
    joints: dict[str, np.ndarray]


@dataclass
class SourceFrame:
    """One RGB-D frame from a source (see module docstring). intrinsics: the camera (width,
    height, fx, fy, cx, cy; pixels); gravity: unit down (3,) in the camera frame, or None when
    unknown."""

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


@dataclass(frozen=True)
class SourceKind:
    """One kind of source: its name, what it is, and the class that opens it
    ("module:Class" in this package, imported only when the kind is opened, so that a device
    backend's package is needed only by the device). With `takes_path` the spec is NAME:PATH
    and the path is the class's first argument."""

    name: str
    summary: str
    factory: str
    takes_path: bool = False

    @property
    def spec(self) -> str:
        """How the kind is written on the command line ("session:PATH")."""
        return f"{self.name}:PATH" if self.takes_path else self.name

    def open(self, path: str | None = None, **opts) -> FrameSource:
        module, _, cls = self.factory.partition(":")
        factory = getattr(importlib.import_module(module, __package__), cls)
        return factory(path, **opts) if self.takes_path else factory(**opts)


#: The registry: every source name, written once. The sensor's `source` setting, its help, the
#: error messages and docs/sensor.md's table follow it.
SOURCES: dict[str, SourceKind] = {
    k.name: k
    for k in (
        SourceKind(
            "synthetic",
            "the synthetic world (options seed, fps, script, seconds, loop, gravity)",
            ".synthetic:SyntheticSource",
        ),
        SourceKind(
            "session",
            "a recorded session folder (options loop, on_error)",
            ".session:SessionSource",
            takes_path=True,
        ),
        SourceKind("realsense", "Intel RealSense D4xx (pyrealsense2)", ".devices:RealSenseSource"),
        SourceKind("k4a", "Azure Kinect (pyk4a)", ".devices:K4ASource"),
        SourceKind(
            "openni2",
            "OpenNI2: Kinect v1, Asus Xtion, PrimeSense (openni)",
            ".devices:OpenNI2Source",
        ),
    )
}
SOURCE_NAMES: tuple[str, ...] = tuple(SOURCES)
#: How each kind is written on the command line, in registry order.
SOURCE_SPECS: tuple[str, ...] = tuple(k.spec for k in SOURCES.values())
#: The names as a type, for settings.
SourceName = Literal[SOURCE_NAMES]  # type: ignore[valid-type]


def parse_source_spec(spec: str) -> tuple[SourceKind, str | None]:
    """(kind, path or None) of a spec such as "synthetic" or "session:PATH".

    Raises ValueError (one line) for an unknown name or a path missing or not wanted."""
    name, sep, path = str(spec).partition(":")
    kind = SOURCES.get(name)
    if kind is None:
        raise ValueError(f"source must be one of {', '.join(SOURCE_SPECS)}, got {spec!r}")
    if kind.takes_path and not path:
        raise ValueError(f"source {name!r} needs a path: {kind.spec}")
    if not kind.takes_path and sep:
        raise ValueError(f"source {name!r} takes no path, got {spec!r}")
    return kind, (path if kind.takes_path else None)


def open_source(spec: str, **opts) -> FrameSource:
    """Open a source by spec (one of SOURCE_SPECS) with the kind's options.

    Raises ValueError for an unknown spec or option, DeviceUnavailable when a device backend
    or device is missing, session_format.SessionFormatError for a bad session."""
    kind, path = parse_source_spec(spec)
    try:
        return kind.open(path, **opts)
    except TypeError as exc:
        raise ValueError(f"source {spec!r}: bad option ({exc})") from None
