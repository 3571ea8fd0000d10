"""Memory under hostile input: a PNG bomb and a background-frame flood, RSS before and after.

    python bench/hostile_memory.py [--flood 1000]

Each case runs in a fresh spawned process and prints its resident set (VmRSS) before, its
peak (VmHWM) after, and the difference:
- ``png-bomb uncapped``: cv2.imdecode of a 10000x10000 PNG (~290 KB): the baseline, what an
  uncapped decode costs;
- ``png-bomb capped``: services.sensor.codecs.decode_color of the same bytes (refused from the
  header);
- ``background flood``: a router and the perception service in the process; a client reads the
  service's background request id off the bus and sends ``--flood`` hostile BackgroundFrames
  (indices up to 10^12, totals above the count asked for, and 8192x8192 frames whose zstd
  stream of 134 MB of zeros is a few KB), then the count of refusals.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def _png_bomb(capped: bool, out) -> None:
    import cv2
    import numpy as np

    from services.sensor.codecs import decode_color
    from tests.fuzz.hostile import png_bomb

    bomb = png_bomb(10_000, 10_000)
    before = _status_kb("VmRSS")
    if capped:
        try:
            decode_color(bomb)
            outcome = "decoded"
        except ValueError as exc:
            outcome = f"refused: {exc}"
    else:
        img = cv2.imdecode(np.frombuffer(bomb, np.uint8), cv2.IMREAD_COLOR)
        outcome = f"decoded {img.shape}"
        del img
    out.put((len(bomb), before, _status_kb("VmHWM"), outcome))


def _flood(n: int, out) -> None:
    import numpy as np

    from schemas import BackgroundFrame, topics
    from services.perception.service import PerceptionService, PerceptionSettings
    from services.runtime import Service, ServiceSettings, ServiceThread, free_tcp_port, wait_until
    from services.runtime.router import open_router
    from services.sensor.codecs import encode_depth
    from tests.fuzz.hostile import intrinsics

    port = free_tcp_port()
    router = open_router([f"tcp/127.0.0.1:{port}"])
    connect = [f"tcp/127.0.0.1:{port}"]
    svc = PerceptionService(PerceptionSettings(connect=connect, mask_rate_hz=0.0))
    thread = ServiceThread(svc).start()
    client = Service(ServiceSettings(connect=connect))
    client.name = "client"
    client.open()
    requests: list = []
    client.bus.subscribe(topics.BACKGROUND_REQUEST, requests.append)
    pub = client.bus.publisher(topics.BACKGROUND_FRAME)
    assert wait_until(lambda: requests, 10.0)
    import zstandard

    tiny = encode_depth(np.zeros((48, 64), np.uint16), "zstd")
    # a zstd stream of 8192 x 8192 zero depths (134 MB), a few KB, made without holding it
    comp = zstandard.ZstdCompressor(level=3).compressobj()
    chunk = bytes(1 << 20)
    big = b"".join(comp.compress(chunk) for _ in range(2 * 8192 * 8192 >> 20)) + comp.flush()
    rng = np.random.default_rng(0)
    before = _status_kb("VmRSS")
    for i in range(n):
        rid = svc._bg_request_id  # what the attacker read on the bus
        kind = i % 3
        if kind == 0:
            msg = BackgroundFrame(
                request_id=rid,
                index=int(rng.integers(0, 10**12)),
                total=10**12 + 1,
                intrinsics=intrinsics(64, 48),
                depth_codec="zstd",
                depth=tiny,
            )
        elif kind == 1:
            msg = BackgroundFrame(
                request_id=rid,
                index=0,
                total=300,
                intrinsics=intrinsics(64, 48),
                depth_codec="zstd",
                depth=tiny,
            )
        else:
            msg = BackgroundFrame(
                request_id=rid,
                index=i % 30,
                total=30,
                intrinsics=intrinsics(8192, 8192),
                depth_codec="zstd",
                depth=big,
            )
        pub.put(msg)
    label = topics.BACKGROUND_FRAME.suffix
    # received is counted before the handler runs, malformed after it refused
    wait_until(lambda: svc.health.count("received", label) >= n, 60.0)
    wait_until(lambda: svc.health.count("malformed", label) >= n, 5.0)
    refused = svc.health.count("malformed", label)
    held = len(svc._bg_frames)
    peak = _status_kb("VmHWM")
    client.close()
    thread.stop()
    router.close()
    out.put((n, before, peak, f"refused {refused} of {n}, {held} frames held"))


def _run(target, *args):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=target, args=(*args, q))
    p.start()
    result = q.get(timeout=300)
    p.join(60)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flood", type=int, default=1000, help="hostile background frames to send")
    args = ap.parse_args(argv)
    if args.flood < 1:
        print("hostile_memory.py: error: --flood must be >= 1", file=sys.stderr)
        return 2
    print(f"{'case':<22} {'input':>10} {'RSS before':>11} {'peak after':>11} {'grew':>9}  outcome")
    rows = [
        ("png-bomb uncapped", _run(_png_bomb, False)),
        ("png-bomb capped", _run(_png_bomb, True)),
        ("background flood", _run(_flood, args.flood)),
    ]
    for name, (size, before, peak, outcome) in rows:
        unit = "B" if name.startswith("png") else "msgs"
        print(
            f"{name:<22} {size:>8} {unit:<2}{before / 1024:>9.0f} MB {peak / 1024:>9.0f} MB "
            f"{(peak - before) / 1024:>7.0f} MB  {outcome}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
