"""The behaviour core the service wires: engine + session log + clock, no bus.

Messages in (SpeechInput, OperatorAction, AccessibilityLevel) become events stamped with the
injected clock; each event is handled by the engine and then logged (input, notes, outputs,
state) before its actions are returned for publishing, so whatever was published is on disk.
``tick(now)`` fires the no-response timeout. ``resume_latest()`` rebuilds an unfinished session
from its log by replaying the logged inputs through a fresh engine (time comes from the log, so
the replay is exact) and then handles a RestartEvent, which repeats the robot's last statement.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from schemas.interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from schemas.nisa import AccessibilityLevel

from .engine import EngineConfig, InteractionEngine, Outcome
from .events import (
    Clock,
    Event,
    LevelEvent,
    OperatorEvent,
    RestartEvent,
    SpeechEvent,
    SystemClock,
    TimeoutEvent,
    event_from_record,
    event_to_record,
)
from .restaurants import RESTAURANTS_FILE, load_restaurants
from .session_log import (
    SERVICE_LOG,
    SessionLog,
    latest_log,
    participant_log_path,
    pose_record,
    unfinished_session,
)
from .words import WORDS_FILE, load_words

log = logging.getLogger(__name__)


class BehaviourController:
    """Thread-safe front of the interaction engine that logs everything it does.

    Parameters
    ----------
    log_dir : Path
        Directory of the per-participant JSON-lines logs (created if missing).
    clock : Clock
        Time source (s); the only place time comes from.
    config : EngineConfig
        Interaction tuning (timeout, rounds, tries, behaviour type default, level methods).
    restaurants_file, words_file : Path
        Data files (MultiWOZ restaurant schema; one word per line).
    level_carry_s : float
        A level younger than this at session_start is carried into the session.
    """

    def __init__(
        self,
        log_dir: Path | str,
        *,
        clock: Clock | None = None,
        config: EngineConfig | None = None,
        restaurants_file: Path | str = RESTAURANTS_FILE,
        words_file: Path | str = WORDS_FILE,
        level_carry_s: float = 60.0,
    ) -> None:
        self.log_dir = Path(log_dir)
        self.clock = clock or SystemClock()
        self.config = config or EngineConfig()
        self.words = load_words(words_file)
        self.restaurants = load_restaurants(restaurants_file)
        self.level_carry_s = level_carry_s
        self.engine = self._new_engine()
        self._lock = threading.RLock()
        self._service_log = SessionLog(self.log_dir / SERVICE_LOG)
        self._log: SessionLog | None = None
        self._last_snapshot: dict | None = None

    def _new_engine(self) -> InteractionEngine:
        return InteractionEngine(self.config, words=self.words, restaurants=self.restaurants)

    # --- messages in ----------------------------------------------------------------------

    def on_speech(self, msg: SpeechInput) -> list[RobotAction]:
        return self.handle(
            SpeechEvent(self.clock.now(), msg.input_id, msg.transcript, msg.category)
        )

    def on_level(self, msg: AccessibilityLevel) -> list[RobotAction]:
        return self.handle(
            LevelEvent(
                self.clock.now(),
                msg.level,
                msg.method,
                f"pose-{msg.pose_id}",
                pose_id=msg.pose_id,
                finer=msg.finer,
                confidence=msg.confidence,
            )
        )

    def on_operator(self, msg: OperatorAction) -> list[RobotAction]:
        now = self.clock.now()
        initial = None
        if msg.action == "session_start":
            e = self.engine
            if e.latest_level_t is not None and now - e.latest_level_t <= self.level_carry_s:
                initial = e.latest_level
        return self.handle(
            OperatorEvent(
                now,
                msg.action_id,
                msg.action,
                text=msg.text,
                participant_id=msg.participant_id,
                participant_name=msg.participant_name,
                behaviour_type=msg.behaviour_type,
                scenario_order=tuple(msg.scenario_order) if msg.scenario_order else None,
                target_id=msg.target_id,
                initial_level=initial,
            )
        )

    def tick(self, now: float | None = None) -> list[RobotAction]:
        """Fire the no-response timeout if it is due at ``now`` (default: the clock)."""
        now = self.clock.now() if now is None else now
        with self._lock:
            if not self.engine.due(now):
                return []
            return self.handle(TimeoutEvent(now))

    def state(self) -> InteractionState:
        with self._lock:
            return self.engine.state(self.clock.now())

    # --- the core -------------------------------------------------------------------------

    def handle(self, ev: Event) -> list[RobotAction]:
        """Handle ``ev`` with the engine, log it all, return the actions to publish."""
        with self._lock:
            out = self.engine.handle(ev)
            self._write(ev, out)
            return out.actions

    def _session_fields(self) -> dict:
        s = self.engine.s
        return {"behaviour_type": s.behaviour_type, "scenario_order": list(s.order)} if s else {}

    def _write(self, ev: Event, out: Outcome) -> None:
        t = ev.t
        if out.ended_before_start and self._log is not None:
            self._log.append({"type": "session_end", "t": t, "reason": out.ended_before_start})
            self._log.close()
            self._log = None
        if out.started:
            s = self.engine.s
            self._log = SessionLog(participant_log_path(self.log_dir, s.participant_id))
            self._log.append(
                {
                    "type": "session",
                    "t": t,
                    "participant_id": s.participant_id,
                    "tag": s.tag,
                    **self._session_fields(),
                }
            )
            self._last_snapshot = None
        target = self._log or self._service_log
        extra = self._session_fields() if self._log else {}
        target.append({"type": "input", "t": t, **extra, "event": event_to_record(ev)})
        if (
            self._log is not None
            and isinstance(ev, LevelEvent)
            and ev.pose_id is not None
            and ev.method in self.config.level_methods
        ):
            self._log.append(pose_record(ev, self.engine, extra))
        for note in out.notes:
            target.append({"type": "note", "t": t, **extra, "text": note})
        for a in out.actions:
            target.append({"type": "output", "t": t, **extra, "action": a.model_dump(mode="json")})
        snap = self.engine.snapshot()
        if self._log is not None and snap != self._last_snapshot:
            target.append({"type": "state", "t": t, **extra, "state": snap})
            self._last_snapshot = snap
        if out.ended and self._log is not None:
            self._log.append({"type": "session_end", "t": t, **extra, "reason": out.ended})
            self._log.close()
            self._log = None

    # --- resume ---------------------------------------------------------------------------

    def resume_latest(self) -> list[RobotAction]:
        """Resume the unfinished session of the newest participant log, if any.

        Returns the actions of the RestartEvent (the robot repeats its last statement when the
        session was running; nothing when it was paused or emergency-stopped).
        """
        path = latest_log(self.log_dir)
        return self.resume_from(path) if path is not None else []

    def resume_from(self, path: Path | str) -> list[RobotAction]:
        """Rebuild the unfinished last session of ``path`` (no-op when it has ended)."""
        with self._lock:
            records = unfinished_session(path)
            if not records:
                return []
            engine = self._new_engine()
            n = 0
            for rec in records:
                if rec.get("type") != "input":
                    continue
                try:
                    ev = event_from_record(rec.get("event") or {})
                except ValueError as exc:
                    log.warning("resume %s: record %s skipped: %s", path, rec.get("seq"), exc)
                    continue
                engine.handle(ev)
                n += 1
            if not engine.active:
                log.warning("resume %s: replay of %d inputs left no active session", path, n)
                return []
            self.engine = engine
            if self._log is not None:
                self._log.close()
            self._log = SessionLog(path)
            states = [r["state"] for r in records if r.get("type") == "state"]
            snap = engine.snapshot()
            self._last_snapshot = states[-1] if states else None
            if states and states[-1] != snap:
                log.warning(
                    "resume %s: rebuilt state %s differs from logged %s", path, snap, states[-1]
                )
            log.info(
                "resumed session of %s from %s (%d inputs): %s",
                snap.get("participant_id"),
                path,
                n,
                snap,
            )
            return self.handle(RestartEvent(self.clock.now()))

    def close(self) -> None:
        with self._lock:
            if self._log is not None:
                self._log.close()
            self._service_log.close()
