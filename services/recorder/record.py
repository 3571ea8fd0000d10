"""`accessibot record OUT.mcap`: store every message on the bus (raw payload, key, times)."""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
import time
from pathlib import Path

import zenoh

from schemas.codec import DecodeError, decode
from schemas.sensor import RgbdFrame
from schemas.topics import RGBD_FRAME, check_robot_id, robot_keys
from services.runtime.client import add_bus_arguments, open_client, stop_on_signals
from services.runtime.service import setup_logging
from services.runtime.session import BusConfigError

from .mcap_io import RecordingWriter
from .start_state import StartState

log = logging.getLogger(__name__)


class Recorder:
    """Subscribe to a key expression and append every sample to an MCAP file.

    The Zenoh callback only queues the bytes; a writer thread does the file I/O, so recording
    never slows the bus down.
    """

    def __init__(self, session: zenoh.Session, path: str | Path, keys: str, *,
                 viewer: bool = False) -> None:
        self._writer = RecordingWriter(path)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._viewer = viewer
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        start_ns = time.time_ns()
        self._sub = session.declare_subscriber(keys, self._on_sample)
        # the latched samples and a background from before the start (reprocessing needs them)
        self.start_state = StartState(session, keys, lambda *rec: self._queue.put(rec),
                                      start_ns=start_ns)

    @property
    def count(self) -> int:
        return self._writer.count

    def _on_sample(self, sample: zenoh.Sample) -> None:
        ts = sample.timestamp
        pub_ns = int(ts.get_time().timestamp() * 1e9) if ts is not None else time.time_ns()
        self._queue.put((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(), pub_ns))

    def _drain(self) -> None:
        while not (self._stop.is_set() and self._queue.empty()):
            try:
                key, payload, log_ns, pub_ns = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            self._writer.write(key, payload, log_time_ns=log_ns, publish_time_ns=pub_ns)
            if self._viewer and key.endswith("/" + RGBD_FRAME.suffix):
                self._write_viewer(key, payload, log_ns)

    def _write_viewer(self, key: str, payload: bytes, time_ns: int) -> None:
        try:
            frame = decode(payload, RgbdFrame, max_bytes=RGBD_FRAME.max_bytes)
        except DecodeError:
            return
        robot = key.split("/")[1]
        self._writer.write_viewer_color(robot, frame.color, frame.color_codec, time_ns)
        try:
            from services.sensor.codecs import decode_depth

            depth = decode_depth(frame.depth, frame.depth_codec,
                                 (frame.intrinsics.height, frame.intrinsics.width))
            self._writer.write_viewer_depth(robot, depth.astype("<u2").tobytes(),
                                            frame.intrinsics.width, frame.intrinsics.height,
                                            time_ns)
        except Exception as exc:  # the viewer channel is optional; the bus record is kept
            log.debug("no depth viewer image: %s", exc)

    def close(self) -> None:
        self.start_state.close()
        self._sub.undeclare()
        self._stop.set()
        self._thread.join(timeout=30)
        self._writer.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="accessibot record", description=__doc__)
    parser.add_argument("out", type=Path, help="MCAP file to write")
    parser.add_argument("--robot-id", default="robot1")
    parser.add_argument("--keys", default=None,
                        help="key expression to record (default: everything of the robot)")
    add_bus_arguments(parser)
    parser.add_argument("--viewer", action=argparse.BooleanOptionalAction, default=True,
                        help="add Foxglove viewer channels for colour and depth")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after S seconds")
    args = parser.parse_args(argv)
    setup_logging()
    try:
        keys = args.keys or robot_keys(check_robot_id(args.robot_id))
        zenoh.KeyExpr(keys)
        if not args.out.parent.is_dir():
            raise ValueError(f"{args.out.parent}: no such directory")
        session = open_client(args, retry_s=10)
    except (ValueError, BusConfigError, zenoh.ZError) as exc:
        print(f"accessibot record: error: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    rec = Recorder(session, args.out, keys, viewer=args.viewer)
    log.info("recording %s into %s", keys, args.out)
    stop.wait(args.duration or None)
    rec.close()
    session.close()
    log.info("recorded %d messages", rec.count)
    return 0


if __name__ == "__main__":
    sys.exit(main())
