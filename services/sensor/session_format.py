"""RGB-D session folders (format "accessibot-rgbd/1"): the public names of the format.

Layout (docs/sensor.md describes it): meta.json, frames.csv, color/NNNNNN.png|.jpg (BGR),
depth/NNNNNN.png (uint16, value * depth_scale metres, 0 = no reading), optional background/,
poses.csv (coder labels per static pose), joints.csv (Kinect v1 skeleton, camera frame metres).
Extension written by synthetic sessions: truth/labels/NNNNNN.png (uint8 indices into
schemas.vocab.TRUTH_LABELS) and truth/frames.csv (per-frame pose truth).

`session_meta` holds meta.json's model, the headers and limits; `session_reader` the reader;
`session_writer` the writer; `session_check.check_session` checks a whole folder. Every
problem with a file is a `SessionFormatError` with a one-line message naming the file and the
frame (or field).
"""

from .session_meta import (
    FORMAT,
    FRAMES_HEADER,
    JOINTS_HEADER,
    MAX_FRAME_INDEX,
    MAX_PIXELS,
    MAX_SIDE,
    POSES_HEADER,
    TRUTH_HEADER,
    SessionFormatError,
    SessionMeta,
    read_meta,
)
from .session_reader import SessionFrame, SessionReader
from .session_writer import SessionWriter, truth_row

__all__ = [
    "FORMAT",
    "FRAMES_HEADER",
    "JOINTS_HEADER",
    "MAX_FRAME_INDEX",
    "MAX_PIXELS",
    "MAX_SIDE",
    "POSES_HEADER",
    "TRUTH_HEADER",
    "SessionFormatError",
    "SessionFrame",
    "SessionMeta",
    "SessionReader",
    "SessionWriter",
    "read_meta",
    "truth_row",
]
