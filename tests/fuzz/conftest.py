"""Hypothesis profiles of the fuzz suite and a count of the cases it ran.

Default: profile ``fuzz-fast`` (few examples per property; the whole suite well under 40 s).
Longer: ``ACCESSIBOT_FUZZ=long python -m pytest tests/fuzz`` (profile ``fuzz-long``, 40x the
examples) or any profile by name with hypothesis' own ``--hypothesis-profile NAME``.
Every random choice is hypothesis' own; no example database is written into the checkout: a
failure prints the ``@reproduce_failure`` blob that replays it.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

_COMMON = dict(
    deadline=None,
    print_blob=True,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)
settings.register_profile("fuzz-fast", max_examples=25, **_COMMON)
settings.register_profile("fuzz-long", max_examples=1000, **_COMMON)
settings.load_profile("fuzz-long" if os.environ.get("ACCESSIBOT_FUZZ") == "long" else "fuzz-fast")

from tests.fuzz.cases import CASES  # noqa: E402


def pytest_terminal_summary(terminalreporter):
    if CASES:
        total = sum(CASES.values())
        parts = ", ".join(f"{k} {v}" for k, v in sorted(CASES.items()))
        terminalreporter.write_line(f"fuzz cases run: {total} ({parts})")
