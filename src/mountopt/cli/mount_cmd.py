"""``mountopt mount fit`` and ``mountopt mount show``: mount models from datasheets, and
an engine's mounts as dynamic stiffness and loss angle (docs/model.md section 14).

``fit`` reads a datasheet (``frequency_hz``, ``stiffness_N_per_m``, ``loss_angle_deg``
or ``loss_factor``), fits the model (:func:`mountopt.design.mount_fit.fit_mount`) and writes
the base engine (``--engine``, every ``--set`` applied) with the mount's model keys
replaced; the written file is loaded back and checked to reproduce the fit. ``show``
evaluates every mount direction's closed-form K(i omega) over 1..500 Hz and marks the
engine's excitation orders at idle and at the top speed.
"""

from __future__ import annotations

import click
import numpy as np

from mountopt.cli import main
from mountopt.cli.common import (
    InputFile,
    Number,
    OutputFile,
    check_in_range,
    echo_json,
    engine_options,
    plot_path,
    resolve_engine,
)
from mountopt.cli.engine_cmd import write_text
from mountopt.description.engine import engine_to_toml, load_engine
from mountopt.design.mount_fit import (
    DEFAULT_COMPLIANCE_LOWER,
    DEFAULT_PISTON_AREA,
    MAX_LOSS_ANGLE_RMS_ERROR_DEG,
    MAX_RMS_ERROR_PERCENT,
    check_datasheet_range,
    check_fit,
    check_fit_target,
    engine_mount_directions,
    fit_mount,
    fitted_engine_values,
    rate_key,
    read_datasheet,
)
from mountopt.errors import MountoptInputError
from mountopt.model.mount_models import parse_model

#: The reloaded engine's K must equal the fit to this (decimal text of the values).
ROUND_TRIP_RTOL = 1e-12
#: ``mount show``: frequencies (Hz) and the speeds whose orders are marked (r/min).
SHOW_FREQUENCIES_HZ = (1.0, 500.0, 300)
IDLE_RPM, TOP_RPM = 800.0, 6000.0
#: Excitation orders marked: those the model's own spectrum excites, up to this order.
MAX_MARKED_ORDER = 4.0


@main.group()
def mount() -> None:
    """Mount models: fit a datasheet, show the engine's mounts."""


@mount.command()
@click.argument("datasheet", type=InputFile(), metavar="DATASHEET.csv")
@click.option("--model", "model_name", default="maxwell:3", show_default=True,
              metavar="maxwell:N|hydraulic",
              help="Model to fit: maxwell:N (N = 1..5 Prony branches, c = 0) or hydraulic.")
@click.option("--name", default=None, metavar="NAME",
              help="Mount to set: planar A (the default: A and B share the vertical "
                   "model); spatial the [[mount]] name (required).")
@click.option("--direction", default="w", show_default=True, metavar="u|v|w",
              help="Spatial mounts: the local direction the datasheet describes.")
@click.option("--piston-area", type=Number("m^2", gt=0, le=1.0),
              default=DEFAULT_PISTON_AREA, show_default=True,
              help="Hydraulic: effective piston area A_p, fixed (K cannot determine it).")
@click.option("--compliance-lower", type=Number("m^5/N", gt=0, le=1e-3),
              default=DEFAULT_COMPLIANCE_LOWER, show_default=True,
              help="Hydraulic: lower chamber compliance C_2, fixed (K cannot determine it).")
@click.option("--out", required=True, type=OutputFile((".toml",)), metavar="FILE.toml",
              help="Engine TOML to write: the base engine with the fitted mount.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Bode-style figure: |K| and loss angle against frequency, data and fit.")
@click.option("--json", "as_json", is_flag=True,
              help="Print model, parameters, errors and the per-point fit as JSON.")
@engine_options
def fit(datasheet, model_name, name, direction, piston_area, compliance_lower, out, plot,
        as_json, engine_source, assignments):
    """Fit a mount model to DATASHEET (CSV: frequency_hz, stiffness_N_per_m,
    loss_angle_deg or loss_factor[, amplitude_mm]).

    A fit beyond its error bound (RMS stiffness error > {rms:g} % or RMS loss-angle
    error > {loss:g} deg) is no answer: exit status 1, one line, nothing written.
    """
    ctx = click.get_current_context()

    def given(param: str) -> bool:
        return ctx.get_parameter_source(param) == click.core.ParameterSource.COMMANDLINE

    if not model_name.strip().startswith("hydraulic"):
        for param, opt in (("piston_area", "--piston-area"),
                           ("compliance_lower", "--compliance-lower")):
            if given(param):
                raise MountoptInputError(f"{opt} = {ctx.params[param]:g}: only with --model "
                                         f"hydraulic (not used by --model {model_name})")
    base = resolve_engine(engine_source, assignments)
    if not base.parts.body.mount_tables and given("direction"):
        raise MountoptInputError(f"--direction = {direction}: only for a spatial engine's "
                                 "[[mount]]; the planar mounts A and B share one vertical "
                                 "model")
    if base.parts.body.mount_tables and name is None:
        raise MountoptInputError("--name: missing; give the [[mount]] to set (mounts: "
                                 + ", ".join(m.name for m in base.mount) + ")")
    name = "A" if name is None else name
    check_fit_target(base, name, direction)
    try:
        chosen = parse_model(model_name)
    except ValueError:
        chosen = None
    if chosen is None or chosen.kind == "kelvin-voigt" or chosen.decoupler:
        raise MountoptInputError(f"--model {model_name}: maxwell:N (N = 1..5) or hydraulic")
    sheet = read_datasheet(datasheet)
    check_datasheet_range(sheet, rate_key(base, name, direction))
    result = fit_mount(sheet, model_name, piston_area, compliance_lower)
    check_fit(result)  # outside its error bound: exit 1, one line, nothing written
    values = fitted_engine_values(base, result, name, direction)
    for key, v in values.items():
        if v is not None and not isinstance(v, str):
            check_in_range(key, v, f"the fitted {key}")
    engine = base.with_values(values)
    write_text(out, engine_to_toml(engine), "--out")
    _check_written(out, result, name, direction)
    if plot:
        from mountopt.plotting.mounts import plot_mount_fit

        plot_mount_fit(result, plot)
    if as_json:
        echo_json({**result.to_dict(), "out": out, "mount": name,
                   "direction": direction if base.parts.body.mount_tables else "vertical",
                   **({"plot": plot} if plot else {})})
        return
    click.echo(f"fitted {result.model.label} to {sheet.frequency_hz.size} points of "
               f"{datasheet} ({sheet.frequency_hz[0]:g} .. {sheet.frequency_hz[-1]:g} Hz)")
    click.echo(f"{'f (Hz)':>9} {'|K| data':>12} {'|K| fit':>12} {'error %':>8} "
               f"{'loss data':>9} {'loss fit':>9} {'err deg':>8}")
    for p in result.points():
        click.echo(f"{p['frequency_hz']:9.4g} {p['stiffness_N_per_m']:12.5g} "
                   f"{p['fit_stiffness_N_per_m']:12.5g} {p['stiffness_error_percent']:8.3f} "
                   f"{p['loss_angle_deg']:9.3f} {p['fit_loss_angle_deg']:9.3f} "
                   f"{p['loss_angle_error_deg']:8.3f}")
    click.echo("parameters: " + ", ".join(
        f"{n} = {v:.6g}" + (" (fixed)" if n in result.fixed else "")
        for n, v in result.parameters.items()))
    click.echo(f"rms error {result.rms_error_percent:.3g} % (stiffness), "
               f"{result.loss_angle_rms_error_deg:.3g} deg (loss angle)")
    click.echo(f"wrote {out} (engine {base.engine.name!r} with mount {name} "
               f"{result.model.label})")
    if plot:
        click.echo(f"wrote {plot}")


fit.help = fit.help.format(rms=MAX_RMS_ERROR_PERCENT, loss=MAX_LOSS_ANGLE_RMS_ERROR_DEG)


def _check_written(out: str, result, name: str, direction: str) -> None:
    """The written engine loads and its mount's K equals the fit (else: a bug)."""
    written = load_engine(out)
    f = result.sheet.frequency_hz
    want = result.model.stiffness(2 * np.pi * f, result.parameters)
    for d in engine_mount_directions(written):
        if d.mount == name and d.direction in (direction, "vertical"):
            got = d.stiffness(f)
            if not np.max(np.abs(got / want - 1)) <= ROUND_TRIP_RTOL:
                raise RuntimeError(f"--out {out}: the written mount's stiffness differs "
                                   "from the fit (internal error)")
            return
    raise RuntimeError(f"--out {out}: mount {name} not found in the written engine")


@mount.command()
@click.option("--idle-rpm", type=Number("r/min", gt=0, le=30000), default=IDLE_RPM,
              show_default=True, help="Idle speed whose excitation orders are marked.")
@click.option("--top-rpm", type=Number("r/min", gt=0, le=30000), default=TOP_RPM,
              show_default=True, help="Top speed whose excitation orders are marked.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Bode-style figure of every mount direction, orders marked.")
@click.option("--json", "as_json", is_flag=True,
              help="Per mount and direction: frequency_hz, stiffness_N_per_m, "
                   "loss_angle_deg (arrays); the marked excitation frequencies.")
@engine_options
def show(idle_rpm, top_rpm, plot, as_json, engine_source, assignments):
    """Each mount's dynamic stiffness and loss angle over 1..500 Hz."""
    if not top_rpm > idle_rpm:
        raise MountoptInputError(f"--top-rpm {top_rpm:g}: must exceed --idle-rpm "
                                 f"{idle_rpm:g}")
    engine = resolve_engine(engine_source, assignments)
    from mountopt.model import build_model
    from mountopt.model.excitation import EXCITED_FRACTION, excitation_orders

    f = np.geomspace(*SHOW_FREQUENCIES_HZ[:2], SHOW_FREQUENCIES_HZ[2])
    rows = []
    for d in engine_mount_directions(engine):
        K = d.stiffness(f)
        rows.append({"mount": d.mount, "direction": d.direction, "model": d.model.label,
                     "parameters": d.parameters, "frequency_hz": f.tolist(),
                     "stiffness_N_per_m": np.abs(K).tolist(),
                     "loss_angle_deg": np.degrees(np.angle(K)).tolist()})
    orders = excitation_orders(build_model(engine))
    excited = sorted(o for o, r in orders.items()
                     if r > EXCITED_FRACTION and o <= MAX_MARKED_ORDER)
    marks = [{"order": o, "idle_hz": o * idle_rpm / 60, "top_hz": o * top_rpm / 60}
             for o in excited]
    if as_json:
        echo_json({"engine": engine.engine.name, "idle_rpm": idle_rpm, "top_rpm": top_rpm,
                   "excitation": marks, "mounts": rows})
    else:
        click.echo(f"engine {engine.engine.name!r}: mount dynamic stiffness |K| (N/m) and "
                   "loss angle (deg)")
        probe = [1.0, 10.0, 30.0, 100.0, 500.0]
        click.echo(f"{'mount':>14} {'model':>20} " + " ".join(
            f"{p:>7g} Hz      " for p in probe))
        for d, r in zip(engine_mount_directions(engine), rows, strict=True):
            K = d.stiffness(np.array(probe))
            cells = " ".join(f"{abs(k):9.3g} {np.degrees(np.angle(k)):5.1f}" for k in K)
            click.echo(f"{r['mount'] + ' ' + r['direction']:>14} {r['model']:>20} {cells}")
        click.echo("excitation orders (from the model's spectrum): " + ", ".join(
            f"{m['order']:g} ({m['idle_hz']:.1f} Hz at {idle_rpm:g} r/min, "
            f"{m['top_hz']:.1f} Hz at {top_rpm:g} r/min)" for m in marks))
    if plot:
        from mountopt.plotting.mounts import plot_mounts

        curves = [{**r, "label": f"{r['mount']} {r['direction']} ({r['model']})"}
                  for r in rows]
        lines = []
        for m in marks:
            for which, rpm in (("idle", idle_rpm), ("top", top_rpm)):
                hz = m["order"] * rpm / 60
                if SHOW_FREQUENCIES_HZ[0] <= hz <= SHOW_FREQUENCIES_HZ[1]:
                    lines.append((f"order {m['order']:g} at {which} {rpm:g} r/min", hz))
        plot_mounts(curves, lines, plot, f"Mounts of {engine.engine.name!r}")
        if not as_json:
            click.echo(f"wrote {plot}")
