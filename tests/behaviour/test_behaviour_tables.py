"""Every row of Tables VI and VII, and the framing rows, exercised through the engine."""

from __future__ import annotations

import pytest
from behaviour_helpers import Driver, correct_answer, make_controller

from schemas.vocab import GESTURES
from services.behaviour.behaviour_types import ROWS, VALENCE_STYLE, response_row
from services.behaviour.scenarios.tutor import LOGIC_QUESTIONS

#: The paper's mapping (V.C.2), written out independently of the code.
EXPECTED_STYLE = {
    "IV": ("high_positive", "open_mouth_smile"),
    "III": ("positive", "closed_mouth_smile"),
    "II": ("neutral", "neutral"),
    "I": ("negative", "sad"),
    None: ("neutral", "neutral"),
}
WRONG = {"robot_tutor": "thirty degrees", "restaurant_finder": "purple"}
STAGE = {"robot_tutor": "logic", "restaurant_finder": "food"}


def _to_stage(d: Driver, scenario: str) -> None:
    while d.scenario.stage != STAGE[scenario]:
        d.say(correct_answer(d.scenario))


def _respond(d: Driver, scenario: str, response: str):
    if response == "positive":
        return d.say(correct_answer(d.scenario))
    if response == "negative":
        return d.say(WRONG[scenario])
    return d.silence()


def _expected_gestures(btype, level, response, scenario):
    if btype == "non_aware":
        return {"trunk_sway"}
    if level == "I":
        return {"beckon"}
    if level == "IV" and response == "positive":
        return {"nod", "clap"} if scenario == "robot_tutor" else {"nod"}
    return set()


def _contextual(scenario: str, response: str, utterance: str) -> bool:
    u = utterance.lower()
    if scenario == "robot_tutor":
        return {
            "positive": "correct" in u and "question 2" in u,
            "negative": LOGIC_QUESTIONS[0].hint.lower() in u,
            "no_response": "degrees between the hands" in u,
        }[response]
    return {
        "positive": "italian" in u and "area" in u,
        "negative": "not familiar with that type of food" in u,
        "no_response": "type of food" in u,
    }[response]


CASES = [("non_aware", None)] + [("aware", lv) for lv in (None, "I", "II", "III", "IV")]


@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
@pytest.mark.parametrize("btype,level", CASES)
@pytest.mark.parametrize("response", ["positive", "negative", "no_response"])
def test_table_row(tmp_path, scenario, btype, level, response):
    c = make_controller(tmp_path)
    d = Driver(c)
    d.start(behaviour_type=btype, order=(scenario,))
    _to_stage(d, scenario)
    if level:
        d.level(level)
    a = _respond(d, scenario, response)[-1]
    table = "VI" if btype == "non_aware" else "VII"
    expected_row = f"VI.{response}" if table == "VI" else f"VII.{level or 'none'}.{response}"
    assert a.rule == expected_row
    valence, face = EXPECTED_STYLE[level if btype == "aware" else None]
    assert (a.valence, a.face) == (valence, face)
    assert set(a.gestures) == _expected_gestures(btype, level, response, scenario)
    assert a.utterance.strip() and _contextual(scenario, response, a.utterance), a.utterance
    assert a.scenario == scenario and a.stage
    assert a.level == (level if btype == "aware" else None)
    c.close()


def test_every_table_row_is_reachable():
    ids = {response_row("non_aware", r, None) for r in ("positive", "negative", "no_response")}
    ids |= {
        response_row("aware", r, lv)
        for r in ("positive", "negative", "no_response")
        for lv in (None, "I", "II", "III", "IV")
    }
    table_rows = {k for k in ROWS if k.startswith(("VI.", "VII."))}
    assert ids == table_rows and len(ids) == 3 + 15


def test_voices_follow_valence():
    neutral = VALENCE_STYLE["neutral"][1]
    happy = VALENCE_STYLE["high_positive"][1]
    sad = VALENCE_STYLE["negative"][1]
    assert happy.rate_wpm > neutral.rate_wpm and happy.pitch > neutral.pitch
    assert sad.rate_wpm < neutral.rate_wpm and sad.pitch < neutral.pitch
    assert all(0 <= v.pitch <= 99 and 80 <= v.rate_wpm <= 260 for _, v in VALENCE_STYLE.values())
    for row in ROWS.values():
        assert set(row.gestures) <= set(GESTURES)


@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
def test_aware_greeting_joke_goodbye(driver, scenario):
    driver.level("I")  # the greeting shows positive valence whatever the level
    acts = driver.start(behaviour_type="aware", order=(scenario,), name="Anna")
    greet, joke = acts
    assert greet.rule == "greeting.aware" and "wave" in greet.gestures and "Anna" in greet.utterance
    assert greet.valence == "positive" and greet.face == "closed_mouth_smile"
    assert joke.rule == "joke.aware" and joke.gestures == ["giggle_hand_over_mouth"]
    assert "?" in joke.utterance and joke.valence == "positive"
    driver.op("stop")
    bye = driver.actions[-1]
    assert bye.rule == "goodbye.aware" and "wave" in bye.gestures
    assert "goodbye" in bye.utterance.lower() and "thank" in bye.utterance.lower()


@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
def test_non_aware_greeting_and_sway(driver, scenario):
    acts = driver.start(behaviour_type="non_aware", order=(scenario,), name="Ben")
    assert len(acts) == 1 and acts[0].rule == "greeting.non_aware"
    assert acts[0].utterance.startswith("Hello Ben.")
    driver.level("IV")  # ignored by the non-aware robot
    driver.say(WRONG[scenario])
    driver.silence()
    driver.op("say", text="Take your time.")
    driver.op("stop")
    assert all(
        a.valence == "neutral" and a.face == "neutral" and "trunk_sway" in a.gestures
        for a in driver.actions
    )
    assert driver.actions[-1].rule == "goodbye.non_aware"
    assert "goodbye ben" in driver.actions[-1].utterance.lower()


def test_aware_is_neutral_until_first_level(driver):
    driver.start(behaviour_type="aware", order=("robot_tutor",))
    a = driver.say("no, not yet")[-1]
    assert a.rule == "VII.none.negative" and a.valence == "neutral" and a.level is None
    driver.level("IV")
    a = driver.say("yes")[-1]
    assert a.rule == "VII.IV.positive" and a.face == "open_mouth_smile"
