"""The demo's plan: the registered scenarios' wizard scripts in order, and a bad --scenarios."""

from __future__ import annotations

import json

from services.behaviour.scenarios import registry
from services.demo.main import demo_script, main


def test_the_default_plan_plays_each_study_scenario_script_once():
    plan = demo_script("aware")
    start = plan["steps"][0]["session_start"]
    assert start["scenario_order"] == list(registry.study_scenarios())
    assert start["behaviour_type"] == "aware"
    assert plan["steps"][-1] == {"stop": True}
    expected = []
    for name in registry.study_scenarios():
        steps = json.loads(registry.get(name).script.read_text())["steps"]
        expected += [s for s in steps if "session_start" not in s and "stop" not in s]
    assert plan["steps"][1:-1] == expected


def test_a_chosen_order_by_short_names(tmp_path, capsys):
    plan = demo_script("non_aware", scenarios=["restaurant_finder"])
    assert plan["steps"][0]["session_start"]["scenario_order"] == ["restaurant_finder"]
    out = tmp_path / "run"
    assert main(["--scenarios", "rt,nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'nope'" in err and "robot_tutor (rt, tutor)" in err
    assert not out.exists()  # refused before anything was written
