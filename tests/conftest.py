"""Suite-wide settings.

The compiled-code and derived-Function caches (``$MOUNTOPT_CACHE``, README "Caches")
are isolated per test run: every run starts from an empty cache, as on a fresh CI
machine, so the suite's time and its code paths (load or derive, compile or reuse) do
not depend on what a developer's ``~/.cache/mountopt`` holds. The folder is made once by
the controlling process, inherited by the xdist workers and by every subprocess a test
starts, and removed at the end.
"""

from __future__ import annotations

import os
import shutil
import tempfile

_OWNED: list[str] = []


def pytest_configure(config) -> None:
    if hasattr(config, "workerinput"):  # an xdist worker: the controller set it up
        return
    path = tempfile.mkdtemp(prefix="mountopt-test-cache-")
    _OWNED.append(path)
    os.environ["MOUNTOPT_CACHE"] = path


def pytest_unconfigure(config) -> None:
    while _OWNED:
        shutil.rmtree(_OWNED.pop(), ignore_errors=True)
