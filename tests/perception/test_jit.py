"""The compiled loops' wrapper: a loop compiles, and one whose machine code has nowhere to be
kept still compiles, without a cache."""

from __future__ import annotations

import logging

import numpy as np

from services.perception import jit

TOTAL = """
def total(x):
    s = 0.0
    for v in x:
        s += v
    return s
"""


def test_a_loop_with_nowhere_to_keep_its_code_compiles_without_a_cache(caplog):
    # A function with no source file (here: exec'd) has no cache locator, as a module on a
    # read-only image with no home directory has none: numba refuses cache=True for it.
    ns: dict = {}
    exec(TOTAL, ns)
    with caplog.at_level(logging.INFO, logger="services.perception.jit"):
        total = jit.compiled(ns["total"])
    assert total is not None and total(np.arange(5.0)) == 10.0
    assert any("without a cache" in r.getMessage() for r in caplog.records)
    assert type(total._cache).__name__ == "NullCache"


def test_a_loop_from_a_module_compiles_with_its_cache():
    from services.perception import forest_walk

    walk = forest_walk._walk_compiled
    assert walk is not None and type(walk._cache).__name__ == "FunctionCache"
