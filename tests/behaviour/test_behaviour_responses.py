"""Judging transcripts: normalisation, numbers, yes/no, double letters, preferences, overrides."""

from __future__ import annotations

import pytest

from services.behaviour.preferences import ANY, parse_area, parse_food, parse_price
from services.behaviour.responses import (
    has_double_letter,
    is_blank,
    is_repeat_request,
    judge_double_letter_pair,
    judge_number,
    judge_with_category,
    normalise,
    parse_numbers,
    parse_yes_no,
)
from services.behaviour.scenarios.tutor import LOGIC_QUESTIONS

CLOCK = LOGIC_QUESTIONS[0]


@pytest.mark.parametrize(
    "text,expected",
    [
        ("15", [15]),
        ("fifteen", [15]),
        ("Fifteen degrees!", [15]),
        ("15 degrees", [15]),
        ("15°", [15]),
        ("twenty-five", [25]),
        ("one hundred and five", [105]),
        ("a dozen", [12]),
        ("6:30 gives 15", [6, 30, 15]),
        ("seventeen sheep, nine left", [17, 9]),
        ("no idea", []),
        ("three thousand two hundred", [3200]),
        ("0.5", [0.5]),
    ],
)
def test_parse_numbers(text, expected):
    assert parse_numbers(text) == [float(x) for x in expected]


@pytest.mark.parametrize(
    "answer",
    [
        "15",
        "fifteen degrees",
        "fifteen",
        "15 degrees.",
        "It's 15°",
        "I think it is FIFTEEN",
        "6:30 is 15 degrees",
    ],
)
def test_clock_question_accepts_variants(answer):
    assert judge_number(answer, CLOCK.answers).response == "positive"


@pytest.mark.parametrize(
    "answer", ["30", "zero degrees", "thirty", "fifteen or thirty", "no idea", ""]
)
def test_clock_question_rejects_wrong(answer):
    assert judge_number(answer, CLOCK.answers).response == "negative"


def test_phrase_answers():
    q = LOGIC_QUESTIONS[1]
    assert judge_number("All of them!", q.answers, phrases=q.phrases).response == "positive"
    assert judge_number("twelve", q.answers, phrases=q.phrases).response == "positive"
    assert judge_number("one", q.answers, phrases=q.phrases).response == "negative"


def test_normalise():
    assert normalise("  Café, CITY-Centre!! ") == "cafe city centre"
    assert normalise("I don't mind") == "i dont mind"


@pytest.mark.parametrize(
    "text,expected",
    [
        ("yes", True),
        ("Yes please!", True),
        ("sure, why not", True),
        ("okay", True),
        ("no", False),
        ("No thanks.", False),
        ("not really", False),
        ("nope", False),
        ("something else", False),
        ("hmm", None),
        ("the weather", None),
    ],
)
def test_yes_no(text, expected):
    assert parse_yes_no(text) is expected


@pytest.mark.parametrize(
    "word,expected",
    [("apples", True), ("oranges", False), ("coffee", True), ("Book", True), ("cat", False)],
)
def test_double_letter(word, expected):
    assert has_double_letter(word) is expected


@pytest.mark.parametrize(
    "text,expected",
    [
        ("apples and oranges", "positive"),
        ("Coffee and tea.", "positive"),
        ("cat and dog", "negative"),
        ("apples", "negative"),
        ("hmm no", "negative"),
        ("", "negative"),
    ],
)
def test_double_letter_pair(text, expected):
    assert judge_double_letter_pair(text).response == expected


FOODS = ("chinese", "italian", "japanese", "thai", "indian", "seafood", "korean")


@pytest.mark.parametrize(
    "text,expected",
    [
        ("chinese food", ("chinese",)),
        ("Chinese", ("chinese",)),
        ("some pizza", ("italian",)),
        ("sushi!", ("japanese",)),
        ("something asian", ("chinese", "japanese", "thai", "korean")),
        ("I don't mind", ANY),
        ("anything", ANY),
        ("ethiopian", None),
        ("", None),
    ],
)
def test_food_synonyms(text, expected):
    assert parse_food(text, FOODS) == expected


@pytest.mark.parametrize(
    "text,expected",
    [
        ("downtown", "centre"),
        ("the city centre", "centre"),
        ("City Center", "centre"),
        ("in the north", "north"),
        ("western part", "west"),
        ("anywhere", ANY),
        ("the moon", None),
    ],
)
def test_area_synonyms(text, expected):
    assert parse_area(text) == expected


@pytest.mark.parametrize(
    "text,expected",
    [
        ("cheap", "cheap"),
        ("inexpensive", "cheap"),
        ("on a budget", "cheap"),
        ("not too expensive", "moderate"),
        ("mid-range", "moderate"),
        ("fancy", "expensive"),
        ("Expensive!", "expensive"),
        ("I don't care", ANY),
        ("purple", None),
    ],
)
def test_price_synonyms(text, expected):
    assert parse_price(text) == expected


def test_blank_and_repeat():
    assert is_blank("") and is_blank("  ...?! ") and is_blank("um, hmm")
    assert not is_blank("um yes") and not is_blank("7")
    assert is_repeat_request("Could you say that again?") and is_repeat_request("pardon")
    assert not is_repeat_request("apples and oranges")


def test_category_overrides_judgement():
    auto = lambda t: judge_double_letter_pair(t)  # noqa: E731
    assert judge_with_category("cat and dog", "positive", auto).response == "positive"
    forced = judge_with_category("apples and oranges", "negative", auto)
    assert forced.response == "negative" and forced.source == "operator"
    assert forced.value == ("apples", "oranges")
    assert judge_with_category("apples", "no_response", auto).response == "no_response"
    assert judge_with_category("apples", "repeat", auto).response == "repeat"
    assert judge_with_category("say that again", None, auto).response == "repeat"
    assert judge_with_category("apples and pears", None, auto).response == "positive"
