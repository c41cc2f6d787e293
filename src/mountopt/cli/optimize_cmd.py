"""``mountopt optimize``: choose mount, counterweight and flywheel values."""

from __future__ import annotations

from collections.abc import Iterable

import click

from mountopt.cli import NotConverged, main
from mountopt.cli.common import (
    Integer,
    OutputFile,
    build_spec,
    echo_json,
    optimization_options,
    parse_weights,
    plot_path,
    resolve_engine,
    warn_at_speeds,
)
from mountopt.cli.engine_cmd import write_text
from mountopt.cli.mount_design_cmd import PARAMS as MOUNT_PARAMS
from mountopt.cli.mount_design_cmd import mount_system_options, no_optimum
from mountopt.cli.optimize_table import format_result, number_cell
from mountopt.cli.requests import (
    check_bound_keys,
    option_text,
    refuse_unread,
    speed_count,
)
from mountopt.cli.robust_cmd import tolerance_options
from mountopt.description.engine import engine_to_toml
from mountopt.design import OptimizationSpec, optimize
from mountopt.design.problem import TARGETS
from mountopt.errors import MountoptInputError
from mountopt.infra.progress import progress_bar

ALWAYS = frozenset({"target", "engine_source", "assignments", "free", "bounds", "as_json",
                    "out", "plot", "progress"})
#: The periodic design NLP (docs/optimize.md sections 1-4).
PERIODIC = frozenset({"speed_rpm", "aggregate", "max_fluctuation", "max_static_roll",
                      "max_static_bounce", "isolation", "damping_ratio", "constraints",
                      "intervals", "jit"})
#: Multi-start and robust design of the periodic NLP (sections 4, 9).
STARTS = frozenset({"starts", "seed"})
ROBUST = frozenset({"robust", "robust_measure", "tolerances", "groups"})
#: The modal and static rows of a mount-system design (section 8.3).
MOUNT_ROWS = frozenset(MOUNT_PARAMS) - {"decouple_modes"}
#: Every target's options besides :data:`ALWAYS`. ``min:METRIC`` stands for every
#: metric target. A force target given with mount-system rows (a combined design,
#: section 8.3) reads its target's options without :data:`STARTS` and :data:`ROBUST`
#: (it starts from the modal/static optimum, section 8.7), plus :data:`MOUNT_ROWS`.
TARGET_OPTIONS = {
    "min-mount-force": PERIODIC | STARTS | ROBUST | {"force_metric"},
    "min-block-amplitude": PERIODIC | STARTS | ROBUST,
    "min-speed-fluctuation": PERIODIC | STARTS | ROBUST,
    "weighted": PERIODIC | STARTS | ROBUST | {"weights", "force_metric"},
    "min:METRIC": PERIODIC | STARTS | ROBUST,
    "decouple": MOUNT_ROWS | {"decouple_modes", "constraints", "speed_rpm"},
}
#: Options of a request's set that it reads only in some cases: name -> (the test on
#: :func:`request_facts`, what it needs).
CONDITIONAL = {
    "seed": (lambda r: r["starts"] > 1 or r["robust_samples"],
             "only with --starts N > 1 or --robust samples:N (it seeds their random "
             "designs)"),
    "aggregate": (lambda r: r["n_speeds"] > 1,
                  "only with several --speed-rpm (it combines their objectives)"),
    "robust_measure": (lambda r: r["robust"], "only with --robust corners|samples:N"),
    "tolerances": (lambda r: r["robust"],
                   "only with --robust corners|samples:N (a tolerance study of a design "
                   "is `mountopt robust`)"),
    "groups": (lambda r: r["robust"], "only with --robust corners|samples:N"),
    "force_metric": (lambda r: r["target"] != "weighted" or r["force_weight"],
                     "--target weighted reads it only for its force term (--weights "
                     "force=W with W > 0, or no --weights)"),
    "speed_rpm": (lambda r: r["target"] != "decouple" or r["window_default_hi"],
                  "--target decouple reads it only for the default HI of "
                  "--frequency-window LO (the lowest excitation order at the lowest speed "
                  "/ sqrt 2)"),
    "as_json": (lambda r: not r["show_bounds"],
                "--show-bounds prints the bounds only (no solve, nothing written)"),
    "out": (lambda r: not r["show_bounds"],
            "--show-bounds prints the bounds only (no solve, nothing written)"),
    "plot": (lambda r: not r["show_bounds"],
             "--show-bounds prints the bounds only (no solve, nothing written)"),
}


def target_kind(target: str | None) -> str | None:
    """The :data:`TARGET_OPTIONS` key of a ``--target`` (None: not a known target; the
    spec check names it)."""
    t = target or OptimizationSpec.target
    if t.startswith("min:"):
        return "min:METRIC"
    return t if t in TARGET_OPTIONS else None


def options_read(target: str | None, mount_system: bool) -> frozenset[str] | None:
    """The options a request reads (before :data:`CONDITIONAL`), None for an unknown
    target."""
    kind = target_kind(target)
    if kind is None:
        return None
    read = ALWAYS | TARGET_OPTIONS[kind]
    if mount_system and kind != "decouple":
        read = (read - STARTS - ROBUST) | MOUNT_ROWS
    return read


def request_name(target: str | None, mount_system: bool) -> str:
    t = target or OptimizationSpec.target
    if mount_system and t != "decouple":
        return f"--target {t} with mount-system limits (a combined design)"
    return f"--target {t}"


def unread_reasons(params: Iterable[click.Parameter], read: frozenset[str], name: str,
                   facts: dict) -> dict[str, str]:
    """Option name -> why the request does not read it, for every option of
    ``params`` outside ``read`` or failing its :data:`CONDITIONAL` test."""
    params = list(params)
    own = [option_text(p) for p in params if p.name in read and p.name not in ALWAYS]
    reasons = {}
    for p in params:
        if p.name not in read:
            users = [t for t, opts in TARGET_OPTIONS.items() if p.name in opts]
            if 0 < len(users) <= 2:  # an option of one or two targets: name them
                reasons[p.name] = ("only with " + " or ".join(f"--target {t}" for t in users)
                                   + f" (not used by {name})")
            else:
                reasons[p.name] = (f"not used by {name} (its options: " + ", ".join(own)
                                   + "; docs/optimize.md)")
        elif p.name in CONDITIONAL and not CONDITIONAL[p.name][0](facts):
            reasons[p.name] = CONDITIONAL[p.name][1]
    return reasons


def request_facts(target: str | None, starts: int | None, robust: str | None,
                  weights: dict | None, n_speeds: int, ms: dict) -> dict:
    """What :data:`CONDITIONAL` tests: the request's target and relevant values."""
    window = ms.get("frequency_window")
    return {"target": target or OptimizationSpec.target, "starts": starts or 1,
            "robust": robust is not None,
            "robust_samples": robust is not None and robust.startswith("samples"),
            "force_weight": weights is None or weights.get("force", 0.0) > 0,
            "n_speeds": n_speeds, "show_bounds": bool(ms.get("show_bounds")),
            "window_default_hi": window is not None and window[1] is None}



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
    from mountopt.cli import mount_design_cmd as mdc

    ctx = click.get_current_context()
    # Every option checked before the engine is loaded and anything is built: the
    # mount-system values, the constraints, the weights, the speeds, and no option
    # given that the request does not read (TARGET_OPTIONS, CONDITIONAL).
    ms = mdc.parse_mount_options({k: shared.pop(k) for k in mdc.PARAMS})
    modal, other = mdc.split_constraints(shared["constraints"])
    parsed_weights = parse_weights(weights)
    mount_system = mdc.wanted(target, ms, modal, shared.get("free"))
    n_speeds = speed_count(shared["speed_rpm"])
    check_bound_keys(shared["bounds"])
    read = options_read(target, mount_system)
    if read is not None:
        facts = request_facts(target, starts, robust, parsed_weights, n_speeds, ms)
        refuse_unread(ctx, unread_reasons(ctx.command.params, read,
                                          request_name(target, mount_system), facts))
    engine = resolve_engine(shared["engine_source"], shared["assignments"])
    if mount_system:
        shared["constraints"] = tuple(other)
        return mdc.run(engine, target, shared, ms, modal, as_json, out, plot,
                       weights=parsed_weights)
    extra = {k: v for k, v in (("target", target), ("starts", starts), ("seed", seed))
             if v is not None}
    if parsed_weights is not None:
        extra["weights"] = parsed_weights
    if robust is not None:
        return _robust(engine, shared, extra, tolerances, groups, robust, robust_measure,
                       as_json, out, progress)
    spec = build_spec(engine, shared, **extra)
    warn_at_speeds(engine, spec.speeds_rpm)
    with progress_bar(spec.starts, "optimize", unit="start",
                      enabled=progress and spec.starts > 1) as bar:
        result = optimize(engine, spec, n_intervals=shared["intervals"], progress=bar)
    if not result.converged:  # one line on stderr, nothing on stdout (README, exit 1)
        raise NotConverged(no_optimum(result.target, result.status, result.iterations,
                                      result.message, "the request may be infeasible "
                                      "(check the limits and bounds)"))
    if as_json:
        echo_json(result.to_dict())
    else:
        click.echo(format_result(result))
    if out:
        write_text(out, engine_to_toml(result.engine_optimum), "--out")
    if plot:
        from mountopt.plotting.optimize import plot_optimization

        plot_optimization(result, plot)


def _robust(engine, shared, extra, tolerances, groups, robust, measure, as_json, out,
            progress) -> None:
    """``--robust``: nominal and robust optima side by side with their worst cases."""
    from mountopt.cli.robust_cmd import resolve_tolerance_options
    from mountopt.runs.robust.design import robust_design, scenarios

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
    from mountopt.design.problem import check_spec

    check_spec(spec)
    warn_at_speeds(engine, spec.speeds_rpm)
    with progress_bar(spec.starts, "optimize", unit="start",
                      enabled=progress and spec.starts > 1) as bar:
        cmp = robust_design(ts.engine, spec, shared["intervals"], progress=bar)
    if not cmp.robust.converged:  # one line on stderr, nothing on stdout (exit 1)
        rob = cmp.robust
        raise NotConverged(no_optimum(f"{rob.target} (robust, {measure})", rob.status,
                                      rob.iterations, rob.message))
    if as_json:
        echo_json(cmp.to_dict())
    else:
        click.echo(format_result(cmp.robust))
        click.echo("")
        click.echo(format_comparison(cmp, ts, method, measure))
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
    lines += [f"{label:<{width}}{number_cell(a):>18}{number_cell(b):>18}" for label, a, b in rows]
    if cmp.violated_nominal:
        lines.append("the nominal optimum breaks in a scenario: "
                     + "; ".join(cmp.violated_nominal[:4])
                     + (f" (and {len(cmp.violated_nominal) - 4} more)"
                        if len(cmp.violated_nominal) > 4 else ""))
    return "\n".join(lines)


