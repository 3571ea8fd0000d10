"""What the operator is shown: the robot's actions, state and level, liveliness, the checklist.

The incoming half of :class:`~.hub.OperatorHub` (its state lives there): each handler updates
the shown state under the hub's lock and emits one JSON-ready event to the listeners; the
snapshot is everything a freshly connected console needs, including the scenario registry's
names and titles, so no page lists scenarios itself.
"""

from __future__ import annotations

import os
import shutil
import threading
import time

from schemas.health import Health
from schemas.interaction import InteractionState, RobotAction
from schemas.nisa import AccessibilityLevel
from services.behaviour.scenarios import registry

from . import checklist


class HubView:
    """The robot's side as the consoles show it (mixed into :class:`~.hub.OperatorHub`)."""

    def on_action(self, action: RobotAction) -> None:
        with self._actions_cond:
            line = self.transcript.add_action(action, self._clock())
            self.actions.append(action)
            self.action_count += 1
            self._actions_cond.notify_all()
            voice = (
                self._voice_test_id is not None
                and action.in_reply_to == self._voice_test_id
                and bool(action.utterance)
            )
            if voice:
                self.voice_test = True
        self._ack(action.in_reply_to)
        self._emit({"type": "action", "action": action.model_dump(mode="json")})
        if line is not None:
            self._emit({"type": "transcript", "line": line})
        if voice:
            self._emit_checklist()

    def on_state(self, state: InteractionState) -> None:
        with self._lock:
            self.state, self._state_rx = state, self._clock()
            left = self.timeout_left_s()
        self._ack(state.last_input_id)
        self._emit(
            {"type": "state", "state": state.model_dump(mode="json"), "timeout_left_s": left}
        )

    def timeout_left_s(self) -> float | None:
        """Seconds until behaviour's no-response timeout fires, None while none is armed.

        From the state's own clock (deadline minus its ``time_s``), less the time since it came,
        so a robot whose clock is off by minutes still gives the right countdown.
        """
        with self._lock:
            st = self.state
            if st is None or st.timeout_deadline_s is None or st.status != "running":
                return None
            left = st.timeout_deadline_s - st.time_s - (self._clock() - self._state_rx)
            return max(0.0, left)

    def on_level(self, level: AccessibilityLevel) -> None:
        point = {
            "time_s": self._clock(),
            "level": level.level,
            "finer": level.finer,
            "pose_id": level.pose_id,
        }
        with self._lock:
            self.level = level
            self.timeline.append(point)
        self._emit({"type": "level", "level": level.model_dump(mode="json"), "point": point})

    def on_alive(self, service: str, instance: str, alive: bool) -> None:
        with self._lock:
            inst = self.alive.setdefault(service, set())
            changed = (instance not in inst) if alive else (instance in inst)
            (inst.add if alive else inst.discard)(instance)
            alive_now = self.alive_counts()
        if changed:
            self._emit({"type": "alive", "alive": alive_now})
            self._emit_checklist()

    def on_health(self, health: Health) -> None:
        with self._lock:
            self.health[health.service] = health
        self._emit_checklist()

    def on_frame_state(self, state: str) -> None:
        with self._lock:
            changed, self.frame_state = state != self.frame_state, state
        if changed:
            self._emit_checklist()

    # --- waiting (the scripted participant) ------------------------------------------------
    def wait_for_action(
        self, after_count: int, timeout_s: float, stop: threading.Event | None = None
    ) -> RobotAction | None:
        """The first robot action numbered > ``after_count`` (``action_count``), or None."""
        deadline = time.monotonic() + timeout_s
        with self._actions_cond:
            while self.action_count <= after_count:
                left = deadline - time.monotonic()
                if left <= 0 or (stop is not None and stop.is_set()):
                    return None
                self._actions_cond.wait(min(left, 0.1))
            return self.actions[-1]

    # --- snapshots -------------------------------------------------------------------------
    def alive_counts(self) -> dict[str, int]:
        with self._lock:
            return {s: len(i) for s, i in self.alive.items()}

    def checks(self) -> list[checklist.Check]:
        try:
            free = float(shutil.disk_usage(self._disk_path).free)
        except OSError:
            free = None
        with self._lock:
            return checklist.evaluate(
                alive=self.alive_counts(),
                health=dict(self.health),
                frame_state=self.frame_state,
                voice_test=self.voice_test,
                local_free_bytes=free,
                disk_path=os.fspath(self._disk_path),
                min_free_bytes=self._min_free,
            )

    def _emit_checklist(self) -> None:
        self._emit({"type": "checklist", "checks": [c.to_json() for c in self.checks()]})

    def snapshot(self) -> dict:
        """Everything a freshly connected console needs, JSON-ready."""
        with self._lock:
            return {
                "type": "snapshot",
                "id_prefix": self.id_prefix,
                "operator_id": self.operator_id,
                "alive": self.alive_counts(),
                "level": self.level.model_dump(mode="json") if self.level else None,
                "timeline": list(self.timeline),
                "actions": [a.model_dump(mode="json") for a in list(self.actions)[-10:]],
                "state": self.state.model_dump(mode="json") if self.state else None,
                "timeout_left_s": self.timeout_left_s(),
                "link": self.link_json(),
                "transcript": self.transcript.lines(200),
                "inputs": [r.to_json() for r in self.tracker.records()[-100:]],
                "markers": list(self.markers),
                "checks": [c.to_json() for c in self.checks()],
                "ack_timeout_s": self.tracker.timeout_s,
                "scenarios": [spec.console_json() for spec in registry.specs()],
                "now_s": self._clock(),
            }
