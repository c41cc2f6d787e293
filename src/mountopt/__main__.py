"""``mountopt`` (the console script) and ``python -m mountopt``: the command line's entry.

:func:`run` imports the command line (:mod:`mountopt.cli`, and through its subcommands
CasADi, pandas, scipy: a second or two) only once it is running, so that a Ctrl-C at
any moment of the start-up ends as a Ctrl-C during a command does: one line
``mountopt: error: interrupted`` on stderr and exit status 130, no traceback. This
module imports nothing heavy itself (``import mountopt`` is lazy, see its docstring).
"""

from __future__ import annotations

import sys

TYPE_CHECKING = False
if TYPE_CHECKING:  # typing costs ~7 ms of the start-up that no Ctrl-C may hit
    from collections.abc import Sequence
    from typing import NoReturn

#: Exit status of an interrupt: 128 + SIGINT (as :data:`mountopt.cli.EXIT_INTERRUPTED`).
EXIT_INTERRUPTED = 130


def run(args: Sequence[str] | None = None) -> NoReturn:
    """Run ``mountopt ARGS`` (default ``sys.argv[1:]``) and exit with its status."""
    try:
        try:
            from mountopt.cli import main

            main(args, prog_name="mountopt")
        finally:
            _ignore_sigint()  # the process is ending: a late Ctrl-C changes nothing
    except KeyboardInterrupt:
        _ignore_sigint()
        try:
            sys.stderr.write("mountopt: error: interrupted\n")
        except (OSError, ValueError):  # stderr closed: the status still tells
            pass
        _end_interrupted()
    except SystemExit as err:
        if err.code == EXIT_INTERRUPTED:
            _end_interrupted()
        raise
    sys.exit(0)  # not reached: main() exits with the command's status


def _end_interrupted() -> NoReturn:
    """Exit 130 at once. Every ``finally`` has run on the way here; what is left is the
    interpreter's shutdown, which in about 1 of 10 Ctrl-C during the imports ended the
    process *by* the signal (status -2, after the one line) instead of with 130 (seen
    with ``python -m mountopt``; the pending signal's source in the shutdown was not
    found), so it is skipped: buffers are flushed, nothing else is left to do."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(EXIT_INTERRUPTED)


def _ignore_sigint() -> None:
    import signal  # here, not at the top: enum and functools, ~5 ms of start-up

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):  # not the main thread
        pass


if __name__ == "__main__":
    run()
