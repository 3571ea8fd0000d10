"""A third scenario registered at run time reaches every part that names scenarios.

The colour quiz below exists only in this process: it is registered, used and removed by the
tests. The behaviour engine and its tables, the wizard's inputs, scripts and web console, the
demo's plan, counterbalancing and the study's scripted participant all take it from the
registry, so none of them needed a file changed (the first test checks that no file outside
this one names it).
"""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import pytest

from schemas.interaction import InteractionState, OperatorAction
from services.behaviour.behaviour_types import Renderer, response_row
from services.behaviour.engine import EngineConfig, InteractionEngine
from services.behaviour.events import OperatorEvent, SpeechEvent
from services.behaviour.responses import Judgement, normalise
from services.behaviour.scenarios import Scenario, ScenarioSpec, StageSpec, registry
from services.behaviour.service import BehaviourService, BehaviourSettings
from services.demo.main import demo_script
from services.runtime import ServiceThread, wait_until
from services.study.participant import right_answer
from services.wizard.console import scenario_help
from services.wizard.counterbalance import assign
from services.wizard.inputs import InputError, parse_scenario_order
from services.wizard.script import ScriptError, load_script

NAME = "colour_quiz"
ROOT = Path(__file__).resolve().parents[2]
COLOURS = {"red", "green", "blue", "yellow", "purple", "orange"}


class ColourQuiz(Scenario):
    """One question: the participant's favourite colour."""

    name = NAME

    def stages(self) -> tuple[StageSpec, ...]:
        return (StageSpec("colour", 1, self.max_tries_param), StageSpec("done", 0))

    def intro(self, name: str) -> str:
        return "I am Brian, and I would like to know about colours."

    def joke(self) -> str:
        return "Why was the blue paint sad? It had the blues!"

    def prompt(self) -> str:
        return "What is your favourite colour?"

    def judge(self, transcript: str) -> Judgement:
        said = sorted(set(normalise(transcript).split()) & COLOURS)
        if not said:
            return Judgement("negative", None, "no colour")
        return Judgement("positive", said[0], "a colour")

    def on_positive(self, j: Judgement) -> str:
        return f"{j.value.capitalize()} is a lovely colour."

    def on_negative(self, j: Judgement) -> str:
        return "Tell me a colour, like red or blue."

    def on_give_up(self, j: Judgement) -> str:
        return "Mine is green."

    def closing(self) -> str:
        return "Thank you for telling me."


def _script(path: Path) -> Path:
    steps = [
        {
            "session_start": {
                "participant_id": "C01",
                "participant_name": "Kim",
                "behaviour_type": "aware",
                "scenario_order": [NAME],
            }
        },
        {"say": "a car", "after_s": 0.2, "note": "no colour: help"},
        {"say": "blue, I think", "after_s": 0.2},
        {"stop": True},
    ]
    path.write_text(json.dumps({"step_timeout_s": 20, "steps": steps}))
    return path


@pytest.fixture
def colour_quiz(tmp_path):
    spec = ScenarioSpec(
        name=NAME,
        title="Colour Quiz",
        make=lambda ctx: ColourQuiz(rng=ctx.rng, rounds=ctx.rounds, max_tries=ctx.max_tries),
        aliases=("cq",),
        categories={"positive": "a colour", "negative": "anything else"},
        extra_gestures={"VII.IV.positive": ("clap",)},
        script=_script(tmp_path / "colour_quiz.json"),
        study_position=3,
        answer=lambda scenario: "purple",
    )
    registry.register(spec)
    yield spec
    registry.unregister(NAME)


def _play(engine: InteractionEngine, plan: dict) -> list:
    """The plan's steps through the engine (speech and operator events); the actions."""
    actions, t = [], 0.0
    for n, step in enumerate(plan["steps"]):
        t += 1.0
        if "session_start" in step:
            s = step["session_start"]
            ev = OperatorEvent(
                t,
                f"op{n}",
                "session_start",
                participant_id=s["participant_id"],
                participant_name=s["participant_name"],
                behaviour_type=s["behaviour_type"],
                scenario_order=tuple(s["scenario_order"]),
            )
        elif "say" in step:
            ev = SpeechEvent(t, f"sp{n}", step["say"])
        else:
            continue
        actions += engine.handle(ev).actions
    return actions


def test_no_file_names_the_scenario_and_every_list_has_it(colour_quiz):
    named = [
        p
        for folder in ("services", "schemas", "docs")
        for p in (ROOT / folder).rglob("*")
        if p.is_file() and p.suffix in {".py", ".js", ".html", ".md", ".json", ".toml"}
        if NAME in p.read_text(encoding="utf-8", errors="replace")
    ]
    assert named == []
    assert registry.names() == ("robot_tutor", "restaurant_finder", NAME)
    assert registry.study_scenarios() == ("robot_tutor", "restaurant_finder", NAME)
    with pytest.raises(ValueError, match="already registered"):
        registry.register(colour_quiz)
    with pytest.raises(ValueError, match="alias 'cq' already names"):
        registry.register(
            ScenarioSpec(name="other_quiz", title="Other", make=None, aliases=("CQ",))
        )


def test_the_engine_runs_it_with_its_gestures(colour_quiz):
    engine = InteractionEngine(EngineConfig(scenario_order=(NAME,)))
    actions = _play(engine, demo_script("aware", scenarios=[NAME]))
    said = [a.utterance for a in actions]
    assert any("What is your favourite colour?" in u for u in said)
    assert any("Tell me a colour" in u for u in said)  # the negative got the scenario's help
    assert any("Blue is a lovely colour." in u for u in said)
    assert actions[-1].rule == "goodbye.aware" and "Thank you for telling me." in said[-1]
    assert {a.scenario for a in actions} == {NAME}
    assert engine.snapshot()["status"] == "finished"
    # level IV: the row's nod plus the clap this scenario adds (extra_gestures)
    row = response_row("aware", "positive", "IV")
    action = Renderer("aware").render(
        row, action_id="x", time_s=0.0, level="IV", scenario=NAME, stage="colour"
    )
    assert action.gestures == ["nod", "clap"]
    other = Renderer("aware").render(
        row, action_id="y", time_s=0.0, level="IV", scenario="restaurant_finder", stage="food"
    )
    assert other.gestures == ["nod"]


def test_wizard_inputs_scripts_demo_counterbalancing_and_study(colour_quiz, tmp_path):
    assert parse_scenario_order("rt,CQ") == ["robot_tutor", NAME]
    assert "Colour Quiz" in scenario_help() and f"{NAME}, cq" in scenario_help()
    assert parse_scenario_order([NAME]) == [NAME]
    with pytest.raises(InputError, match=r"colour_quiz \(cq\)"):
        parse_scenario_order("rt,nope")
    plan = demo_script("non_aware", scenarios=("restaurant_finder", NAME))
    assert plan["steps"][0]["session_start"]["scenario_order"] == ["restaurant_finder", NAME]
    assert {"say": "blue, I think", "after_s": 0.2} in plan["steps"]
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    assert load_script(path).steps[0].session_start.scenario_order == ["restaurant_finder", NAME]
    path.write_text(
        json.dumps({"steps": [{**plan["steps"][0]}, {"stop": True}]}).replace(NAME, "x_quiz")
    )
    with pytest.raises(ScriptError, match="x_quiz"):
        load_script(path)
    # counterbalancing rotates the three study scenarios: each first for 2 of 6 participants
    firsts = [assign(i).session(1).scenario_order[0] for i in range(6)]
    assert sorted(firsts) == sorted(2 * registry.study_scenarios())
    assert all(len(assign(i).session(2).scenario_order) == 3 for i in range(6))
    # the study's scripted participant answers it through the registry
    sc = registry.make(NAME, registry.ScenarioContext(rng=random.Random(0)))
    assert right_answer(sc) == "purple"


def test_a_bus_run_of_its_demo_plan(colour_quiz, router, make_wizard, tmp_path):
    """The behaviour service and the scripted participant, in this process, on a real router."""
    settings = BehaviourSettings(
        connect=[router.endpoint],
        health_period_s=0.5,
        log_dir=tmp_path / "logs",
        tts=False,
        console=False,
        tick_period_s=0.05,
        scenario_order=[NAME],
    )
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(demo_script("aware", scenarios=[NAME])))
    with ServiceThread(BehaviourService(settings)):
        wiz = make_wizard(script=plan, audio=False, exit_after_script=False)
        assert wait_until(lambda: wiz.script_result is not None, 60)
        assert wiz.script_result.ok, wiz.script_result.steps
        said = [a.utterance for a in wiz.hub.actions]
        assert any("Blue is a lovely colour." in u for u in said)
        assert wiz.hub.state is not None and wiz.hub.state.status in ("finished", "stopped")


def test_the_web_console_offers_it_and_starts_it(colour_quiz, behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    page.goto(wiz.web.token_url("operator"))
    page.wait_for_selector("#conn.ok", timeout=10000)
    options = page.eval_on_selector_all(
        "#order option", "os => os.map(o => [o.value, o.textContent])"
    )
    assert [v for v, _ in options] == [
        f"robot_tutor,restaurant_finder,{NAME}",
        f"restaurant_finder,{NAME},robot_tutor",
        f"{NAME},robot_tutor,restaurant_finder",
        "robot_tutor",
        "restaurant_finder",
        NAME,
    ]
    assert options[-1][1] == "Colour Quiz only"
    page.select_option("#order", NAME)
    page.fill("#pid", "C02")
    page.click("#start")
    assert wait_until(lambda: [o.action for o in probe.operator] == ["session_start"], 10)
    start: OperatorAction = probe.operator[0]
    assert start.scenario_order == [NAME] and start.participant_id == "C02"
    # the category buttons say what a response means in the running scenario (registry data)
    page.wait_for_function(  # the stand-in behaviour reports the tutor
        "document.getElementById('cat-meaning').textContent.includes('a correct answer')"
    )
    wiz.hub.on_state(
        InteractionState(status="running", scenario=NAME, stage="colour", time_s=time.time())
    )
    page.wait_for_function(
        "document.getElementById('cat-meaning').textContent.startsWith('Colour Quiz')"
    )
    assert page.get_attribute('button[data-cat="positive"]', "title") == "a colour"
    assert page.get_attribute('button[data-cat="negative"]', "title") == "anything else"
    assert page.js_errors == []
