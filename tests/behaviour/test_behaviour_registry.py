"""The scenario registry: what a spec must be, names and aliases, orders, building."""

from __future__ import annotations

import random

import pytest

from services.behaviour.scenarios import RestaurantScenario, RobotTutor, ScenarioSpec, registry
from services.behaviour.scenarios.registry import ScenarioContext


def _spec(**kw) -> ScenarioSpec:
    kw.setdefault("name", "tiny_test")
    kw.setdefault("title", "Tiny")
    kw.setdefault("make", lambda ctx: RobotTutor(rng=ctx.rng, linker=None))
    return ScenarioSpec(**kw)


def test_the_shipped_scenarios_in_study_order():
    assert registry.names() == ("robot_tutor", "restaurant_finder")
    assert registry.study_scenarios() == registry.names()
    assert [s.title for s in registry.specs()] == ["Robot Tutor", "Restaurant Finder"]
    assert registry.resolve(" RT ") == "robot_tutor" and registry.resolve("rrf") == (
        "restaurant_finder"
    )
    assert registry.resolve("restaurant_finder") == "restaurant_finder"
    assert registry.resolve("nope") is None and registry.find("nope") is None
    ctx = ScenarioContext(rng=random.Random(1))
    assert isinstance(registry.make("robot_tutor", ctx), RobotTutor)
    assert isinstance(registry.make("restaurant_finder", ctx), RestaurantScenario)


@pytest.mark.parametrize(
    "kw,message",
    [
        ({"name": "Tiny"}, "must match"),
        ({"name": "a-b"}, "must match"),
        ({"title": "  "}, "title is empty"),
        ({"categories": {"great": "x"}}, "not speech categories"),
        ({"extra_gestures": {"VII.IV.positive": ("moonwalk",)}}, "unknown"),
    ],
)
def test_a_bad_spec_is_refused_with_what_is_wrong(kw, message):
    with pytest.raises(ValueError, match=message):
        _spec(**kw)


def test_orders_and_unknown_names():
    assert registry.check_order(["restaurant_finder"]) == ("restaurant_finder",)
    for bad in ([], ["robot_tutor", "robot_tutor"], ["robot_tutor", "nope"]):
        with pytest.raises(ValueError, match="must be distinct names from"):
            registry.check_order(bad)
    with pytest.raises(ValueError, match="'nope' is not one of robot_tutor, restaurant_finder"):
        registry.get("nope")


def test_register_refuses_a_taken_alias_and_a_scenario_of_another_name():
    with pytest.raises(ValueError, match="alias 'rt' already names 'robot_tutor'"):
        registry.register(_spec(aliases=("RT",)))
    registry.register(_spec(aliases=("tt",)))
    try:
        assert registry.names()[-1] == "tiny_test"  # no study position: after the study's
        assert registry.study_scenarios() == ("robot_tutor", "restaurant_finder")
        assert registry.resolve("TT") == "tiny_test"
        with pytest.raises(ValueError, match="builds a scenario named 'robot_tutor'"):
            registry.make("tiny_test", ScenarioContext(rng=random.Random(0)))
    finally:
        registry.unregister("tiny_test")
    assert "tiny_test" not in registry.names()
