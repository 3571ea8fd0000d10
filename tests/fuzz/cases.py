"""A count of the fuzz cases run per kind of input, printed at the end of a run (conftest)."""

from __future__ import annotations

CASES: dict[str, int] = {}


def count_case(kind: str, n: int = 1) -> None:
    CASES[kind] = CASES.get(kind, 0) + n
