"""The interaction engine: sessions, scenario order, behaviour type, operator actions, timeout.

A pure, deterministic state machine over :mod:`.events`: ``handle(event) -> Outcome`` with the
robot's actions and notes for the log. No clock is read and no file is touched; the no-response
timeout is a :class:`~.events.TimeoutEvent` that the caller creates when ``due(now)`` is true.
Because the engine is a function of its event sequence, replaying a session's logged events
through a fresh engine rebuilds it exactly (resume after a crash), and undo is "replay without
that input".

Session status: idle -> running <-> paused; any active status -> emergency_stopped (silent until
resume or a new session_start); running/paused -> stopped (operator stop) or finished (all
scenarios done).
"""

from __future__ import annotations

import logging
from typing import Any

from schemas.interaction import InteractionState, RobotAction
from schemas.vocab import LEVELS, METHODS

from .behaviour_types import Renderer, framing_row, response_row, speech_seconds
from .engine_operator import OperatorCommands
from .engine_state import ACTIVE, PARTICIPANT_ID, EngineConfig, Outcome, _Session
from .events import (
    Event,
    LevelEvent,
    OperatorEvent,
    RestartEvent,
    SpeechEvent,
    TimeoutEvent,
)
from .responses import Judgement, is_blank, judge_with_category
from .scenarios import Turn

__all__ = ["EngineConfig", "InteractionEngine", "Outcome", "PARTICIPANT_ID"]

log = logging.getLogger(__name__)


class InteractionEngine(OperatorCommands):
    """Runs sessions of the registered scenarios with either behaviour type (paper V).

    ``scenario_data``: data the scenarios are built from, by name (``words``, ``restaurants``);
    a scenario whose entry is absent uses its shipped data.
    """

    def __init__(self, config: EngineConfig | None = None, **scenario_data: Any) -> None:
        self.config = config or EngineConfig()
        self.scenario_data = scenario_data
        self.s: _Session | None = None
        self.seen: set[str] = set()
        self.latest_level: str | None = None
        self.latest_level_t: float | None = None
        self.last_input_id: str | None = None

    # --- queries --------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        return self.s is not None and self.s.status in ACTIVE

    @property
    def deadline(self) -> float | None:
        """When the no-response timeout fires (s), None while nothing is awaited."""
        s = self.s
        return s.deadline if s is not None and s.status == "running" else None

    def due(self, now: float) -> bool:
        """True when a :class:`TimeoutEvent` should be handled at ``now``."""
        d = self.deadline
        return d is not None and now >= d

    def snapshot(self) -> dict:
        """Plain-data state, logged after every event (and compared on resume)."""
        s = self.s
        if s is None:
            return {"status": "idle"}
        sc = s.scenario
        return {
            "status": s.status,
            "participant_id": s.participant_id,
            "behaviour_type": s.behaviour_type,
            "scenario_order": list(s.order),
            "scenario": sc.name if sc else None,
            "stage": sc.stage if sc else "",
            "round": sc.round if sc else 0,
            "tries": sc.tries if sc else 0,
            "level": s.level,
            "actions": s.n_actions,
            **({"timeout_held": True} if s.held else {}),
        }

    def state(self, time_s: float) -> InteractionState:
        """The latched :class:`InteractionState` message."""
        s = self.s
        if s is None:
            return InteractionState(
                status="idle",
                time_s=time_s,
                last_level=self.latest_level,
                last_input_id=self.last_input_id,
            )
        sc = s.scenario
        return InteractionState(
            status=s.status,
            scenario=sc.name if sc else None,
            stage=sc.stage if sc else "",
            behaviour_type=s.behaviour_type,
            participant_id=s.participant_id,
            scenario_order=list(s.order),
            last_level=s.level,
            last_input_id=self.last_input_id,
            timeout_deadline_s=self.deadline,
            timeout_held=s.held,
            time_s=time_s,
        )

    # --- the one entry point --------------------------------------------------------------

    def handle(self, ev: Event) -> Outcome:
        """Apply ``ev``; never raises for bad input (it becomes a note)."""
        out = Outcome()
        try:
            self._handle(ev, out)
        except Exception as exc:  # a bug must not stop the interaction: log it and go on
            log.exception("error handling %s", ev)
            out.notes.append(f"internal error handling {ev.kind}: {exc!r}")
        return out

    def _handle(self, ev: Event, out: Outcome) -> Outcome:
        iid = getattr(ev, "input_id", None)
        if iid is not None and isinstance(ev, (SpeechEvent, OperatorEvent)):
            self.last_input_id = iid  # acknowledged through the state, even when ignored
            if iid in self.seen:
                out.notes.append(f"duplicate input {iid!r} ignored")
                return out
            self.seen.add(iid)
        if isinstance(ev, LevelEvent):
            self._level(ev, out)
        elif isinstance(ev, OperatorEvent):
            self._operator(ev, out)
        elif self.s is None or self.s.status not in ACTIVE:
            out.notes.append(f"{ev.kind} ignored: no active session")
            return out
        elif isinstance(ev, RestartEvent):
            self._restart(ev, out)
        elif self.s.status != "running":
            out.notes.append(f"{ev.kind} ignored: session {self.s.status}")
            if isinstance(ev, SpeechEvent):
                self._record(ev)
            return out
        elif isinstance(ev, SpeechEvent):
            self._speech(ev, out)
        elif isinstance(ev, TimeoutEvent):
            self._respond(ev, Judgement("no_response", None, "timeout"), out)
        return out

    # --- inputs ---------------------------------------------------------------------------

    def _record(self, ev: Event, *, change: bool = False) -> None:
        s = self.s
        if s is None:
            return
        s.history.append(ev)
        if change:
            s.changes.append(len(s.history) - 1)

    def _level(self, ev: LevelEvent, out: Outcome) -> None:
        if ev.method not in METHODS:
            out.notes.append(f"level from unknown method {ev.method!r} ignored")
            return
        if ev.level not in LEVELS:
            out.notes.append(f"unknown level {ev.level!r} ignored")
            return
        if ev.method not in self.config.level_methods:
            out.notes.append(
                f"level from method {ev.method!r} not used "
                f"(using {list(self.config.level_methods)})"
            )
            return
        self.latest_level, self.latest_level_t = ev.level, ev.t
        if self.active:
            self.s.level = ev.level
            self._record(ev)

    def _speech(self, ev: SpeechEvent, out: Outcome) -> None:
        s = self.s
        if ev.category is None and is_blank(ev.transcript):
            out.notes.append(f"blank transcript {ev.transcript!r} ignored")
            self._record(ev)
            return
        if ev.category is not None and ev.category not in (
            "positive",
            "negative",
            "no_response",
            "repeat",
        ):
            out.notes.append(f"unknown category {ev.category!r}: judged automatically")
            ev = SpeechEvent(ev.t, ev.input_id, ev.transcript, None)
        j = judge_with_category(ev.transcript, ev.category, s.scenario.judge)
        out.notes.append(f"judged {j.response} ({j.source}: {j.reason})")
        if j.response == "repeat":
            self._record(ev)
            self._emit(
                out,
                framing_row("repeat", s.behaviour_type),
                ev.t,
                follow=s.last_statement,
                in_reply_to=ev.input_id,
                statement=False,
            )
            return
        self._respond(ev, j, out)

    def _respond(self, ev: Event, j: Judgement, out: Outcome) -> None:
        s = self.s
        self._record(ev, change=True)
        turn: Turn = s.scenario.respond(j)
        reply = getattr(ev, "input_id", None)
        row = response_row(s.behaviour_type, turn.response, s.level)
        fields = {"ack": turn.ack, "help": turn.help, "subject": turn.subject}
        self._emit(out, row, ev.t, fields=fields, follow=turn.follow, in_reply_to=reply)
        if turn.finished:
            self._emit(
                out,
                framing_row("goodbye", s.behaviour_type),
                ev.t,
                fields={"closing": turn.closing, "name": s.name},
                in_reply_to=reply,
            )
            s.index += 1
            if s.index < len(s.order):
                self._start_scenario(ev.t, out, reply)
            else:
                s.status = "finished"
                s.deadline = None
                out.ended = "finished"

    def _restart(self, ev: RestartEvent, out: Outcome) -> None:
        s = self.s
        self._record(ev)
        if s.status == "running":
            self._emit(
                out,
                framing_row("resume", s.behaviour_type),
                ev.t,
                follow=s.last_statement,
                statement=False,
            )
        out.notes.append(f"session resumed after a restart (status {s.status})")

    # --- output ---------------------------------------------------------------------------

    def _emit(
        self,
        out: Outcome,
        row: str,
        t: float,
        *,
        fields: dict | None = None,
        follow: str = "",
        in_reply_to: str | None = None,
        statement: bool = True,
        arm: bool = True,
        renderer: Renderer | None = None,
    ) -> RobotAction:
        s = self.s
        r = renderer or s.renderer
        if s is not None:
            s.n_actions += 1
            n, tag = s.n_actions, s.tag
            sc = s.scenario
        else:
            n, tag, sc = in_reply_to or len(out.actions) + 1, "nosession", None
        action = r.render(
            row,
            action_id=f"{tag}-{n}",
            time_s=t,
            level=s.level if s else None,
            scenario=sc.name if sc else None,
            stage=sc.stage if sc else "",
            fields=fields,
            follow=follow,
            in_reply_to=in_reply_to,
        )
        out.actions.append(action)
        if s is not None:
            if statement and action.utterance:
                s.last_statement = action.utterance
            if arm and s.status == "running" and not action.silence and not s.held:
                start = (
                    max(t, s.deadline - self.config.timeout_s)
                    if (s.deadline is not None and out.actions[:-1])
                    else t
                )
                s.deadline = start + speech_seconds(action) + self.config.timeout_s
        return action
