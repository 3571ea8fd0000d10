"""Per-participant JSON-lines session logs: append with fsync per record, read back for resume.

File layout: ``<log_dir>/<participant_id>.jsonl`` (participant ids are pseudonyms, checked
against ``[A-Za-z0-9][A-Za-z0-9_-]*``; the participant's name is never part of a file name), one
file per participant holding all their sessions in order; inputs outside any session go to
``<log_dir>/_service.jsonl``. Every record is one JSON object on one line with ``seq`` (per
file), ``t`` (clock time, s since the Unix epoch in the live service) and ``type``:

- ``session``: a session starts (participant_id, behaviour_type, scenario_order, tag);
- ``input``: an engine event (``event``: see :func:`~.events.event_to_record`);
- ``output``: a robot action (``action``: RobotAction fields);
- ``note``: what the engine made of an input (``text``), e.g. "duplicate input ignored";
- ``state``: the engine snapshot after an event that changed it;
- ``pose``: a static pose's level as the session used it (pose_id, method, level, finer,
  confidence (null where the method gives none: the skeleton baseline), scenario, stage); a
  refit of the pose writes the record again, and the later record replaces the earlier one
  (:func:`session_poses`);
- ``session_end``: the session ended (``reason``: finished, stopped, superseded).

Records inside a session also carry ``behaviour_type`` and ``scenario_order``. A crash can leave
a truncated last line; readers skip it and the writer starts the next record on a fresh line.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Iterator

from .engine import PARTICIPANT_ID

log = logging.getLogger(__name__)
SERVICE_LOG = "_service.jsonl"


class SessionLogError(ValueError):
    """A log path or file that cannot be used (one-line message naming it)."""


def participant_log_path(log_dir: Path | str, participant_id: str) -> Path:
    """``<log_dir>/<participant_id>.jsonl``; ValueError for an id that is not a pseudonym."""
    if not PARTICIPANT_ID.match(participant_id or ""):
        raise SessionLogError(
            f"participant_id {participant_id!r} is not a pseudonym "
            "([A-Za-z0-9_-], starting with a letter or digit)"
        )
    return Path(log_dir) / f"{participant_id}.jsonl"


class SessionLog:
    """Append-only JSON-lines writer; every :meth:`append` is flushed and fsynced."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            # what a participant said: readable by the user only
            self._f = os.fdopen(
                os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600), "ab"
            )
        except OSError as exc:
            raise SessionLogError(
                f"session log {self.path}: cannot open ({exc.strerror})"
            ) from None
        records, _ = read_records(self.path)
        self.seq = max((r.get("seq", -1) for r in records), default=-1) + 1
        if self._f.tell() > 0 and not _ends_with_newline(self.path):
            # a crash cut the last record: start ours on a fresh line, the reader skips it
            self._write(b"\n")
            log.warning("session log %s: truncated last line left in place", self.path)

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, record: dict) -> dict:
        """Write ``record`` (seq added) as one line, flush and fsync; returns it."""
        rec = {"seq": self.seq, **record}
        self._write(
            (json.dumps(rec, ensure_ascii=False, separators=(",", ":")) + "\n").encode("utf-8")
        )
        self.seq += 1
        return rec

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> "SessionLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def iter_records(path: Path | str) -> Iterator[dict | None]:
    """Each line of ``path`` parsed, None for a line that is not a JSON object."""
    with open(path, "rb") as f:
        for raw in f:
            line = raw.strip()
            if not line:
                continue
            try:
                rec = json.loads(line.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError):
                yield None
                continue
            yield rec if isinstance(rec, dict) else None


def read_records(path: Path | str) -> tuple[list[dict], int]:
    """Valid records of ``path`` and the number of unreadable lines skipped ([] if absent)."""
    path = Path(path)
    if not path.exists():
        return [], 0
    good, bad = [], 0
    for rec in iter_records(path):
        if rec is None:
            bad += 1
        else:
            good.append(rec)
    if bad:
        log.warning("session log %s: skipped %d unreadable line(s)", path, bad)
    return good, bad


def last_session(records: list[dict]) -> list[dict]:
    """Records of the last session in ``records`` (from its ``session`` record on)."""
    starts = [i for i, r in enumerate(records) if r.get("type") == "session"]
    return records[starts[-1] :] if starts else []


def unfinished_session(path: Path | str) -> list[dict]:
    """The last session of ``path`` if it has no ``session_end`` record, else []."""
    records, _ = read_records(path)
    sess = last_session(records)
    if not sess or any(r.get("type") == "session_end" for r in sess):
        return []
    return sess


def pose_record(ev, engine, extra: dict) -> dict:
    """The ``pose`` record of level event ``ev`` in the engine's current scenario and stage."""
    s = engine.s
    sc = s.scenario if s is not None else None
    return {
        "type": "pose",
        "t": ev.t,
        **extra,
        "pose_id": ev.pose_id,
        "method": ev.method,
        "level": ev.level,
        "finer": ev.finer,
        "confidence": ev.confidence,
        "scenario": sc.name if sc else None,
        "stage": sc.stage if sc else "",
    }


def session_poses(records: list[dict]) -> list[dict]:
    """The ``pose`` records of ``records``, one per (method, pose_id): a refit replaces the
    earlier record in place (first-seen order is kept)."""
    poses: dict[tuple, dict] = {}
    for r in records:
        if r.get("type") == "pose":
            poses[(r.get("method"), r.get("pose_id"))] = r
    return list(poses.values())


def latest_log(log_dir: Path | str) -> Path | None:
    """The most recently written participant log of ``log_dir`` (None when there is none).

    Only that file can hold the session to resume: one robot runs one session at a time, and
    every later session writes a newer file.
    """
    d = Path(log_dir)
    if not d.is_dir():
        return None
    files = [p for p in d.glob("*.jsonl") if p.name != SERVICE_LOG]
    return max(files, key=lambda p: (p.stat().st_mtime_ns, p.name), default=None)
