"""Parsing value lists and grids given on the command line.

``A:B:N`` is N equally spaced values from A to B (A < B); ``A,B,C`` an explicit list;
a single number is a one-element list. Errors are one line naming the option.
"""

from __future__ import annotations

import math

import numpy as np


def parse_values(text: str, option: str, log: bool = False, positive: bool = False
                 ) -> np.ndarray:
    """Values of a grid or list argument, e.g. ``1000:5000:9`` or ``1200,3000``."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"{option} = {text!r}: a grid is START:STOP:COUNT, e.g. 1e5:1e6:19")
        lo, hi = (_number(s, option, text) for s in parts[:2])
        try:
            n = int(parts[2])
        except ValueError:
            raise ValueError(f"{option} = {text!r}: COUNT {parts[2]!r} must be a whole "
                             "number >= 1") from None
        if n < 1:
            raise ValueError(f"{option} = {text!r}: COUNT must be >= 1, got {n}")
        if n > 1 and not hi > lo:
            raise ValueError(f"{option} = {text!r}: START must be less than STOP")
        if n == 1 and hi != lo:
            raise ValueError(f"{option} = {text!r}: COUNT 1 needs START equal to STOP")
        if log:
            if lo <= 0:
                raise ValueError(f"{option} = {text!r}: a logarithmic grid needs START > 0")
            values = np.geomspace(lo, hi, n)
        else:
            values = np.linspace(lo, hi, n)
    else:
        items = [s for s in text.split(",")]
        if not text or any(not s.strip() for s in items):
            raise ValueError(f"{option} = {text!r}: empty value in the list")
        values = np.array([_number(s, option, text) for s in items])
    if positive and np.any(values <= 0):
        raise ValueError(f"{option} = {text!r}: every value must be > 0")
    return values


def _number(s: str, option: str, text: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise ValueError(f"{option} = {text!r}: {s.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{option} = {text!r}: {s.strip()!r} must be a finite number")
    return v
