"""`accessibot up`: the router and every service as separate OS processes.

A crashed process is restarted with exponential backoff (reset after it has run a while), the
children's output is merged into one prefixed log, and Ctrl-C / SIGTERM stops everything
(SIGTERM, then SIGKILL after a grace period). `accessibot demo` uses :class:`Launcher` too.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Literal, TextIO

from schemas.topics import SERVICES

from .client import Formatter, tool_settings
from .router import DEFAULT_LISTEN
from .state import add_state_dir_argument, console_token_file, open_private, private_dir, state_dir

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


class _Tee:
    """Write the merged log to the terminal and to the state folder's log file."""

    def __init__(self, *streams: TextIO) -> None:
        self._streams = streams

    def write(self, text: str) -> None:
        for s in self._streams:
            s.write(text)

    def flush(self) -> None:
        for s in self._streams:
            s.flush()


def console_url(wizard_args: list[str]) -> str | None:
    """The web console's address from the wizard's extra arguments (None: --no-http)."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--http", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--http-host", default="127.0.0.1")
    p.add_argument("--http-port", type=int, default=8088)
    ns, _ = p.parse_known_args(wizard_args)
    if not ns.http:
        return None
    host = f"[{ns.http_host}]" if ":" in ns.http_host else ns.http_host
    return f"http://{host}:{ns.http_port}/"


def wait_alive(
    robot_id: str,
    services: list[str],
    *,
    connect: list[str] | None,
    zenoh_config_file: str | None,
    stop: threading.Event,
    timeout_s: float = 60.0,
) -> list[str]:
    """Poll liveliness until every service in ``services`` is alive; returns the missing ones."""
    from schemas.topics import liveliness_key_all

    from .session import BusConfigError, open_session, zenoh_config

    deadline = time.monotonic() + timeout_s
    missing = list(services)
    try:
        session = open_session(
            zenoh_config(mode="client", connect=connect, config_file=zenoh_config_file),
            retry_s=timeout_s,
            stop=stop,
        )
    except BusConfigError:
        return missing
    try:
        prefix = liveliness_key_all(robot_id)[:-2]
        while not stop.is_set() and time.monotonic() < deadline:
            alive = set()
            for reply in session.liveliness().get(liveliness_key_all(robot_id), timeout=1.0):
                if reply.ok is not None:
                    alive.add(str(reply.ok.key_expr)[len(prefix) :].split("/")[0])
            missing = [s for s in services if s not in alive]
            if not missing:
                break
            stop.wait(0.5)
    finally:
        session.close()
    return missing


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="accessibot up", description=__doc__.splitlines()[0], formatter_class=Formatter
    )
    parser.add_argument(
        "--services", default=",".join(SERVICES), help="comma-separated services to start"
    )
    parser.add_argument(
        "--robot-id",
        default=None,
        help="robot namespace (default: --config's, $ACCESSIBOT_ROBOT_ID, robot1)",
    )
    parser.add_argument(
        "--connect",
        default=None,
        metavar="ENDPOINT",
        help=f"router endpoint: the router listens and the services connect "
        f"there (default {DEFAULT_LISTEN}, or the Zenoh config files')",
    )
    # the old name of --connect, kept so existing scripts keep working
    parser.add_argument("--endpoint", dest="connect", help=argparse.SUPPRESS)
    parser.add_argument("--no-router", action="store_true", help="connect to a running router")
    parser.add_argument("--config", default=None, help="settings file passed to every service")
    parser.add_argument("--zenoh-config", default=None, help="router's Zenoh JSON5 config")
    parser.add_argument(
        "--services-zenoh-config",
        default=None,
        help="the services' Zenoh JSON5 config (e.g. deploy/robot-services.json5)",
    )
    add_state_dir_argument(parser)
    for name in SERVICES:
        parser.add_argument(
            f"--{name}-args",
            default="",
            metavar="ARGS",
            help=f"extra arguments for {name} (one quoted string)",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    services = [s for s in args.services.split(",") if s]
    unknown = [s for s in services if s not in SERVICES]
    if unknown:
        print(f"accessibot up: error: unknown service(s) {', '.join(unknown)}", file=sys.stderr)
        return 2
    try:
        common = tool_settings("up", args)
        state = state_dir(args.state_dir or common.state_dir)
        private_dir(state / "logs")
    except (ValueError, OSError) as exc:
        print(f"accessibot up: error: {exc}", file=sys.stderr)
        return 2
    robot_id = common.robot_id
    extra = {n: shlex.split(getattr(args, f"{n}_args")) for n in SERVICES}
    specs = system_specs(
        services=services,
        robot_id=robot_id,
        endpoint=args.connect,
        router=not args.no_router,
        extra=extra,
        config=args.config,
        zenoh_config=args.zenoh_config,
        services_zenoh_config=args.services_zenoh_config,
        state_dir=str(state),
    )
    log_path = state / "logs" / time.strftime("up-%Y%m%d-%H%M%S.log")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with open_private(log_path, "w") as log_file:
        out = _Tee(sys.stdout, log_file)
        launcher = Launcher(specs, out=out).start()
        try:
            endpoint = args.connect or (None if args.services_zenoh_config else DEFAULT_LISTEN)
            missing = wait_alive(
                robot_id,
                services,
                connect=[endpoint] if endpoint else None,
                zenoh_config_file=args.services_zenoh_config,
                stop=stop,
            )
            if not stop.is_set():
                tokens = _flag_value(extra["wizard"], "--token-file") or console_token_file(
                    state, robot_id
                )
                out.write(
                    ready_line(
                        services, missing, robot_id, endpoint, extra["wizard"], log_path, tokens
                    )
                    + "\n"
                )
                out.flush()
            stop.wait()
        finally:
            launcher.stop()
            restarts = sum(launcher.restarts().values())
            out.write(
                f"accessibot up: stopped {len(specs)} processes ({restarts} restarts); "
                f"log in {log_path}, session logs in {state / 'behaviour'}\n"
            )
            out.flush()
    return 0


def _flag_value(args: list[str], flag: str) -> str | None:
    """The value of `flag` in an argument list (``--flag V`` or ``--flag=V``), or None."""
    for i, a in enumerate(args):
        if a == flag and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return None


def ready_line(
    services: list[str],
    missing: list[str],
    robot_id: str,
    endpoint: str | None,
    wizard_args: list[str],
    log_path,
    token_file,
) -> str:
    """The one line `up` prints once every service is alive (or the wait gave up)."""
    parts = [
        f"accessibot up: {'ready' if not missing else 'started'}: "
        f"{len(services) - len(missing)} of {len(services)} services alive as {robot_id!r}"
        f" on {endpoint or 'the Zenoh config files endpoints'}"
    ]
    if missing:
        parts.append(f"not alive yet: {', '.join(missing)} (see {log_path})")
    url = console_url(wizard_args) if "wizard" in services else None
    if url:
        parts.append(f"operator console {url} (open the tokenised URL in {token_file})")
    parts.append("stop with Ctrl-C (or SIGTERM)")
    return "; ".join(parts)


if __name__ == "__main__":
    sys.exit(main())
