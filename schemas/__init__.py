"""The wire contract of accessibot: message models, key expressions, codec, vocabulary.

Nothing here imports zenoh; every service imports from here.
"""

from . import topics, vocab
from .base import MESSAGE_TYPES, Message, Struct
from .codec import DecodeError, decode, encode
from .health import Health, StageTiming
from .interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from .nisa import AccessibilityLevel, PoseComponents
from .perception import (
    BBox,
    Ellipsoid,
    FrameParts,
    HoldSpread,
    Person,
    StaticPose,
    StaticPoseEvent,
    UserMask,
)
from .sensor import (
    AudioChunk,
    BackgroundFrame,
    BackgroundRequest,
    CameraIntrinsics,
    FrameTruth,
    PoseTruth,
    RgbdFrame,
    SkeletonFrame,
)

__all__ = [
    "topics",
    "vocab",
    "MESSAGE_TYPES",
    "Message",
    "Struct",
    "DecodeError",
    "decode",
    "encode",
    "Health",
    "StageTiming",
    "InteractionState",
    "OperatorAction",
    "RobotAction",
    "SpeechInput",
    "AccessibilityLevel",
    "PoseComponents",
    "BBox",
    "HoldSpread",
    "Ellipsoid",
    "FrameParts",
    "Person",
    "StaticPose",
    "StaticPoseEvent",
    "UserMask",
    "AudioChunk",
    "BackgroundFrame",
    "BackgroundRequest",
    "CameraIntrinsics",
    "FrameTruth",
    "PoseTruth",
    "RgbdFrame",
    "SkeletonFrame",
]
