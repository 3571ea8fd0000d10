"""Read RGB-D session folders (format "accessibot-rgbd/1"): frames, background, labels.

Every problem with a file is a `SessionFormatError` whose one-line message names the file and
the frame (or field). An image file whose header disagrees with meta.json is refused without
being decoded. Depth is handed on in millimetres whatever meta.json's depth_scale
(services.geometry.units.depth_to_mm), frames and background alike.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from schemas.vocab import KINECT_JOINTS, LEANS, LEVELS, ORIENTATIONS
from services.geometry.camera import Intrinsics
from services.geometry.units import depth_to_mm

from .codecs import image_size
from .session_meta import (
    FRAMES_HEADER,
    JOINTS_HEADER,
    MAX_FRAME_INDEX,
    POSES_HEADER,
    TRUTH_HEADER,
    SessionFormatError,
    SessionMeta,
    read_meta,
)
from .session_meta import session_error as _err

log = logging.getLogger(__name__)


@dataclass
class SessionFrame:
    """One frame: color_bgr (H, W, 3) uint8, depth_mm (H, W) uint16 millimetres (converted from
    the session's depth_scale when read), labels (H, W) uint8 or None."""

    index: int
    timestamp_s: float
    color_bgr: np.ndarray
    depth_mm: np.ndarray
    labels: np.ndarray | None = None


def _read_csv(path: Path, header: tuple[str, ...], *, required: bool) -> list[dict] | None:
    if not path.exists():
        if required:
            raise _err(path, None, "missing")
        return None
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as exc:
        raise _err(path, None, f"not UTF-8 text (byte {exc.start})") from None
    except csv.Error as exc:
        raise _err(path, None, f"not CSV ({exc})") from None
    except OSError as exc:
        raise _err(path, None, f"cannot be read ({exc.strerror or exc})") from None
    if not rows or tuple(rows[0]) != header:
        raise _err(path, None, f"header must be {','.join(header)}")
    out = []
    for n, r in enumerate(rows[1:], start=2):
        if not r:
            continue
        if len(r) != len(header):
            raise _err(path, None, f"line {n}: expected {len(header)} fields, got {len(r)}")
        out.append(dict(zip(header, r, strict=False)))
    return out


def _imread(path: Path, frame: int, flags: int, meta: SessionMeta) -> np.ndarray:
    """Decode an image file whose header announces meta's size (else refused undecoded)."""
    if not path.is_file():
        raise _err(path, frame, "missing")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _err(path, frame, f"cannot be read ({exc.strerror or exc})") from None
    try:
        w, h = image_size(data)
    except ValueError:
        raise _err(path, frame, "cannot be decoded (corrupt or not an image)") from None
    if (w, h) != (meta.width, meta.height):
        raise _err(path, frame, f"expected {meta.width}x{meta.height}, got {w}x{h}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise _err(path, frame, "cannot be decoded (corrupt or not an image)")
    return img


def _check_image(
    img: np.ndarray, path: Path, frame: int, meta: SessionMeta, dtype, channels: int, what: str
) -> np.ndarray:
    ch = 1 if img.ndim == 2 else img.shape[2]
    if img.dtype != dtype or ch != channels:
        raise _err(
            path,
            frame,
            f"expected {what} ({np.dtype(dtype).name}, {channels} channel(s)), "
            f"got {img.dtype.name} with {ch} channel(s)",
        )
    if img.shape[:2] != (meta.height, meta.width):
        raise _err(
            path, frame, f"expected {meta.width}x{meta.height}, got {img.shape[1]}x{img.shape[0]}"
        )
    return img


class SessionReader:
    """Random access and iteration over a session folder.

    on_error : "stop" raises SessionFormatError on the first bad frame while iterating;
    "skip" logs it, counts it in `skipped` and goes on. Indexing (`reader[i]`) always raises.
    """

    def __init__(
        self, path: str | Path, *, on_error: Literal["stop", "skip"] = "stop", labels: bool = True
    ):
        if on_error not in ("stop", "skip"):
            raise ValueError(f"on_error must be 'stop' or 'skip', got {on_error!r}")
        self.path = Path(path)
        if not self.path.is_dir():
            raise SessionFormatError(f"{self.path}: not a session folder")
        self.on_error = on_error
        self.meta = read_meta(self.path)
        self._load_labels = labels
        self.skipped = 0
        self._rows = self._read_frames()

    def _read_frames(self) -> list[tuple[int, float, str, str]]:
        p = self.path / "frames.csv"
        rows = _read_csv(p, FRAMES_HEADER, required=True)
        if not rows:
            raise _err(p, None, "no frames (header only)")
        out, seen = [], set()
        for n, r in enumerate(rows, start=2):
            try:
                index, ts = int(r["index"]), float(r["timestamp_s"])
            except ValueError:
                raise _err(p, None, f"line {n}: index/timestamp_s not numbers") from None
            if not 0 <= index <= MAX_FRAME_INDEX:
                raise _err(p, None, f"line {n}: index {index} not in [0, {MAX_FRAME_INDEX}]")
            if index in seen:
                raise _err(p, index, f"line {n}: duplicate index {index}")
            if not math.isfinite(ts) or ts < 0:
                raise _err(
                    p,
                    index,
                    f"line {n}: timestamp_s {r['timestamp_s']!r} is not a finite time >= 0",
                )
            for field in ("color", "depth"):
                rel = Path(r[field])
                if rel.is_absolute() or ".." in rel.parts or not r[field]:
                    raise _err(
                        p,
                        index,
                        f"line {n}: {field} {r[field]!r} must be a path inside the session",
                    )
            seen.add(index)
            out.append((index, ts, r["color"], r["depth"]))
        return out

    @property
    def intrinsics(self) -> dict:
        """The camera as a plain mapping (see SessionMeta.intrinsics); depth is in mm."""
        return self.meta.intrinsics

    @property
    def camera(self) -> Intrinsics:
        return self.meta.camera

    @property
    def gravity(self) -> np.ndarray | None:
        return None if self.meta.gravity is None else np.asarray(self.meta.gravity, float)

    def __len__(self) -> int:
        return len(self._rows)

    def frame_indices(self) -> list[int]:
        return [r[0] for r in self._rows]

    def __getitem__(self, i: int) -> SessionFrame:
        index, ts, cpath, dpath = self._rows[i]
        c = _check_image(
            _imread(self.path / cpath, index, cv2.IMREAD_UNCHANGED, self.meta),
            self.path / cpath,
            index,
            self.meta,
            np.uint8,
            3,
            "8-bit BGR colour",
        )
        dp = self.path / dpath
        d = _check_image(
            _imread(dp, index, cv2.IMREAD_UNCHANGED, self.meta),
            dp,
            index,
            self.meta,
            np.uint16,
            1,
            "16-bit depth",
        )
        d = depth_to_mm(d, self.meta.depth_scale)
        labels = None
        lp = self.path / "truth" / "labels" / f"{index:06d}.png"
        if self._load_labels and lp.exists():
            labels = _check_image(
                _imread(lp, index, cv2.IMREAD_UNCHANGED, self.meta),
                lp,
                index,
                self.meta,
                np.uint8,
                1,
                "8-bit label image",
            )
        return SessionFrame(index, ts, c, d, labels)

    def __iter__(self):
        for i in range(len(self)):
            try:
                yield self[i]
            except SessionFormatError as exc:
                if self.on_error == "stop":
                    raise
                self.skipped += 1
                log.warning("skipping: %s", exc)

    def background(self) -> list[np.ndarray]:
        """Depth frames (H, W) uint16 millimetres of background/ (converted from the session's
        depth_scale like the frames), sorted by name; [] when absent."""
        out = []
        for p in sorted((self.path / "background").glob("*.png")):
            raw = _check_image(
                _imread(
                    p, int(p.stem) if p.stem.isdigit() else -1, cv2.IMREAD_UNCHANGED, self.meta
                ),
                p,
                None,
                self.meta,
                np.uint16,
                1,
                "16-bit depth",
            )
            out.append(depth_to_mm(raw, self.meta.depth_scale))
        return out

    def poses(self) -> list[dict] | None:
        """poses.csv rows (ints for frames/finer), or None when absent."""
        rows = _read_csv(self.path / "poses.csv", POSES_HEADER, required=False)
        if rows is None:
            return None
        p = self.path / "poses.csv"
        for n, r in enumerate(rows, start=2):
            try:
                r["start_frame"], r["end_frame"], r["finer"] = (
                    int(r["start_frame"]),
                    int(r["end_frame"]),
                    int(r["finer"]),
                )
            except ValueError:
                raise _err(
                    p, None, f"line {n}: start_frame/end_frame/finer must be integers"
                ) from None
            for k, allowed in (
                ("lower_trunk", ORIENTATIONS),
                ("upper_trunk", ORIENTATIONS),
                ("arms", ORIENTATIONS),
                ("lean", LEANS),
                ("level", LEVELS),
            ):
                if r[k] not in allowed:
                    raise _err(p, r["start_frame"], f"line {n}: {k} {r[k]!r} not in {allowed}")
        return rows

    def joints(self) -> dict[int, dict[str, np.ndarray]] | None:
        """joints.csv as frame -> joint name -> (3,) metres, or None when absent."""
        rows = _read_csv(self.path / "joints.csv", JOINTS_HEADER, required=False)
        if rows is None:
            return None
        out: dict[int, dict[str, np.ndarray]] = {}
        p = self.path / "joints.csv"
        for n, r in enumerate(rows, start=2):
            try:
                f = int(r["frame"])
                xyz = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
            except ValueError:
                raise _err(p, None, f"line {n}: frame/x/y/z must be numbers") from None
            if r["joint"] not in KINECT_JOINTS:
                raise _err(p, f, f"line {n}: unknown joint {r['joint']!r}")
            out.setdefault(f, {})[r["joint"]] = xyz
        return out

    def truth(self) -> dict[int, dict] | None:
        """truth/frames.csv as frame index -> row (typed), or None when absent."""
        rows = _read_csv(self.path / "truth" / "frames.csv", TRUTH_HEADER, required=False)
        if rows is None:
            return None
        out = {}
        for n, r in enumerate(rows, start=2):
            try:
                t: dict[str, Any] = {
                    k: (
                        int(v)
                        if k in ("index", "in_hold", "pose_id", "finer")
                        else float(v)
                        if k.endswith(("_deg", "_m"))
                        else v
                    )
                    for k, v in r.items()
                }
            except ValueError:
                raise _err(
                    self.path / "truth" / "frames.csv", None, f"line {n}: bad number"
                ) from None
            t["in_hold"] = bool(t["in_hold"])
            out[t["index"]] = t
        return out
