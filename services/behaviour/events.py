"""Inputs of the interaction engine as plain records, and the injected clock.

Every input that can change the interaction (speech, an accessibility level, an operator action,
a fired no-response timeout, a restart of the service) is one of these events. The engine is a
deterministic function of its event sequence, which is what makes replay-based resume and undo
possible: the session log stores events with :func:`event_to_record`, resume reads them back with
:func:`event_from_record` and feeds them through a fresh engine.

Times ``t`` are seconds on the injected clock (wall clock, s since the Unix epoch, in the live
service; anything monotonic in tests).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Protocol, Union


class Clock(Protocol):
    """Source of the current time in seconds."""

    def now(self) -> float: ...


class SystemClock:
    """Wall clock, s since the Unix epoch."""

    def now(self) -> float:
        return time.time()


class FakeClock:
    """Manually advanced clock for tests and offline replays."""

    def __init__(self, start: float = 1_700_000_000.0) -> None:
        self.t = float(start)

    def now(self) -> float:
        return self.t

    def advance(self, seconds: float) -> float:
        self.t += float(seconds)
        return self.t


@dataclass(frozen=True)
class SpeechEvent:
    """The participant's words as typed by the operator; ``category`` overrides the judgement."""

    t: float
    input_id: str
    transcript: str = ""
    category: str | None = None
    kind: str = field(default="speech", init=False)


@dataclass(frozen=True)
class LevelEvent:
    """An accessibility level (Table III) produced by ``method``; ``pose_id`` names its static
    pose (a refit repeats it), ``finer`` is 1..12, ``confidence`` 0..1 when perception gives one."""

    t: float
    level: str
    method: str
    input_id: str | None = None
    pose_id: int | None = None
    finer: int | None = None
    confidence: float | None = None
    kind: str = field(default="level", init=False)


@dataclass(frozen=True)
class OperatorEvent:
    """An operator action (schemas.vocab.OPERATOR_ACTIONS) with its optional arguments."""

    t: float
    input_id: str
    action: str
    text: str | None = None
    participant_id: str | None = None
    participant_name: str | None = None
    behaviour_type: str | None = None
    scenario_order: tuple[str, ...] | None = None
    target_id: str | None = None
    #: Level seen shortly before the start, carried into the session (not an operator field:
    #: the controller fills it so that replay sees the same starting level).
    initial_level: str | None = None
    kind: str = field(default="operator", init=False)


@dataclass(frozen=True)
class TimeoutEvent:
    """The no-response timeout fired at ``t`` (created by ``tick``)."""

    t: float
    input_id: str | None = None
    kind: str = field(default="timeout", init=False)


@dataclass(frozen=True)
class RestartEvent:
    """The behaviour service restarted and resumed the session from its log at ``t``."""

    t: float
    input_id: str | None = None
    kind: str = field(default="restart", init=False)


Event = Union[SpeechEvent, LevelEvent, OperatorEvent, TimeoutEvent, RestartEvent]
_BY_KIND = {
    "speech": SpeechEvent,
    "level": LevelEvent,
    "operator": OperatorEvent,
    "timeout": TimeoutEvent,
    "restart": RestartEvent,
}


def event_to_record(event: Event) -> dict:
    """JSON-ready dict of ``event`` (``kind`` included)."""
    rec = asdict(event)
    if rec.get("scenario_order") is not None:
        rec["scenario_order"] = list(rec["scenario_order"])
    return {k: v for k, v in rec.items() if v is not None}


def event_from_record(rec: dict) -> Event:
    """Inverse of :func:`event_to_record`; ValueError names a bad record."""
    kind = rec.get("kind")
    cls = _BY_KIND.get(kind)
    if cls is None:
        raise ValueError(f"event record has unknown kind {kind!r}")
    args = {k: v for k, v in rec.items() if k != "kind" and k in cls.__dataclass_fields__}
    if args.get("scenario_order") is not None:
        args["scenario_order"] = tuple(args["scenario_order"])
    try:
        return cls(**args)
    except TypeError as exc:
        raise ValueError(f"bad {kind} event record: {exc}") from None
