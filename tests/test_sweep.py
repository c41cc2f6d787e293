"""Parameter sweeps: resume after a kill or a crash, identical tables from every
runner, one-line errors for bad grids, unconverged rows, and agreement with a direct
periodic solve.

All solving tests share one small sweep (3 x 3 of mounts.k and mounts.c at one
speed: three chunks of three points), solved once per session in ``reference``.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mountopt.api import solve_periodic
from mountopt.cli import main
from mountopt.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.sweep import make_plan, metric_columns, read_table, sidecar_path, sweep
from mountopt.sweep import runner as sweep_runner

K_GRID = "1e5:1e6:3"
C_GRID = "500:5000:3"
VARY = {"mounts.k": K_GRID, "mounts.c": C_GRID}
CLI_ARGS = ["sweep", "--vary", f"mounts.k={K_GRID}", "--log", "mounts.k",
            "--vary", f"mounts.c={C_GRID}", "--speed-rpm", "3000", "--no-progress"]
#: Columns that legitimately differ between two runs of the same sweep.
TIMING = ["solve_time_s"]


def values_of(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=TIMING)


def assert_same_table(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Same rows, same columns, same values (bit for bit: same chunks, same warm starts)."""
    assert list(a["point"]) == list(range(9)) == list(b["point"])
    pd.testing.assert_frame_equal(values_of(a), values_of(b), check_exact=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> pd.DataFrame:
    """The uninterrupted serial sweep, written to CSV and read back."""
    out = tmp_path_factory.mktemp("ref") / "ref.csv"
    df = sweep(None, VARY, speeds_rpm=[3000], out=out, log=["mounts.k"])
    assert df.attrs["sweep"]["solved"] == 9
    return df


def run_cli(args: list[str], cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "from mountopt.cli import main; main()",
                             *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def data_lines(path: Path) -> int:
    """Complete rows in a CSV (lines ended by a newline, minus the header)."""
    if not path.exists():
        return 0
    return max(path.read_bytes().count(b"\n") - 1, 0)


# -- (a) resume ----------------------------------------------------------------------------
def test_killed_sweep_resumes_to_the_uninterrupted_table(tmp_path, reference):
    """SIGKILL mid-chunk, plus a torn last line, then the same command to completion."""
    out = tmp_path / "sweep.csv"
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path)
    deadline = time.monotonic() + 90
    while data_lines(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    written = data_lines(out)
    assert 2 <= written < 9, "the sweep must be killed part-way"
    with open(out, "ab") as f:  # a row cut short by the kill
        f.write(b"8,1000000.0,5000.0,3000.0,True,conv")
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert f"{written} skipped" in stdout
    final = read_table(out)
    assert_same_table(final, reference)
    assert final["point"].is_unique


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_crashed_sweep_resumes_without_duplicates(tmp_path, reference, monkeypatch,
                                                  suffix):
    """An exception inside the run (here: in the metrics of the 5th point) leaves the
    rows so far; the re-run adds exactly the missing ones."""
    out = tmp_path / f"sweep{suffix}"
    calls = {"n": 0}
    real = sweep_runner.compute_metrics

    def flaky(sol, **kw):
        calls["n"] += 1
        if calls["n"] == 5:
            raise RuntimeError("simulated crash")
        return real(sol, **kw)

    monkeypatch.setattr(sweep_runner, "compute_metrics", flaky)
    with pytest.raises(RuntimeError, match="simulated crash"):
        sweep(None, VARY, speeds_rpm=[3000], out=out, log=["mounts.k"])
    assert list(read_table(out)["point"]) == [0, 1, 2, 3]
    monkeypatch.setattr(sweep_runner, "compute_metrics", real)
    df = sweep(None, VARY, speeds_rpm=[3000], out=out, log=["mounts.k"])
    assert df.attrs["sweep"]["skipped"] == 4 and df.attrs["sweep"]["solved"] == 5
    assert_same_table(df, reference)
    assert_same_table(read_table(out), reference)


def test_a_different_plan_is_refused_not_mixed(tmp_path, reference):
    out = tmp_path / "sweep.csv"
    out.write_text("point\n")
    res = CliRunner().invoke(main, [*CLI_ARGS, "--out", str(out)])
    assert res.exit_code == 2 and "plan.json" in res.output
    out.unlink()
    sidecar_path(out).write_text(json.dumps({"plan_hash": "0", "part_hashes": {}}))
    out.write_text("point\n")
    res = CliRunner().invoke(main, ["sweep", "--vary", "mounts.k=1e5:1e6:4",
                                    "--out", str(out), "--no-progress"])
    assert res.exit_code == 2 and "holds a different sweep" in res.output
    assert len(res.output.strip().splitlines()) == 1


# -- (b) runners -----------------------------------------------------------------------
def test_jobs_and_dask_give_the_serial_table(reference, tmp_path):
    parallel = sweep(None, VARY, speeds_rpm=[3000], jobs=2, log=["mounts.k"])
    assert parallel.attrs["sweep"]["runner"] == "processes (2)"
    assert_same_table(parallel, reference)
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        out = tmp_path / "dask.parquet"
        on_dask = sweep(None, VARY, speeds_rpm=[3000], scheduler=cluster.scheduler_address,
                        out=out, log=["mounts.k"])
    assert on_dask.attrs["sweep"]["runner"] == "dask"
    assert_same_table(on_dask, reference)
    assert_same_table(read_table(out), reference)


# -- (c) bad input -----------------------------------------------------------------------
@pytest.mark.parametrize("args, expected", [
    (["--vary", "mounts.k=1e6:1e5:10"], "START must be less than STOP"),
    (["--vary", "mounts.k=1e5:1e6:0"], "COUNT must be >= 1"),
    (["--vary", "mounts.k=abc:1e6:3"], "'abc' is not a number"),
    (["--vary", "mounts.kk=1:2:3"], "mounts.kk: unknown engine key; numeric keys: "),
    (["--vary", "model.formulation=1:2:3"], "not a numeric engine value"),
    (["--vary", "model.side_force_iterations=1:2:2"], "not a numeric engine value"),
    (["--vary", "mounts.k=-1e5:1e5:3"], "mounts.k = -100000.0"),
    (["--vary", "geometry.conrod_length=0.01,0.2"], "must be greater than geometry.crank"),
    (["--vary", "mounts.k"], "must be section.key=GRID"),
    (["--vary", "mounts.k=1:2:3", "--vary", "mounts.k=1:2:3"], "given twice"),
    (["--vary", "operation.speed_rpm=1000:2000:3"], "use --speed-rpm"),
    (["--vary", "mounts.k=1:2:3", "--log", "mounts.c"], "not one of the --vary keys"),
    (["--vary", "mounts.k=0:2:3", "--log", "mounts.k"], "logarithmic grid needs START > 0"),
    (["--vary", "mounts.k=1:2:3", "--sample", "lhs:0"], "N must be >= 1"),
    (["--vary", "mounts.k=1:2:3", "--sample", "box:3"], "must be 'full' or 'lhs:N'"),
    (["--vary", "mounts.k=1:2:3", "--seed", "3"], "--seed: only with --sample lhs"),
    (["--vary", "mounts.k=1:2:3", "--speed-rpm", "-5"], "every value must be > 0"),
    (["--vary", "mounts.k=1:2:3", "--jobs", "0"], "--jobs = 0"),
    (["--vary", "mounts.k=1:2:3", "--jobs", "2", "--scheduler", "tcp://x:1"], "not both"),
    (["--vary", "mounts.k=1:2:3", "--set", "mounts.c=-1"], "mounts.c = -1"),
])
def test_bad_sweeps_are_one_line_errors_with_status_2(tmp_path, args, expected):
    out = tmp_path / "bad.csv"
    res = CliRunner().invoke(main, ["sweep", *args, "--out", str(out), "--no-progress"])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), res.output
    assert expected in lines[0]
    assert not out.exists(), "nothing is written before the plan is valid"


def test_bad_out_extension_and_plot_columns(tmp_path, reference):
    res = CliRunner().invoke(main, [*CLI_ARGS, "--out", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and "must end with .csv or .parquet" in res.output
    table = tmp_path / "t.csv"
    reference.to_csv(table, index=False)
    res = CliRunner().invoke(main, ["plot", str(table), "--x", "mounts.kk", "--z",
                                    "transmitted_force_amplitude_N"])
    assert res.exit_code == 2 and "input columns: mounts.k, mounts.c" in res.output


# -- (d) unconverged points ------------------------------------------------------------
def test_unconverged_point_is_a_row_with_empty_metrics(tmp_path):
    out = tmp_path / "fast.csv"
    res = CliRunner().invoke(main, ["sweep", "--vary", "mounts.k=2.5e5", "--speed-rpm",
                                    "1e6", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "0 solved, 1 not converged" in res.output
    header, row = out.read_text().splitlines()
    cells = dict(zip(header.split(","), row.split(","), strict=True))
    assert cells["converged"] == "False" and cells["message"] not in ("", "converged")
    assert all(cells[m] == "" for m in metric_columns()), "metrics must be empty cells"
    df = read_table(out)
    assert not df["converged"].iloc[0] and df[metric_columns()].isna().all(axis=None)


# -- (e) agreement with a direct solve ------------------------------------------------------
def test_sweep_metrics_equal_a_direct_periodic_solve(reference):
    row = reference.iloc[8]  # last of its chunk: reached by two warm starts
    sol = solve_periodic(None, speed_rpm=3000, overrides={
        "mounts.k": float(row["mounts.k"]), "mounts.c": float(row["mounts.c"])})
    direct = compute_metrics(sol.require_converged(), spectra=False)
    for key in metric_columns():
        scale = max(abs(direct[key]), 1e-9 * max(abs(direct["mean_power_W"]), 1))
        assert abs(row[key] - direct[key]) <= 1e-6 * scale + 1e-12, key


# -- the plan ----------------------------------------------------------------------------
def test_plan_points_chunks_and_sampling():
    engine = load_engine()
    plan = make_plan(engine, {"mounts.k": [1, 2, 3], "mounts.c": [10, 20]},
                     speeds_rpm=[1000, 3000])
    assert plan.n_points == 12
    assert plan.inputs(0) == {"mounts.k": 1.0, "mounts.c": 10.0, "speed_rpm": 1000.0}
    assert plan.inputs(7) == {"mounts.k": 1.0, "mounts.c": 20.0, "speed_rpm": 3000.0}
    assert plan.chunks == [[0, 1], [2, 3], [4, 5], [6, 7], [8, 9], [10, 11]]
    lhs = make_plan(engine, {"mounts.k": "1e5:1e6:2", "mounts.c": "0:4000:2"},
                    sample=("lhs", 40, 7), log=["mounts.k"])
    again = make_plan(engine, {"mounts.k": "1e5:1e6:2", "mounts.c": "0:4000:2"},
                      sample=("lhs", 40, 7), log=["mounts.k"])
    assert lhs.plan_hash() == again.plan_hash()
    assert sorted(i for c in lhs.chunks for i in c) == list(range(40))
    k = np.log10(lhs.values[:, 0])
    assert k.min() >= 5 and k.max() <= 6
    assert np.histogram(k, bins=10, range=(5, 6))[0].tolist() == [4] * 10  # stratified
    long = make_plan(engine, {"mounts.k": np.linspace(1e5, 1e6, 60)})
    assert [len(c) for c in long.chunks] == [20, 20, 20]
    unset = make_plan(engine, {"mounts.k_b": [2e5, 3e5]})
    assert "mounts.k_b" in unset.engine.numeric_keys()


def test_plot_contour_and_lines(tmp_path, reference):
    table = tmp_path / "ref.csv"
    reference.to_csv(table, index=False)
    for extra, name in ((["--y", "mounts.c"], "c.png"), ([], "l.png")):
        res = CliRunner().invoke(main, ["plot", str(table), "--x", "mounts.k", *extra,
                                        "--z", "transmitted_force_amplitude_N",
                                        "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
        assert (tmp_path / name).stat().st_size > 10_000


def test_jit_rule_depends_on_the_plan_only():
    assert sweep_runner.resolve_jit("auto", sweep_runner.JIT_MIN_POINTS) is True
    assert sweep_runner.resolve_jit("auto", sweep_runner.JIT_MIN_POINTS - 1) is False
    assert sweep_runner.resolve_jit(False, 10_000) is False
