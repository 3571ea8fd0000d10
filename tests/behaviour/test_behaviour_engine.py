"""Operator actions, the injected-time timeout and bad inputs: defined, logged, never stuck."""

from __future__ import annotations

import pytest
from behaviour_helpers import Driver, make_controller

from services.behaviour.engine import EngineConfig
from services.behaviour.events import LevelEvent, SpeechEvent


def _notes(c):
    from services.behaviour.session_log import read_records

    out = []
    for p in (c.log_dir).glob("*.jsonl"):
        out += [r["text"] for r in read_records(p)[0] if r["type"] == "note"]
    return out


def test_timeout_uses_injected_time(driver):
    driver.start(order=("robot_tutor",))
    deadline = driver.c.engine.deadline
    t0 = driver.clock.now()
    assert deadline - t0 >= 10.0  # the 10 s start after the robot's speech
    assert driver.c.tick(deadline - 0.01) == []
    out = driver.c.tick(deadline)
    assert len(out) == 1 and out[0].rule == "VII.none.no_response"
    assert driver.c.engine.deadline > deadline  # re-armed after the offer to repeat
    assert driver.c.tick(deadline + 0.5) == []


def test_custom_timeout(tmp_path):
    d = Driver(make_controller(tmp_path, timeout_s=3.0))
    d.start(order=("robot_tutor",))
    acts = d.actions
    speech = sum(60 * len(a.utterance.split()) / a.voice_rate_wpm for a in acts)
    assert d.c.engine.deadline == pytest.approx(d.clock.now() + speech + 3.0)


def test_pause_resume_and_emergency_stop(driver):
    driver.start(order=("robot_tutor",))
    driver.op("pause")
    assert driver.c.engine.deadline is None and driver.c.tick(driver.clock.now() + 1e4) == []
    assert driver.say("yes") == []
    assert driver.c.engine.s.scenario.stage == "greeting"  # ignored while paused
    out = driver.op("resume")
    assert out[0].rule == "resume.aware" and "ready to start" in out[0].utterance
    out = driver.op("emergency_stop")
    assert len(out) == 1 and out[0].silence and out[0].utterance == "" and out[0].rule == "silence"
    assert driver.say("yes") == [] and driver.op("say", text="hello") == []
    assert driver.c.tick(driver.clock.now() + 1e4) == []
    assert driver.c.state().status == "emergency_stopped"
    out = driver.op("resume")
    assert out and out[0].utterance
    assert driver.say("yes")[-1].stage == "double_letter"


def test_emergency_stop_without_session_still_silences(driver):
    out = driver.op("emergency_stop")
    assert out and out[0].silence


def test_stop_ends_with_goodbye_and_later_speech_is_logged(driver):
    driver.start(order=("robot_tutor",))
    out = driver.op("stop")
    assert out[-1].rule == "goodbye.aware"
    assert driver.c.state().status == "stopped"
    assert driver.say("hello?") == []
    assert any("no active session" in n for n in _notes(driver.c))


def test_say_and_marker(driver):
    driver.start(order=("restaurant_finder",))
    driver.level("I")
    out = driver.op("say", text="Please take a seat.")
    assert out[0].rule == "say.aware" and out[0].utterance == "Please take a seat."
    assert out[0].valence == "negative"  # the current valence
    assert driver.op("marker", text="participant coughed") == []
    assert any("participant coughed" in n for n in _notes(driver.c))
    out = driver.op("say", text="Voice test.")  # outside a session too (the wizard's voice test)
    assert out[0].utterance == "Voice test."


def test_repeat_category_and_spoken_repeat(driver):
    driver.start(order=("robot_tutor",))
    last = driver.actions[-1].utterance
    out = driver.say("", category="repeat")
    assert out[0].rule == "repeat.aware" and out[0].utterance == last
    out = driver.say("sorry, could you say that again?")
    assert out[0].utterance == last
    assert driver.c.engine.s.scenario.stage == "greeting"


def test_undo_rolls_back_the_last_speech(driver):
    driver.start(order=("robot_tutor",))
    driver.say("yes")
    driver.say("apples and oranges", input_id="good")
    before = driver.c.engine.snapshot()
    driver.say("cat and dog", category="positive", input_id="oops")  # operator mistake
    assert driver.c.engine.s.scenario.round == 2
    driver.level("IV")  # a level after the speech does not block the undo
    out = driver.op("undo", target_id="oops")
    after = driver.c.engine.snapshot()
    assert out[0].rule == "undo.aware"
    for k in ("scenario", "stage", "round", "tries"):
        assert after[k] == before[k]
    assert after["level"] == "IV"
    # the same speech id sent again is still a duplicate
    assert driver.say("cat and dog", input_id="oops") == []
    # a later input blocks undoing an earlier one
    driver.say("book and pen", input_id="later")
    assert driver.op("undo", target_id="good") == []
    assert any("undo refused" in n for n in _notes(driver.c))


def test_undo_after_timeout_is_refused(driver):
    driver.start(order=("robot_tutor",))
    driver.say("yes", input_id="s-yes")
    driver.silence()
    snap = driver.c.engine.snapshot()
    assert driver.op("undo") == []
    assert driver.c.engine.snapshot()["tries"] == snap["tries"]


def test_duplicate_inputs_are_ignored(driver):
    driver.start(order=("robot_tutor",), input_id="start-1")
    assert driver.say("yes", input_id="x1")
    assert driver.say("yes", input_id="x1") == []
    assert driver.start(order=("robot_tutor",), input_id="start-1") == []
    assert driver.c.state().last_input_id == "start-1"  # acknowledged again
    assert sum("duplicate" in n for n in _notes(driver.c)) == 2


def test_speech_before_session(driver):
    assert driver.say("hello robot") == []
    assert driver.c.state().status == "idle"
    assert any("no active session" in n for n in _notes(driver.c))


@pytest.mark.parametrize("text", ["", "   ", "...", "?!", "um", "hmm"])
def test_blank_transcripts_are_ignored(driver, text):
    driver.start(order=("robot_tutor",))
    deadline = driver.c.engine.deadline
    assert driver.say(text) == []
    assert driver.c.engine.deadline == deadline  # the timeout keeps running


def test_garbled_transcript_is_negative(driver):
    driver.start(order=("restaurant_finder",))
    driver.say("yes")
    out = driver.say("xq zzv ggrk")
    assert out[-1].rule.endswith("negative") and "not familiar" in out[-1].utterance


def test_levels_from_unknown_or_unused_methods(driver):
    driver.start(order=("robot_tutor",))
    driver.c.handle(LevelEvent(driver.clock.advance(1), "IV", "telepathy"))
    driver.c.handle(LevelEvent(driver.clock.advance(1), "IV", "skeleton"))
    driver.c.handle(LevelEvent(driver.clock.advance(1), "V", "multimodal"))
    assert driver.c.engine.s.level is None
    notes = _notes(driver.c)
    assert any("unknown method" in n for n in notes) and any("not used" in n for n in notes)
    assert any("unknown level" in n for n in notes)


def test_skeleton_method_can_be_selected(tmp_path):
    d = Driver(make_controller(tmp_path, level_methods=("skeleton",)))
    d.start(order=("robot_tutor",))
    d.level("II", method="skeleton")
    assert d.c.engine.s.level == "II"


def test_wizard_restart_reattaches(driver):
    driver.start("P07", order=("robot_tutor",))
    driver.say("yes")
    snap = driver.c.engine.snapshot()
    assert driver.start("P07", order=("robot_tutor",)) == []  # the wizard restarted
    assert driver.c.engine.snapshot() == snap
    assert any("reattached" in n for n in _notes(driver.c))


def test_new_participant_supersedes(driver):
    driver.start("P07", order=("robot_tutor",))
    out = driver.start("P08", order=("restaurant_finder",))
    assert out and driver.c.engine.s.participant_id == "P08"
    from services.behaviour.session_log import read_records

    old = read_records(driver.c.log_dir / "P07.jsonl")[0]
    assert old[-1]["type"] == "session_end" and old[-1]["reason"] == "superseded"


@pytest.mark.parametrize("pid", ["", "../etc", "has space", "x" * 80, "-lead"])
def test_bad_participant_id_refused(driver, pid):
    assert driver.start(pid) == []
    assert driver.c.state().status == "idle"
    assert not list(driver.c.log_dir.glob("*etc*"))


def test_bad_category_falls_back_to_auto(driver):
    driver.start(order=("robot_tutor",))
    out = driver.c.handle(SpeechEvent(driver.clock.advance(1), "zz", "yes", "maybe"))
    assert out[-1].rule == "VII.none.positive"


def test_config_validation():
    with pytest.raises(ValueError, match="timeout_s"):
        EngineConfig(timeout_s=0)
    with pytest.raises(ValueError, match="behaviour_type"):
        EngineConfig(behaviour_type="grumpy")
    with pytest.raises(ValueError, match="scenario_order"):
        EngineConfig(scenario_order=("robot_tutor", "robot_tutor"))


def test_level_before_start_is_carried(tmp_path):
    from schemas.interaction import OperatorAction
    from schemas.nisa import AccessibilityLevel, PoseComponents

    c = make_controller(tmp_path)
    comp = PoseComponents(
        lower_trunk="T",
        upper_trunk="T",
        lean="upright",
        arms="T",
        lower_trunk_angle_deg=0,
        upper_trunk_angle_deg=0,
        lean_toward_deg=0,
        lean_side_deg=0,
        arms_offset_m=0,
    )
    c.on_level(
        AccessibilityLevel(
            level="IV",
            finer=12,
            components=comp,
            method="multimodal",
            pose_id=1,
            start_frame=0,
            stream_time_s=0,
            capture_time_s=1,
        )
    )
    c.on_operator(
        OperatorAction(
            action_id="a1",
            action="session_start",
            participant_id="P02",
            scenario_order=["robot_tutor"],
            sent_time_s=1,
        )
    )
    assert c.engine.s.level == "IV"
    c.close()


def test_operator_holds_and_releases_the_timeout(driver, tmp_path):
    driver.start(order=("robot_tutor",))
    assert driver.c.state().timeout_deadline_s == driver.c.engine.deadline is not None
    assert driver.op("timeout_hold") == []
    state = driver.c.state()
    assert state.timeout_held and state.timeout_deadline_s is None
    assert driver.c.tick(driver.clock.now() + 1e4) == []  # held: the timeout never fires
    out = driver.op("say", text="Take your time.")  # the robot speaks: still held
    assert out and driver.c.engine.deadline is None
    driver.op("pause")
    driver.op("resume")
    assert driver.c.engine.deadline is None and driver.c.state().timeout_held
    assert driver.op("timeout_hold") == [] and driver.c.engine.deadline is None  # no-op
    released_at = driver.clock.now() + 1.0
    assert driver.op("timeout_release") == []
    assert driver.c.engine.deadline == pytest.approx(released_at + 10.0)  # a whole timeout
    state = driver.c.state()
    assert not state.timeout_held and state.timeout_deadline_s == driver.c.engine.deadline
    assert driver.c.tick(released_at + 9.9) == []
    assert driver.c.tick(released_at + 10.0)[0].rule == "VII.none.no_response"
    notes = _notes(driver.c)
    assert "no-response timeout held" in notes and "no-response timeout released" in notes
    assert "timeout already held" in notes
    # the hold is an input like any other: replaying the log rebuilds it
    driver.op("timeout_hold")
    again = make_controller(tmp_path / "again", clock=driver.clock)
    again.log_dir = driver.c.log_dir
    again.resume_latest()
    assert again.engine.s.held and again.engine.deadline is None


def test_hold_without_a_session_is_ignored(driver):
    assert driver.op("timeout_hold") == []
    assert not driver.c.state().timeout_held
    assert any("timeout_hold ignored: no active session" in n for n in _notes(driver.c))
