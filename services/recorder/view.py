"""`accessibot view`: the robot's bus live in Foxglove, through foxglove-sdk's WebSocket server.

The same channels as a recording's Foxglove ones (foxglove_channels.py). In the Foxglove app:
"Open connection" -> Foxglove WebSocket -> ws://127.0.0.1:8765. The server listens on loopback
unless --host says otherwise and advertises no client capability: a viewer cannot publish,
call services or set parameters. A client that subscribes late first gets the latest value of
each latched channel (calibration, level, state, static pose, ellipsoids).
"""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
import time
from pathlib import Path

import foxglove
import zenoh
from foxglove.websocket import ChannelView, Client, ServerListener

from schemas.topics import robot_keys
from services.runtime.bus_tap import BusTap
from services.runtime.client import (
    Formatter,
    add_bus_arguments,
    open_client,
    tool_settings,
)
from services.runtime.service import setup_logging
from services.runtime.session import BusConfigError
from services.runtime.signals import stop_on_signals

from .foxglove_channels import FoxgloveConverter, ViewerMessage

log = logging.getLogger(__name__)
DEFAULT_PORT = 8765


class _Listener(ServerListener):
    """A late subscriber gets the latched channel's last value (the rest: the SDK's no-ops)."""

    def __init__(self, on_subscribe) -> None:
        self._on_subscribe = on_subscribe

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._on_subscribe(channel.topic)


class LiveView:
    """Log one robot's bus, converted, to a Foxglove WebSocket server.

    Zenoh callbacks only queue the samples (at most ``max_queue``; beyond that the newest are
    dropped and counted); one thread converts and logs them.
    """

    def __init__(
        self,
        session: zenoh.Session,
        robot_id: str,
        *,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        max_queue: int = 64,
    ) -> None:
        self.converter = FoxgloveConverter(robot_id)
        self.context = foxglove.Context()
        self._channels = {
            spec.topic: foxglove.Channel(
                spec.topic,
                message_encoding=spec.message_encoding,
                context=self.context,
                schema=foxglove.Schema(
                    name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
                ),
            )
            for spec in self.converter.channels()
        }
        latched = [
            self.converter.calibration,
            self.converter.ellipsoids,
            *(
                self.converter.json[s]
                for s in ("nisa/level", "behaviour/state", "perception/static_pose")
            ),
        ]
        self._latched_topics = {c.topic for c in latched}
        self._last: dict[str, ViewerMessage] = {}
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self.dropped = 0
        self.logged = 0
        self.server = foxglove.start_server(
            name=f"accessibot {robot_id}",
            host=host,
            port=port,
            capabilities=[],
            context=self.context,
            server_listener=_Listener(self._on_subscribe),
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="view", daemon=True)
        self._thread.start()
        self._tap = BusTap(session, robot_keys(robot_id), self._on_sample)

    @property
    def port(self) -> int:
        return self.server.port

    def _on_subscribe(self, topic: str) -> None:
        if topic in self._latched_topics:
            try:
                self._queue.put_nowait(("resend", topic))
            except queue.Full:
                pass

    def _on_sample(self, key: str, payload: bytes, log_ns: int, _pub_ns: int) -> None:
        try:
            self._queue.put_nowait((key, payload, log_ns))
        except queue.Full:
            self.dropped += 1  # a slow viewer never slows the bus

    def _log(self, msg: ViewerMessage) -> None:
        self._channels[msg.channel.topic].log(msg.data, log_time=msg.time_ns)
        self.logged += 1

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                item = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            if item[0] == "resend":
                last = self._last.get(item[1])
                if last is not None:
                    self._log(last)
                continue
            key, payload, log_ns = item
            for msg in self.converter.convert(key, payload, log_ns):
                if msg.channel.topic in self._latched_topics:
                    self._last[msg.channel.topic] = msg
                self._log(msg)

    def close(self) -> None:
        self._tap.close()
        self._stop.set()
        self._thread.join(timeout=5)
        self.server.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="accessibot view", description=__doc__, formatter_class=Formatter
    )
    add_bus_arguments(parser)
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the WebSocket server listens on (loopback: only this "
        "machine's Foxglove can connect)",
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="WebSocket port (0: any)")
    parser.add_argument(
        "--progress-s", type=float, default=10.0, help="seconds between progress lines"
    )
    parser.add_argument(
        "--write-layout",
        type=Path,
        default=None,
        metavar="FILE",
        help="write a Foxglove layout of the robot's channels to FILE and exit "
        "(Foxglove: Layouts -> Import from file)",
    )
    args = parser.parse_args(argv)
    try:
        settings = tool_settings("view", args)
        setup_logging(settings.log_level)
        if args.write_layout is not None:
            from .foxglove_layout import robot_layout

            args.write_layout.write_text(robot_layout(settings.robot_id).to_json() + "\n")
            print(
                f"accessibot view: Foxglove layout of robot {settings.robot_id!r} written to "
                f"{args.write_layout}"
            )
            return 0
        if not (0 <= args.port <= 65535 and args.progress_s > 0):
            raise ValueError("--port must be in 0-65535 and --progress-s > 0")
        session = open_client(settings)
    except (ValueError, BusConfigError) as exc:
        print(f"accessibot view: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"accessibot view: error: {args.write_layout}: {exc.strerror}", file=sys.stderr)
        return 2
    try:
        view = LiveView(session, settings.robot_id, host=args.host, port=args.port)
    except Exception as exc:  # the SDK raises its own error types for a port in use
        session.close()
        print(
            f"accessibot view: error: cannot listen on {args.host}:{args.port}: "
            f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
            file=sys.stderr,
        )
        return 2
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(
        f"accessibot view: robot {settings.robot_id!r} live at ws://{host}:{view.port} "
        "(Foxglove: Open connection -> Foxglove WebSocket); Ctrl-C to stop",
        flush=True,
    )
    stop = stop_on_signals()
    t0 = time.monotonic()
    while not stop.wait(args.progress_s):
        log.info("view: %d messages sent to viewers, %d dropped", view.logged, view.dropped)
    view.close()
    session.close()
    print(
        f"accessibot view: stopped after {time.monotonic() - t0:.0f} s, {view.logged} "
        f"messages sent, {view.dropped} dropped",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
