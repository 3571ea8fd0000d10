"""Every key expression of the system, defined once.

Keys live under a robot namespace, ``accessibot/<robot_id>/<service>/<topic>``, so two robots
can share one Zenoh network. A :class:`Topic` binds a key suffix to its message type and its
delivery policy; services never spell a key as a string literal.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from .base import Message
from .health import Health
from .interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from .nisa import AccessibilityLevel
from .perception import FrameParts, StaticPose, StaticPoseEvent, UserMask
from .sensor import (
    AudioChunk,
    BackgroundFrame,
    BackgroundRequest,
    FrameTruth,
    RgbdFrame,
    SkeletonFrame,
)

ROOT = "accessibot"
SERVICES: tuple[str, ...] = ("sensor", "perception", "nisa", "behaviour", "wizard")
_ROBOT_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")

Delivery = Literal["latest", "reliable"]


def check_robot_id(robot_id: str) -> str:
    """Return ``robot_id`` or raise ValueError: it must be a single key chunk."""
    if not _ROBOT_ID.match(robot_id):
        raise ValueError(f"robot_id {robot_id!r} must match [A-Za-z0-9_-]{{1,64}}")
    return robot_id


@dataclass(frozen=True)
class Topic:
    """A key suffix, the message it carries and how it is delivered.

    delivery: ``latest`` = a slow consumer sees only the newest sample (frames; publisher drops
    under congestion); ``reliable`` = every sample, publisher blocks under congestion.
    latched: the last sample is cached for late joiners.
    """

    service: str
    name: str
    message: type[Message]
    delivery: Delivery = "reliable"
    latched: bool = False
    max_bytes: int = 1 << 20

    @property
    def suffix(self) -> str:
        return f"{self.service}/{self.name}"

    def key(self, robot_id: str) -> str:
        """Full key expression for ``robot_id``."""
        return f"{ROOT}/{check_robot_id(robot_id)}/{self.suffix}"


# sensor
RGBD_FRAME = Topic("sensor", "rgbd", RgbdFrame, delivery="latest", max_bytes=8 << 20)
FRAME_TRUTH = Topic("sensor", "truth", FrameTruth, delivery="latest", max_bytes=2 << 20)
SKELETON = Topic("sensor", "skeleton", SkeletonFrame, delivery="latest")
BACKGROUND_REQUEST = Topic("perception", "background_request", BackgroundRequest)
BACKGROUND_FRAME = Topic("sensor", "background", BackgroundFrame, max_bytes=4 << 20)
AUDIO = Topic("sensor", "audio", AudioChunk, max_bytes=4 << 20)
# perception
FRAME_PARTS = Topic("perception", "parts", FrameParts, delivery="latest")
USER_MASK = Topic("perception", "mask", UserMask, delivery="latest")
STATIC_POSE = Topic("perception", "static_pose", StaticPose, latched=True)
STATIC_POSE_EVENT = Topic("perception", "static_pose_event", StaticPoseEvent)
# nisa
LEVEL = Topic("nisa", "level", AccessibilityLevel, latched=True)
# wizard
SPEECH = Topic("wizard", "speech", SpeechInput, max_bytes=64 << 10)
OPERATOR = Topic("wizard", "operator", OperatorAction, max_bytes=64 << 10)
# behaviour
ROBOT_ACTION = Topic("behaviour", "action", RobotAction)
INTERACTION_STATE = Topic("behaviour", "state", InteractionState, latched=True)

ALL_TOPICS: tuple[Topic, ...] = (
    RGBD_FRAME,
    FRAME_TRUTH,
    SKELETON,
    BACKGROUND_REQUEST,
    BACKGROUND_FRAME,
    AUDIO,
    FRAME_PARTS,
    USER_MASK,
    STATIC_POSE,
    STATIC_POSE_EVENT,
    LEVEL,
    SPEECH,
    OPERATOR,
    ROBOT_ACTION,
    INTERACTION_STATE,
)


def health_topic(service: str) -> Topic:
    """Health of ``service`` (published every few seconds)."""
    return Topic(service, "health", Health, delivery="reliable", latched=True)


def health_key_all(robot_id: str) -> str:
    """Key expression matching the health of every service of ``robot_id``."""
    return f"{ROOT}/{check_robot_id(robot_id)}/*/health"


def liveliness_key(robot_id: str, service: str, instance: str = "") -> str:
    """Liveliness token key of a service process (``instance`` = host-pid)."""
    base = f"{ROOT}/{check_robot_id(robot_id)}/alive/{service}"
    return f"{base}/{instance}" if instance else base


def liveliness_key_all(robot_id: str) -> str:
    """Key expression matching every service token of ``robot_id``."""
    return f"{ROOT}/{check_robot_id(robot_id)}/alive/**"


def robot_keys(robot_id: str) -> str:
    """Key expression matching everything of ``robot_id`` (recording)."""
    return f"{ROOT}/{check_robot_id(robot_id)}/**"


def topic_for_key(key: str) -> Topic | None:
    """The topic a full key belongs to (robot id ignored), or None."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT:
        return None
    suffix = f"{parts[2]}/{parts[3]}"
    for t in ALL_TOPICS:
        if t.suffix == suffix:
            return t
    if parts[3] == "health" and parts[2] in SERVICES:
        return health_topic(parts[2])
    return None
