"""Design variables of a mount-system design: mount keys, shell patterns, ties and
their default bounds (docs/optimize.md section 8.1).

Any numeric mount key (``mount.<name>.k_u``, ``c_w``, ``x``, ``rz``, ...) may be free;
``--free`` names may be shell patterns (``mount.*.k_?``), and ties make several keys
one variable (a follower ``-KEY`` takes the negated value: mirror-image angles and
positions). Used by :mod:`mountopt.design.mount_design` and the CLI's
``--show-bounds``.
"""

from __future__ import annotations

import fnmatch
import math

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine, field_info
from mountopt.description.schema import range_of, unit_of
from mountopt.design.design import DesignVariable, design_parameters, resolve_free
from mountopt.errors import MountoptInputError

#: Default free variables of the decoupling target: the nine rates of three mounts.
DEFAULT_FREE = ["mount.*.k_u", "mount.*.k_v", "mount.*.k_w"]
RATE_FACTORS = (0.2, 5.0)
POSITION_RANGE = 0.05  # m either side of the baseline
ANGLE_RANGE = math.radians(30.0)  # rad either side of the baseline


def default_bounds(key: str, baseline: float) -> tuple[float, float] | None:
    """Default bounds of a mount key: rates and dampings 0.2..5 x the baseline,
    positions +-50 mm, angles +-30 deg about the baseline; None for other keys."""
    if not key.startswith("mount."):
        return None
    name = key.rsplit(".", 1)[1]
    if name[:2] in ("k_", "c_"):
        if baseline <= 0:
            return None
        return RATE_FACTORS[0] * baseline, RATE_FACTORS[1] * baseline
    if name in ("x", "y", "z"):
        return baseline - POSITION_RANGE, baseline + POSITION_RANGE
    if name in ("rx", "ry", "rz"):
        return baseline - ANGLE_RANGE, baseline + ANGLE_RANGE
    return None


def expand_free(names: list[str], engine: Engine) -> list[str]:
    """``--free`` names with shell patterns (``mount.*.k_w``) expanded over the
    engine's numeric keys (in the engine's key order within a pattern), each once."""
    keys = engine.numeric_keys()
    out: list[str] = []
    given: list[str] = []
    for name in names:
        name = name.strip()
        if name in given:
            raise MountoptInputError(f"--free {name}: given twice")
        given.append(name)
        if any(ch in name for ch in "*?["):
            hit = [k for k in keys if fnmatch.fnmatchcase(k, name)]
            if not hit:
                raise MountoptInputError(f"--free {name}: matches no numeric engine key")
            new = [k for k in hit if k not in out]
            if not new:
                raise MountoptInputError(f"--free {name}: matches only keys named before "
                                         f"({', '.join(hit)}); it adds no variable")
            out += new
        elif name in out:
            raise MountoptInputError(f"--free {name}: matched by a pattern before it; "
                                     "name each variable once")
        else:
            out.append(name)
    return out


def parse_tie(text: str) -> tuple[str, list[str]]:
    """``LEADER=FOLLOWER[=FOLLOWER...]``: one variable, several keys; a follower
    written ``-KEY`` takes the negated value (mirror-image angles and positions)."""
    parts = [t.strip() for t in text.split("=")]
    if len(parts) < 2 or not all(parts):
        raise MountoptInputError(f"--tie {text}: must be KEY=KEY[=KEY...], e.g. "
                                 "mount.FL.k_w=mount.FR.k_w")
    return parts[0], parts[1:]


def mount_variables(engine: Engine, free: list[str] | None,
                    bounds: dict[str, tuple[float, float]],
                    ties: list[tuple[str, list[str]]]
                    ) -> tuple[list[DesignVariable], dict[str, str], Engine]:
    """Design variables (mount keys with the default bounds of :func:`default_bounds`),
    followers (follower -> leader; a leader ``-KEY``: the negated value) and the
    engine (ties applied to its baseline: followers take the leader's value)."""
    names = free if free is not None else DEFAULT_FREE
    keys = expand_free(names, engine)
    explicit = {n.strip() for n in names}
    numeric = set(engine.numeric_keys())
    follow: dict[str, str] = {}
    for leader, followers in ties:
        signs = {k.lstrip("-"): ("-" if k.startswith("-") else "") for k in followers}
        followers = list(signs)
        text = "=".join([leader, *(signs[k] + k for k in followers)])
        for k in [leader, *followers]:
            if k not in numeric:
                raise MountoptInputError(f"--tie {text}: {k} is not a numeric engine key "
                                         "(see `mountopt engine keys`)")
        check_tie_units(text, leader, followers, signs)
        if leader not in keys:
            raise MountoptInputError(f"--tie {leader}=...: the first key must be a free "
                                     f"variable (free: {', '.join(keys)})")
        for k in followers:
            if k in explicit:
                raise MountoptInputError(f"--tie {leader}={k}: {k} follows {leader}; "
                                         "free only the first key of a tie")
            if k in keys:  # matched by a pattern of --free: it follows instead
                keys.remove(k)
            if k in follow or k == leader:
                raise MountoptInputError(f"--tie {leader}={k}: {k} is tied twice")
            follow[k] = signs[k] + leader
    if follow:
        engine = engine.with_values({k: tied_value(engine.get(v.lstrip("-")), v)
                                     for k, v in follow.items()})
    full = dict(bounds)
    for k in keys:
        if k not in full and k in numeric:
            b = default_bounds(k, float(engine.get(k)))
            if b is not None:
                full[k] = b
    try:
        variables, engine = resolve_free(keys, engine, full)
    except ValueError as err:
        raise MountoptInputError(str(err)) from None
    return variables, follow, engine


def check_tie_units(text: str, leader: str, followers: list[str], signs: dict[str, str]
                    ) -> None:
    """One-line error unless every follower has its leader's unit (a rate follows a
    rate, not a damping: ``mountopt engine keys``) and a negated follower (``-KEY``) may
    take negative values (positions and angles, not rates)."""
    lead_unit = unit_of(field_info(leader)) or "-"
    for k in followers:
        unit = unit_of(field_info(k)) or "-"
        if unit != lead_unit:
            raise MountoptInputError(f"--tie {text}: {k} is in {unit}, {leader} in "
                                     f"{lead_unit}; a tie joins keys of the same unit")
        if signs.get(k) == "-" and _nonnegative(k):
            raise MountoptInputError(f"--tie {text}: -{k}: {k} cannot be negative (allowed "
                                     f"{range_of(field_info(k))} {unit}); -KEY mirrors "
                                     "positions and angles")


def _nonnegative(key: str) -> bool:
    """Whether the schema bounds ``key`` below by 0 (or more)."""
    for meta in field_info(key).metadata:
        for attr in ("gt", "ge"):
            bound = getattr(meta, attr, None)
            if bound is not None and bound >= 0:
                return True
    return False


def tied_value(value, leader: str):
    """A follower's value from its leader's (negated for a ``-KEY`` leader)."""
    return -value if leader.startswith("-") else value


def tied_parameters(keys, variables: list[DesignVariable], s, follow: dict[str, str]):
    """:func:`design_parameters` with the ties, negated ones included."""
    plain = {k: v for k, v in follow.items() if not v.startswith("-")}
    p = design_parameters(keys, variables, s, plain)
    neg = {k: v[1:] for k, v in follow.items() if v.startswith("-")}
    if not neg:
        return p
    symbolic = isinstance(p, ca.MX | ca.SX)
    entries = ca.vertsplit(p) if symbolic else list(p)
    for k, lead in neg.items():
        entries[keys.param_index(k)] = -entries[keys.param_index(lead)]
    return ca.vertcat(*entries) if symbolic else np.array(entries, float)


def bounds_table(variables: list[DesignVariable], follow: dict[str, str]) -> str:
    """``--show-bounds``: every design variable, its baseline, bounds and followers."""
    lines = [f"{'design variable':<32}{'baseline':>14}{'low':>14}{'high':>14}  ties"]
    for v in variables:
        tied = ", ".join((k if lead == v.key else "-" + k) for k, lead in follow.items()
                         if lead.lstrip("-") == v.key)
        lines.append(f"{v.key:<32}{v.baseline:>14.6g}{v.low:>14.6g}{v.high:>14.6g}  "
                     f"{tied}")
    return "\n".join(lines)
