"""A frame in two calls: the part boxes and events (`process_parts`), then the hold stage
(`process_hold`). Offline, the two in a row read exactly what `process` reads; live, the
perception service publishes a declaring frame's start event and model before its part boxes,
and every other frame's part boxes before its hold stage, through a real router. One small
generated session (the golden file's first).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from schemas import BackgroundFrame, CameraIntrinsics, FrameParts, RgbdFrame, StaticPose, topics
from schemas import StaticPoseEvent as StaticPoseEventMsg
from services.perception.pipeline import PerceptionPipeline
from services.perception.service import PerceptionService, PerceptionSettings
from services.runtime import Service, ServiceThread, wait_until
from services.sensor.codecs import encode_color, encode_depth
from services.sensor.generate import main as generate
from services.sensor.session_format import SessionReader

pytest.importorskip("services.sensor.world")
#: Rendering 120 frames and running them three times: ~30 s alone, minutes on a loaded machine.
pytestmark = pytest.mark.timeout(900)

GENERATE_ARGS = ["--sessions", "1", "--seed", "4242", "--seconds", "12", "--fps", "10"]
STAGES = ("decode", "background", "persons", "segmentation", "static_pose", "ellipsoids")


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> SessionReader:
    root = tmp_path_factory.mktemp("parts_before_hold")
    assert generate([str(root), *GENERATE_ARGS, "--background", "5", "--label-margin"]) == 0
    return SessionReader(next(root.glob("session_*")))


def _pipeline(reader: SessionReader) -> PerceptionPipeline:
    pipe = PerceptionPipeline(reader.intrinsics, fps=float(reader.meta.fps), gravity=reader.gravity)
    pipe.set_background(reader.background())
    return pipe


@pytest.fixture(scope="module")
def offline(session):
    """Each frame's result from `process` and from `process_parts` then `process_hold`, with
    what the first call alone had given (static pose, timings)."""
    whole, split = _pipeline(session), _pipeline(session)
    out = []
    for f in session:
        kw = {"frame_index": f.index, "time_s": f.timestamp_s}
        a = whole.process(f.color_bgr, f.depth_mm, **kw)
        b = split.process_parts(f.color_bgr, f.depth_mm, **kw)
        before = (b.static_pose, set(b.timings_ms))
        assert split.process_hold(b) is b
        out.append((a, b, before))
    return out


def _same_model(a, b) -> None:
    assert (a.pose_id, a.start_frame, a.declared_frame) == (
        b.pose_id,
        b.start_frame,
        b.declared_frame,
    )
    assert (a.spread, a.confidence) == (b.spread, b.confidence)
    assert set(a.ellipsoids) == set(b.ellipsoids)
    for part, ea in a.ellipsoids.items():
        eb = b.ellipsoids[part]
        for attr in ("center", "axes", "rotation"):
            assert np.array_equal(getattr(ea, attr), getattr(eb, attr)), (part, attr)


@pytest.mark.slow
def test_the_two_calls_read_what_process_reads(offline):
    n_models = 0
    for a, b, _ in offline:
        assert (a.frame_index, a.state, a.flags) == (b.frame_index, b.state, b.flags)
        assert a.part_boxes == b.part_boxes
        assert a.events == b.events
        assert set(a.timings_ms) == set(b.timings_ms)
        assert (a.static_pose is None) == (b.static_pose is None), a.frame_index
        if a.static_pose is not None:
            _same_model(a.static_pose, b.static_pose)
            n_models += 1
    assert n_models >= 2  # the session declares two poses: the comparison holds models


def test_the_first_call_has_the_events_and_boxes_and_the_second_the_model(offline):
    declaring = [
        (b, before) for _, b, before in offline if any(e.kind == "start" for e in b.events)
    ]
    assert len(declaring) >= 2
    for b, (pose_before, stages_before) in declaring:
        assert pose_before is None and "ellipsoids" not in stages_before
        assert "static_pose" in stages_before and any(v is not None for v in b.part_boxes.values())
        assert b.static_pose is not None and b.static_pose.declared_frame == b.frame_index
        assert "ellipsoids" in b.timings_ms


def test_a_skipped_or_foreign_hold_stage_is_refused(session):
    pipe = _pipeline(session)
    f0, f1 = session[0], session[1]
    res = pipe.process_parts(f0.color_bgr, f0.depth_mm, frame_index=0, time_s=f0.timestamp_s)
    with pytest.raises(RuntimeError, match="frame 0: process_hold not called"):
        pipe.process_parts(f1.color_bgr, f1.depth_mm, frame_index=1, time_s=f1.timestamp_s)
    other = _pipeline(session).process(f0.color_bgr, f0.depth_mm, frame_index=0, time_s=0.0)
    with pytest.raises(RuntimeError, match="not the last process_parts result"):
        pipe.process_hold(other)
    assert pipe.process_hold(res) is res  # the pending frame still completes
    pipe.process(f1.color_bgr, f1.depth_mm, frame_index=1, time_s=f1.timestamp_s)


def _intrinsics(reader: SessionReader) -> CameraIntrinsics:
    k = reader.intrinsics
    return CameraIntrinsics(
        **{n: k[n] for n in ("width", "height", "fx", "fy", "cx", "cy")}, depth_scale=0.001
    )


def _rgbd(reader: SessionReader, f, intr: CameraIntrinsics) -> RgbdFrame:
    g = reader.gravity
    return RgbdFrame(
        session_id="parts-before-hold",
        frame_index=f.index,
        stream_time_s=f.timestamp_s,
        capture_time_s=time.time(),
        intrinsics=intr,
        color_codec="png",  # lossless: the service reads what the offline pipeline read
        color=encode_color(f.color_bgr, "png"),
        depth_codec="zstd",
        depth=encode_depth(f.depth_mm, "zstd"),
        gravity=None if g is None else tuple(float(v) for v in g),
        fps=float(reader.meta.fps),
    )


class PutOrder:
    """Records the order of the service's puts on its publishers (which still publish)."""

    def __init__(self, svc: PerceptionService) -> None:
        self.puts: list[tuple[str, object]] = []
        self._lock = threading.Lock()
        for name in ("parts_pub", "event_pub", "pose_pub"):
            pub = getattr(svc, name)
            pub.put = self._recording(pub.topic.suffix, pub.put)

    def _recording(self, suffix: str, put):
        def recorded(msg) -> None:
            with self._lock:
                self.puts.append((suffix, msg))
            put(msg)

        return recorded

    def first(self, suffix: str, pred) -> int:
        """The position of the first put on `suffix` whose message satisfies `pred`."""
        with self._lock:
            hits = [i for i, (s, m) in enumerate(self.puts) if s == suffix and pred(m)]
        assert hits, suffix
        return hits[0]


def test_the_service_publishes_a_declaring_frames_model_first_and_other_frames_parts_first(
    session, offline, router, settings_for
):
    svc = PerceptionService(settings_for(router, PerceptionSettings, reliable=True))
    thread = ServiceThread(svc).start()
    client = Service(settings_for(router))
    client.name = "client"
    client.open()
    try:
        order = PutOrder(svc)
        parts: dict[int, FrameParts] = {}
        poses: list[StaticPose] = []
        events: list[StaticPoseEventMsg] = []
        bus = client.bus
        bus.subscribe(
            topics.FRAME_PARTS, lambda m: parts.__setitem__(m.frame_index, m), latest=False
        )
        bus.subscribe(topics.STATIC_POSE, poses.append, latest=False)
        bus.subscribe(topics.STATIC_POSE_EVENT, events.append, latest=False)
        intr = _intrinsics(session)
        bg_pub = bus.publisher(topics.BACKGROUND_FRAME)
        background = [encode_depth(d, "zstd") for d in session.background()]

        def answer(req) -> None:  # the sensor's part: the empty scene, on request
            for i, depth in enumerate(background):
                bg_pub.put(
                    BackgroundFrame(
                        request_id=req.request_id,
                        index=i,
                        total=len(background),
                        intrinsics=intr,
                        depth_codec="zstd",
                        depth=depth,
                    )
                )

        bus.subscribe(topics.BACKGROUND_REQUEST, answer, latest=False)
        assert wait_until(lambda: svc.health.snapshot().counters.get("backgrounds"), 20.0)
        pub = bus.publisher(topics.RGBD_FRAME, reliable=True)
        assert bus.wait_for_subscribers(pub)
        for f in session:
            pub.put(_rgbd(session, f, intr))
        n = len(session)
        assert wait_until(lambda: len(parts) == n, 300.0), f"{len(parts)} of {n} frames' parts"
        want = [a.static_pose for a, _, _ in offline if a.static_pose is not None]
        assert wait_until(lambda: len(poses) == len(want), 10.0)
        stages = svc.health.snapshot().stages
    finally:
        client.close()
        thread.stop()

    # The live service reads what the offline pipeline reads (lossless frames, every one).
    assert [(p.pose_id, p.declared_frame) for p in poses] == [
        (m.pose_id, m.declared_frame) for m in want
    ]
    for p, m in zip(poses, want, strict=True):
        live = {e.part: e.center for e in p.ellipsoids}
        assert set(live) == set(m.ellipsoids)
        for part, e in m.ellipsoids.items():
            assert np.allclose(live[part], e.center, atol=1e-9), part
    # Health keeps every stage's timing, the hold stage included. A declaring frame is on the
    # pose -> level path: start event, model, then its parts (which carry the hold stage's
    # time). Every other frame's parts go out before its hold stage, so they carry no
    # "ellipsoids" time.
    assert set(STAGES) <= set(stages)
    declared = {m.declared_frame for m in want}
    for d in declared:
        fp = parts[d]
        assert fp.in_static_pose  # the start event was seen before the parts went out
        assert "ellipsoids" in fp.timings_ms
        start = order.first(topics.STATIC_POSE_EVENT.suffix, lambda m, d=d: m.frame_index == d)
        box = order.first(topics.FRAME_PARTS.suffix, lambda m, d=d: m.frame_index == d)
        pose = order.first(topics.STATIC_POSE.suffix, lambda m, d=d: m.declared_frame == d)
        after = order.first(topics.FRAME_PARTS.suffix, lambda m, d=d: m.frame_index == d + 1)
        assert start < pose < box < after, (d, start, box, pose, after)
    others = [fp for i, fp in parts.items() if i not in declared and fp.timings_ms]
    assert others and all("ellipsoids" not in fp.timings_ms for fp in others)
    assert any(fp.in_static_pose for fp in others)  # kept frames of a held pose among them
    assert any(e.event == "start" and e.frame_index in declared for e in events)
