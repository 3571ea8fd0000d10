"""The Foxglove channels of a robot and the conversion of bus samples into them (no Zenoh).

`accessibot record` writes these channels into its MCAP file beside the exact msgpack ones, and
`accessibot view` logs them to a Foxglove WebSocket server: both through
:class:`FoxgloveConverter`, so a recording and the live view look the same.

Channels of robot ``R`` (well-known Foxglove schemas, protobuf encoded, frame ``camera``):

- ``/R/camera/color`` (foxglove.CompressedImage), ``/R/camera/depth`` (foxglove.RawImage 16UC1),
  ``/R/camera/calibration`` (foxglove.CameraCalibration, on the first frame, when the intrinsics
  change and once a second);
- ``/R/camera/part_boxes`` (foxglove.ImageAnnotations of perception/parts),
  ``/R/camera/user_mask`` (foxglove.CompressedImage of perception/mask);
- ``/R/scene/ellipsoids`` (foxglove.SceneUpdate, the seven-ellipsoid model of each static pose),
  ``/R/scene/skeleton`` (foxglove.SceneUpdate of sensor/skeleton);
- ``/R/log`` (foxglove.Log): the robot's utterances, the typed speech and operator commands;

and one JSON channel per bus topic, ``/R/<service>/<topic>`` (``/R/nisa/level``, ...), whose
JSON Schema is generated from the topic's pydantic model; byte fields (images, audio) are left
out of the JSON, the image channels carry them.
"""

from __future__ import annotations

import json
import logging
import typing
from dataclasses import dataclass

from foxglove.messages import (
    CameraCalibration,
    CompressedImage,
    ImageAnnotations,
    Log,
    RawImage,
    SceneUpdate,
)

from schemas.base import Message
from schemas.codec import DecodeError, decode
from schemas.interaction import OperatorAction, RobotAction, SpeechInput
from schemas.perception import FrameParts, StaticPose, UserMask
from schemas.sensor import RgbdFrame, SkeletonFrame
from schemas.topics import ALL_TOPICS, ROOT, SERVICES, Topic, health_topic, topic_for_key
from services.sensor.codecs import decode_depth

from . import foxglove_messages as fm

log = logging.getLogger(__name__)
CALIBRATION_PERIOD_NS = 1_000_000_000


@dataclass(frozen=True)
class ChannelSpec:
    """One Foxglove channel: its topic, message encoding and schema."""

    topic: str
    message_encoding: str  # "protobuf" or "json"
    schema_name: str
    schema_encoding: str  # "protobuf" (a FileDescriptorSet) or "jsonschema"
    schema_data: bytes


@dataclass(frozen=True)
class ViewerMessage:
    """One message for a Foxglove channel; time_ns: log time, ns since the Unix epoch."""

    channel: ChannelSpec
    data: bytes
    time_ns: int


def _proto_spec(topic: str, cls) -> ChannelSpec:
    schema = cls.get_schema()
    return ChannelSpec(topic, "protobuf", schema.name, schema.encoding, bytes(schema.data))


def _bytes_fields(cls: type[Message]) -> set[str]:
    def is_bytes(a) -> bool:
        return a is bytes or any(x is bytes for x in typing.get_args(a))

    return {n for n, f in cls.model_fields.items() if is_bytes(f.annotation)}


def _inline_refs(node, defs: dict):
    """``node`` with every ``{"$ref": "#/$defs/X"}`` replaced by X (the models are not
    recursive), so a viewer needs no reference resolution."""
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            rest = {k: v for k, v in node.items() if k != "$ref"}
            return {**_inline_refs(defs[ref.rsplit("/", 1)[1]], defs), **rest}
        return {k: _inline_refs(v, defs) for k, v in node.items() if k != "$defs"}
    if isinstance(node, list):
        return [_inline_refs(v, defs) for v in node]
    return node


def json_schema(cls: type[Message]) -> dict:
    """The JSON Schema of ``cls`` as its JSON channel carries it (byte fields left out,
    references inlined)."""
    schema = cls.model_json_schema(mode="serialization")
    schema = _inline_refs(schema, schema.get("$defs", {}))
    drop = _bytes_fields(cls)
    schema["properties"] = {k: v for k, v in schema.get("properties", {}).items() if k not in drop}
    if "required" in schema:
        schema["required"] = [k for k in schema["required"] if k not in drop]
    schema["title"] = cls.KIND
    return schema


def json_payload(msg: Message) -> bytes:
    """``msg`` as its JSON channel carries it."""
    return msg.model_dump_json(exclude=_bytes_fields(type(msg))).encode()


class FoxgloveConverter:
    """Turn one robot's bus samples into Foxglove channel messages.

    Keeps the little state the conversion needs: the last intrinsics (the calibration is sent
    when they change and once a second) and a count of samples it could not decode.
    """

    def __init__(self, robot_id: str) -> None:
        self.robot_id = robot_id
        r = f"/{robot_id}"
        self.color = _proto_spec(f"{r}/camera/color", CompressedImage)
        self.depth = _proto_spec(f"{r}/camera/depth", RawImage)
        self.calibration = _proto_spec(f"{r}/camera/calibration", CameraCalibration)
        self.part_boxes = _proto_spec(f"{r}/camera/part_boxes", ImageAnnotations)
        self.user_mask = _proto_spec(f"{r}/camera/user_mask", CompressedImage)
        self.ellipsoids = _proto_spec(f"{r}/scene/ellipsoids", SceneUpdate)
        self.skeleton = _proto_spec(f"{r}/scene/skeleton", SceneUpdate)
        self.log = _proto_spec(f"{r}/log", Log)
        topics: list[Topic] = [*ALL_TOPICS, *(health_topic(s) for s in SERVICES)]
        self.json: dict[str, ChannelSpec] = {
            t.suffix: ChannelSpec(
                f"{r}/{t.suffix}",
                "json",
                t.message.KIND,
                "jsonschema",
                json.dumps(json_schema(t.message)).encode(),
            )
            for t in topics
        }
        self.undecodable = 0
        self._intrinsics = None
        self._calibration_ns = 0

    def channels(self) -> list[ChannelSpec]:
        """Every channel, in the order a recording declares them."""
        return [
            self.calibration,
            self.color,
            self.depth,
            self.part_boxes,
            self.user_mask,
            self.ellipsoids,
            self.skeleton,
            self.log,
            *self.json.values(),
        ]

    def convert(self, key: str, payload: bytes, time_ns: int) -> list[ViewerMessage]:
        """The Foxglove messages of one bus sample ([] for another robot's or a bad sample)."""
        parts = key.split("/")
        topic = topic_for_key(key)
        if topic is None or parts[1] != self.robot_id or parts[0] != ROOT:
            return []
        try:
            msg = decode(payload, topic.message, max_bytes=topic.max_bytes)
        except DecodeError as exc:
            self.undecodable += 1
            log.debug("%s: not shown: %s", key, exc)
            return []
        out = [ViewerMessage(self.json[topic.suffix], json_payload(msg), time_ns)]
        out += self._visual(msg, time_ns)
        return out

    def _visual(self, msg: Message, time_ns: int) -> list[ViewerMessage]:
        def vm(spec: ChannelSpec, fox) -> ViewerMessage:
            return ViewerMessage(spec, fox.encode(), time_ns)

        if isinstance(msg, RgbdFrame):
            return self._frame(msg, time_ns)
        if isinstance(msg, FrameParts):
            return [vm(self.part_boxes, fm.part_annotations(msg))]
        if isinstance(msg, UserMask):
            return [vm(self.user_mask, fm.mask_image(msg, time_ns / 1e9))]
        if isinstance(msg, StaticPose):
            return [vm(self.ellipsoids, fm.ellipsoid_scene(msg))]
        if isinstance(msg, SkeletonFrame):
            return [vm(self.skeleton, fm.skeleton_scene(msg))]
        if isinstance(msg, RobotAction):
            entry = fm.robot_log(msg)
            return [vm(self.log, entry)] if entry is not None else []
        if isinstance(msg, SpeechInput):
            return [vm(self.log, fm.speech_log(msg))]
        if isinstance(msg, OperatorAction):
            return [vm(self.log, fm.operator_log(msg))]
        return []

    def _frame(self, frame: RgbdFrame, time_ns: int) -> list[ViewerMessage]:
        out = []
        intr = frame.intrinsics
        if intr != self._intrinsics or time_ns - self._calibration_ns >= CALIBRATION_PERIOD_NS:
            self._intrinsics, self._calibration_ns = intr, time_ns
            out.append(
                ViewerMessage(
                    self.calibration,
                    fm.camera_calibration(intr, frame.capture_time_s).encode(),
                    time_ns,
                )
            )
        out.append(ViewerMessage(self.color, fm.color_image(frame).encode(), time_ns))
        try:
            depth = decode_depth(frame.depth, frame.depth_codec, (intr.height, intr.width))
        except ValueError as exc:
            self.undecodable += 1
            log.debug("frame %d: no depth image: %s", frame.frame_index, exc)
        else:
            out.append(
                ViewerMessage(
                    self.depth, fm.depth_image(depth, frame.capture_time_s).encode(), time_ns
                )
            )
        return out
