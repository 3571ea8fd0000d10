"""Messages published by the sensor service."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from .base import FrameIndex, Message, StreamTime, Struct, Vec3, WallTime
from .vocab import KINECT_JOINTS

ColorCodec = Literal["jpeg", "png"]
DepthCodec = Literal["png16", "zstd", "zstd_delta", "rvl", "rvl_zstd", "raw"]


class CameraIntrinsics(Struct):
    """Pinhole intrinsics of the colour camera; depth is registered to it (same pixel grid)."""

    width: int = Field(gt=0, le=8192, description="image width, pixels")
    height: int = Field(gt=0, le=8192, description="image height, pixels")
    fx: float = Field(gt=0, description="focal length x, pixels")
    fy: float = Field(gt=0, description="focal length y, pixels")
    cx: float = Field(description="principal point x, pixels")
    cy: float = Field(description="principal point y, pixels")
    depth_scale: float = Field(0.001, gt=0, description="metres per depth unit (0.001 = mm)")


class RgbdFrame(Message):
    """One registered RGB-D frame, compressed."""

    kind: Literal["sensor.rgbd_frame.v1"] = "sensor.rgbd_frame.v1"
    session_id: str = Field("", max_length=128, description="source session or stream id")
    frame_index: FrameIndex
    stream_time_s: StreamTime
    capture_time_s: WallTime = Field(description="wall clock when the frame was captured/rendered")
    intrinsics: CameraIntrinsics
    color_codec: ColorCodec
    color: bytes = Field(description="encoded BGR 8-bit image")
    depth_codec: DepthCodec
    depth: bytes = Field(
        description="encoded uint16 depth, units of intrinsics.depth_scale, 0 = none"
    )
    gravity: Vec3 | None = Field(None, description="unit 'down' vector, camera frame, if known")
    gravity_source: Literal["meta", "floor_plane", "sensor", "none"] = "none"
    fps: float = Field(30.0, gt=0, le=1000, description="nominal frame rate of the source, Hz")


class PoseTruth(Struct):
    """Ground-truth pose components of a synthetic frame (spec rules on rendered geometry)."""

    lower_trunk: Literal["A", "N", "T"]
    upper_trunk: Literal["A", "N", "T"]
    lean: Literal["upright", "forward", "back", "left", "right"]
    arms: Literal["A", "N", "T"]
    level: Literal["I", "II", "III", "IV"]
    finer: int = Field(ge=1, le=12)
    in_hold: bool = Field(description="the person is holding a static pose")
    pose_id: int = Field(-1, description="index of the scripted static pose, -1 in transition")


class FrameTruth(Message):
    """Ground truth of one synthetic frame. On its own key so perception never reads it."""

    kind: Literal["sensor.frame_truth.v1"] = "sensor.frame_truth.v1"
    session_id: str = Field("", max_length=128)
    frame_index: FrameIndex
    stream_time_s: StreamTime
    labels_codec: Literal["png"] = "png"
    labels: bytes = Field(description="PNG uint8 part labels, values index vocab.TRUTH_LABELS")
    pose: PoseTruth
    joints: dict[str, Vec3] = Field(default_factory=dict, description="Kinect v1 joints, metres")
    user_distance_m: float = Field(0.0, ge=0)


class SkeletonFrame(Message):
    """Kinect-style skeleton joints of the user (input of the skeleton baseline)."""

    kind: Literal["sensor.skeleton.v1"] = "sensor.skeleton.v1"
    frame_index: FrameIndex
    stream_time_s: StreamTime
    capture_time_s: WallTime
    source: str = Field("joints_csv", max_length=64, description="tracker or file that produced it")
    joints: dict[str, Vec3] = Field(description="joint name (vocab.KINECT_JOINTS) -> metres")
    gravity: Vec3 | None = None

    @field_validator("joints")
    @classmethod
    def _known_joints(cls, joints: dict[str, tuple[float, float, float]]) -> dict:
        unknown = set(joints) - set(KINECT_JOINTS)
        if unknown:
            raise ValueError(f"unknown joint names: {sorted(unknown)}")
        return joints


class BackgroundRequest(Message):
    """Ask the sensor for frames of the empty scene (to learn the background model)."""

    kind: Literal["sensor.background_request.v1"] = "sensor.background_request.v1"
    request_id: str = Field(max_length=64)
    count: int = Field(30, ge=1, le=300, description="number of depth frames wanted")
    requester: str = Field("", max_length=64)


class BackgroundFrame(Message):
    """One depth frame of the empty scene, sent in reply to a BackgroundRequest."""

    kind: Literal["sensor.background_frame.v1"] = "sensor.background_frame.v1"
    request_id: str = Field(max_length=64)
    index: int = Field(ge=0)
    total: int = Field(ge=1)
    intrinsics: CameraIntrinsics
    depth_codec: DepthCodec
    depth: bytes
    gravity: Vec3 | None = None


class AudioChunk(Message):
    """Audio from the robot's microphone (or the scripted participant's synthetic voice)."""

    kind: Literal["sensor.audio.v1"] = "sensor.audio.v1"
    stream_id: str = Field(max_length=64)
    seq: int = Field(ge=0)
    capture_time_s: WallTime
    sample_rate: int = Field(16000, ge=4000, le=96000, description="Hz")
    channels: int = Field(1, ge=1, le=2)
    encoding: Literal["pcm_s16le"] = "pcm_s16le"
    data: bytes = Field(max_length=2_000_000)
    text: str | None = Field(None, max_length=2000, description="what was spoken, if synthetic")
