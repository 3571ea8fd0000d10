"""Counterbalancing: half aware first, scenario order balanced, ABBA, deterministic."""

from collections import Counter

import pytest

from schemas.vocab import BEHAVIOUR_TYPES
from services.behaviour.scenarios import registry
from services.wizard.counterbalance import assign, plan

SCENARIOS = registry.study_scenarios()


@pytest.mark.parametrize("k", [1, 3, 6])
@pytest.mark.parametrize("seed", [None, 7])
def test_balanced_over_4k_participants(k, seed):
    plans = [assign(i, seed=seed) for i in range(4 * k)]
    first_type = Counter(a.sessions[0].behaviour_type for a in plans)
    first_scenario = Counter(a.sessions[0].scenario_order[0] for a in plans)
    cells = Counter((a.sessions[0].behaviour_type, a.sessions[0].scenario_order[0]) for a in plans)
    assert first_type == {t: 2 * k for t in BEHAVIOUR_TYPES}
    assert first_scenario == {s: 2 * k for s in SCENARIOS}
    assert set(cells.values()) == {k} and len(cells) == 4
    # every (type, scenario) pair is met first equally often across the two sessions
    for pos in (0, 1):
        firsts = Counter(
            (a.sessions[s].behaviour_type, a.sessions[s].scenario_order[pos])
            for a in plans
            for s in (0, 1)
        )
        assert set(firsts.values()) == {2 * k}


def test_each_participant_meets_both_types_and_abba():
    for i in range(12):
        a = assign(i)
        s1, s2 = a.sessions
        assert {s1.behaviour_type, s2.behaviour_type} == set(BEHAVIOUR_TYPES)
        assert sorted(s1.scenario_order) == sorted(SCENARIOS)
        assert s2.scenario_order == tuple(reversed(s1.scenario_order))
        assert assign(i, abba=False).sessions[1].scenario_order == s1.scenario_order


def test_deterministic_and_seed_changes_order():
    assert [assign(i) for i in range(8)] == [assign(i) for i in range(8)]
    assert [assign(i, seed=3) for i in range(8)] == [assign(i, seed=3) for i in range(8)]
    orders = {tuple(assign(i, seed=s).sessions[0] for i in range(4)) for s in range(10)}
    assert len(orders) > 1
    assert plan(5, 2) == assign(5).sessions[1]


@pytest.mark.parametrize("bad", [-1, 1.5, "3"])
def test_bad_index(bad):
    with pytest.raises(ValueError, match="participant_index"):
        assign(bad)


def test_bad_session():
    with pytest.raises(ValueError, match="session"):
        plan(0, 3)
