"""Open Zenoh sessions from service settings or a deploy config file."""

from __future__ import annotations

import json
import logging
import socket
import threading
import time
from pathlib import Path
from typing import Iterable

import zenoh

log = logging.getLogger(__name__)


class BusConfigError(ValueError):
    """The Zenoh configuration cannot be used (one-line message)."""


DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def zenoh_config(
    *,
    mode: str = "client",
    connect: Iterable[str] | None = None,
    listen: Iterable[str] = (),
    config_file: Path | None = None,
    multicast: bool = False,
) -> zenoh.Config:
    """Build a Zenoh config: the deploy file first (if any), then mode and endpoints on top.

    connect: None = the file's endpoints when a file is given, else the local router (7447).
    Multicast scouting is off unless the file says otherwise (deterministic, no cross-talk
    between robots on a LAN); timestamping is on (latched topics need it) unless the file turns
    it off explicitly; scouting delay 0 (fast open).
    """
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise BusConfigError(f"zenoh config {path}: no such file")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as exc:
            raise BusConfigError(f"zenoh config {path}: {exc}".splitlines()[0]) from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    if connect is None:
        connect = [] if config_file is not None or mode == "router" else [DEFAULT_CONNECT]
    connect, listen = list(connect), list(listen)
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if config_file is None:
        conf.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
        conf.insert_json5("scouting/delay", "0")
    if json.loads(conf.get_json("timestamping/enabled")) is None:
        # latched topics (zenoh.ext caches) need timestamps; fill in what a file leaves unset
        conf.insert_json5("timestamping/enabled", "true")
    return conf


def open_session(
    conf: zenoh.Config, *, retry_s: float = 0.0, stop: threading.Event | None = None
) -> zenoh.Session:
    """Open a session; with ``retry_s`` > 0 keep retrying (e.g. router not up yet)."""
    deadline = time.monotonic() + retry_s
    delay = 0.1
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as exc:
            if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
                raise BusConfigError(f"cannot open Zenoh session: {exc}".splitlines()[0]) from None
            log.info(
                "bus not reachable yet (%s); retrying in %.1f s", str(exc).split(" at ")[0], delay
            )
            if stop is not None:
                stop.wait(delay)
            else:
                time.sleep(delay)
            delay = min(delay * 2, 2.0)


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (for test routers)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
