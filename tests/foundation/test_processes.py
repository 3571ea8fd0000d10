"""Services as real OS processes: liveliness, messages through the router, `up` restarts."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys

import pytest

from schemas import AccessibilityLevel, topics
from schemas.topics import SERVICES, liveliness_key_all
from services.runtime import Service, open_session, wait_until, zenoh_config
from services.runtime.launcher import Launcher, system_specs
from services.runtime.status import collect_status, format_table
from tests.foundation.test_schemas import EXAMPLES

STATIC_POSE = next(m for m in EXAMPLES if m.KIND == "perception.static_pose.v2")


def spawn(module: str, router, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", module, "--connect", router.endpoint, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_liveliness_shows_a_service_appearing_and_disappearing(router):
    session = open_session(zenoh_config(mode="client", connect=[router.endpoint]))
    events: list[tuple[str, str]] = []
    sub = session.liveliness().declare_subscriber(
        liveliness_key_all("robot1"),
        lambda s: events.append((str(s.key_expr), str(s.kind))),
        history=True,
    )
    proc = spawn("services.nisa", router)
    try:
        assert wait_until(lambda: any("alive/nisa/" in k and "PUT" in e for k, e in events), 20), (
            proc.stderr.read() if proc.poll() is not None else events
        )
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0  # clean shutdown on SIGTERM
        assert wait_until(lambda: any("alive/nisa/" in k and "DELETE" in e for k, e in events), 10)
    finally:
        if proc.poll() is None:
            proc.kill()
        sub.undeclare()
        session.close()


def test_two_processes_exchange_messages_through_the_router(router, settings_for):
    """nisa in its own process turns our StaticPose into a level we receive."""
    got: list[AccessibilityLevel] = []
    client = Service(settings_for(router))
    client.name = "client"
    client.open()
    proc = spawn("services.nisa", router)
    try:
        client.bus.subscribe(topics.LEVEL, got.append)
        pub = client.bus.publisher(topics.STATIC_POSE)
        assert client.bus.wait_for_subscribers(pub, timeout=20)
        pub.put(STATIC_POSE)
        assert wait_until(lambda: len(got) == 1, 10)
        assert got[0].pose_id == STATIC_POSE.pose_id and got[0].method == "multimodal"
    finally:
        proc.terminate()
        proc.wait(10)
        client.close()


def test_bad_settings_exit_2_with_one_line(router):
    proc = subprocess.run(
        [sys.executable, "-m", "services.nisa", "--health-period-s", "-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "health_period_s" in lines[0] and "--health-period-s" in lines[0]


@pytest.mark.slow
def test_up_starts_all_services_and_restarts_a_killed_one(router, tmp_path):
    """The launcher (as `accessibot up` uses it) with its own router on another port."""
    from services.runtime import free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = io.StringIO()
    extra = {
        "sensor": ["--fps", "5"],
        "wizard": ["--http-port", str(free_tcp_port())],
        "behaviour": ["--log-dir", str(tmp_path / "logs")],
    }
    launcher = Launcher(
        system_specs(services=list(SERVICES), robot_id="robot1", endpoint=endpoint, extra=extra),
        out=out,
        min_backoff_s=0.2,
    )
    session = None
    try:
        launcher.start()
        session = open_session(zenoh_config(mode="client", connect=[endpoint]), retry_s=10)
        status: dict = {}

        def all_alive() -> bool:
            status.update(collect_status(session, "robot1", wait_s=0.5))
            return all(status[s]["alive"] for s in SERVICES)

        assert wait_until(all_alive, 30, interval=0.5), out.getvalue()[-3000:]
        table = format_table(status)
        assert all(s in table for s in SERVICES)
        before = launcher.pids()
        os.kill(before["nisa"], signal.SIGKILL)
        assert wait_until(lambda: launcher.pids()["nisa"] not in (None, before["nisa"]), 15)
        assert wait_until(
            lambda: (
                collect_status(session, "robot1", wait_s=0.5)["nisa"]["alive"]
                and len(collect_status(session, "robot1", wait_s=0.5)["nisa"]["instances"]) == 1
            ),
            20,
        )
        after = launcher.pids()
        assert all(after[s] == before[s] for s in SERVICES if s != "nisa")
        assert launcher.restarts()["nisa"] == 1
        assert "nisa exited with code -9; restarting" in out.getvalue()
    finally:
        if session is not None:
            session.close()
        launcher.stop()
    assert all(pid is None or not _alive(pid) for pid in launcher.pids().values())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True
