"""The interaction scenarios (paper V.B) and their registry (:mod:`.registry`).

Importing the package registers every module of it that defines ``SCENARIO`` (a
:class:`ScenarioSpec`), so a new scenario is one module plus its data and no other file changes.
"""

from __future__ import annotations

import importlib
import pkgutil
import random

from . import registry
from .base import Scenario, StageSpec, Turn
from .registry import ScenarioContext, ScenarioSpec
from .restaurant import RestaurantScenario
from .tutor import RobotTutor

__all__ = [
    "Scenario",
    "ScenarioContext",
    "ScenarioSpec",
    "StageSpec",
    "Turn",
    "RobotTutor",
    "RestaurantScenario",
    "make_scenario",
    "registry",
]

_NOT_SCENARIOS = {"base", "registry"}


def _discover() -> None:
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name in _NOT_SCENARIOS or info.name.startswith("_"):
            continue
        spec = getattr(importlib.import_module(f"{__name__}.{info.name}"), "SCENARIO", None)
        if isinstance(spec, ScenarioSpec):
            registry.register(spec, replace=True)


_discover()


def make_scenario(
    name: str,
    *,
    rng: random.Random,
    rounds: int = 3,
    max_tries: int = 3,
    max_suggestions: int = 6,
    **data,
) -> Scenario:
    """A fresh scenario ``name`` (a registered one) drawing every choice from ``rng``.

    ``data``: the scenario data the service loaded, by name (``words``, ``restaurants``)."""
    ctx = ScenarioContext(
        rng=rng, rounds=rounds, max_tries=max_tries, max_suggestions=max_suggestions, data=data
    )
    return registry.make(name, ctx)
