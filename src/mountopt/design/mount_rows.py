"""The requirements of a mount-system design and their rows in an NLP (docs/optimize.md
sections 8.3 and 8.6): :class:`MountSystemSpec` (decoupling, frequency window and
separation, kinetic-energy shares, torque-roll-axis alignment, static deflection and
rotation limits in load cases) and :func:`mount_system_rows`, which writes them as
scaled inequality rows on the modal variables of :mod:`mountopt.design.modal_nlp`
and the closed-form static solutions. Used by the modal/static NLP and by the periodic
design NLP (:mod:`mountopt.design.mount_design`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.design.modal_nlp import (
    ModalBaseline,
    centre_transform,
    modal_block,
    sx_solve,
)
from mountopt.errors import MountoptInputError
from mountopt.model.modes import DIRECTIONS
from mountopt.model.spatial.frame import cross, rotation
from mountopt.model.spatial.static import G0, LoadCase

#: kinds of ``MountSystemSpec.constraints``
MODAL_KINDS = ("ke", "freq", "tra_angle", "tra_force")
_SOLVE6 = sx_solve(6)

#: Plausible ranges of the requirements (docs/optimize.md section 8.3): a rigid-body
#: mode of a powertrain on mounts lies far below 1 kHz (rates <= 1e9 N/m, the schema's
#: limit, on a 100 kg body: 500 Hz); a torque roll axis force per radian up to 1e10
#: N/rad (1e9 N/m at 10 m); static torques up to 1e5 N m, accelerations up to 100 g,
#: deflections up to 1 m. Beyond them a row's square overflows or the request is a
#: typing error; every value is checked by :func:`check_mount_spec` before an NLP is
#: built.
MAX_FREQUENCY_HZ = 1000.0
MAX_TRA_FORCE = 1e10
MAX_TORQUE_NM = 1e5
MAX_ACCEL_G = 100.0
MAX_DEFLECTION_M = 1.0
MAX_ROTATION_RAD = 1.0


@dataclass
class MountSystemSpec:
    """Modal and static requirements (SI units; frequencies Hz, angles rad).

    ``constraints``: ``(kind, direction, sense, value)`` with kind ``ke`` (the
    dominant kinetic-energy share, a fraction, of the mode assigned to ``direction``),
    ``freq`` (its frequency, Hz), ``tra_angle`` (roll mode axis to torque roll axis,
    rad; direction None) or ``tra_force`` (the elastic decoupling of the torque roll
    axis: the mounts' force per radian of rotation about it through the centre of mass,
    N/rad, ``<=`` only; direction None). ``frequency_window`` (lo, hi) Hz for all six
    modes, hi None: the lowest excitation order at the lowest speed / sqrt 2. ``max_deflection``:
    limits (m) of each mount's local (u, v, w) deflection in every load case;
    ``max_rotation`` (rad) of each block rotation component. Load cases: gravity, the
    full-torque reaction with gravity (``torque_Nm``), and ``load_cases``.
    """

    decouple: bool = False
    decouple_modes: list[str] | None = None
    frequency_window: tuple[float, float | None] | None = None
    min_separation: float | None = None
    constraints: list[tuple[str, str | None, str, float]] = field(default_factory=list)
    torque_Nm: float | None = None
    load_cases: list[LoadCase] = field(default_factory=list)
    max_deflection: tuple[float, float, float] | None = None
    max_rotation: float | None = None
    speeds_rpm: list[float] = field(default_factory=lambda: [3000.0])

    def cases(self) -> list[LoadCase]:
        """Every static load case the limits apply to."""
        out = [LoadCase("gravity", (0.0, 0.0, -1.0), 0.0)]
        if self.torque_Nm is not None:
            out.append(LoadCase("full torque", (0.0, 0.0, -1.0), float(self.torque_Nm)))
        return out + list(self.load_cases)

    @property
    def static(self) -> bool:
        return self.max_deflection is not None or self.max_rotation is not None


# -- NLP rows -------------------------------------------------------------------------
@dataclass(frozen=True)
class Row:
    """One scaled inequality row family ``expression <= 0`` (a column; the epigraph of
    ``decouple`` has one row per mode) with its report label and family; the same
    requirement is recomputed independently by :func:`check_design`."""

    label: str
    expression: ca.MX
    family: str


@dataclass
class Rows:
    """What :func:`mount_system_rows` adds to an NLP."""

    block: object
    rows: list[Row]
    decouple: ca.MX | None  # the smallest dominant share (epigraph variable)


def excitation_limit_hz(engine: Engine, speeds_rpm: list[float]) -> float:
    """Lowest excitation order at the lowest speed / sqrt 2 (Hz)."""
    from mountopt.model.excitation import lowest_excitation_order

    order = lowest_excitation_order(engine)
    return order * min(speeds_rpm) / 60.0 / math.sqrt(2)


def window_of(spec: MountSystemSpec, engine: Engine) -> tuple[float, float] | None:
    """The frequency window (Hz) with its default HI filled in; one-line error unless
    ``0 <= LO < HI <= MAX_FREQUENCY_HZ`` (finite)."""
    if spec.frequency_window is None:
        return None
    lo, hi = spec.frequency_window
    given = hi is not None
    if hi is None:
        hi = excitation_limit_hz(engine, spec.speeds_rpm)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi <= MAX_FREQUENCY_HZ):
        text = f"{lo:g}:{hi:g}" if given else f"{lo:g}"
        why = ("" if given else f" (HI: the default, the lowest excitation order at "
               f"{min(spec.speeds_rpm):g} r/min / sqrt 2 = {hi:.4g} Hz)")
        raise MountoptInputError(f"--frequency-window = {text}: need 0 <= LO < HI <= "
                                 f"{MAX_FREQUENCY_HZ:g} Hz{why}")
    return float(lo), float(hi)


def _within(value, lo: float, hi: float, lo_open: bool = True, hi_open: bool = False
            ) -> bool:
    if not (isinstance(value, int | float) and math.isfinite(value)):
        return False
    above = value > lo if lo_open else value >= lo
    below = value < hi if hi_open else value <= hi
    return above and below


def check_mount_spec(spec: MountSystemSpec, engine: Engine) -> None:
    """One-line :class:`MountoptInputError` (naming the option and the value) unless
    every requirement of ``spec`` is finite, inside its plausible range (the ``MAX_*``
    constants) and possible: a window with LO < HI, six modes at least
    ``min_separation`` apart inside it, a share in (0, 1], an angle in (0, 90) deg, one
    name per load case. Called before any NLP is built (also by the CLI, right after
    parsing)."""
    window = window_of(spec, engine)
    sep = spec.min_separation
    if sep is not None:
        if not _within(sep, 0.0, MAX_FREQUENCY_HZ):
            raise MountoptInputError(f"--min-separation = {sep!r}: a finite number > 0 and "
                                     f"<= {MAX_FREQUENCY_HZ:g} Hz")
        if window is not None and 5 * sep > window[1] - window[0]:
            raise MountoptInputError(
                f"--min-separation = {sep:g}: six modes {sep:g} Hz apart span "
                f"{5 * sep:g} Hz, more than the --frequency-window {window[0]:g} .. "
                f"{window[1]:.4g} Hz allows")
    for kind, d, sense, value in spec.constraints:
        text = (f"{kind}:{d}{sense}{value:g}" if d is not None else
                f"{kind}{sense}{value:g}")
        if kind not in MODAL_KINDS or sense not in ("<=", ">="):
            raise MountoptInputError(f"--constraint = {text}: must be ke:DIR>=F, "
                                     "freq:DIR<=HZ, tra_angle<=Xdeg or tra_force<=N_PER_RAD")
        if kind == "ke" and not (_within(value, 0.0, 1.0) and (sense == ">=" or value < 1)):
            raise MountoptInputError(f"--constraint = {text}: a kinetic-energy share is a "
                                     "fraction in (0, 1] (>=) or (0, 1) (<=)")
        if kind == "freq" and not _within(value, 0.0, MAX_FREQUENCY_HZ):
            raise MountoptInputError(f"--constraint = {text}: a frequency limit is a finite "
                                     f"number > 0 and <= {MAX_FREQUENCY_HZ:g} Hz")
        if kind == "tra_angle" and not _within(value, 0.0, math.pi / 2, hi_open=True):
            raise MountoptInputError(f"--constraint = {kind}{sense}"
                                     f"{math.degrees(value):g}deg: the angle must be in "
                                     "(0, 90) deg")
        if kind == "tra_force" and not (sense == "<=" and _within(value, 0.0, MAX_TRA_FORCE,
                                                                  lo_open=False)):
            raise MountoptInputError(f"--constraint = {text}: tra_force<=F with F a finite "
                                     f"number >= 0 and <= {MAX_TRA_FORCE:g} N/rad")
    if spec.torque_Nm is not None and not _within(spec.torque_Nm, -MAX_TORQUE_NM,
                                                  MAX_TORQUE_NM, lo_open=False):
        raise MountoptInputError(f"--torque = {spec.torque_Nm!r}: a finite number >= "
                                 f"{-MAX_TORQUE_NM:g} and <= {MAX_TORQUE_NM:g} N m")
    names = ["gravity"] + (["full torque"] if spec.torque_Nm is not None else [])
    for case in spec.load_cases:
        if case.name in names:
            raise MountoptInputError(f"--load-case {case.name}=...: the name {case.name!r} "
                                     "is taken (" + ", ".join(names) + "); one name per "
                                     "load case")
        names.append(case.name)
        if not all(_within(a, -MAX_ACCEL_G, MAX_ACCEL_G, lo_open=False)
                   for a in case.accel_g) or len(case.accel_g) != 3:
            raise MountoptInputError(f"--load-case {case.name}=" + ",".join(
                f"{a:g}" for a in case.accel_g) + f": three finite accelerations in g, "
                f"each within +-{MAX_ACCEL_G:g}")
    if spec.max_deflection is not None:
        lims = list(spec.max_deflection)
        if len(lims) != 3 or all(v is None for v in lims) or not all(
                v is None or _within(v, 0.0, MAX_DEFLECTION_M) for v in lims):
            raise MountoptInputError(f"--max-deflection = {lims}: limits in m, each > 0 "
                                     f"and <= {MAX_DEFLECTION_M:g} m")
    if spec.max_rotation is not None and not _within(spec.max_rotation, 0.0,
                                                     MAX_ROTATION_RAD, hi_open=True):
        raise MountoptInputError(f"--max-rotation = {spec.max_rotation!r}: must be in "
                                 f"(0, {MAX_ROTATION_RAD:g}) rad")
    if spec.decouple_modes is not None:
        if not spec.decouple_modes:
            raise MountoptInputError("--decouple-modes = '': name at least one mode ("
                                     + ", ".join(DIRECTIONS) + ")")
        for d in spec.decouple_modes:
            if d not in DIRECTIONS:
                raise MountoptInputError(f"--decouple-modes = {d!r}: one of "
                                         + ", ".join(DIRECTIONS))
        if len(set(spec.decouple_modes)) != len(spec.decouple_modes):
            raise MountoptInputError("--decouple-modes = " + ",".join(spec.decouple_modes)
                                     + ": names a mode twice")
    if (spec.load_cases or spec.torque_Nm is not None) and not spec.static:
        raise MountoptInputError("--torque/--load-case: give the limits too "
                                 "(--max-deflection, --max-rotation)")


def mount_system_rows(spec: MountSystemSpec, engine: Engine, held: ca.Function,
                      p: ca.MX, P: dict, base: ModalBaseline, extras) -> Rows:
    """Modal variables and equations (into ``extras``) and the scaled inequality rows
    of ``spec`` at the parameter vector ``p`` (``P``: engine key -> entry of ``p``)."""
    blk = modal_block(held, p, base)
    extras.x.append(blk.z)
    extras.x0.extend(float(v) for v in blk.z0)
    extras.eq.append(blk.residual)
    q = blk.q
    E, lam, f = q["energy"], q["lam"], q["freq_hz"]
    names = base.label_names
    rows: list[Row] = []
    window = window_of(spec, engine)
    if window is not None:
        lo, hi = window
        for j in range(6):
            tag = f"mode {j + 1} ({names[j]})"
            if lo > 0:
                rows.append(Row(f"frequency {tag} >= {lo:g} Hz",
                                ((2 * math.pi * lo) ** 2 - lam[j]) / (2 * math.pi * lo) ** 2,
                                "frequency window"))
            rows.append(Row(f"frequency {tag} <= {hi:.4g} Hz",
                            (lam[j] - (2 * math.pi * hi) ** 2) / (2 * math.pi * hi) ** 2,
                            "frequency window"))
    if spec.min_separation:
        sep = float(spec.min_separation)
        order = np.argsort(base.lam)
        for a, b in zip(order[:-1], order[1:], strict=True):
            rows.append(Row(f"separation mode {b + 1} ({names[b]}) - mode {a + 1} "
                            f"({names[a]}) >= {sep:g} Hz",
                            (sep - (f[b] - f[a])) / max(sep, 1.0), "separation"))
    for kind, direction, sense, value in spec.constraints:
        if kind == "tra_force":
            T, Ti, _, _ = centre_transform(blk.M)
            f_tra = (Ti.T @ blk.K @ Ti)[0:3, 3:6] @ q["tra"]
            scale = max(value, 1.0) ** 2
            rows.append(Row(f"tra_force <= {value:g} N/rad", (ca.sumsqr(f_tra) - value**2)
                            / scale, "torque roll axis"))
            continue
        if kind == "tra_angle":
            c = math.cos(value)
            axis, tra = q["roll_axis"], q["tra"]
            # cos^2 form: smooth where the angle is zero (arccos is not).
            g = c**2 * ca.sumsqr(axis) - ca.dot(axis, tra) ** 2
            if sense == ">=":
                g = -g
            rows.append(Row(f"tra_angle {sense} {math.degrees(value):g} deg",
                            g / ca.DM(float(np.sum(base.phi[3:, base.roll] ** 2))),
                            "torque roll axis"))
            continue
        j = base.mode_of(direction)
        if kind == "ke":
            expr, scale = E[DIRECTIONS.index(direction), j], 1.0
            text = f"ke:{direction} {sense} {value:g}"
        else:
            expr, scale = f[j], max(abs(value), 1.0)
            text = f"freq:{direction} {sense} {value:g} Hz"
        g = (expr - value) if sense == "<=" else (value - expr)
        rows.append(Row(text, g / scale, "modal"))
    decouple = None
    if spec.decouple:
        modes = [base.mode_of(d) for d in (spec.decouple_modes or names)]
        shares = [E[base.labels[j], j] for j in modes]
        t = extras.variable("decouple", float(min(base.energy[base.labels[j], j]
                                                  for j in modes)))
        rows.append(Row("decouple epigraph", ca.vertcat(*[t - s for s in shares]),
                        "decouple"))
        decouple = t
    if spec.static:
        rows += _static_rows(spec, engine, blk, P)
    return Rows(blk, rows, decouple)


def _static_rows(spec: MountSystemSpec, engine: Engine, blk, P: dict) -> list[Row]:
    """Mount deflections (local u, v, w) and block rotations in every load case:
    ``K q = (F, c x F - T e_x)`` as in :mod:`mountopt.model.spatial.static`."""
    _, _, m, c = centre_transform(blk.M)
    rows = []
    for case in spec.cases():
        F = m * G0 * ca.DM(list(case.accel_g))
        load = ca.vertcat(F, cross(c, F) - case.torque_Nm * ca.DM([1.0, 0.0, 0.0]))
        qs = _SOLVE6(blk.K, load)
        t, rho = qs[0:3], qs[3:6]
        if spec.max_rotation is not None:
            lim = spec.max_rotation
            for i, a in enumerate(("rx", "ry", "rz")):
                rows.append(Row(f"static {a} <= {lim:g} rad ({case.name})",
                                (rho[i] ** 2 - lim**2) / lim**2, "static"))
        if spec.max_deflection is not None:
            for mt in engine.mount:
                pre = f"mount.{mt.name}."
                r = ca.vertcat(*[P[pre + a] for a in "xyz"])
                A = rotation(*[P[pre + f"r{a}"] for a in "xyz"])
                d = A.T @ (t + cross(rho, r))
                for i, (a, lim) in enumerate(zip("uvw", spec.max_deflection, strict=True)):
                    if lim is None:
                        continue
                    rows.append(Row(f"static deflection {mt.name} {a} <= {lim * 1e3:g} mm "
                                    f"({case.name})", (d[i] ** 2 - lim**2) / lim**2, "static"))
    return rows


def check_labels(spec: MountSystemSpec, base) -> None:
    for d in (spec.decouple_modes or []):
        if d not in DIRECTIONS:
            raise MountoptInputError(f"--decouple-modes {d}: one of {', '.join(DIRECTIONS)}")
    for kind, d, _, _ in spec.constraints:
        if kind not in ("tra_angle", "tra_force") and d not in DIRECTIONS:
            raise MountoptInputError(f"--constraint {kind}:{d}: the mode label must be one "
                                     f"of {', '.join(DIRECTIONS)}")


# -- inside the periodic design NLP -----------------------------------------------------
def design_problem_rows(problem, p: ca.MX, extras) -> list:
    """The rows of ``problem.spec.mount_system`` as
    ``(label, expression, family)`` rows of a :class:`~mountopt.design.problem.
    DesignProblem` (its modes and load cases at the nominal design ``p``); kept on the
    problem as ``mount_parts`` and ``mount_base``."""
    from mountopt.design.modal_nlp import baseline_modes

    spec: MountSystemSpec = problem.spec.mount_system
    model = problem.model
    if not problem.engine.parts.body.six_dof:
        raise MountoptInputError("modal and static mount-system limits: need a spatial "
                                 "engine (model.dof = \"spatial\")")
    check_mount_spec(spec, problem.engine)
    M0, _, K0 = (np.array(a) for a in model.held(0.0, model.p0))
    base = baseline_modes(M0, K0)
    check_labels(spec, base)
    P = {k: p[i] for i, k in enumerate(model.param_keys)}
    offset = len(extras.x0)  # where the mode variables start in the auxiliaries
    parts = mount_system_rows(spec, problem.engine, model.held, p, P, base, extras)
    problem.mount_parts, problem.mount_base, problem.mount_offset = parts, base, offset
    if parts.decouple is not None:
        raise MountoptInputError("--target decouple: with a force target give the shares as "
                                 "constraints (--constraint ke:DIR>=F)")
    return [(r.label, r.expression, r.family) for r in parts.rows]
