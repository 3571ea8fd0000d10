"""Frame sources of the sensor service: one protocol for synthetic, recorded and live frames.

    src = open_source("synthetic", seed=3, fps=30)       # or "session:PATH", "realsense",
    for frame in src: ...                                 #    "k4a", "openni2"

`base` holds the frame type, the protocol and the registry of source names (SOURCES);
`synthetic`, `session` and `devices` the sources. Depth leaves every source in millimetres.
The vertical from an empty scene: services.geometry.vertical.estimate_gravity.
"""

from .base import (
    SOURCE_NAMES,
    SOURCE_SPECS,
    SOURCES,
    DeviceUnavailable,
    FrameSource,
    SourceFrame,
    SourceKind,
    SourceName,
    SyntheticTruth,
    open_source,
    parse_source_spec,
)
from .session import SessionSource
from .synthetic import SyntheticSource

__all__ = [
    "SOURCES",
    "SOURCE_NAMES",
    "SOURCE_SPECS",
    "DeviceUnavailable",
    "FrameSource",
    "SessionSource",
    "SourceFrame",
    "SourceKind",
    "SourceName",
    "SyntheticSource",
    "SyntheticTruth",
    "open_source",
    "parse_source_spec",
]
