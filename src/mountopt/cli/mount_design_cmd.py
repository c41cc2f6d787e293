"""``mountopt optimize`` for mount systems: the options of frequency placement,
decoupling, torque-roll-axis alignment and static limits (docs/optimize.md section 8),
their parsing, and the readable table. ``optimize_cmd`` routes here when any of them
(or ``--target decouple``, or a ``ke:``/``freq:``/``tra_angle`` constraint) is given.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import click

from mountopt.cli.common import Number
from mountopt.design.mount_rows import (
    MAX_ACCEL_G,
    MAX_DEFLECTION_M,
    MAX_FREQUENCY_HZ,
    MAX_ROTATION_RAD,
    MAX_TORQUE_NM,
    MAX_TRA_FORCE,
)
from mountopt.errors import MountoptInputError
from mountopt.model.modes import DIRECTIONS
from mountopt.model.spatial.static import LoadCase

#: Option names as they reach the command function.
PARAMS = ("ties", "show_bounds", "frequency_window", "min_separation", "decouple_modes",
          "torque", "load_cases", "max_deflection", "max_rotation")
MODAL_CONSTRAINT = re.compile(r"\s*(ke|freq):(\w+)\s*(<=|>=)\s*(\S+)\s*$")
TRA_CONSTRAINT = re.compile(r"\s*tra_angle\s*(<=|>=)\s*([-+0-9.eE]+)\s*(deg|rad)?\s*$")
TRA_FORCE = re.compile(r"\s*tra_force\s*<=\s*(\S+)\s*$")


def mount_system_options(f: Callable) -> Callable:
    opts = [
        click.option("--tie", "ties", multiple=True, metavar="KEY=KEY[=-KEY...]",
                     help="One design variable for several keys of the same unit "
                          "(repeatable); the first must be free; -KEY takes the negated "
                          "value (mirror images of positions and angles)."),
        click.option("--show-bounds", is_flag=True,
                     help="Check the request and print the design variables with their "
                          "bounds and ties; no solve."),
        click.option("--frequency-window", default=None, metavar="LO[:HI]",
                     help="Every rigid-body mode between LO and HI Hz, 0 <= LO < HI <= "
                          f"{MAX_FREQUENCY_HZ:g} [HI default: the lowest excitation order "
                          "at the lowest speed / sqrt 2]."),
        click.option("--min-separation", default=None,
                     type=Number("Hz", gt=0, le=MAX_FREQUENCY_HZ), metavar="HZ",
                     help="Minimum gap between neighbouring modes (baseline order), Hz "
                          f"(> 0, <= {MAX_FREQUENCY_HZ:g})."),
        click.option("--decouple-modes", default=None, metavar="DIR[,DIR...]",
                     help="Modes (by their baseline direction x,y,z,rx,ry,rz) whose "
                          "smallest dominant share --target decouple maximises "
                          "[default: all six]."),
        click.option("--torque", default=None,
                     type=Number("N m", ge=-MAX_TORQUE_NM, le=MAX_TORQUE_NM), metavar="NM",
                     help="Static load case: the full-torque reaction (N m, |T| <= "
                          f"{MAX_TORQUE_NM:g}) with gravity."),
        click.option("--load-case", "load_cases", multiple=True, metavar="NAME=AX,AY,AZ",
                     help="Static load case: acceleration field in g (each within +-"
                          f"{MAX_ACCEL_G:g}), gravity included (e.g. bump=0,0,-3; "
                          "repeatable, one name each)."),
        click.option("--max-deflection", default=None, metavar="D|u=D,v=D,w=D",
                     help="Limit of every mount's local static deflection in every load "
                          f"case (m, or with mm; > 0, <= {MAX_DEFLECTION_M:g} m)."),
        click.option("--max-rotation", default=None, metavar="RAD|Xdeg",
                     help="Limit of each static block rotation component (> 0, < "
                          f"{MAX_ROTATION_RAD:g} rad)."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def split_constraints(texts: tuple[str, ...]) -> tuple[list, list[str]]:
    """(modal constraints ``(kind, direction, sense, value)``, the other texts); every
    modal value finite and inside its plausible range (docs/optimize.md section 8.3),
    one limit per kind, direction and sense."""
    from mountopt.infra.grids import parse_number

    modal, rest = [], []
    for text in texts:
        where = f"--constraint = {text}"
        if m := TRA_FORCE.match(text):
            v = parse_number(m.group(1), "--constraint", text)
            if not 0 <= v <= MAX_TRA_FORCE:
                raise MountoptInputError(f"{where}: the force per radian must be >= 0 and "
                                         f"<= {MAX_TRA_FORCE:g} N/rad")
            modal.append(("tra_force", None, "<=", v))
        elif m := TRA_CONSTRAINT.match(text):
            sense, raw, unit = m.groups()
            v = parse_number(raw, "--constraint", text)
            v = math.radians(v) if unit == "deg" else v
            if not 0 < v < math.pi / 2:
                raise MountoptInputError(f"{where}: the angle must be in (0, 90) deg "
                                         "(rad unless marked deg)")
            modal.append(("tra_angle", None, sense, v))
        elif m := MODAL_CONSTRAINT.match(text):
            kind, d, sense, raw = m.groups()
            if d not in DIRECTIONS:
                raise MountoptInputError(f"{where}: {d!r} is not a mode label; "
                                         f"one of {', '.join(DIRECTIONS)}")
            v = parse_number(raw, "--constraint", text)
            if kind == "ke" and not (0 < v <= 1 and (sense == ">=" or v < 1)):
                raise MountoptInputError(f"{where}: a kinetic-energy share is a fraction "
                                         + ("in (0, 1]" if sense == ">=" else
                                            "in (0, 1) (every share is <= 1)"))
            if kind == "freq" and not 0 < v <= MAX_FREQUENCY_HZ:
                raise MountoptInputError(f"{where}: a frequency limit must be > 0 and <= "
                                         f"{MAX_FREQUENCY_HZ:g} Hz")
            modal.append((kind, d, sense, v))
        elif text.strip().startswith(("ke", "freq", "tra_")):
            raise MountoptInputError(f"{where}: must be ke:DIR>=F, freq:DIR<=HZ, "
                                     "tra_angle<=Xdeg or tra_force<=N_PER_RAD")
        else:
            rest.append(text)
            continue
        kind, d, sense, _ = modal[-1]
        if any(c[:3] == (kind, d, sense) for c in modal[:-1]):
            raise MountoptInputError(f"{where}: a second {kind}{':' + d if d else ''} "
                                     f"{sense} limit; give one (the stricter)")
    return modal, rest


def _number(text: str, option: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise MountoptInputError(f"{option}: {what}") from None
    if not math.isfinite(v):
        raise MountoptInputError(f"{option}: {what}")
    return v


def _length(text: str, option: str) -> float:
    t = text.strip()
    scale = 1e-3 if t.endswith("mm") else 1.0
    t = t[:-2] if t.endswith("mm") else t[:-1] if t.endswith("m") else t
    what = f"must be > 0 and <= {MAX_DEFLECTION_M:g} m (a length in m or mm, e.g. 5mm)"
    v = _number(t, option, what) * scale
    if not 0 < v <= MAX_DEFLECTION_M:
        raise MountoptInputError(f"{option}: {what}")
    return v


def _angle(text: str, option: str) -> float:
    t = text.strip()
    deg = t.endswith("deg")
    t = t[:-3] if deg else t[:-3] if t.endswith("rad") else t
    what = f"must be in (0, {MAX_ROTATION_RAD:g}) rad (an angle in rad or deg, e.g. 2deg)"
    v = _number(t, option, what)
    v = math.radians(v) if deg else v
    if not 0 < v < MAX_ROTATION_RAD:
        raise MountoptInputError(f"{option}: {what}")
    return v


def parse_window(text: str) -> tuple[float, float | None]:
    """``--frequency-window LO[:HI]``: finite, 0 <= LO < HI <= MAX_FREQUENCY_HZ."""
    where = f"--frequency-window = {text}"
    what = f"LO[:HI] in Hz with 0 <= LO < HI <= {MAX_FREQUENCY_HZ:g} (finite numbers)"
    lo_s, sep, hi_s = text.partition(":")
    lo = _number(lo_s, where, what)
    hi = _number(hi_s, where, what) if sep and hi_s.strip() else None
    if sep and hi is None:
        raise MountoptInputError(f"{where}: HI missing after ':'; {what} (or LO alone)")
    if not (0 <= lo < MAX_FREQUENCY_HZ and (hi is None or lo < hi <= MAX_FREQUENCY_HZ)):
        raise MountoptInputError(f"{where}: {what}")
    return lo, hi


def parse_deflection(text: str) -> tuple[float | None, float | None, float | None]:
    """``--max-deflection D`` or ``u=D,v=D,w=D`` (each axis at most once)."""
    where = f"--max-deflection = {text}"
    if "=" not in text:
        return (_length(text, where),) * 3
    lims: dict[str, float] = {}
    for part in text.split(","):
        a, _, v = part.partition("=")
        a = a.strip()
        if a not in ("u", "v", "w"):
            raise MountoptInputError(f"{where}: axes are u, v, w (e.g. u=5mm,w=10mm)")
        if a in lims:
            raise MountoptInputError(f"{where}: axis {a} given twice")
        lims[a] = _length(v, where)
    return tuple(lims.get(a) for a in "uvw")


def parse_load_case(text: str) -> LoadCase:
    """``--load-case NAME=AX,AY,AZ`` in g, each within +-MAX_ACCEL_G."""
    name, sep, vals = text.partition("=")
    parts = vals.split(",")
    what = (f"must be NAME=AX,AY,AZ in g (each finite, within +-{MAX_ACCEL_G:g}), e.g. "
            "bump=0,0,-3")
    try:
        acc = tuple(float(v) for v in parts)
    except ValueError:
        acc = ()
    if (not sep or not name.strip() or len(acc) != 3
            or not all(math.isfinite(a) and abs(a) <= MAX_ACCEL_G for a in acc)):
        raise MountoptInputError(f"--load-case = {text}: {what}")
    return LoadCase(name.strip(), acc, 0.0)


def parse_modes(text: str) -> list[str]:
    """``--decouple-modes DIR[,DIR...]``: known labels, each once, at least one."""
    modes = [d.strip() for d in text.split(",")]
    where = f"--decouple-modes = {text!r}"
    if not all(modes):
        raise MountoptInputError(f"{where}: an empty name; give one or more of "
                                 + ", ".join(DIRECTIONS))
    bad = [d for d in modes if d not in DIRECTIONS]
    if bad:
        raise MountoptInputError(f"{where}: {bad[0]!r} is not a mode label; one of "
                                 + ", ".join(DIRECTIONS))
    if len(set(modes)) != len(modes):
        raise MountoptInputError(f"{where}: names a mode twice")
    return modes


def parse_mount_options(opts: dict[str, Any]) -> dict[str, Any]:
    """The mount-system options parsed (every value checked; no engine needed): what
    :func:`build_mount_spec` takes. Called before the engine is loaded."""
    out = dict(opts)
    if opts["frequency_window"] is not None:
        out["frequency_window"] = parse_window(opts["frequency_window"])
    if opts["decouple_modes"] is not None:
        out["decouple_modes"] = parse_modes(opts["decouple_modes"])
    out["load_cases"] = [parse_load_case(t) for t in opts["load_cases"]]
    names = ["gravity", "full torque"]
    for case in out["load_cases"]:
        if case.name in names:
            raise MountoptInputError(f"--load-case = {case.name}=...: the name "
                                     f"{case.name!r} is taken; one name per load case "
                                     "(gravity and full torque are built in)")
        names.append(case.name)
    if opts["max_deflection"] is not None:
        out["max_deflection"] = parse_deflection(opts["max_deflection"])
    if opts["max_rotation"] is not None:
        out["max_rotation"] = _angle(opts["max_rotation"], "--max-rotation = "
                                     + opts["max_rotation"])
    if ((out["load_cases"] or opts["torque"] is not None)
            and out["max_deflection"] is None and out["max_rotation"] is None):
        raise MountoptInputError("--torque/--load-case: give the limits too "
                                 "(--max-deflection, --max-rotation)")
    return out


def build_mount_spec(opts: dict[str, Any], modal: list, speeds: list[float],
                     decouple: bool, engine=None):
    """The :class:`~mountopt.design.mount_rows.MountSystemSpec` of the options parsed
    by :func:`parse_mount_options`, checked (:func:`~mountopt.design.mount_rows.
    check_mount_spec`: the default HI of the window, the separation inside it) when
    ``engine`` is given."""
    from mountopt.design.mount_rows import MountSystemSpec, check_mount_spec

    spec = MountSystemSpec(decouple=decouple, decouple_modes=opts["decouple_modes"],
                           frequency_window=opts["frequency_window"],
                           min_separation=opts["min_separation"], constraints=modal,
                           torque_Nm=opts["torque"], load_cases=list(opts["load_cases"]),
                           max_deflection=opts["max_deflection"],
                           max_rotation=opts["max_rotation"], speeds_rpm=speeds)
    if engine is not None:
        check_mount_spec(spec, engine)
    return spec


def wanted(target: str | None, opts: dict[str, Any], modal: list,
           free: str | None = None) -> bool:
    """Whether a request is a mount-system design (also: ``--free`` with a key pattern
    such as ``mount.*.k_?``, which only the mount-system design expands)."""
    return wanted_by(target, opts, modal, free) is not None


def wanted_by(target: str | None, opts: dict[str, Any], modal: list,
              free: str | None = None) -> str | None:
    """The option that makes a request a mount-system design (``--target decouple``,
    ``--frequency-window``, ``--constraint ke:rx>=0.9``, ``--free mount.*.k_w``, ...),
    or None: what an error names when the engine cannot take one."""
    if target == "decouple":
        return "--target decouple"
    for k in PARAMS:
        if not (opts[k] is None or opts[k] is False
                or (isinstance(opts[k], tuple | list) and not opts[k])):
            return "--" + k.replace("_", "-").removesuffix("s") if k in (
                "ties", "load_cases") else "--" + k.replace("_", "-")
    if modal:
        kind, direction, sense, value = modal[0]
        name = kind if direction is None else f"{kind}:{direction}"
        return f"--constraint {name}{sense}{value:g}"
    if free is not None and any(ch in free for ch in "*?["):
        return f"--free {free}"
    return None


# -- the readable table ----------------------------------------------------------------
def format_mount_result(res) -> str:
    """Design variables, the modes table and the static deflections before/after."""
    lines = [f"target {res.target}; IPOPT {res.status}, {res.iterations} iterations, "
             f"{res.solve_time:.1f} s"]
    if not res.converged:
        lines.append(f"NOT CONVERGED: {res.message}; no optimum is reported.")
        return "\n".join(lines)
    if res.target == "decouple":
        lines.append(f"smallest dominant kinetic-energy share: "
                     f"{100 * (1 - res.objective_baseline):.2f} % -> "
                     f"{100 * (1 - res.objective_optimum):.2f} %")
    lines += ["", f"{'design variable':<34}{'baseline':>14}{'optimum':>14}{'bounds':>26}"]
    for v in res.variables:
        lines.append(f"{v.key:<34}{v.baseline:>14.6g}{res.design[v.key]:>14.6g}"
                     f"{f'[{v.low:.4g}, {v.high:.4g}]':>26}")
    for k, lead in res.follow.items():
        lines.append(f"  {k} follows {lead}")
    d = res.to_dict()
    lines += ["", f"{'mode':<6}{'label':<7}{'f before (Hz)':>14}{'share before':>14}"
                  f"{'f after (Hz)':>14}{'share after':>13}  dominant after"]
    for b, a in zip(d["modes_baseline"], d["modes_optimum"], strict=True):
        lines.append(f"{b['mode']:<6}{b['label']:<7}{b['frequency_hz']:>14.3f}"
                     f"{b['label_share_percent']:>13.1f}%{a['frequency_hz']:>14.3f}"
                     f"{a['label_share_percent']:>12.1f}%  {a['dominant']} "
                     f"{a['dominant_percent']:.1f}%")
    if res.tracking and res.tracking["near_repeated"]:
        lines.append("near-repeated frequencies at the optimum (shares inside the pair are "
                     "not unique): " + ", ".join(f"modes {a} and {b}" for a, b
                                                 in res.tracking["near_repeated"]))
    lines += ["", "static deflection (before -> after)"]
    for s0, s1 in zip(res.static_baseline, res.static_optimum or [], strict=True):
        rot0 = max(abs(v) for v in s0.block[3:]) * 1e3
        rot1 = max(abs(v) for v in s1.block[3:]) * 1e3
        lines.append(f"  {s0.case.name}: largest block rotation {rot0:.3f} -> {rot1:.3f} "
                     "mrad")
        for name in s0.mounts:
            d0 = s0.mounts[name]["deflection_local_m"] * 1e3
            d1 = s1.mounts[name]["deflection_local_m"] * 1e3
            lines.append(f"    {name:<18} u,v,w (mm) " + " ".join(f"{v:7.3f}" for v in d0)
                         + "  ->  " + " ".join(f"{v:7.3f}" for v in d1))
    active = [c["constraint"] for c in res.constraint_report if c["active"]]
    lines += ["", "active constraints: " + ("; ".join(active) if active else "none")]
    n_ok = sum(c["satisfied"] for c in res.check or [])
    what = "mountopt modes, mountopt static" + (", periodic re-solve" if res.periodic else "")
    lines.append(f"independent check ({what}): {n_ok}/{len(res.check or [])} requirements "
                 "met")
    if res.periodic is not None:
        from mountopt.cli.optimize_table import format_result

        text = format_result(res.periodic).splitlines()
        start = next((i for i, t in enumerate(text) if t.startswith("at ")), len(text))
        # The active constraints are listed above already.
        lines += ["", *(t for t in text[start:] if not t.startswith("active constraints"))]
    return "\n".join(lines)


# -- the command -------------------------------------------------------------------------
def no_optimum(target: str, status: str, iterations: int, message: str,
               hint: str = "") -> str:
    """The one line of a request without an answer (exit status 1; nothing on stdout):
    the target, IPOPT's status and iterations, what was not met, and that no design is
    reported."""
    detail = message
    if detail.startswith(f"IPOPT: {status}"):
        detail = detail[len(f"IPOPT: {status}"):].lstrip("; ")
    parts = [f"no optimum: target {target}, IPOPT {status} after {iterations} iterations"]
    parts += [p for p in (detail, hint) if p]
    return "; ".join(parts) + "; no design is reported"


def run(engine, target: str | None, shared: dict[str, Any], opts: dict[str, Any],
        modal: list, as_json: bool, out: str | None, plot: str | None,
        weights: dict[str, float] | None = None) -> None:
    """A mount-system request of ``mountopt optimize`` (see the module doc); ``opts``
    parsed by :func:`parse_mount_options`. Not converged: exit 1 with one line, nothing
    on stdout, nothing written."""
    from mountopt.cli import NotConverged
    from mountopt.cli.common import build_spec, echo_json, parse_bound, speeds_option
    from mountopt.cli.engine_cmd import write_text
    from mountopt.description.engine import engine_to_toml
    from mountopt.design.mount_design import (
        MountDesignProblem,
        combined_design,
        combined_variables,
    )
    from mountopt.design.mount_variables import bounds_table, mount_variables, parse_tie

    if not engine.parts.body.six_dof:
        asked = wanted_by(target, opts, modal, shared.get("free")) or "the request"
        raise MountoptInputError(
            f"{asked}: a mount-system design needs a six-degree-of-freedom body (model.dof "
            f"= \"spatial\"); this engine's body is {engine.parts.body.name!r}")
    ties = [parse_tie(t) for t in opts["ties"]]
    bounds = dict(parse_bound(b, engine) for b in shared["bounds"])
    free = None if shared["free"] is None else shared["free"].split(",")
    speeds = speeds_option(shared["speed_rpm"], engine)
    spec = build_mount_spec(opts, modal, speeds, decouple=target == "decouple",
                            engine=engine)
    if target == "decouple":
        if shared["constraints"]:
            raise MountoptInputError(f"--constraint {shared['constraints'][0]}: --target "
                                     "decouple takes only ke:, freq:, tra_angle and "
                                     "tra_force constraints; periodic-metric constraints "
                                     "need a force target (e.g. --target min-mount-force)")
        # every key, bound and tie checked before anything is built
        variables, follow, _ = mount_variables(engine, free, bounds, ties)
        if opts["show_bounds"]:
            click.echo(bounds_table(variables, follow))
            return
        res = MountDesignProblem(engine, spec, free, bounds, ties).solve()
    else:
        variables, follow, eng = combined_variables(engine, spec, free, bounds, ties)
        # the periodic part's options, checked as a plain design's are (build_spec)
        extra: dict = {"target": target} if target else {}
        if weights is not None:
            extra["weights"] = weights
        ospec = build_spec(eng, dict(shared, free=",".join(v.key for v in variables),
                                     bounds=()), **extra)
        if opts["show_bounds"]:
            click.echo(bounds_table(variables, follow))
            return
        res = combined_design(engine, spec, ospec, free, bounds, ties,
                              shared.get("intervals"))
    if not res.converged:
        raise NotConverged(no_optimum(res.target, res.status, res.iterations, res.message))
    if as_json:
        echo_json(res.to_dict())
    else:
        click.echo(format_mount_result(res))
    if out:
        write_text(out, engine_to_toml(res.engine_optimum), "--out")
    if plot:
        from mountopt.plotting.mount_design import plot_mount_design

        plot_mount_design(res, plot)
