"""Keep freed memory in the process heap during IPOPT solves (glibc only).

Every IPOPT iteration factorises the KKT matrix with MUMPS, which allocates its
work arrays (tens of MB for a collocation NLP) and frees them again. With glibc's
defaults, blocks that large are mapped from and unmapped back to the operating system
each time, and the next factorisation page-faults them in afresh: on the 2-core test
machine 0.9 s of system time in a 25-point Pareto front (10.8 s wall against 11.6-12.0
s; benchmarks/pareto.py). Raising glibc's mmap and trim thresholds to
:data:`THRESHOLD` keeps those blocks in the heap for reuse; the peak memory is the same
(283 MB in that front), only up to :data:`THRESHOLD` of freed memory is held back
instead of returned at once.

:func:`keep_freed_memory` does this once per process (``mallopt``); elsewhere (macOS,
musl, Windows) it does nothing. ``MOUNTOPT_MALLOC=default`` leaves the allocator alone
(``tuned``, the same as unset, raises the thresholds).
Results do not depend on it: only where the memory comes from changes.
"""

from __future__ import annotations

import ctypes
import os

from mountopt.errors import MountoptInputError

#: glibc's ``mallopt`` parameter numbers (malloc.h).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: Freed memory kept in the heap, and the size from which blocks are mapped (bytes).
THRESHOLD = 128 * 2**20

_done = False


def keep_freed_memory() -> bool:
    """Raise glibc's trim and mmap thresholds (once); whether it was done."""
    global _done
    if _done:
        return True
    value = os.environ.get("MOUNTOPT_MALLOC", "").strip().lower()
    if value == "default":
        return False
    if value not in ("", "tuned"):
        raise MountoptInputError(f"MOUNTOPT_MALLOC={value}: must be default (glibc's "
                                 "own thresholds) or tuned (the default)")
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    ok = (mallopt(M_MMAP_THRESHOLD, THRESHOLD) == 1
          and mallopt(M_TRIM_THRESHOLD, THRESHOLD) == 1)
    _done = ok
    return ok
