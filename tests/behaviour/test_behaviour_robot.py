"""Robot adapters: console line, espeak-ng command, silence, text-only fallback."""

from __future__ import annotations

import io
import logging
import shutil
import subprocess
import threading

import pytest

from services.behaviour.behaviour_types import Renderer
from services.behaviour.robot import ConsoleRobot, EspeakVoice, Robot, format_action


def _action(row="VII.IV.positive", **fields):
    r = Renderer("aware")
    return r.render(
        row,
        action_id="a1",
        time_s=1.0,
        level="IV",
        scenario="robot_tutor",
        stage="logic",
        fields={"ack": "Yes, that answer is correct.", **fields},
    )


class FakeProc:
    def __init__(self, cmd, gate=None):
        self.cmd, self.gate, self.returncode, self.text, self.killed = cmd, gate, None, None, False

    def communicate(self, data, timeout=None):
        self.text = data.decode()
        if self.gate is not None:
            self.gate.wait(5)
        self.returncode = -9 if self.killed else 0
        return b"", b""

    def poll(self):
        return self.returncode

    def kill(self):
        self.killed = True
        if self.gate is not None:
            self.gate.set()


def test_console_line():
    buf = io.StringIO()
    a = _action()
    ConsoleRobot(buf)(a)
    line = buf.getvalue()
    assert line.count("\n") == 1 and "VII.IV.positive" in line and "open_mouth_smile" in line
    assert "nod,clap" in line and "Yes, that answer is correct." in line
    silent = Renderer("aware").render(
        "silence", action_id="s", time_s=1, level=None, scenario=None, stage=""
    )
    assert "SILENCE" in format_action(silent)


def test_espeak_command_and_speech():
    procs = []

    def popen(cmd, **kw):
        procs.append(FakeProc(cmd))
        return procs[-1]

    v = EspeakVoice(popen=popen, which=lambda exe: "/usr/bin/espeak-ng")
    a = _action()
    v(a)
    assert v.wait_idle()
    cmd = procs[0].cmd
    assert cmd[cmd.index("-s") + 1] == str(a.voice_rate_wpm) == "190"
    assert cmd[cmd.index("-p") + 1] == str(a.voice_pitch) == "70"
    assert procs[0].text == a.utterance and v.spoken == 1
    v.close()


def test_silence_kills_current_and_drops_queue():
    gate = threading.Event()
    procs = []

    def popen(cmd, **kw):
        procs.append(FakeProc(cmd, gate))
        return procs[-1]

    v = EspeakVoice(popen=popen, which=lambda exe: "/bin/true")
    v(_action())
    v(_action())
    for _ in range(200):
        if procs:
            break
        threading.Event().wait(0.01)
    silent = Renderer("aware").render(
        "silence", action_id="s", time_s=1, level=None, scenario=None, stage=""
    )
    v(silent)
    assert v.wait_idle()
    assert len(procs) == 1 and procs[0].killed and v.failed == 0
    v.close()


def test_missing_espeak_is_text_only(caplog):
    with caplog.at_level(logging.WARNING):
        v = EspeakVoice(which=lambda exe: None)
    assert not v.available
    msgs = [r.getMessage() for r in caplog.records if "not found" in r.getMessage()]
    assert len(msgs) == 1 and "\n" not in msgs[0] and "text-only" in msgs[0]
    buf = io.StringIO()
    robot = Robot(stream=buf, voice=v)
    robot(_action())
    assert "Yes, that answer is correct." in buf.getvalue()
    robot.close()


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed")
def test_real_espeak_accepts_the_command(tmp_path):
    v = EspeakVoice()
    cmd = v.command(_action()) + ["-w", str(tmp_path / "out.wav")]
    subprocess.run(cmd, input=b"Great job!", check=True, timeout=30)
    assert (tmp_path / "out.wav").stat().st_size > 1000
