"""Foxglove channels: conversions, and a recording read back with the mcap library."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import schemas
from schemas import codec, topics
from schemas.topics import SERVICES, health_topic
from schemas.vocab import PARTS
from services.recorder.foxglove_channels import FoxgloveConverter, json_schema
from services.recorder.foxglove_messages import rotation_to_quaternion
from services.recorder.mcap_io import BUS_ENCODING, read_bus_records
from services.recorder.record import Recorder
from services.runtime import Service, ServiceSettings, open_session, wait_until, zenoh_config
from services.sensor.codecs import encode_color, encode_depth
from tests.foundation.test_schemas import EXAMPLES, INTR, NOW

ROBOT = "robot1"
DEPTH = (np.arange(480 * 640, dtype=np.uint32).reshape(480, 640) % 4000 + 500).astype(np.uint16)
FRAME = schemas.RgbdFrame(
    frame_index=3,
    stream_time_s=0.1,
    capture_time_s=NOW,
    intrinsics=INTR,
    color_codec="jpeg",
    color=encode_color(np.full((480, 640, 3), 120, np.uint8)),
    depth_codec="zstd",
    depth=encode_depth(DEPTH, "zstd"),
)
PARTS_MSG = schemas.FrameParts(
    frame_index=3,
    stream_time_s=0.1,
    capture_time_s=NOW,
    state="ok",
    parts={
        p: schemas.BBox(x0=10 * i, y0=5 + i, x1=10 * i + 8, y1=40 + 3 * i)
        for i, p in enumerate(PARTS)
    },
)
SKELETON = schemas.SkeletonFrame(
    frame_index=1,
    stream_time_s=0.0,
    capture_time_s=NOW,
    joints={
        "HipCenter": (0.0, 0.2, 2.0),
        "Spine": (0.0, 0.0, 2.0),
        "ShoulderCenter": (0.0, -0.3, 2.0),
        "Head": (0.0, -0.5, 2.0),
    },
)
HEALTH = [
    schemas.Health(service=s, instance="h-1", pid=1, started_time_s=NOW, time_s=NOW)
    for s in SERVICES
]


def _messages() -> list[schemas.Message]:
    """One message of every kind (a real frame and seven part boxes), a health per service."""
    keep = [
        m
        for m in EXAMPLES
        if not isinstance(
            m, (schemas.RgbdFrame, schemas.FrameParts, schemas.Health, schemas.SkeletonFrame)
        )
    ]
    return [FRAME, PARTS_MSG, SKELETON, *keep, *HEALTH]


def _key(msg: schemas.Message) -> str:
    if isinstance(msg, schemas.Health):
        return health_topic(msg.service).key(ROBOT)
    return next(t for t in topics.ALL_TOPICS if isinstance(msg, t.message)).key(ROBOT)


def _decoded(path) -> dict[str, list]:
    """topic -> decoded messages in log-time order (protobuf objects, JSON dicts, raw bytes)."""
    factory = DecoderFactory()
    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        for ch in summary.channels.values():
            out.setdefault(ch.topic, [])
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            enc = channel.message_encoding
            if enc == "protobuf":
                value = factory.decoder_for(enc, schema)(message.data)
            elif enc == "json":
                value = json.loads(message.data)
            else:
                assert enc == BUS_ENCODING
                value = codec.decode(message.data)
            out[channel.topic].append((message.log_time, value))
    return out


def test_quaternion_matches_the_rotation():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q *= np.sign(np.linalg.det(q))
        x, y, z, w = rotation_to_quaternion(q)
        r = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        assert np.allclose(r, q, atol=1e-9)


def test_json_schemas_describe_the_json_payloads():
    conv = FoxgloveConverter(ROBOT)
    for msg in _messages():
        schema = json_schema(type(msg))
        got = [
            m
            for m in conv.convert(_key(msg), codec.encode(msg), 1)
            if m.channel.message_encoding == "json"
        ]
        assert len(got) == 1
        body = json.loads(got[0].data)
        assert set(body) <= set(schema["properties"]) and set(schema["required"]) <= set(body)
        assert not any(isinstance(v, str) and len(v) > 1000 for v in body.values())
        assert "$ref" not in json.dumps(schema) and "$defs" not in schema


def test_converter_skips_other_robots_and_bad_payloads():
    conv = FoxgloveConverter(ROBOT)
    assert conv.convert(topics.LEVEL.key("robot2"), codec.encode(EXAMPLES[10]), 1) == []
    assert conv.convert(topics.LEVEL.key(ROBOT), b"\x00garbage", 1) == []
    assert conv.undecodable == 1


def test_recording_has_every_channel_decodable(router, tmp_path):
    level = next(m for m in EXAMPLES if isinstance(m, schemas.AccessibilityLevel))
    pose = next(m for m in EXAMPLES if isinstance(m, schemas.StaticPose))
    # latched values published before the recording starts
    robot = Service(ServiceSettings(connect=[router.endpoint], robot_id=ROBOT))
    robot.name = "probe"
    robot.open()
    session = open_session(zenoh_config(mode="client", connect=[router.endpoint]))
    path = tmp_path / "run.mcap"
    try:
        robot.bus.publisher(topics.LEVEL).put(level)
        robot.bus.publisher(topics.STATIC_POSE).put(pose)
        time.sleep(0.3)
        rec = Recorder(session, path, f"accessibot/{ROBOT}/**", viewer=True)
        sent = [
            m
            for m in _messages()
            if not isinstance(m, (schemas.AccessibilityLevel, schemas.StaticPose))
        ]
        for msg in sent:
            session.put(_key(msg), codec.encode(msg))
        assert wait_until(lambda: rec.count >= len(sent) + 2, 10), rec.count
        rec.close()
    finally:
        session.close()
        robot.close()
    got = _decoded(path)
    empty = sorted(t for t, msgs in got.items() if not msgs)
    assert empty == [], empty
    # a bus and a JSON channel per topic and service health, 8 Foxglove ones; the probe's own
    # health is recorded too (it is on the bus)
    assert (
        len(set(got) - {"accessibot/robot1/probe/health"})
        == 2 * (len(topics.ALL_TOPICS) + len(SERVICES)) + 8
    )
    # exact bus channels under the registered msgpack encoding, replayable
    bus = {r.key for r in read_bus_records(path)}
    assert {_key(m) for m in sent} <= bus and topics.LEVEL.key(ROBOT) in bus
    r = f"/{ROBOT}"
    # latched level and static pose come first, before any live sample
    first_live = min(t for t, _ in got[f"{r}/camera/color"])
    assert got[f"{r}/nisa/level"][0][0] < first_live
    assert got[f"{r}/scene/ellipsoids"][0][0] < first_live
    assert got[f"{r}/nisa/level"][0][1]["finer"] == level.finer
    cal = got[f"{r}/camera/calibration"][0][1]
    assert list(cal.K) == [INTR.fx, 0, INTR.cx, 0, INTR.fy, INTR.cy, 0, 0, 1]
    assert (cal.width, cal.height) == (INTR.width, INTR.height)
    color = got[f"{r}/camera/color"][0][1]
    assert color.format == "jpeg" and bytes(color.data) == FRAME.color
    depth = got[f"{r}/camera/depth"][0][1]
    assert depth.encoding == "16UC1" and np.array_equal(
        np.frombuffer(depth.data, "<u2").reshape(480, 640), DEPTH
    )
    ann = got[f"{r}/camera/part_boxes"][0][1]
    boxes = {(p.points[0].x, p.points[0].y, p.points[2].x, p.points[2].y) for p in ann.points}
    assert boxes == {(b.x0, b.y0, b.x1, b.y1) for b in PARTS_MSG.parts.values()}
    assert {t.text for t in ann.texts} == set(PARTS)
    scene = got[f"{r}/scene/ellipsoids"][0][1]
    assert len(scene.entities) == 7
    sizes = {e.id: e.spheres[0].size for e in scene.entities}
    for e in pose.ellipsoids:
        s = sizes[f"part/{e.part}"]
        assert (s.x, s.y, s.z) == pytest.approx(tuple(2 * a for a in e.axes))
    skel = got[f"{r}/scene/skeleton"][0][1]
    assert len(skel.entities[0].spheres) == 4
    line = [(p.x, p.y, p.z) for p in skel.entities[0].lines[0].points]
    j = SKELETON.joints  # three bones: hip-spine, spine-shoulders, shoulders-head
    assert line == [
        j["HipCenter"],
        j["Spine"],
        j["Spine"],
        j["ShoulderCenter"],
        j["ShoulderCenter"],
        j["Head"],
    ]
    logs = [m.message for _, m in got[f"{r}/log"]]
    assert any("Italian food sounds great!" in m for m in logs)  # the robot
    assert any("fifteen degrees" in m for m in logs)  # the participant, typed
    assert any(m.startswith("session_start") for m in logs)  # the operator
    assert got[f"{r}/behaviour/action"][0][1]["utterance"] == "Italian food sounds great!"
    assert got[f"{r}/sensor/rgbd"][0][1]["frame_index"] == FRAME.frame_index
