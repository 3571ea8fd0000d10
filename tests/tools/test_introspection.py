"""`accessibot topic list | echo | hz`, `accessibot info` and the status table."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from schemas import codec, topics
from schemas.nisa import AccessibilityLevel
from services.recorder.info import main as info_main
from services.recorder.info import recording_info
from services.recorder.record import Recorder
from services.runtime import (
    Service,
    ServiceSettings,
    open_session,
    wait_until,
    zenoh_config,
)
from services.runtime.status import format_table
from services.runtime.topic_stats import RateMeter, resolve_key
from tests.foundation.test_schemas import EXAMPLES

ROOT = Path(__file__).resolve().parents[2]
LEVEL = next(m for m in EXAMPLES if m.KIND == AccessibilityLevel.KIND)
SPEECH = next(m for m in EXAMPLES if m.KIND == "interaction.speech.v1")


def test_resolve_key():
    assert resolve_key("nisa/level", "r2") == ("accessibot/r2/nisa/level", topics.LEVEL)
    assert resolve_key("accessibot/r3/sensor/rgbd", "r2")[0] == "accessibot/r3/sensor/rgbd"
    assert resolve_key("nisa/health", "r2")[1].message.KIND == "runtime.health.v1"
    with pytest.raises(ValueError, match="nisa/levl.*known: sensor/rgbd"):
        resolve_key("nisa/levl", "r2")


def test_rate_meter_counts_the_window_and_decays():
    m = RateMeter(100.0, window_s=2.0)
    for k in range(40):  # 20 Hz for 2 s
        m.add(100.0 + k * 0.05)
    assert m.rate(102.0) == pytest.approx(20.0, rel=0.05)
    assert m.rate(103.0) == pytest.approx(10.0, rel=0.1)  # stopped at 102 s: half the window
    assert m.rate(104.5) == 0.0
    assert m.count == 40


def _cli(router, *args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *args, "--connect", router.endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )


@pytest.fixture
def probe(router):
    s = Service(ServiceSettings(connect=[router.endpoint]))
    s.name = "probe"
    s.open()
    yield s
    s.close()


def test_echo_decodes_latched_and_live_messages(router, probe):
    probe.bus.publisher(topics.LEVEL).put(LEVEL)  # before echo starts: latched
    proc = _cli(router, "topic", "echo", "nisa/level", "-n", "2", "--json")
    try:
        first = proc.stdout.readline()  # the latched value, before anything new is sent
        assert json.loads(first)["finer"] == LEVEL.finer
        probe.bus.publisher(topics.LEVEL).put(LEVEL.model_copy(update={"pose_id": 9}))
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    second = json.loads(out.splitlines()[0])
    assert second["key"] == "accessibot/robot1/nisa/level" and second["pose_id"] == 9
    assert proc.returncode == 0, err


def test_echo_readable_form_shows_bytes_as_lengths(router, probe):
    proc = _cli(router, "topic", "echo", "wizard/speech", "-n", "1")
    try:
        pub = probe.bus.publisher(topics.SPEECH)
        assert probe.bus.wait_for_subscribers(pub, timeout=20)
        pub.put(SPEECH)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert out.startswith("--- accessibot/robot1/wizard/speech (interaction.speech.v1)")
    assert 'transcript: "fifteen degrees"' in out


def test_hz_streams_lines_into_a_pipe(router, probe):
    stop = threading.Event()
    pub = probe.bus.publisher(topics.SPEECH)

    def publish() -> None:
        while not stop.is_set():
            pub.put(SPEECH)
            time.sleep(0.05)

    proc = _cli(router, "topic", "hz", "wizard/speech")
    t = threading.Thread(target=publish, daemon=True)
    t.start()
    try:
        lines = [proc.stdout.readline().strip() for _ in range(3)]  # before it is stopped
        assert all(re.fullmatch(r"\d+\.\d Hz", line) for line in lines), lines
        assert float(lines[-1].split()[0]) > 0
    finally:
        stop.set()
        proc.terminate()
        proc.wait(10)
        t.join(2)


def test_list_shows_registered_topics_and_what_was_seen(router, probe):
    probe.bus.publisher(topics.LEVEL).put(LEVEL)
    proc = _cli(router, "topic", "list", "--duration", "1", "--json")
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    rows = {r["key"]: r for r in map(json.loads, out.splitlines())}
    assert rows["accessibot/robot1/nisa/level"]["messages"] == 1
    assert rows["accessibot/robot1/nisa/level"]["latched"] is True
    assert rows["accessibot/robot1/sensor/rgbd"]["type"] == "sensor.rgbd_frame.v1"
    assert {t.key("robot1") for t in topics.ALL_TOPICS} <= set(rows)


def test_no_router_is_one_line_with_a_hint(tmp_path):
    from services.runtime.session import free_tcp_port

    port = free_tcp_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for args in (["status"], ["topic", "list"], ["record", str(tmp_path / "x.mcap")]):
        # no retry loop: a tool that retried for long would run into the subprocess timeout
        res = subprocess.run(
            [sys.executable, "-m", "services.cli", *args, "--connect", f"tcp/127.0.0.1:{port}"],
            capture_output=True,
            text=True,
            env=env,
            timeout=30,
        )
        assert res.returncode == 2, (args, res.stderr)
        err = res.stderr.strip()
        assert err.count("\n") == 0 and f"no router at tcp/127.0.0.1:{port}" in err, err
        assert "accessibot up" in err and ".rs" not in err
        assert not (tmp_path / "x.mcap").exists()


def test_info_counts_what_was_recorded(router, tmp_path, capsys):
    s = open_session(zenoh_config(mode="client", connect=[router.endpoint]))
    path = tmp_path / "r.mcap"
    try:
        rec = Recorder(s, path, "accessibot/robot1/**", viewer=True)
        for _ in range(5):
            s.put(topics.SPEECH.key("robot1"), codec.encode(SPEECH))
            time.sleep(0.05)
        assert wait_until(lambda: rec.count == 5, 5)
        rec.close()
    finally:
        s.close()
    info = recording_info(path)
    ch = {c["topic"]: c for c in info["channels"]}
    assert ch["accessibot/robot1/wizard/speech"]["messages"] == 5
    assert ch["accessibot/robot1/wizard/speech"]["encoding"] == "msgpack"
    assert ch["/robot1/wizard/speech"]["schema"] == "interaction.speech.v1"
    assert ch["/robot1/log"]["messages"] == 5 and ch["/robot1/log"]["schema"] == "foxglove.Log"
    assert ch["accessibot/robot1/nisa/level"]["messages"] == 0  # declared from the start
    assert info["messages"] == 15 and info["duration_s"] > 0
    assert info["size_bytes"] == path.stat().st_size
    assert info_main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "messages:  15 on" in out and "/robot1/log" in out
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"nope")
    assert info_main([str(bad)]) == 2
    assert "bad.mcap" in capsys.readouterr().err


def test_status_table_fits_100_columns_and_explains_its_columns():
    stages = {
        f"stage_with_a_long_name_{k}": {"median_ms": 12.345, "p95_ms": 20.0, "count": 3}
        for k in range(12)
    }
    health = {
        "state": "ok",
        "received": {"a": 10},
        "published": {"b": 3},
        "malformed": {},
        "dropped_stale": {"a": 4},
        "stages": stages,
        "last_error": "x" * 300,
    }
    status = {
        s: {"alive": True, "instances": ["h-1"], "health": health} for s in ("sensor", "perception")
    }
    table = format_table(status)
    assert max(map(len, table.splitlines())) <= 100
    # every stage is shown whole, none cut mid-number
    assert table.count("12.3") == 24
    for column in ("alive", "state", "recv / pub", "bad", "superseded", "stages"):
        assert f"\n{column}: " in table, column


def test_hz_does_not_count_a_latched_value(router, probe):
    probe.bus.publisher(topics.LEVEL).put(LEVEL)  # cached, never published again
    proc = _cli(router, "topic", "hz", "nisa/level", "--duration", "2.5", "--json")
    out, err = proc.communicate(timeout=30)
    rows = [json.loads(line) for line in out.splitlines()]
    assert len(rows) == 2 and all(r["count"] == 0 and r["hz"] == 0 for r in rows), (rows, err)
