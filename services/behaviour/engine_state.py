"""The interaction engine's data: its configuration, one session's state, an event's outcome.

Kept apart from the state machine (engine.py) so that the machine reads as its transitions.
"""

from __future__ import annotations

import random
import re
from dataclasses import dataclass, field
from typing import Sequence

from schemas.interaction import RobotAction
from schemas.vocab import BEHAVIOUR_TYPES, METHODS

from .behaviour_types import Renderer
from .events import Event
from .scenarios import Scenario, registry

PARTICIPANT_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
ACTIVE = ("running", "paused", "emergency_stopped")


@dataclass(frozen=True)
class EngineConfig:
    """Tuning of the interaction (keyword-only in the settings; all durations in s)."""

    timeout_s: float = 10.0
    rounds: int = 3
    max_tries: int = 3
    max_suggestions: int = 6
    level_methods: tuple[str, ...] = ("multimodal",)
    behaviour_type: str = "aware"
    #: Default: the study's scenarios, in the registry's order.
    scenario_order: tuple[str, ...] = field(default_factory=registry.study_scenarios)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {self.timeout_s}")
        if self.behaviour_type not in BEHAVIOUR_TYPES:
            raise ValueError(f"behaviour_type {self.behaviour_type!r} not in {BEHAVIOUR_TYPES}")
        bad = [m for m in self.level_methods if m not in METHODS]
        if bad:
            raise ValueError(f"level_methods {bad} not in {METHODS}")
        _check_order(self.scenario_order)


def _check_order(order: Sequence[str]) -> None:
    registry.check_order(order)


@dataclass
class Outcome:
    """What one event did: actions to publish, notes to log, session boundaries."""

    actions: list[RobotAction] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    started: bool = False
    ended: str | None = None  # reason the session ended during this event
    ended_before_start: str | None = None  # a superseded session (ended before ``started``)


@dataclass
class _Session:
    participant_id: str
    name: str
    behaviour_type: str
    order: tuple[str, ...]
    tag: str
    rng: random.Random
    renderer: Renderer
    status: str = "running"
    index: int = 0
    scenario: Scenario | None = None
    level: str | None = None
    last_statement: str = ""
    deadline: float | None = None
    held: bool = False  # the operator holds the no-response timeout
    n_actions: int = 0
    history: list[Event] = field(default_factory=list)
    changes: list[int] = field(default_factory=list)  # history indices of speech/timeouts
