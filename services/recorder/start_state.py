"""What a recording needs from before it started, so that a later run can reprocess it.

A recording may start at any time, long after perception learnt its background and after the
latched state (the current static pose and level, the interaction state with the participant
id and behaviour type) was published. At start the recorder therefore

- fetches the cached sample of every latched topic its keys cover (zenoh.ext history of the
  advanced publishers) and records it with its original timestamp (``latched=False`` leaves
  that to the caller: `record` gets them through services/runtime/bus_tap.py);
- asks the sensor for empty-scene depth frames with a BackgroundRequest of its own request id
  (perception takes only replies to its own id, so this never disturbs the live run) and
  repeats the request until the reply is complete or ``timeout_s`` passes; the replies reach
  the recording through its ordinary subscription. Each reply frame carries the intrinsics and
  the gravity; the colour frames carry the session id.

Samples are handed to ``write(key, payload, log_time_ns, publish_time_ns)``.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from typing import Callable

import zenoh
import zenoh.ext as zext

from schemas import topics
from schemas.codec import DecodeError, decode, encode
from schemas.sensor import BackgroundFrame, BackgroundRequest

log = logging.getLogger(__name__)
Write = Callable[[str, bytes, int, int], None]


def robot_of(keys: str) -> str | None:
    """The robot id named by a key expression (None when it is a wildcard or absent)."""
    parts = keys.split("/")
    if len(parts) >= 2 and parts[0] == topics.ROOT and "*" not in parts[1] and parts[1]:
        return parts[1]
    return None


class StartState:
    """Fetches the latched samples and a background for a recording that starts now."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: str,
        write: Write,
        *,
        start_ns: int,
        background_frames: int = 30,
        timeout_s: float = 10.0,
        retry_s: float = 2.0,
        latched: bool = True,
    ) -> None:
        self._write, self._start_ns = write, start_ns
        self._stop = threading.Event()
        self.background_done = threading.Event()
        self.latched_samples = 0
        want = zenoh.KeyExpr(keys)
        robot = robot_of(keys)
        segment = robot or "*"
        self._subs = []
        for t in topics.ALL_TOPICS:
            key = f"{topics.ROOT}/{segment}/{t.suffix}"
            if latched and t.latched and want.intersects(zenoh.KeyExpr(key)):
                self._subs.append(
                    zext.declare_advanced_subscriber(
                        session,
                        key,
                        self._on_history,
                        history=zext.HistoryConfig(detect_late_publishers=False, max_samples=1),
                    )
                )
        self.request_id = f"record-{uuid.uuid4().hex[:10]}"
        self._thread = None
        bg_key = topics.BACKGROUND_FRAME.key(robot) if robot else None
        if bg_key and want.intersects(zenoh.KeyExpr(bg_key)):
            self._bg_sub = session.declare_subscriber(bg_key, self._on_background)
            # REMOTE: the request goes to the sensor, not into this recording
            self._req_pub = session.declare_publisher(
                topics.BACKGROUND_REQUEST.key(robot),
                allowed_destination=zenoh.Locality.REMOTE,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self._thread = threading.Thread(
                target=self._request_background,
                args=(background_frames, timeout_s, retry_s),
                name="recorder:background",
                daemon=True,
            )
            self._thread.start()
        else:
            self._bg_sub = self._req_pub = None
            log.info(
                "recording keys %s cover no single robot's sensor/background: "
                "no background requested",
                keys,
            )

    # Zenoh threads: decode little, never block.
    def _on_history(self, sample: zenoh.Sample) -> None:
        ts = sample.timestamp
        pub_ns = int(ts.get_time().timestamp() * 1e9) if ts is not None else None
        if pub_ns is None or pub_ns >= self._start_ns:
            return  # published after the start: the recording's own subscription has it
        self._write(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(), pub_ns)
        self.latched_samples += 1

    def _on_background(self, sample: zenoh.Sample) -> None:
        try:
            f = decode(
                sample.payload.to_bytes(),
                BackgroundFrame,
                max_bytes=topics.BACKGROUND_FRAME.max_bytes,
            )
        except DecodeError:
            return
        if f.request_id == self.request_id and f.index == f.total - 1:
            self.background_done.set()

    def _request_background(self, count: int, timeout_s: float, retry_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        req = encode(
            BackgroundRequest(request_id=self.request_id, count=count, requester="recorder")
        )
        while not self._stop.is_set() and time.monotonic() < deadline:
            self._req_pub.put(req)
            if self.background_done.wait(retry_s) or self._stop.is_set():
                break
        if self.background_done.is_set():
            log.info("background of %d frames recorded (request %s)", count, self.request_id)
        elif not self._stop.is_set():
            log.warning(
                "no sensor answered the background request within %.0f s: the "
                "recording cannot be reprocessed without a background",
                timeout_s,
            )

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for s in (*self._subs, self._bg_sub, self._req_pub):
            if s is not None:
                try:
                    s.undeclare()
                except Exception:  # session already closed
                    pass
