"""Supervision of a set of OS processes: the router and the services, each its own process.

A crashed process is restarted with exponential backoff (reset after it has run a while), the
children's output is merged into one prefixed log, and `Launcher.stop` ends everything (SIGTERM,
then SIGKILL after a grace period). `accessibot up` (launcher.py) and `accessibot demo` run the
system through it; `system_specs` is the layout both use.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Literal, TextIO

from .router import DEFAULT_LISTEN

log = logging.getLogger(__name__)


@dataclass
class ProcessSpec:
    """A child process: its name (log prefix) and its argv after ``python -m``.

    restart: "on-failure" restarts a process that exits non-zero or is killed; "on-signal" only
    one killed by a signal (a scripted participant whose exit 1 reports a failed step must not
    start its script again); "never". A process that exits with code 0 finished its job.
    """

    name: str
    module: str
    args: list[str] = field(default_factory=list)
    restart: Literal["on-failure", "on-signal", "never"] = "on-failure"

    def argv(self) -> list[str]:
        return [sys.executable, "-m", self.module, *self.args]


@dataclass
class _Child:
    spec: ProcessSpec
    proc: subprocess.Popen | None = None
    started: float = 0.0
    restarts: int = 0
    next_start: float = 0.0
    backoff: float = 0.5


class Launcher:
    """Start, supervise and stop a set of processes."""

    def __init__(
        self,
        specs: list[ProcessSpec],
        *,
        out: TextIO | None = None,
        on_line: Callable[[str, str], None] | None = None,
        min_backoff_s: float = 0.5,
        max_backoff_s: float = 10.0,
        healthy_after_s: float = 30.0,
        grace_s: float = 5.0,
    ) -> None:
        self._children = {s.name: _Child(s, backoff=min_backoff_s) for s in specs}
        self._out = out if out is not None else sys.stdout
        self._on_line = on_line
        self._min_backoff, self._max_backoff = min_backoff_s, max_backoff_s
        self._healthy_after, self._grace = healthy_after_s, grace_s
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._supervisor: threading.Thread | None = None
        self._width = max((len(n) for n in self._children), default=6)

    # --- output ------------------------------------------------------------------------
    def _emit(self, name: str, line: str) -> None:
        with self._lock:
            self._out.write(f"{name:<{self._width}} | {line}\n")
            self._out.flush()
        if self._on_line is not None:
            try:
                self._on_line(name, line)
            except Exception:
                log.exception("on_line callback failed")

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            self._emit(name, raw.rstrip("\n"))

    # --- processes -----------------------------------------------------------------------
    def _spawn(self, child: _Child) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        child.proc = subprocess.Popen(
            child.spec.argv(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env=env,
            start_new_session=True,
        )
        child.started = time.monotonic()
        threading.Thread(target=self._pump, args=(child.spec.name, child.proc), daemon=True).start()
        self._emit("up", f"started {child.spec.name} (pid {child.proc.pid})")

    def start(self) -> "Launcher":
        for child in self._children.values():
            self._spawn(child)
            if child.spec.name == "router":
                time.sleep(0.3)  # let it bind before the clients try to connect
        self._supervisor = threading.Thread(target=self._supervise, name="supervisor", daemon=True)
        self._supervisor.start()
        return self

    def _supervise(self) -> None:
        while not self._stop.wait(0.1):
            now = time.monotonic()
            for child in self._children.values():
                proc = child.proc
                if proc is None:
                    if now >= child.next_start and not self._stop.is_set():
                        child.restarts += 1
                        self._spawn(child)
                    continue
                code = proc.poll()
                if code is None:
                    if now - child.started > self._healthy_after:
                        child.backoff = self._min_backoff
                    continue
                child.proc = None
                # exit 2 is a usage/config error: restarting cannot fix it
                wanted = (child.spec.restart == "on-failure" and code not in (0, 2)) or (
                    child.spec.restart == "on-signal" and code < 0
                )
                if not wanted or self._stop.is_set():
                    child.next_start = math.inf  # done: never respawned
                    self._emit("up", f"{child.spec.name} exited with code {code}")
                    continue
                child.next_start = now + child.backoff
                self._emit(
                    "up",
                    f"{child.spec.name} exited with code {code}; restarting in "
                    f"{child.backoff:.1f} s",
                )
                child.backoff = min(child.backoff * 2, self._max_backoff)

    def pids(self) -> dict[str, int | None]:
        return {n: (c.proc.pid if c.proc is not None else None) for n, c in self._children.items()}

    def restarts(self) -> dict[str, int]:
        return {n: c.restarts for n, c in self._children.items()}

    def running(self, name: str) -> bool:
        c = self._children[name]
        return c.proc is not None and c.proc.poll() is None

    def stop(self) -> None:
        """SIGTERM the services and wait for them (they close their sessions through the router),
        then the router; SIGKILL whatever outlives the grace period."""
        self._stop.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout=2.0)
        services = [c for n, c in self._children.items() if n != "router"]
        routers = [c for n, c in self._children.items() if n == "router"]
        for group in (services, routers):
            for child in group:
                if child.proc is not None and child.proc.poll() is None:
                    child.proc.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + self._grace
            for child in group:
                if child.proc is None:
                    continue
                try:
                    child.proc.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self._emit("up", f"{child.spec.name} did not stop; killing it")
                    child.proc.kill()
                    child.proc.wait(2.0)

    def __enter__(self) -> "Launcher":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def system_specs(
    *,
    services: list[str],
    robot_id: str,
    endpoint: str | None = None,
    router: bool = True,
    extra: dict[str, list[str]] | None = None,
    config: str | None = None,
    zenoh_config: str | None = None,
    services_zenoh_config: str | None = None,
    state_dir: str | None = None,
) -> list[ProcessSpec]:
    """Process specs for the router and the given services (the layout `up` and `demo` use).

    endpoint: where the router listens and the services connect; None = the router takes its
    listeners from ``zenoh_config`` (TLS layouts) and the services their endpoints from
    ``services_zenoh_config`` (else the local default router). state_dir: passed to every
    service (None: each resolves it from the environment, services/runtime/state.py).
    """
    extra = extra or {}
    specs: list[ProcessSpec] = []
    if router:
        rargs: list[str] = []
        if endpoint is not None or zenoh_config is None:
            rargs += ["--listen", endpoint or DEFAULT_LISTEN]
        if zenoh_config:
            rargs += ["--zenoh-config", zenoh_config]
        specs.append(ProcessSpec("router", "services.runtime.router", rargs))
    common = ["--robot-id", robot_id]
    if endpoint is not None:
        common += ["--connect", endpoint]
    if services_zenoh_config:
        common += ["--zenoh-config", services_zenoh_config]
    if config:
        common += ["--config", config]
    if state_dir:
        common += ["--state-dir", str(state_dir)]
    for name in services:
        specs.append(ProcessSpec(name, f"services.{name}", common + extra.get(name, [])))
    return specs
