"""The operator's commands to the interaction engine (session start, pause, stop, say, undo).

A part of :class:`~.engine.InteractionEngine` kept in its own module: the commands change the
session's status and start scenarios; the engine's inputs and output live in engine.py.
"""

from __future__ import annotations

import random
import zlib

from schemas.vocab import BEHAVIOUR_TYPES, LEVELS

from .behaviour_types import Renderer, framing_row
from .engine_state import ACTIVE, PARTICIPANT_ID, Outcome, _check_order, _Session
from .events import OperatorEvent, SpeechEvent
from .scenarios import make_scenario


class OperatorCommands:
    """The operator's side of the engine (mixed into :class:`~.engine.InteractionEngine`)."""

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
            rounds=c.rounds,
            max_tries=c.max_tries,
            max_suggestions=c.max_suggestions,
            **self.scenario_data,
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
        fresh = type(self)(self.config, **self.scenario_data)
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
