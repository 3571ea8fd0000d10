"""Scripted runs of both scenarios, the games' rules, restaurant search and directions."""

from __future__ import annotations

import random

import pytest
from behaviour_helpers import PARTICIPANT_WORDS, Driver, correct_answer, make_controller

from services.behaviour.responses import Judgement, has_double_letter
from services.behaviour.restaurants import (
    Constraints,
    RestaurantDataError,
    RestaurantFinder,
    directions,
    distance_bearing,
    load_restaurants,
)
from services.behaviour.scenarios import RestaurantScenario, RobotTutor
from services.behaviour.scenarios.tutor import ROBOT_PAIRS
from services.behaviour.words import WordLinker, load_words

ORDERS = [("robot_tutor", "restaurant_finder"), ("restaurant_finder", "robot_tutor")]


@pytest.mark.parametrize("btype", ["aware", "non_aware"])
@pytest.mark.parametrize("order", ORDERS)
def test_full_session_ends_in_final_state(tmp_path, btype, order):
    d = Driver(make_controller(tmp_path))
    d.start(behaviour_type=btype, order=order)
    d.level("III")
    seen = []
    for _ in range(200):
        s = d.c.engine.s
        if s.status != "running":
            break
        seen.append((s.scenario.name, s.scenario.stage))
        d.say(correct_answer(s.scenario))
    assert d.c.engine.s.status == "finished"
    assert [n for n, _ in dict.fromkeys(seen)][0] == order[0]
    stages = {st for _, st in seen}
    assert {
        "double_letter",
        "logic",
        "word_link",
        "food",
        "area",
        "price",
        "suggest",
        "directions",
    } <= stages
    goodbyes = [a for a in d.actions if a.rule.startswith("goodbye.")]
    assert len(goodbyes) == 2
    tutor_end = [a for a in goodbyes if a.scenario == "robot_tutor"][0]
    assert "all the games are finished" in tutor_end.utterance.lower()
    assert d.c.state().status == "finished"
    d.c.close()


@pytest.mark.parametrize("btype", ["aware", "non_aware"])
@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
def test_silent_participant_never_gets_stuck(tmp_path, btype, scenario):
    d = Driver(make_controller(tmp_path, max_tries=2))
    d.start(behaviour_type=btype, order=(scenario,))
    for _ in range(100):
        if d.c.engine.s.status != "running":
            break
        d.silence()
    assert d.c.engine.s.status == "finished"
    assert any(a.rule.endswith("no_response") for a in d.actions)
    d.c.close()


@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
def test_wrong_answers_never_get_stuck(tmp_path, scenario):
    d = Driver(make_controller(tmp_path))
    d.start(order=(scenario,))
    for _ in range(200):
        if d.c.engine.s.status != "running":
            break
        d.say("purple elephants dancing" if d.scenario.stage != "word_link" else "qqq")
    assert d.c.engine.s.status == "finished"
    d.c.close()


def _tutor(rounds=3, seed=0):
    rng = random.Random(seed)
    return RobotTutor(rng=rng, linker=WordLinker(load_words(), rng=rng), rounds=rounds)


def test_robot_pairs_have_double_letters():
    assert all(has_double_letter(a) or has_double_letter(b) for a, b in ROBOT_PAIRS)


def test_double_letter_game_takes_turns():
    t = _tutor()
    t.respond(Judgement("positive"))
    assert t.stage == "double_letter"
    turn = t.respond(Judgement("positive", ("apples", "oranges")))
    assert "my turn" in turn.ack.lower()
    robot = turn.ack.lower().split("my turn:")[1].strip(" .").split(" and ")
    assert any(has_double_letter(w) for w in robot) and "apples" not in robot


@pytest.mark.parametrize("seed", range(5))
def test_word_linking_never_repeats_and_links(seed):
    rounds = 25
    t = _tutor(rounds=rounds, seed=seed)
    t.respond(Judgement("positive"))
    while t.stage != "word_link":
        t.respond(Judgement("positive", ("apples", "oranges")))
    rng = random.Random(seed)
    robot_words, said = [], []
    for _ in range(rounds):
        need = t.required
        options = [
            w
            for w in load_words() + tuple(PARTICIPANT_WORDS)
            if (need is None or w[0] == need) and w not in t.used_words
        ]
        word = rng.choice(options)
        said.append(word)
        turn = t.respond(t.judge(f"my word is {word}"))
        assert turn.response == "positive"
        if t.stage != "word_link":
            break
        robot = turn.ack.split("My word is ")[1].rstrip(".")
        assert robot[0] == word[-1], (word, robot)
        robot_words.append(robot)
        assert t.required == robot[-1]
    everything = said + robot_words
    assert len(everything) == len(set(everything))


def test_word_linking_rejects_wrong_letter_and_repeats():
    t = _tutor()
    t.respond(Judgement("positive"))
    while t.stage != "word_link":
        t.respond(Judgement("positive", ("apples", "oranges")))
    t.respond(t.judge("banana"))
    need = t.required
    wrong = "zebra" if need != "z" else "apple"
    assert t.judge(wrong).response == "negative"
    assert t.judge("banana").response == "negative"  # used (and maybe wrong letter)
    help_ = t.respond(t.judge(wrong)).help
    assert f"letter {need}" in help_


def test_word_list_covers_every_letter():
    words = load_words()
    assert len(words) >= 2000 and len(set(words)) == len(words)
    for letter in "abcdefghijklmnopqrstuvwxyz":
        assert sum(w[0] == letter for w in words) >= 3, letter
    assert "xylophone" in words


@pytest.mark.parametrize("answer", ["15", "fifteen degrees", "fifteen"])
def test_clock_question_in_scenario(answer):
    t = _tutor()
    t.respond(Judgement("positive"))
    while t.stage != "logic":
        t.respond(Judgement("positive", ("apples", "oranges")))
    assert "6:30" in t.prompt()
    j = t.judge(answer)
    assert j.response == "positive"
    assert t.respond(j).ack.startswith("Yes, that answer is correct")
    assert "twenty-eight" in t.prompt()


# --- restaurants --------------------------------------------------------------------------


def _restaurant(seed=0, **kw):
    return RestaurantScenario(rng=random.Random(seed), restaurants=load_restaurants(), **kw)


def _gather(sc, food, area, price):
    for text in ("yes", food, area, price):
        sc.respond(sc.judge(text))


def test_shipped_restaurants_schema():
    rs = load_restaurants()
    assert 50 <= len(rs) <= 80
    assert {r.area for r in rs} == {"centre", "north", "south", "east", "west"}
    assert {r.pricerange for r in rs} == {"cheap", "moderate", "expensive"}
    assert len({r.food for r in rs}) >= 12 and len({r.id for r in rs}) == len(rs)


def test_suggestion_fits_constraints_and_alternatives_on_decline():
    sc = _restaurant()
    c = Constraints(None, "centre", None)
    _gather(sc, "anything", "downtown", "any price")
    assert sc.stage == "suggest"
    seen = []
    for _ in range(4):
        r = sc.current
        assert c.matches(r) and r.id not in seen
        seen.append(r.id)
        turn = sc.respond(sc.judge("no, something else"))
        assert turn.response == "negative" and "how about" in turn.help.lower()
    assert sc.current.id not in seen
    sc.respond(sc.judge("yes"))
    assert sc.stage == "directions" and sc.chosen is not None


def _empty_combination(rs):
    foods = sorted({r.food for r in rs})
    for f in foods:
        for a in ("centre", "north", "south", "east", "west"):
            for p in ("cheap", "moderate", "expensive"):
                if not any(r.food == f and r.area == a and r.pricerange == p for r in rs):
                    return f, a, p
    raise AssertionError("every combination exists")


def test_relaxes_constraints_when_nothing_fits():
    rs = load_restaurants()
    food, area, price = _empty_combination(rs)
    sc = _restaurant()
    _gather(sc, food, {"centre": "downtown"}.get(area, area), price)
    assert sc.stage == "suggest"
    r = sc.current
    assert r.food == food  # price (then area) relaxed before the food
    assert not (r.area == area and r.pricerange == price)


def test_relaxation_is_said(driver):
    rs = load_restaurants()
    food, area, price = _empty_combination(rs)
    driver.start(order=("restaurant_finder",))
    for text in ("yes", food, area, price):
        out = driver.say(text)
    assert "could not find" in out[-1].utterance.lower()
    assert "also looked at" in out[-1].utterance.lower()


def test_declining_everything_ends_politely():
    sc = _restaurant(max_suggestions=3)
    _gather(sc, "italian", "north", "cheap")
    for _ in range(3):
        if sc.stage != "suggest":
            break
        turn = sc.respond(sc.judge("no"))
    assert sc.finished and sc.chosen is None and "sorry" in turn.closing.lower()


def test_offer_after_negative_can_be_accepted():
    sc = _restaurant()
    sc.respond(sc.judge("yes"))
    turn = sc.respond(sc.judge("martian cuisine"))
    assert "not familiar" in turn.help
    offered = sc.offered
    turn = sc.respond(sc.judge("yes please"))
    assert turn.response == "positive" and sc.prefs["food"] == offered


def test_directions_from_location():
    rs = load_restaurants()
    sc = _restaurant()
    far = max(rs, key=lambda r: distance_bearing(sc.here, r.location)[0])
    text = directions(far, sc.here)
    assert far.address in text and "head" in text and "minutes" in text
    dist, bearing = distance_bearing((52.0, 0.0), (52.01, 0.0))
    assert 1100 < dist < 1125 and (bearing < 1 or bearing > 359)
    assert "north" in directions(far.model_copy(update={"location": (52.01, 0.0)}), (52.0, 0.0))


def test_bad_restaurant_file_one_line_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(
        '[{"name": "x", "address": "1 road", "area": "moon", "food": "thai", '
        '"pricerange": "cheap", "location": [1, 2], "id": "1", "type": "restaurant"}]'
    )
    with pytest.raises(RestaurantDataError) as exc:
        load_restaurants(bad)
    msg = str(exc.value)
    assert "\n" not in msg and str(bad) in msg and "entry 0" in msg and "area" in msg
    notjson = tmp_path / "x.json"
    notjson.write_text("{oops")
    with pytest.raises(RestaurantDataError, match="not JSON"):
        load_restaurants(notjson)


def test_multiwoz_file_loads_and_runs(shared_dir, tmp_path):
    path = shared_dir / "data" / "restaurants" / "restaurant_db.json"
    if not path.exists():
        pytest.skip("MultiWOZ restaurant_db.json not available")
    rs = load_restaurants(path)
    assert len(rs) > 100
    finder = RestaurantFinder(rs, rng=random.Random(0))
    r, used, dropped = finder.suggest(Constraints(("chinese",), "centre", "cheap"))
    assert r.food == "chinese" and r.area == "centre" and not dropped
    sc = RestaurantScenario(rng=random.Random(1), restaurants=rs)
    _gather(sc, "chinese food", "city centre", "cheap")
    assert sc.current.food == "chinese" and sc.current.pricerange == "cheap"
    sc.respond(sc.judge("yes"))
    turn = sc.respond(sc.judge("yes"))
    assert sc.finished and sc.chosen.address in turn.ack
