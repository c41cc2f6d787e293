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

from ..errors import MountoptInputError
from ..model.spatial.modes import DIRECTIONS
from ..model.spatial.static import LoadCase

#: Option names as they reach the command function.
PARAMS = ("ties", "show_bounds", "frequency_window", "min_separation", "decouple_modes",
          "torque", "load_cases", "max_deflection", "max_rotation")
MODAL_CONSTRAINT = re.compile(r"\s*(ke|freq):(\w+)\s*(<=|>=)\s*(\S+)\s*$")
TRA_CONSTRAINT = re.compile(r"\s*tra_angle\s*(<=|>=)\s*([-+0-9.eE]+)\s*(deg|rad)?\s*$")
TRA_FORCE = re.compile(r"\s*tra_force\s*<=\s*(\S+)\s*$")


def mount_system_options(f: Callable) -> Callable:
    opts = [
        click.option("--tie", "ties", multiple=True, metavar="KEY=KEY[=-KEY...]",
                     help="One design variable for several keys (repeatable); the first "
                          "must be free; -KEY takes the negated value (mirror images)."),
        click.option("--show-bounds", is_flag=True,
                     help="Print the design variables with their bounds and ties; no "
                          "solve."),
        click.option("--frequency-window", default=None, metavar="LO[:HI]",
                     help="Every rigid-body mode between LO and HI Hz [HI default: the "
                          "lowest excitation order at the lowest speed / sqrt 2]."),
        click.option("--min-separation", default=None, type=float, metavar="HZ",
                     help="Minimum gap between neighbouring modes (baseline order), Hz."),
        click.option("--decouple-modes", default=None, metavar="DIR[,DIR...]",
                     help="Modes (by their baseline direction x,y,z,rx,ry,rz) whose "
                          "smallest dominant share --target decouple maximises "
                          "[default: all six]."),
        click.option("--torque", default=None, type=float, metavar="NM",
                     help="Static load case: the full-torque reaction (N m) with gravity."),
        click.option("--load-case", "load_cases", multiple=True, metavar="NAME=AX,AY,AZ",
                     help="Static load case: acceleration field in g, gravity included "
                          "(e.g. bump=0,0,-3; repeatable)."),
        click.option("--max-deflection", default=None, metavar="D|u=D,v=D,w=D",
                     help="Limit of every mount's local static deflection in every load "
                          "case (m, or with mm)."),
        click.option("--max-rotation", default=None, metavar="RAD|Xdeg",
                     help="Limit of each static block rotation component."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def split_constraints(texts: tuple[str, ...]) -> tuple[list, list[str]]:
    """(modal constraints ``(kind, direction, sense, value)``, the other texts)."""
    from ..grids import parse_number

    modal, rest = [], []
    for text in texts:
        if m := TRA_FORCE.match(text):
            v = parse_number(m.group(1), "--constraint", text)
            if not v >= 0:
                raise MountoptInputError(f"--constraint {text}: a force per radian >= 0")
            modal.append(("tra_force", None, "<=", v))
        elif m := TRA_CONSTRAINT.match(text):
            sense, raw, unit = m.groups()
            v = parse_number(raw, "--constraint", text)
            v = math.radians(v) if unit == "deg" else v
            if not 0 < v < math.pi / 2:
                raise MountoptInputError(f"--constraint {text}: the angle must be in "
                                         "(0, 90) deg")
            modal.append(("tra_angle", None, sense, v))
        elif m := MODAL_CONSTRAINT.match(text):
            kind, d, sense, raw = m.groups()
            if d not in DIRECTIONS:
                raise MountoptInputError(f"--constraint {text}: {d!r} is not a mode label; "
                                         f"one of {', '.join(DIRECTIONS)}")
            v = parse_number(raw, "--constraint", text)
            if kind == "ke" and not 0 < v < 1:
                raise MountoptInputError(f"--constraint {text}: a kinetic-energy share is a "
                                         "fraction in (0, 1)")
            modal.append((kind, d, sense, v))
        elif text.strip().startswith(("ke", "freq", "tra_")):
            raise MountoptInputError(f"--constraint {text}: must be ke:DIR>=F, "
                                     "freq:DIR<=HZ, tra_angle<=Xdeg or tra_force<=N_PER_RAD")
        else:
            rest.append(text)
    return modal, rest


def _length(text: str, option: str) -> float:
    t = text.strip()
    scale = 1e-3 if t.endswith("mm") else 1.0
    t = t[:-2] if t.endswith("mm") else t[:-1] if t.endswith("m") else t
    try:
        v = float(t) * scale
    except ValueError:
        raise MountoptInputError(f"{option} = {text}: a length in m or mm (e.g. 5mm)") from None
    if not (math.isfinite(v) and v > 0):
        raise MountoptInputError(f"{option} = {text}: must be > 0")
    return v


def _angle(text: str, option: str) -> float:
    t = text.strip()
    deg = t.endswith("deg")
    t = t[:-3] if deg else t[:-3] if t.endswith("rad") else t
    try:
        v = float(t)
    except ValueError:
        raise MountoptInputError(f"{option} = {text}: an angle in rad or deg (e.g. 2deg)"
                                 ) from None
    v = math.radians(v) if deg else v
    if not (math.isfinite(v) and 0 < v < 1):
        raise MountoptInputError(f"{option} = {text}: must be in (0, 1) rad")
    return v


def build_mount_spec(opts: dict[str, Any], modal: list, speeds: list[float],
                     decouple: bool):
    """The :class:`~mountopt.optimize.mount_design.MountSystemSpec` of the options."""
    from ..optimize.mount_rows import MountSystemSpec

    window = None
    if opts["frequency_window"] is not None:
        lo_s, _, hi_s = opts["frequency_window"].partition(":")
        try:
            lo = float(lo_s)
            hi = float(hi_s) if hi_s.strip() else None
        except ValueError:
            raise MountoptInputError(f"--frequency-window = {opts['frequency_window']}: "
                                     "LO[:HI] in Hz") from None
        if not (lo >= 0 and (hi is None or hi > lo)):
            raise MountoptInputError(f"--frequency-window = {opts['frequency_window']}: "
                                     "need 0 <= LO < HI")
        window = (lo, hi)
    if opts["min_separation"] is not None and not opts["min_separation"] > 0:
        raise MountoptInputError(f"--min-separation = {opts['min_separation']}: must be > 0")
    cases = []
    for text in opts["load_cases"]:
        name, sep, vals = text.partition("=")
        parts = vals.split(",")
        try:
            acc = tuple(float(v) for v in parts)
        except ValueError:
            acc = ()
        if not sep or not name.strip() or len(acc) != 3 or not all(map(math.isfinite, acc)):
            raise MountoptInputError(f"--load-case {text}: must be NAME=AX,AY,AZ in g, e.g. "
                                     "bump=0,0,-3")
        cases.append(LoadCase(name.strip(), acc, 0.0))
    deflection = None
    if opts["max_deflection"] is not None:
        text = opts["max_deflection"]
        if "=" in text:
            lims = {}
            for part in text.split(","):
                a, _, v = part.partition("=")
                if a.strip() not in ("u", "v", "w"):
                    raise MountoptInputError(f"--max-deflection {text}: axes are u, v, w")
                lims[a.strip()] = _length(v, "--max-deflection")
            deflection = tuple(lims.get(a) for a in "uvw")
        else:
            deflection = (_length(text, "--max-deflection"),) * 3
    rotation = (None if opts["max_rotation"] is None
                else _angle(opts["max_rotation"], "--max-rotation"))
    torque = opts["torque"]
    if torque is not None and not math.isfinite(torque):
        raise MountoptInputError(f"--torque = {torque}: a finite torque in N m")
    modes = None
    if opts["decouple_modes"]:
        modes = [d.strip() for d in opts["decouple_modes"].split(",")]
        bad = [d for d in modes if d not in DIRECTIONS]
        if bad:
            raise MountoptInputError(f"--decouple-modes {bad[0]}: one of "
                                     + ", ".join(DIRECTIONS))
    if (cases or torque is not None) and deflection is None and rotation is None:
        raise MountoptInputError("--torque/--load-case: give the limits too "
                                 "(--max-deflection, --max-rotation)")
    return MountSystemSpec(decouple=decouple, decouple_modes=modes, frequency_window=window,
                           min_separation=opts["min_separation"], constraints=modal,
                           torque_Nm=torque, load_cases=cases, max_deflection=deflection,
                           max_rotation=rotation, speeds_rpm=speeds)


def wanted(target: str | None, opts: dict[str, Any], modal: list,
           free: str | None = None) -> bool:
    """Whether a request is a mount-system design (also: ``--free`` with a key pattern
    such as ``mount.*.k_?``, which only the mount-system design expands)."""
    given = any(opts[k] for k in PARAMS if k != "show_bounds")
    pattern = free is not None and any(ch in free for ch in "*?[")
    return target == "decouple" or given or bool(modal) or opts["show_bounds"] or pattern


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
        from .optimize_cmd import format_result

        text = format_result(res.periodic).splitlines()
        start = next((i for i, t in enumerate(text) if t.startswith("at ")), len(text))
        # The active constraints are listed above already.
        lines += ["", *(t for t in text[start:] if not t.startswith("active constraints"))]
    return "\n".join(lines)


# -- the command -------------------------------------------------------------------------
def run(engine, target: str | None, shared: dict[str, Any], opts: dict[str, Any],
        modal: list, as_json: bool, out: str | None, plot: str | None) -> None:
    """A mount-system request of ``mountopt optimize`` (see the module doc)."""
    from ..engine import engine_to_toml
    from ..optimize.mount_design import MountDesignProblem
    from ..optimize.mount_variables import bounds_table, mount_variables, parse_tie
    from . import NotConverged
    from .common import echo_json, parse_bound, speeds_option
    from .engine_cmd import write_text

    if engine.model.dof != "spatial":
        raise MountoptInputError("mount-system design (--target decouple, modal and static "
                                 "limits): needs a spatial engine (model.dof = \"spatial\")")
    ties = [parse_tie(t) for t in opts["ties"]]
    bounds = dict(parse_bound(b, engine) for b in shared["bounds"])
    free = None if shared["free"] is None else shared["free"].split(",")
    if opts["show_bounds"]:
        variables, follow, _ = mount_variables(engine, free, bounds, ties)
        click.echo(bounds_table(variables, follow))
        return
    speeds = speeds_option(shared["speed_rpm"], engine)
    spec = build_mount_spec(opts, modal, speeds, decouple=target == "decouple")
    if target == "decouple":
        if shared["constraints"]:
            raise MountoptInputError("--target decouple: periodic-metric constraints need a "
                                     "force target (e.g. --target min-mount-force)")
        res = MountDesignProblem(engine, spec, free, bounds, ties).solve()
    else:
        from ..optimize.mount_design import combined_design

        res = combined_design(engine, spec, target, shared, free, bounds, ties)
    if as_json:
        echo_json(res.to_dict())
    else:
        click.echo(format_mount_result(res))
    if not res.converged:
        raise NotConverged(f"no optimum: {res.message}; no design is reported")
    if out:
        write_text(out, engine_to_toml(res.engine_optimum), "--out")
    if plot:
        from ..plotting.mount_design import plot_mount_design

        plot_mount_design(res, plot)
