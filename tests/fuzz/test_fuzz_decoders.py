"""Every topic's decoder under random and mutated payloads: a DecodeError or a valid message.

The decoder is the one the bus runs (schemas.codec.decode with the topic's type and size
bound); the topics are the typed registry (schemas.topics) with every service's health.
Memory: Python and numpy allocations of one decode (tracemalloc) stay under a fixed bound.
"""

from __future__ import annotations

import math
import tracemalloc

import pytest
from hypothesis import given
from hypothesis import strategies as st

from schemas import codec, topics
from schemas.codec import DecodeError
from tests.foundation.test_schemas import EXAMPLES
from tests.fuzz.cases import count_case
from tests.fuzz.strategies import mutated_bytes, mutated_fields

TOPICS = list(topics.ALL_TOPICS) + [topics.health_topic(s) for s in topics.SERVICES]
PEAK_BYTES = 64 << 20  # no decode of a <= 8 MiB payload may hold more than this at once


def example(topic):
    return next(m for m in EXAMPLES if isinstance(m, topic.message))


def decode_like_the_bus(topic, data: bytes):
    """The decoded message or None (DecodeError); anything else raised fails the test."""
    tracemalloc.start()
    try:
        try:
            msg = codec.decode(data, topic.message, max_bytes=topic.max_bytes)
        except DecodeError as exc:
            assert "\n" not in str(exc)
            msg = None
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < PEAK_BYTES, f"{topic.suffix}: decode peaked at {peak} bytes"
    if msg is not None:
        assert isinstance(msg, topic.message)
        codec.encode(msg)  # what was accepted can be sent on
    count_case("decoders")
    return msg


def _ids(t):
    return t.suffix


@pytest.mark.parametrize("topic", TOPICS, ids=_ids)
@given(data=st.binary(max_size=4096))
def test_random_bytes(topic, data):
    decode_like_the_bus(topic, data)


@pytest.mark.parametrize("topic", TOPICS, ids=_ids)
@given(data=st.data())
def test_mutated_encodings(topic, data):
    base = codec.encode(example(topic))
    decode_like_the_bus(topic, data.draw(mutated_bytes(base)))


@pytest.mark.parametrize("topic", TOPICS, ids=_ids)
@given(data=st.data())
def test_mutated_fields(topic, data):
    base = codec.unpack(codec.encode(example(topic)))
    obj = data.draw(mutated_fields(base))
    try:
        payload = codec.pack(obj)
    except (TypeError, ValueError, OverflowError):  # not representable in msgpack (2**70)
        return
    decode_like_the_bus(topic, payload)


def _has_nan(obj) -> bool:
    if isinstance(obj, float):
        return not math.isfinite(obj)
    if isinstance(obj, dict):
        return any(_has_nan(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(_has_nan(v) for v in obj)
    return False


@pytest.mark.parametrize("topic", TOPICS, ids=_ids)
def test_fixed_hostile_payloads(topic):
    good = codec.unpack(codec.encode(example(topic)))
    wrong_version = dict(good, kind=good["kind"][:-1] + "9")
    other = next(t for t in TOPICS if t.message is not topic.message)
    cases = [
        b"",
        b"\xc1",
        codec.pack([1, 2]),
        codec.pack(wrong_version),
        codec.pack({k: v for k, v in good.items() if k != "kind"}),
        codec.encode(example(other)),
        bytes(topic.max_bytes + 1),
        b"\x91" * 100_000,  # 100k nested arrays
        b"\xdd\xff\xff\xff\xff",  # an array announcing 4 G entries
        b"\xc6\x7f\xff\xff\xff",
    ]  # a bin announcing 2 GB
    for payload in cases:
        assert decode_like_the_bus(topic, payload) is None
