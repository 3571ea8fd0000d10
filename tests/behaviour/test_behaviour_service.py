"""The behaviour service on a real in-process router: inputs in, actions and state out, logged."""

from __future__ import annotations

import time

import pytest

from schemas import topics
from schemas.interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from services.behaviour.service import BehaviourService, BehaviourSettings
from services.behaviour.session_log import read_records
from services.runtime import Service, ServiceSettings, ServiceThread, wait_until
from services.runtime.settings import SettingsError, load_settings


class Client(Service):
    """Test client: publishes the wizard's inputs, records the behaviour's outputs."""

    name = "probe"

    def setup(self) -> None:
        self.actions: list[RobotAction] = []
        self.states: list[InteractionState] = []
        self.bus.subscribe(topics.ROBOT_ACTION, self.actions.append)
        self.bus.subscribe(topics.INTERACTION_STATE, self.states.append)
        self.speech = self.bus.publisher(topics.SPEECH)
        self.operator = self.bus.publisher(topics.OPERATOR)


def _settings(router, tmp_path, **kw):
    return BehaviourSettings(
        connect=[router.endpoint],
        health_period_s=0.5,
        log_dir=tmp_path / "logs",
        tts=False,
        console=False,
        tick_period_s=0.05,
        **kw,
    )


def test_service_round_trip(router, tmp_path):
    client = Client(ServiceSettings(connect=[router.endpoint]))
    client.open()
    try:
        with ServiceThread(BehaviourService(_settings(router, tmp_path, timeout_s=0.3))):
            assert client.bus.wait_for_subscribers(client.operator, timeout=5)
            client.operator.put(
                OperatorAction(
                    action_id="op1",
                    action="session_start",
                    participant_id="P20",
                    participant_name="Ada",
                    behaviour_type="non_aware",
                    scenario_order=["restaurant_finder"],
                    sent_time_s=time.time(),
                )
            )
            assert wait_until(
                lambda: any(a.rule == "greeting.non_aware" for a in client.actions), 5
            )
            assert wait_until(lambda: any(s.last_input_id == "op1" for s in client.states), 5)
            client.speech.put(SpeechInput(input_id="s1", transcript="yes", sent_time_s=time.time()))
            assert wait_until(lambda: any(a.in_reply_to == "s1" for a in client.actions), 5)
            # stay silent: the 0.3 s timeout (plus speaking time) fires from the tick timer
            assert wait_until(lambda: any(a.rule == "VI.no_response" for a in client.actions), 30)
            assert client.states[-1].status == "running"
            assert client.states[-1].scenario == "restaurant_finder"
    finally:
        client.close()
    records, bad = read_records(tmp_path / "logs" / "P20.jsonl")
    assert bad == 0
    kinds = [r["event"]["kind"] for r in records if r["type"] == "input"]
    assert kinds[:2] == ["operator", "speech"] and "timeout" in kinds


def test_bad_restaurants_setting_is_one_line(tmp_path):
    bad = tmp_path / "r.json"
    bad.write_text('[{"name": "x"}]')
    with pytest.raises(SettingsError) as exc:
        load_settings(BehaviourSettings, "behaviour", ["--restaurants", str(bad)])
    assert "\n" not in str(exc.value) and "restaurants" in str(exc.value)


def test_unknown_scenario_in_the_order_setting_is_one_line():
    with pytest.raises(SettingsError) as exc:
        load_settings(BehaviourSettings, "behaviour", ["--scenario-order", "robot_tutor", "x"])
    msg = str(exc.value)
    assert "\n" not in msg and "scenario_order" in msg and "restaurant_finder" in msg
