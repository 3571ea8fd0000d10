"""Full runs of both scenarios with both behaviour types through the bus: operator and speech
inputs and level messages in, robot actions out, ending in the final state with the log complete."""

from __future__ import annotations

import time

import pytest
from behaviour_helpers import correct_answer
from test_behaviour_service import Client, _settings

from schemas import topics
from schemas.interaction import OperatorAction, SpeechInput
from schemas.nisa import AccessibilityLevel, PoseComponents
from services.behaviour.service import BehaviourService
from services.behaviour.session_log import read_records
from services.runtime import ServiceSettings, ServiceThread, wait_until

COMPONENTS = PoseComponents(
    lower_trunk="T",
    upper_trunk="T",
    lean="upright",
    arms="N",
    lower_trunk_angle_deg=1.0,
    upper_trunk_angle_deg=2.0,
    lean_toward_deg=0.0,
    lean_side_deg=0.0,
    arms_offset_m=0.0,
)


@pytest.mark.parametrize("btype", ["aware", "non_aware"])
@pytest.mark.parametrize("scenario", ["robot_tutor", "restaurant_finder"])
def test_full_run_through_the_bus(router, tmp_path, btype, scenario):
    client = Client(ServiceSettings(connect=[router.endpoint]))
    client.open()
    level_pub = client.bus.publisher(topics.LEVEL)
    svc = BehaviourService(_settings(router, tmp_path, timeout_s=60.0))
    try:
        with ServiceThread(svc):
            assert client.bus.wait_for_subscribers(client.operator, timeout=5)
            level_pub.put(
                AccessibilityLevel(
                    level="IV",
                    finer=11,
                    components=COMPONENTS,
                    method="multimodal",
                    pose_id=0,
                    start_frame=0,
                    stream_time_s=1.0,
                    capture_time_s=time.time(),
                )
            )
            client.operator.put(
                OperatorAction(
                    action_id="start",
                    action="session_start",
                    participant_id="B07",
                    participant_name="Kim",
                    behaviour_type=btype,
                    scenario_order=[scenario],
                    sent_time_s=time.time(),
                )
            )
            assert wait_until(lambda: any(s.last_input_id == "start" for s in client.states), 5)
            for n in range(80):
                engine = svc.core.engine
                if engine.s is None or engine.s.status != "running":
                    break
                answer = correct_answer(engine.s.scenario)
                iid = f"s{n}"
                client.speech.put(
                    SpeechInput(input_id=iid, transcript=answer, sent_time_s=time.time())
                )
                assert wait_until(lambda: any(s.last_input_id == iid for s in client.states), 5)
            assert wait_until(lambda: client.states[-1].status == "finished", 5), client.states[-1]
    finally:
        client.close()
    rules = [a.rule for a in client.actions]
    if btype == "aware":
        assert "greeting.aware" in rules and "VII.IV.positive" in rules
        assert any("clap" in a.gestures or "nod" in a.gestures for a in client.actions)
        assert rules[-1] == "goodbye.aware"
    else:
        assert "greeting.non_aware" in rules and "VI.positive" in rules
        assert all(a.face == "neutral" for a in client.actions)
        assert rules[-1] == "goodbye.non_aware"
    records, bad = read_records(tmp_path / "logs" / "B07.jsonl")
    assert bad == 0
    inputs = [r for r in records if r["type"] == "input"]
    outputs = [r for r in records if r["type"] == "output"]
    assert {r["event"]["kind"] for r in inputs} >= {"operator", "speech"}
    assert len(outputs) == len(client.actions)
    assert records[-1]["type"] == "session_end"
