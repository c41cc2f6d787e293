"""Progress bars of the long commands (sweep, pareto, orders, optimize --starts, simulate).

One constructor, :func:`progress_bar`, used by every long-running library call: a tqdm
bar on stderr when ``enabled`` (the commands' ``--progress/--no-progress``) and stderr
is a terminal (a log file or a pipe gets no carriage-return noise), else an object
with the same methods that does nothing, so callers never test the flag. A run that
fails closes its bar with ``close(clear=True)``, so the one-line error starts a line
of its own.

While a run compiles its model with the C compiler (``--jit``) nothing finishes for
seconds to a minute; a bar would sit at ``0/190`` with a meaningless time estimate.
``compiling=True`` shows :data:`COMPILING` instead, with the seconds ticking, until the
first unit of work finishes; the rate and time left are then counted from that moment,
so they describe the solves, not the compiler.
"""

from __future__ import annotations

import sys
import threading
from contextlib import contextmanager
from typing import Any

#: Shown while a ``--jit`` run compiles, before its first result.
COMPILING = "compiling (first run, cached afterwards)"


class Progress:
    """A progress bar (or nothing): ``update(n)``, ``note(text)``, ``close()``.

    Use :func:`progress_bar` to make one. Also a context manager (closes on exit).
    """

    def __init__(self, total: float | None, desc: str, *, enabled: bool = True,
                 unit: str = "pt", initial: float = 0, compiling: bool = False,
                 engine_time: bool = False):
        self.desc = desc
        self.total = total
        self.n = initial
        self._bar: Any = None
        self._compiling = bool(compiling) and enabled
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()
        if not enabled or not _terminal():
            self._compiling = False
            return
        from tqdm import tqdm

        fmt = None
        if engine_time:  # simulated seconds, rounded: "1.25/3.00 s engine time"
            fmt = ("{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s engine time "
                   "[{elapsed}<{remaining}]")
        self._bar = tqdm(total=total, initial=initial, desc=desc, unit=unit,
                         file=sys.stderr, dynamic_ncols=True, smoothing=0.1,
                         bar_format=fmt, leave=True)
        if self._compiling:
            self._bar.set_description_str(f"{desc}: {COMPILING}")
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    def _tick(self) -> None:
        """Redraw once a second while compiling, so the elapsed time moves."""
        while not self._stop.wait(1.0):
            bar = self._bar
            if bar is None or not self._compiling:
                return
            bar.refresh()

    def _compiled(self) -> None:
        """The first result came: drop the notice, restart the rate from now."""
        self._compiling = False
        self._stop.set()
        self._bar.set_description_str(self.desc, refresh=False)
        self._bar.unpause()  # the compile time leaves the rate and the estimate

    def update(self, n: float = 1) -> None:
        """``n`` more units done (for an engine-time bar: seconds simulated)."""
        self.n += n
        if self._bar is None:
            return
        if self._compiling:
            self._compiled()
        self._bar.update(n)

    def set_total(self, total: float) -> None:
        """Change the total (a run that learns its size late)."""
        self.total = total
        if self._bar is not None:
            self._bar.total = total
            self._bar.refresh()

    def note(self, text: str) -> None:
        """A short status after the bar (e.g. ``2 not converged``)."""
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=False)

    def close(self, clear: bool = False) -> None:
        """Finish the bar; ``clear``: erase it (a run that failed)."""
        self._stop.set()
        if self._bar is not None:
            if clear:
                self._bar.leave = False
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(clear=exc_type is not None)


def _terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def progress_bar(total: float | None, desc: str, *, enabled: bool = True,
                 unit: str = "pt", initial: float = 0, compiling: bool = False,
                 engine_time: bool = False) -> Progress:
    """A progress bar on stderr, or a silent stand-in when ``enabled`` is False.

    Parameters
    ----------
    total
        Units of work (points, speeds, starts; for ``engine_time`` seconds simulated).
    desc
        Name shown before the bar (the command: ``sweep``, ``pareto``, ...).
    enabled
        False for ``--no-progress``: nothing is drawn (nor when stderr is not a
        terminal).
    unit
        Name of one unit (``pt``, ``speed``, ``start``).
    initial
        Units already done (a resumed run).
    compiling
        The run compiles first (``--jit``): show :data:`COMPILING` until the first
        update.
    engine_time
        Show ``n/total`` as seconds of engine time rounded to 0.01 s.
    """
    return Progress(total, desc, enabled=enabled, unit=unit, initial=initial,
                    compiling=compiling, engine_time=engine_time)


@contextmanager
def compiling_notice(desc: str, enabled: bool = True):
    """Show ``desc: compiling (first run, cached afterwards)`` with the seconds
    ticking while the body runs (a model build with ``--jit``), then remove it."""
    if not enabled or not _terminal():
        yield
        return
    from tqdm import tqdm

    bar = tqdm(total=None, desc=f"{desc}: {COMPILING}", file=sys.stderr, leave=False,
               bar_format="{desc} [{elapsed}]")
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(1.0):
            bar.refresh()

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        stop.set()
        ticker.join()
        bar.close()
