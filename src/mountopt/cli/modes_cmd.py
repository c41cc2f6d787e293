"""``mountopt modes``: rigid-body modes of the powertrain on its mounts, crank held.

Six modes for a spatial engine, two or three (roll, bounce[, lateral]) for the planar
model: natural frequencies, the kinetic-energy distribution at the centre of mass,
dominant directions, torque roll axis, elastic centre, damped frequencies and damping
ratios (:mod:`mountopt.model.modes`, docs/model.md section 13.9).
"""

from __future__ import annotations

import click

from mountopt.cli import main
from mountopt.cli.common import (
    Number,
    OutputFile,
    echo_json,
    engine_options,
    plot_path,
    resolve_engine,
)
from mountopt.cli.engine_cmd import write_text
from mountopt.errors import MountoptInputError
from mountopt.model.modes import DIRECTIONS, Modes, engine_modes


@main.command()
@click.option("--crank-angle", type=Number("rad"), default=0.0, show_default=True,
              metavar="RAD",
              help="Crank angle at which the crank is held (0: cylinder 1 at TDC).")
@click.option("--json", "as_json", is_flag=True, help="Print the modes as JSON.")
@click.option("--out", type=OutputFile(), default=None, metavar="FILE.csv",
              help="CSV with one row per mode; an over-damped mode (column overdamped "
                   "True) has an empty damped_frequency_hz and its two real roots in "
                   "root_1_real_per_s, root_2_real_per_s.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="PNG of the kinetic-energy table as a heat map with the frequencies.")
@engine_options
def modes(crank_angle, as_json, out, plot, engine_source, assignments):
    """Natural frequencies, mode shapes and energy distribution of the mounted block."""
    engine = resolve_engine(engine_source, assignments)
    if not engine.parts.body.crank_angle_modes and crank_angle != 0.0:
        raise MountoptInputError(f"--crank-angle = {crank_angle:g}: only for a spatial "
                                 "engine (the planar modes are taken at TDC)")
    result = engine_modes(engine, crank_angle=crank_angle)
    augmented = _augmented(engine, crank_angle)  # mounts with internal states (issue 15)
    if out:
        import pandas as pd

        write_text(out, pd.DataFrame(result.table()).to_csv(index=False), "--out")
    if plot:
        from mountopt.plotting.modes import plot_modes

        try:
            plot_modes(result, plot, title=engine.engine.name)
        except OSError as err:
            raise MountoptInputError(f"--plot = {plot}: cannot write the file "
                                     f"({err.strerror or err})") from None
    if as_json:
        echo_json({**result.to_dict(), **(
            {"augmented_modes": augmented.to_dict()} if augmented else {})})
        return
    click.echo(format_modes(result))
    if augmented:
        click.echo(format_augmented(augmented))
    for path in (out, plot):
        if path:
            click.echo(f"wrote {path}")


def _augmented(engine, crank_angle: float):
    """Complex modes with the mounts' internal states, or None for Kelvin-Voigt mounts."""
    from mountopt.model.mount_modes import augmented_modes
    from mountopt.model.mount_states import mount_states

    if not mount_states(engine).n:
        return None
    return augmented_modes(engine, crank_angle=crank_angle)


def format_augmented(a) -> str:
    """The complex modes of the augmented system (docs/model.md section 14.6)."""
    lines = ["complex modes with the mounts' internal states (the table above: static "
             "rates K(0), dampers c only):",
             f"  {'kind':<6} {'damped (Hz)':>12} {'undamped (Hz)':>14} {'damping ratio':>14} "
             f"{'block share':>12}"]
    for r in a.table():
        lines.append(f"  {r['kind']:<6} {r['damped_frequency_hz']:12.3f} "
                     f"{r['undamped_frequency_hz']:14.3f} {r['damping_ratio']:14.3f} "
                     f"{r['block_share']:12.2f}")
    relax = a.relaxation_table()
    if relax:
        lines.append("  relaxation time constants (s; real roots; block: an over-damped block "
                     "mode): " + ", ".join(f"{r['time_constant_s']:.3g} ({r['kind']})"
                                           for r in relax))
    return "\n".join(lines)


def format_modes(m: Modes) -> str:
    """The readable table: one column per mode, the energy shares in percent.

    An over-damped mode (a pair of real roots, no damped frequency) shows ``overdamp``
    in the damped-frequency row and its damping ratio (> 1); its real roots follow the
    table."""
    head = f"{'':<22}" + "".join(f"{j + 1:>9}" for j in range(m.n))
    damped = "".join(f"{'overdamp':>9}" if o else f"{f:9.3f}"
                     for f, o in zip(m.damped_frequencies_hz, m.overdamped, strict=True))
    lines = [f"rigid-body modes ({m.model} model, crank held at {m.crank_angle:g} rad)",
             head,
             f"{'frequency (Hz)':<22}" + "".join(f"{f:9.3f}" for f in m.frequencies_hz),
             f"{'damped (Hz)':<22}" + damped,
             f"{'damping ratio':<22}" + "".join(  # no "-0.000" from a rounding-level Re
                 f"{z if abs(z) >= 5e-4 else 0.0:9.3f}" for z in m.damping_ratios),
             f"{'dominant':<22}" + "".join(f"{d['direction']:>9}" for d in m.dominant()),
             "kinetic energy (%) at the centre of mass:"]
    present = [*sorted(m.coords), *range(len(DIRECTIONS), len(m.labels))]
    for i in present:
        lines.append(f"  {m.labels[i]:<20}" + "".join(
            f"{v:9.1f}" for v in m.kinetic_energy_percent[i]))
    c = m.centre_of_mass + 0.0  # no "-0"
    lines.append(f"mass {m.mass:.5g} kg, centre of mass ({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}) m")
    t = m.torque_roll_axis
    angle = ("" if m.roll_axis_angle_deg is None
             else f", {m.roll_axis_angle_deg:.2f} deg from the roll mode's axis")
    lines.append(f"torque roll axis ({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}){angle}")
    if m.elastic_centre is not None:
        e = m.elastic_centre
        lines.append(f"elastic centre ({e[0]:.4g}, {e[1]:.4g}, {e[2]:.4g}) m "
                     f"(coupling residual {m.elastic_centre_residual:.2g})")
    for j in range(m.n):
        if m.overdamped[j]:
            r1, r2 = m.roots_per_s[j].real
            lines.append(f"mode {j + 1} over-damped (no damped frequency): real roots "
                         f"{r1:.4g} and {r2:.4g} 1/s, damping ratio {m.damping_ratios[j]:.3f}")
    return "\n".join(lines)
