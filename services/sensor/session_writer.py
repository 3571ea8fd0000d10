"""Write RGB-D session folders (format "accessibot-rgbd/1"); the reader is session_reader."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np

from schemas.vocab import KINECT_JOINTS

from .session_meta import FRAMES_HEADER, JOINTS_HEADER, POSES_HEADER, TRUTH_HEADER, SessionMeta

#: PNG encoder settings per image kind (lossless whatever they are: they trade time against
#: size only): colour (camera noise leaves little for LZ matches to find) with the "up" filter
#: and run-length matching, depth (smooth surfaces, long equal runs) unfiltered at level 1.
#: `python bench/session_png.py`: 2.8-3.2x faster than zlib's level 3 with every filter tried
#: (the writer's earlier setting), on synthetic and on real Kinect and Xtion frames, at -11 % to
#: +14 % of its size. The encoder was most of `accessibot generate`'s time.
PNG_PARAMS = {
    "color": [
        cv2.IMWRITE_PNG_COMPRESSION,
        3,
        cv2.IMWRITE_PNG_STRATEGY,
        cv2.IMWRITE_PNG_STRATEGY_RLE,
        cv2.IMWRITE_PNG_FILTER,
        cv2.IMWRITE_PNG_FILTER_UP,
    ],
    "depth": [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE],
    "labels": [cv2.IMWRITE_PNG_COMPRESSION, 3],
}


def _fmt(v: float) -> str:
    return f"{v:.6f}"


class SessionWriter:
    """Write a session folder. Use as a context manager or call `close()` (writes the CSVs).

    meta : SessionMeta or dict for it. color_format : "png" or "jpg".
    """

    def __init__(
        self,
        path: str | Path,
        meta: SessionMeta | dict,
        *,
        color_format: str = "png",
        jpeg_quality: int = 95,
        overwrite: bool = False,
    ):
        if color_format not in ("png", "jpg"):
            raise ValueError(f"color_format must be 'png' or 'jpg', got {color_format!r}")
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()) and not overwrite:
            raise ValueError(f"path {self.path} exists and is not empty (use overwrite)")
        self.meta = meta if isinstance(meta, SessionMeta) else SessionMeta.model_validate(meta)
        self.color_format, self.jpeg_quality = color_format, int(jpeg_quality)
        for d in ("color", "depth"):
            (self.path / d).mkdir(parents=True, exist_ok=True)
        d = self.meta.model_dump(exclude_none=True)
        (self.path / "meta.json").write_text(json.dumps(d, indent=1) + "\n")
        self._frames: list[tuple] = []
        self._joints: list[tuple] = []
        self._truth: list[dict] = []
        self._n_bg = 0

    def _check(self, img: np.ndarray, name: str, dtype, channels: int) -> None:
        ch = 1 if img.ndim == 2 else img.shape[2]
        if (
            img.dtype != dtype
            or ch != channels
            or img.shape[:2] != (self.meta.height, self.meta.width)
        ):
            raise ValueError(
                f"{name} must be ({self.meta.height}, {self.meta.width}"
                f"{', 3' if channels == 3 else ''}) {np.dtype(dtype).name}, got "
                f"{img.shape} {img.dtype}"
            )

    def _write(self, path: Path, img: np.ndarray, kind: str) -> None:
        params = (
            [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
            if path.suffix == ".jpg"
            else PNG_PARAMS[kind]
        )
        ok, buf = cv2.imencode(path.suffix, img, params)
        if not ok:
            raise ValueError(f"cannot encode {path}")
        path.write_bytes(buf.tobytes())

    def write_frame(
        self,
        color_bgr: np.ndarray,
        depth_mm: np.ndarray,
        *,
        timestamp_s: float | None = None,
        index: int | None = None,
        labels: np.ndarray | None = None,
        joints: dict | None = None,
        truth: dict | None = None,
    ) -> int:
        """Add one frame; returns its index. depth_mm (H, W) uint16 in depth_scale units."""
        index = len(self._frames) if index is None else int(index)
        ts = index / self.meta.fps if timestamp_s is None else float(timestamp_s)
        self._check(color_bgr, "color_bgr", np.uint8, 3)
        self._check(depth_mm, "depth_mm", np.uint16, 1)
        cname = f"color/{index:06d}.{self.color_format}"
        dname = f"depth/{index:06d}.png"
        self._write(self.path / cname, color_bgr, "color")
        self._write(self.path / dname, depth_mm, "depth")
        if labels is not None:
            self._check(labels, "labels", np.uint8, 1)
            (self.path / "truth" / "labels").mkdir(parents=True, exist_ok=True)
            self._write(self.path / "truth" / "labels" / f"{index:06d}.png", labels, "labels")
        if joints:
            for name in KINECT_JOINTS:
                if name in joints:
                    self._joints.append((index, name, *(float(v) for v in joints[name])))
        if truth is not None:
            self._truth.append({"index": index, **truth})
        self._frames.append((index, ts, cname, dname))
        return index

    def write_background(self, depth_mm: np.ndarray) -> None:
        self._check(depth_mm, "depth_mm", np.uint16, 1)
        (self.path / "background").mkdir(exist_ok=True)
        self._write(self.path / "background" / f"{self._n_bg:06d}.png", depth_mm, "depth")
        self._n_bg += 1

    def write_poses(self, rows: list[dict]) -> None:
        with (self.path / "poses.csv").open("w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(POSES_HEADER)
            for r in rows:
                w.writerow([r[k] for k in POSES_HEADER])

    def close(self) -> None:
        with (self.path / "frames.csv").open("w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(FRAMES_HEADER)
            for i, ts, c, d in self._frames:
                w.writerow([i, _fmt(ts), c, d])
        if self._joints:
            with (self.path / "joints.csv").open("w", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(JOINTS_HEADER)
                for fr, name, x, y, z in self._joints:
                    w.writerow([fr, name, _fmt(x), _fmt(y), _fmt(z)])
        if self._truth:
            (self.path / "truth").mkdir(exist_ok=True)
            with (self.path / "truth" / "frames.csv").open("w", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(TRUTH_HEADER)
                for t in self._truth:
                    w.writerow(
                        [
                            _fmt(t[k])
                            if isinstance(t[k], float)
                            else int(t[k])
                            if isinstance(t[k], bool)
                            else t[k]
                            for k in TRUTH_HEADER
                        ]
                    )

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def truth_row(truth) -> dict:
    """truth/frames.csv fields (without index) from a world.FrameTruth."""
    p = truth.pose
    return {
        "in_hold": bool(truth.in_hold),
        "pose_id": int(truth.pose_id),
        "lower_trunk": p.lower_trunk,
        "upper_trunk": p.upper_trunk,
        "lean": p.lean,
        "arms": p.arms,
        "level": p.level,
        "finer": int(p.finer),
        "lower_trunk_angle_deg": p.lower_trunk_angle_deg,
        "upper_trunk_angle_deg": p.upper_trunk_angle_deg,
        "lean_toward_deg": p.lean_toward_deg,
        "lean_side_deg": p.lean_side_deg,
        "arms_offset_m": p.arms_offset_m,
        "user_distance_m": p.user_distance_m,
    }
