"""The cylinders and counterweights of a spatial crank train as the description gives
them, as numbers: the ``geometry.layout`` shorthands (:data:`LAYOUTS`), the cylinder
table (explicit or generated) and every counterweight's mass, radius and position."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

PI = math.pi


@dataclass(frozen=True)
class Layout:
    """A standard cylinder table: per cylinder the pin lag behind pin 1, the firing
    crank angle, the bank angle (rad) and the axial position in cylinder spacings."""

    description: str
    firing_order: str
    pins: tuple[float, ...]
    firings: tuple[float, ...]
    banks: tuple[float, ...]
    positions: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.pins)


def _inline(description: str, order: str, pins: tuple, firings: tuple) -> Layout:
    n = len(pins)
    return Layout(description, order, pins, firings, (0.0,) * n, tuple(float(i) for i in
                                                                          range(n)))


#: The ``geometry.layout`` shorthands (docs/engine_format.md lists them with sketches).
LAYOUTS: dict[str, Layout] = {
    "inline-2-360": _inline("in-line twin, pins in phase, even firing", "1-2 (360/360)",
                            (0.0, 0.0), (0.0, 2 * PI)),
    "inline-2-180": _inline("in-line twin, pins opposite", "1-2 (180/540)",
                            (0.0, PI), (0.0, PI)),
    "inline-2-270": _inline("in-line twin, pins 270 deg apart", "1-2 (270/450)",
                            (0.0, 1.5 * PI), (0.0, 1.5 * PI)),
    "inline-3": _inline("in-line three, pins 120 deg apart", "1-2-3 (240 each)",
                        (0.0, 4 * PI / 3, 2 * PI / 3), (0.0, 4 * PI / 3, 8 * PI / 3)),
    "inline-4": _inline("in-line four, flat-plane crank", "1-3-4-2 (180 each)",
                        (0.0, PI, PI, 0.0), (0.0, 3 * PI, PI, 2 * PI)),
    "inline-6": _inline("in-line six, mirror-symmetric crank", "1-5-3-6-2-4 (120 each)",
                        (0.0, 2 * PI / 3, 4 * PI / 3, 4 * PI / 3, 2 * PI / 3, 0.0),
                        (0.0, 8 * PI / 3, 4 * PI / 3, 10 * PI / 3, 2 * PI / 3, 2 * PI)),
    "v-twin-90": Layout("90 deg V-twin, one shared crank pin, banks at -45 and +45 deg",
                        "2-1 (270/450): cylinder 1 fires 270 deg after cylinder 2",
                        (0.0, 0.0), (7 * PI / 4, PI / 4), (-PI / 4, PI / 4), (0.0, 1.0)),
    "boxer-2": Layout("flat twin, opposed cylinders, pins opposite", "1-2 (360/360)",
                      (0.0, PI), (1.5 * PI, 3.5 * PI), (-PI / 2, PI / 2), (0.0, 1.0)),
}


def cylinder_table(engine: Engine) -> list[dict]:
    """The cylinders as dicts (name, x, bank_angle, pin_angle, firing_angle, overrides;
    ``spacings``: x in cylinder spacings for a layout, else None): the explicit table,
    or the one ``geometry.layout`` generates."""
    if engine.cylinder is not None:
        return [{**c.model_dump(), "spacings": None} for c in engine.cylinder]
    lay = LAYOUTS[engine.geometry.layout]
    s = engine.geometry.cylinder_spacing
    return [{"name": str(i + 1), "x": lay.positions[i] * s, "bank_angle": lay.banks[i],
             "pin_angle": lay.pins[i], "firing_angle": lay.firings[i],
             "spacings": lay.positions[i]} for i in range(lay.n)]



def counterweight_table(engine: Engine, cyls: list[dict] | None = None) -> list[tuple]:
    """``(mass, radius, x)`` of every counterweight: a throw's ``[[counterweight]]``
    entries, or the ``[counterweights]`` one at the cylinder's x."""
    cyls = cylinder_table(engine) if cyls is None else cyls
    out, covered = [], set()
    x_of = {c["name"]: c["x"] for c in cyls}
    for cw in engine.counterweight or []:
        covered.add(cw.cylinder)
        out.append((cw.mass, cw.radius, x_of[cw.cylinder] if cw.x is None else cw.x))
    cw0 = engine.counterweights
    out += [(cw0.mass, cw0.radius, c["x"]) for c in cyls if c["name"] not in covered]
    return out
