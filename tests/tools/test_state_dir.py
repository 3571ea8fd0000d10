"""One state folder for logs and recordings: a service started elsewhere writes nothing there."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from schemas import topics
from schemas.interaction import OperatorAction
from services.runtime import Service, ServiceSettings, wait_until
from services.runtime.state import state_dir

ROOT = Path(__file__).resolve().parents[2]


def test_resolution_order(tmp_path):
    home = {"HOME": str(tmp_path / "home")}
    assert state_dir(environ=home) == tmp_path / "home/.local/state/accessibot"
    xdg = {**home, "XDG_STATE_HOME": str(tmp_path / "xdg")}
    assert state_dir(environ=xdg) == tmp_path / "xdg/accessibot"
    # a relative XDG value is ignored, as the XDG spec says
    assert state_dir(environ={**home, "XDG_STATE_HOME": "rel"}) == state_dir(environ=home)
    unit = {**xdg, "STATE_DIRECTORY": "/var/lib/accessibot"}
    assert state_dir(environ=unit) == Path("/var/lib/accessibot")
    env = {**unit, "ACCESSIBOT_STATE_DIR": str(tmp_path / "env")}
    assert state_dir(environ=env) == tmp_path / "env"
    assert state_dir(tmp_path / "flag", environ=env) == tmp_path / "flag"
    assert state_dir("rel/dir", environ=env).is_absolute()


def _env(tmp_path: Path) -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if k not in ("ACCESSIBOT_STATE_DIR", "STATE_DIRECTORY")
    }
    env.update(
        PYTHONPATH=str(ROOT), HOME=str(tmp_path / "home"), XDG_STATE_HOME=str(tmp_path / "state")
    )
    return env


def test_behaviour_started_elsewhere_logs_into_the_state_folder(router, tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.behaviour",
            "--connect",
            router.endpoint,
            "--no-tts",
            "--no-console",
        ],
        cwd=cwd,
        env=_env(tmp_path),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    client = Service(ServiceSettings(connect=[router.endpoint]))
    client.name = "probe"
    client.open()
    try:
        pub = client.bus.publisher(topics.OPERATOR)
        assert client.bus.wait_for_subscribers(pub, timeout=20), proc.stderr
        pub.put(
            OperatorAction(
                action_id="op1",
                action="session_start",
                participant_id="S01",
                sent_time_s=time.time(),
            )
        )
        log = tmp_path / "state" / "accessibot" / "behaviour" / "S01.jsonl"
        assert wait_until(lambda: log.is_file() and log.stat().st_size > 0, 10)
    finally:
        client.close()
        proc.terminate()
        proc.wait(10)
    assert list(cwd.iterdir()) == []
    assert not (tmp_path / "home").exists()
    # what participants said is readable by the user only
    assert log.stat().st_mode & 0o777 == 0o600
    assert log.parent.stat().st_mode & 0o777 == 0o700


def test_state_dir_flag_wins(router, tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.behaviour",
            "--connect",
            router.endpoint,
            "--no-tts",
            "--no-console",
            "--state-dir",
            str(tmp_path / "flag"),
        ],
        cwd=cwd,
        env={**_env(tmp_path), "ACCESSIBOT_STATE_DIR": str(tmp_path / "env")},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        service_log = tmp_path / "flag" / "behaviour" / "_service.jsonl"
        assert wait_until(lambda: service_log.is_file() or proc.poll() is not None, 20)
        assert service_log.is_file(), proc.stderr.read() if proc.poll() is not None else ""
    finally:
        proc.terminate()
        proc.wait(10)
    assert list(cwd.iterdir()) == [] and not (tmp_path / "env").exists()


def _unit(name: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in (ROOT / "deploy" / "systemd" / name).read_text().splitlines():
        if "=" in line and not line.startswith("#"):
            k, v = line.split("=", 1)
            out.setdefault(k.strip(), []).append(v.strip())
    return out


def test_units_give_the_services_their_state_folder():
    unit = _unit("accessibot@.service")
    assert unit["ProtectSystem"] == ["strict"]
    assert unit["StateDirectory"] == ["accessibot"]
    # systemd makes /var/lib/<StateDirectory> writable; the services must be told that path
    env = dict(e.split("=", 1) for e in unit["Environment"])
    assert state_dir(environ=env) == Path("/var/lib") / unit["StateDirectory"][0]
    wizard = _unit("accessibot-wizard.service")
    assert wizard["StateDirectory"] == ["accessibot"]
    assert (
        dict(e.split("=", 1) for e in wizard["Environment"])["ACCESSIBOT_STATE_DIR"]
        == "%S/accessibot"
    )


def test_up_prints_one_ready_line_and_a_closing_line(tmp_path):
    from services.runtime.launcher import console_url, ready_line

    assert console_url([]) == "http://127.0.0.1:8088/"
    assert console_url(["--http-port", "9000", "--http-host", "::1"]) == "http://[::1]:9000/"
    assert console_url(["--no-http"]) is None
    line = ready_line(
        ["nisa", "wizard"],
        [],
        "robot1",
        "tcp/127.0.0.1:7447",
        [],
        "x.log",
        "/state/wizard/robot1-console.tokens",
    )
    assert line.startswith("accessibot up: ready: 2 of 2 services alive")
    assert "http://127.0.0.1:8088/" in line and "Ctrl-C" in line
    assert "/state/wizard/robot1-console.tokens" in line
    assert "token=" not in line
    env = {k: v for k, v in os.environ.items() if k != "ACCESSIBOT_STATE_DIR"}
    env.update(PYTHONPATH=str(ROOT), XDG_STATE_HOME=str(tmp_path / "state"))
    from services.runtime.session import free_tcp_port

    cwd = tmp_path / "cwd"
    cwd.mkdir()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.cli",
            "up",
            "--services",
            "nisa",
            "--connect",
            f"tcp/127.0.0.1:{free_tcp_port()}",
        ],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = []
    # `up` prints "started" instead of "ready" when its wait gives up, and then runs until it
    # is stopped; either line ends the wait, and a watchdog ends a run that prints neither, so
    # a failure shows its lines instead of hanging the suite.
    watchdog = threading.Timer(120.0, proc.kill)
    watchdog.start()
    try:
        for raw in proc.stdout:
            lines.append(raw.rstrip())
            if raw.startswith(("accessibot up: ready", "accessibot up: started")):
                proc.terminate()
        proc.wait(30)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
    ready = [x for x in lines if x.startswith("accessibot up: ready")]
    assert len(ready) == 1 and "1 of 1 services alive" in ready[0], lines[-20:]
    assert lines[-1].startswith("accessibot up: stopped 2 processes")
    logs = list((tmp_path / "state" / "accessibot" / "logs").glob("up-*.log"))
    assert len(logs) == 1 and str(logs[0]) in lines[-1]
    assert logs[0].stat().st_mode & 0o777 == 0o600  # the wizard's lines may carry its token
    assert "started nisa" in logs[0].read_text()
    assert list(cwd.iterdir()) == []
