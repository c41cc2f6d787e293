"""``mountopt static``: static load cases of a spatial engine on its mounts.

Cases: gravity; gravity plus the reaction of each ``--torque``; each ``--accel``
field (in g, the apparent gravity in the engine frame, so ``0,0,-3`` is a 3 g bump and
``-1,0,-1`` braking at 1 g). Per case the block's displacement and rotation, each
mount's deflection (global and local) and its force on the block
(:mod:`mountopt.model.spatial.static`).

Plausible ranges (refused outside, one line): ``--torque`` within +/- 1e5 N m, the
range of the engine key ``operation.paper_load_torque`` (passenger-car engines deliver
up to ~1e3 N m, heavy-truck diesels ~3e3 N m: a factor 30 of margin for larger engines
and geared-up shock torques); each ``--accel`` component within +/- 100 g (mount load
cases are ~3..5 g bumps, crash pulses peak at ~30..60 g). Inside them, with a mount set
that passes the engine checks (its stiffness not ill-conditioned), every result is
finite.
"""

from __future__ import annotations

import math

import click

from mountopt.cli import main
from mountopt.cli.common import Number, echo_json, engine_options, resolve_engine
from mountopt.errors import MountoptInputError
from mountopt.model.spatial.static import LoadCase, StaticResult, static_cases

#: Plausible ranges of the load options (module doc): N m, g.
MAX_TORQUE_NM = 1.0e5
MAX_ACCEL_G = 100.0


def parse_accel(text: str) -> tuple[float, float, float]:
    """``gx,gy,gz`` (in g) as three finite numbers within +/- :data:`MAX_ACCEL_G`; a
    one-line error otherwise."""
    parts = [s.strip() for s in text.split(",")]
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and abs(v) <= MAX_ACCEL_G
                                   for v in values):
        raise MountoptInputError(f"--accel = {text}: must be three finite numbers gx,gy,gz "
                                 f"in g, each within +/- {MAX_ACCEL_G:g} g, e.g. 0,0,-3")
    return values


@main.command()
@click.option("--torque", "torques", type=Number("N m", ge=-MAX_TORQUE_NM, le=MAX_TORQUE_NM),
              multiple=True, metavar="NM",
              help="Crank torque (N m, delivered, within +/- 1e5): a case 'gravity + "
                   "torque' (repeatable).")
@click.option("--accel", "accels", multiple=True, metavar="GX,GY,GZ",
              help="Acceleration field in g, engine frame, each component within +/- "
                   "100 g (repeatable), e.g. 0,0,-3.")
@click.option("--json", "as_json", is_flag=True, help="Print the cases as JSON.")
@engine_options
def static(torques, accels, as_json, engine_source, assignments):
    """Static deflections and mount forces under gravity, torque and g-loads."""
    accel_fields = [parse_accel(a) for a in accels]  # before the engine: input first
    engine = resolve_engine(engine_source, assignments)
    if not engine.parts.body.six_dof:
        name = engine_source or engine.engine.name
        raise MountoptInputError(
            f"--engine {name}: model.dof = \"{engine.parts.body.name}\"; mountopt static "
            "needs a six-degree-of-freedom body (model.dof = \"spatial\", e.g. --engine "
            "karabulut2012-spatial)")
    cases = [LoadCase("gravity")]
    for t in torques:
        cases.append(LoadCase(f"gravity + torque {t:g} N m", (0.0, 0.0, -1.0), t))
    for g in accel_fields:
        cases.append(LoadCase(f"accel {','.join(f'{v:g}' for v in g)} g", g, 0.0))
    results = static_cases(engine, cases)
    if as_json:
        echo_json({"cases": [r.to_dict() for r in results]})
        return
    click.echo("\n\n".join(format_case(r) for r in results))


def format_case(r: StaticResult) -> str:
    """One case as text: block motion (mm, mrad), per mount deflection (mm) and force (N)."""
    b = r.block
    lines = [f"case: {r.case.name}",
             f"  block origin  x {b[0] * 1e3:8.3f}  y {b[1] * 1e3:8.3f}  z {b[2] * 1e3:8.3f} mm"
             f"   rx {b[3] * 1e3:8.3f}  ry {b[4] * 1e3:8.3f}  rz {b[5] * 1e3:8.3f} mrad",
             f"  {'mount':<14}{'deflection u, v, w (mm)':>30}{'force on block x, y, z (N)':>36}"]
    for name, d in r.mounts.items():
        u = d["deflection_local_m"] * 1e3
        f = d["force_N"]
        lines.append(f"  {name:<14}{u[0]:10.3f}{u[1]:10.3f}{u[2]:10.3f}"
                     f"{f[0]:12.1f}{f[1]:12.1f}{f[2]:12.1f}")
    return "\n".join(lines)
