"""Strict, frozen, versioned base of every message on the bus.

Every message class carries a ``kind`` tag such as ``"nisa.level.v1"``; a breaking change is a
new kind, never a silent reinterpretation. Sub-structures (vectors, boxes, ellipsoids) derive from
:class:`Struct`, which is strict and frozen too but has no tag.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, ConfigDict, Field

#: All registered message classes by their kind tag (filled by ``Message.__init_subclass__``).
MESSAGE_TYPES: dict[str, type["Message"]] = {}


class Struct(BaseModel):
    """Strict frozen sub-structure of a message (no type tag)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=False, ser_json_bytes="base64", val_json_bytes="base64"
    )


class Message(Struct):
    """Base of every bus message. Subclasses set ``kind: Literal["<area>.<name>.v<N>"]``."""

    KIND: ClassVar[str] = ""

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        field = cls.model_fields.get("kind")
        if field is None or not isinstance(field.default, str):
            raise TypeError(f"{cls.__name__} must declare a kind Literal with a default")
        if field.default in MESSAGE_TYPES and MESSAGE_TYPES[field.default] is not cls:
            raise TypeError(f"duplicate message kind {field.default!r}")
        cls.KIND = field.default
        MESSAGE_TYPES[field.default] = cls


#: A 3-vector in metres or a unit vector, OpenCV camera frame (x right, y down, z forward).
Vec3 = Annotated[tuple[float, float, float], Field(description="(x, y, z), camera frame")]

#: Seconds since the Unix epoch (wall clock of the machine that stamped it).
WallTime = Annotated[float, Field(ge=0.0, description="wall-clock time, s since the Unix epoch")]

#: Seconds on the stream's own clock (session timestamp_s or source clock).
StreamTime = Annotated[float, Field(ge=0.0, description="stream clock, s since stream start")]

FrameIndex = Annotated[int, Field(ge=0, description="frame index in the stream")]
