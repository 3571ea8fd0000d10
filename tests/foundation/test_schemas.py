"""Every message round-trips through the codec; bad payloads fail with DecodeError."""

from __future__ import annotations

import time

import numpy as np
import pytest
from pydantic import ValidationError

import schemas
from schemas import codec, topics
from schemas.base import MESSAGE_TYPES
from schemas.vocab import PARTS, STAGES

NOW = time.time()
INTR = schemas.CameraIntrinsics(width=640, height=480, fx=525, fy=525, cx=319.5, cy=239.5)
COMPONENTS = schemas.PoseComponents(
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
SPREAD = schemas.HoldSpread(
    lower_trunk_deg=1.2,
    upper_trunk_deg=2.5,
    lean_toward_deg=0.8,
    lean_side_deg=0.6,
    arms_m=0.01,
    n_frames=4,
)
ELLIPSOIDS = [
    schemas.Ellipsoid(
        part=p,
        center=(0.0, 0.1 * i, 1.5),
        axes=(0.2, 0.1, 0.05),
        rotation=(1, 0, 0, 0, 1, 0, 0, 0, 1),
        n_points=100,
    )
    for i, p in enumerate(PARTS)
]

EXAMPLES: list[schemas.Message] = [
    schemas.RgbdFrame(
        frame_index=3,
        stream_time_s=0.1,
        capture_time_s=NOW,
        intrinsics=INTR,
        color_codec="jpeg",
        color=b"\xff\xd8jpeg",
        depth_codec="zstd",
        depth=b"\x28\xb5",
        gravity=(0.0, 1.0, 0.0),
        gravity_source="meta",
    ),
    schemas.FrameTruth(
        frame_index=3,
        stream_time_s=0.1,
        labels=b"png",
        pose=schemas.PoseTruth(
            lower_trunk="T",
            upper_trunk="T",
            lean="upright",
            arms="N",
            level="IV",
            finer=11,
            in_hold=True,
            pose_id=2,
        ),
        joints={"Head": (0.0, -0.5, 1.5)},
        user_distance_m=1.5,
    ),
    schemas.SkeletonFrame(
        frame_index=1,
        stream_time_s=0.0,
        capture_time_s=NOW,
        joints={"Head": (0.0, 0.0, 1.0), "Spine": (0.0, 0.3, 1.0)},
    ),
    schemas.BackgroundRequest(request_id="r1", count=10, requester="perception"),
    schemas.BackgroundFrame(
        request_id="r1", index=0, total=10, intrinsics=INTR, depth_codec="png16", depth=b"x"
    ),
    schemas.AudioChunk(
        stream_id="mic", seq=0, capture_time_s=NOW, data=b"\x00\x01" * 10, text="hello"
    ),
    schemas.FrameParts(
        frame_index=3,
        stream_time_s=0.1,
        capture_time_s=NOW,
        state="ok",
        persons=[
            schemas.Person(
                bbox=schemas.BBox(x0=1, y0=2, x1=30, y1=40),
                centroid=(0.1, 0.0, 1.6),
                distance_m=1.6,
                n_pixels=900,
                is_user=True,
            )
        ],
        user=0,
        parts={"head": schemas.BBox(x0=5, y0=2, x1=12, y1=10)},
        timings_ms={"skin": 1.2},
    ),
    schemas.UserMask(
        frame_index=3, stream_time_s=0.1, width=160, height=120, scale=0.25, mask=b"png"
    ),
    schemas.StaticPose(
        pose_id=1,
        start_frame=10,
        declared_frame=130,
        start_time_s=0.33,
        declared_time_s=4.33,
        capture_time_s=NOW,
        ellipsoids=ELLIPSOIDS,
        gravity=(0.0, 1.0, 0.0),
        spread=SPREAD,
        confidence=0.83,
    ),
    schemas.StaticPoseEvent(
        event="end",
        pose_id=1,
        start_frame=10,
        end_frame=200,
        frame_index=205,
        stream_time_s=6.8,
        capture_time_s=NOW,
    ),
    schemas.AccessibilityLevel(
        level="IV",
        finer=12,
        components=COMPONENTS,
        method="multimodal",
        pose_id=1,
        start_frame=10,
        stream_time_s=4.33,
        capture_time_s=NOW,
        confidence=0.83,
    ),
    schemas.SpeechInput(
        input_id="s1", transcript="fifteen degrees", category="positive", sent_time_s=NOW
    ),
    schemas.OperatorAction(
        action_id="o1",
        action="session_start",
        participant_id="P01",
        participant_name="Ana",
        behaviour_type="aware",
        scenario_order=["robot_tutor", "restaurant_finder"],
        sent_time_s=NOW,
    ),
    schemas.RobotAction(
        action_id="a1",
        utterance="Italian food sounds great!",
        valence="high_positive",
        face="open_mouth_smile",
        voice_rate_wpm=190,
        voice_pitch=70,
        gestures=["nod", "clap"],
        rule="VII.IV.positive",
        scenario="restaurant_finder",
        stage="food",
        level="IV",
        time_s=NOW,
    ),
    schemas.InteractionState(
        status="running",
        scenario="robot_tutor",
        stage="logic",
        behaviour_type="aware",
        participant_id="P01",
        time_s=NOW,
    ),
    schemas.Health(
        service="nisa",
        instance="h-1",
        pid=1,
        started_time_s=NOW,
        time_s=NOW,
        received={"perception/static_pose": 3},
        stages={"nisa": schemas.StageTiming(count=3, median_ms=0.2, p95_ms=0.4)},
    ),
]


def test_every_message_type_has_an_example():
    assert {type(m).KIND for m in EXAMPLES} == set(MESSAGE_TYPES)


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_round_trip(msg):
    data = codec.encode(msg)
    assert isinstance(data, bytes)
    back = codec.decode(data, type(msg))
    assert back == msg
    assert codec.decode(data) == msg  # any registered kind


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_models_are_strict_and_frozen(msg):
    with pytest.raises(ValidationError):
        type(msg).model_validate({**msg.model_dump(), "unexpected": 1})
    with pytest.raises(ValidationError):
        msg.kind = "other"  # type: ignore[misc]


def test_kind_tags_are_versioned():
    for kind in MESSAGE_TYPES:
        area, name, version = kind.split(".")
        assert version.startswith("v") and version[1:].isdigit(), kind


def test_wrong_version_is_refused():
    data = codec.encode(EXAMPLES[-5])  # SpeechInput
    obj = codec.unpack(data)
    obj["kind"] = "interaction.speech.v2"
    with pytest.raises(codec.DecodeError, match="unknown message kind"):
        codec.decode(codec.pack(obj), schemas.SpeechInput)


def test_unexpected_kind_is_refused():
    with pytest.raises(codec.DecodeError, match="expected"):
        codec.decode(codec.encode(EXAMPLES[0]), schemas.SpeechInput)


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\x00\x01garbage",
        b"\xc1",
        codec.pack([1, 2]),
        codec.pack({"kind": 3}),
        codec.pack({"no": "kind"}),
    ],
)
def test_garbage_is_refused(payload):
    with pytest.raises(codec.DecodeError):
        codec.decode(payload)


def test_oversized_payload_is_refused():
    msg = schemas.AudioChunk(stream_id="m", seq=0, capture_time_s=NOW, data=b"\x00" * 5000)
    with pytest.raises(codec.DecodeError, match="exceeds"):
        codec.decode(codec.encode(msg), max_bytes=1000)


def test_invalid_field_names_the_field():
    obj = codec.unpack(codec.encode(EXAMPLES[10]))  # level
    obj["finer"] = 3  # not within level IV
    with pytest.raises(codec.DecodeError, match="finer 3 not within level IV"):
        codec.decode(codec.pack(obj))


def test_numpy_arrays_travel_as_dtype_shape_bytes():
    arr = np.arange(12, dtype=np.uint16).reshape(3, 4)
    back = codec.unpack(codec.pack({"a": arr, "f": np.float32(1.5)}))
    assert back["a"].dtype == np.uint16 and back["a"].shape == (3, 4)
    np.testing.assert_array_equal(back["a"], arr)
    assert back["f"] == 1.5
    with pytest.raises(TypeError):
        codec.pack({"o": np.array([object()])})


def test_static_pose_needs_all_seven_parts():
    with pytest.raises(ValidationError):
        schemas.StaticPose(
            pose_id=1,
            start_frame=1,
            declared_frame=2,
            start_time_s=0,
            declared_time_s=1,
            capture_time_s=NOW,
            ellipsoids=ELLIPSOIDS[:6] + [ELLIPSOIDS[0]],
            gravity=(0, 1, 0),
        )


def test_keys_live_under_the_robot_namespace():
    keys = {t.key("r2") for t in topics.ALL_TOPICS}
    assert len(keys) == len(topics.ALL_TOPICS)
    for t in topics.ALL_TOPICS:
        key = t.key("r2")
        assert key.startswith("accessibot/r2/") and key.count("/") == 3
        assert t.service in topics.SERVICES
        assert topics.topic_for_key(key) is t
    assert topics.topic_for_key("accessibot/r2/nisa/health").message is schemas.Health
    with pytest.raises(ValueError):
        topics.LEVEL.key("bad/id")


def test_stage_names_are_the_issue_list():
    assert STAGES == (
        "decode",
        "background",
        "persons",
        "skin",
        "regions",
        "segmentation",
        "static_pose",
        "ellipsoids",
        "nisa",
    )


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -0.1, 1.5])
def test_confidence_and_spread_are_checked_at_the_boundary(bad):
    pose = next(m for m in EXAMPLES if isinstance(m, schemas.StaticPose))
    level = next(m for m in EXAMPLES if isinstance(m, schemas.AccessibilityLevel))
    for msg in (pose, level):
        with pytest.raises(ValidationError):
            type(msg)(**{**msg.model_dump(), "confidence": bad})
        data = codec.unpack(codec.encode(msg))
        data["confidence"] = bad
        with pytest.raises(codec.DecodeError):
            codec.decode(codec.pack(data), type(msg))
    if bad < 0 or bad != bad or bad == float("inf"):
        with pytest.raises(ValidationError):
            schemas.HoldSpread(**{**SPREAD.model_dump(), "arms_m": bad})
    # optional: a producer without a confidence is still valid
    assert type(level)(**{**level.model_dump(), "confidence": None}).confidence is None
