"""The interaction scenarios (paper V.B) and a factory by name (schemas.vocab.SCENARIOS)."""

from __future__ import annotations

import random

from schemas.vocab import SCENARIOS

from ..restaurants import Restaurant
from ..words import WordLinker
from .base import Scenario, StageSpec, Turn
from .restaurant import RestaurantScenario
from .tutor import RobotTutor

__all__ = ["Scenario", "StageSpec", "Turn", "RobotTutor", "RestaurantScenario", "make_scenario"]


def make_scenario(
    name: str,
    *,
    rng: random.Random,
    words: tuple[str, ...],
    restaurants: tuple[Restaurant, ...],
    rounds: int = 3,
    max_tries: int = 3,
    max_suggestions: int = 6,
) -> Scenario:
    """A fresh scenario ``name`` (one of SCENARIOS) drawing every choice from ``rng``."""
    if name == "robot_tutor":
        return RobotTutor(
            rng=rng, linker=WordLinker(words, rng=rng), rounds=rounds, max_tries=max_tries
        )
    if name == "restaurant_finder":
        return RestaurantScenario(
            rng=rng,
            restaurants=restaurants,
            rounds=rounds,
            max_tries=max_tries,
            max_suggestions=max_suggestions,
        )
    raise ValueError(f"scenario {name!r} not in {SCENARIOS}")
