"""Delivery tracking of the operator's inputs: pending until the behaviour service acknowledges.

An input is never silently lost: it is ``not_delivered`` when it could not be sent (behaviour not
alive), ``held`` while the link to the robot is down (it goes out, or is refused visibly, when the
link returns), ``pending`` once published, ``acknowledged`` when the behaviour service reports it
processed it (``InteractionState.last_input_id`` or ``RobotAction.in_reply_to``), and
``not_acknowledged`` when no acknowledgement came within the timeout (a late one still counts).
Records keep the message so that it can be resent with the same id (the behaviour service
ignores duplicates, so a resend is idempotent).

Pure: the clock is passed in.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Literal

from schemas.interaction import OperatorAction, SpeechInput

Status = Literal["held", "pending", "acknowledged", "not_delivered", "not_acknowledged"]
#: Statuses an operator can resend from.
RESENDABLE = ("not_delivered", "not_acknowledged")


@dataclass
class InputRecord:
    """One input of the operator and its delivery status."""

    input_id: str
    message: SpeechInput | OperatorAction
    status: Status
    created_s: float
    summary: str
    reason: str = ""
    sent_s: float | None = None
    acked_s: float | None = None
    attempts: int = 0
    undone_by: str | None = None
    extra: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return "speech" if isinstance(self.message, SpeechInput) else "operator"

    @property
    def action(self) -> str:
        """``speech`` or the operator action (say, marker, undo, ...)."""
        return "speech" if isinstance(self.message, SpeechInput) else self.message.action

    def to_json(self) -> dict:
        return {
            "id": self.input_id,
            "kind": self.kind,
            "action": self.action,
            "status": self.status,
            "summary": self.summary,
            "reason": self.reason,
            "created_s": self.created_s,
            "sent_s": self.sent_s,
            "acked_s": self.acked_s,
            "attempts": self.attempts,
            "undone_by": self.undone_by,
        }


def summarize(msg: SpeechInput | OperatorAction, width: int = 80) -> str:
    """One line for the outbox: what the input was."""
    if isinstance(msg, SpeechInput):
        text = f"[{msg.category}] " if msg.category else ""
        text += f'"{msg.transcript}"' if msg.transcript else ""
    else:
        text = msg.action
        if msg.action == "session_start":
            text += (
                f" {msg.participant_id} {msg.behaviour_type} {','.join(msg.scenario_order or [])}"
            )
        elif msg.text:
            text += f': "{msg.text}"'
        elif msg.target_id:
            text += f" {msg.target_id}"
    text = text.strip()
    return text if len(text) <= width else text[: width - 1] + "\u2026"


class InputTracker:
    """Inputs by id, oldest first, with their delivery status (``max_records`` kept)."""

    def __init__(self, *, timeout_s: float = 5.0, max_records: int = 500) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, not {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self._max = int(max_records)
        self._records: OrderedDict[str, InputRecord] = OrderedDict()

    def _add(self, msg, status: Status, now: float, reason: str = "") -> InputRecord:
        input_id = msg.input_id if isinstance(msg, SpeechInput) else msg.action_id
        rec = self._records.get(input_id)
        if rec is None:
            rec = InputRecord(input_id, msg, status, now, summarize(msg))
            self._records[input_id] = rec
            while len(self._records) > self._max:
                self._records.popitem(last=False)
        rec.message, rec.status, rec.reason = msg, status, reason
        return rec

    def refused(self, msg: SpeechInput | OperatorAction, reason: str, now: float) -> InputRecord:
        """``msg`` could not be sent (e.g. behaviour not alive): kept for a resend."""
        return self._add(msg, "not_delivered", now, reason)

    def held(self, msg: SpeechInput | OperatorAction, reason: str, now: float) -> InputRecord:
        """``msg`` waits for the link to the robot; :meth:`InputTracker.held_records` finds it."""
        return self._add(msg, "held", now, reason)

    def held_records(self) -> list[InputRecord]:
        """Held inputs, oldest first (the order they were typed in)."""
        return [r for r in self._records.values() if r.status == "held"]

    def after_outage(
        self, since: float, now: float, *, max_age_s: float, always: tuple[str, ...] = ()
    ) -> tuple[list[InputRecord], list[InputRecord]]:
        """Settle an outage of the link that began at ``since``: ``(to send, refused)``.

        Concerned: every held input, and every input published from one ack timeout before the
        outage on that is still unacknowledged (it may have died in the cut link). To send, in
        the order typed: those younger than ``max_age_s`` or whose action is in ``always``.
        The others are refused here, with a reason the operator can act on.
        """
        send, stale = [], []
        for rec in self._records.values():
            lost = (
                rec.status in ("pending", "not_acknowledged")
                and rec.sent_s is not None
                and rec.sent_s >= since - self.timeout_s
            )
            if rec.status != "held" and not lost:
                continue
            age = now - rec.created_s
            if rec.action in always or age <= max_age_s:
                send.append(rec)
            else:
                rec.status = "not_delivered"
                rec.reason = (
                    f"not delivered: typed {age:.0f} s ago, and the link to the "
                    "robot was down; resend it if it still holds"
                )
                stale.append(rec)
        return send, stale

    def sent(self, msg: SpeechInput | OperatorAction, now: float) -> InputRecord:
        """``msg`` was published; pending until acknowledged or timed out."""
        rec = self._add(msg, "pending", now)
        rec.sent_s = now
        rec.attempts += 1
        return rec

    def ack(self, input_id: str | None, now: float) -> InputRecord | None:
        """Mark ``input_id`` acknowledged; the record if its status changed, else None."""
        rec = self._records.get(input_id) if input_id else None
        if rec is None or rec.status == "acknowledged" or rec.sent_s is None:
            return None
        rec.status, rec.acked_s, rec.reason = "acknowledged", now, ""
        return rec

    def expire(self, now: float) -> list[InputRecord]:
        """Pending inputs older than the timeout become ``not_acknowledged``; those changed."""
        changed = []
        for rec in self._records.values():
            if (
                rec.status == "pending"
                and rec.sent_s is not None
                and now - rec.sent_s >= self.timeout_s
            ):
                rec.status = "not_acknowledged"
                rec.reason = f"no acknowledgement from behaviour within {self.timeout_s:g} s"
                changed.append(rec)
        return changed

    def get(self, input_id: str) -> InputRecord | None:
        return self._records.get(input_id)

    def records(self) -> list[InputRecord]:
        return list(self._records.values())

    def last_undoable(self) -> InputRecord | None:
        """The newest sent speech / say input not undone yet (what "undo" refers to)."""
        for rec in reversed(self._records.values()):
            if rec.sent_s is None or rec.undone_by:
                continue
            if rec.action in ("speech", "say"):
                return rec
        return None
