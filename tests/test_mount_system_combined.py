"""Combined mount-system design (issue 14, "What must be shown"): the transmitted
force at the periodic steady state with a frequency window and static deflection
limits in one NLP, two variables. The optimum

* satisfies every constraint when re-checked by independent calls: ``mountopt
  modes`` and ``mountopt static`` on the written engine file, and a periodic solve
  of the optimum (the library call of ``mountopt periodic``) for the force;
* is at least as good as the best feasible point of a brute-force 7 x 7 grid.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modes import engine_modes
from mountopt.model.spatial.static import LoadCase, static_cases
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

KEYS = ("mount.engine.k_w", "mount.transmission.k_w")
LO, HI = 1.0e5, 5.0e5
WINDOW, MAX_W = (5.0, 12.0), 4.0e-3
METRIC = "transmitted_force_vector_amplitude_N"
ARGS = ["optimize", "--engine", "inline4-transverse", "--target", f"min:{METRIC}",
        "--free", ",".join(KEYS), *[a for k in KEYS for a in ("--bound", f"{k}={LO}:{HI}")],
        "--speed-rpm", "3000", "--intervals", "12", "--frequency-window", "5:12",
        "--max-deflection", "w=4mm", "--max-fluctuation", "none", "--no-isolation",
        "--damping-ratio", "none", "--max-static-roll", "none", "--max-static-bounce",
        "none"]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("combined") / "opt.toml"
    res = CliRunner().invoke(main, [*ARGS, "--json", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(res.output), out


def _feasible(engine) -> bool:
    """The request's limits from `mountopt modes` and `mountopt static` alone."""
    f = engine_modes(engine).frequencies_hz
    st = static_cases(engine, [LoadCase("gravity")])[0]
    w = max(abs(d["deflection_local_m"][2]) for d in st.mounts.values())
    return bool(np.all(f >= WINDOW[0]) and np.all(f <= WINDOW[1]) and w <= MAX_W)


def test_optimum_rechecked_by_independent_calls(solved, tmp_path):
    d, out = solved
    assert d["converged"] and all(c["satisfied"] for c in d["check"])
    modes = CliRunner().invoke(main, ["modes", "--engine", str(out), "--json"])
    static = CliRunner().invoke(main, ["static", "--engine", str(out), "--json"])
    assert modes.exit_code == 0 and static.exit_code == 0, modes.output + static.output
    f = np.array(json.loads(modes.output)["frequencies_hz"])
    # The limits hold to the NLP's tolerance (1e-8 relative on the scaled rows).
    assert np.all(f >= WINDOW[0] * (1 - 1e-7)) and np.all(f <= WINDOW[1] * (1 + 1e-7))
    sd = json.loads(static.output)
    cases = sd["cases"] if isinstance(sd, dict) and "cases" in sd else sd
    gravity = cases[0]
    w = [abs(m["deflection_local_m"][2]) for m in gravity["mounts"].values()]
    assert max(w) <= MAX_W * (1 + 1e-6)
    # The force of an independent periodic solve equals the reported optimum.
    eng = load_engine(str(out))
    model = build_model(eng)
    sol = CollocationSolver(model, n_intervals=12).solve(OperatingPoint.from_rpm(3000))
    assert sol.converged
    got = compute_metrics(sol)[METRIC]
    assert got == pytest.approx(d["periodic"]["metrics_optimum"][0][METRIC], rel=1e-7)


def test_optimum_beats_a_brute_force_grid(solved):
    d, _ = solved
    base = load_engine("inline4-transverse")
    model = build_model(base)
    solver = CollocationSolver(model, n_intervals=12)
    op = OperatingPoint.from_rpm(3000)
    warm = solver.solve(op)
    best = np.inf
    grid = np.linspace(LO, HI, 7)
    for a in grid:
        for b in grid:
            values = {KEYS[0]: a, KEYS[1]: b}
            if not _feasible(base.with_values(values)):
                continue
            sol = solver.solve(op, params=model.params(values), warm=warm)
            assert sol.converged
            best = min(best, compute_metrics(sol)[METRIC])
    opt = d["periodic"]["metrics_optimum"][0][METRIC]
    print(f"optimum {opt:.6f} N, best feasible grid point {best:.6f} N")
    assert np.isfinite(best) and opt <= best * (1 + 1e-9)
