"""Mount models with internal states: Kelvin-Voigt, generalised Maxwell, hydraulic.

One mount direction sees the deflection ``x`` (m) and its rate ``v`` (m/s) of its block
point along its axis. A model is a small linear (or, with the decoupler, mildly
nonlinear) system with internal states ``z``; it gives

* ``rhs(x, v, z, par) -> z'``: the internal states' right-hand side;
* ``force(x, v, z, par) -> F``: the force the mount exerts **resisting** the
  deflection (N); the force of the mount on the block is ``-F``, as the planar
  ``F_A = -k y_A - c y_A'``;
* ``stiffness(omega, par) -> K(i omega)``: the closed-form complex dynamic stiffness of
  the model linearised about rest (N/m); ``|K|`` is the datasheet's dynamic stiffness,
  ``arg K`` its loss angle;

all pure CasADi (symbolic or numeric) expressions of the arguments; ``par`` maps the
model's parameter names (:meth:`MountModel.parameter_names`) to values or symbols.
Equations and sources: docs/model.md section 14.

Every model has the main rubber spring ``k`` and a parallel viscous damper ``c``: the
Kelvin-Voigt model is only that, ``F = k x + c v`` (no states). The others add a part
``F_extra(x, z)``:

* ``maxwell`` (generalised Maxwell / Prony series, n = 1..5 branches): branch i a
  spring ``k_i`` in series with a dashpot ``k_i tau_i``; state ``u_i`` the dashpot's
  displacement, ``u_i' = (x - u_i) / tau_i``, ``F_extra = sum k_i (x - u_i)``;
  ``K = k + i omega c + sum k_i i omega tau_i / (1 + i omega tau_i)``.
* ``hydraulic`` (lumped fluid model: Singh, Kim & Ravindra 1992; Kim & Singh 1995;
  Geisberger, Khajepour & Golnaraghi 2002): piston area ``A_p``, upper and lower
  chamber compliances ``C_1, C_2`` (m^5/N), inertia track inertance ``I_i`` (kg/m^4)
  and resistance ``R_i`` (N s/m^5), optionally a decoupler (inertance ``I_d``,
  resistance ``R_d``, free volume travel ``g`` (m^3) beyond which it closes with
  stiffness ``k_d`` (Pa/m^3), the dead zone smoothed like the dry friction). States:
  the volumes pushed through track and decoupler and their flows, written as
  equivalent piston displacements ``y = V / A_p`` (m) and rates ``w = Q / A_p`` (m/s)
  so that they scale like the mount's deflection.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

Expr = ca.SX | ca.MX | ca.DM | float

MODELS = ("kelvin-voigt", "maxwell", "hydraulic")
MAX_BRANCHES = 5
#: Hydraulic parameters (name, unit, meaning) beyond the main rubber's k and c.
HYDRAULIC_PARAMETERS = (
    ("piston_area", "m^2", "effective piston (pumping) area A_p"),
    ("compliance_upper", "m^5/N", "upper (pumping) chamber compliance C_1"),
    ("compliance_lower", "m^5/N", "lower (bellows) chamber compliance C_2"),
    ("track_inertance", "kg/m^4", "inertia track fluid inertance I_i"),
    ("track_resistance", "N s/m^5", "inertia track flow resistance R_i"),
)
DECOUPLER_PARAMETERS = (
    ("decoupler_inertance", "kg/m^4", "decoupler fluid inertance I_d"),
    ("decoupler_resistance", "N s/m^5", "decoupler flow resistance R_d"),
    ("decoupler_gap", "m^3", "decoupler free volume travel g (each way) before it closes"),
    ("decoupler_stiffness", "Pa/m^3", "decoupler stiffness once closed k_d"),
)


def branch_parameters(n: int) -> tuple[tuple[str, str, str], ...]:
    """(name, unit, meaning) of the Maxwell branches 1..n."""
    out = []
    for i in range(1, n + 1):
        out.append((f"k{i}", "N/m", f"Maxwell branch {i} spring rate k_{i}"))
        out.append((f"tau{i}", "s", f"Maxwell branch {i} relaxation time tau_{i}"))
    return tuple(out)

#: Smoothing of the decoupler's dead zone: |s -/+ g| ~ sqrt((s -/+ g)^2 + (eps g)^2),
#: eps as the dry friction's (docs/model.md section 14.3).
GAP_SMOOTHING = 1e-3


def smooth_dead_zone(s: Expr, gap: Expr, eps: float = GAP_SMOOTHING) -> Expr:
    """``s - clip(s, -g, g)`` with the kinks rounded: ``s + (|s-g| - |s+g|)/2``,
    ``|a| ~ sqrt(a^2 + (eps g)^2)`` (exact as eps -> 0; ~0 inside the free gap).

    Written without the cancellation of the plain form (inside the gap the two roots
    are ~g each and their difference, ~eps^2 s, would be lost to rounding, which the
    closing stiffness k_d ~ 1e13 Pa/m^3 then amplifies into the residual): ``dz = s D /
    (r_1 + r_2)`` with ``D = r_1 + r_2 - 2 g`` summed from cancellation-free parts."""
    d2 = (eps * gap) ** 2
    a = ca.fabs(s)
    r1 = ca.sqrt((a - gap) ** 2 + d2)
    r2 = ca.sqrt((a + gap) ** 2 + d2)
    # r1 - (g - a): inside the gap d^2 / (r1 + g - a), outside r1 + (a - g).
    part1 = ca.if_else(a < gap, d2 / (r1 + gap - a), r1 + a - gap)
    D = part1 + d2 / (r2 + gap + a)
    return s * D / (r1 + r2)


@dataclass(frozen=True)
class MountModel:
    """One mount direction's model: ``kind`` (:data:`MODELS`), the number of Maxwell
    branches, whether a hydraulic mount has a decoupler."""

    kind: str = "kelvin-voigt"
    n_branches: int = 0
    decoupler: bool = False

    def __post_init__(self):
        if self.kind not in MODELS:
            raise ValueError(f"mount model {self.kind!r}: one of {MODELS}")
        if self.kind == "maxwell" and not 1 <= self.n_branches <= MAX_BRANCHES:
            raise ValueError(f"maxwell: {self.n_branches} branches, 1..{MAX_BRANCHES}")

    @property
    def label(self) -> str:
        if self.kind == "maxwell":
            return f"maxwell:{self.n_branches}"
        if self.kind == "hydraulic" and self.decoupler:
            return "hydraulic+decoupler"
        return self.kind

    # -- layout ---------------------------------------------------------------------
    def parameter_specs(self) -> tuple[tuple[str, str, str], ...]:
        """(name, unit, meaning) of every parameter, in order."""
        base = (("k", "N/m", "main rubber spring rate k"),
                ("c", "N s/m", "main rubber viscous damping c"))
        if self.kind == "maxwell":
            return base + branch_parameters(self.n_branches)
        if self.kind == "hydraulic":
            return base + HYDRAULIC_PARAMETERS + (DECOUPLER_PARAMETERS if self.decoupler
                                                  else ())
        return base

    def parameter_names(self) -> list[str]:
        return [s[0] for s in self.parameter_specs()]

    def state_names(self) -> list[str]:
        """Internal states: Maxwell ``u_i`` (m); hydraulic ``y_track`` (m), ``w_track``
        (m/s)[, ``y_decoupler``, ``w_decoupler``]."""
        if self.kind == "maxwell":
            return [f"u{i}" for i in range(1, self.n_branches + 1)]
        if self.kind == "hydraulic":
            names = ["y_track", "w_track"]
            return names + (["y_decoupler", "w_decoupler"] if self.decoupler else [])
        return []

    def state_units(self) -> list[str]:
        return ["m/s" if n.startswith("w_") else "m" for n in self.state_names()]

    @property
    def n_states(self) -> int:
        return len(self.state_names())

    # -- dynamics ---------------------------------------------------------------------
    def _pressures(self, x: Expr, z, par: Mapping) -> tuple[Expr, Expr]:
        """Upper and lower chamber pressures (Pa, gauge) of the hydraulic model."""
        A = par["piston_area"]
        moved = z[0] + (z[2] if self.decoupler else 0)
        return A * (x - moved) / par["compliance_upper"], A * moved / par["compliance_lower"]

    def extra_force(self, x: Expr, z, par: Mapping) -> Expr:
        """``F - k x - c v``: the part of the resisting force (N) the states carry."""
        if self.kind == "maxwell":
            return sum(par[f"k{i + 1}"] * (x - z[i]) for i in range(self.n_branches))
        if self.kind == "hydraulic":
            p1, _ = self._pressures(x, z, par)
            return par["piston_area"] * p1
        return 0

    def force(self, x: Expr, v: Expr, z, par: Mapping) -> Expr:
        """Force (N) resisting the deflection; the force on the block is ``-F``."""
        return par["k"] * x + par["c"] * v + self.extra_force(x, z, par)

    def rhs(self, x: Expr, v: Expr, z, par: Mapping) -> list:
        """``z'`` as a list of expressions (empty for Kelvin-Voigt)."""
        if self.kind == "maxwell":
            return [(x - z[i]) / par[f"tau{i + 1}"] for i in range(self.n_branches)]
        if self.kind == "hydraulic":
            A = par["piston_area"]
            p1, p2 = self._pressures(x, z, par)
            # I Q' + R Q = p1 - p2 for the track (and the decoupler), Q = A w.
            out = [z[1], (p1 - p2 - par["track_resistance"] * A * z[1])
                   / (par["track_inertance"] * A)]
            if self.decoupler:
                closing = par["decoupler_stiffness"] * smooth_dead_zone(
                    A * z[2], par["decoupler_gap"])
                out += [z[3], (p1 - p2 - closing - par["decoupler_resistance"] * A * z[3])
                        / (par["decoupler_inertance"] * A)]
            return out
        return []

    def stored_energy(self, x: Expr, z, par: Mapping) -> Expr:
        """Energy (J) stored in the mount (springs, chambers, fluid inertia)."""
        E = 0.5 * par["k"] * x**2
        if self.kind == "maxwell":
            E += sum(0.5 * par[f"k{i + 1}"] * (x - z[i]) ** 2 for i in range(self.n_branches))
        elif self.kind == "hydraulic":
            A = par["piston_area"]
            p1, p2 = self._pressures(x, z, par)
            E += 0.5 * par["compliance_upper"] * p1**2 + 0.5 * par["compliance_lower"] * p2**2
            E += 0.5 * par["track_inertance"] * (A * z[1]) ** 2
            if self.decoupler:
                E += 0.5 * par["decoupler_inertance"] * (A * z[3]) ** 2
                E += par["decoupler_stiffness"] * _dead_zone_potential(A * z[2],
                                                                       par["decoupler_gap"])
        return E

    def dissipation(self, x: Expr, v: Expr, z, par: Mapping) -> Expr:
        """Power (W) dissipated, >= 0: ``dE/dt = F v - dissipation``."""
        P = par["c"] * v**2
        if self.kind == "maxwell":
            P += sum(par[f"k{i + 1}"] * par[f"tau{i + 1}"]
                     * ((x - z[i]) / par[f"tau{i + 1}"]) ** 2 for i in range(self.n_branches))
        elif self.kind == "hydraulic":
            A = par["piston_area"]
            P += par["track_resistance"] * (A * z[1]) ** 2
            if self.decoupler:
                P += par["decoupler_resistance"] * (A * z[3]) ** 2
        return P

    def static_extra_stiffness(self, par: Mapping) -> Expr:
        """``K(0) - k`` (N/m): what the states add to the static rate (Maxwell: 0, the
        branches relax; hydraulic: both chambers in series, ``A_p^2 / (C_1 + C_2)``;
        the decoupler, free at rest, moves no static load)."""
        if self.kind == "hydraulic":
            return par["piston_area"] ** 2 / (par["compliance_upper"] + par["compliance_lower"])
        return 0

    # -- closed form --------------------------------------------------------------------
    def stiffness(self, omega, par: Mapping) -> np.ndarray:
        """Complex dynamic stiffness ``K(i omega)`` (N/m) at angular frequencies
        ``omega`` (rad/s), numbers: the closed forms of docs/model.md section 14.

        The decoupler enters linearised about rest: its closing stiffness with the
        slope of the smoothed dead zone at zero."""
        w = np.asarray(omega)  # complex omega: K at s = i omega off the axis
        s = 1j * w
        p = {k: float(par[k]) for k in self.parameter_names()}
        K = p["k"] + s * p["c"]
        if self.kind == "maxwell":
            for i in range(1, self.n_branches + 1):
                K = K + p[f"k{i}"] * s * p[f"tau{i}"] / (1 + s * p[f"tau{i}"])
        elif self.kind == "hydraulic":
            # Fluid path: C_1 in parallel with (track || decoupler) in series with C_2.
            Y = 1 / (p["track_inertance"] * s + p["track_resistance"])
            if self.decoupler:
                slope = 1 - 1 / np.sqrt(1 + GAP_SMOOTHING**2)
                Y = Y + 1 / (p["decoupler_inertance"] * s + p["decoupler_resistance"]
                             + p["decoupler_stiffness"] * slope / s)
            sZ = s / Y + 1 / p["compliance_lower"]
            K = K + p["piston_area"] ** 2 / (p["compliance_upper"] + 1 / sZ)
        return K


def _dead_zone_potential(s: Expr, gap: Expr, eps: float = GAP_SMOOTHING) -> Expr:
    """An antiderivative of :func:`smooth_dead_zone` in ``s``, zero at ``s = 0``
    (``int sqrt(a^2 + d^2) da = (a r + d^2 asinh(a/d)) / 2``)."""
    d2 = (eps * gap) ** 2
    d = eps * gap

    def F(a):
        return 0.5 * (a * ca.sqrt(a**2 + d2) + d2 * ca.asinh(a / d))

    return 0.5 * s**2 + 0.5 * (F(s - gap) - F(s + gap)) - 0.5 * (F(-gap) - F(gap))


def loss_angle_deg(K: np.ndarray) -> np.ndarray:
    """Loss angle ``arg K`` (deg) of a dynamic stiffness."""
    return np.degrees(np.angle(K))


def hydraulic_loss_peak(par: Mapping) -> float:
    """Angular frequency (rad/s) of the hydraulic model's loss-angle peak, closed form,
    for ``c = 0`` and no decoupler (docs/model.md section 14.3).

    ``K = (alpha / C_1) (I s^2 + R s + b_N) / (I s^2 + R s + b_D)`` with
    ``alpha = k C_1 + A_p^2``, ``b_N = 1/C_2 + k/alpha``, ``b_D = 1/C_2 + 1/C_1``;
    ``tan(delta) = R w (b_D - b_N) / ((b_N - I w^2)(b_D - I w^2) + R^2 w^2)`` peaks
    where ``3 I^2 w^4 - B w^2 - b_N b_D = 0``, ``B = I (b_N + b_D) - R^2``.
    """
    k, A = float(par["k"]), float(par["piston_area"])
    C1, C2 = float(par["compliance_upper"]), float(par["compliance_lower"])
    I, R = float(par["track_inertance"]), float(par["track_resistance"])
    alpha = k * C1 + A**2
    bN, bD = 1 / C2 + k / alpha, 1 / C2 + 1 / C1
    B = I * (bN + bD) - R**2
    return float(np.sqrt((B + np.sqrt(B**2 + 12 * I**2 * bN * bD)) / (6 * I**2)))


def fluid_resonance(par: Mapping) -> float:
    """Undamped fluid resonance of the blocked mount (rad/s): the track's column on the
    two chambers in series, ``sqrt((1/C_1 + 1/C_2) / I_i)`` (R_i = 0, k = 0)."""
    return float(np.sqrt((1 / float(par["compliance_upper"])
                          + 1 / float(par["compliance_lower"])) / float(par["track_inertance"])))


def parse_model(text: str) -> MountModel:
    """``"kelvin-voigt"``, ``"maxwell:N"`` (N = 1..5), ``"hydraulic"`` or
    ``"hydraulic+decoupler"`` -> :class:`MountModel` (ValueError otherwise)."""
    if text == "kelvin-voigt":
        return MountModel()
    if text == "hydraulic":
        return MountModel("hydraulic")
    if text == "hydraulic+decoupler":
        return MountModel("hydraulic", decoupler=True)
    if text.startswith("maxwell:"):
        n = text.split(":", 1)[1]
        if n.isdigit() and 1 <= int(n) <= MAX_BRANCHES:
            return MountModel("maxwell", int(n))
    raise ValueError(f"{text!r}: kelvin-voigt, maxwell:N (N = 1..{MAX_BRANCHES}), "
                     "hydraulic or hydraulic+decoupler")
