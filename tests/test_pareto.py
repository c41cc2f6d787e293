"""Pareto fronts (``mountopt.runs.pareto``, ``mountopt pareto``): force against block motion.

The setting has a real trade-off (studies/mount_sweeps/README.md): 1200 r/min, k and c
free in a box k 1e5..4e5 N/m, c 200..4000 N s/m, the default practitioner constraints
except the speed-fluctuation bound (static roll <= 0.01 rad, static bounce <= 1 mm,
natural frequencies <= order 1 / sqrt 2 = 14.1 Hz, damping ratios 0.05..0.5). Order 1
(20 Hz) is above the natural frequencies, so more damping lowers the cylinder-top
motion a little and raises the transmitted force a lot: both optima have k at the
static-roll limit (~136 100 N/m), the force optimum c at the roll damping-ratio floor
(~337 N s/m), the motion optimum c at the bounce damping-ratio ceiling (~2280 N s/m).
(At 3000 r/min the two optima coincide and the front is one point.)

One front (5 points, 30 collocation intervals) is computed once through the CLI and
checked: (a) no point dominated by another or by a brute-force grid over the same box
with the same constraints (periodic solves on the same mesh); (b) its ends equal
``optimize()`` with ``min:<metric>``; (c) a run interrupted after three rows and run
again ends with the same rows; (d) CLI input errors, the plot, and the flags of failed
and dominated rows. About 100 s on 2 cores (150 s with another job running): the two
single-objective NLPs are solved three times (the CLI run, the interrupted run and
``optimize``) and dominate the cost.
"""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import mountopt.runs.pareto as pareto
from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.design.problem import lowest_excitation_order
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modal import damping_ratios, natural_frequencies, static_deflection
from mountopt.model.params import Params
from mountopt.runs.sweep.lock import TableLock, lock_path
from mountopt.runs.sweep.recorder import FileRecorder, read_table, sidecar_path
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

os.environ.setdefault("MPLBACKEND", "Agg")

pytestmark = pytest.mark.slow

RPM = 1200.0
N = 30
POINTS = 5
F, B = "transmitted_force_amplitude_N", "top_displacement_amplitude_m"
OBJ = [f"objective_{F}", f"objective_{B}"]
BOUNDS = {"mounts.k": (1e5, 4e5), "mounts.c": (200.0, 4000.0)}
CLI_ARGS = ["--objectives", "mount-force,block-amplitude", "--speed-rpm", "1200",
            "--max-fluctuation", "none", "--bound", "k=1e5:4e5", "--bound", "c=200:4000",
            "--intervals", str(N), "--points", str(POINTS)]
#: Dominance tolerance, relative to each objective's value. The NLP's metrics are
#: ``compute_metrics`` term by term on the same samples (expressions.py), the grid is
#: solved on the same mesh, and IPOPT stops at 1e-8 on baseline-normalised objective
#: and constraints, so a front point is an optimum of the very function the grid
#: samples to about 1e-7 relative; 1e-5 leaves a factor 100 for the periodic
#: re-solves and is a thousand times smaller than the front's spread (block motion
#: varies 1.5 % along it, the force by a factor 3.4).
RTOL = 1e-5


def spec(**changes) -> OptimizationSpec:
    """The Python twin of CLI_ARGS (same hash: a CLI table resumes from Python)."""
    return OptimizationSpec(speeds_rpm=[RPM], max_fluctuation=None, bounds=dict(BOUNDS),
                            **changes)


def cli(*args: str):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    return runner.invoke(main, list(args))


def assert_one_line_error(result, code: int = 2) -> str:
    assert result.exit_code == code, (result.exit_code, result.output, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), result.stderr
    assert "Traceback" not in result.output + result.stderr
    return lines[0]


def dominates(g: np.ndarray, p: np.ndarray, rtol: float = RTOL) -> bool:
    """g dominates p (minimisation) beyond the tolerance."""
    tol = rtol * np.abs(p)
    return bool(np.all(g <= p + tol) and np.any(g < p - tol))


@pytest.fixture(scope="module")
def engine():
    return load_engine()


@pytest.fixture(scope="module")
def front(tmp_path_factory):
    """The uninterrupted front, computed by ``mountopt pareto`` (CSV and PNG)."""
    out = tmp_path_factory.mktemp("pareto") / "front.csv"
    res = cli("pareto", *CLI_ARGS, "--out", str(out), "--plot", str(out.with_suffix(".png")))
    assert res.exit_code == 0, res.output + res.stderr
    assert f"{POINTS} points: {POINTS} on the front, 0 dominated, 0 failed" in res.output
    return pd.read_csv(out), out


# -- (a) non-dominated ---------------------------------------------------------------
def test_front_is_converged_and_mutually_non_dominated(front):
    df, _ = front
    assert list(df["point"]) == list(range(POINTS))
    assert list(df["role"]) == [f"optimum of {F}", f"optimum of {B}"] + ["front"] * 3
    assert df["converged"].all() and (df["pareto_rank"] == 0).all()
    assert not df["dominated"].any()
    Fv = df[OBJ].to_numpy()
    for i in range(POINTS):
        for j in range(POINTS):
            assert i == j or not dominates(Fv[j], Fv[i]), (i, j)
    # A real trade-off, walked in order: force up, motion down from point 0 to 1.
    f1 = Fv[[0, 2, 3, 4, 1], 0]
    f2 = Fv[[0, 2, 3, 4, 1], 1]
    assert np.all(np.diff(f1) > 0) and np.all(np.diff(f2) < 0)
    assert f1[-1] > 2.5 * f1[0] and f2[0] > 1.01 * f2[-1]
    # The front rows meet their eps: f2 <= eps (active, to the solver tolerance).
    inner = df[df["role"] == "front"]
    eps = inner[f"epsilon_{B}"].to_numpy()
    assert np.allclose(inner[OBJ[1]], eps, rtol=1e-6)


def _grid_points(front_df: pd.DataFrame) -> list[tuple[float, float]]:
    """10 x 10 log grid over the box, plus a line just inside the static-roll limit
    (k 0.2 % above the front's, c across the front's range): the grid points closest
    to the front."""
    ks, cs = np.geomspace(*BOUNDS["mounts.k"], 10), np.geomspace(*BOUNDS["mounts.c"], 10)
    pts = [(k, c) for k in ks for c in cs]
    k_line = 1.002 * front_df["mounts.k"].max()
    c_lo, c_hi = front_df["mounts.c"].min(), front_df["mounts.c"].max()
    pts += [(k_line, c) for c in np.linspace(1.003 * c_lo, c_hi, 8)]
    return pts


def _grid(engine, points) -> pd.DataFrame:
    """Periodic solves on the front's mesh; the spec's constraints as filters."""
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=N)
    op = OperatingPoint.from_rpm(RPM)
    form = engine.model.formulation
    s = spec()
    omega_max = 2 * math.pi * lowest_excitation_order(engine) * RPM / 60 / math.sqrt(2)
    rows, warm = [], solver.solve(op)
    for k, c in points:
        p = model.params({"mounts.k": k, "mounts.c": c})
        sol = solver.solve(op, params=p, warm=warm)
        if not sol.converged:
            sol = solver.solve(op, params=p)
        assert sol.converged, (k, c)
        warm = sol
        m = compute_metrics(sol, spectra=False)
        P = Params(model.param_keys, p)
        roll, bounce = static_deflection(P, m["load_torque_Nm"])
        z_roll, z_bounce = damping_ratios(P, form)
        lo, hi = s.damping_ratio
        feasible = (abs(roll) <= s.max_static_roll and abs(bounce) <= s.max_static_bounce
                    and max(natural_frequencies(P, form)) <= omega_max
                    and all(lo <= z <= hi for z in (z_roll, z_bounce)))
        rows.append({"k": k, "c": c, F: m[F], B: m[B], "feasible": feasible})
    return pd.DataFrame(rows)


def test_front_not_dominated_by_brute_force_grid(front, engine):
    df, _ = front
    grid = _grid(engine, _grid_points(df))
    ok = grid[grid["feasible"]]
    assert len(ok) >= 20, "the filters leave a meaningful feasible set"
    assert (~grid["feasible"]).sum() >= 20, "and the constraints do cut the box"
    G = ok[[F, B]].to_numpy()
    for _, row in df.iterrows():
        p = row[OBJ].to_numpy(float)
        bad = [tuple(g) for g in G if dominates(g, p)]
        assert not bad, (row["point"], p, bad[:3])
    # Not vacuous: the grid reaches the front. The near-limit line's first and last
    # points (k 0.2 % above the optima's, c 0.3 % above / equal to theirs) are within
    # 0.5 % of the two optima in both objectives.
    for end in (0, 1):
        p = df.loc[end, OBJ].to_numpy(float)
        assert np.abs(G / p - 1).max(axis=1).min() < 5e-3, end


# -- (b) ends = single-objective optima ------------------------------------------------
@pytest.mark.parametrize("row, metric", [(0, F), (1, B)])
def test_ends_equal_single_objective_optima(front, engine, row, metric):
    df, _ = front
    res = optimize(engine, spec(target=f"min:{metric}"), n_intervals=N)
    assert res.converged
    end = df.iloc[row]
    assert end["role"] == f"optimum of {metric}"
    for key in ("mounts.k", "mounts.c"):
        assert res.design[key] == pytest.approx(end[key], rel=1e-5)
    m = res.metrics_optimum[0]
    for name in (F, B):
        assert m[name] == pytest.approx(end[f"objective_{name}"], rel=1e-6)
    # and it is the best of its objective over the whole front
    col = df[f"objective_{metric}"]
    assert col.iloc[row] <= col.min() * (1 + RTOL)


# -- (c) resume --------------------------------------------------------------------------
class Interrupt(Exception):
    pass


def test_interrupted_run_resumes_to_the_same_rows(front, engine, tmp_path):
    df, _ = front
    out = tmp_path / "front.csv"
    original, calls = FileRecorder.add, []

    def add_then_die(self, rows, chunk_done=True):
        if len(calls) == 3:
            raise Interrupt
        new = original(self, rows, chunk_done)
        calls.extend(r["point"] for r in new)
        return new

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(FileRecorder, "add", add_then_die)
        with pytest.raises(Interrupt):
            pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec(),
                                points=POINTS, out=out, n_intervals=N)
    # the ends, then the walk from the motion optimum's end: the last point first
    assert calls == [0, 1, POINTS - 1]
    assert len(pd.read_csv(out)) == 3
    assert not lock_path(out).exists(), "the lock is released when the run fails"
    with open(out, "a") as fh:  # and a kill in the middle of the next row
        fh.write(f"{POINTS - 2},front,0.0013")
    again = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec(),
                                points=POINTS, out=out, n_intervals=N)
    table = pd.read_csv(out)
    for got in (again, table):
        assert list(got["point"]) == list(range(POINTS))  # none missing, none twice
        assert list(got["role"]) == list(df["role"])
        assert list(got["pareto_rank"]) == list(df["pareto_rank"])
        assert got["converged"].all()
        for col in [f"epsilon_{B}", *OBJ, "mounts.k", "mounts.c", F, B]:
            assert np.allclose(got[col].to_numpy(float), df[col].to_numpy(float),
                               rtol=1e-6, equal_nan=True), col


def test_finished_cli_table_resumes_from_python_without_solving(front, engine, tmp_path):
    """The same run from Python matches the CLI table's hash; all rows done, no NLP."""
    df, path = front
    out = tmp_path / "copy.csv"
    shutil.copy(path, out)
    shutil.copy(sidecar_path(path), sidecar_path(out))
    parquet = tmp_path / "copy.parquet"  # the same table as Parquet resumes too
    table = pareto.table_spec(engine, [F, B], spec(), POINTS, N)
    read_table(path, table).to_parquet(parquet, index=False)
    shutil.copy(sidecar_path(path), sidecar_path(parquet))

    def no_solve(*a, **k):
        raise AssertionError("a finished front must not be solved again")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pareto, "DesignProblem", no_solve)
        again = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec(),
                                    points=POINTS, out=out, n_intervals=N)
        assert list(again["point"]) == list(df["point"])
        from_parquet = pareto.pareto_front(engine, ["mount-force", "block-amplitude"],
                                           spec(), points=POINTS, out=parquet,
                                           n_intervals=N)
        pd.testing.assert_frame_equal(from_parquet, again, check_exact=True)
        for ch in (dict(points=POINTS + 1), dict(n_intervals=N + 10)):
            with pytest.raises(ValueError, match="holds a different Pareto run"):
                pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec(),
                                    **{"points": POINTS, "out": out, "n_intervals": N,
                                       **ch})


# -- (d) CLI ---------------------------------------------------------------------------
@pytest.mark.parametrize("extra, needle", [
    (["--objectives", "mount-force"], "two or three"),
    (["--objectives", "mount-force,no_such_metric"], "no_such_metric"),
    (["--objectives", "mount-force,mount-force"], "two or three"),
    (["--objectives", f"mount-force,{F}"], "same metric twice"),
    (["--objectives", "block-amplitude,mount-force,speed-fluctuation,mount-force"],
     "two or three"),
    (["--points", "1"], "--points 1"),
    (["--constraint", "speed_fluctuation<0.05"], "NAME<=VALUE"),
    (["--constraint", "no_such_metric<=1"], "no_such_metric"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, extra, needle):
    out = tmp_path / "front.csv"
    res = cli("pareto", "--intervals", "12", *extra, "--out", str(out))
    assert needle in assert_one_line_error(res, 2)
    assert not list(tmp_path.iterdir()), "nothing written, no lock left behind"


def test_cli_bad_out_is_one_line_exit_2(tmp_path):
    for name in ("front.txt", "front"):
        res = cli("pareto", "--intervals", "12", "--out", str(tmp_path / name))
        assert "must end with .csv or .parquet" in assert_one_line_error(res, 2)
    assert not list(tmp_path.iterdir())


def test_cli_locked_out_is_refused(tmp_path):
    out = tmp_path / "front.csv"
    with TableLock(out):
        res = cli("pareto", "--intervals", "12", "--out", str(out))
        assert f"in use by another run (pid {os.getpid()} on " in assert_one_line_error(
            res, 2)
    assert not list(tmp_path.iterdir())


def test_cli_plot_and_failed_dominated_rows_are_flagged_not_dropped(front, tmp_path):
    df, path = front
    assert path.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"  # --plot
    res = cli("plot", str(path), "--out", str(tmp_path / "f.png"))
    assert res.exit_code == 0, res.output + res.stderr
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    # A table with one failed and one dominated row (as written by an earlier run):
    # re-running the command keeps and flags them (-1, 1) and solves nothing.
    out = tmp_path / "flagged.csv"
    bad = df.copy()
    metric_cols = [c for c in bad.columns[bad.columns.get_loc("iterations") + 1:]
                   if c not in ("dominated", "pareto_rank")
                   and not c.startswith("baseline_")]
    bad.loc[2, "converged"] = False
    bad.loc[2, "status"] = "Maximum_Iterations_Exceeded"
    bad.loc[2, list(dict.fromkeys(metric_cols + ["mounts.k", "mounts.c"]))] = np.nan
    bad.loc[3, OBJ] = bad.loc[1, OBJ].to_numpy() * np.array([1.05, 1.0001])
    bad.to_csv(out, index=False)  # stale flags: recomputed when the run finishes
    shutil.copy(sidecar_path(path), sidecar_path(out))
    res = cli("pareto", *CLI_ARGS, "--out", str(out))
    assert res.exit_code == 0, res.output + res.stderr
    assert f"{POINTS} points: {POINTS - 2} on the front, 1 dominated, 1 failed" in res.output
    table = pd.read_csv(out)
    assert list(table["point"]) == list(range(POINTS))
    assert list(table["pareto_rank"]) == [0, 0, -1, 1, 0]
    assert list(table["dominated"]) == [False, False, False, True, False]
    res = cli("plot", str(out), "--out", str(tmp_path / "flagged.png"))
    assert res.exit_code == 0, res.output + res.stderr
    assert (tmp_path / "flagged.png").read_bytes()[:4] == b"\x89PNG"
    res = cli("plot", str(out), "--x", "mounts.k", "--out", str(tmp_path / "x.png"))
    assert "not used for Pareto tables" in assert_one_line_error(res, 2)
