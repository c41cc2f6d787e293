"""Tolerances as data: which engine values vary in production, how, and together.

A tolerance is written ``KEY=SPEC`` (``--tolerance``, or a ``[tolerances]`` table of
the engine file), KEY an engine key or a wildcard pattern over the numeric engine
keys (``mounts.k*``, ``mount.*.k_w``), SPEC one of

=================  =============================================================
``+-15%``          uniform within +-15 % of the nominal value
``+-0.01``         uniform within +-0.01 (the key's unit) of the nominal value
``normal:SIGMA``   normal, standard deviation SIGMA (unit of the key, or ``5%``
                   of the nominal), truncated at +-3 SIGMA
``uniform:LO:HI``  uniform between LO and HI (absolute values)
=================  =============================================================

A *group* (``--tolerance-group NAME=PATTERN``) makes every matching toleranced key
vary together, e.g. all rubber rates with temperature: one random factor drives them
all, each key through its own distribution at the same probability level. Every
other toleranced key is a factor of its own. Sampling (:mod:`.sampling`) works on the
factors' unit variables ``q`` in [0, 1]; :meth:`ToleranceSet.values` maps them to
engine values.
"""

from __future__ import annotations

import fnmatch
import math
import re
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import norm

from mountopt.description.engine import Engine, EngineError
from mountopt.errors import MountoptInputError

#: Normal tolerances are truncated at this many standard deviations.
NORMAL_TRUNCATION = 3.0
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


@dataclass(frozen=True)
class Tolerance:
    """How one engine value varies.

    ``kind``: ``"relative"`` (``spread`` a fraction, uniform), ``"absolute"``
    (``spread`` in the key's unit, uniform), ``"normal"`` (``spread`` the standard
    deviation in the key's unit; ``relative`` True if given in % of the nominal),
    ``"uniform"`` (``low``, ``high`` absolute).
    """

    key: str
    kind: str
    spread: float = 0.0
    low: float = 0.0
    high: float = 0.0
    relative: bool = False
    text: str = ""
    #: where it was given (``--tolerance`` or ``[tolerances]``), for messages
    source: str = "--tolerance"

    @property
    def is_relative(self) -> bool:
        """Whether the spread is a fraction of the nominal value."""
        return self.kind == "relative" or (self.kind == "normal" and self.relative)

    def bounds(self, nominal: float) -> tuple[float, float]:
        """The range the value can take (normal: its truncation at +-3 sigma)."""
        if self.kind == "uniform":
            return self.low, self.high
        sigma = self.sigma(nominal)
        half = NORMAL_TRUNCATION * sigma if self.kind == "normal" else sigma
        return nominal - half, nominal + half

    def sigma(self, nominal: float) -> float:
        """Half-width (uniform kinds) or standard deviation (normal) in the key's unit."""
        if self.is_relative:
            return abs(nominal) * self.spread
        return self.spread

    def value(self, nominal: float, q: np.ndarray) -> np.ndarray:
        """Values at unit variables ``q`` in [0, 1] (inverse distribution function)."""
        q = np.asarray(q, float)
        if self.kind == "normal":
            lo = norm.cdf(-NORMAL_TRUNCATION)
            z = norm.ppf(lo + q * (1 - 2 * lo))
            return nominal + self.sigma(nominal) * z
        lo, hi = self.bounds(nominal)
        return lo + q * (hi - lo)


def parse_tolerance(text: str, option: str = "--tolerance") -> tuple[str, Tolerance]:
    """``KEY=SPEC`` -> (key pattern, tolerance); one-line errors for bad specs."""
    if "=" not in text:
        raise MountoptInputError(f"{option} {text}: must be KEY=SPEC, e.g. mounts.k=+-15%")
    key, spec = (s.strip() for s in text.split("=", 1))
    if not key:
        raise MountoptInputError(f"{option} {text}: the key is empty")
    return key, tolerance_from_spec(key, spec, option)


def tolerance_from_spec(key: str, spec: str, option: str = "--tolerance") -> Tolerance:
    s = spec.replace(" ", "")
    where = f"{option} {key}={spec}"
    m = re.fullmatch(rf"\+-({_NUMBER})(%?)", s) or re.fullmatch(rf"±({_NUMBER})(%?)", s)
    if m:
        v = float(m.group(1))
        _positive(v, where, "the spread")
        if m.group(2):
            return Tolerance(key, "relative", spread=v / 100, text=spec, source=option)
        return Tolerance(key, "absolute", spread=v, text=spec, source=option)
    m = re.fullmatch(rf"normal:({_NUMBER})(%?)", s)
    if m:
        v = float(m.group(1))
        _positive(v, where, "SIGMA")
        return Tolerance(key, "normal", spread=v / 100 if m.group(2) else v,
                         relative=bool(m.group(2)), text=spec, source=option)
    m = re.fullmatch(rf"uniform:({_NUMBER}):({_NUMBER})", s)
    if m:
        lo, hi = float(m.group(1)), float(m.group(2))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise MountoptInputError(f"{where}: LO must be less than HI (finite numbers)")
        return Tolerance(key, "uniform", low=lo, high=hi, text=spec, source=option)
    raise MountoptInputError(f"{where}: SPEC must be +-P% (relative), +-D (absolute), "
                             "normal:SIGMA[%] or uniform:LO:HI")


def _positive(v: float, where: str, what: str) -> None:
    if not (math.isfinite(v) and v > 0):
        raise MountoptInputError(f"{where}: {what} must be a finite number > 0")


@dataclass(frozen=True)
class Factor:
    """One random input of a tolerance study: a key, or a group of keys varying
    together. ``name`` is what Sobol indices and tables call it."""

    name: str
    keys: tuple[str, ...]


@dataclass
class ToleranceSet:
    """Resolved tolerances of an engine: concrete keys, nominal values, factors.

    ``engine`` is the nominal engine, with any derived value a tolerance needs made
    explicit (``mounts.k_b`` given a tolerance of its own is pinned at its nominal).
    """

    engine: Engine
    tolerances: dict[str, Tolerance]
    nominal: dict[str, float]
    factors: list[Factor] = field(default_factory=list)
    #: follower -> leader of the derived values made explicit for a tolerance of their
    #: own (``mounts.k_b`` following ``mounts.k``): a design change of the leader still
    #: moves the follower (:meth:`scenario`).
    ties: dict[str, str] = field(default_factory=dict)

    @property
    def keys(self) -> list[str]:
        return list(self.tolerances)

    @property
    def factor_names(self) -> list[str]:
        return [f.name for f in self.factors]

    def scenario(self, values: np.ndarray) -> dict[str, tuple[str, float]]:
        """Engine values of one sample as changes relative to the nominal:
        ``{key: ("scale", factor)}`` for relative tolerances (they follow a design
        change of the key), ``{key: ("shift", offset)}`` for absolute ones."""
        out = {}
        for key, v in zip(self.keys, np.asarray(values, float), strict=True):
            tol, nom = self.tolerances[key], self.nominal[key]
            if tol.kind == "relative" or (tol.kind == "normal" and tol.relative):
                out[key] = ("scale", float(v / nom) if nom else 1.0)
            else:
                out[key] = ("shift", float(v - nom))
        return out

    def values(self, q: np.ndarray) -> np.ndarray:
        """Engine values (n, len(keys)) at factor unit variables ``q`` (n, n_factors)."""
        q = np.atleast_2d(np.asarray(q, float))
        out = np.empty((q.shape[0], len(self.tolerances)))
        for j, f in enumerate(self.factors):
            for key in f.keys:
                i = self.keys.index(key)
                out[:, i] = self.tolerances[key].value(self.nominal[key], q[:, j])
        return out


#: keys that follow another unless set (engine key -> the key it follows)
FOLLOWERS = {"mounts.k_b": "mounts.k", "mounts.c_b": "mounts.c",
             "mounts.k_lateral_b": "mounts.k_lateral", "mounts.c_lateral_b": "mounts.c_lateral"}


def resolve_tolerances(engine: Engine, specs: dict[str, Tolerance] | list[tuple[str, Tolerance]],
                       groups: dict[str, str] | None = None,
                       option: str = "--tolerance") -> ToleranceSet:
    """Expand wildcards over the engine's numeric keys, check every range is
    physical, and form the factors (groups first, in the order given)."""
    items = list(specs.items()) if isinstance(specs, dict) else list(specs)
    if not items:
        raise MountoptInputError(f"{option}: give at least one tolerance, e.g. "
                                 "mounts.k=+-15%")
    numeric = list(engine.numeric_keys())
    pins = {}
    for pattern, _ in items:
        for follower, leader in FOLLOWERS.items():
            if pattern == follower and engine.get(follower) is None:
                pins[follower] = engine.get(leader)
    if pins:
        engine = engine.with_values(pins)
        numeric = list(engine.numeric_keys())
    tolerances: dict[str, Tolerance] = {}
    given_by: dict[str, str] = {}
    for pattern, tol in items:
        where = _source(tol, option)
        matched = [k for k in numeric if fnmatch.fnmatchcase(k, pattern)]
        if not matched:
            near = [k for k in numeric if k.split(".")[0] == pattern.split(".")[0]][:6]
            raise MountoptInputError(
                f"{where} {pattern}={tol.text}: matches no numeric engine key"
                + (f" (keys of [{pattern.split('.')[0]}]: {', '.join(near)})" if near else
                   "; see `mountopt engine keys`"))
        for key in matched:
            if key in tolerances:  # never the last one silently
                raise MountoptInputError(
                    f"{where} {pattern}={tol.text}: {key} has a tolerance already (from "
                    f"{given_by[key]}); give each key one tolerance")
            tolerances[key] = Tolerance(key, tol.kind, tol.spread, tol.low, tol.high,
                                        tol.relative, tol.text, tol.source)
            given_by[key] = f"{pattern}={tol.text}"
    nominal = {k: float(engine.get(k)) for k in tolerances}
    for key, tol in tolerances.items():
        where = _source(tol, option)
        if tol.is_relative and nominal[key] == 0:
            raise MountoptInputError(
                f"{where} {key}={tol.text}: the nominal {key} is 0, so a relative "
                f"tolerance has zero width; give an absolute one (e.g. {key}=+-0.01, in "
                "the key's unit)")
        lo, hi = tol.bounds(nominal[key])
        for v in (lo, hi):
            try:
                engine.with_values({key: float(v)})
            except EngineError as err:
                raise MountoptInputError(
                    f"{where} {key}={tol.text}: the range {lo:.6g} .. {hi:.6g} leaves the "
                    f"physical range of {key} ({err})") from None
        if tol.kind == "uniform" and not lo <= nominal[key] <= hi:
            raise MountoptInputError(
                f"{where} {key}={tol.text}: the nominal {key} = {nominal[key]:.6g} is "
                f"outside {lo:.6g} .. {hi:.6g}; a tolerance range holds the nominal value")
    factors, used = [], {}
    for name, pattern in (groups or {}).items():
        matching = [k for k in tolerances if fnmatch.fnmatchcase(k, pattern)]
        taken = [k for k in matching if k in used]
        if taken:
            raise MountoptInputError(
                f"--tolerance-group {name}={pattern}: {taken[0]} is in group "
                f"{used[taken[0]]} already; a key varies with one group")
        members = tuple(matching)
        if not members:
            raise MountoptInputError(
                f"--tolerance-group {name}={pattern}: matches no toleranced key "
                f"(toleranced: {', '.join(tolerances)})")
        used.update({k: name for k in members})
        factors.append(Factor(name, members))
    factors += [Factor(k, (k,)) for k in tolerances if k not in used]
    ties = {f: FOLLOWERS[f] for f in pins}
    return ToleranceSet(engine, tolerances, nominal, factors, ties)


def _source(tol: Tolerance, option: str) -> str:
    """Where a tolerance was given: its own ``source`` unless the caller names one."""
    return tol.source if option == "--tolerance" else option


def parse_groups(texts: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``NAME=PATTERN`` of ``--tolerance-group`` -> {name: pattern}."""
    out = {}
    for text in texts:
        if "=" not in text:
            raise MountoptInputError(f"--tolerance-group {text}: must be NAME=PATTERN, e.g. "
                                     "rubber=mounts.k*")
        name, pattern = (s.strip() for s in text.split("=", 1))
        if not name or not pattern:
            raise MountoptInputError(f"--tolerance-group {text}: NAME and PATTERN non-empty")
        if name in out:
            raise MountoptInputError(f"--tolerance-group {name}: given twice")
        out[name] = pattern
    return out
