"""`accessibot up`: the router and every service as separate OS processes.

The processes are supervised by supervisor.Launcher (restart on crash with backoff, one merged
prefixed log, SIGTERM then SIGKILL on stop); this module is the command around it: its flags,
the log file in the state folder, the wait until every service is alive and the one ready line.
Ctrl-C / SIGTERM stops everything. `Launcher`, `ProcessSpec` and `system_specs` are importable
from here too.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import threading
import time
from typing import TextIO

from schemas.topics import SERVICES

from .client import Formatter, tool_settings
from .router import DEFAULT_LISTEN
from .signals import stop_on_signals
from .state import add_state_dir_argument, console_token_file, open_private, private_dir, state_dir
from .supervisor import Launcher, ProcessSpec, system_specs

__all__ = ["Launcher", "ProcessSpec", "console_url", "main", "ready_line", "system_specs"]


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
    stop = stop_on_signals()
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
