"""Counterbalanced assignment of behaviour-type order and scenario order (paper V.A).

Each participant meets the robot twice, once per behaviour type, and does every study scenario
(the registry's ``study_scenarios``: the robot tutor and the restaurant finder) in each session.
Half the participants meet the accessibility-aware robot first; the scenario order is
counterbalanced too, by rotation: with k scenarios the 2k conditions (type first x scenario
first) are taken in blocks of 2k participants (for the paper's two scenarios a 2x2 balanced Latin
square in blocks of four); with ``abba`` the second session reverses the scenario order, so that
a participant's scenario sequence is A B B A (practice effects cancel).

Pure: no bus, no clock. Deterministic given the participant index (and ``seed``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.behaviour.scenarios import registry


def _block(k: int) -> tuple[tuple[int, int], ...]:
    """Conditions in block order: (index of the behaviour type first, rotation of the scenarios);
    for k = 2: (1, 0), (0, 0), (1, 1), (0, 1)."""
    return tuple((t, r) for r in range(k) for t in (1, 0))


@dataclass(frozen=True)
class SessionPlan:
    """One session of one participant: the behaviour type and the order of the scenarios."""

    session: int
    behaviour_type: str
    scenario_order: tuple[str, ...]


@dataclass(frozen=True)
class Assignment:
    """Both sessions of participant ``participant_index`` (0-based)."""

    participant_index: int
    sessions: tuple[SessionPlan, SessionPlan]

    def session(self, number: int) -> SessionPlan:
        """The plan of session ``number`` (1 or 2)."""
        if number not in (1, 2):
            raise ValueError(f"session must be 1 or 2, not {number!r}")
        return self.sessions[number - 1]


def assign(participant_index: int, *, abba: bool = True, seed: int | None = None) -> Assignment:
    """The counterbalanced plan of participant ``participant_index`` (0-based).

    abba: reverse the scenario order in the second session (A B | B A).
    seed: if given, the order of the four conditions inside each block of four participants is
    shuffled with ``np.random.default_rng([seed, block])``; balance per block is kept.
    """
    if not isinstance(participant_index, (int, np.integer)) or participant_index < 0:
        raise ValueError(f"participant_index must be an integer >= 0, not {participant_index!r}")
    scenarios = registry.study_scenarios()
    if not scenarios:
        raise ValueError("no study scenario is registered")
    conditions = _block(len(scenarios))
    block, pos = divmod(int(participant_index), len(conditions))
    order = list(range(len(conditions)))
    if seed is not None:
        order = list(np.random.default_rng([int(seed), block]).permutation(len(conditions)))
    type_first, rotation = conditions[order[pos]]
    types = ("aware", "non_aware") if type_first == 1 else ("non_aware", "aware")
    first = scenarios[rotation:] + scenarios[:rotation]
    second = tuple(reversed(first)) if abba else first
    return Assignment(
        int(participant_index), (SessionPlan(1, types[0], first), SessionPlan(2, types[1], second))
    )


def plan(participant_index: int, session: int = 1, **kwargs) -> SessionPlan:
    """Shortcut: the :class:`SessionPlan` of one session of one participant."""
    return assign(participant_index, **kwargs).session(session)
