"""kill -9 of the scripted participant (wizard --script) during its session.

Defined behaviour (what the system does, and what this test pins down):

- the launcher restarts the wizard (new pid, liveliness back) and the new process plays its
  script again from the first step: the wizard keeps no state of its own (every input is on the
  bus and behaviour logs it);
- the script's session_start names the same participant, behaviour type and scenario order as
  the running session, so behaviour re-attaches the operator ("operator reattached, session
  continues"): no second session, no session_end before the script's own stop, nothing lost
  from the session log;
- that session_start makes the robot say nothing, so the script's first answer waits its
  step timeout; from then on the script's answers (new input ids: a new id prefix per wizard
  process) are answered in the scenario's current stage, i.e. out of step with the questions;
- that replayed script therefore reports a timed-out step and the wizard exits with code 1
  ("with problems"); with the demo's restart policy for a scripted wizard ("on-signal":
  services/demo/main.py) the launcher leaves it stopped instead of playing the script a third
  time as a new session (under the default "on-failure" policy it would).

Only router, behaviour and wizard run (no frames are needed), so the test is cheap.
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from services.behaviour.session_log import read_records
from services.runtime import wait_until
from tests.e2e.harness import instance_of, ready, start_system

ROBOT = "scripted"
ANSWERS = [
    "yes, I am ready",
    "cat and dog",
    "grass and lawn",
    "happy and smile",
    "rabbit and carrot",
    "fifteen degrees",
    "all of them",
    "nine",
    "apple",
    "eagle",
]


@pytest.mark.slow
def test_scripted_wizard_restarts_from_its_script_start_and_reattaches(tmp_path):
    script = {
        "step_timeout_s": 3,
        "steps": [
            {
                "session_start": {
                    "participant_id": "w01",
                    "participant_name": "Alex",
                    "behaviour_type": "aware",
                    "scenario_order": ["robot_tutor"],
                }
            },
            *({"say": a, "after_s": 0.4} for a in ANSWERS),
            {"stop": True},
        ],
    }
    path = tmp_path / "script.json"
    path.write_text(json.dumps(script))
    log_dir = tmp_path / "logs"
    common = ["--health-period-s", "0.5"]
    extra = {
        "behaviour": common
        + ["--log-dir", str(log_dir), "--no-tts", "--no-console", "--timeout-s", "120"],
        "wizard": common
        + ["--no-http", "--no-audio", "--script", str(path), "--ack-timeout-s", "3"],
    }
    sysm = start_system(
        ["behaviour", "wizard"],
        robot_id=ROBOT,
        extra=extra,
        log_dir=log_dir,
        restart={"wizard": "on-signal"},
    )  # as services/demo/main.py has it
    p, la = sysm.probe, sysm.launcher
    try:

        def answered(prefix: str | None = None) -> list:
            out = []
            for s in p.since(p.speech_seen, 0):
                mine = prefix is None or s.input_id.rsplit("-", 1)[0] == prefix
                if mine and p.reply_to(s.input_id):
                    out.append(s)
            return out

        assert wait_until(lambda: len(answered()) >= 3, 40), sysm.out.tail()
        old_prefix = answered()[0].input_id.rsplit("-", 1)[0]
        old = la.pids()["wizard"]
        t_kill = time.time()
        os.kill(old, signal.SIGKILL)
        assert wait_until(lambda: la.pids()["wizard"] not in (None, old), 10), sysm.out.tail()
        new = la.pids()["wizard"]
        assert wait_until(lambda: ready(p, la, "wizard"), 30), sysm.out.tail()
        assert instance_of(old) not in p.instances("wizard")

        def new_inputs() -> list:
            return [
                s
                for s in p.since(p.speech_seen, t_kill)
                if s.input_id.rsplit("-", 1)[0] != old_prefix
            ]

        assert wait_until(
            lambda: (
                len(new_inputs()) >= 2 and all(p.reply_to(s.input_id) for s in new_inputs()[:2])
            ),
            30,
        ), sysm.out.tail()
        assert new_inputs()[0].transcript == ANSWERS[0]  # the script started over
        # the replayed script runs to its stop (its first answer timed out, see above)
        assert wait_until(lambda: sysm.out.text().count("script finished") >= 1, 60), (
            sysm.out.tail()
        )
        records, bad = read_records(log_dir / "w01.jsonl")
        assert bad == 0
        first_end = next(i for i, r in enumerate(records) if r["type"] == "session_end")
        first = records[: first_end + 1]  # the session the kill happened in
        assert [r["type"] for r in first].count("session") == 1
        assert first[-1]["reason"] == "stopped"  # the script's stop, not superseded
        assert any(r["type"] == "note" and "operator reattached" in r["text"] for r in first)
        replied = {r["action"].get("in_reply_to") for r in first if r["type"] == "output"}
        assert {s.input_id for s in new_inputs()[: len(ANSWERS)]} <= replied  # all answered
        print(
            f"\nE2E scripted wizard kill -9: pid {old} -> {new}; the script replayed "
            f"{len(ANSWERS)} answers from its start into the same session"
        )
        assert wait_until(lambda: la.pids()["wizard"] is None, 10)
        assert "wizard exited with code 1" in sysm.out.text()  # the timed-out first answer
        time.sleep(0.5)  # several supervisor ticks: it must stay stopped
        assert la.pids()["wizard"] is None and la.restarts()["wizard"] == 1, sysm.out.tail()
        assert "wizard exited with code 1" in sysm.out.text()  # the timed-out first answer
        assert "script step 1 (say): timeout" in sysm.out.text()
    finally:
        sysm.close()
