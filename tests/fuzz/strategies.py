"""Hypothesis strategies of hostile input: byte mutations, hostile values, field replacements."""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

#: values an attacker or a broken peer may put in any field
HOSTILE_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -0.0]),
    st.text(max_size=40),
    st.binary(max_size=40),
    st.lists(st.integers(), max_size=6),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
    st.sampled_from([10**12, -1, 2**63, 2**64, "accessibot/robot1/**", "x" * 5000]),
)


@st.composite
def mutated_bytes(draw, base: bytes) -> bytes:
    """``base`` with 1-8 random edits: bit flips, cuts, insertions, duplications, 0x00/0xFF."""
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 8))):
        if not data:
            data += draw(st.binary(min_size=1, max_size=16))
            continue
        i = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["flip", "cut", "insert", "dup", "byte"]))
        if op == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[i : i + draw(st.integers(1, 256))]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=32))
        elif op == "dup":
            j = draw(st.integers(i, min(len(data), i + 512)))
            data[i:i] = data[i:j] * draw(st.integers(1, 4))
        else:
            data[i] = draw(st.sampled_from([0x00, 0xFF, 0x7F, 0x80]))
    return bytes(data)


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:8]):
            out += _paths(v, prefix + (i,))
    return out


@st.composite
def mutated_fields(draw, base: dict) -> dict:
    """A deep copy of ``base`` with 1-3 fields replaced by hostile values or removed."""
    import copy

    obj = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(obj)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = obj
        for p in path[:-1]:
            parent = parent[p]
        if isinstance(parent, dict) and draw(st.booleans()) and path[-1] != "kind":
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(HOSTILE_VALUES)
    return obj
