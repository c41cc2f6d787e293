"""``mountopt periodic``: the periodic steady state at one or several operating points."""

from __future__ import annotations

import math

import click
import numpy as np
import pandas as pd

from mountopt.api import make_solver
from mountopt.cli import NotConverged, main
from mountopt.cli.common import (
    Choice,
    Integer,
    Number,
    OutputFile,
    echo_json,
    engine_options,
    plot_path,
    resolve_engine,
    speeds_option,
    warn_at_speeds,
)
from mountopt.errors import MountoptInputError
from mountopt.metrics import compute_metrics, model_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import METHODS, OperatingPoint
from mountopt.solvers.periodic.continuation import continuation

SUMMARY = [  # (metric key, label, scale, unit) of the readable table
    ("mean_speed_rpm", "mean speed", 1, "r/min"),
    ("load_torque_Nm", "load torque", 1, "N m"),
    ("mean_power_W", "mean power", 1e-3, "kW"),
    ("friction_loss_W", "friction loss", 1e-3, "kW"),
    ("speed_fluctuation", "speed fluctuation", 100, "%"),
    ("roll_mean_rad", "roll mean", 1e3, "mrad"),
    ("roll_amplitude_rad", "roll amplitude", 1e3, "mrad"),
    ("bounce_mean_m", "bounce mean", 1e3, "mm"),
    ("bounce_amplitude_m", "bounce amplitude", 1e3, "mm"),
    ("top_displacement_amplitude_m", "cylinder-top amplitude", 1e3, "mm"),
    ("mount_a_force_mean_N", "mount A force mean", 1, "N"),
    ("mount_a_force_amplitude_N", "mount A force amplitude", 1, "N"),
    ("mount_b_force_mean_N", "mount B force mean", 1, "N"),
    ("mount_b_force_amplitude_N", "mount B force amplitude", 1, "N"),
    ("transmitted_force_mean_N", "F_A + F_B mean", 1, "N"),
    ("transmitted_force_amplitude_N", "F_A + F_B amplitude", 1, "N"),
    ("transmitted_force_rms_N", "F_A + F_B RMS", 1, "N"),
    ("crank_torque_range_Nm", "crank inertia torque range", 1, "N m"),
    # with model.lateral only (rows whose key is absent are left out):
    ("lateral_amplitude_m", "lateral amplitude", 1e3, "mm"),
    ("transmitted_lateral_force_amplitude_N", "F_Ax + F_Bx amplitude", 1, "N"),
    ("lateral_free_force_order_1", "lateral free force, order 1", 1, "N"),
    ("transmitted_force_vector_rms_N", "force vector RMS", 1, "N"),
    ("transmitted_force_vector_amplitude_N", "force vector amplitude", 1, "N"),
]


#: The columns of the several-speeds table, those the model has (the planar model's
#: roll, bounce and mount forces; a spatial model's force vector).
COMPACT = {"load_torque_Nm", "speed_fluctuation", "roll_mean_rad", "roll_amplitude_rad",
           "bounce_amplitude_m", "mount_a_force_amplitude_N",
           "transmitted_force_amplitude_N", "transmitted_force_rms_N",
           "transmitted_force_vector_amplitude_N"}


def summary_rows(metrics: dict, available: dict | None = None
                 ) -> list[tuple[str, str, float, str]]:
    """The readable table's rows for these metrics: :data:`SUMMARY`'s that exist, then
    a spatial model's vector amplitudes (each mount's force, the transmitted force and
    moment) and block-motion amplitudes, labelled from the metric registry
    (``available``: the model's metrics)."""
    rows = [r for r in SUMMARY if r[0] in metrics]
    have = {r[0] for r in rows}
    for k, metric in (available or {}).items():
        if k in have or k not in metrics:
            continue
        vector = type(metric.reduction).__name__ == "VectorAmplitude"
        motion = k.startswith("block_") and type(metric.reduction).__name__ == "Amplitude"
        if vector or motion:
            unit = {"m": "mm", "rad": "mrad"}.get(metric.unit, metric.unit)
            scale = 1e3 if unit in ("mm", "mrad") else 1
            rows.append((k, metric.label, scale, unit))
    return rows


def format_metrics(metrics: dict, available: dict | None = None) -> str:
    """A readable two-column table of the main metrics."""
    rows = summary_rows(metrics, available)
    width = max(len(label) for _, label, _, _ in rows)
    lines = []
    for key, label, scale, unit in rows:
        lines.append(f"{label:<{width}}  {metrics[key] * scale:12.5g} {unit}")
    return "\n".join(lines)


@main.command()
@click.option("--speed-rpm", default=None, metavar="RPM|A:B:N|A,B",
              help="Mean crank speed(s), r/min (default operation.speed_rpm).")
@click.option("--load-torque", type=Number("N m", ge=-1e5, le=1e5), default=None,
              metavar="NM",
              help="Give the load torque (N m) instead; the mean speed is then the unknown.")
@click.option("--method", type=Choice(list(METHODS)), default="collocation",
              show_default=True, help="Periodic solver (docs/periodic.md).")
@click.option("--intervals", type=Integer(4, 2000), default=None,
              help="Collocation mesh intervals, 4..2000 (default from docs/periodic.md).")
@click.option("--degree", type=Integer(1, 9), default=None,
              help="Collocation polynomial degree, 1..9.")
@click.option("--out", type=OutputFile(), default=None, metavar="FILE.csv",
              help="CSV with one row per sample of the cycle (single operating point).")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Figure of the cycle and the order spectra (single operating point).")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
@engine_options
def periodic(speed_rpm, load_torque, method, intervals, degree, out, plot, as_json,
             engine_source, assignments):
    """Periodic steady state (one 4-stroke cycle) by collocation or shooting."""
    if speed_rpm is not None and load_torque is not None:
        raise MountoptInputError("--speed-rpm and --load-torque: give one, not both")
    if method != "collocation" and (intervals is not None or degree is not None):
        raise MountoptInputError("--intervals/--degree: only for --method collocation")
    engine = resolve_engine(engine_source, assignments)
    if load_torque is not None:
        ops = [OperatingPoint(load_torque_Nm=load_torque)]
    else:
        speeds = speeds_option(speed_rpm, engine)
        ops = [OperatingPoint.from_rpm(v) for v in speeds]
        warn_at_speeds(engine, speeds)
    if len(ops) > 1 and (out or plot):
        raise MountoptInputError("--out and --plot: only with a single operating point")
    options = {}
    if intervals is not None:
        options["n_intervals"] = intervals
    if degree is not None:
        options["degree"] = degree
    solver = make_solver(build_model(engine), method, **options)
    sols = list(continuation(solver, ops))
    metrics = [compute_metrics(s) for s in sols]
    for s, m in zip(sols, metrics, strict=True):
        if s.converged:
            check_finite(m, s.operating_point.label())
    failed = [s for s in sols if not s.converged]
    if len(ops) == 1:
        sol, m = sols[0], metrics[0]
        if not sol.converged:
            if as_json:
                echo_json(m)
            raise NotConverged(f"periodic solve at {sol.operating_point.label()} did not "
                               f"converge: {sol.message}")
        if out:
            sol.samples().to_csv(out, index=False)
        if plot:
            from mountopt.plotting.periodic import plot_periodic

            plot_periodic(sol, plot)
        if as_json:
            echo_json(_jsonable(m))
        else:
            click.echo(f"periodic steady state ({method}, {sol.iterations} Newton "
                       f"iterations, {sol.solve_time * 1e3:.0f} ms)")
            click.echo(format_metrics(m, model_metrics(solver.model, spectra=False)))
    else:
        if as_json:
            echo_json({"points": [_jsonable(m) for m in metrics]})
        else:
            rows = []
            for m, op in zip(metrics, ops, strict=True):
                row = {"speed_rpm": op.speed_rad_s * 30 / np.pi, "converged": m["converged"]}
                for key, label, scale, unit in SUMMARY[1:]:
                    if key not in COMPACT or key not in m:
                        continue
                    row[f"{label} [{unit}]"] = m[key] * scale if m["converged"] else None
                rows.append(row)
            click.echo(pd.DataFrame(rows).to_string(index=False, float_format="%.5g",
                                                    na_rep="-"))
        if failed:
            raise NotConverged(f"{len(failed)} of {len(ops)} operating points did not "
                               "converge: " + "; ".join(
                                   f"{s.operating_point.label()}: {s.message}"
                                   for s in failed))


def check_finite(metrics: dict, where: str) -> None:
    """A converged solve whose metrics are not all finite is no answer (exit 1)."""
    bad = [k for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v)]
    if bad:
        raise NotConverged(f"periodic solve at {where}: non-finite results ({', '.join(bad[:3])}"
                           f"{', ...' if len(bad) > 3 else ''}); no result is reported")


def _jsonable(m: dict) -> dict:
    return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in m.items()}
