"""``mountopt optimize``: choose mount, counterweight and flywheel values."""

from __future__ import annotations

import re

import click
import numpy as np

from ..engine import engine_to_toml
from ..grids import parse_values
from ..optimize import OptimizationSpec, optimize
from ..optimize.design import parse_bound
from ..optimize.problem import FORCE_METRICS, TARGETS
from ..pressure import warn_outside_traces
from ..progress import progress_bar
from ..sweep.runner import JIT_CHOICES
from . import NotConverged, main
from .common import echo_json, engine_options, resolve_engine

REPORT_METRICS = [
    ("transmitted_force_amplitude_N", "F_A + F_B amplitude", 1, "N"),
    ("transmitted_force_rms_N", "F_A + F_B RMS", 1, "N"),
    ("transmitted_force_peak_N", "F_A + F_B peak", 1, "N"),
    ("mount_a_force_amplitude_N", "mount A force amplitude", 1, "N"),
    ("mount_b_force_amplitude_N", "mount B force amplitude", 1, "N"),
    ("max_mount_force_amplitude_N", "max mount force amplitude", 1, "N"),
    ("top_displacement_amplitude_m", "cylinder-top amplitude", 1e3, "mm"),
    ("roll_amplitude_rad", "roll amplitude", 1e3, "mrad"),
    ("roll_mean_rad", "roll mean", 1e3, "mrad"),
    ("bounce_amplitude_m", "bounce amplitude", 1e3, "mm"),
    ("speed_fluctuation", "speed fluctuation", 100, "%"),
    ("load_torque_Nm", "load torque", 1, "N m"),
    ("friction_loss_W", "friction loss", 1e-3, "kW"),
]


def _limit(text: str | None, option: str, default):
    if text is None:
        return default
    if text.lower() == "none":
        return None
    if text.lower() == "baseline" and option == "--max-fluctuation":
        return "baseline"
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{option} = {text!r}: must be a number or 'none'") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{option} = {text!r}: must be a finite number > 0 (or 'none')")
    return value


def _parse_constraint(text: str) -> tuple[str, str, float]:
    m = re.fullmatch(r"\s*([\w.]+)\s*(<=|>=)\s*(\S+)\s*", text)
    if not m:
        raise ValueError(f"--constraint {text!r}: must be NAME<=VALUE or NAME>=VALUE, e.g. "
                         "speed_fluctuation<=0.05")
    try:
        value = float(m.group(3))
    except ValueError:
        raise ValueError(f"--constraint {text!r}: {m.group(3)!r} is not a number") from None
    return m.group(1), m.group(2), value


def _parse_weights(text: str | None) -> dict[str, float] | None:
    if text is None:
        return None
    out = {}
    for item in text.split(","):
        if "=" not in item:
            raise ValueError(f"--weights {text!r}: must be NAME=W,..., e.g. force=1,block=0.5")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise ValueError(f"--weights {text!r}: {v!r} is not a number") from None
    return out


@main.command("optimize")
@click.option("--target", default="min-mount-force", show_default=True,
              help="One of " + ", ".join(TARGETS) + ", or min:METRIC.")
@click.option("--force-metric", type=click.Choice(list(FORCE_METRICS)), default="amplitude",
              show_default=True, help="Measure of the transmitted force F_A + F_B.")
@click.option("--weights", default=None, metavar="force=W,block=W,fluctuation=W",
              help="Weights of the baseline-normalised terms (target weighted).")
@click.option("--free", default="k,c", show_default=True,
              help="Design variables: aliases k,c,k_a,c_a,k_b,c_b,cw_mass,cw_angle,flywheel,"
                   "spacing or engine keys.")
@click.option("--bound", "bounds", multiple=True, metavar="KEY=LO:HI",
              help="Bounds of a free variable (repeatable).")
@click.option("--speed-rpm", default=None, metavar="RPM[,RPM...]",
              help="Operating speed(s), r/min (default operation.speed_rpm).")
@click.option("--aggregate", type=click.Choice(["max", "sum"]), default="max",
              show_default=True, help="Combine several speeds: worst case or mean.")
@click.option("--max-fluctuation", default=None,
              help="Speed fluctuation limit (fraction), 'baseline' (default) or 'none'.")
@click.option("--max-static-roll", default=None, help="rad (default 0.01) or 'none'.")
@click.option("--max-static-bounce", default=None, help="m (default 0.001) or 'none'.")
@click.option("--isolation/--no-isolation", default=True, show_default=True,
              help="Block natural frequencies <= lowest excitation / sqrt(2).")
@click.option("--damping-ratio", default="0.05:0.5", show_default=True,
              help="Bounds LO:HI of the roll and bounce damping ratios, or 'none'.")
@click.option("--constraint", "constraints", multiple=True, metavar="NAME<=VALUE",
              help="Any metric bounded, per operating point (repeatable).")
@click.option("--starts", type=int, default=1, show_default=True,
              help="Multi-start: number of starting designs (Latin hypercube).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--intervals", type=int, default=None, help="Collocation mesh intervals.")
@click.option("--jit", type=click.Choice(JIT_CHOICES), default="off", show_default=True,
              is_flag=False, flag_value="on",
              help="Compile the per-point derivative code with the C compiler (cached on "
                   "disk: a few seconds once, then faster solves; auto: with several "
                   "starts or speeds; --jit alone: on).")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar over the --starts on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="Write the optimised engine as a TOML engine file.")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="PNG: mount forces before/after and their order spectra.")
@engine_options
def optimize_cmd(target, force_metric, weights, free, bounds, speed_rpm, aggregate,
                 max_fluctuation, max_static_roll, max_static_bounce, isolation,
                 damping_ratio, constraints, starts, seed, intervals, jit, progress,
                 as_json, out, plot, engine_source, assignments):
    """Optimise the design for minimum transmitted force, block motion or fluctuation."""
    engine = resolve_engine(engine_source, assignments)
    speeds = (parse_values(speed_rpm, "--speed-rpm", positive=True).tolist()
              if speed_rpm else [engine.operation.speed_rpm])
    warn_outside_traces(engine, speeds)
    if damping_ratio.lower() == "none":
        zeta = None
    else:
        lo, hi = parse_values(damping_ratio.replace(":", ","), "--damping-ratio")
        zeta = (float(lo), float(hi))
    spec = OptimizationSpec(
        target=target, force_metric=force_metric, weights=_parse_weights(weights),
        free=free.split(","), bounds=dict(parse_bound(b) for b in bounds),
        speeds_rpm=speeds, aggregate=aggregate,
        max_fluctuation=_limit(max_fluctuation, "--max-fluctuation", "baseline"),
        max_static_roll=_limit(max_static_roll, "--max-static-roll", 0.01),
        max_static_bounce=_limit(max_static_bounce, "--max-static-bounce", 1e-3),
        isolation=isolation, damping_ratio=zeta,
        constraints=[_parse_constraint(c) for c in constraints], starts=starts, seed=seed,
        jit=jit == "on" or (jit == "auto" and starts * len(speeds) > 1))
    # optimize() is to call bar.update() after each start (its progress argument).
    with progress_bar(starts, "optimize", unit="start",
                      enabled=progress and starts > 1) as bar:
        result = optimize(engine, spec, n_intervals=intervals, progress=bar)
    data = result_to_dict(result)
    if as_json:
        echo_json(data)
    else:
        click.echo(format_result(result))
    if not result.converged:
        raise NotConverged(f"no optimum: {result.message}. The request may be infeasible "
                           "(check the limits and bounds); no design is reported")
    if out:
        with open(out, "w") as fh:
            fh.write(engine_to_toml(result.engine_optimum))
    if plot:
        from ..plotting.optimize import plot_optimization

        plot_optimization(result, plot)


def result_to_dict(result) -> dict:
    """The JSON form of an optimisation result (SI units)."""
    ok = result.converged
    return {
        "converged": ok, "status": result.status, "message": result.message,
        "iterations": result.iterations, "target": result.target,
        "objective_metrics": result.objective_metrics,
        "speeds_rpm": result.speeds_rpm,
        "objective_baseline": result.objective_baseline,
        "objective_optimum": result.objective_optimum if ok else None,
        "objective_normalisation": "objective = target metric / its baseline value, "
                                   "squared for an order target and a lone RMS target "
                                   "(aggregated over speeds)",
        "design": result.design if ok else None,
        "design_baseline": {v.key: v.baseline for v in result.variables},
        "bounds": {v.key: [v.low, v.high] for v in result.variables},
        "metrics_baseline": [_clean(m, result.objective_metrics)
                             for m in result.metrics_baseline],
        "metrics_optimum": [_clean(m, result.objective_metrics)
                            for m in result.metrics_optimum] if ok else None,
        "constraints": result.constraint_report if ok else None,
        "starts": result.starts,
        "solve_time_s": result.solve_time,
    }


def _clean(m: dict, keep: list[str]) -> dict:
    """Metrics without the order spectra, except those that are the target."""
    return {k: v for k, v in m.items() if "_order_" not in k or k in keep}


def format_result(result) -> str:
    """Readable table: design and metrics, baseline against optimum, at every speed."""
    lines = [f"target {result.target} ({', '.join(result.objective_metrics)}); IPOPT "
             f"{result.status}, {result.iterations} iterations, {result.solve_time:.1f} s"]
    if not result.converged:
        lines.append("NOT CONVERGED: no optimum is reported.")
        return "\n".join(lines)
    lines.append("")
    lines.append(f"{'design variable':<34}{'baseline':>14}{'optimum':>14}{'bounds':>26}")
    for v in result.variables:
        lines.append(f"{v.key:<34}{v.baseline:>14.6g}{result.design[v.key]:>14.6g}"
                     f"{f'[{v.low:.4g}, {v.high:.4g}]':>26}")
    for j, rpm in enumerate(result.speeds_rpm):
        mb, mo = result.metrics_baseline[j], result.metrics_optimum[j]
        lines.append("")
        lines.append(f"{f'at {rpm:g} r/min':<34}{'baseline':>14}{'optimum':>14}{'change':>10}")
        for key, label, scale, unit in REPORT_METRICS:
            b, o = mb[key] * scale, mo[key] * scale
            change = f"{(o - b) / abs(b) * 100:+.1f}%" if b else ""
            lines.append(f"{label + ' (' + unit + ')':<34}{b:>14.5g}{o:>14.5g}{change:>10}")
    active = [c["constraint"] for c in result.constraint_report if c["active"]]
    lines.append("")
    lines.append("active constraints: " + ("; ".join(active) if active else "none"))
    if len(result.starts) > 1:
        fs = [s["objective"] for s in result.starts if s["success"]]
        lines.append(f"multi-start: {len(fs)}/{len(result.starts)} converged, objective "
                     f"{min(fs):.6g} .. {max(fs):.6g}" if fs else "multi-start: none converged")
    return "\n".join(lines)
