"""Bus latency and throughput through a real Zenoh router, publisher and subscriber in separate
processes (spawned, so Zenoh's shared-memory transport between processes is used as in a
deployment).

    python bench/bus.py [--seconds 2.0] [--no-shm] [--json OUT]

Cases: SpeechInput and AccessibilityLevel (small, reliable) and 640x480 RGB-D frames in this
project's encoding (RgbdFrame: JPEG colour + zstd depth via services.sensor.codecs) with
``reliable`` (every frame, publisher blocks) and ``latest`` (publisher drops under congestion,
subscriber keeps only the newest) delivery. Each case runs two phases: ``paced`` (200 msg/s small,
30 fps frames: the latency a service sees) and ``flood`` (publish as fast as possible: the
throughput). Messages go through the runtime's typed ``Bus`` (encode, size check, decode,
validate); latency = callback time minus the message's own time stamp (same host clock).
Baseline, measured in the same run: raw Zenoh put/subscribe of the same bytes, paced; the table's
``x raw`` column is the typed median latency over the raw one.
Run time: 11 phases of --seconds plus ~0.7 s each and process start-up (~30 s by default).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path
from statistics import median

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

ROBOT = "bench"
WARMUP_S = 0.3  # samples of the first WARMUP_S of a phase are not measured
PACED_HZ = {"speech": 200.0, "level": 200.0, "rgbd": 30.0}
#: (message, delivery) cases of the table, in order
CASES = [("speech", "reliable"), ("level", "reliable"), ("rgbd", "reliable"), ("rgbd", "latest")]


# --- messages (built in the publisher process) --------------------------------------------------


def synthetic_frame_parts(seed: int = 0) -> dict:
    """Encoded colour and depth of a deterministic 640x480 scene: ~50 KB JPEG q80, ~150-250 KB
    depth in the sensor's default codec (services.sensor.codecs.DEFAULT_DEPTH_CODEC)."""
    import cv2
    import numpy as np

    from services.sensor.codecs import DEFAULT_DEPTH_CODEC, encode_color, encode_depth

    rng = np.random.default_rng(seed)
    h, w = 480, 640
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    bgr = np.stack([xx / w * 200 + 30, yy / h * 180 + 40, (xx + yy) % 160 + 50], -1)
    bgr += rng.normal(0.0, 10.0, (h, w, 3))
    for _ in range(12):
        cx, cy, r = (int(v) for v in (rng.integers(0, w), rng.integers(0, h), rng.integers(20, 90)))
        cv2.circle(bgr, (cx, cy), r, tuple(float(v) for v in rng.integers(0, 255, 3)), -1)
    bgr = np.clip(bgr, 0, 255).astype(np.uint8)
    depth = 1500 + 800 * (yy / h) + 300 * np.sin(xx / 60) + rng.normal(0.0, 1.5, (h, w))
    depth[(xx - 320) ** 2 + (yy - 260) ** 2 < 120**2] -= 600  # a person in front of a wall
    depth = (np.round(depth / 3.0) * 3.0).astype(np.uint16)  # a structured-light sensor's steps
    depth[:, :20] = 0  # the sensor's blind band
    return {
        "color": encode_color(bgr, "jpeg", quality=80),
        "color_codec": "jpeg",
        "depth": encode_depth(depth, DEFAULT_DEPTH_CODEC),
        "depth_codec": DEFAULT_DEPTH_CODEC,
        "width": w,
        "height": h,
    }


class MessageMaker:
    """``make(kind, i)`` -> a fresh message stamped now (latency is taken from that stamp)."""

    def __init__(self) -> None:
        from schemas import PoseComponents

        self._frame = synthetic_frame_parts()
        self._components = PoseComponents(
            lower_trunk="T",
            upper_trunk="N",
            lean="forward",
            arms="T",
            lower_trunk_angle_deg=1.5,
            upper_trunk_angle_deg=7.0,
            lean_toward_deg=12.0,
            lean_side_deg=-2.0,
            arms_offset_m=-0.12,
        )

    def make(self, kind: str, i: int):
        from schemas import AccessibilityLevel, CameraIntrinsics, RgbdFrame, SpeechInput

        now = time.time()
        if kind == "speech":
            return SpeechInput(
                input_id=f"s{i}",
                transcript="yes, I would like that, thank you",
                category="positive",
                sent_time_s=now,
            )
        if kind == "level":
            return AccessibilityLevel(
                level="IV",
                finer=11,
                components=self._components,
                method="multimodal",
                pose_id=i,
                start_frame=i,
                stream_time_s=i / 30,
                capture_time_s=now,
            )
        f = self._frame
        return RgbdFrame(
            session_id="bench",
            frame_index=i,
            stream_time_s=i / 30,
            capture_time_s=now,
            intrinsics=CameraIntrinsics(
                width=f["width"], height=f["height"], fx=525.0, fy=525.0, cx=319.5, cy=239.5
            ),
            color_codec=f["color_codec"],
            color=f["color"],
            depth_codec=f["depth_codec"],
            depth=f["depth"],
        )


def _topic(kind: str):
    from schemas import topics

    return {"speech": topics.SPEECH, "level": topics.LEVEL, "rgbd": topics.RGBD_FRAME}[kind]


def _stamp(msg) -> float:
    return msg.sent_time_s if hasattr(msg, "sent_time_s") else msg.capture_time_s


def _session(endpoint: str, shm: bool):
    from services.runtime.session import open_session, zenoh_config

    conf = zenoh_config(mode="client", connect=[endpoint])
    conf.insert_json5("transport/shared_memory/enabled", json.dumps(shm))
    return open_session(conf, retry_s=10.0)


# --- worker processes ---------------------------------------------------------------------------


def subscriber_main(endpoint: str, shm: bool, cmds, results) -> None:
    """Commands: ("sub", kind, delivery|"raw") -> "ready"; ("report",) -> stats; ("quit",)."""
    import threading

    from services.runtime import Bus, HealthReporter

    session = _session(endpoint, shm)
    bus = Bus(session, ROBOT, HealthReporter("bench-sub"))
    lock = threading.Lock()
    state = {"lat": [], "t0": 0.0, "total": 0, "t_any": 0.0}
    current = None

    def record(stamp: float) -> None:
        now = time.time()
        with lock:
            state["total"] += 1
            state["t_any"] = now
            if now >= state["t0"]:
                state["lat"].append((now, (now - stamp) * 1e3))

    while True:
        cmd = cmds.get()
        if cmd[0] == "quit":
            break
        if cmd[0] == "sub":
            _, kind, delivery, start_at = cmd
            with lock:
                state.update(lat=[], t0=start_at, total=0, t_any=time.time())
            if delivery == "raw":

                def on_raw(sample) -> None:
                    record(float(sample.payload.to_bytes()[:24].decode()))

                current = session.declare_subscriber(_topic(kind).key(ROBOT), on_raw)
            else:
                current = bus.subscribe(
                    _topic(kind), lambda m: record(_stamp(m)), latest=(delivery == "latest")
                )
            results.put("ready")
        elif cmd[0] == "report":
            deadline = time.time() + 5.0  # let a reliable backlog drain: 0.3 s of quiet
            while time.time() < deadline and time.time() - state["t_any"] < 0.3:
                time.sleep(0.05)
            if current is not None:
                (current.undeclare if hasattr(current, "undeclare") else current.close)()
                current = None
            with lock:
                results.put((list(state["lat"]), state["total"]))
    bus.close()
    session.close()


def publisher_main(endpoint: str, shm: bool, cmds, results) -> None:
    """Commands: ("pub", kind, delivery|"raw", rate_hz|0, seconds) -> stats; ("quit",)."""
    import zenoh

    from schemas.codec import encode
    from services.runtime import Bus, HealthReporter

    session = _session(endpoint, shm)
    bus = Bus(session, ROBOT, HealthReporter("bench-pub"))
    maker = MessageMaker()
    results.put("ready")
    while True:
        cmd = cmds.get()
        if cmd[0] == "quit":
            break
        _, kind, delivery, rate, seconds = cmd
        topic = _topic(kind)
        if delivery == "raw":
            raw = session.declare_publisher(
                topic.key(ROBOT), congestion_control=zenoh.CongestionControl.BLOCK
            )
            body = encode(maker.make(kind, 0))
            put = lambda i, raw=raw, body=body: raw.put(  # noqa: E731
                f"{time.time():<24.6f}".encode() + body
            )
            undeclare = raw.undeclare
        else:
            pub = bus.publisher(topic, reliable=(delivery == "reliable"))
            put = lambda i, pub=pub, kind=kind: pub.put(maker.make(kind, i))  # noqa: E731
            undeclare = pub.undeclare
        time.sleep(0.2)  # declarations settle (the subscriber is already up)
        period = 1.0 / rate if rate else 0.0
        n, t0 = 0, time.perf_counter()
        next_t = t0
        while time.perf_counter() - t0 < seconds:
            put(n)
            n += 1
            if period:
                next_t += period
                delay = next_t - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
        elapsed = time.perf_counter() - t0
        undeclare()
        results.put(dict(sent=n, elapsed=elapsed, size=len(encode(maker.make(kind, 0)))))
    bus.close()
    session.close()


# --- orchestration ------------------------------------------------------------------------------


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100) of a non-empty list."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


def run(seconds: float = 2.0, shm: bool = True) -> list[dict]:
    from services.runtime import free_tcp_port
    from services.runtime.router import open_router

    port = free_tcp_port()
    router = open_router([f"tcp/127.0.0.1:{port}"])
    endpoint = f"tcp/127.0.0.1:{port}"
    ctx = mp.get_context("spawn")
    sub_q, pub_q, sub_r, pub_r = ctx.Queue(), ctx.Queue(), ctx.Queue(), ctx.Queue()
    sub = ctx.Process(target=subscriber_main, args=(endpoint, shm, sub_q, sub_r), daemon=True)
    pub = ctx.Process(target=publisher_main, args=(endpoint, shm, pub_q, pub_r), daemon=True)
    sub.start()
    pub.start()
    rows: list[dict] = []
    try:
        assert pub_r.get(timeout=60) == "ready"
        plan = [(k, d, ph) for k, d in CASES for ph in ("paced", "flood")]
        plan += [(k, "raw", "paced") for k in ("speech", "level", "rgbd")]
        for kind, delivery, phase in plan:
            rate = PACED_HZ[kind] if phase == "paced" else 0.0
            sub_q.put(("sub", kind, delivery, time.time() + 0.2 + WARMUP_S))
            assert sub_r.get(timeout=30) == "ready"
            pub_q.put(("pub", kind, delivery, rate, seconds))
            sent = pub_r.get(timeout=seconds + 60)
            sub_q.put(("report",))
            got, total = sub_r.get(timeout=60)
            # the receive rate over the receiving window (a reliable backlog drains after the
            # publisher stops; that is the rate the consumer sustains)
            window = got[-1][0] - got[0][0] if len(got) > 1 else float("inf")
            lat = [ms for _, ms in got] or [float("nan")]
            recv = (len(got) - 1) / window if len(got) > 1 else 0.0
            rows.append(
                dict(
                    message=kind,
                    delivery=delivery,
                    phase=phase,
                    bytes=sent["size"],
                    sent_per_s=sent["sent"] / sent["elapsed"],
                    recv_per_s=recv,
                    mb_per_s=recv * sent["size"] / 1e6,
                    median_ms=median(lat),
                    p99_ms=percentile(lat, 99),
                    samples=len(got),
                    lost=sent["sent"] - total,
                )
            )
    finally:
        for q in (sub_q, pub_q):
            q.put(("quit",))
        for p in (pub, sub):
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
        router.close()
    raw = {r["message"]: r["median_ms"] for r in rows if r["delivery"] == "raw"}
    for r in rows:
        paced = r["phase"] == "paced" and r["message"] in raw
        r["x_raw"] = r["median_ms"] / raw[r["message"]] if paced else float("nan")
    return rows


def frame_sizes() -> tuple[int, int, str]:
    parts = synthetic_frame_parts()
    return len(parts["color"]), len(parts["depth"]), parts["depth_codec"]


def _fmt(x: float) -> str:
    return "-" if x != x else f"{x:.2f}"


def print_table(rows: list[dict], seconds: float, shm: bool) -> None:
    color, depth, codec = frame_sizes()
    print(
        f"bus bench: router in-process, pub/sub in 2 spawned processes, {seconds:.1f} s per "
        f"phase, shared memory {'on' if shm else 'off'}; rgbd frame = JPEG {color / 1e3:.0f} KB"
        f" + {codec} depth {depth / 1e3:.0f} KB"
    )
    head = (
        f"{'message':<8} {'delivery':<9} {'phase':<6} {'bytes':>7} {'sent/s':>8} {'recv/s':>8} "
        f"{'MB/s':>7} {'median ms':>10} {'p99 ms':>8} {'x raw':>6} {'not recv':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['message']:<8} {r['delivery']:<9} {r['phase']:<6} {r['bytes']:>7} "
            f"{r['sent_per_s']:>8.0f} "
            f"{r['recv_per_s']:>8.0f} {r['mb_per_s']:>7.1f} {r['median_ms']:>10.2f} "
            f"{r['p99_ms']:>8.2f} {_fmt(r['x_raw']):>6} {r['lost']:>8}"
        )
    print(
        "bytes: encoded message; MB/s = received messages x bytes; recv/s, median and p99 are "
        "taken in the subscriber's callback after decoding and validation (first "
        f"{WARMUP_S} s of each phase not counted); x raw = median / raw-Zenoh median (paced); "
        "flood latency on reliable rows is queueing behind the backlog; not recv = sent - "
        "received (latest: dropped by design)."
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each phase, s")
    parser.add_argument("--no-shm", action="store_true", help="disable Zenoh shared memory")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)
    if not 0.5 <= args.seconds <= 30:
        print("bench/bus.py: error: --seconds must be within 0.5..30", file=sys.stderr)
        return 2
    rows = run(args.seconds, shm=not args.no_shm)
    print_table(rows, args.seconds, not args.no_shm)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
