"""Where mountopt keeps compiled code: ``$MOUNTOPT_CACHE``, else ``~/.cache/mountopt``.

:mod:`mountopt.infra.compiled` stores there one shared library per compiled Function,
named ``<function>_<hash>.so``, the hash taken over the Function's serialisation (which
determines its C source), the compiler's name, its flags and the CasADi version;
:mod:`mountopt.infra.fncache` keeps derived symbolic Functions in ``functions/``. The same
code always maps to the
same file, so a cached library is never stale and the folder can be deleted at any
time (the next run compiles again). (Until issue 12 this module was a caching
compiler for CasADi's own JIT of the whole model; the solvers now compile small
per-point Functions themselves, so that JIT is no longer used.)
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """mountopt's cache folder: ``$MOUNTOPT_CACHE``, else ``~/.cache/mountopt``."""
    env = os.environ.get("MOUNTOPT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "mountopt"
