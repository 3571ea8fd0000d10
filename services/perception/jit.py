"""Loops compiled by numba where it can be imported, for the few inner loops that numpy can only
write as whole temporaries (the forest walk, the feature probes' gathers).

Every compiled loop has a numpy twin giving the same bits, which is the reference in tests and
what runs on a platform without numba's wheels.
"""

from __future__ import annotations

from collections.abc import Callable

try:
    import numba
except ImportError:  # a platform without numba's wheels still runs, on the numpy twins
    numba = None

#: Whether `compiled` compiles (numba imported).
AVAILABLE = numba is not None


def compiled(fn: Callable) -> Callable | None:
    """`fn` compiled to machine code (numba's nopython mode, no bounds checks: the caller
    guarantees every index), or None without numba. cache: the machine code is kept beside the
    module (or in the user's cache where that is read-only), so compiling (~0.5 s a loop) is
    paid once per installation, not per process."""
    if numba is None:
        return None
    return numba.njit(cache=True, nogil=True, boundscheck=False)(fn)
