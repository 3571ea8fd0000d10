"""`accessibot record [OUT.mcap]`: the bus into MCAP, exact msgpack channels and Foxglove ones."""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
import time
from pathlib import Path

import zenoh

from schemas.topics import ALL_TOPICS, ROOT, SERVICES, health_topic, robot_keys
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
from services.runtime.state import add_state_dir_argument, private_dir, state_dir

from .mcap_io import RecordingWriter
from .start_state import StartState

log = logging.getLogger(__name__)


class Recorder:
    """Subscribe to a key expression and append every sample to an MCAP file.

    The Zenoh callback only queues the bytes; a writer thread does the file I/O (and, with
    ``viewer``, the Foxglove conversion), so recording never slows the bus down. Every channel
    of the recorded robot is declared at the start, and latched topics' last values are
    written first (services/runtime/bus_tap.py).
    """

    def __init__(
        self, session: zenoh.Session, path: str | Path, keys: str, *, viewer: bool = False
    ) -> None:
        self._writer = RecordingWriter(path)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._viewer = viewer
        self._converters: dict[str, object] = {}
        robot = keys.split("/")[1] if keys.count("/") >= 1 else ""
        if keys.startswith(ROOT + "/") and robot and "*" not in robot and "$" not in robot:
            for topic in (*ALL_TOPICS, *(health_topic(s) for s in SERVICES)):
                self._writer.declare_bus_channel(topic.key(robot))
            self._converter(robot)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        # the latched topics' last values come first through the tap; a background from before
        # the start is asked for separately (reprocessing needs both)
        self._tap = BusTap(session, keys, lambda *sample: self._queue.put(sample))
        self.start_state = StartState(
            session, keys, lambda *rec: self._queue.put(rec), start_ns=time.time_ns(), latched=False
        )

    @property
    def count(self) -> int:
        return self._writer.count

    @property
    def viewer_count(self) -> int:
        return self._writer.viewer_count

    def _converter(self, robot: str):
        conv = self._converters.get(robot)
        if conv is None and self._viewer:
            from .foxglove_channels import FoxgloveConverter

            conv = self._converters[robot] = FoxgloveConverter(robot)
            for spec in conv.channels():
                self._writer.declare_viewer_channel(spec)
        return conv

    def _drain(self) -> None:
        while not (self._stop.is_set() and self._queue.empty()):
            try:
                key, payload, log_ns, pub_ns = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            self._writer.write(key, payload, log_time_ns=log_ns, publish_time_ns=pub_ns)
            parts = key.split("/")
            conv = self._converter(parts[1]) if len(parts) > 1 and parts[0] == ROOT else None
            if conv is not None:
                for msg in conv.convert(key, payload, log_ns):
                    self._writer.write_viewer(msg)

    def close(self) -> None:
        self.start_state.close()
        self._tap.close()
        self._stop.set()
        self._thread.join(timeout=30)
        self._writer.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="accessibot record", description=__doc__, formatter_class=Formatter
    )
    parser.add_argument(
        "out",
        type=Path,
        nargs="?",
        default=None,
        help="MCAP file to write (default: <state dir>/recordings/<robot>-<time>.mcap)",
    )
    parser.add_argument(
        "--keys", default=None, help="key expression to record (default: everything of the robot)"
    )
    add_bus_arguments(parser)
    add_state_dir_argument(parser)
    parser.add_argument(
        "--viewer",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="add the Foxglove channels (images, calibration, boxes, "
        "ellipsoids, skeleton, log, JSON)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="stop after this many seconds (0: at Ctrl-C or SIGTERM)",
    )
    parser.add_argument(
        "--progress-s", type=float, default=5.0, help="seconds between progress lines"
    )
    args = parser.parse_args(argv)
    try:
        settings = tool_settings("record", args)
        setup_logging(settings.log_level)
        keys = args.keys or robot_keys(settings.robot_id)
        zenoh.KeyExpr(keys)
        if not (args.duration >= 0 and args.progress_s > 0):
            raise ValueError("--duration must be >= 0 and --progress-s > 0")
        out = args.out
        if out is None:
            out = (
                state_dir(args.state_dir or settings.state_dir)
                / "recordings"
                / time.strftime(f"{settings.robot_id}-%Y%m%d-%H%M%S.mcap")
            )
            private_dir(out.parent)
        if not out.parent.is_dir():
            raise ValueError(f"{out.parent}: no such directory")
        session = open_client(settings)
    except (ValueError, OSError, BusConfigError, zenoh.ZError) as exc:
        print(f"accessibot record: error: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    t0 = time.monotonic()
    rec = Recorder(session, out, keys, viewer=args.viewer)
    log.info("recording %s into %s (Ctrl-C to stop)", keys, out)
    deadline = t0 + args.duration if args.duration else float("inf")
    while not stop.is_set() and time.monotonic() < deadline:
        stop.wait(min(args.progress_s, max(0.0, deadline - time.monotonic())))
        if not stop.is_set():
            log.info("recording: %d bus messages in %.0f s", rec.count, time.monotonic() - t0)
    rec.close()
    session.close()
    size = out.stat().st_size / 1e6
    print(
        f"accessibot record: wrote {rec.count} bus messages and {rec.viewer_count} Foxglove "
        f"messages ({time.monotonic() - t0:.1f} s, {size:.1f} MB) to {out}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
