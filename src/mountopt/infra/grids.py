"""Parsing value lists and grids given on the command line.

``A:B:N`` is N equally spaced values from A to B (A < B); ``A,B,C`` an explicit list;
a single number is a one-element list. Errors are one line naming the option
(:class:`~mountopt.errors.MountoptInputError`). ``max_count`` refuses a grid COUNT
before the values are made (a typo such as ``800:5000:1000000`` must not allocate and
then run for hours).
"""

from __future__ import annotations

import math

import numpy as np

from mountopt.errors import MountoptInputError


def parse_values(text: str, option: str, log: bool = False, positive: bool = False,
                 max_count: int | None = None, over: str = "") -> np.ndarray:
    """Values of a grid or list argument, e.g. ``1000:5000:9`` or ``1200,3000``.

    Parameters
    ----------
    text
        ``A:B:N``, ``A,B,C`` or one number.
    option
        The option's name, for messages (``--speed-rpm``).
    log
        ``A:B:N`` is logarithmically spaced (needs A > 0).
    positive
        Every value must be > 0.
    max_count
        Most values allowed; more is a one-line error (``over`` is appended to it,
        e.g. how to go past the limit).
    """
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise MountoptInputError(f"{option} = {text!r}: a grid is START:STOP:COUNT, "
                                     "e.g. 1e5:1e6:19")
        lo, hi = (parse_number(s, option, text) for s in parts[:2])
        try:
            n = int(parts[2])
        except ValueError:
            raise MountoptInputError(f"{option} = {text!r}: COUNT {parts[2]!r} must be a whole "
                             "number >= 1") from None
        if n < 1:
            raise MountoptInputError(f"{option} = {text!r}: COUNT must be >= 1, got {n}")
        if max_count is not None and n > max_count:
            raise MountoptInputError(f"{option} = {text!r}: COUNT {n} is more than "
                                     f"{max_count} values{over}")
        if n > 1 and not hi > lo:
            raise MountoptInputError(f"{option} = {text!r}: START must be less than STOP")
        if n == 1 and hi != lo:
            raise MountoptInputError(f"{option} = {text!r}: COUNT 1 needs START equal to STOP")
        if log:
            if lo <= 0:
                raise MountoptInputError(f"{option} = {text!r}: a logarithmic grid needs START > 0")
            values = np.geomspace(lo, hi, n)
        else:
            values = np.linspace(lo, hi, n)
    else:
        items = [s for s in text.split(",")]
        if not text or any(not s.strip() for s in items):
            raise MountoptInputError(f"{option} = {text!r}: empty value in the list")
        if max_count is not None and len(items) > max_count:
            raise MountoptInputError(f"{option}: {len(items)} values is more than "
                                     f"{max_count}{over}")
        values = np.array([parse_number(s, option, text) for s in items])
    if positive and np.any(values <= 0):
        raise MountoptInputError(f"{option} = {text!r}: every value must be > 0")
    return values


def parse_number(s: str, option: str, text: str) -> float:
    """A finite number from ``s`` (one-line error naming ``option = text`` otherwise)."""
    try:
        v = float(s)
    except ValueError:
        raise MountoptInputError(f"{option} = {text!r}: {s.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise MountoptInputError(f"{option} = {text!r}: {s.strip()!r} must be a finite number")
    return v
