"""Figures at the edge: matplotlib is imported only inside the plotting functions.

Shared layout rules: a legend sits beside its axes, never over the curves
(:func:`legend_beside`); a title is wrapped to the figure's width, never cut off
(:func:`wrap_title`).
"""

from __future__ import annotations

import textwrap
from typing import Any


def legend_beside(ax: Any, **kw: Any) -> Any:
    """The legend of ``ax`` to the right of it, outside the plotting area (constrained
    layout makes room for it)."""
    kw.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def wrap_title(text: str, width_in: float, fontsize: float = 12.0) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points
    (an average character is about 0.55 em wide)."""
    chars = max(20, int(width_in * 72 / (0.55 * fontsize)))
    return "\n".join(textwrap.wrap(text, chars)) or text
