"""Building and checking the operator's inputs (speech, commands) as bus messages.

Shared by the web console, the terminal console and the scripted participant, so that all
three refuse the same bad input with the same one-line message. Pure: no bus.
"""

from __future__ import annotations

import re
import unicodedata

from pydantic import ValidationError

from schemas.interaction import OperatorAction, SpeechInput
from schemas.vocab import BEHAVIOUR_TYPES, OPERATOR_ACTIONS, SPEECH_CATEGORIES
from services.behaviour.scenarios import registry

#: Longest participant transcript / robot text accepted (the schema's limit).
MAX_TEXT = 2000
_ID = re.compile(r"^[A-Za-z0-9_.:-]{1,64}$")
_PID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")

BEHAVIOUR_ALIASES = {
    "aware": "aware",
    "a": "aware",
    "non_aware": "non_aware",
    "non-aware": "non_aware",
    "nonaware": "non_aware",
    "n": "non_aware",
}
CATEGORY_ALIASES = {
    "pos": "positive",
    "positive": "positive",
    "neg": "negative",
    "negative": "negative",
    "none": "no_response",
    "no_response": "no_response",
    "repeat": "repeat",
}


class InputError(ValueError):
    """An input the operator must fix; the message is one line meant for the operator."""


def clean_text(text: str | None) -> str:
    """``text`` with control characters removed and whitespace trimmed (newlines -> spaces)."""
    if text is None:
        return ""
    if not isinstance(text, str):
        raise InputError(f"text must be a string, not {type(text).__name__}")
    out = []
    for ch in text:
        if ch in "\r\n\t":
            out.append(" ")
        elif unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co"):
            continue
        else:
            out.append(ch)
    return " ".join("".join(out).split())


def check_length(text: str, what: str = "text") -> str:
    if len(text) > MAX_TEXT:
        raise InputError(f"{what} is {len(text)} characters; the limit is {MAX_TEXT}: shorten it")
    return text


def check_input_id(input_id: str) -> str:
    if not isinstance(input_id, str) or not _ID.match(input_id):
        raise InputError(f"input id {str(input_id)[:70]!r} must match [A-Za-z0-9_.:-]{{1,64}}")
    return input_id


def parse_category(value: str | None) -> str | None:
    if value is None or value == "":
        return None
    cat = CATEGORY_ALIASES.get(str(value).strip().lower())
    if cat is None:
        raise InputError(f"category {value!r} is not one of {', '.join(SPEECH_CATEGORIES)}")
    return cat


def parse_scenario_order(value: str | list[str] | tuple[str, ...]) -> list[str]:
    """``"rt,rrf"`` / ``["robot_tutor", ...]`` -> scenario names; each scenario at most once."""
    items = value.replace("+", ",").split(",") if isinstance(value, str) else list(value)
    out = []
    for item in (str(i).strip().lower() for i in items):
        if not item:
            continue
        name = registry.resolve(item)
        if name is None:
            raise InputError(f"scenario {item!r} is not one of {_scenario_words()}")
        if name in out:
            raise InputError(f"scenario {name} appears twice in the order")
        out.append(name)
    if not out:
        raise InputError(f"scenario order is empty: give e.g. {','.join(_short_names())}")
    return out


def _short_names() -> list[str]:
    """The shortest word for each registered scenario."""
    return [min(registry.aliases_of(s), key=len) for s in registry.specs()]


def _scenario_words() -> str:
    """The registered scenarios with their short names, for a one-line error."""
    return ", ".join(
        f"{s.name} ({', '.join(s.aliases)})" if s.aliases else s.name for s in registry.specs()
    )


def parse_behaviour_type(value: str) -> str:
    name = BEHAVIOUR_ALIASES.get(str(value).strip().lower())
    if name is None:
        raise InputError(f"behaviour type {value!r} is not one of {', '.join(BEHAVIOUR_TYPES)}")
    return name


def _one_line(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ())) or "input"
    return f"{loc}: {err.get('msg')}".replace("Value error, ", "")


def speech_input(
    input_id: str, transcript: str | None, category: str | None, *, operator_id: str, now: float
) -> SpeechInput:
    """A checked :class:`SpeechInput`; InputError for an empty, too long or malformed input."""
    text = check_length(clean_text(transcript), "the participant's words")
    cat = parse_category(category)
    if not text and cat is None:
        raise InputError("nothing to send: type the participant's words or choose a category")
    try:
        return SpeechInput(
            input_id=check_input_id(input_id),
            transcript=text,
            category=cat,
            operator_id=operator_id,
            sent_time_s=now,
        )
    except ValidationError as exc:
        raise InputError(_one_line(exc)) from None


def operator_action(
    input_id: str,
    action: str,
    *,
    operator_id: str,
    now: float,
    text: str | None = None,
    participant_id: str | None = None,
    participant_name: str | None = None,
    behaviour_type: str | None = None,
    scenario_order: list[str] | str | None = None,
    target_id: str | None = None,
) -> OperatorAction:
    """A checked :class:`OperatorAction`; InputError names what is wrong."""
    if action not in OPERATOR_ACTIONS:
        raise InputError(f"action {action!r} is not one of {', '.join(OPERATOR_ACTIONS)}")
    fields: dict = {}
    if action in ("say", "marker"):
        body = check_length(clean_text(text), "the robot's text" if action == "say" else "marker")
        if not body:
            raise InputError(
                "nothing to send: type the robot's words"
                if action == "say"
                else "nothing to send: type the marker's note"
            )
        fields["text"] = body
    elif text:
        fields["text"] = check_length(clean_text(text))
    if action == "session_start":
        pid = (participant_id or "").strip()
        if not _PID.match(pid):
            raise InputError(
                "participant id must be a pseudonym of letters, digits, _ or - "
                "(no spaces, at most 64)"
            )
        name = clean_text(participant_name)
        if len(name) > 100:
            raise InputError(f"participant name is {len(name)} characters; the limit is 100")
        fields.update(
            participant_id=pid,
            participant_name=name or None,
            behaviour_type=parse_behaviour_type(behaviour_type or ""),
            scenario_order=parse_scenario_order(scenario_order or ""),
        )
    if action == "undo":
        if not target_id:
            raise InputError("nothing to undo")
        fields["target_id"] = check_input_id(target_id)
    try:
        return OperatorAction(
            action_id=check_input_id(input_id),
            action=action,
            operator_id=operator_id,
            sent_time_s=now,
            **fields,
        )
    except ValidationError as exc:
        raise InputError(_one_line(exc)) from None
