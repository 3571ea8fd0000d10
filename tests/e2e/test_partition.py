"""A network partition between the robot and the operator's laptop.

The test makes its own network: a namespace for the robot (its router and the real behaviour
service, started with ``ip netns exec``) and a veth pair to this namespace, the laptop, where
the wizard runs with its web console. The addresses are link-local (169.254.x.y/30) on the
test's own veth pair, so nothing else is reachable through them. Cutting the link is
``ip link set down`` on the laptop's end: no reset reaches either side, like a cable pulled or
a Wi-Fi gone. The operator's side is driven through the console's own websocket (what the page
shows is what these events say).

Root only (network namespaces); skipped cleanly where ``ip netns`` is not available.
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from services.behaviour.session_log import SERVICE_LOG, read_records
from services.runtime import ServiceThread, free_tcp_port, wait_until
from services.wizard.service import WizardService, WizardSettings

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


@pytest.fixture
def robot_net():
    """A namespace ``robot`` joined to this one by a veth pair: (netns, laptop_if, robot_ip)."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("iproute2 (ip) is not installed")
    tag = f"{os.getpid() % 100000}"
    ns, here, there = f"abot-robot-{tag}", f"abl{tag}", f"abr{tag}"
    octet = 100 + os.getpid() % 100  # two runs at once get different /30s
    laptop_ip, robot_ip = f"169.254.{octet}.2", f"169.254.{octet}.1"
    made = _ip("netns", "add", ns, check=False)
    if made.returncode != 0:
        pytest.skip(f"ip netns add failed: {made.stderr.strip()}")
    try:
        for cmd in (
            ["link", "add", here, "type", "veth", "peer", "name", there],
            ["link", "set", there, "netns", ns],
            ["addr", "add", f"{laptop_ip}/30", "dev", here],
            ["link", "set", here, "up"],
            ["-n", ns, "addr", "add", f"{robot_ip}/30", "dev", there],
            ["-n", ns, "link", "set", there, "up"],
            ["-n", ns, "link", "set", "lo", "up"],
        ):
            _ip(*cmd)
    except subprocess.CalledProcessError as exc:
        _ip("netns", "del", ns, check=False)
        _ip("link", "del", here, check=False)
        pytest.skip(f"cannot make the veth pair: {exc.stderr.strip()}")
    yield ns, here, robot_ip
    _ip("netns", "del", ns, check=False)  # takes its end of the pair, and so the pair, along
    _ip("link", "del", here, check=False)


class RobotSide:
    """Router and behaviour in the robot's namespace, as separate processes."""

    def __init__(self, ns: str, endpoint: str, log_dir: Path) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        cli = [sys.executable, "-m", "services.cli"]
        self.log_dir = log_dir
        self.procs = [
            subprocess.Popen(
                ["ip", "netns", "exec", ns, *cli, "router", "--listen", endpoint],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.STDOUT,
            )
        ]
        time.sleep(0.5)
        self.procs.append(
            subprocess.Popen(
                [
                    "ip",
                    "netns",
                    "exec",
                    ns,
                    *cli,
                    "behaviour",
                    "--connect",
                    endpoint,
                    "--log-dir",
                    str(log_dir),
                    "--no-tts",
                    "--no-console",
                    "--no-resume",
                    "--timeout-s",
                    "600",
                    "--health-period-s",
                    "0.5",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.STDOUT,
            )
        )

    def inputs(self) -> list[str]:
        """Input ids behaviour logged, in order (duplicates too)."""
        recs, _ = read_records(self.log_dir / SERVICE_LOG)
        return [
            r["event"].get("input_id")
            for r in recs
            if r.get("type") == "input" and r["event"].get("kind") in ("speech", "operator")
        ]

    def close(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


class ConsoleClient:
    """The console's websocket as a page holds it: events in, commands out (own loop thread)."""

    def __init__(self, url: str, headers: dict) -> None:
        self.events: list[tuple[float, dict]] = []
        self._lock = threading.Lock()
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self._thread.start()
        self._call(self._open(url, headers))

    def _call(self, coro):
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(10)

    async def _open(self, url, headers):
        import aiohttp

        self.session = aiohttp.ClientSession()
        self.ws = await self.session.ws_connect(url, headers=headers)
        asyncio.ensure_future(self._read())

    async def _read(self):
        async for msg in self.ws:
            if msg.type.name == "TEXT":
                with self._lock:
                    self.events.append((time.monotonic(), json.loads(msg.data)))

    def send(self, cmd: dict) -> None:
        self._call(self.ws.send_json(cmd))

    def wait(self, pred, timeout: float = 15.0, after: float = 0.0):
        """The first (time, event) after ``after`` for which ``pred(event)``, or None."""
        found = []

        def check():
            with self._lock:
                for t, ev in self.events:
                    if t >= after and pred(ev):
                        found.append((t, ev))
                        return True
            return False

        return found[0] if wait_until(check, timeout, interval=0.02) else None

    def status(self, input_id: str) -> str | None:
        with self._lock:
            got = [
                ev["input"]["status"]
                for _, ev in self.events
                if ev.get("type") == "input" and ev["input"]["id"] == input_id
            ]
        return got[-1] if got else None

    def close(self) -> None:
        async def shut():
            await self.ws.close()
            await self.session.close()

        try:
            self._call(shut())
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(5)


def _link(up):
    return lambda ev: ev.get("type") == "link" and ev["link"]["up"] is up


def test_partition_holds_inputs_and_settles_them_when_the_link_returns(robot_net, tmp_path):
    ns, laptop_if, robot_ip = robot_net
    endpoint = f"tcp/{robot_ip}:{free_tcp_port()}"
    robot = RobotSide(ns, endpoint, tmp_path / "behaviour")
    wizard = WizardService(
        WizardSettings(
            connect=[endpoint],
            http=True,
            http_port=free_tcp_port(),
            audio=False,
            token_file=tmp_path / "console.tokens",
            health_period_s=0.5,
            ack_timeout_s=3.0,
            held_max_age_s=8.0,
        )
    )
    thread = None
    console = None
    try:
        thread = ServiceThread(wizard).start()
        hub = wizard.hub
        assert wait_until(lambda: hub.behaviour_alive() and hub.link_up, 30), (
            "the robot's behaviour service never came up across the veth pair"
        )
        url = wizard.web.url
        console = ConsoleClient(
            url + "ws",
            {
                "Authorization": f"Bearer {wizard.web.policy.token_for('operator')}",
                "Origin": url.rstrip("/"),
            },
        )
        console.send({"type": "speech", "id": "t-before", "transcript": "before the cut"})
        assert console.wait(
            lambda ev: (
                ev.get("type") == "input"
                and ev["input"]["id"] == "t-before"
                and ev["input"]["status"] == "acknowledged"
            )
        )

        # --- a short cut: the console says so within 2 s, what is typed meanwhile is held ----
        cut = time.monotonic()
        _ip("link", "set", laptop_if, "down")
        down = console.wait(_link(False), 10, after=cut)
        assert down is not None, "the console never said the link is down"
        noticed_s = down[0] - cut
        console.send({"type": "speech", "id": "t-during-1", "transcript": "typed during the cut"})
        console.send(
            {"type": "operator", "id": "t-during-2", "action": "say", "text": "One moment please."}
        )
        assert wait_until(
            lambda: (
                console.status("t-during-1") == "held" and console.status("t-during-2") == "held"
            ),
            5,
        )
        time.sleep(2.0)
        assert "t-during-1" not in robot.inputs()  # really cut: behaviour has not seen it
        back = time.monotonic()
        _ip("link", "set", laptop_if, "up")
        up = console.wait(_link(True), 15, after=back)
        assert up is not None, "the console never said the link is back"
        for iid in ("t-during-1", "t-during-2"):
            assert wait_until(lambda: console.status(iid) == "acknowledged", 15), (
                iid,
                console.status(iid),
            )
        settled_s = time.monotonic() - back
        got = [i for i in robot.inputs() if i.startswith("t-")]
        # The hub sends held inputs in the order typed (tests/wizard/test_wizard_link.py); speech
        # and operator actions travel on two keys, whose order at the robot is not defined.
        assert got[0] == "t-before" and sorted(got[1:]) == ["t-during-1", "t-during-2"], got

        # --- a long cut (past the Zenoh lease): too old to send blindly, refused visibly ------
        cut = time.monotonic()
        _ip("link", "set", laptop_if, "down")
        down2 = console.wait(_link(False), 10, after=cut)
        assert down2 is not None
        console.send({"type": "speech", "id": "t-stale", "transcript": "an answer from long ago"})
        assert wait_until(lambda: console.status("t-stale") == "held", 5)
        # Timed from the cut, not from when the console saw it (slower on a loaded machine):
        # the stop is typed before the lease (10 s) expires, and held.
        time.sleep(max(0.0, cut + 8.0 - time.monotonic()))
        console.send({"type": "operator", "id": "t-stop", "action": "emergency_stop"})
        assert wait_until(lambda: console.status("t-stop") == "held", 5), console.status("t-stop")
        # 12 s in all: the lease expired, the session must reconnect
        time.sleep(max(0.0, cut + 12.0 - time.monotonic()))
        back = time.monotonic()
        _ip("link", "set", laptop_if, "up")
        assert console.wait(_link(True), 20, after=back) is not None
        assert wait_until(lambda: console.status("t-stop") == "acknowledged", 20)
        assert wait_until(lambda: console.status("t-stale") == "not_delivered", 5)
        reason = hub.tracker.get("t-stale").reason
        assert "and the link to the robot was down" in reason, reason
        reconnect_s = time.monotonic() - back
        assert "t-stale" not in robot.inputs() and "t-stop" in robot.inputs()
        console.send({"type": "resend", "target": "t-stale"})  # the operator still means it
        assert wait_until(lambda: console.status("t-stale") == "acknowledged", 15)
        ids = [i for i in robot.inputs() if i.startswith("t-")]
        assert len(ids) == len(set(ids)) == 5, ids  # each delivered once
        assert ids[0] == "t-before" and sorted(ids[1:3]) == ["t-during-1", "t-during-2"], ids
        assert ids[3:] == ["t-stop", "t-stale"], ids  # the stale one only when resent, after
        lost = [r.input_id for r in hub.tracker.records() if r.status != "acknowledged"]
        assert lost == []
        print(
            f"\npartition: link down noticed after {noticed_s:.2f} s (long cut "
            f"{down2[0] - cut:.2f} s); short cut settled {settled_s:.2f} s after the link "
            f"returned, long cut {reconnect_s:.2f} s; {len(ids)} inputs, each delivered once "
            f"(1 refused as stale, then resent); 0 lost"
        )
        # The probe (every 0.5 s, 1 s timeout) says it within 1.5 s by design (measured 1.46-1.49 s
        # on a loaded 2-core machine); the bound here only has to tell the probe from Zenoh's own
        # lease (~10 s), so a slow machine does not turn the check red.
        assert noticed_s < 5.0 and down2[0] - cut < 5.0
    finally:
        if console is not None:
            console.close()
        if thread is not None:
            thread.stop()
        robot.close()
