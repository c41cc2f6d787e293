"""The metric registry: every metric declared once (docs/metrics.md).

A :class:`Metric` is a name, a unit, words for a plot axis and a
:class:`~mountopt.metrics.reductions.Reduction` of named signals. The numeric
evaluator (:func:`mountopt.metrics.compute_metrics`), the design NLP's symbolic one,
sweep columns, order maps, the optimiser's and Pareto's aliases and the CLI's choices
all read this one table. A metric refers to signals by table column, never by state
row, so a model with other states or outputs gets its metrics from its own signals
(``model.signals``) without edits here.

Two kinds of declaration:

* explicit metrics (:func:`register`), available for a model that has every signal
  they read;
* *families*: functions of a model's signals that declare the standard statistics of
  each signal of a kind (forces: mean, amplitude, peak-to-peak, RMS, peak; block
  coordinates: mean, amplitude, static value; ...), the engine-order spectra, vector
  metrics and the largest of a group.

``metrics_for(signals, vectors)`` gives the available metrics of a model, in a fixed
order; a name registered explicitly wins over a family's metric of the same name.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from mountopt.errors import MountoptInputError
from mountopt.metrics.reductions import (
    RMS,
    Amplitude,
    Hypot,
    Largest,
    Max,
    Mean,
    Min,
    Order,
    Peak,
    PeakToPeak,
    PerMeanSpeed,
    Reduction,
    Scalar,
    Scaled,
    StaticMagnitude,
    VectorAmplitude,
    VectorRMS,
)
from mountopt.model.signals import Signal, Vector

#: Engine orders of the spectra: 0.5, 1.0, ..., MAX_ORDER (order 1 = once per rev).
MAX_ORDER = 10.0
ORDERS = np.arange(1, int(2 * MAX_ORDER) + 1) / 2


@dataclass(frozen=True)
class Metric:
    """One scalar of a periodic steady state.

    Attributes
    ----------
    name
        Key in result dicts and table column (``transmitted_force_amplitude_N``).
    unit
        Unit as printed (``"N"``, ``"rad"``, ``"-"`` for a ratio).
    label
        Words for a plot axis (``"transmitted force amplitude"``).
    reduction
        How it is computed from signals (numeric and symbolic alike).
    spectrum
        Part of the engine-order spectra (left out of tables unless asked for).
    """

    name: str
    unit: str
    label: str
    reduction: Reduction
    spectrum: bool = False

    @property
    def signals(self) -> tuple[str, ...]:
        return self.reduction.signals

    @property
    def bound(self) -> str:
        """``"exact"``, ``"upper"`` (minimise / bound above only) or ``"lower"``."""
        return self.reduction.bound

    @property
    def upper_bound(self) -> bool:
        """Whether the NLP's expression is an epigraph upper bound (minimise only)."""
        return self.bound != "exact"

    @property
    def axis_label(self) -> str:
        return f"{self.label} ({self.unit})" if self.unit not in ("", "-") else self.label

    def value(self, c):
        return self.reduction.value(c)

    def square(self, c):
        return self.reduction.square(c)


Family = Callable[[list[Signal], list[Vector]], list[Metric]]

_EXPLICIT: dict[str, Metric] = {}
_FAMILIES: list[Family] = []
#: metrics_for results by (registry version, signals, vectors, flags): building the
#: table costs ~2 ms, and sweeps ask for it for every point and row.
_CACHE: dict[tuple, dict[str, Metric]] = {}
_VERSION = [0]  # bumped by every change of the registry (invalidates _CACHE)


def register(metric: Metric) -> Metric:
    """Declare a metric (available for every model with the signals it reads)."""
    _EXPLICIT[metric.name] = metric
    _VERSION[0] += 1
    return metric


def unregister(name: str) -> None:
    """Remove an explicitly registered metric (tests that register their own)."""
    _EXPLICIT.pop(name, None)
    _VERSION[0] += 1


def family(fn: Family) -> Family:
    """Declare a family of metrics derived from a model's signals."""
    _FAMILIES.append(fn)
    _VERSION[0] += 1
    return fn


def metrics_for(signals: Iterable[Signal], vectors: Iterable[Vector] = (),
                spectra: bool = True, statics: bool = True) -> dict[str, Metric]:
    """The metrics available for a model with these signals, in a fixed order.

    ``spectra`` False leaves out the engine-order spectra; ``statics`` False the static
    metrics (which need ``model.static_state``, e.g. not for a bare solution).
    """
    signals, vectors = list(signals), list(vectors)
    key = (_VERSION[0], tuple(signals), tuple(vectors), bool(spectra), bool(statics))
    hit = _CACHE.get(key)
    if hit is None:
        if len(_CACHE) > 64:
            _CACHE.clear()
        hit = _CACHE[key] = _metrics_for(signals, vectors, spectra, statics)
    return dict(hit)


def _metrics_for(signals: list[Signal], vectors: list[Vector], spectra: bool,
                 statics: bool) -> dict[str, Metric]:
    have = {s.column for s in signals}
    coords = {s.column for s in signals if s.kind == "block_motion"}
    out: dict[str, Metric] = {}
    for fn in _FAMILIES:
        for m in fn(signals, vectors):
            out[m.name] = m
    for m in _EXPLICIT.values():
        out[m.name] = m
    return {n: m for n, m in out.items()
            if set(m.signals) <= have and set(m.reduction.statics) <= coords
            and (spectra or not m.spectrum) and (statics or not m.reduction.statics)}


def model_metrics(model, spectra: bool = True) -> dict[str, Metric]:
    """The metrics of a built model (:func:`metrics_for` of its signals)."""
    return metrics_for(model.signals, model.vectors, spectra=spectra)


def lookup(name: str, available: dict[str, Metric], option: str = "metric") -> Metric:
    """The metric ``name`` among ``available``, or a one-line error naming the nearest
    names (:class:`~mountopt.errors.MountoptInputError`)."""
    if name in available:
        return available[name]
    near = difflib.get_close_matches(name, list(available), n=4, cutoff=0.5)
    hint = ("did you mean " + ", ".join(near)) if near else (
        "see docs/metrics.md or `mountopt periodic --json` for the names")
    raise MountoptInputError(f"{option} {name}: not a metric of this model; {hint}")


def _suffix(s: Signal) -> str:
    """The unit suffix of a signal's column after its stem (``N``, ``Nm``, ``rad``)."""
    if s.column.startswith(s.stem + "_"):
        return s.column[len(s.stem) + 1:]
    return s.column.rsplit("_", 1)[-1]


# -- the families ----------------------------------------------------------------------
@family
def _crank(signals: list[Signal], vectors: list[Vector]) -> list[Metric]:
    out = [
        Metric("load_torque_Nm", "N m", "load torque", Scalar("load_torque")),
        Metric("mean_speed_rad_s", "rad/s", "mean crank speed", Scalar("mean_speed")),
        Metric("mean_speed_rpm", "r/min", "mean crank speed",
               Scaled(Scalar("mean_speed"), 30 / np.pi)),
        Metric("mean_power_W", "W", "mean power", Scalar("mean_power")),
    ]
    for s in signals:
        if s.kind == "power":
            out.append(Metric(f"{s.stem}_loss_W", "W", f"mean {s.label}", Mean(s.column)))
    for s in signals:
        if s.kind == "crank_speed":
            out += [
                Metric("speed_fluctuation", "-", "speed fluctuation (max - min) / mean",
                       PerMeanSpeed(PeakToPeak(s.column))),
                Metric(f"{s.stem}_min_rad_s", "rad/s", f"minimum {s.label}", Min(s.column)),
                Metric(f"{s.stem}_max_rad_s", "rad/s", f"maximum {s.label}", Max(s.column)),
            ]
    return out


@family
def _motion(signals: list[Signal], vectors: list[Vector]) -> list[Metric]:
    out = []
    for s in signals:
        sfx = _suffix(s)
        if s.kind == "block_motion":
            out += [Metric(f"{s.stem}_mean_{sfx}", s.unit, f"mean {s.label}", Mean(s.column)),
                    Metric(f"{s.stem}_amplitude_{sfx}", s.unit, f"{s.label} amplitude",
                           Amplitude(s.column))]
    for s in signals:
        if s.kind == "point_motion":
            out.append(Metric(f"{s.stem}_amplitude_{_suffix(s)}", s.unit,
                              f"{s.label} amplitude", Amplitude(s.column)))
    groups: dict[str, list[Signal]] = {}
    for s in signals:
        if s.kind == "point_motion" and s.group:
            groups.setdefault(s.group, []).append(s)
    for g, members in groups.items():
        out.append(Metric(f"{g}_displacement_amplitude_{_suffix(members[0])}",
                          members[0].unit, f"{g} displacement amplitude (root-sum-square)",
                          Hypot(tuple(Amplitude(m.column) for m in members))))
    return out


@family
def _loads(signals: list[Signal], vectors: list[Vector]) -> list[Metric]:
    out = []
    for s in signals:
        if s.kind in ("force", "moment"):
            sfx, c = _suffix(s), s.column
            out += [Metric(f"{s.stem}_mean_{sfx}", s.unit, f"mean {s.label}", Mean(c)),
                    Metric(f"{s.stem}_amplitude_{sfx}", s.unit, f"{s.label} amplitude",
                           Amplitude(c)),
                    Metric(f"{s.stem}_peak_to_peak_{sfx}", s.unit,
                           f"{s.label} peak-to-peak", PeakToPeak(c)),
                    Metric(f"{s.stem}_rms_{sfx}", s.unit, f"{s.label} RMS", RMS(c)),
                    Metric(f"{s.stem}_peak_{sfx}", s.unit, f"{s.label} peak |F|", Peak(c))]
    groups: dict[str, list[Signal]] = {}
    for s in signals:
        if s.kind in ("force", "moment") and s.group:
            groups.setdefault(s.group, []).append(s)
    for g, members in groups.items():
        out.append(Metric(f"max_{g}_amplitude_{_suffix(members[0])}", members[0].unit,
                          f"largest {g.replace('_', ' ')} amplitude",
                          Largest(tuple(Amplitude(m.column) for m in members))))
    for v in vectors:
        sfx = v.unit.replace(" ", "")
        out += [Metric(f"{v.stem}_rms_{sfx}", v.unit, f"{v.label} RMS", VectorRMS(v.components)),
                Metric(f"{v.stem}_amplitude_{sfx}", v.unit, f"{v.label} amplitude",
                       VectorAmplitude(v.components))]
    for s in signals:
        if s.kind == "crank_torque":
            sfx = _suffix(s)
            out += [Metric(f"{s.stem}_min_{sfx}", s.unit, f"minimum {s.label}", Min(s.column)),
                    Metric(f"{s.stem}_max_{sfx}", s.unit, f"maximum {s.label}", Max(s.column)),
                    Metric(f"{s.stem}_range_{sfx}", s.unit, f"{s.label} range",
                           PeakToPeak(s.column))]
    return out


@family
def _statics(signals: list[Signal], vectors: list[Vector]) -> list[Metric]:
    return [Metric(f"static_{s.stem}_{_suffix(s)}", s.unit,
                   f"static {s.label} under load (magnitude)", StaticMagnitude(s.column))
            for s in signals if s.kind == "block_motion"]


@family
def _spectra(signals: list[Signal], vectors: list[Vector]) -> list[Metric]:
    return [Metric(f"{s.stem}_order_{o:g}", s.unit, f"{s.label}, order {o:g}",
                   Order(s.column, float(o)), spectrum=True)
            for s in signals if s.spectrum for o in ORDERS]


# -- aliases: the names the CLI offers for common metrics -------------------------------
#: ``--force-metric`` choices -> the transmitted-force metric: the first of the
#: candidates the model has (the planar model's vertical F_A + F_B; a spatial model's
#: transmitted force vector).
FORCE_METRICS = {
    "amplitude": ("transmitted_force_amplitude_N", "transmitted_force_vector_amplitude_N"),
    "rms": ("transmitted_force_rms_N", "transmitted_force_vector_rms_N"),
    "peak": ("transmitted_force_peak_N", "transmitted_force_z_peak_N"),
    "max-mount": ("max_mount_force_amplitude_N",),
}
#: Objective names of ``optimize --weights`` and ``pareto --objectives`` (``mount-force``
#: is the ``--force-metric`` choice); candidates as for :data:`FORCE_METRICS`.
OBJECTIVE_ALIASES = {
    "block-amplitude": ("top_displacement_amplitude_m",),
    "speed-fluctuation": ("speed_fluctuation",),
    "static-roll": ("static_roll_rad", "static_block_rx_rad"),
}


def _first(candidates: tuple[str, ...], available) -> str:
    if available is None:
        return candidates[0]
    return next((c for c in candidates if c in available), candidates[0])


def force_metric_name(force_metric: str = "amplitude", available=None) -> str:
    """The metric of ``--force-metric`` for a model with these metric names."""
    if force_metric not in FORCE_METRICS:
        raise MountoptInputError(f"--force-metric {force_metric}: must be one of "
                                 + ", ".join(FORCE_METRICS))
    return _first(FORCE_METRICS[force_metric], available)


def objective_metric(name: str, force_metric: str = "amplitude", available=None) -> str:
    """Metric name of an objective alias (``mount-force``, ``block-amplitude``, ...)
    or of a metric name itself; ``available`` (metric names of the model) picks among
    an alias's candidates."""
    if name == "mount-force":
        return force_metric_name(force_metric, available)
    if name in OBJECTIVE_ALIASES:
        return _first(OBJECTIVE_ALIASES[name], available)
    return name
