"""The registry of scenarios: every place that needs a scenario's name reads it from here.

A scenario is one module in this package that defines ``SCENARIO = ScenarioSpec(...)`` (found
when the package is imported), or a spec passed to :func:`register` at run time. The behaviour
engine builds scenarios through :func:`make`; the behaviour types take the scenario's extra
gestures; the wizard's consoles take titles, aliases and what each response category means; the
demo plays each scenario's wizard script; counterbalancing and the default order take the
scenarios with a ``study_position``, in that order. No other module lists scenario names.
"""

from __future__ import annotations

import random
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping

from schemas.vocab import GESTURES

if TYPE_CHECKING:
    from .base import Scenario

#: A scenario's name on the bus and in logs (the schemas' ``ScenarioName`` pattern).
NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")


@dataclass(frozen=True)
class ScenarioContext:
    """What a scenario is built from.

    ``rng``: the source of every random choice of the scenario. ``rounds``, ``max_tries``,
    ``max_suggestions``: the engine's tuning (a scenario uses those it has). ``data``: data the
    service loaded by name (``words``, ``restaurants``); a scenario falls back to its shipped
    data when its entry is absent.
    """

    rng: random.Random
    rounds: int = 3
    max_tries: int = 3
    max_suggestions: int = 6
    data: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ScenarioSpec:
    """One scenario as the rest of the system sees it.

    name : the scenario's id (``NAME``), as it travels in messages.
    title : how people read it ("Robot Tutor").
    make : builds a fresh scenario from a :class:`ScenarioContext`.
    aliases : the operator's short names for it ("rt"); its name is always accepted.
    categories : what a positive and a negative response mean in it (shown to the operator).
    extra_gestures : row id of the behaviour tables -> gestures added in this scenario
        (paper: the tutor claps at level IV as well as nodding).
    script : a wizard script (JSON) that runs this scenario alone; the demo plays its steps.
    study_position : place in the default order and in counterbalancing; None: only when named.
    answer : a good answer to the scenario's current question (the study's scripted
        participant); None: "yes".
    """

    name: str
    title: str
    make: Callable[[ScenarioContext], Scenario]
    aliases: tuple[str, ...] = ()
    categories: Mapping[str, str] = field(default_factory=dict)
    extra_gestures: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    script: Path | None = None
    study_position: int | None = None
    answer: Callable[[Scenario], str] | None = None

    def __post_init__(self) -> None:
        if not NAME.match(self.name):
            raise ValueError(f"scenario name {self.name!r} must match {NAME.pattern}")
        if not self.title.strip():
            raise ValueError(f"scenario {self.name}: title is empty")
        bad = sorted(set(self.categories) - {"positive", "negative", "no_response", "repeat"})
        if bad:
            raise ValueError(f"scenario {self.name}: categories {bad} are not speech categories")
        for row, gestures in self.extra_gestures.items():
            unknown = [g for g in gestures if g not in GESTURES]
            if unknown:
                raise ValueError(f"scenario {self.name}: row {row}: gestures {unknown} unknown")

    def console_json(self) -> dict:
        """What a console shows of this scenario (JSON-ready)."""
        return {
            "name": self.name,
            "title": self.title,
            "aliases": list(self.aliases),
            "categories": dict(self.categories),
            "study": self.study_position is not None,
        }


_LOCK = threading.RLock()
_SPECS: dict[str, ScenarioSpec] = {}


def register(spec: ScenarioSpec, *, replace: bool = False) -> ScenarioSpec:
    """Add ``spec``; ValueError when its name or an alias is taken (unless ``replace``)."""
    with _LOCK:
        if spec.name in _SPECS and not replace:
            raise ValueError(f"scenario {spec.name!r} is already registered")
        taken = {a: s.name for s in _SPECS.values() if s.name != spec.name for a in aliases_of(s)}
        clash = sorted(a for a in aliases_of(spec) if a in taken)
        if clash:
            raise ValueError(
                f"scenario {spec.name!r}: alias {clash[0]!r} already names {taken[clash[0]]!r}"
            )
        _SPECS[spec.name] = spec
        return spec


def unregister(name: str) -> None:
    """Remove scenario ``name`` (no error when it is not registered)."""
    with _LOCK:
        _SPECS.pop(name, None)


def aliases_of(spec: ScenarioSpec) -> tuple[str, ...]:
    """Every lower-case name the operator may type for ``spec``: its name, then its aliases."""
    return (spec.name, *(a.strip().lower() for a in spec.aliases if a.strip()))


def specs() -> tuple[ScenarioSpec, ...]:
    """Every registered scenario: the study's in ``study_position`` order, then the rest by
    name."""
    with _LOCK:
        items = list(_SPECS.values())
    study = sorted((s for s in items if s.study_position is not None), key=_position)
    rest = sorted((s for s in items if s.study_position is None), key=lambda s: s.name)
    return (*study, *rest)


def _position(spec: ScenarioSpec) -> tuple[int, str]:
    return (spec.study_position or 0, spec.name)


def names() -> tuple[str, ...]:
    """The registered scenarios' names (order of :func:`specs`)."""
    return tuple(s.name for s in specs())


def study_scenarios() -> tuple[str, ...]:
    """The scenarios of a study session, in order: the default order and counterbalancing's."""
    return tuple(s.name for s in specs() if s.study_position is not None)


def find(name: str | None) -> ScenarioSpec | None:
    """The spec of ``name``, None when it is not registered."""
    with _LOCK:
        return _SPECS.get(name) if name else None


def get(name: str) -> ScenarioSpec:
    """The spec of ``name``; ValueError naming the registered scenarios when it is unknown."""
    spec = find(name)
    if spec is None:
        raise ValueError(f"scenario {name!r} is not one of {', '.join(names())}")
    return spec


def resolve(text: str) -> str | None:
    """The scenario an operator's word names (its name or an alias, any case), or None."""
    word = str(text).strip().lower()
    for spec in specs():
        if word in aliases_of(spec):
            return spec.name
    return None


def check_order(order) -> tuple[str, ...]:
    """``order`` as a tuple of distinct registered names; ValueError otherwise."""
    order = tuple(order)
    known = names()
    if not order or any(s not in known for s in order) or len(set(order)) != len(order):
        raise ValueError(f"scenario_order {list(order)} must be distinct names from {known}")
    return order


def make(name: str, ctx: ScenarioContext) -> Scenario:
    """A fresh scenario ``name`` built from ``ctx``."""
    scenario = get(name).make(ctx)
    if scenario.name != name:  # the name in messages is the scenario's own
        raise ValueError(f"scenario {name!r} builds a scenario named {scenario.name!r}")
    return scenario
