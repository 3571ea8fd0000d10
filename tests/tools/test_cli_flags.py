"""One CLI: the same flags and settings layers for every tool, help with defaults, closing lines."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from services.recorder.info import recording_info
from services.recorder.record import main as record_main
from services.runtime.client import add_bus_arguments, tool_settings
from services.runtime.launcher import _parser as up_parser
from services.runtime.session import free_tcp_port
from services.runtime.settings import SettingsError

ROOT = Path(__file__).resolve().parents[2]
TOOLS = (
    "status",
    "record",
    "replay",
    "topic hz",
    "topic echo",
    "topic list",
    "info",
    "view",
    "up",
    "demo",
)


def _ns(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_bus_arguments(p)
    p.add_argument("out", nargs="?")
    return p.parse_args(argv)


def test_connect_never_swallows_the_positional():
    ns = _ns(["--connect", "tcp/10.0.0.1:7447", "out.mcap"])
    assert ns.connect == ["tcp/10.0.0.1:7447"] and ns.out == "out.mcap"
    ns = _ns(["--connect", "tcp/a:1,tcp/b:2", "--connect", "tcp/c:3"])
    assert ns.connect == ["tcp/a:1", "tcp/b:2", "tcp/c:3"]
    assert _ns(["--connect"]).connect == []  # bare: the --zenoh-config file's endpoints


def test_record_with_connect_before_the_file(tmp_path, capsys):
    port = free_tcp_port()
    assert record_main(["--connect", f"tcp/127.0.0.1:{port}", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert f"no router at tcp/127.0.0.1:{port}" in err and "required" not in err


def test_tools_read_defaults_config_env_flags_in_that_order(tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text('[common]\nrobot_id = "from_config"\n[record]\nlog_level = "WARNING"\n')
    ns = _ns([])
    assert tool_settings("record", ns, environ={}).robot_id == "robot1"
    ns = _ns(["--config", str(cfg)])
    s = tool_settings("record", ns, environ={})
    assert (s.robot_id, s.log_level) == ("from_config", "WARNING")
    env = {"ACCESSIBOT_ROBOT_ID": "from_env", "ACCESSIBOT_CONNECT": "tcp/1.2.3.4:7447"}
    s = tool_settings("record", ns, environ=env)
    assert s.robot_id == "from_env" and s.connect == ["tcp/1.2.3.4:7447"]
    s = tool_settings("record", _ns(["--config", str(cfg), "--robot-id", "from_flag"]), environ=env)
    assert s.robot_id == "from_flag"
    with pytest.raises(SettingsError, match="robot_id.*environment"):
        tool_settings("status", _ns([]), environ={"ACCESSIBOT_ROBOT_ID": "a/b"})


def test_up_takes_connect_and_keeps_endpoint_hidden():
    p = up_parser()
    assert p.parse_args(["--connect", "tcp/127.0.0.1:7500"]).connect == "tcp/127.0.0.1:7500"
    assert p.parse_args(["--endpoint", "tcp/127.0.0.1:7501"]).connect == "tcp/127.0.0.1:7501"
    assert "--endpoint" not in p.format_help()


@pytest.mark.parametrize("tool", TOOLS)
def test_every_tool_help_shows_choices_and_defaults(tool):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "services.cli", *tool.split(), "--help"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "default" in res.stdout or tool == "info"  # info has no option with a default
    if tool not in ("info", "demo", "up"):
        assert "{DEBUG,INFO,WARNING,ERROR}" in res.stdout


def test_service_help_shows_choices_and_defaults():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "services.cli", "sensor", "--help"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    text = " ".join(res.stdout.split())
    assert "one of client, peer, router (default: client)" in text
    assert "one of DEBUG, INFO, WARNING, ERROR (default: INFO)" in text
    assert "--jpeg-quality JPEG_QUALITY 10 <= value <= 100 (default: 90)" in text
    assert "one of skip, stop (default: skip)" in text


def test_record_follows_the_environment_and_closes_with_a_line(router, tmp_path):
    env = dict(
        os.environ,
        PYTHONPATH=str(ROOT),
        ACCESSIBOT_ROBOT_ID="r7",
        XDG_STATE_HOME=str(tmp_path / "state"),
    )
    env.pop("ACCESSIBOT_STATE_DIR", None)
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "record",
            "--connect",
            router.endpoint,
            "--duration",
            "0.5",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    files = list((tmp_path / "state" / "accessibot" / "recordings").glob("r7-*.mcap"))
    assert len(files) == 1 and files[0].stat().st_mode & 0o777 == 0o600
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("accessibot record: wrote 0 bus messages") and str(files[0]) in last
    topics = {c["topic"] for c in recording_info(files[0])["channels"]}
    assert "accessibot/r7/nisa/level" in topics and "/r7/camera/color" in topics


def test_transitions_info_lines_are_silenced_unless_debug():
    import logging

    from services.runtime.service import setup_logging

    try:
        setup_logging("INFO")
        assert not logging.getLogger("transitions.core").isEnabledFor(logging.INFO)
        assert logging.getLogger("services.behaviour").isEnabledFor(logging.INFO)
        setup_logging("DEBUG")
        assert logging.getLogger("transitions.core").isEnabledFor(logging.INFO)
    finally:
        logging.getLogger("transitions").setLevel(logging.NOTSET)
        setup_logging("WARNING")
