"""msgpack wire encoding of messages. numpy arrays travel as dtype + shape + bytes; no pickle.

``encode(msg) -> bytes`` and ``decode(data, expected) -> msg`` are the only way a message
crosses the bus. ``decode`` raises :class:`DecodeError` (one line, naming the problem) for random
bytes, an unknown or unexpected kind (a wrong version), an oversized payload or invalid fields.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgpack
import numpy as np
from pydantic import ValidationError

from .base import MESSAGE_TYPES, Message

M = TypeVar("M", bound=Message)

_ND = "__nd__"
#: Upper bound for any payload unless a topic sets its own (bytes).
DEFAULT_MAX_BYTES = 16 * 1024 * 1024


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected kind."""


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        arr = np.ascontiguousarray(obj)
        if arr.dtype.hasobject:
            raise TypeError("object arrays cannot be encoded")
        return {_ND: True, "dtype": arr.dtype.str, "shape": list(arr.shape), "data": arr.tobytes()}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"cannot encode {type(obj).__name__}")


def _object_hook(obj: dict) -> Any:
    if obj.get(_ND) is True:
        try:
            dtype = np.dtype(obj["dtype"])
            if dtype.hasobject:
                raise DecodeError("object arrays are not allowed")
            shape = tuple(int(s) for s in obj["shape"])
            return np.frombuffer(obj["data"], dtype=dtype).reshape(shape)
        except (KeyError, TypeError, ValueError) as exc:
            raise DecodeError(f"bad array: {exc}") from None
    return obj


def pack(obj: Any) -> bytes:
    """msgpack-encode plain data (dicts, lists, numbers, bytes, numpy arrays)."""
    return msgpack.packb(obj, default=_default, use_bin_type=True)


def unpack(data: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> Any:
    """Inverse of :func:`pack`, with size and structure limits."""
    if len(data) > max_bytes:
        raise DecodeError(f"payload of {len(data)} bytes exceeds the limit of {max_bytes}")
    try:
        return msgpack.unpackb(
            data,
            object_hook=_object_hook,
            raw=False,
            strict_map_key=True,
            max_bin_len=max_bytes,
            max_str_len=max_bytes,
            max_array_len=1_000_000,
            max_map_len=100_000,
        )
    except DecodeError:
        raise
    except Exception as exc:  # msgpack raises many types on garbage
        raise DecodeError(f"not msgpack: {type(exc).__name__}: {exc}"[:200]) from None


def encode(msg: Message) -> bytes:
    """Encode a message to bytes (msgpack map with its ``kind`` tag)."""
    return pack(msg.model_dump(mode="python"))


def decode(
    data: bytes | bytearray | memoryview,
    expected: type[M] | tuple[type[M], ...] | None = None,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
) -> M:
    """Decode and validate bytes as a message.

    ``expected`` restricts the accepted message classes (a payload of another kind, another
    version included, is refused). With ``None`` any registered kind is accepted.
    """
    obj = unpack(bytes(data), max_bytes=max_bytes)
    if not isinstance(obj, dict):
        raise DecodeError(f"payload is a {type(obj).__name__}, not a message map")
    kind = obj.get("kind")
    if not isinstance(kind, str):
        raise DecodeError("payload has no kind tag")
    cls = MESSAGE_TYPES.get(kind)
    if cls is None:
        raise DecodeError(f"unknown message kind {kind!r}"[:200])
    allowed = (expected,) if isinstance(expected, type) else expected
    if allowed is not None and cls not in allowed:
        names = ", ".join(c.KIND for c in allowed)
        raise DecodeError(f"got kind {kind!r}, expected {names}")
    try:
        return cls.model_validate(obj)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first.get("loc", ()))
        raise DecodeError(f"invalid {kind}: {loc}: {first.get('msg')}"[:300]) from None
