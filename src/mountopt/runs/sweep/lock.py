"""One writer per table: an advisory lock on ``<out>.lock`` for the whole run.

A second sweep (or Pareto run) on the same ``--out`` while the first still runs would
append the same points twice. The recorder therefore takes an exclusive ``flock`` on
``<out>.lock`` before it reads or writes anything, and keeps it until the run ends;
the file holds the holder's pid, host, start time and command line, which the refusal
names. The kernel drops the lock when the holding process dies in any way (a kill
included), so a killed run never leaves a stale lock: the lock file may stay behind,
but an unheld lock file means nothing. Worker processes never hold it.

POSIX only (``fcntl``); elsewhere no lock is taken.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from pathlib import Path

from mountopt.errors import MountoptInputError

try:
    import fcntl
except ImportError:  # not POSIX: no locking
    fcntl = None  # type: ignore[assignment]


def lock_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".lock")


class TableLock:
    """The exclusive lock of one output table (see the module docstring)."""

    def __init__(self, table: str | Path, option: str = "--out"):
        self.table = Path(table)
        self.path = lock_path(self.table)
        self.option = option
        self._fd: int | None = None

    def acquire(self) -> TableLock:
        """Take the lock, or raise a one-line :class:`MountoptInputError` naming the
        process that holds it."""
        if fcntl is None or self._fd is not None:
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = _describe(_read(fd))
                os.close(fd)
                raise MountoptInputError(
                    f"{self.option} {str(self.table)!r}: in use by another run ({holder}); "
                    "wait for it to finish or stop it, or choose another "
                    f"{self.option}") from None
            # The holder before us may have removed the file after we opened it: then
            # we hold a lock on a file nobody else sees; open the current one again.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "since": time.strftime("%Y-%m-%d %H:%M:%S"),
                "command": " ".join(os.path.basename(a) if i == 0 else a
                                    for i, a in enumerate(sys.argv))[:300]}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock (in that order, so that a waiting
        process that opened the old file notices and opens the new one)."""
        if self._fd is None:
            return
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> TableLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read(fd: int) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        return {}


def _describe(info: dict) -> str:
    if not info:
        return "a process that has not yet written its name"
    parts = [f"pid {info.get('pid', '?')} on {info.get('host', '?')}"]
    if info.get("since"):
        parts.append(f"since {info['since']}")
    if info.get("command"):
        parts.append(f"`{info['command']}`")
    return ", ".join(parts)
