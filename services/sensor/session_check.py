"""`check_session`: a session folder against the format and its labels against each other.

Used by tests and by `accessibot generate --check`; never raises for a bad session, it lists
one-line problems instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schemas.vocab import KINECT_JOINTS, TRUTH_LABELS

from .session_format import SessionFormatError, SessionReader


@dataclass
class SessionCheck:
    """Result of check_session: `problems` are one-line messages; ok when there are none."""

    path: Path
    n_frames: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _lean_from_joints(j: dict[str, np.ndarray], down: np.ndarray) -> str:
    from .world.truth import lean_angles, lean_class

    left = j["HipLeft"] - j["HipRight"]
    facing = np.cross(left, -down)  # body frame (left, up, front) is right-handed
    return lean_class(*lean_angles(j["HipCenter"], j["ShoulderCenter"], down, facing))


def check_session(path: str | Path, *, min_hold_s: float = 4.0, agree: float = 0.9) -> SessionCheck:
    """Check a session folder against the format; never raises for a bad session.

    Checks: meta.json, frames.csv, every colour/depth/label image (type, size, label values),
    background/, joints.csv (20 joints per frame), truth/frames.csv (valid classes, Table III),
    poses.csv (valid, Table III, inside the session, held >= min_hold_s, agreeing with the
    truth in at least `agree` of its frames and with the lean measured on joints.csv).
    """
    from schemas.rules import level_of as nisa_level

    rep = SessionCheck(Path(path))
    try:
        reader = SessionReader(path)
    except SessionFormatError as exc:
        rep.problems.append(str(exc))
        return rep
    meta = reader.meta
    rep.n_frames = len(reader)
    indices = reader.frame_indices()
    if len(set(indices)) != len(indices):
        rep.problems.append(f"{reader.path / 'frames.csv'}: duplicate frame indices")
    ts = [r[1] for r in reader._rows]
    if any(b < a for a, b in zip(ts, ts[1:], strict=False)):
        rep.problems.append(f"{reader.path / 'frames.csv'}: timestamps decrease")
    for i in range(len(reader)):
        try:
            fr = reader[i]
        except SessionFormatError as exc:
            rep.problems.append(str(exc))
            continue
        if fr.labels is not None and int(fr.labels.max()) >= len(TRUTH_LABELS):
            rep.problems.append(
                f"{reader.path}/truth/labels/{fr.index:06d}.png (frame {fr.index}): "
                f"label {int(fr.labels.max())} not in TRUTH_LABELS"
            )
    try:
        reader.background()
        joints = reader.joints()
        truth = reader.truth()
        poses = reader.poses()
    except SessionFormatError as exc:
        rep.problems.append(str(exc))
        return rep
    if joints is not None:
        for f in indices:
            got = joints.get(f, {})
            if len(got) != len(KINECT_JOINTS) or not all(
                np.all(np.isfinite(v)) for v in got.values()
            ):
                rep.problems.append(
                    f"{reader.path / 'joints.csv'} (frame {f}): expected "
                    f"{len(KINECT_JOINTS)} finite joints, got {len(got)}"
                )
                break
    if truth is not None:
        missing = [f for f in indices if f not in truth]
        if missing:
            rep.problems.append(f"{reader.path / 'truth/frames.csv'} (frame {missing[0]}): no row")
        for f, t in truth.items():
            try:
                lv, fi = nisa_level(t["lower_trunk"], t["upper_trunk"], t["lean"], t["arms"])
            except ValueError as exc:
                rep.problems.append(f"{reader.path / 'truth/frames.csv'} (frame {f}): {exc}")
                break
            if (lv, fi) != (t["level"], t["finer"]):
                rep.problems.append(
                    f"{reader.path / 'truth/frames.csv'} (frame {f}): level/finer "
                    f"{t['level']}/{t['finer']} disagree with Table III ({lv}/{fi})"
                )
                break
    down = reader.gravity
    pp = reader.path / "poses.csv"
    for r in poses or []:
        s, e = r["start_frame"], r["end_frame"]
        where = f"{pp} (frames {s}-{e})"
        lv, fi = nisa_level(r["lower_trunk"], r["upper_trunk"], r["lean"], r["arms"])
        if (lv, fi) != (r["level"], r["finer"]):
            rep.problems.append(
                f"{where}: level/finer {r['level']}/{r['finer']} disagree with "
                f"Table III ({lv}/{fi})"
            )
        span = [f for f in indices if s <= f <= e]
        if e < s or s not in indices or e not in indices:
            rep.problems.append(f"{where}: not a frame range of this session")
            continue
        if (e - s + 1) / meta.fps < min_hold_s - 1e-6:
            rep.problems.append(f"{where}: held {(e - s + 1) / meta.fps:.2f} s < {min_hold_s} s")
        if truth is not None:
            rows = [truth[f] for f in span if f in truth]
            if not all(t["in_hold"] for t in rows) or len({t["pose_id"] for t in rows}) > 1:
                rep.problems.append(f"{where}: truth is not one hold over the row")
            keys = ("lower_trunk", "upper_trunk", "lean", "arms")
            same = sum(all(t[k] == r[k] for k in keys) for t in rows)
            if same < agree * len(rows):
                rep.problems.append(
                    f"{where}: components agree with truth in {same}/{len(rows)} frames"
                )
        if joints is not None and down is not None:
            same = sum(
                _lean_from_joints(joints[f], down / np.linalg.norm(down)) == r["lean"]
                for f in span
                if f in joints
            )
            if same < agree * len(span):
                rep.problems.append(
                    f"{where}: lean {r['lean']} agrees with joints.csv in {same}/{len(span)} frames"
                )
    return rep
