"""Loops compiled by numba where it can be imported, for the few inner loops that numpy can only
write as whole temporaries (the forest walk, the feature probes' gathers).

Every compiled loop has a numpy twin giving the same bits, which is the reference in tests and
what runs on a platform without numba's wheels.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

log = logging.getLogger(__name__)

try:
    import numba
except ImportError:  # a platform without numba's wheels still runs, on the numpy twins
    numba = None

#: Whether `compiled` compiles (numba imported).
AVAILABLE = numba is not None


def compiled(fn: Callable) -> Callable | None:
    """`fn` compiled to machine code (numba's nopython mode, no bounds checks: the caller
    guarantees every index) when first called, or None without numba. cache: the machine code
    is kept beside the module (or in the user's cache where that is read-only), so compiling
    (~0.5 s a loop) is paid once per installation, not per process; where no cache can be
    written at all (a read-only image without a home), each process compiles its own."""
    if numba is None:
        return None
    try:
        return numba.njit(cache=True, nogil=True, boundscheck=False)(fn)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
        log.info("%s: compiled without a cache (%s)", fn.__qualname__, exc)
        return numba.njit(nogil=True, boundscheck=False)(fn)
