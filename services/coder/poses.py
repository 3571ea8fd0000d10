"""The coder's work list and files: detected static poses of sessions, coded like the paper's
expert did from the 2-D colour image (IV.C), and the agreement of two coders.

A session's detected poses come from ``live/levels.csv`` (written by `accessibot export` for a
live run). A coder's answers for a session go to ``SESSION/coders/<coder>.csv`` (nothing else of
the session is touched): the columns of the session format's ``poses.csv`` (start_frame,
end_frame, lower_trunk, upper_trunk, lean, arms, level, finer; level and finer from Table III),
then pose_id, participant_id, behaviour_type, session, coder and coded_at (UTC, ISO 8601).
``accessibot analyse`` reads the same files from a study's ``coders/`` folder.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

from schemas.vocab import LEANS, LEVELS, ORIENTATIONS
from services.nisa.scale import nisa_level
from services.nisa.scoring import cohen_kappa

CODER_ID_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-")
COLUMNS = (
    "start_frame",
    "end_frame",
    "lower_trunk",
    "upper_trunk",
    "lean",
    "arms",
    "level",
    "finer",
    "pose_id",
    "participant_id",
    "behaviour_type",
    "session",
    "coder",
    "coded_at",
)
#: Seconds into a pose at which its frame is shown when the pose has no end yet.
SHOW_AFTER_S = 2.0


class CoderError(ValueError):
    """A session, coder id or file that cannot be used (one line naming it)."""


@dataclass(frozen=True)
class PoseToCode:
    """One detected static pose of one session (frames inclusive; end None while held)."""

    session: Path
    pose_id: int
    start_frame: int
    end_frame: int | None
    shown_frame: int
    participant_id: str
    behaviour_type: str

    @property
    def key(self) -> str:
        return f"{self.session.name}/{self.pose_id}"


def check_coder_id(coder: str) -> str:
    if not coder or len(coder) > 32 or not set(coder) <= CODER_ID_CHARS:
        raise CoderError(f"coder id {coder!r} must be 1-32 letters, digits, _ or -")
    return coder


def _frame_indices(session: Path) -> list[int]:
    with open(session / "frames.csv", newline="") as f:
        return [int(r["index"]) for r in csv.DictReader(f)]


def session_poses(session: Path | str) -> list[PoseToCode]:
    """The detected poses of ``session`` in start order; CoderError when it has none listed."""
    session = Path(session)
    levels = session / "live" / "levels.csv"
    if not (session / "meta.json").is_file():
        raise CoderError(f"{session}: not a session folder (no meta.json)")
    if not levels.is_file():
        raise CoderError(
            f"{session}: no live/levels.csv (accessibot export writes the live run's poses there)"
        )
    meta = json.loads((session / "meta.json").read_text())
    fps = float(meta.get("fps", 30.0))
    frames = _frame_indices(session)
    out = []
    with open(levels, newline="") as f:
        for n, r in enumerate(csv.DictReader(f), start=2):
            try:
                start = int(r["start_frame"])
                end = int(r["end_frame"]) if r.get("end_frame") else None
                pose_id = int(r["pose_id"])
            except (KeyError, ValueError):
                raise CoderError(
                    f"{levels}:{n}: pose_id, start_frame and end_frame must be integers"
                ) from None
            target = (start + end) // 2 if end is not None else start + int(SHOW_AFTER_S * fps)
            shown = min(frames, key=lambda i: abs(i - target)) if frames else start
            out.append(
                PoseToCode(
                    session,
                    pose_id,
                    start,
                    end,
                    shown,
                    str(meta.get("participant_id") or ""),
                    str(meta.get("behaviour_type") or ""),
                )
            )
    return sorted(out, key=lambda p: (p.start_frame, p.pose_id))


def coder_file(session: Path, coder: str) -> Path:
    return Path(session) / "coders" / f"{check_coder_id(coder)}.csv"


def code_pose(
    pose: PoseToCode,
    coder: str,
    *,
    lower_trunk: str,
    upper_trunk: str,
    lean: str,
    arms: str,
    now: datetime | None = None,
) -> dict:
    """A coded row: the four components, level and finer by Table III, who and when."""
    for name, value, allowed in (
        ("lower_trunk", lower_trunk, ORIENTATIONS),
        ("upper_trunk", upper_trunk, ORIENTATIONS),
        ("lean", lean, LEANS),
        ("arms", arms, ORIENTATIONS),
    ):
        if value not in allowed:
            raise CoderError(f"{name} {value!r} is not one of {list(allowed)}")
    level, finer = nisa_level(lower_trunk, upper_trunk, lean, arms)
    when = (now or datetime.now(timezone.utc)).isoformat(timespec="seconds")
    return {
        "start_frame": pose.start_frame,
        "end_frame": pose.end_frame if pose.end_frame is not None else "",
        "lower_trunk": lower_trunk,
        "upper_trunk": upper_trunk,
        "lean": lean,
        "arms": arms,
        "level": level,
        "finer": finer,
        "pose_id": pose.pose_id,
        "participant_id": pose.participant_id,
        "behaviour_type": pose.behaviour_type,
        "session": pose.session.name,
        "coder": coder,
        "coded_at": when,
    }


def read_coder_rows(path: Path | str) -> list[dict]:
    """Rows of a coder file (level checked against Table III); [] when it does not exist."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise CoderError(f"{path}: cannot read ({exc})") from None
    for n, r in enumerate(rows, start=2):
        try:
            r["pose_id"], r["finer"] = int(r["pose_id"]), int(r["finer"])
            level, finer = nisa_level(r["lower_trunk"], r["upper_trunk"], r["lean"], r["arms"])
        except (KeyError, ValueError, TypeError):
            raise CoderError(f"{path}:{n}: not a coder row (columns {list(COLUMNS)})") from None
        if (level, finer) != (r["level"], r["finer"]) or r["level"] not in LEVELS:
            raise CoderError(
                f"{path}:{n}: level {r['level']} / finer {r['finer']} does not "
                f"follow from the components (Table III gives {level} / {finer})"
            )
    return rows


def write_coder_rows(path: Path, rows: Sequence[dict]) -> None:
    """Write ``rows`` (sorted by start frame) atomically: a crash never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS), lineterminator="\n", extrasaction="ignore")
        w.writeheader()
        for r in sorted(rows, key=lambda r: (int(r["start_frame"]), int(r["pose_id"]))):
            w.writerow(r)
    os.replace(tmp, path)


def write_session_labels(session: Path | str, coder: str) -> Path:
    """``SESSION/poses.csv`` (the session format's coder labels, read by `accessibot eval`) from
    the coder's answers; a pose still held at the end of the recording ends at its last frame."""
    from services.sensor.session_format import POSES_HEADER

    session = Path(session)
    rows = read_coder_rows(coder_file(session, coder))
    if not rows:
        raise CoderError(f"{session}: coder {coder!r} has coded no pose here")
    last = max(_frame_indices(session))
    path = session / "poses.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(POSES_HEADER)
        for r in sorted(rows, key=lambda r: int(r["start_frame"])):
            w.writerow([r["end_frame"] or last if k == "end_frame" else r[k] for k in POSES_HEADER])
    return path


def agreement(a_path: Path | str, b_path: Path | str) -> dict:
    """Inter-coder agreement of two coder files over the poses both coded (Table V's measures)."""
    a = {(r["session"], r["pose_id"]): r for r in read_coder_rows(a_path)}
    b = {(r["session"], r["pose_id"]): r for r in read_coder_rows(b_path)}
    keys = sorted(set(a) & set(b))
    base = {
        "coders": [str(a_path), str(b_path)],
        "n_poses": len(keys),
        "only_first": len(set(a) - set(b)),
        "only_second": len(set(b) - set(a)),
    }
    if not keys:
        return {
            **base,
            "level_agreement": None,
            "finer_agreement": None,
            "kappa_level": None,
            "kappa_finer": None,
            "reason": "the two files share no coded pose",
        }
    la, lb = [a[k]["level"] for k in keys], [b[k]["level"] for k in keys]
    fa, fb = [a[k]["finer"] for k in keys], [b[k]["finer"] for k in keys]
    kl, kf = cohen_kappa(la, lb), cohen_kappa(fa, fb)
    return {
        **base,
        "level_agreement": sum(x == y for x, y in zip(la, lb, strict=False)) / len(keys),
        "finer_agreement": sum(x == y for x, y in zip(fa, fb, strict=False)) / len(keys),
        "kappa_level": None if kl != kl else kl,
        "kappa_finer": None if kf != kf else kf,
        "reason": None,
    }
