"""Session log: completeness, fsync per record, resume after a crash (truncated line too)."""

from __future__ import annotations

import json

import pytest
from behaviour_helpers import Driver, correct_answer, make_controller

from services.behaviour import session_log
from services.behaviour.controller import BehaviourController
from services.behaviour.events import FakeClock
from services.behaviour.session_log import (
    SessionLog,
    SessionLogError,
    participant_log_path,
    read_records,
)


def _script(d: Driver, n_answers: int) -> None:
    for i in range(n_answers):
        if i == 2:
            d.level("II")
        if i == 4:
            d.silence()
        if i == 5:
            d.op("pause")
            d.op("resume")
        d.say(correct_answer(d.scenario))


def test_log_is_complete(tmp_path):
    d = Driver(make_controller(tmp_path))
    d.start("P03", order=("robot_tutor", "restaurant_finder"), behaviour_type="aware")
    _script(d, 8)
    d.op("marker", text="end of test")
    records, bad = read_records(tmp_path / "logs" / "P03.jsonl")
    assert bad == 0
    assert records[0]["type"] == "session" and records[0]["participant_id"] == "P03"
    assert [r["seq"] for r in records] == list(range(len(records)))
    inputs = [r for r in records if r["type"] == "input"]
    outputs = [r for r in records if r["type"] == "output"]
    # start + 8 speech + 1 level + 1 timeout + pause + resume + marker
    assert len(inputs) == 14
    assert {r["event"]["kind"] for r in inputs} == {"operator", "speech", "level", "timeout"}
    assert [r["action"]["action_id"] for r in outputs] == [a.action_id for a in d.actions]
    for r in records[1:]:
        assert r["behaviour_type"] == "aware"
        assert r["scenario_order"] == ["robot_tutor", "restaurant_finder"]
        assert isinstance(r["t"], float)
    d.c.close()


def test_fsync_per_record(tmp_path, monkeypatch):
    calls = []
    real = session_log.os.fsync
    monkeypatch.setattr(session_log.os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    d = Driver(make_controller(tmp_path))
    d.say("before the session")
    d.start("P04", order=("robot_tutor",))
    _script(d, 5)
    d.c.close()
    lines = sum(len(p.read_bytes().splitlines()) for p in (tmp_path / "logs").glob("*.jsonl"))
    assert len(calls) == lines and lines > 20


def test_name_never_in_file_names(tmp_path):
    d = Driver(make_controller(tmp_path))
    d.start("P05", name="Zelda Quux", order=("robot_tutor",))
    d.op("stop")
    names = [p.name for p in (tmp_path / "logs").iterdir()]
    assert "P05.jsonl" in names and not any("Zelda" in n or "Quux" in n for n in names)
    with pytest.raises(SessionLogError):
        participant_log_path(tmp_path, "../x")


def _core(snap: dict) -> dict:
    return {k: v for k, v in snap.items() if k != "actions"}


def _crash(c: BehaviourController) -> None:
    """Simulate a crash: file handles vanish without a session_end record."""
    if c._log is not None:
        c._log._f.close()
    c._service_log._f.close()


@pytest.mark.parametrize("truncate", [False, True])
@pytest.mark.parametrize(
    "order", [("robot_tutor", "restaurant_finder"), ("restaurant_finder", "robot_tutor")]
)
def test_resume_after_crash(tmp_path, truncate, order):
    # reference: one uninterrupted run
    ref = Driver(make_controller(tmp_path / "ref", clock=FakeClock(5000.0)))
    ref.start("P06", order=order)
    _script(ref, 9)
    ref_mid = ref.c.engine.snapshot()
    ref_rest_start = len(ref.actions)
    _script(ref, 6)
    ref_rest = [a.utterance for a in ref.actions[ref_rest_start:]]

    clock = FakeClock(5000.0)
    a = Driver(make_controller(tmp_path / "run", clock=clock))
    a.start("P06", order=order)
    _script(a, 9)
    mid = a.c.engine.snapshot()
    assert mid == ref_mid
    _crash(a.c)
    path = tmp_path / "run" / "logs" / "P06.jsonl"
    if truncate:
        with open(path, "ab") as f:
            f.write(b'{"seq": 999, "type": "input", "t": 1.0, "event": {"kind": "spe')

    b = Driver(make_controller(tmp_path / "run", clock=clock))
    b.n = a.n
    rebuilt = b.c.engine  # replaced by the resumed engine
    restart = b.c.resume_latest()
    assert b.c.engine is not rebuilt
    assert _core(b.c.engine.snapshot()) == _core(mid)
    assert b.c.engine.snapshot()["actions"] == mid["actions"] + 1  # the restart's repeat
    assert restart and restart[0].rule == "resume.aware"
    assert restart[0].utterance.endswith(a.actions[-1].utterance)
    _script(b, 6)
    assert [x.utterance for x in b.actions] == ref_rest
    assert _core(b.c.engine.snapshot()) == _core(ref.c.engine.snapshot())
    records, bad = read_records(path)
    assert bad == (1 if truncate else 0)
    assert any(r["type"] == "input" and r["event"]["kind"] == "restart" for r in records)
    for c in (ref.c, b.c):
        c.close()


def test_resume_keeps_emergency_stop_silent(tmp_path):
    clock = FakeClock()
    a = Driver(make_controller(tmp_path, clock=clock))
    a.start("P10", order=("robot_tutor",))
    a.say("yes")
    a.op("emergency_stop")
    _crash(a.c)
    b = make_controller(tmp_path, clock=clock)
    assert b.resume_latest() == []
    assert b.state().status == "emergency_stopped" and b.tick(clock.now() + 1e5) == []
    b.close()


def test_no_resume_after_finished_session(tmp_path):
    d = Driver(make_controller(tmp_path))
    d.start("P11", order=("robot_tutor",))
    d.op("stop")
    d.c.close()
    c = make_controller(tmp_path)
    assert c.resume_latest() == [] and c.state().status == "idle"
    c.close()


def test_writer_starts_fresh_line_after_truncation(tmp_path):
    p = tmp_path / "x.jsonl"
    with SessionLog(p) as log:
        log.append({"type": "note", "t": 1.0, "text": "one"})
    with open(p, "ab") as f:
        f.write(b'{"seq": 1, "type": "no')
    with SessionLog(p) as log:
        rec = log.append({"type": "note", "t": 2.0, "text": "two"})
    assert rec["seq"] == 1
    lines = p.read_bytes().splitlines()
    assert json.loads(lines[-1])["text"] == "two" and len(lines) == 3
    records, bad = read_records(p)
    assert [r["text"] for r in records] == ["one", "two"] and bad == 1


def test_resume_after_undo(tmp_path):
    clock = FakeClock()
    a = Driver(make_controller(tmp_path, clock=clock))
    a.start("P12", order=("robot_tutor",))
    a.say("yes")
    a.say("cat and dog", category="positive", input_id="oops")
    a.op("undo", target_id="oops")
    a.op("undo")  # and the "yes" before it: back to the greeting
    snap = a.c.engine.snapshot()
    _crash(a.c)
    b = make_controller(tmp_path, clock=clock)
    b.resume_latest()
    assert _core(b.engine.snapshot()) == _core(snap)
    assert b.engine.s.scenario.stage == "greeting"
    b.close()
