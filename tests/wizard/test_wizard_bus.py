"""The wizard on a real in-process router: console, delivery tracking, scripted participant."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from schemas import topics
from services.runtime import wait_until
from services.wizard.service import main

ROOT = Path(__file__).resolve().parents[2]


def test_console_lines_become_bus_messages(behaviour, make_wizard):
    r_fd, w_fd = os.pipe()
    out = io.StringIO()
    with os.fdopen(r_fd, "r") as stdin, os.fdopen(w_fd, "w") as feed:
        wiz = make_wizard(console=True, stdin=stdin, stdout=out)
        # as an operator would: type once the console can see the robot's behaviour service
        # (before that the wizard refuses every line but a stop, and says so); on a loaded
        # machine the liveliness token can take a few seconds to arrive
        assert wait_until(wiz.hub.behaviour_alive, 20)
        feed.write(
            "\n".join(
                [
                    "hello robot",
                    "/pos fifteen degrees",
                    "/none",
                    "/repeat",
                    "/say Let's go on",
                    "/mark first marker",
                    "/undo",
                    "/start P07 Alex aware rt,rrf",
                    "/pause",
                    "/resume",
                    "/stop",
                    "/estop",
                    "/bogus",
                    "/status",
                    "",
                ]
            )
        )
        feed.flush()
        assert wait_until(lambda: len(behaviour.operator) >= 8, 10)
        assert wait_until(lambda: "status " in out.getvalue(), 10)
        # the robot's reply to the first line comes back through the router in its own time
        assert wait_until(lambda: "ROBOT  You said hello robot." in out.getvalue(), 10)
    speech = behaviour.speech
    assert [(m.transcript, m.category) for m in speech] == [
        ("hello robot", None),
        ("fifteen degrees", "positive"),
        ("", "no_response"),
        ("", "repeat"),
    ]
    ops = behaviour.operator
    assert [o.action for o in ops] == [
        "say",
        "marker",
        "undo",
        "session_start",
        "pause",
        "resume",
        "stop",
        "emergency_stop",
    ]
    assert ops[0].text == "Let's go on" and ops[1].text == "first marker"
    assert ops[2].target_id == ops[0].action_id  # undo refers to the last speech/say input
    assert (
        ops[3].participant_id,
        ops[3].participant_name,
        ops[3].behaviour_type,
        ops[3].scenario_order,
    ) == ("P07", "Alex", "aware", ["robot_tutor", "restaurant_finder"])
    text = out.getvalue()
    assert "error  unknown command /bogus" in text
    assert len({m.input_id for m in speech} | {o.action_id for o in ops}) == 12


def test_console_process_through_a_pipe(router, behaviour, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.wizard",
            "--console",
            "--no-http",
            "--connect",
            router.endpoint,
            "--ack-timeout-s",
            "2",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=env,
    )
    try:
        # the console queries liveliness before reading, so the first line is delivered
        proc.stdin.write("I like italian food\n/neg nowhere\n/mark piped\n")
        proc.stdin.flush()
        assert wait_until(lambda: len(behaviour.speech) == 2 and len(behaviour.operator) == 1, 20)
        proc.stdin.close()
        assert proc.wait(15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    out = proc.stdout.read()
    assert [m.transcript for m in behaviour.speech] == ["I like italian food", "nowhere"]
    assert behaviour.speech[1].category == "negative"
    assert behaviour.operator[0].text == "piped"
    assert "sent" in out and "NOT DELIVERED" not in out


def test_not_delivered_without_behaviour_then_resend(make_behaviour, make_wizard, probe):
    wiz = make_wizard()
    hub = wiz.hub
    rec = hub.speech("is anybody there")
    assert rec.status == "not_delivered" and "not alive" in rec.reason
    estop = hub.operator("emergency_stop")  # a safety command is sent regardless
    assert estop.status == "pending"
    assert wait_until(lambda: [o.action for o in probe.operator] == ["emergency_stop"], 10)
    assert probe.speech == []
    fb = make_behaviour()
    assert wait_until(hub.behaviour_alive, 10)
    again = hub.resend(rec.input_id)
    assert again.input_id == rec.input_id and again.status == "pending"
    assert wait_until(lambda: hub.tracker.get(rec.input_id).status == "acknowledged", 10)
    assert [m.input_id for m in fb.speech] == [rec.input_id]
    fb.thread.stop()
    assert wait_until(lambda: not hub.behaviour_alive(), 10)  # liveliness follows the service
    assert hub.speech("hello?").status == "not_delivered"


def test_unacknowledged_input_times_out(make_behaviour, make_wizard):
    make_behaviour(ack=False, reply=False)
    hub = make_wizard(ack_timeout_s=0.5).hub
    assert wait_until(hub.behaviour_alive, 10)
    rec = hub.speech("hello")
    assert rec.status == "pending"
    assert wait_until(lambda: hub.tracker.get(rec.input_id).status == "not_acknowledged", 10)
    assert "no acknowledgement" in hub.tracker.get(rec.input_id).reason


def test_voice_test_and_checklist(behaviour, make_wizard):
    # The voice test fails when its input is not acknowledged in time: on a loaded machine the
    # tests' 2 s can pass (test_unacknowledged_input_times_out covers that timeout itself).
    hub = make_wizard(ack_timeout_s=10.0).hub
    assert wait_until(hub.behaviour_alive, 10)
    hub.voice_test_start()
    assert wait_until(lambda: hub.voice_test is True, 10)
    checks = {c.name: c for c in hub.checks()}
    assert checks["voice"].state == "ok"
    assert checks["link"].state == "fail" and "sensor" in checks["link"].detail


def _script(tmp_path, steps, **kw) -> Path:
    path = tmp_path / "script.json"
    path.write_text(json.dumps({"steps": steps, **kw}))
    return path


START = {
    "session_start": {
        "participant_id": "T01",
        "participant_name": "Tess",
        "behaviour_type": "aware",
        "scenario_order": ["robot_tutor"],
    }
}


def test_script_runs_against_a_fake_responder(make_behaviour, make_wizard, tmp_path, router):
    fb = make_behaviour(no_response_s=0.6)
    chunks = []
    from services.runtime import Service, ServiceSettings

    class Ear(Service):
        name = "ear"

        def setup(self):
            self.bus.subscribe(topics.AUDIO, chunks.append)

    ear = Ear(ServiceSettings(connect=[router.endpoint]))
    ear.open()
    try:
        path = _script(
            tmp_path,
            [
                START,
                {"say": "yes, I am ready", "after_s": 0.2},
                {"say": "cat and dog", "after_s": 0.2},
                {"silence": True, "after_s": 0.2},
                {"say": "fifteen degrees", "category": "positive", "after_s": 0.1},
                {"mark": "done"},
                {"stop": True, "after_s": 0.2},
            ],
            step_timeout_s=5,
            silence_timeout_s=5,
        )
        wiz = make_wizard(script=path, exit_after_script=True)
        wiz.thread._thread.join(30)
        assert not wiz.thread._thread.is_alive()
        result = wiz.script_result
        assert result is not None and result.ok, result
        assert [m.transcript for m in fb.speech] == [
            "yes, I am ready",
            "cat and dog",
            "fifteen degrees",
        ]
        assert fb.speech[2].category == "positive"
        assert [o.action for o in fb.operator] == ["session_start", "marker", "stop"]
        # paced on the robot: the silence was answered by the no-response prompt first
        assert fb.prompts >= 1
        statuses = {
            r.kind: wiz.hub.tracker.get(r.input_id).status for r in result.steps if r.input_id
        }
        assert set(statuses.values()) == {"acknowledged"}, statuses
        if shutil.which("espeak-ng"):
            assert wait_until(lambda: any(c.text == "fifteen degrees" for c in chunks), 10)
            assert chunks[0].encoding == "pcm_s16le" and chunks[0].sample_rate >= 8000
    finally:
        ear.close()


def test_script_never_hangs_on_a_mute_robot(make_behaviour, make_wizard, tmp_path):
    make_behaviour(reply=False)
    path = _script(
        tmp_path,
        [START, {"say": "hello"}, {"silence": True}, {"stop": True}],
        step_timeout_s=0.4,
        silence_timeout_s=0.4,
    )
    wiz = make_wizard(script=path, audio=False)
    wiz.thread._thread.join(15)  # the script ends by its own timeouts, not by the test's
    assert not wiz.thread._thread.is_alive()
    result = wiz.script_result
    assert not result.ok and result.timeouts >= 2
    assert [s.kind for s in result.steps] == ["session_start", "say", "silence", "stop"]


def test_settings_and_cli_errors(tmp_path, capsys):
    # beyond loopback the console is served over TLS only: a one-line error, exit 2
    assert main(["--http-host", "0.0.0.0"]) == 2
    assert "beyond loopback" in capsys.readouterr().err
    assert main(["--tls-cert", str(tmp_path / "missing.pem")]) == 2
    assert "tls_key go together" in capsys.readouterr().err
    assert main(["--script", str(tmp_path / "missing.json")]) == 2
    assert "missing.json does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('[{"say": "hi"}]')
    assert main(["--script", str(bad)]) == 2
    assert "first step must be a session_start" in capsys.readouterr().err
    assert main(["--http-port", "99999"]) == 2
