"""The transcript of a session as the operator sees it: both sides, in order, timestamped.

One entry per participant line the operator typed (speech inputs: words and/or category) and per
robot utterance (robot actions that say something). Times are the wizard's own clock (s since
the Unix epoch) at the moment the wizard sent or received the line, so that both sides share one
clock even when the robot's clock is off. Each line has a ``seq``, its place in the transcript:
events may reach a page out of order (a fast reply can overtake the input it answers), the page
puts lines in ``seq`` order. A resend of an input (same id) or a repeated robot action is not a
second line. Pure: no zenoh, no clock of its own.
"""

from __future__ import annotations

from collections import OrderedDict

from schemas.interaction import RobotAction, SpeechInput

#: Who said a line: the participant (as typed by the operator) or the robot.
PARTICIPANT, ROBOT = "participant", "robot"


class Transcript:
    """The last ``maxlen`` lines of the session, keyed by input or action id."""

    def __init__(self, maxlen: int = 500) -> None:
        if maxlen < 1:
            raise ValueError(f"maxlen must be >= 1, got {maxlen}")
        self.maxlen = maxlen
        self._lines: OrderedDict[str, dict] = OrderedDict()
        self._seq = 0

    def __len__(self) -> int:
        return len(self._lines)

    def _add(self, key: str, line: dict) -> dict | None:
        if key in self._lines:
            return None
        self._seq += 1
        line["seq"] = self._seq
        self._lines[key] = line
        while len(self._lines) > self.maxlen:
            self._lines.popitem(last=False)
        return line

    def add_input(self, msg: SpeechInput, time_s: float) -> dict | None:
        """The participant's line of ``msg``; None when it is already there (a resend)."""
        return self._add(
            f"in:{msg.input_id}",
            {
                "who": PARTICIPANT,
                "time_s": time_s,
                "text": msg.transcript,
                "category": msg.category,
                "id": msg.input_id,
            },
        )

    def add_action(self, action: RobotAction, time_s: float) -> dict | None:
        """The robot's line of ``action``; None when it says nothing or is already there."""
        if action.silence or not action.utterance:
            return None
        return self._add(
            f"out:{action.action_id}",
            {
                "who": ROBOT,
                "time_s": time_s,
                "text": action.utterance,
                "id": action.action_id,
                "in_reply_to": action.in_reply_to,
                "rule": action.rule,
            },
        )

    def lines(self, last: int | None = None) -> list[dict]:
        """The lines, oldest first (the last ``last`` of them)."""
        out = list(self._lines.values())
        return out if last is None else out[-last:]
