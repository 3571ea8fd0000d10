"""The transcript and the countdown arithmetic of the hub, without a bus (injected clock)."""

import pytest

from schemas.interaction import InteractionState
from services.wizard.console import parse_line
from services.wizard.hub import OperatorHub
from services.wizard.inputs import speech_input
from services.wizard.transcript import Transcript
from tests.wizard.robot_actions import robot_action

NOW = 1_700_000_000.0


def _action(n, text="Hello.", silence=False, reply=None):
    return robot_action(f"a{n}", text, reply=reply, silence=silence)


def test_transcript_orders_both_sides_and_skips_repeats():
    t = Transcript(maxlen=3)
    a = t.add_input(speech_input("s1", "italian food", None, operator_id="op", now=NOW), NOW)
    assert a["who"] == "participant" and a["text"] == "italian food" and a["seq"] == 1
    assert (
        t.add_input(speech_input("s1", "italian food", None, operator_id="op", now=NOW), NOW + 5)
        is None
    )  # a resend is the same line
    b = t.add_action(_action(1, "Italian it is.", reply="s1"), NOW + 1)
    assert b["who"] == "robot" and b["in_reply_to"] == "s1" and b["seq"] == 2
    assert t.add_action(_action(1, "Italian it is."), NOW + 2) is None
    assert t.add_action(_action(2, "", silence=True), NOW) is None  # the stop says nothing
    assert t.add_action(_action(3, ""), NOW) is None
    t.add_input(speech_input("s2", "", "positive", operator_id="op", now=NOW), NOW + 3)
    t.add_action(_action(4), NOW + 4)
    assert [ln["seq"] for ln in t.lines()] == [2, 3, 4] and len(t) == 3  # bounded, oldest out
    assert t.lines(1)[0]["text"] == "Hello."
    with pytest.raises(ValueError):
        Transcript(maxlen=0)


def test_countdown_uses_the_robots_clock_difference():
    clock = [NOW]
    hub = OperatorHub(
        publish_speech=lambda m: None, publish_operator=lambda m: None, clock=lambda: clock[0]
    )
    assert hub.timeout_left_s() is None
    events = []
    hub.add_listener(events.append)
    robot_now = NOW - 3600.0  # the robot's clock is an hour behind ours
    hub.on_state(
        InteractionState(status="running", time_s=robot_now, timeout_deadline_s=robot_now + 7.5)
    )
    assert events[-1]["timeout_left_s"] == pytest.approx(7.5)
    clock[0] += 2.0
    assert hub.timeout_left_s() == pytest.approx(5.5)
    assert hub.snapshot()["timeout_left_s"] == pytest.approx(5.5)
    clock[0] += 60.0
    assert hub.timeout_left_s() == 0.0  # due: never negative
    hub.on_state(InteractionState(status="running", time_s=robot_now, timeout_held=True))
    assert hub.timeout_left_s() is None and hub.snapshot()["state"]["timeout_held"]
    hub.on_state(
        InteractionState(status="paused", time_s=robot_now, timeout_deadline_s=robot_now + 5)
    )
    assert hub.timeout_left_s() is None


def test_hub_transcript_events_and_snapshot():
    hub = OperatorHub(
        publish_speech=lambda m: None, publish_operator=lambda m: None, clock=lambda: NOW
    )
    events = []
    hub.add_listener(events.append)
    hub.on_alive("behaviour", "x", True)
    rec = hub.speech("hello robot")
    kinds = [e["type"] for e in events if e["type"] in ("transcript", "input")]
    assert kinds == ["transcript", "input"]  # the line first, its status marks it after
    hub.on_action(_action(1, "Hello human.", reply=rec.input_id))
    snap = hub.snapshot()["transcript"]
    assert [(ln["who"], ln["text"]) for ln in snap] == [
        ("participant", "hello robot"),
        ("robot", "Hello human."),
    ]


def test_console_hold_commands_and_link_lines():
    from services.wizard.console import format_event

    assert parse_line("/hold").name == "timeout_hold"
    assert parse_line("/release").name == "timeout_release"
    assert (
        format_event({"type": "link", "link": {"up": False, "detail": "no answer in 1 s"}})
        == "LINK   robot link DOWN: no answer in 1 s"
    )
    assert format_event({"type": "link", "link": {"up": True}}) == "LINK   robot link up"
    held = {"id": "x-1", "status": "held", "summary": '"hi"', "reason": ""}
    assert format_event({"type": "input", "input": held}).startswith("HELD   x-1")
