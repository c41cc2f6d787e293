"""Design variables of the optimiser: aliases, engine keys and default bounds.

A design variable is an engine key (``mounts.k``) with bounds. The short aliases
used by ``--free`` map to keys; bounds default to the table below (chosen to span
practical rubber mounts, counterweights and flywheels of a small twin) or, for any
other key, to [0.5, 2] times its baseline value. ``--bound KEY=LO:HI`` overrides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mountopt.description.engine import Engine, EngineError

#: alias -> engine key
ALIASES = {
    "k": "mounts.k",          # both mounts (B follows A unless mounts.k_b is set)
    "c": "mounts.c",
    "k_a": "mounts.k",        # mount A alone (mount B pinned at its baseline value)
    "c_a": "mounts.c",
    "k_b": "mounts.k_b",
    "c_b": "mounts.c_b",
    "cw_mass": "counterweights.mass",
    "cw_angle": "counterweights.angle",
    "flywheel": "masses.crank_flywheel_inertia",
    "spacing": "mounts.spacing",
    "k_lat": "mounts.k_lateral",   # lateral stiffness and damping (model.lateral)
    "c_lat": "mounts.c_lateral",
    "height": "mounts.height",
}

#: engine key -> (low, high, unit)
DEFAULT_BOUNDS = {
    "mounts.k": (2.0e4, 2.0e6, "N/m"),
    "mounts.k_b": (2.0e4, 2.0e6, "N/m"),
    "mounts.c": (50.0, 2.0e4, "N s/m"),
    "mounts.c_b": (50.0, 2.0e4, "N s/m"),
    "counterweights.mass": (0.0, 2.0, "kg"),
    "counterweights.angle": (math.pi / 2, 3 * math.pi / 2, "rad"),
    "masses.crank_flywheel_inertia": (0.02, 0.5, "kg m^2"),
    "mounts.spacing": (0.10, 0.60, "m"),
    "mounts.k_lateral": (2.0e4, 2.0e6, "N/m"),
    "mounts.k_lateral_b": (2.0e4, 2.0e6, "N/m"),
    "mounts.c_lateral": (50.0, 2.0e4, "N s/m"),
    "mounts.c_lateral_b": (50.0, 2.0e4, "N s/m"),
    "mounts.height": (-0.3, 0.3, "m"),
}


@dataclass(frozen=True)
class DesignVariable:
    """One free engine value with its bounds (SI units).

    IPOPT sees ``s`` in [0, 1]: linear over the bounds, or logarithmic when the bounds
    are positive and span a factor of ten or more (mount stiffness and damping), which
    makes the response closer to linear in ``s`` and the steps better behaved.
    """

    key: str
    low: float
    high: float
    baseline: float

    @property
    def log(self) -> bool:
        return self.low > 0 and self.high / self.low >= 10

    def to_unit(self, value):
        """Map a value to [0, 1] over the bounds (what IPOPT sees)."""
        if self.log:
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, s):
        if self.log:
            import casadi as ca

            lib = np if isinstance(s, float | int | np.floating | np.ndarray) else ca
            return self.low * lib.exp(s * math.log(self.high / self.low))
        return self.low + s * (self.high - self.low)


def resolve_free(names: list[str], engine: Engine, bounds: dict[str, tuple[float, float]]
                 ) -> tuple[list[DesignVariable], Engine]:
    """Design variables for ``--free`` names; the engine with any pinned values set.

    Freeing only mount A (``k_a``/``c_a``) pins mount B at its baseline by setting
    ``mounts.k_b``/``mounts.c_b`` explicitly; ``k``/``c`` keep both mounts equal. On a
    spatial engine ``k``/``c`` stand for every mount's ``k_w``/``c_w`` (one variable
    each).
    """
    numeric = set(engine.numeric_keys()) | {"mounts.k_b", "mounts.c_b"}
    keys, pins = [], {}
    # ``k``/``c`` (the default design of the force targets), as the body kind reads
    # them: both planar mounts' pair; every spatial mount's vertical rate and damper.
    names = engine.parts.body.expand_free(engine, names)
    for name in names:
        name = name.strip()
        if not name:
            raise ValueError("--free: empty variable name")
        key = ALIASES.get(name, name)
        if key not in numeric:
            raise ValueError(
                f"--free {name}: unknown design variable; aliases: {', '.join(ALIASES)}; "
                "or any numeric engine key (see `mountopt engine keys`)")
        if name in ("k_a", "c_a", "k_b", "c_b"):
            for pin in ("mounts.k_b", "mounts.c_b"):
                if pin.endswith(name[0] + "_b") and engine.get(pin) is None:
                    pins[pin] = engine.get("mounts." + name[0])
        if key in keys:
            raise ValueError(f"--free {name}: {key} is already free")
        keys.append(key)
    if pins:
        engine = engine.with_values(pins)
    for key in bounds:
        if key not in keys:
            raise ValueError(f"--bound {key}: not a free variable (free: {', '.join(keys)})")
    out = []
    for key in keys:
        base = float(engine.get(key))
        if key in bounds:
            lo, hi = bounds[key]
        elif key == "gas.load" and getattr(engine.gas, "traces", None):
            # Beyond the traces' loads the pressure is held (zero gradient): stay inside.
            loads = [float(t.load) for t in engine.gas.traces]
            lo, hi = min(loads), max(loads)
            if not lo < hi:
                raise ValueError(f"--free gas.load: the engine's pressure traces all have "
                                 f"load {lo:g}; nothing to choose between")
        elif key in DEFAULT_BOUNDS:
            lo, hi, _ = DEFAULT_BOUNDS[key]
        else:
            lo, hi = sorted((0.5 * base, 2.0 * base))
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise ValueError(f"--bound {key}={lo}:{hi}: LO must be less than HI")
        try:
            engine.with_values({key: lo})
            engine.with_values({key: hi})
        except EngineError as err:
            raise ValueError(f"--bound {key}={lo}:{hi}: outside the allowed range ({err})"
                             ) from None
        out.append(DesignVariable(key, float(lo), float(hi), base))
    return out, engine


def parse_bound(text: str) -> tuple[str, tuple[float, float]]:
    """``KEY=LO:HI`` (KEY an alias or engine key)."""
    if "=" not in text or ":" not in text.split("=", 1)[1]:
        raise ValueError(f"--bound {text!r}: must be KEY=LO:HI, e.g. mounts.k=1e5:1e6")
    key, rng = text.split("=", 1)
    lo_s, hi_s = rng.split(":", 1)
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ValueError(f"--bound {text!r}: LO and HI must be numbers") from None
    if not lo < hi:
        raise ValueError(f"--bound {text!r}: LO must be less than HI")
    return ALIASES.get(key.strip(), key.strip()), (lo, hi)


def design_parameters(model, variables: list[DesignVariable], s, follow: dict | None = None,
                      base: np.ndarray | None = None):
    """The model's parameter vector as an expression of the unit design variables ``s``
    (CasADi symbols or numbers): ``base`` (default ``model.p0``) with each variable's
    key set to ``var.from_unit(s_i)``, then every follower key set to its leader's
    value (``follow``: follower -> leader). One definition for the NLP, its per-point
    derivative blocks and the numeric re-solves."""
    import casadi as ca

    base = model.p0 if base is None else base
    symbolic = isinstance(s, ca.SX | ca.MX)
    entries = ([type(s)(float(v)) for v in base] if symbolic else
               [float(v) for v in base])
    for i, var in enumerate(variables):
        entries[model.param_index(var.key)] = var.from_unit(s[i])
    for follower, leader in (follow or {}).items():
        entries[model.param_index(follower)] = entries[model.param_index(leader)]
    return ca.vertcat(*entries) if symbolic else np.array(entries, float)
