"""Helpers of the end-to-end tests: the launcher's system on a free port and a probe client.

The probe is a Service subclass instance in the test process (a client of the launcher's router
like every service): it plays the operator (SpeechInput / OperatorAction) and records what the
system does (FrameParts, StaticPose, AccessibilityLevel, RobotAction, InteractionState, every
service's Health and the liveliness tokens). All waits are ``wait_until`` with a timeout.
"""

from __future__ import annotations

import io
import socket
import threading
import time
import uuid
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from schemas import (
    AccessibilityLevel,
    Health,
    InteractionState,
    OperatorAction,
    RobotAction,
    SpeechInput,
    topics,
)
from schemas.topics import health_key_all, liveliness_key_all
from services.runtime import Service, ServiceSettings, free_tcp_port, wait_until
from services.runtime.launcher import Launcher, system_specs

HOST = socket.gethostname()


def instance_of(pid: int) -> str:
    """The liveliness / health instance name of a service process (HealthReporter.instance)."""
    return f"{HOST}-{pid}"


class LineLog(io.TextIOBase):
    """Thread-safe text sink for the launcher's merged output (kept for failure messages)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._parts: list[str] = []

    def write(self, s: str) -> int:
        with self._lock:
            self._parts.append(s)
        return len(s)

    def flush(self) -> None:
        pass

    def text(self) -> str:
        with self._lock:
            return "".join(self._parts)

    def tail(self, n: int = 40) -> str:
        return "\n".join(self.text().splitlines()[-n:])


@dataclass
class Seen:
    """A message and when it arrived here (time.time())."""

    t: float
    msg: object


class Probe(Service):
    """Test client: operator inputs out, everything observable in."""

    name = "e2e_probe"

    def __init__(self, settings: ServiceSettings, *, every_parts: bool = False) -> None:
        super().__init__(settings)
        self.every_parts = every_parts
        self.lock = threading.Lock()
        self.parts: list[Seen] = []
        self.levels: list[Seen] = []
        self.poses: list[Seen] = []
        self.actions: list[Seen] = []
        self.states: list[Seen] = []
        self.speech_seen: list[Seen] = []
        self.healths: dict[str, Health] = {}
        self.alive: dict[str, set[str]] = defaultdict(set)
        self._liveliness = None

    def setup(self) -> None:
        b = self.bus
        b.subscribe(
            topics.FRAME_PARTS, self._add(self.parts), latest=False if self.every_parts else None
        )
        b.subscribe(topics.LEVEL, self._add(self.levels), latest=False)
        b.subscribe(topics.STATIC_POSE, self._add(self.poses), latest=False)
        b.subscribe(topics.ROBOT_ACTION, self._add(self.actions))
        b.subscribe(topics.INTERACTION_STATE, self._add(self.states))
        b.subscribe(topics.SPEECH, self._add(self.speech_seen))
        b.subscribe(
            topics.health_topic("sensor"),
            self._on_health,
            key=health_key_all(self.settings.robot_id),
        )
        key = liveliness_key_all(self.settings.robot_id)
        prefix = key[:-2]

        def on_token(sample: zenoh.Sample) -> None:  # zenoh thread: bookkeeping only
            rest = str(sample.key_expr)[len(prefix) :].split("/")
            if len(rest) < 2:
                return
            with self.lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    self.alive[rest[0]].add(rest[1])
                else:
                    self.alive[rest[0]].discard(rest[1])

        self._liveliness = b.session.liveliness().declare_subscriber(key, on_token, history=True)
        self.speech_pub = b.publisher(topics.SPEECH)
        self.operator_pub = b.publisher(topics.OPERATOR)

    def teardown(self) -> None:
        if self._liveliness is not None:
            try:
                self._liveliness.undeclare()
            except Exception:
                pass

    def _add(self, into: list):
        def cb(msg) -> None:
            with self.lock:
                into.append(Seen(time.time(), msg))

        return cb

    def _on_health(self, h: Health) -> None:
        with self.lock:
            self.healths[h.service] = h

    # --- queries ---------------------------------------------------------------------------
    def since(self, seen: list[Seen], t: float) -> list:
        with self.lock:
            return [s.msg for s in seen if s.t >= t]

    def instances(self, service: str) -> set[str]:
        with self.lock:
            return set(self.alive.get(service, ()))

    def health_of(self, service: str) -> Health | None:
        with self.lock:
            return self.healths.get(service)

    def state(self) -> InteractionState | None:
        with self.lock:
            return self.states[-1].msg if self.states else None

    def running(self) -> bool:
        st = self.state()
        return st is not None and st.status == "running"

    # --- operator ----------------------------------------------------------------------------
    def start_session(
        self, participant_id: str, *, scenario_order=("robot_tutor", "restaurant_finder")
    ) -> str:
        aid = f"test-{uuid.uuid4().hex[:10]}"
        self.operator_pub.put(
            OperatorAction(
                action_id=aid,
                action="session_start",
                participant_id=participant_id,
                participant_name="Tess",
                behaviour_type="aware",
                scenario_order=list(scenario_order),
                operator_id="test",
                sent_time_s=time.time(),
            )
        )
        return aid

    def say(self, transcript: str, category: str | None = None) -> str:
        iid = f"test-{uuid.uuid4().hex[:10]}"
        self.speech_pub.put(
            SpeechInput(
                input_id=iid,
                transcript=transcript,
                category=category,
                operator_id="test",
                sent_time_s=time.time(),
            )
        )
        return iid

    def reply_to(self, input_id: str) -> RobotAction | None:
        with self.lock:
            for s in self.actions:
                if s.msg.in_reply_to == input_id:
                    return s.msg
        return None

    def say_and_wait(
        self, transcript: str = "cat and dog", timeout: float = 10.0, category: str | None = None
    ) -> tuple[str, RobotAction | None, float]:
        """Say something; (input id, the action answering it or None, seconds it took)."""
        t0 = time.monotonic()
        iid = self.say(transcript, category)
        wait_until(lambda: self.reply_to(iid) is not None, timeout)
        return iid, self.reply_to(iid), time.monotonic() - t0


@dataclass
class System:
    """A launcher-run system and the probe connected to its router."""

    launcher: Launcher
    probe: Probe
    endpoint: str
    robot_id: str
    log_dir: Path | None
    out: LineLog
    timings: dict = field(default_factory=dict)

    def close(self) -> None:
        try:
            self.probe.close()
        finally:
            self.launcher.stop()


def start_system(
    services: list[str],
    *,
    robot_id: str,
    extra: dict[str, list[str]],
    log_dir: Path | None = None,
    every_parts: bool = False,
    endpoint: str | None = None,
    router: bool = True,
    restart: dict[str, str] | None = None,
) -> System:
    """Launcher (router + ``services``) on a free port, and a probe client connected to it.

    restart: ProcessSpec.restart policy by process name (default "on-failure").
    """
    endpoint = endpoint or f"tcp/127.0.0.1:{free_tcp_port()}"
    out = LineLog()
    specs = system_specs(
        services=services, robot_id=robot_id, endpoint=endpoint, router=router, extra=extra
    )
    for spec in specs:
        spec.restart = (restart or {}).get(spec.name, spec.restart)
    launcher = Launcher(specs, out=out, min_backoff_s=0.2, max_backoff_s=1.0)
    launcher.start()
    probe = Probe(
        ServiceSettings(robot_id=robot_id, connect=[endpoint], health_period_s=5.0),
        every_parts=every_parts,
    )
    try:
        probe.open()
    except Exception:
        launcher.stop()
        raise
    return System(launcher, probe, endpoint, robot_id, log_dir, out)


def synthetic_sensor_args(*, seed: int, fps: float, seconds: float, frames: int) -> list[str]:
    """Sensor flags for a synthetic participant that stops after ``frames`` frames (no loop)."""
    return [
        "--source",
        "synthetic",
        "--seed",
        str(seed),
        "--fps",
        f"{fps:g}",
        "--seconds",
        f"{seconds:g}",
        "--no-loop",
        "--max-frames",
        str(frames),
    ]


def start_sensor(
    endpoint: str, robot_id: str, args: list[str], out: LineLog | None = None
) -> Launcher:
    """The sensor as its own process, joining a system already running at ``endpoint``."""
    specs = system_specs(
        services=["sensor"],
        robot_id=robot_id,
        endpoint=endpoint,
        router=False,
        extra={"sensor": list(args)},
    )
    return Launcher(specs, out=out if out is not None else LineLog()).start()


def ready(probe: Probe, launcher: Launcher, service: str) -> bool:
    """The service's current process is alive (token) and set up (its health came)."""
    pid = launcher.pids().get(service)
    if pid is None:
        return False
    h = probe.health_of(service)
    return instance_of(pid) in probe.instances(service) and h is not None and h.pid == pid


def levels_key(lv: AccessibilityLevel) -> tuple:
    return (lv.level, lv.finer, lv.pose_id, lv.start_frame)
