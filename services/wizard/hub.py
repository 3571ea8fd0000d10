"""The operator's view of the interaction and the one door through which inputs leave.

:class:`OperatorHub` keeps what the consoles show (level timeline, robot actions, interaction
state, liveliness, health) and turns operator inputs into bus messages through injected
publish functions, tracking each until the behaviour service acknowledges it. The web console,
the terminal console and the scripted participant all drive the same hub. No zenoh import:
service.py wires it to the bus; tests can drive it directly.

Listeners get JSON-ready event dicts (``{"type": "level", ...}``) on the calling thread.

The link to the robot (``on_link``, from the service's probe) decides what an input does while
it is down: it is *held*, visibly, and when the link returns (and behaviour is alive again, or
a few seconds passed) every held input goes out in the order typed, with its id, unless it is
older than ``held_max_age_s``: then it is refused visibly, with a Resend. Inputs published
shortly before the outage was noticed are resent too (same id; behaviour ignores duplicates).
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from typing import Callable

from schemas.health import Health
from schemas.interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from schemas.nisa import AccessibilityLevel

from .hub_view import HubView
from .inputs import InputError, check_input_id, operator_action, speech_input
from .tracker import RESENDABLE, InputRecord, InputTracker
from .transcript import Transcript

log = logging.getLogger(__name__)
Listener = Callable[[dict], None]
#: Operator actions that go out even when behaviour is not alive (safety first).
ALWAYS_SEND = ("emergency_stop",)
VOICE_TEST_TEXT = "Hello, this is a voice test."


class OperatorHub(HubView):
    """State shown to the operator plus the outgoing input path (thread-safe).

    What comes from the robot and what a console is shown live in :class:`~.hub_view.HubView`;
    this class holds the state, the listeners and the way inputs leave."""

    def __init__(
        self,
        *,
        publish_speech: Callable[[SpeechInput], None],
        publish_operator: Callable[[OperatorAction], None],
        operator_id: str = "operator",
        ack_timeout_s: float = 5.0,
        clock: Callable[[], float] = time.time,
        id_prefix: str | None = None,
        disk_path: str = ".",
        min_disk_free_bytes: float = 1e9,
        timeline_len: int = 2000,
        actions_len: int = 50,
        transcript_len: int = 500,
        held_max_age_s: float = 60.0,
        settle_wait_s: float = 3.0,
    ) -> None:
        self._publish_speech, self._publish_operator = publish_speech, publish_operator
        self.operator_id = operator_id
        self._clock = clock
        self._lock = threading.RLock()
        self._actions_cond = threading.Condition(self._lock)
        self.tracker = InputTracker(timeout_s=ack_timeout_s)
        self.id_prefix = id_prefix or f"{operator_id[:20]}-{uuid.uuid4().hex[:8]}"
        self._seq = 0
        self._listeners: list[Listener] = []
        self.alive: dict[str, set[str]] = {}
        self.health: dict[str, Health] = {}
        self.level: AccessibilityLevel | None = None
        self.timeline: deque[dict] = deque(maxlen=timeline_len)
        self.actions: deque[RobotAction] = deque(maxlen=actions_len)
        self.action_count = 0
        self.state: InteractionState | None = None
        self._state_rx: float | None = None  # our clock when the state came
        self.transcript = Transcript(transcript_len)
        self.link_up: bool | None = None  # None until the first probe
        self.link_changed_s: float | None = None
        self.link_detail = ""
        self._outage_since: float | None = None  # until the outage's inputs are settled
        self.held_max_age_s = float(held_max_age_s)
        self.settle_wait_s = float(settle_wait_s)
        self.frame_state: str | None = None
        self.markers: list[dict] = []
        self._voice_test_id: str | None = None
        self.voice_test: bool | None = None
        self._disk_path = disk_path
        self._min_free = float(min_disk_free_bytes)

    # --- listeners -----------------------------------------------------------------------
    def add_listener(self, fn: Listener) -> None:
        with self._lock:
            self._listeners.append(fn)

    def remove_listener(self, fn: Listener) -> None:
        with self._lock:
            if fn in self._listeners:
                self._listeners.remove(fn)

    def _emit(self, event: dict) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for fn in listeners:
            try:
                fn(event)
            except Exception:
                log.exception("wizard listener failed")

    # --- ids -----------------------------------------------------------------------------
    def new_id(self) -> str:
        with self._lock:
            self._seq += 1
            return f"{self.id_prefix}-{self._seq:05d}"

    def behaviour_alive(self) -> bool:
        with self._lock:
            return bool(self.alive.get("behaviour"))

    # --- outgoing ------------------------------------------------------------------------
    def _deliver(self, msg: SpeechInput | OperatorAction) -> InputRecord:
        now = self._clock()
        action = msg.action if isinstance(msg, OperatorAction) else "speech"
        with self._lock:
            if self.link_up is False:
                reason = "held: the link to the robot is down; it goes out when the link returns"
                if action in ALWAYS_SEND:
                    # the probe may be wrong (a slow router): a stop is tried now as well, and
                    # again on return (behaviour ignores the duplicate)
                    try:
                        self._publish_operator(msg)
                        reason = (
                            "held: the link to the robot is down; sent now, and again "
                            "when the link returns"
                        )
                    except Exception:
                        pass
                rec = self.tracker.held(msg, reason, now)
                event = {"type": "input", "input": rec.to_json()}
            elif not self.behaviour_alive() and action not in ALWAYS_SEND:
                rec = self.tracker.refused(
                    msg,
                    "not delivered: the behaviour service is not alive (check the robot link)",
                    now,
                )
                event = {"type": "input", "input": rec.to_json()}
            else:
                try:
                    if isinstance(msg, SpeechInput):
                        self._publish_speech(msg)
                    else:
                        self._publish_operator(msg)
                except Exception as exc:  # bus down, oversized...: visible, resendable
                    rec = self.tracker.refused(
                        msg, f"not delivered: {type(exc).__name__}: {exc}"[:200], now
                    )
                else:
                    rec = self.tracker.sent(msg, now)
                    if isinstance(msg, OperatorAction) and msg.action == "marker":
                        self.markers.append({"id": msg.action_id, "time_s": now, "text": msg.text})
                event = {"type": "input", "input": rec.to_json()}
            # a refused line is shown too: its status (from the input) says it did not go
            line = self.transcript.add_input(msg, now) if isinstance(msg, SpeechInput) else None
            # Emitted under the lock: an acknowledgement arriving on another thread right after
            # the publish must reach the page after this "pending", never before it (the page
            # would then keep showing "pending").
            if line is not None:  # the line first: the input's status then marks it
                self._emit({"type": "transcript", "line": line})
            self._emit(event)
        return rec

    def speech(
        self, transcript: str | None, category: str | None = None, *, input_id: str | None = None
    ) -> InputRecord:
        """Send the participant's words (and/or the operator's category). InputError if bad."""
        msg = speech_input(
            input_id or self.new_id(),
            transcript,
            category,
            operator_id=self.operator_id,
            now=self._clock(),
        )
        self._check_new(msg.input_id)
        return self._deliver(msg)

    def operator(self, action: str, *, input_id: str | None = None, **fields) -> InputRecord:
        """Send an operator action (say, marker, session_start, ...). InputError if bad."""
        if action == "undo" and "target_id" not in fields:
            target = self.tracker.last_undoable()
            fields["target_id"] = target.input_id if target else None
        msg = operator_action(
            input_id or self.new_id(),
            action,
            operator_id=self.operator_id,
            now=self._clock(),
            **fields,
        )
        self._check_new(msg.action_id)
        rec = self._deliver(msg)
        # "acknowledged" too: the robot's acknowledgement (a zenoh thread) can come between
        # the send and this check
        if action == "undo" and rec.status in ("pending", "acknowledged"):
            with self._lock:
                target = self.tracker.get(msg.target_id)
                if target is not None:
                    target.undone_by = msg.action_id
                    self._emit({"type": "input", "input": target.to_json()})
        return rec

    def _check_new(self, input_id: str) -> None:
        if self.tracker.get(input_id) is not None:
            raise InputError(f"input id {input_id} was used already: resend it instead")

    def resend(self, input_id: str) -> InputRecord:
        """Send a not delivered / not acknowledged input again, with its id (idempotent)."""
        check_input_id(input_id)
        rec = self.tracker.get(input_id)
        if rec is None:
            raise InputError(f"no input {input_id} to resend")
        if rec.status not in RESENDABLE:
            raise InputError(
                f"input {input_id} is {rec.status}; only not delivered inputs are resent"
            )
        msg = rec.message.model_copy(update={"sent_time_s": self._clock()})
        return self._deliver(msg)

    def voice_test_start(self) -> InputRecord:
        """Ask the robot to say a test sentence (the checklist's voice item)."""
        # The id is the test's before the sentence goes out: the robot's reply (and its
        # acknowledgement) can arrive on a zenoh thread before operator() returns.
        input_id = self.new_id()
        with self._lock:
            self._voice_test_id, self.voice_test = input_id, None
        rec = self.operator("say", text=VOICE_TEST_TEXT, input_id=input_id)
        with self._lock:
            if self.voice_test is None and rec.status not in ("pending", "acknowledged"):
                self.voice_test = False
        self._emit_checklist()
        return rec

    # --- incoming ------------------------------------------------------------------------
    def _ack(self, input_id: str | None) -> None:
        with self._lock:  # status change and its event in one step (see _deliver)
            rec = self.tracker.ack(input_id, self._clock())
            if rec is not None:
                self._emit({"type": "input", "input": rec.to_json()})

    def on_link(self, up: bool, detail: str = "") -> None:
        """The robot is reachable (``up``) or not, as the service's probe found."""
        now = self._clock()
        with self._lock:
            if up == self.link_up:
                return
            first = self.link_up is None
            self.link_up, self.link_changed_s, self.link_detail = up, now, detail[:200]
            if not up and self._outage_since is None:
                self._outage_since = now
            event = {"type": "link", "link": self.link_json()}
        if up:
            log.info("link to the robot %s", "up" if first else "up again")
        else:
            log.warning("link to the robot DOWN%s", f": {detail}" if detail else "")
        self._emit(event)
        if up:
            self._settle_outage()

    def link_json(self) -> dict:
        with self._lock:
            return {"up": self.link_up, "since_s": self.link_changed_s, "detail": self.link_detail}

    def _settle_outage(self) -> None:
        """After an outage: send what was held (or refuse it visibly), resend what may be lost."""
        now = self._clock()
        with self._lock:
            since = self._outage_since
            if since is None or not self.link_up:
                return
            if not self.behaviour_alive() and now - self.link_changed_s < self.settle_wait_s:
                # behaviour's liveliness comes back a moment after the link; tick() retries
                # (not on_alive: that runs on a zenoh thread, which must not publish)
                return
            self._outage_since = None
            send, stale = self.tracker.after_outage(
                since, now, max_age_s=self.held_max_age_s, always=ALWAYS_SEND
            )
            for r in stale:
                self._emit({"type": "input", "input": r.to_json()})
        for rec in send:
            self._deliver(rec.message.model_copy(update={"sent_time_s": now}))

    def tick(self) -> None:
        """Expire unacknowledged inputs (called periodically)."""
        voice_failed = False
        with self._lock:
            changed = self.tracker.expire(self._clock())
            if self._voice_test_id and self.voice_test is None:
                rec = self.tracker.get(self._voice_test_id)
                if rec is not None and rec.status in RESENDABLE:
                    self.voice_test, voice_failed = False, True
            for rec in changed:
                self._emit({"type": "input", "input": rec.to_json()})
        if voice_failed:
            self._emit_checklist()
        self._settle_outage()
