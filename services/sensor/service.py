"""The sensor service: RGB-D frames from a source onto the bus, compressed.

Reads  perception/background_request (BackgroundRequest)
Writes sensor/rgbd (RgbdFrame: JPEG colour, lossless depth, intrinsics, gravity),
       sensor/truth (FrameTruth, synthetic sources only: perception never subscribes to it),
       sensor/skeleton (SkeletonFrame, where the source has joints),
       sensor/background (BackgroundFrame, in reply to a request),
       sensor/audio (AudioChunk: the robot's microphone, with --audio mic or wav:PATH).
Sources: services.sensor.sources (its registry SOURCES: synthetic world, session folders,
RealSense/K4A/OpenNI2);
audio: services.sensor.audio_source.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from pydantic import Field, field_validator, model_validator

from schemas import (
    AudioChunk,
    BackgroundFrame,
    BackgroundRequest,
    CameraIntrinsics,
    FrameTruth,
    PoseTruth,
    RgbdFrame,
    SkeletonFrame,
    topics,
)
from schemas.vocab import KINECT_JOINTS
from services.geometry.camera import Intrinsics
from services.geometry.units import DEPTH_SCALE_MM
from services.geometry.vertical import estimate_gravity
from services.runtime import Service, ServiceSettings, run_service

from .audio_source import AudioSourceError, open_audio_source
from .codecs import DEFAULT_DEPTH_CODEC, DEPTH_CODECS, encode_color, encode_depth
from .session_format import truth_row
from .sources import (
    SOURCE_NAMES,
    SOURCE_SPECS,
    DeviceUnavailable,
    SourceFrame,
    SourceName,
    open_source,
)


class SensorSettings(ServiceSettings):
    """Settings of the sensor service."""

    source: SourceName = Field(
        "synthetic",
        description="frame source (registry: services.sensor.sources.SOURCES); "
        "session:PATH is short for --source session --session-path PATH",
    )
    session_path: Path | None = Field(None, description="session folder of the session source")
    seed: int = Field(0, description="synthetic world seed")
    fps: float = Field(30.0, gt=0, le=120, description="synthetic frame rate, Hz")
    seconds: float = Field(120.0, gt=0, description="synthetic script length before it loops, s")
    script: Path | None = Field(None, description="synthetic interaction script (JSON)")
    label_margin: bool = Field(
        False,
        description="synthetic: every hold clear of the thresholds by what a coder tells apart "
        "(generate --label-margin); not with script",
    )
    loop: bool = Field(True, description="start the source again at its end")
    as_fast_as_possible: bool = Field(False, description="do not pace to the source's clock")
    lossless: bool = Field(False, description="PNG colour instead of JPEG (equivalence runs)")
    reliable: bool = Field(False, description="blocking no-drop delivery (equivalence runs)")
    jpeg_quality: int = Field(90, ge=10, le=100)
    depth_codec: str = Field(DEFAULT_DEPTH_CODEC, description=f"one of {', '.join(DEPTH_CODECS)}")
    publish_truth: bool = Field(True, description="publish synthetic ground truth on its own key")
    on_error: Literal["skip", "stop"] = Field("skip", description="bad session frame handling")
    max_frames: int = Field(0, ge=0, description="stop after N frames (0 = no limit)")
    start_delay_s: float = Field(0.0, ge=0, le=60, description="wait before the first frame")
    audio: str = Field("none", description="microphone: none | mic | mic:DEVICE | wav:PATH")
    audio_rate: int = Field(16000, ge=4000, le=96000, description="microphone sample rate, Hz")
    audio_chunk_ms: int = Field(100, ge=10, le=1000, description="audio chunk length, ms")
    audio_loop: bool = Field(False, description="play a wav: audio source again at its end")

    @model_validator(mode="before")
    @classmethod
    def _split_session_spec(cls, data: Any) -> Any:
        # "session:PATH", the spec open_source takes, is the short way to name both settings
        src = data.get("source") if isinstance(data, dict) else None
        if isinstance(src, str) and src.startswith("session:"):
            path = src[len("session:") :]
            given = data.get("session_path")
            if given is not None and Path(given) != Path(path):
                return data  # left whole for _known_source to name the disagreement
            data = {**data, "source": "session"}
            if path:  # "session:" alone: prepare() says the path is missing
                data["session_path"] = path
        return data

    @field_validator("source", mode="before")
    @classmethod
    def _known_source(cls, v: Any) -> Any:
        if isinstance(v, str) and v.startswith("session:"):
            raise ValueError(f"{v!r} and session_path name different folders: give one")
        if isinstance(v, str) and v not in SOURCE_NAMES:
            raise ValueError(f"source must be one of {', '.join(SOURCE_SPECS)}, got {v!r}")
        return v

    @property
    def source_spec(self) -> str:
        """The spec open_source takes ("synthetic", "session:PATH", ...)."""
        if self.source == "session":
            return f"session:{self.session_path if self.session_path is not None else ''}"
        return self.source


def intrinsics_model(intr: Intrinsics | Mapping) -> CameraIntrinsics:
    """The message form of a source's camera. Depth leaves every source in millimetres, so the
    announced depth_scale is always 1 mm per unit (a depth_scale key in `intr` is ignored)."""
    k = Intrinsics.from_mapping(intr)
    return CameraIntrinsics(**k.as_dict(), depth_scale=DEPTH_SCALE_MM)


def _vec(v) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


class SensorService(Service):
    name = "sensor"
    Settings = SensorSettings

    def prepare(self) -> None:
        s = self.settings
        if s.depth_codec not in DEPTH_CODECS:
            raise ValueError(f"depth_codec must be one of {', '.join(DEPTH_CODECS)}")
        opts: dict = {}
        if s.session_path is not None and s.source != "session":
            raise ValueError(f"session_path: only for source session, not {s.source!r}")
        if s.source == "synthetic":
            opts = dict(
                seed=s.seed,
                fps=s.fps,
                seconds=s.seconds,
                loop=s.loop,
                script=str(s.script) if s.script else None,
                label_margin=s.label_margin,
            )
        elif s.source == "session":
            opts = dict(loop=s.loop, on_error=s.on_error)
        try:
            self.source = open_source(s.source_spec, **opts)
        except DeviceUnavailable as exc:
            raise ValueError(str(exc)) from None
        try:
            self.audio = open_audio_source(
                s.audio, sample_rate=s.audio_rate, chunk_ms=s.audio_chunk_ms, loop=s.audio_loop
            )
        except AudioSourceError as exc:
            raise ValueError(str(exc)) from None
        self.intrinsics = intrinsics_model(self.source.intrinsics)
        self.gravity = getattr(self.source, "gravity", None)
        self.gravity_source = "meta" if self.gravity is not None else "none"
        self._bg_cache: list[np.ndarray] | None = None
        self._bg_lock = threading.Lock()
        if self.gravity is None:
            bg = self._background(10)
            if bg:
                g = estimate_gravity(bg[0], self.source.intrinsics)
                if g is not None:
                    self.gravity, self.gravity_source = g, "floor_plane"
                    self.log.info("vertical estimated from the floor: %s", np.round(g, 3))

    def setup(self) -> None:
        reliable = True if self.settings.reliable else None
        self.frame_pub = self.bus.publisher(topics.RGBD_FRAME, reliable=reliable)
        self.truth_pub = self.bus.publisher(topics.FRAME_TRUTH, reliable=reliable)
        self.skeleton_pub = self.bus.publisher(topics.SKELETON, reliable=reliable)
        self.bg_pub = self.bus.publisher(topics.BACKGROUND_FRAME)
        self.bus.subscribe(topics.BACKGROUND_REQUEST, self.on_background_request)
        if self.audio is not None:
            self.audio_pub = self.bus.publisher(topics.AUDIO)
            self.audio.start(self.on_audio)

    def on_audio(self, seq: int, data: bytes, sample_rate: int, channels: int) -> None:
        self.audio_pub.put(
            AudioChunk(
                stream_id="sensor-mic",
                seq=seq,
                capture_time_s=time.time(),
                sample_rate=sample_rate,
                channels=channels,
                data=data,
            )
        )
        self.health.increment("audio_chunks")

    def _background(self, n: int) -> list[np.ndarray]:
        with self._bg_lock:
            if self._bg_cache is None or len(self._bg_cache) < n:
                self._bg_cache = list(self.source.background_frames(n))
            return self._bg_cache[:n]

    def on_background_request(self, req: BackgroundRequest) -> None:
        frames = self._background(req.count)
        if not frames:
            self.health.error("background requested but the source has no empty-scene frames")
            return
        for i, depth in enumerate(frames):
            self.bg_pub.put(
                BackgroundFrame(
                    request_id=req.request_id,
                    index=i,
                    total=len(frames),
                    intrinsics=self.intrinsics,
                    depth_codec=self.settings.depth_codec,
                    depth=encode_depth(depth, self.settings.depth_codec),
                    gravity=None if self.gravity is None else _vec(self.gravity),
                )
            )
        self.health.increment("background_replies")

    def encode(self, f: SourceFrame, capture_time_s: float) -> RgbdFrame:
        s = self.settings
        t0 = time.perf_counter()
        codec = "png" if s.lossless else "jpeg"
        color = encode_color(f.color_bgr, codec, quality=s.jpeg_quality)
        depth = encode_depth(f.depth_mm, s.depth_codec)
        self.health.record_stage("encode", (time.perf_counter() - t0) * 1e3)
        gravity = f.gravity if f.gravity is not None else self.gravity
        return RgbdFrame(
            session_id=s.session_path.name if s.session_path is not None else s.source,
            frame_index=f.index,
            stream_time_s=max(0.0, float(f.time_s)),
            capture_time_s=capture_time_s,
            intrinsics=self.intrinsics,
            color_codec=codec,
            color=color,
            depth_codec=s.depth_codec,
            depth=depth,
            gravity=None if gravity is None else _vec(gravity),
            gravity_source=self.gravity_source,
            fps=float(self.source.fps),
        )

    def publish_truth(self, f: SourceFrame, capture_time_s: float) -> None:
        truth = f.truth
        if truth is None:
            return
        joints = {k: _vec(v) for k, v in (truth.joints or {}).items() if k in KINECT_JOINTS}
        if joints and len(joints) == len(KINECT_JOINTS) and self.skeleton_pub.has_subscribers:
            self.skeleton_pub.put(
                SkeletonFrame(
                    frame_index=f.index,
                    stream_time_s=max(0.0, float(f.time_s)),
                    capture_time_s=capture_time_s,
                    source="synthetic" if self.settings.source == "synthetic" else "joints_csv",
                    joints=joints,
                    gravity=None if self.gravity is None else _vec(self.gravity),
                )
            )
        if not self.settings.publish_truth or truth.pose is None or truth.labels is None:
            return
        if not self.truth_pub.has_subscribers:  # the label PNG costs ~2 ms a frame: skip it
            return
        row = truth.pose if isinstance(truth.pose, dict) else truth_row(truth.pose)
        ok, png = cv2.imencode(".png", truth.labels)
        self.truth_pub.put(
            FrameTruth(
                session_id=self.settings.source,
                frame_index=f.index,
                stream_time_s=max(0.0, float(f.time_s)),
                labels=png.tobytes() if ok else b"",
                pose=PoseTruth(
                    lower_trunk=row["lower_trunk"],
                    upper_trunk=row["upper_trunk"],
                    lean=row["lean"],
                    arms=row["arms"],
                    level=row["level"],
                    finer=int(row["finer"]),
                    in_hold=bool(row["in_hold"]),
                    pose_id=int(row["pose_id"]),
                ),
                joints=joints,
                user_distance_m=float(max(0.0, row["user_distance_m"])),
            )
        )

    def run(self) -> None:
        s = self.settings
        if s.start_delay_s and self.stopping.wait(s.start_delay_s):
            return
        t_wall0 = None
        t_src0 = 0.0
        n = 0
        for f in self.source:
            if self.stopping.is_set():
                break
            if not s.as_fast_as_possible:
                if t_wall0 is None:
                    t_wall0, t_src0 = time.monotonic(), f.time_s
                delay = t_wall0 + (f.time_s - t_src0) - time.monotonic()
                if delay > 0 and self.stopping.wait(delay):
                    break
                if delay < -1.0:  # far behind (slow renderer): re-anchor, do not burst
                    t_wall0, t_src0 = time.monotonic(), f.time_s
                    self.health.increment("late_frames")
            capture = time.time()
            self.frame_pub.put(self.encode(f, capture))
            self.publish_truth(f, capture)
            n += 1
            self.health.set_counter("frames", n)
            if s.max_frames and n >= s.max_frames:
                break
        self.log.info("source ended after %d frames", n)
        self.stopping.wait()

    def teardown(self) -> None:
        if getattr(self, "audio", None) is not None:
            self.audio.close()
        source = getattr(self, "source", None)
        if source is not None:
            source.close()


def main(argv: list[str] | None = None) -> int:
    return run_service(SensorService, argv)
