"""What `accessibot eval` reads from a session folder, through services.sensor.session_format.

One place adapts the sensor layer's SessionReader (format "accessibot-rgbd/1", described in
docs/sensor.md) to eval: labels as ScoredPose (checked against
Table III), joints.csv as a (F, 20, 3) stream over frames.csv's frames, the frame clock.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from schemas.rules import COMPONENTS, check_level
from schemas.vocab import KINECT_JOINTS
from services.nisa.scoring import ScoredPose
from services.sensor.session_format import SessionFormatError, SessionReader

log = logging.getLogger(__name__)


class EvalError(ValueError):
    """A bad session folder or argument; the message is one line naming what is wrong."""


@dataclass
class Session:
    root: Path
    reader: SessionReader
    meta: dict  # meta.json as validated by SessionMeta
    frames: list[tuple[int, float]]  # frames.csv (index, timestamp_s), file order
    poses: list[ScoredPose] | None  # None without poses.csv
    gravity: np.ndarray | None  # unit "down", camera frame, from meta.json

    @property
    def name(self) -> str:
        return self.root.name

    @property
    def times_s(self) -> list[float] | None:
        """Timestamp by frame index (NaN for indices frames.csv lacks)."""
        if not self.frames:
            return None
        out = [math.nan] * (max(i for i, _ in self.frames) + 1)
        for i, t in self.frames:
            out[i] = t
        return out

    @property
    def frame_count(self) -> int:
        return len(self.frames)


def load_session(path: str | Path) -> Session:
    """Open a session (metadata, frame clock, labels; images are read lazily by `reader`)."""
    root = Path(path)
    if not root.is_dir():
        raise EvalError(f"session {root}: no such folder")
    if not (root / "meta.json").exists():
        raise EvalError(f"session {root}: no meta.json")
    try:
        reader = SessionReader(root)
        raw_poses = reader.poses()
    except SessionFormatError as exc:
        raise EvalError(str(exc)) from None
    with (root / "frames.csv").open(newline="") as f:  # validated by SessionReader
        frames = [(int(r["index"]), float(r["timestamp_s"])) for r in csv.DictReader(f)]
    poses = None
    if raw_poses is not None:
        poses = []
        for n, r in enumerate(raw_poses, 2):
            try:
                check_level(r["level"], r["finer"])
                comps = {k: r[k] for k in COMPONENTS}
                poses.append(
                    ScoredPose(r["start_frame"], r["end_frame"], r["level"], r["finer"], comps)
                )
            except ValueError as exc:
                raise EvalError(f"{root / 'poses.csv'} line {n}: {exc}") from None
    g = reader.gravity
    gravity = None if g is None else g / np.linalg.norm(g)
    return Session(root, reader, reader.meta.model_dump(), frames, poses, gravity)


def read_background(session: Session) -> list[np.ndarray]:
    """background/ depth frames (H, W) uint16 millimetres (SessionReader converts the session's
    depth_scale); [] if none."""
    try:
        return session.reader.background()
    except SessionFormatError as exc:
        raise EvalError(str(exc)) from None


def read_joints(session: Session) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """joints.csv as (frames (F,) int, times_s (F,) float, joints (F, 20, 3) float metres).

    Frames are frames.csv's in index order; a frame without all 20 joints has NaN rows
    (untracked).
    """
    try:
        by_frame = session.reader.joints()
    except SessionFormatError as exc:
        raise EvalError(str(exc)) from None
    if by_frame is None:
        raise EvalError(f"session {session.root}: no joints.csv (needed by --method skeleton)")
    rows = sorted(session.frames)
    frames = np.array([i for i, _ in rows], dtype=np.int64)
    times = np.array([t for _, t in rows], dtype=np.float64)
    stream = np.full((len(frames), len(KINECT_JOINTS), 3), np.nan)
    for k, f in enumerate(frames):
        got = by_frame.get(int(f))
        if got and len(got) == len(KINECT_JOINTS):
            stream[k] = [got[name] for name in KINECT_JOINTS]
    return frames, times, stream


def read_truth(session: Session) -> dict[int, dict] | None:
    """truth/frames.csv (frame index -> typed row), or None when the session has none. Scoring
    only: no method reads it while it infers."""
    try:
        return session.reader.truth()
    except SessionFormatError as exc:
        raise EvalError(str(exc)) from None


def session_gravity(session: Session) -> np.ndarray:
    """meta.json gravity, else the background's horizontal plane, else the camera's +y."""
    if session.gravity is not None:
        return session.gravity
    from services.geometry.vertical import estimate_gravity

    background = read_background(session)
    g = estimate_gravity(background[0], session.reader.camera) if background else None
    if g is None:
        log.warning(
            "%s: no gravity in meta.json and none found in background/: using +y", session.name
        )
        return np.array([0.0, 1.0, 0.0])
    return g
