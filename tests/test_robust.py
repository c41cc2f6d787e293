"""Tolerance studies (issue 16): Sobol' indices against a map with known indices, the
corners' worst case against explicit corner solves, identical tables from every
runner, resume after an interrupt, one-line errors for bad tolerances."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import mountopt.runs.robust.study as study
from mountopt.api import solve_periodic
from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.runs.robust import parse_groups, parse_tolerance, resolve_tolerances
from mountopt.runs.robust.study import robustness
from mountopt.runs.sweep import recorder as sweep_recorder

TOL = ["mounts.k=+-15%", "masses.block_mass=+-3%"]
METRIC = "transmitted_force_amplitude_N"


def tolset(specs=TOL, groups=()):
    return resolve_tolerances(load_engine(), [parse_tolerance(t) for t in specs],
                              parse_groups(list(groups)))


def test_sobol_indices_of_a_linear_map_match_their_closed_form(monkeypatch):
    """y = a k + b m with k, m independent and uniform: S1_i = ST_i =
    c_i^2 var_i / sum_j c_j^2 var_j. The study's own path (tolerances -> sample ->
    values -> table -> indices) with the periodic solve replaced by the map; the
    indices must match to the 95 % bootstrap interval the method reports."""
    ts = tolset()
    a, b = 1e-3, 15.0  # per N/m and per kg

    def linear_sweep(engine, vary, speeds_rpm=None, sample=None, **kw):
        k, m = (np.asarray(vary[key], float) for key in ("mounts.k", "masses.block_mass"))
        return pd.DataFrame({"point": np.arange(k.size), "mounts.k": k,
                             "masses.block_mass": m, "speed_rpm": 3000.0,
                             "converged": True, "message": "converged", "iterations": 1,
                             "solve_time_s": 0.0, METRIC: a * k + b * m})

    monkeypatch.setattr(study, "sweep", linear_sweep)
    res = robustness(ts, "sobol", 1024, seed=3)
    half = {key: ts.tolerances[key].sigma(ts.nominal[key]) for key in ts.keys}
    var = {key: (2 * half[key]) ** 2 / 12 for key in ts.keys}  # uniform on +-half
    parts = {"mounts.k": a**2 * var["mounts.k"], "masses.block_mass": b**2 *
             var["masses.block_mass"]}
    total = sum(parts.values())
    assert 0.2 < parts["mounts.k"] / total < 0.8  # both inputs matter: a real test
    for key, s in res.sobol[METRIC].items():
        exact = parts[key] / total
        assert abs(s["S1"] - exact) <= s["S1_conf"], (key, s, exact)
        assert abs(s["ST"] - exact) <= s["ST_conf"], (key, s, exact)
        assert s["S1_conf"] < 0.1  # the interval is informative at 1024 base samples
    # Statistics of the same table: mean and worst of a linear map.
    st = res.summary[METRIC]
    nominal = a * ts.nominal["mounts.k"] + b * ts.nominal["masses.block_mass"]
    assert st["nominal"] == pytest.approx(nominal, rel=1e-12)
    assert st["mean"] == pytest.approx(nominal, rel=2e-3)
    assert st["worst"] <= nominal + a * half["mounts.k"] + b * half["masses.block_mass"]


@pytest.mark.slow
def test_corners_worst_case_is_the_largest_explicit_corner_solve():
    ts = tolset()
    res = robustness(ts, "corners", None)
    assert len(res.table) == 1 + 4 and res.failed == 0
    worst = []
    for dk in (-0.15, 0.15):
        for dm in (-0.03, 0.03):
            sol = solve_periodic(speed_rpm=3000, overrides={
                "mounts.k": ts.nominal["mounts.k"] * (1 + dk),
                "masses.block_mass": ts.nominal["masses.block_mass"] * (1 + dm)})
            worst.append(compute_metrics(sol.require_converged())[METRIC])
    # Same solver, same points; warm starts differ (the sweep walks the corners in
    # sequence): agreement to the Newton tolerance, ~1e-9 relative.
    assert res.summary[METRIC]["worst"] == pytest.approx(max(worst), rel=1e-7)


def _values(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=["solve_time_s"]).sort_values("point").reset_index(drop=True)


@pytest.mark.slow
def test_serial_jobs_and_dask_give_identical_tables(tmp_path):
    ts = tolset()
    serial = robustness(ts, "lhs", 6, out=tmp_path / "a.csv").table
    jobs = robustness(ts, "lhs", 6, out=tmp_path / "b.csv", jobs=2).table
    pd.testing.assert_frame_equal(_values(serial), _values(jobs), check_exact=True)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        on_dask = robustness(ts, "lhs", 6, out=tmp_path / "c.csv", scheduler=client).table
    pd.testing.assert_frame_equal(_values(serial), _values(on_dask), check_exact=True)


@pytest.mark.slow
def test_an_interrupted_study_resumes_with_nothing_lost(tmp_path, monkeypatch):
    ts = tolset()
    reference = robustness(ts, "lhs", 6, out=tmp_path / "ref.csv").table
    out = tmp_path / "run.csv"
    original, count = sweep_recorder.FileRecorder.add, [0]

    def add_then_interrupt(self, rows, chunk_done=True):
        new = original(self, rows, chunk_done)
        count[0] += len(new)
        if count[0] >= 3:
            raise KeyboardInterrupt
        return new

    monkeypatch.setattr(sweep_recorder.FileRecorder, "add", add_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        robustness(ts, "lhs", 6, out=out)
    monkeypatch.setattr(sweep_recorder.FileRecorder, "add", original)
    assert 3 <= len(sweep_recorder.read_table(out)) < 7
    resumed = robustness(ts, "lhs", 6, out=out)
    pd.testing.assert_frame_equal(_values(resumed.table), _values(reference),
                                  check_exact=True)


@pytest.mark.parametrize("args, needle", [
    (["--tolerance", "mountz.k=+-15%"], "matches no numeric engine key"),
    (["--tolerance", "mounts.k=-15%"], "SPEC must be"),
    (["--tolerance", "mounts.k=+--15%"], "the spread must be a finite number > 0"),
    (["--tolerance", "mounts.k=+-0%"], "must be a finite number > 0"),
    (["--tolerance", "mounts.k=+-120%"], "leaves the physical range of mounts.k"),
    (["--tolerance", "mounts.k=normal:-3"], "SIGMA must be a finite number > 0"),
    (["--tolerance", "mounts.k=uniform:3e5:2e5"], "LO must be less than HI"),
    (["--tolerance", "mounts.k=uniform:-1:2e5"], "leaves the physical range"),
    (["--tolerance", "mounts.zz*=+-5%"], "matches no numeric engine key"),
    (["--tolerance", "mounts.k"], "must be KEY=SPEC"),
    (["--tolerance", "mounts.k=+-5%", "--tolerance-group", "rubber=friction.*"],
     "matches no toleranced key"),
    (["--tolerance", "mounts.k=+-5%", "--tolerance-group", "rubber"], "NAME=PATTERN"),
    (["--tolerance", "mounts.k=+-5%", "--method", "sobol", "--samples", "100"],
     "power of 2"),
    (["--tolerance", "mounts.k=+-5%", "--method", "mc"], "--method"),
    (["--tolerance", "mounts.k=+-5%", "--metrics", "force_amplitude"], "--metrics"),
    ([], "give at least one"),
])
def test_bad_tolerances_are_one_line_errors(tmp_path, args, needle):
    res = CliRunner().invoke(main, ["robust", *args, "--out", str(tmp_path / "r.csv"),
                                    "--no-progress"])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), res.stderr
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "r.csv").exists()


def test_groups_vary_their_keys_together():
    ts = tolset(["mounts.k=+-15%", "mounts.c=+-10%", "masses.block_mass=+-3%"],
                ["rubber=mounts.*"])
    assert ts.factor_names == ["rubber", "masses.block_mass"]
    v = ts.values(np.array([[0.0, 0.5], [1.0, 0.5], [0.25, 0.0]]))
    k, c, m = v[:, 0], v[:, 1], v[:, 2]
    np.testing.assert_allclose(k / ts.nominal["mounts.k"], [0.85, 1.15, 0.925])
    np.testing.assert_allclose(c / ts.nominal["mounts.c"], [0.90, 1.10, 0.95])
    np.testing.assert_allclose(m / ts.nominal["masses.block_mass"], [1.0, 1.0, 0.97])


@pytest.mark.slow
def test_robust_optimum_trades_nominal_for_worst_case():
    """The counterweight against the transmitted force vector (lateral motion), mounts
    +-30 % in stiffness and damping (corners): the nominal optimum balances the vertical
    and lateral first orders for the nominal mounts; the stiff corner sends more
    vertical force, so the robust optimum balances more. Its worst case is no worse
    than the nominal optimum's over the same scenarios, its nominal value no better (a
    trade-off): to the NLP tolerance (IPOPT 1e-8, periodic re-solves 1e-10), 1e-7."""
    from mountopt.design import OptimizationSpec
    from mountopt.runs.robust.design import robust_design, scenarios

    engine = load_engine(None, {"model.lateral": True})
    ts = resolve_tolerances(engine, [parse_tolerance("mounts.k=+-30%"),
                                     parse_tolerance("mounts.c=+-30%")])
    m = "transmitted_force_vector_rms_N"
    spec = OptimizationSpec(
        target=f"min:{m}", free=["cw_mass"], scenarios=scenarios(ts, "corners"),
        follow=ts.ties, max_static_roll=None, max_static_bounce=None, damping_ratio=None,
        isolation=False, max_fluctuation=None)
    cmp = robust_design(ts.engine, spec)
    assert cmp.nominal.converged and cmp.robust.converged
    assert len(cmp.robust.scenario_metrics_optimum) == 4 and not cmp.violated_nominal
    nominal_of = {"nominal": cmp.nominal.metrics_optimum[0][m],
                  "robust": cmp.robust.metrics_optimum[0][m]}
    assert cmp.worst_robust[m] <= cmp.worst_nominal[m] * (1 + 1e-7)
    assert nominal_of["robust"] >= nominal_of["nominal"] * (1 - 1e-7)
    # ... and a real trade-off here (a few per cent), not a tie at the tolerance.
    assert cmp.worst_robust[m] < 0.98 * cmp.worst_nominal[m]
    assert nominal_of["robust"] > 1.02 * nominal_of["nominal"]
    assert (cmp.robust.design["counterweights.mass"]
            > cmp.nominal.design["counterweights.mass"] + 0.05)
    # The robust worst case is what independent solves of each corner give.
    direct = []
    for sc in spec.scenarios:
        over = {k: ts.nominal[k] * f for k, (_, f) in sc.items()}
        over["counterweights.mass"] = cmp.robust.design["counterweights.mass"]
        sol = solve_periodic(engine, speed_rpm=3000, overrides=over)
        direct.append(compute_metrics(sol.require_converged())[m])
    assert cmp.worst_robust[m] == pytest.approx(max(direct), rel=1e-7)


def test_tolerances_from_the_engine_file(tmp_path):
    """A [tolerances] table (with groups) is read when no --tolerance is given, survives
    `engine export`, and a bad entry is one line."""
    base = tmp_path / "base.toml"
    res = CliRunner().invoke(main, ["engine", "export", "--out", str(base)])
    assert res.exit_code == 0, res.output
    base.write_text(base.read_text() + '\n[tolerances]\n"mounts.k" = "+-15%"\n'
                    '"mounts.c" = "+-10%"\n\n[tolerances.groups]\nrubber = "mounts.*"\n')
    again = tmp_path / "again.toml"
    assert CliRunner().invoke(main, ["engine", "export", "--engine", str(base), "--out",
                                     str(again)]).exit_code == 0
    engine = load_engine(str(again))
    assert engine.tolerances == {"mounts.k": "+-15%", "mounts.c": "+-10%",
                                 "groups": {"rubber": "mounts.*"}}
    from mountopt.cli.robust_cmd import resolve_tolerance_options

    ts = resolve_tolerance_options(engine, (), ())
    assert ts.factor_names == ["rubber"] and set(ts.keys) == {"mounts.k", "mounts.c"}
    bad = tmp_path / "bad.toml"
    bad.write_text(base.read_text().replace('"+-10%"', "0.1"))
    res = CliRunner().invoke(main, ["robust", "--engine", str(bad), "--out",
                                    str(tmp_path / "r.csv")])
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "tolerances.mounts.c" in res.stderr
