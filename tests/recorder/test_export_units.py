"""accessibot export on a recording written directly: frames, background choice, refits, audio,
a looping source, and bad input."""

from __future__ import annotations

import json
import time
import wave

import numpy as np
import pytest

from schemas import codec, topics
from schemas.interaction import InteractionState
from schemas.nisa import AccessibilityLevel, PoseComponents
from schemas.perception import StaticPoseEvent
from schemas.sensor import AudioChunk, BackgroundFrame, CameraIntrinsics, RgbdFrame
from services.recorder.export import ExportError, export, read_live_levels
from services.recorder.mcap_io import RecordingWriter
from services.sensor.codecs import encode_color, encode_depth
from services.sensor.session_format import SessionReader

INTR = CameraIntrinsics(width=32, height=24, fx=30.0, fy=30.0, cx=15.5, cy=11.5, depth_scale=0.001)
COMPONENTS = PoseComponents(
    lower_trunk="T",
    upper_trunk="N",
    lean="back",
    arms="A",
    lower_trunk_angle_deg=1.0,
    upper_trunk_angle_deg=9.0,
    lean_toward_deg=-12.0,
    lean_side_deg=0.0,
    arms_offset_m=0.1,
)


def _frame(i, rng):
    color = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
    depth = rng.integers(500, 4000, (24, 32)).astype(np.uint16)
    msg = RgbdFrame(
        session_id="cam",
        frame_index=i,
        stream_time_s=i / 10,
        capture_time_s=1000.0 + i / 10,
        intrinsics=INTR,
        color_codec="png",
        color=encode_color(color, "png"),
        depth_codec="zstd",
        depth=encode_depth(depth, "zstd"),
        gravity=(0.0, 1.0, 0.0),
        fps=10.0,
    )
    return msg, color, depth


def _level(pose_id, level, finer, start):
    return AccessibilityLevel(
        level=level,
        finer=finer,
        components=COMPONENTS,
        method="multimodal",
        pose_id=pose_id,
        start_frame=start,
        stream_time_s=start / 10,
        capture_time_s=time.time(),
    )


def test_export_of_a_written_recording(tmp_path):
    rng = np.random.default_rng(4)
    path = tmp_path / "r.mcap"
    w = RecordingWriter(path)
    t = [0]

    def put(topic, msg, robot="r1"):
        t[0] += 1_000_000
        w.write(topic.key(robot), codec.encode(msg), log_time_ns=t[0], publish_time_ns=t[0])

    bg = [rng.integers(500, 4000, (24, 32)).astype(np.uint16) for _ in range(3)]
    # an incomplete reply (the recording started inside it), then a complete one
    put(
        topics.BACKGROUND_FRAME,
        BackgroundFrame(
            request_id="old",
            index=2,
            total=3,
            intrinsics=INTR,
            depth_codec="zstd",
            depth=encode_depth(bg[2], "zstd"),
        ),
    )
    for i, d in enumerate(bg):
        put(
            topics.BACKGROUND_FRAME,
            BackgroundFrame(
                request_id="record-1",
                index=i,
                total=3,
                intrinsics=INTR,
                depth_codec="zstd",
                depth=encode_depth(d, "zstd"),
            ),
        )
    put(
        topics.INTERACTION_STATE,
        InteractionState(
            status="running", participant_id="P02", behaviour_type="non_aware", time_s=1.0
        ),
    )
    frames = {}
    for i in range(6):
        msg, color, depth = _frame(i, rng)
        frames[i] = (color, depth)
        put(topics.RGBD_FRAME, msg)
        put(topics.RGBD_FRAME, _frame(i, rng)[0], robot="r2")  # another robot's: not exported
        put(
            topics.AUDIO,
            AudioChunk(
                stream_id="sensor-mic",
                seq=i,
                capture_time_s=1000.05 + i / 10,
                data=np.full(160, i, "<i2").tobytes(),
            ),
        )
    put(topics.LEVEL, _level(0, "II", 4, 1))
    put(topics.LEVEL, _level(0, "III", 7, 1))  # the refit replaces
    put(
        topics.STATIC_POSE_EVENT,
        StaticPoseEvent(
            event="end",
            pose_id=0,
            start_frame=1,
            end_frame=4,
            frame_index=5,
            stream_time_s=0.5,
            capture_time_s=1000.5,
        ),
    )
    w.write(topics.LEVEL.key("r1"), b"garbage", log_time_ns=t[0] + 1, publish_time_ns=0)
    put(topics.RGBD_FRAME, _frame(0, rng)[0])  # the source started again: the export ends
    w.close()

    out = tmp_path / "S"
    res = export(path, out)
    assert res["frames"] == 6 and res["background"] == 3 and res["poses"] == 1
    assert res["malformed"] == 1 and res["robot_id"] == "r1"
    reader = SessionReader(out)
    assert reader.frame_indices() == list(range(6))
    for i in range(6):
        f = reader[i]
        assert np.array_equal(f.color_bgr, frames[i][0])
        assert np.array_equal(f.depth_mm, frames[i][1])
    assert all(np.array_equal(a, b) for a, b in zip(reader.background(), bg, strict=False))
    meta = json.loads((out / "meta.json").read_text())
    assert meta["participant_id"] == "P02" and meta["gravity"] == [0.0, 1.0, 0.0]
    assert meta["audio_offset_s"] == 0.05
    assert [
        (r["pose_id"], r["start_frame"], r["end_frame"], r["level"], r["finer"])
        for r in read_live_levels(out)
    ] == [(0, 1, 4, "III", 7)]
    with wave.open(str(out / "audio.wav")) as wav:
        assert wav.getframerate() == 16000 and wav.getnframes() == 6 * 160
        data = np.frombuffer(wav.readframes(wav.getnframes()), "<i2")
    assert list(data[::160]) == list(range(6))


def test_no_frames_is_an_error(tmp_path):
    path = tmp_path / "empty.mcap"
    RecordingWriter(path).close()
    with pytest.raises(ExportError, match="no sensor/rgbd frames"):
        export(path, tmp_path / "S")
