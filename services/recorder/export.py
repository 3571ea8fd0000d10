"""`accessibot export REC.mcap OUT/`: a recording as an ``accessibot-rgbd/1`` session folder.

Writes what `accessibot eval`, the coder tool and the sensor's ``session:`` source read:

    OUT/meta.json         intrinsics, fps and gravity of the recorded frames, plus provenance:
                          source "accessibot export", recording, robot_id, session_id,
                          participant_id and behaviour_type (from the interaction state)
    OUT/frames.csv        the recorded sensor/rgbd frames under their live frame indices
    OUT/color/, depth/    PNG colour (the pixels perception decoded live) and 16-bit depth
    OUT/background/       the empty-scene depth frames of a complete sensor/background reply
    OUT/audio.wav         the robot's microphone (sensor/audio) when recorded; meta.json's
                          audio_offset_s is its start minus the first frame's capture time
    OUT/live/levels.csv   the live run's static poses as nisa published them (one row per pose:
                          a refit replaces the earlier row; end_frame from perception's end
                          event, empty while the pose was still held at the end)

Frames of one robot and one sensor session only (the first seen, or ``--robot-id`` /
``--session-id``); a frame whose index does not increase (the source looped) ends the export.
"""

from __future__ import annotations

import argparse
import csv
import logging
import sys
from collections import defaultdict
from pathlib import Path
from typing import Sequence

from schemas import topics
from schemas.codec import DecodeError, decode
from schemas.interaction import InteractionState
from schemas.nisa import AccessibilityLevel
from schemas.perception import StaticPoseEvent
from schemas.sensor import AudioChunk, BackgroundFrame, RgbdFrame

from .mcap_io import RecordingError, read_bus_records

log = logging.getLogger(__name__)
LEVELS_HEADER = (
    "pose_id",
    "method",
    "start_frame",
    "end_frame",
    "lower_trunk",
    "upper_trunk",
    "lean",
    "arms",
    "level",
    "finer",
    "stream_time_s",
)


class ExportError(ValueError):
    """A recording that cannot be exported (one line naming why)."""


def _robot(key: str) -> str:
    return key.split("/")[1] if key.count("/") >= 3 else ""


def export(
    recording: Path | str,
    out: Path | str,
    *,
    robot_id: str | None = None,
    session_id: str | None = None,
) -> dict:
    """Write the session folder ``out`` from ``recording``; returns counts for the report."""
    from services.sensor.codecs import decode_color, decode_depth
    from services.sensor.session_format import SessionWriter

    recording, out = Path(recording), Path(out)
    if out.exists() and any(out.iterdir()):
        raise ExportError(f"{out} exists and is not empty")
    writer = None
    last_index = -1
    malformed = 0
    backgrounds: dict[str, dict[int, BackgroundFrame]] = defaultdict(dict)
    levels: dict[tuple[str, int], AccessibilityLevel] = {}
    ends: dict[int, int] = {}
    state: InteractionState | None = None
    n_frames = looped = 0
    decoders = {
        topics.RGBD_FRAME.suffix: RgbdFrame,
        topics.BACKGROUND_FRAME.suffix: BackgroundFrame,
        topics.LEVEL.suffix: AccessibilityLevel,
        topics.STATIC_POSE_EVENT.suffix: StaticPoseEvent,
        topics.INTERACTION_STATE.suffix: InteractionState,
        topics.AUDIO.suffix: AudioChunk,
    }
    audio: list[AudioChunk] = []
    first_capture: float | None = None
    try:
        for rec in read_bus_records(recording):
            topic = topics.topic_for_key(rec.key)
            cls = decoders.get(topic.suffix) if topic is not None else None
            if cls is None or (robot_id is not None and _robot(rec.key) != robot_id):
                continue
            try:
                msg = decode(rec.payload, cls, max_bytes=topic.max_bytes)
            except DecodeError as exc:
                if malformed == 0:
                    log.warning("%s: malformed %s skipped (%s)", recording, rec.key, exc)
                malformed += 1
                continue
            if isinstance(msg, RgbdFrame):
                if robot_id is None:
                    robot_id = _robot(rec.key)
                if session_id is None:
                    session_id = msg.session_id
                if msg.session_id != session_id or looped:
                    continue
                if msg.frame_index <= last_index:
                    looped = 1
                    log.warning(
                        "%s: frame %d after %d: the source started again; export ends",
                        recording,
                        msg.frame_index,
                        last_index,
                    )
                    continue
                if writer is None:
                    writer = SessionWriter(out, _meta(msg, recording, robot_id, session_id))
                intr = msg.intrinsics
                depth = decode_depth(msg.depth, msg.depth_codec, (intr.height, intr.width))
                writer.write_frame(
                    decode_color(msg.color),
                    depth,
                    timestamp_s=msg.stream_time_s,
                    index=msg.frame_index,
                )
                last_index = msg.frame_index
                n_frames += 1
                if first_capture is None:
                    first_capture = msg.capture_time_s
            elif isinstance(msg, AudioChunk):
                if not audio or (msg.stream_id, msg.sample_rate, msg.channels) == (
                    audio[0].stream_id,
                    audio[0].sample_rate,
                    audio[0].channels,
                ):
                    audio.append(msg)
            elif isinstance(msg, BackgroundFrame):
                backgrounds[msg.request_id][msg.index] = msg
            elif isinstance(msg, AccessibilityLevel):
                levels[(msg.method, msg.pose_id)] = msg  # a refit replaces
            elif isinstance(msg, StaticPoseEvent) and msg.event == "end":
                ends[msg.pose_id] = int(
                    msg.end_frame if msg.end_frame is not None else msg.frame_index
                )
            elif isinstance(msg, InteractionState) and msg.participant_id and state is None:
                state = msg
    except RecordingError as exc:
        raise ExportError(str(exc)) from None
    if writer is None:
        raise ExportError(
            f"{recording}: no sensor/rgbd frames" + (f" of robot {robot_id}" if robot_id else "")
        )
    n_bg = _write_background(writer, backgrounds)
    writer.close()
    _write_levels(out, levels, ends)
    offset = _write_audio(out, audio, first_capture)
    _add_meta(out, state, n_frames, n_bg, offset)
    if n_bg == 0:
        log.warning(
            "%s: no complete sensor/background reply: the session has no background/ "
            "and perception cannot reprocess it",
            recording,
        )
    return {
        "frames": n_frames,
        "background": n_bg,
        "poses": len(levels),
        "audio_s": _seconds(audio),
        "malformed": malformed,
        "robot_id": robot_id,
        "session_id": session_id,
    }


def _meta(f: RgbdFrame, recording: Path, robot_id: str, session_id: str) -> dict:
    i = f.intrinsics
    meta = {
        "format": "accessibot-rgbd/1",
        "fps": f.fps,
        "width": i.width,
        "height": i.height,
        "fx": i.fx,
        "fy": i.fy,
        "cx": i.cx,
        "cy": i.cy,
        "depth_scale": i.depth_scale,
        "source": "accessibot export",
        "recording": recording.name,
        "robot_id": robot_id,
        "session_id": session_id,
    }
    if f.gravity is not None:
        meta["gravity"] = list(f.gravity)
    return meta


def _write_background(writer, backgrounds: dict[str, dict[int, BackgroundFrame]]) -> int:
    from services.sensor.codecs import decode_depth

    shape = (writer.meta.height, writer.meta.width)
    for frames in backgrounds.values():
        total = next(iter(frames.values())).total
        if sorted(frames) != list(range(total)):
            continue  # an incomplete reply: the recording started or stopped inside it
        if (frames[0].intrinsics.height, frames[0].intrinsics.width) != shape:
            continue
        for i in range(total):
            f = frames[i]
            writer.write_background(decode_depth(f.depth, f.depth_codec, shape))
        return total
    return 0


def _write_levels(out: Path, levels: dict, ends: dict[int, int]) -> None:
    (out / "live").mkdir(exist_ok=True)
    with open(out / "live" / "levels.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(LEVELS_HEADER)
        for (method, pose_id), lv in sorted(levels.items(), key=lambda kv: kv[1].start_frame):
            c = lv.components
            end = lv.end_frame if lv.end_frame is not None else ends.get(pose_id, "")
            w.writerow(
                [
                    pose_id,
                    method,
                    lv.start_frame,
                    end,
                    c.lower_trunk,
                    c.upper_trunk,
                    c.lean,
                    c.arms,
                    lv.level,
                    lv.finer,
                    f"{lv.stream_time_s:.4f}",
                ]
            )


def read_live_levels(session: Path | str) -> list[dict]:
    """``live/levels.csv`` of an exported session (ints where the column is one)."""
    path = Path(session) / "live" / "levels.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("pose_id", "start_frame", "finer"):
            r[k] = int(r[k])
        r["end_frame"] = int(r["end_frame"]) if r["end_frame"] else None
    return rows


def _seconds(chunks: list[AudioChunk]) -> float:
    if not chunks:
        return 0.0
    return sum(len(c.data) for c in chunks) / (2 * chunks[0].channels * chunks[0].sample_rate)


def _write_audio(out: Path, chunks: list[AudioChunk], first_capture: float | None) -> float | None:
    """audio.wav of one microphone stream in sequence order; its start relative to the frames."""
    import wave

    if not chunks:
        return None
    chunks = sorted(chunks, key=lambda c: c.seq)
    with wave.open(str(out / "audio.wav"), "wb") as w:
        w.setnchannels(chunks[0].channels)
        w.setsampwidth(2)
        w.setframerate(chunks[0].sample_rate)
        for c in chunks:
            w.writeframes(c.data)
    return None if first_capture is None else chunks[0].capture_time_s - first_capture


def _add_meta(
    out: Path,
    state: InteractionState | None,
    n_frames: int,
    n_bg: int,
    audio_offset_s: float | None,
) -> None:
    import json

    p = out / "meta.json"
    meta = json.loads(p.read_text())
    meta.update(
        {
            "participant_id": state.participant_id if state else None,
            "behaviour_type": state.behaviour_type if state else None,
            "frames": n_frames,
            "background_frames": n_bg,
        }
    )
    if audio_offset_s is not None:
        meta["audio_offset_s"] = round(audio_offset_s, 3)
    p.write_text(json.dumps(meta, indent=1) + "\n")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"accessibot export: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = _Parser(prog="accessibot export", description=__doc__.splitlines()[0])
    p.add_argument("recording", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--robot-id", default=None, help="whose frames (default: the first seen)")
    p.add_argument("--session-id", default=None, help="which sensor session (default: first)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        res = export(args.recording, args.out, robot_id=args.robot_id, session_id=args.session_id)
    except (ExportError, ValueError) as exc:
        print(f"accessibot export: {exc}", file=sys.stderr)
        return 2
    print(
        f"{args.out}: {res['frames']} frames, {res['background']} background frames, "
        f"{res['poses']} live poses, {res['audio_s']:.1f} s of audio (robot "
        f"{res['robot_id']}, session {res['session_id']!r})"
    )
    return 0
