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
import random
import zlib

from schemas.interaction import InteractionState, RobotAction
from schemas.vocab import BEHAVIOUR_TYPES, LEVELS, METHODS

from .behaviour_types import Renderer, framing_row, response_row, speech_seconds
from .engine_state import (
    ACTIVE,
    PARTICIPANT_ID,
    EngineConfig,
    Outcome,
    _check_order,
    _Session,
)
from .events import (
    Event,
    LevelEvent,
    OperatorEvent,
    RestartEvent,
    SpeechEvent,
    TimeoutEvent,
)
from .responses import Judgement, is_blank, judge_with_category
from .restaurants import Restaurant
from .scenarios import Turn, make_scenario

log = logging.getLogger(__name__)


class InteractionEngine:
    """Runs sessions of both scenarios with either behaviour type (paper V)."""

    def __init__(
        self,
        config: EngineConfig | None = None,
        *,
        words: tuple[str, ...],
        restaurants: tuple[Restaurant, ...],
    ) -> None:
        self.config = config or EngineConfig()
        self.words = words
        self.restaurants = restaurants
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

    # --- operator -------------------------------------------------------------------------

    def _operator(self, ev: OperatorEvent, out: Outcome) -> None:
        a = ev.action
        s = self.s
        if a == "session_start":
            self._session_start(ev, out)
            return
        if a == "emergency_stop":  # always silences, session or not
            self._emit(
                out,
                "silence",
                ev.t,
                in_reply_to=ev.input_id,
                statement=False,
                renderer=s.renderer if s else Renderer("non_aware"),
            )
            if self.active:
                self._record(ev)
                s.status, s.deadline = "emergency_stopped", None
            return
        if a == "marker":
            out.notes.append(f"marker: {ev.text or ''}")
            self._record(ev)
            return
        if a == "say" and not self.active:
            self._emit(
                out,
                "say.non_aware",
                ev.t,
                fields={"text": ev.text or ""},
                in_reply_to=ev.input_id,
                statement=False,
                renderer=Renderer("non_aware"),
            )
            return
        if not self.active:
            out.notes.append(f"{a} ignored: no active session")
            return
        self._record(ev)
        if a == "pause":
            if s.status == "running":
                s.status, s.deadline = "paused", None
            else:
                out.notes.append(f"pause ignored: session {s.status}")
        elif a == "resume":
            if s.status in ("paused", "emergency_stopped"):
                s.status = "running"
                self._emit(
                    out,
                    framing_row("resume", s.behaviour_type),
                    ev.t,
                    follow=s.last_statement,
                    in_reply_to=ev.input_id,
                    statement=False,
                )
            else:
                out.notes.append("resume ignored: session already running")
        elif a == "stop":
            if s.status != "emergency_stopped":
                closing = "We will stop here for today."
                self._emit(
                    out,
                    framing_row("goodbye", s.behaviour_type),
                    ev.t,
                    fields={"closing": closing, "name": s.name},
                    in_reply_to=ev.input_id,
                )
            s.status, s.deadline = "stopped", None
            out.ended = "stopped"
        elif a == "say":
            if s.status == "emergency_stopped":
                out.notes.append("say ignored: emergency stop (resume first)")
            else:
                self._emit(
                    out,
                    framing_row("say", s.behaviour_type),
                    ev.t,
                    fields={"text": ev.text or ""},
                    in_reply_to=ev.input_id,
                    statement=False,
                    arm=s.status == "running",
                )
        elif a in ("timeout_hold", "timeout_release"):
            self._hold(a == "timeout_hold", ev.t, out)
        elif a == "undo":
            s.history.pop()  # an undo is not part of the state it restores
            self._undo(ev, out)
        else:
            out.notes.append(f"unknown operator action {a!r} ignored")

    def _hold(self, hold: bool, t: float, out: Outcome) -> None:
        s = self.s
        if hold == s.held:
            out.notes.append(f"timeout already {'held' if hold else 'running'}")
            return
        s.held = hold
        if hold:
            s.deadline = None
        elif s.status == "running":  # released: the participant gets a whole timeout again
            s.deadline = t + self.config.timeout_s
        out.notes.append("no-response timeout " + ("held" if hold else "released"))

    def _session_start(self, ev: OperatorEvent, out: Outcome) -> None:
        pid = ev.participant_id or ""
        btype = ev.behaviour_type or self.config.behaviour_type
        order = tuple(ev.scenario_order or self.config.scenario_order)
        if not PARTICIPANT_ID.match(pid):
            out.notes.append(
                f"session_start refused: participant_id {pid!r} is not a pseudonym "
                "([A-Za-z0-9_-], 1-64 characters)"
            )
            return
        if btype not in BEHAVIOUR_TYPES:
            out.notes.append(f"session_start refused: behaviour_type {btype!r}")
            return
        try:
            _check_order(order)
        except ValueError as exc:
            out.notes.append(f"session_start refused: {exc}")
            return
        s = self.s
        if self.active:
            if s.participant_id == pid and s.behaviour_type == btype and s.order == order:
                out.notes.append(
                    "session_start for the active session: operator reattached, session continues"
                )
                return
            s.status, s.deadline = "stopped", None
            out.ended_before_start = "superseded"
            out.notes.append(f"session of {s.participant_id} ended: superseded by a new start")
        tag = f"{zlib.crc32(f'{pid}:{ev.input_id}:{ev.t!r}'.encode()):08x}"
        rng = random.Random(f"{self.config.seed}:{pid}:{ev.input_id}")
        level = ev.initial_level if ev.initial_level in LEVELS else None
        self.s = _Session(
            pid,
            (ev.participant_name or "").strip(),
            btype,
            order,
            tag,
            rng,
            Renderer(btype),
            level=level,
        )
        self._record(ev)
        out.started = True
        self._start_scenario(ev.t, out, ev.input_id)

    def _start_scenario(self, t: float, out: Outcome, reply: str | None) -> None:
        s = self.s
        c = self.config
        s.scenario = make_scenario(
            s.order[s.index],
            rng=s.rng,
            words=self.words,
            restaurants=self.restaurants,
            rounds=c.rounds,
            max_tries=c.max_tries,
            max_suggestions=c.max_suggestions,
        )
        sc = s.scenario
        intro = sc.intro(s.name)
        if s.behaviour_type == "aware":
            self._emit(
                out, "greeting.aware", t, fields={"name": s.name}, follow=intro, in_reply_to=reply
            )
            self._emit(
                out,
                "joke.aware",
                t,
                fields={"joke": sc.joke()},
                follow=sc.opening(),
                in_reply_to=reply,
            )
        else:
            self._emit(
                out,
                "greeting.non_aware",
                t,
                fields={"name": s.name},
                follow=f"{intro} {sc.opening()}",
                in_reply_to=reply,
            )

    def _undo(self, ev: OperatorEvent, out: Outcome) -> None:
        s = self.s
        last = s.changes[-1] if s.changes else None
        target = s.history[last] if last is not None else None
        if not isinstance(target, SpeechEvent):
            out.notes.append(
                "undo refused: the last response was not speech"
                if target
                else "undo refused: nothing to undo"
            )
            return
        if ev.target_id not in (None, target.input_id):
            out.notes.append(
                f"undo refused: {ev.target_id!r} is not the last speech input "
                f"(a later input exists or it is unknown)"
            )
            return
        kept = s.history[:last] + s.history[last + 1 :]
        fresh = InteractionEngine(self.config, words=self.words, restaurants=self.restaurants)
        for e in kept:
            fresh.handle(e)
        if fresh.s is None or fresh.s.status not in ACTIVE:
            out.notes.append("undo refused: the session could not be rebuilt")
            return
        fresh.s.status = s.status
        fresh.s.n_actions = max(fresh.s.n_actions, s.n_actions)  # action ids stay unique
        self.s = fresh.s
        out.notes.append(
            f"undo of {target.input_id!r}: back to stage "
            f"{self.s.scenario.stage!r} round {self.s.scenario.round}"
        )
        if self.s.status == "running":
            self._emit(
                out,
                framing_row("undo", self.s.behaviour_type),
                ev.t,
                follow=self.s.last_statement,
                in_reply_to=ev.input_id,
                statement=False,
            )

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
