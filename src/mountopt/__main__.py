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
            from .cli import main

            main(args, prog_name="mountopt")
        finally:
            _ignore_sigint()  # the process is ending: a late Ctrl-C changes nothing
    except KeyboardInterrupt:
        _ignore_sigint()
        try:
            sys.stderr.write("mountopt: error: interrupted\n")
            sys.stderr.flush()
        except (OSError, ValueError):  # stderr closed: the status still tells
            pass
        sys.exit(EXIT_INTERRUPTED)
    sys.exit(0)  # not reached: main() exits with the command's status


def _ignore_sigint() -> None:
    import signal  # here, not at the top: enum and functools, ~5 ms of start-up

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (ValueError, OSError):  # not the main thread
        pass


if __name__ == "__main__":
    run()
