"""The robot's two behaviour types as data: Table VI (non-aware) and Table VII (aware).

A row is one line of a table: the valence it displays (fixed, or taken from the latest
accessibility level), its gestures (per scenario where the paper distinguishes them) and its
phrase templates. Placeholders: ``{ack}`` (the scenario's confirmation of a positive response),
``{help}`` (its assistance after a negative one), ``{subject}`` (what it offers to repeat),
``{name}``, ``{joke}``, ``{closing}``, ``{text}``. The scenario's follow-up (the next prompt or
the restated question) is appended after the row's text. Templates rotate round-robin per row,
which is deterministic, so replaying the inputs reproduces every utterance.

Voice (espeak-ng units): ``rate_wpm`` words per minute (espeak default 175), ``pitch`` 0-99
(espeak default 50). The neutral voice is 165 wpm / 50; the happy voice of high positive valence
is faster and higher (190 / 70), the milder happy voice of positive valence 180 / 62, the sad
voice of negative valence slower and lower (135 / 32) (paper V.C.2, Fig. 7).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from schemas.interaction import RobotAction
from schemas.vocab import BEHAVIOUR_TYPES, GESTURES, LEVELS, VALENCES

from .scenarios import registry


@dataclass(frozen=True)
class Voice:
    """A tone of voice: ``rate_wpm`` words/min, ``pitch`` espeak-ng 0-99."""

    name: str
    rate_wpm: int
    pitch: int


#: Valence -> (face, voice) (paper Fig. 7 and V.C.2).
VALENCE_STYLE: dict[str, tuple[str, Voice]] = {
    "high_positive": ("open_mouth_smile", Voice("happy", 190, 70)),
    "positive": ("closed_mouth_smile", Voice("happy_mild", 180, 62)),
    "neutral": ("neutral", Voice("neutral", 165, 50)),
    "negative": ("sad", Voice("sad", 135, 32)),
}

#: Accessibility level -> valence (aware behaviour). None: no static pose yet -> neutral.
LEVEL_VALENCE: dict[str | None, str] = {
    "IV": "high_positive",
    "III": "positive",
    "II": "neutral",
    "I": "negative",
    None: "neutral",
}

#: Valence of a row that follows the person's level rather than a fixed one.
FROM_LEVEL = "level"


@dataclass(frozen=True)
class Row:
    """One table row: valence (or FROM_LEVEL), gestures, phrase templates. A scenario may add
    gestures to a row (its registry entry's ``extra_gestures``: clapping in the robot tutor)."""

    valence: str
    templates: tuple[str, ...]
    gestures: tuple[str, ...] = ()


_SWAY = ("trunk_sway",)

#: Every row of both tables plus the framing rows (greeting, joke, goodbye, repeat, ...).
#: Row ids: "VI.<response>", "VII.<level>.<response>" (level "none": no static pose yet),
#: "<what>.<behaviour type>", and "silence".
ROWS: dict[str, Row] = {
    # Table VI: neutral face and voice, trunk sway throughout.
    "VI.positive": Row("neutral", ("{ack}",), _SWAY),
    "VI.negative": Row("neutral", ("{help}",), _SWAY),
    "VI.no_response": Row("neutral", ("I can repeat {subject} for you.",), _SWAY),
    # Table VII, level IV: high positive valence; nodding (and clapping in the robot tutor).
    "VII.IV.positive": Row(
        "high_positive", ("Wonderful! {ack}", "Great job! {ack}", "Fantastic! {ack}"), ("nod",)
    ),
    "VII.IV.negative": Row(
        "high_positive", ("Thanks for responding! {help}", "Thank you for the answer! {help}")
    ),
    "VII.IV.no_response": Row(
        "high_positive", ("I can repeat {subject} for you if you would like!",)
    ),
    # level III: positive valence, no nodding or clapping.
    "VII.III.positive": Row("positive", ("Great job! {ack}", "Well done! {ack}")),
    "VII.III.negative": Row("positive", ("Thanks for responding. {help}",)),
    "VII.III.no_response": Row("positive", ("Why don't I repeat {subject} for you?",)),
    # level II: neutral valence.
    "VII.II.positive": Row("neutral", ("Good. {ack}", "Okay. {ack}")),
    "VII.II.negative": Row("neutral", ("{help}",)),
    "VII.II.no_response": Row("neutral", ("Why don't I repeat {subject}?",)),
    # level I: negative valence and a beckoning gesture.
    "VII.I.positive": Row("negative", ("{ack}",), ("beckon",)),
    "VII.I.negative": Row("negative", ("{help}",), ("beckon",)),
    "VII.I.no_response": Row("negative", ("Excuse me, did you hear me?",), ("beckon",)),
    # aware, before any static pose: neutral, like level II (paper V.C.2, last paragraph).
    "VII.none.positive": Row("neutral", ("Good. {ack}",)),
    "VII.none.negative": Row("neutral", ("{help}",)),
    "VII.none.no_response": Row("neutral", ("Why don't I repeat {subject}?",)),
    # framing rows.
    "greeting.non_aware": Row("neutral", ("Hello {name}.",), _SWAY),
    "greeting.aware": Row("positive", ("Hello {name}!",), ("wave",)),
    "joke.aware": Row("positive", ("{joke}",), ("giggle_hand_over_mouth",)),
    "goodbye.non_aware": Row(
        "neutral", ("{closing} The tasks are completed. Goodbye {name}.",), _SWAY
    ),
    "goodbye.aware": Row(
        "positive", ("{closing} Thank you for taking part, {name}. Goodbye!",), ("wave",)
    ),
    "repeat.non_aware": Row("neutral", ("",), _SWAY),
    "repeat.aware": Row(FROM_LEVEL, ("",)),
    "resume.non_aware": Row("neutral", ("Let's continue.",), _SWAY),
    "resume.aware": Row(FROM_LEVEL, ("Let's continue.",)),
    "undo.non_aware": Row("neutral", ("Sorry, let me take that back.",), _SWAY),
    "undo.aware": Row(FROM_LEVEL, ("Sorry, let me take that back.",)),
    "say.non_aware": Row("neutral", ("{text}",), _SWAY),
    "say.aware": Row(FROM_LEVEL, ("{text}",)),
    "silence": Row("neutral", ("",)),
}

RESPONSES = ("positive", "negative", "no_response")


def _check_rows() -> None:
    for rid, row in ROWS.items():
        assert row.valence in VALENCES or row.valence == FROM_LEVEL, rid
        for g in row.gestures:
            assert g in GESTURES, (rid, g)


_check_rows()


def response_row(behaviour_type: str, response: str, level: str | None) -> str:
    """Id of the table row that answers ``response`` (Table VI or VII)."""
    if behaviour_type not in BEHAVIOUR_TYPES:
        raise ValueError(f"behaviour_type {behaviour_type!r} not in {BEHAVIOUR_TYPES}")
    if response not in RESPONSES:
        raise ValueError(f"response {response!r} not in {RESPONSES}")
    if behaviour_type == "non_aware":
        return f"VI.{response}"
    if level is not None and level not in LEVELS:
        raise ValueError(f"level {level!r} not in {LEVELS}")
    return f"VII.{level or 'none'}.{response}"


def framing_row(what: str, behaviour_type: str) -> str:
    """Id of a framing row ("greeting", "joke", "goodbye", "repeat", "resume", "undo", "say")."""
    rid = f"{what}.{behaviour_type}"
    if rid not in ROWS:
        raise ValueError(f"no row {rid!r}")
    return rid


def _clean(text: str) -> str:
    text = " ".join(text.split())
    return text.replace(" .", ".").replace(" !", "!").replace(" ?", "?").strip()


class Renderer:
    """Turns a row id plus content into a :class:`RobotAction`; keeps the round-robin counters.

    ``level`` is the latest accessibility level (aware behaviour only; None before the first
    static pose).
    """

    def __init__(self, behaviour_type: str) -> None:
        if behaviour_type not in BEHAVIOUR_TYPES:
            raise ValueError(f"behaviour_type {behaviour_type!r} not in {BEHAVIOUR_TYPES}")
        self.behaviour_type = behaviour_type
        self.uses_ = {rid: 0 for rid in ROWS}

    def render(
        self,
        row_id: str,
        *,
        action_id: str,
        time_s: float,
        level: str | None,
        scenario: str | None,
        stage: str,
        fields: Mapping[str, str] | None = None,
        follow: str = "",
        in_reply_to: str | None = None,
    ) -> RobotAction:
        """The action of row ``row_id``: its template filled from ``fields``, then ``follow``."""
        row = ROWS[row_id]
        n = self.uses_[row_id]
        self.uses_[row_id] = n + 1
        template = row.templates[n % len(row.templates)]
        values = {
            "ack": "",
            "help": "",
            "subject": "what I said",
            "name": "",
            "joke": "",
            "closing": "",
            "text": "",
        }
        values.update(fields or {})
        utterance = _clean(f"{template.format(**values)} {follow}")
        valence = (
            LEVEL_VALENCE[level if self.behaviour_type == "aware" else None]
            if row.valence == FROM_LEVEL
            else row.valence
        )
        face, voice = VALENCE_STYLE[valence]
        gestures = row.gestures + extra_gestures(scenario, row_id)
        level_used = (
            level
            if (row_id.startswith("VII.") or row.valence == FROM_LEVEL)
            and self.behaviour_type == "aware"
            else None
        )
        return RobotAction(
            action_id=action_id,
            utterance="" if row_id == "silence" else utterance,
            valence=valence,
            face=face,
            voice_rate_wpm=voice.rate_wpm,
            voice_pitch=voice.pitch,
            gestures=list(gestures),
            rule=row_id,
            scenario=scenario,
            stage=stage,
            in_reply_to=in_reply_to,
            level=level_used,
            silence=row_id == "silence",
            time_s=time_s,
        )


def extra_gestures(scenario: str | None, row_id: str) -> tuple[str, ...]:
    """Gestures scenario ``scenario`` adds to row ``row_id`` (none for an unknown scenario)."""
    spec = registry.find(scenario)
    return tuple(spec.extra_gestures.get(row_id, ())) if spec is not None else ()


def speech_seconds(action: RobotAction) -> float:
    """Estimated time to speak ``action.utterance`` at its rate, s (for the no-response timer)."""
    words = len(action.utterance.split())
    return 60.0 * words / action.voice_rate_wpm
