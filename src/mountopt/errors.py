"""The two kinds of failure a user may see, and nothing else.

* :class:`MountoptInputError`: bad input (an engine value, an option, a file). The
  message is one line that names the field, the value and what is allowed; the CLI
  prints ``mountopt: error: <message>`` and exits with status 2.
* :class:`NotConvergedError`: the input was fine but a solver did not reach an
  answer (periodic solve, optimisation). The CLI prints one line and exits with 1.

Any other exception is a bug in mountopt and is shown as one (a traceback, exit
status 3): library code must never raise a bare ``ValueError`` for bad user input,
and the CLI never catches ``ValueError`` broadly.
"""

from __future__ import annotations


class MountoptInputError(ValueError):
    """Bad user input; ``str(err)`` is the one-line message for the user.

    Subclasses ``ValueError`` so that library callers that expect one keep working.
    """


class EngineError(MountoptInputError):
    """A bad engine description or override; the message is one line for the user."""


class NotConvergedError(RuntimeError):
    """A solve that did not converge was asked for an answer."""


def finite_cell(cell: str, where: str) -> float:
    """The number in a table cell, or :class:`MountoptInputError` naming ``where`` (file,
    line and column: ``"datasheet d.csv, line 3: stiffness_N_per_m"``) and the cell."""
    try:
        v = float(cell)
    except ValueError:
        raise MountoptInputError(f"{where} = {cell!r}: not a number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise MountoptInputError(f"{where} = {cell}: must be a finite number")
    return v
