"""The numbers printed in docs/model.md, recomputed.

docs/model.md carries five generated tables between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` (written by ``python docs/model_numbers.py --update``). Each test
recomputes one table and compares it with the printed text; when the model changes on
purpose, regenerate the page.

Tolerance of a printed number: the page rounds to 4 (overall effect, frequencies) or 3
(difference terms) significant digits, so a correct regeneration differs from the printed
value by at most half a unit in the last printed digit (read off the printed string,
which is conservative when %g drops trailing zeros). The computation is deterministic:
same collocation mesh (120 intervals, Radau 3) as the page, Newton to 1e-10 on the scaled
residual, sparse LU; it reproduces itself to about 1e-10 relative, covered by a 1e-9
relative slack. So any change of the model or solver that moves a printed number by more
than a rounding unit (0.05 % for four digits) fails here.

The periodic solutions, the difference terms, the attribution variants and the code's
linearisation come from ``docs/model_numbers.py`` (the only place they are defined); the
metrics, the closed-form frequencies and the momentum bound are computed here, and the
script's identity checks (its derivation against the code) are asserted as well.
"""

from __future__ import annotations

import importlib.util
import re
from decimal import Decimal
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"
STALE = "docs/model.md is stale: regenerate with `python docs/model_numbers.py --update`"
UNIT_SCALE = {"N m": 1.0, "N": 1.0, "W": 1.0, "%": 100.0, "mrad": 1e3, "um": 1e6}


def _load_numbers_module():
    spec = importlib.util.spec_from_file_location("model_numbers",
                                                  ROOT / "docs" / "model_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


NUM = _load_numbers_module()


# -- reading the page ----------------------------------------------------------------------
def block_text(name: str) -> str:
    m = re.search(rf"<!-- {name}:begin -->\n(.*?)<!-- {name}:end -->", DOC.read_text(), re.S)
    assert m, f"docs/model.md: no <!-- {name}:begin/end --> block"
    return m.group(1)


def table(name: str) -> list[list[str]]:
    """Body rows of the markdown table in block ``name``, as stripped cells."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in block_text(name).splitlines()
            if line.startswith("|") and not line.startswith("|---")]
    assert rows, f"block {name}: no table"
    return rows[1:]


def check(cell: str, value: float, what: str) -> None:
    """``value`` agrees with the printed number in ``cell`` to its rounding."""
    token = cell.split()[0]
    printed = Decimal(token)
    half = 0.5 * 10.0 ** printed.as_tuple().exponent
    printed = float(printed)
    assert abs(value - printed) <= half * (1 + 1e-9) + 1e-9 * abs(printed), (
        f"{what}: printed {cell!r}, computed {value:.7g}. {STALE}")


# -- recomputation -------------------------------------------------------------------------
@cache
def metrics(form: str) -> dict:
    """Metrics of the periodic solution at 3000 r/min, default collocation solver.

    The solution is the generating script's (built with the public API:
    ``build_model``, ``CollocationSolver`` defaults, ``OperatingPoint.from_rpm``), solved
    once for all tests; checked here to be that operating point.
    """
    model, sol = NUM.periodic(form)
    assert model.engine.model.formulation == form
    from mountopt.solvers.periodic import collocation as col

    assert isinstance(sol.settings, dict) and sol.settings == {
        "n_intervals": col.DEFAULT_INTERVALS, "degree": col.DEFAULT_DEGREE,
        "scheme": col.DEFAULT_SCHEME, "tol": 1e-10,
        "samples_per_interval": col.DEFAULT_SAMPLES_PER_INTERVAL}
    assert sol.converged and sol.mean_speed == pytest.approx(3000.0 * np.pi / 30, rel=1e-12)
    return compute_metrics(sol, spectra=False)


@cache
def differences():
    return NUM.differences()


# -- 1. overall effect ---------------------------------------------------------------------
@pytest.mark.slow
def test_overall_effect_numbers():
    rows = table("numbers")
    keys = [r[1].strip("`") for r in rows]
    assert keys == [k for k, *_ in NUM.OVERALL], "rows of the numbers table changed. " + STALE
    m = {f: metrics(f) for f in ("paper", "consistent")}
    for label, key_cell, unit, p_cell, c_cell, rel_cell in rows:
        key, scale = key_cell.strip("`"), UNIT_SCALE[unit]
        p, c = m["paper"][key] * scale, m["consistent"][key] * scale
        for form, cell, v in (("paper", p_cell, p), ("consistent", c_cell, c)):
            if cell == "0":  # vanishes by momentum conservation: see the next test
                ref = m[form][NUM.ZERO_IN_CONSISTENT[key]]
                assert abs(m[form][key]) < NUM.MOMENTUM_TOL * abs(ref), (form, key)
            else:
                check(cell, v, f"{label} ({form})")
        if rel_cell != "n/a":
            check(rel_cell, 100 * (c - p) / abs(p), f"{label} (consistent vs paper)")


# -- 2. momentum conservation --------------------------------------------------------------
@pytest.mark.slow
def test_momentum_conservation():
    """Mean transmitted force: zero for the consistent formulation, not for the paper's.

    F_A + F_B are the only external vertical forces (gravity ignored), so
    F_A + F_B = dp_y/dt for the whole engine's vertical momentum p_y, and over a periodic
    steady state its time mean vanishes exactly. Numerically the mean is the collocation
    quadrature (in crank angle, dt = dtheta / theta') of dp_y/dt at the collocation
    points, where the collocation equations make it the exact derivative of p_y along the
    collocation polynomials: what is left is the quadrature error of a smooth integrand
    over a full period and the Newton residual (1e-10 on the scaled states). Measured:
    3e-11 of the transmitted force amplitude. The bound 1e-6 of the amplitude (~1e-4 N)
    keeps four orders of headroom and is still five orders below the paper's ~41 N.
    """
    cons, pap = metrics("consistent"), metrics("paper")
    tol = NUM.MOMENTUM_TOL * cons["transmitted_force_amplitude_N"]
    assert abs(cons["transmitted_force_mean_N"]) < tol
    # mean(F_A + F_B) = -2k mean(y) - 2c mean(y'), mean(y') = 0 by periodicity.
    assert abs(cons["bounce_mean_m"]) < tol / (2 * load_engine().mounts.k)
    # The paper formulation does not conserve momentum ...
    assert abs(pap["transmitted_force_mean_N"]) > 1e5 * tol
    # ... and its mean is exactly that of its momentum-breaking terms B1, B3, B4
    # (docs/model.md, section 6): the rest of the exact vertical equation is a time
    # derivative.
    dec = NUM.momentum_decomposition()
    assert dec["transmitted_force_mean_N"] == pytest.approx(
        pap["transmitted_force_mean_N"], rel=1e-12)
    broken = dec["B1"] + dec["B3"] + dec["B4"]
    assert abs(pap["transmitted_force_mean_N"] + broken) < tol


# -- 3. natural frequencies ----------------------------------------------------------------
def closed_forms() -> dict:
    """Crank-held (and, consistent roll, crank-free) natural frequencies (Hz), theta = 0."""
    e = load_engine()
    k, D = e.mounts.k, e.mounts.spacing
    R, l = e.geometry.crank_radius, e.geometry.conrod_length
    I_C, I_CR, I_B = (e.masses.block_roll_inertia, e.masses.crank_flywheel_inertia,
                      e.masses.conrod_inertia)
    m_e, m_p = e.masses.block_mass, e.masses.reciprocating
    K_C = 2 * k * (D / 2) ** 2
    # m_e and I_CR include the counterweights (Table 2 as the paper states it).
    I_held = I_C + I_CR + 2 * m_p * (R + l) ** 2 + 2 * I_B
    J = I_CR
    I_free = I_held - (J - 2 * I_B * R / l) ** 2 / (J + 2 * I_B * (R / l) ** 2)

    def hz(w2):
        return np.sqrt(w2) / (2 * np.pi)

    return {
        ("paper", "roll"): (hz(K_C / I_C), hz(K_C / I_C)),
        ("paper", "bounce"): (hz(2 * k / (m_e + 2 * m_p)),) * 2,
        ("consistent", "roll"): (hz(K_C / I_held), hz(K_C / I_free)),
        ("consistent", "bounce"): (hz(2 * k / (m_e + 2 * m_p)),) * 2,
    }


def test_natural_frequencies():
    closed = closed_forms()
    rows = table("frequencies")
    assert {(r[0], r[1]) for r in rows} == set(closed), STALE
    for form in ("paper", "consistent"):
        # The code's linearisation (mass and stiffness matrices of paper.equations /
        # consistent.equations at rest) against the closed forms: exact up to round-off
        # of a 2x2 / 3x3 eigenproblem, 1e-9 relative.
        held = NUM.linearised_frequencies(form, held=True)
        free = NUM.linearised_frequencies(form, held=False)
        for i, mode in enumerate(("roll", "bounce")):
            assert held[i] == pytest.approx(closed[(form, mode)][0], rel=1e-9), (form, mode)
            assert free[i] == pytest.approx(closed[(form, mode)][1], rel=1e-9), (form, mode)
    for form, mode, _, closed_cell, held_cell, free_cell in rows:
        what = f"{form} {mode} frequency"
        check(closed_cell, closed[(form, mode)][0], what + " (closed form)")
        check(held_cell, closed[(form, mode)][0], what + " (code, crank held)")
        check(free_cell, closed[(form, mode)][1], what + " (code, crank free)")


# -- 4. difference terms -------------------------------------------------------------------
def test_difference_terms():
    rows, info = differences()
    printed = table("differences")
    assert [r[0] for r in printed] == [r["key"] for r in rows], "term list changed. " + STALE
    for cells, r in zip(printed, rows, strict=True):
        key = r["key"]
        check(cells[5], r["amplitude"], f"{key} amplitude")
        check(cells[6], r["rms"], f"{key} RMS")
        if cells[7].split()[0] == "0":  # the mean of a time derivative: round-off only
            assert abs(r["mean"]) < NUM.ZERO_MEAN * r["amplitude"], key
        else:
            check(cells[7], r["mean"], f"{key} mean")
        check(cells[8], 100 * r["relative"], f"{key} relative")
    lead = re.findall(r"\(([^()]*)\) ([-+.e\d]+), ([-+.e\d]+) (N m|N)[;.]",
                      block_text("differences"))
    assert len(lead) == 3, "leading-term line changed. " + STALE
    for (_, amp, rms, _), eq in zip(lead, ("crank", "roll", "bounce"), strict=True):
        check(amp, info["lead_amplitude"][eq], f"leading {eq} amplitude")
        check(rms, info["lead_rms"][eq], f"leading {eq} RMS")


def test_difference_identities():
    """The derivation of docs/model.md section 6 against the code.

    Residuals relative to each equation's leading-term amplitude; all are identities
    evaluated in double precision on ~360 samples, so round-off (~1e-15) is all that may
    remain; 1e-12 leaves three orders of margin and is far below any missing physical
    term (the smallest listed term is 1e-5 of its leading term).
    """
    _, info = differences()
    checks = {k: v for k, v in info["checks"].items() if "code's side force" not in k}
    assert len(checks) == 14  # 3 per equation, 5 attribution terms
    for name, value in checks.items():
        assert value < 1e-12, f"{name}: {value:.2e}"


def test_consistent_side_force_balances_the_block():
    """The block's moment balance with the side force the consistent code outputs.

    Regression: the side force once omitted the big-end friction moment on the conrod
    (f_perp = -I_B alpha_r / l instead of (C_km w - I_B alpha_r) / l).
    """
    _, info = differences()
    assert info["checks"]["block roll residual with the consistent code's side force"] < 1e-12


# -- 5. attribution ------------------------------------------------------------------------
@pytest.mark.slow
def test_attribution_table():
    rows = NUM.attribution()
    printed = table("attribution")
    assert [r[0] for r in printed] == [label for label, _ in rows], STALE
    for cells, (label, m) in zip(printed, rows, strict=True):
        for cell, (key, _, scale) in zip(cells[1:], NUM.ATTRIBUTION_KEYS, strict=True):
            if cell == "0":
                assert NUM.is_zero(m, key), (label, key)
            else:
                check(cell, m[key] * scale, f"{label}: {key}")
    # The variants converge to the paper's solution when nothing is added.
    assert rows[0][1]["roll_amplitude_rad"] == metrics("paper")["roll_amplitude_rad"]


# -- 6. mass split ---------------------------------------------------------------------------
def test_mass_split_table():
    """The consistent formulation with Table 2's m_e and I_CR read as including the
    counterweights (the model) against the counterweights added on top of them.

    The "on top" column is the same model with m_e + 2 m_u and I_CR + 2 m_u R_u^2
    (written out here, not taken from the script), solved like the page."""
    from mountopt.model.system import build_model
    from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

    e = load_engine(None, {"model.formulation": "consistent"})
    m_u, R_u = e.counterweights.mass, e.counterweights.radius
    on_top = {"masses.block_mass": e.masses.block_mass + 2 * m_u,
              "masses.crank_flywheel_inertia": e.masses.crank_flywheel_inertia
              + 2 * m_u * R_u**2}
    assert on_top == NUM.counterweights_on_top()
    model = build_model(load_engine(None, {"model.formulation": "consistent", **on_top}))
    sol = CollocationSolver(model).solve(OperatingPoint.from_rpm(3000.0)).require_converged()
    top, inc = compute_metrics(sol, spectra=False), metrics("consistent")
    rows = table("masssplit")
    assert [r[0] for r in rows] == [label for _, label, _ in NUM.MASS_SPLIT_KEYS], STALE
    for (label, inc_cell, top_cell, rel_cell), (key, _, scale) in zip(
            rows, NUM.MASS_SPLIT_KEYS, strict=True):
        a, b = inc[key] * scale, top[key] * scale
        check(inc_cell, a, f"{label} (included)")
        check(top_cell, b, f"{label} (on top)")
        check(rel_cell, 100 * (a - b) / abs(b), f"{label} (included vs on top)")
