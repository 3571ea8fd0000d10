"""A study folder read into plain data: sessions from the behaviour logs, answers, coder files.

Layout of a study folder (``accessibot study-demo`` writes it; a live study collects it)::

    STUDY/logs/<participant_id>.jsonl   the behaviour service's session logs (both sessions)
    STUDY/questionnaire*.csv            SBQ answers (services.study.questionnaires)
    STUDY/self_report*.csv              self-reported openness per stage
    STUDY/coders/*.csv                  a coder's poses.csv per coder (optional)

A session's poses are its ``pose`` records with a refit replacing the earlier record of the same
pose (services.behaviour.session_log.session_poses).
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass, field
from pathlib import Path

from schemas.vocab import LEVELS
from services.behaviour.session_log import SERVICE_LOG, read_records, session_poses

log = logging.getLogger(__name__)


class StudyError(ValueError):
    """A study folder that cannot be analysed (one line naming what is wrong)."""


@dataclass
class Session:
    """One logged session of one participant."""

    participant_id: str
    behaviour_type: str
    scenario_order: list[str]
    tag: str
    end: str | None
    poses: list[dict] = field(default_factory=list)
    stages: list[tuple[str, str]] = field(default_factory=list)  # (scenario, stage) visited


def split_sessions(records: list[dict]) -> list[list[dict]]:
    """``records`` of one participant log cut at each ``session`` record."""
    out: list[list[dict]] = []
    for r in records:
        if r.get("type") == "session":
            out.append([r])
        elif out:
            out[-1].append(r)
    return out


def read_sessions(log_dir: Path | str, *, method: str = "multimodal") -> list[Session]:
    """Every session of every participant log in ``log_dir`` (``method``'s poses only)."""
    d = Path(log_dir)
    if not d.is_dir():
        raise StudyError(f"{d}: no such folder (expected the behaviour service's session logs)")
    sessions = []
    for path in sorted(d.glob("*.jsonl")):
        if path.name == SERVICE_LOG:
            continue
        records, _ = read_records(path)
        for recs in split_sessions(records):
            head = recs[0]
            end = next((r.get("reason") for r in recs if r.get("type") == "session_end"), None)
            poses = [
                p
                for p in (session_poses(recs) or poses_from_inputs(recs))
                if p.get("method") == method and p.get("level") in LEVELS
            ]
            stages: list[tuple[str, str]] = []
            for r in recs:
                st = r.get("state") if r.get("type") == "state" else None
                if st and st.get("scenario") and st.get("stage"):
                    key = (st["scenario"], st["stage"])
                    if key not in stages:
                        stages.append(key)
            sessions.append(
                Session(
                    str(head.get("participant_id")),
                    str(head.get("behaviour_type")),
                    list(head.get("scenario_order") or []),
                    str(head.get("tag", "")),
                    end,
                    poses,
                    stages,
                )
            )
    return sessions


def poses_from_inputs(records: list[dict]) -> list[dict]:
    """Pose records rebuilt from the level inputs of a log written before ``pose`` records
    existed (input id ``pose-<id>``; finer unknown, None): the last level of a pose counts."""
    poses: dict[tuple, dict] = {}
    where = (None, "")
    for r in records:
        st = r.get("state") if r.get("type") == "state" else None
        if st:
            where = (st.get("scenario"), st.get("stage", ""))
        ev = r.get("event") if r.get("type") == "input" else None
        if (
            not ev
            or ev.get("kind") != "level"
            or not str(ev.get("input_id", "")).startswith("pose-")
        ):
            continue
        try:
            pose_id = int(ev.get("pose_id", str(ev["input_id"])[5:]))
        except ValueError:
            continue
        poses[(ev.get("method"), pose_id)] = {
            "type": "pose",
            "pose_id": pose_id,
            "method": ev.get("method"),
            "level": ev.get("level"),
            "finer": ev.get("finer"),
            "confidence": None,
            "scenario": where[0],
            "stage": where[1],
        }
    return list(poses.values())


CODER_COLUMNS = (
    "participant_id",
    "behaviour_type",
    "pose_id",
    "lower_trunk",
    "upper_trunk",
    "lean",
    "arms",
    "level",
    "finer",
    "coder",
    "coded_at",
)


def read_coder_file(path: Path | str) -> list[dict]:
    """A coder's rows: needs participant_id, behaviour_type, pose_id, level, finer, coder."""
    path = Path(path)
    need = ("participant_id", "behaviour_type", "pose_id", "level", "finer")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            missing = [c for c in need if c not in (reader.fieldnames or [])]
            if missing:
                raise StudyError(f"{path}: missing column(s) {missing}")
            rows = []
            for n, row in enumerate(reader, start=2):
                try:
                    pose_id, finer = int(row["pose_id"]), int(row["finer"])
                except (TypeError, ValueError):
                    raise StudyError(f"{path}:{n}: pose_id and finer must be integers") from None
                if row["level"] not in LEVELS or not 1 <= finer <= 12:
                    raise StudyError(
                        f"{path}:{n}: level {row['level']!r} / finer {finer} is not a NISA level"
                    )
                rows.append(
                    {
                        **row,
                        "pose_id": pose_id,
                        "finer": finer,
                        "coder": row.get("coder") or path.stem,
                    }
                )
            return rows
    except OSError as exc:
        raise StudyError(f"{path}: cannot read ({exc.strerror})") from None
