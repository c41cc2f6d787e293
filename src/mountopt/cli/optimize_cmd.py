"""``mountopt optimize``: choose mount, counterweight and flywheel values."""

from __future__ import annotations

import click

from ..engine import engine_to_toml
from ..errors import MountoptInputError
from ..optimize import OptimizationSpec, optimize
from ..optimize.problem import TARGETS
from ..pressure import warn_outside_traces
from ..progress import progress_bar
from . import NotConverged, main
from .common import (
    Integer,
    OutputFile,
    build_spec,
    echo_json,
    optimization_options,
    parse_weights,
    plot_path,
    resolve_engine,
)
from .engine_cmd import write_text
from .mount_design_cmd import mount_system_options
from .robust_cmd import tolerance_options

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


@main.command("optimize")
@click.option("--target", default=None,
              help="One of " + ", ".join(TARGETS) + ", decouple (spatial engines: the "
                   "smallest dominant kinetic-energy share, maximised), or min:METRIC "
                   f"[default: {OptimizationSpec.target}].")
@click.option("--weights", default=None, metavar="force=W,block=W,fluctuation=W",
              help="Weights (finite, >= 0) of the baseline-normalised terms of --target "
                   "weighted.")
@optimization_options
@click.option("--starts", type=Integer(1, 1000), default=None,
              help="Multi-start: number of starting designs (Latin hypercube), 1..1000 "
                   f"[default: {OptimizationSpec.starts}].")
@click.option("--seed", type=Integer(0), default=None,
              help=f"Random seed of the multi-start designs [default: {OptimizationSpec.seed}].")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--out", type=OutputFile(), default=None, metavar="FILE.toml",
              help="Write the optimised engine as a TOML engine file.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Figure: mount forces before/after and their order spectra.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar over the --starts on stderr.")
@tolerance_options
@click.option("--robust", default=None, metavar="corners|samples:N",
              help="Robust design over the --tolerance scenarios: every corner of the "
                   "tolerance box, or N Latin-hypercube samples; every constraint holds "
                   "in every scenario. The nominal optimum is reported beside it.")
@click.option("--robust-measure", default="worst", show_default=True,
              metavar="worst|mean+Kstd",
              help="Objective over the scenarios: the worst case, or the mean plus K "
                   "standard deviations (e.g. mean+2std).")
@mount_system_options
def optimize_cmd(target, weights, starts, seed, as_json, out, plot, progress, tolerances,
                 groups, robust, robust_measure, **shared):
    """Optimise the design for minimum transmitted force, block motion or fluctuation."""
    from . import mount_design_cmd as mdc

    ms = {k: shared.pop(k) for k in mdc.PARAMS}
    engine = resolve_engine(shared["engine_source"], shared["assignments"])
    modal, other = mdc.split_constraints(shared["constraints"])
    if mdc.wanted(target, ms, modal, shared.get("free")):
        shared["constraints"] = tuple(other)
        return mdc.run(engine, target, shared, ms, modal, as_json, out, plot)
    extra = {k: v for k, v in (("target", target), ("starts", starts), ("seed", seed))
             if v is not None}
    if weights is not None:
        if (target or OptimizationSpec.target) != "weighted":
            raise MountoptInputError("--weights: only with --target weighted")
        extra["weights"] = parse_weights(weights)
    if robust is not None:
        return _robust(engine, shared, extra, tolerances, groups, robust, robust_measure,
                       as_json, out, progress)
    if tolerances or groups:
        raise MountoptInputError("--tolerance: only with --robust corners|samples:N "
                                 "(a tolerance study of a design is `mountopt robust`)")
    spec = build_spec(engine, shared, **extra)
    warn_outside_traces(engine, spec.speeds_rpm)
    with progress_bar(spec.starts, "optimize", unit="start",
                      enabled=progress and spec.starts > 1) as bar:
        result = optimize(engine, spec, n_intervals=shared["intervals"], progress=bar)
    data = result.to_dict()
    if as_json:
        echo_json(data)
    else:
        click.echo(format_result(result))
    if not result.converged:
        raise NotConverged(f"no optimum: {result.message}. The request may be infeasible "
                           "(check the limits and bounds); no design is reported")
    if out:
        write_text(out, engine_to_toml(result.engine_optimum), "--out")
    if plot:
        from ..plotting.optimize import plot_optimization

        plot_optimization(result, plot)


def _robust(engine, shared, extra, tolerances, groups, robust, measure, as_json, out,
            progress) -> None:
    """``--robust``: nominal and robust optima side by side with their worst cases."""
    from ..robust.design import robust_design, scenarios
    from .robust_cmd import resolve_tolerance_options

    method, _, n_text = robust.partition(":")
    if method not in ("corners", "samples") or (method == "samples") != bool(n_text):
        raise MountoptInputError(f"--robust {robust}: corners or samples:N")
    n = None
    if method == "samples":
        if not n_text.isdigit() or int(n_text) < 2:
            raise MountoptInputError(f"--robust {robust}: N must be a whole number >= 2")
        n = int(n_text)
    ts = resolve_tolerance_options(engine, tolerances, groups)
    spec = build_spec(ts.engine, shared, **extra)
    spec.scenarios = scenarios(ts, method, n, spec.seed)
    spec.robust_measure = measure
    spec.follow = dict(ts.ties)
    from ..optimize.problem import check_spec

    check_spec(spec)
    warn_outside_traces(engine, spec.speeds_rpm)
    with progress_bar(spec.starts, "optimize", unit="start",
                      enabled=progress and spec.starts > 1) as bar:
        cmp = robust_design(ts.engine, spec, shared["intervals"], progress=bar)
    if as_json:
        echo_json(cmp.to_dict())
    else:
        click.echo(format_result(cmp.robust))
        click.echo("")
        click.echo(format_comparison(cmp, ts, method, measure))
    if not cmp.robust.converged:
        raise NotConverged(f"no robust optimum: {cmp.robust.message}; no design is reported")
    if out:
        write_text(out, engine_to_toml(cmp.robust.engine_optimum), "--out")


def format_comparison(cmp, ts, method: str, measure: str) -> str:
    """The nominal and the robust optimum side by side: design, nominal value and worst
    case of each objective metric, and what the nominal one breaks in a scenario."""
    nom, rob = cmp.nominal, cmp.robust
    n = len(rob.spec.scenarios or [])
    tols = ", ".join(f"{k} {t.text}" for k, t in ts.tolerances.items())
    rows = []
    for v in rob.variables:
        rows.append((v.key, nom.design.get(v.key) if nom.converged else None,
                     rob.design.get(v.key) if rob.converged else None))
    for m in rob.objective_metrics:
        rows.append((f"{m} (nominal)", nom.metrics_optimum[0][m] if nom.converged else None,
                     rob.metrics_optimum[0][m] if rob.converged else None))
        rows.append((f"{m} (worst case)", (cmp.worst_nominal or {}).get(m),
                     (cmp.worst_robust or {}).get(m)))
    width = max(len(r[0]) for r in rows) + 2
    lines = [f"robust design ({method}, {n} scenarios; {tols}; measure {measure})",
             f"{'':<{width}}{'nominal optimum':>18}{'robust optimum':>18}"]
    lines += [f"{label:<{width}}{_num(a):>18}{_num(b):>18}" for label, a, b in rows]
    if cmp.violated_nominal:
        lines.append("the nominal optimum breaks in a scenario: "
                     + "; ".join(cmp.violated_nominal[:4])
                     + (f" (and {len(cmp.violated_nominal) - 4} more)"
                        if len(cmp.violated_nominal) > 4 else ""))
    return "\n".join(lines)


def _num(v) -> str:
    return "-" if v is None else f"{v:.6g}"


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
        rows = [r for r in REPORT_METRICS if r[0] in mb]
        rows += [(k, k, 1, "") for k in result.objective_metrics
                 if k not in {r[0] for r in rows}]
        for key, label, scale, unit in rows:
            b, o = mb[key] * scale, mo[key] * scale
            change = f"{(o - b) / abs(b) * 100:+.1f}%" if b else ""
            name = f"{label} ({unit})" if unit else label
            lines.append(f"{name:<34}{b:>14.5g}{o:>14.5g}{change:>10}")
    active = [c["constraint"] for c in result.constraint_report if c["active"]]
    lines.append("")
    lines.append("active constraints: " + ("; ".join(active) if active else "none"))
    if len(result.starts) > 1:
        fs = [s["objective"] for s in result.starts if s["success"]]
        lines.append(f"multi-start: {len(fs)}/{len(result.starts)} converged, objective "
                     f"{min(fs):.6g} .. {max(fs):.6g}" if fs else "multi-start: none converged")
    return "\n".join(lines)
