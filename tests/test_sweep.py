"""Parameter sweeps: resume after a kill, a crash or Ctrl-C, identical tables from
every runner, workers that die with their parent, one writer per table, one-line
errors for bad grids (and too large ones), unconverged rows and their retry, and
agreement with a direct periodic solve.

All solving tests share one small sweep (3 x 3 of mounts.k and mounts.c at one
speed: three chunks of three points), solved once per session in ``reference``.

Interrupts are delivered by a hook in the sweep's own process after it has recorded
N rows (:data:`HOOK`), never by a timer, so each test knows exactly which rows the
table holds when the run stops.
"""

from __future__ import annotations

import json
import os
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
from mountopt.description.engine import load_engine
from mountopt.errors import MountoptInputError
from mountopt.metrics import compute_metrics
from mountopt.runs.sweep import make_plan, metric_columns, read_table, sidecar_path, sweep
from mountopt.runs.sweep import plan as sweep_plan
from mountopt.runs.sweep import runner as sweep_runner
from mountopt.runs.sweep.lock import lock_path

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


#: ``mountopt`` with a test hook: after the run has recorded ``$HOOK_AFTER`` rows the
#: process kills itself (``$HOOK_SIGNAL=KILL``), or a helper thread waits until the
#: main thread is inside the Newton solve of the next point (its Python stack:
#: ``mountopt.solvers.periodic.newton.newton``) and sends SIGINT, as Ctrl-C
#: would, writing the moment (time.monotonic) to ``$HOOK_STAMP``.
HOOK = r"""
import os, signal, time
from mountopt.solvers.periodic import collocation
from mountopt.runs.sweep import recorder

# A terminal user's Ctrl-C: Python's own handler, even when this test runs as a
# background job (whose children inherit SIGINT ignored, which the sweep respects).
signal.signal(signal.SIGINT, signal.default_int_handler)
after, kind = int(os.environ["HOOK_AFTER"]), os.environ["HOOK_SIGNAL"]
original, count, armed = recorder.FileRecorder.add, [0], [False]
newton = collocation.newton

def interrupted_newton(residual, *args, **kw):
    # The next solve's first residual evaluation sends SIGINT to this process: the
    # handler runs inside the Newton iteration, deterministically (a watcher thread
    # polling for the solve missed it when the remaining solves were faster than the
    # interpreter's thread switch interval).
    if not armed[0]:
        return newton(residual, *args, **kw)
    armed[0] = False

    def residual_then_interrupt(w):
        with open(os.environ["HOOK_STAMP"], "w") as fh:
            fh.write(repr(time.monotonic()))
        os.kill(os.getpid(), signal.SIGINT)
        return residual(w)

    return newton(residual_then_interrupt, *args, **kw)

def add(self, rows, chunk_done=True):
    new = original(self, rows, chunk_done)
    before, count[0] = count[0], count[0] + len(new)
    if before < after <= count[0]:
        if kind == "KILL":
            os.kill(os.getpid(), signal.SIGKILL)
        armed[0] = True
    return new

recorder.FileRecorder.add = add
collocation.newton = interrupted_newton
from mountopt.cli import main
main()
"""


def run_cli(args: list[str], cwd: Path, hook: tuple[str, int] | None = None,
            **kw) -> subprocess.Popen:
    """``mountopt ARGS`` in a new process; ``hook=("INT"|"KILL", N)``: see HOOK."""
    code, env = "from mountopt.cli import main; main()", None
    if hook is not None:
        code = HOOK
        env = {**os.environ, "HOOK_SIGNAL": hook[0], "HOOK_AFTER": str(hook[1]),
               "HOOK_STAMP": str(cwd / "interrupt.stamp")}
    return subprocess.Popen([sys.executable, "-c", code, *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kw)


def data_lines(path: Path) -> int:
    """Complete rows in a CSV (lines ended by a newline, minus the header)."""
    if not path.exists():
        return 0
    return max(path.read_bytes().count(b"\n") - 1, 0)


# -- (a) resume ----------------------------------------------------------------------------
@pytest.mark.slow
def test_killed_sweep_resumes_to_the_uninterrupted_table(tmp_path, reference):
    """SIGKILL mid-chunk, plus a torn last line, then the same command to completion."""
    out = tmp_path / "sweep.csv"
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path, hook=("KILL", 4))
    proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL
    written = data_lines(out)
    assert written == 4, "killed by the hook after its 4th row (mid-chunk)"
    with open(out, "ab") as f:  # a row cut short by the kill
        f.write(b"8,1000000.0,5000.0,3000.0,True,conv")
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert f"{written} skipped" in stdout
    final = read_table(out)
    assert_same_table(final, reference)
    assert final["point"].is_unique


@pytest.mark.slow
def test_ctrl_c_stops_a_serial_sweep_and_the_resume_equals_the_uninterrupted(
        tmp_path, reference):
    """Ctrl-C (SIGINT, delivered by a test hook after N points) stops a serial sweep
    within 2 s, and the resumed table equals an uninterrupted one bit for bit.

    The hook sends SIGINT while the 5th point is inside the Newton solve (once CasADi's
    rootfinder, which turned it into a RuntimeError the sweep recorded as an
    unconverged point, "KeyboardInterrupt", before running on). The run stops with
    status 130, keeps exactly the 4 finished rows and records nothing for the 5th.
    """
    out = tmp_path / "sweep.csv"
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path, hook=("INT", 4))
    _, stderr = proc.communicate(timeout=120)
    stopped = time.monotonic()
    assert proc.returncode == 130, stderr
    sent = float((tmp_path / "interrupt.stamp").read_text())
    # Process exit included (a KeyboardInterrupt unwinds, the CSV is closed, the
    # interpreter exits; ~0.1-0.3 s here); a run that went on would take 1-2 s more
    # and record the remaining points, which the row count below catches anyway.
    assert stopped - sent < 2.0, f"stopped {stopped - sent:.2f} s after the SIGINT"
    assert "interrupted; 4 points are in" in stderr and "Traceback" not in stderr
    table = read_table(out)
    assert list(table["point"]) == [0, 1, 2, 3] and table["converged"].all()
    assert not lock_path(out).exists(), "the lock is released on Ctrl-C"
    proc = run_cli([*CLI_ARGS, "--out", str(out)], tmp_path)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert "5 solved, 0 not converged, 4 skipped" in stdout
    assert_same_table(read_table(out), reference)


@pytest.mark.slow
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


@pytest.mark.slow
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
@pytest.mark.slow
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


def _children() -> dict[int, list[int]]:
    """Living processes by parent pid, from /proc (zombies left out: they are dead)."""
    tree: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        state, ppid = stat[stat.rindex(")") + 2:].split()[:2]
        if state not in ("Z", "X"):
            tree.setdefault(int(ppid), []).append(int(entry.name))
    return tree


def _descendants(pid: int) -> set[int]:
    tree, found, todo = _children(), set(), [pid]
    while todo:
        for child in tree.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_killed_jobs_sweep_leaves_no_worker_and_a_locked_out_is_refused(tmp_path):
    """After SIGKILL of a `--jobs 2` sweep no worker is alive 10 s later; a second
    sweep on a locked `--out` refuses.

    50 points in two chunks of 25 (~5 s each): the workers are busy when killed. A
    pool worker holds the write end of its own task queue, so before the parent
    watch it blocked on that queue for ever once its chunk was done.
    """
    out = tmp_path / "jobs.csv"
    args = ["sweep", "--vary", "mounts.k=1e5:1e6:50", "--speed-rpm", "3000", "--jobs", "2",
            "--jit", "off", "--no-progress", "--out", str(out)]
    log = open(tmp_path / "jobs.log", "w")  # not a pipe: orphans would hold it open
    proc = subprocess.Popen([sys.executable, "-c", "from mountopt.cli import main; main()",
                             *args], cwd=tmp_path, stdout=log, stderr=log)
    deadline = time.monotonic() + 120
    workers: set[int] = set()
    while proc.poll() is None and time.monotonic() < deadline:
        # the pool's workers are the forkserver's children: grandchildren of the sweep
        tree = _children()
        workers = {w for c in tree.get(proc.pid, []) for w in tree.get(c, [])}
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2 and proc.poll() is None, "the sweep must run with 2 workers"
    second = CliRunner().invoke(main, args)
    assert second.exit_code == 2, second.output
    lines = second.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), second.output
    assert f"in use by another run (pid {proc.pid} on " in lines[0]
    family = _descendants(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    log.close()
    deadline = time.monotonic() + 10
    while (alive := family & set().union(*_children().values())) and (
            time.monotonic() < deadline):
        time.sleep(0.1)
    for pid in alive:  # do not leave them running for the rest of the session
        os.kill(pid, signal.SIGKILL)
    assert not alive, f"processes of the killed sweep still alive after 10 s: {alive}"
    # The kernel dropped the dead run's lock: the table can be resumed.
    from mountopt.runs.sweep.lock import TableLock

    with TableLock(out) as lock:
        assert lock.held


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
    (["--speed-rpm", "800:5000:1000000"], "COUNT 1000000 is more than 100000 values"),
    (["--vary", "mounts.k=1:2:1000", "--vary", "mounts.c=1:2:1000"],
     "sweep of 1,000,000 points (1000 x 1000) is more than 100,000 (the limit of a "
     "sweep; --allow-large goes past it"),
    (["--vary", "mounts.k=1:2:1000", "--vary", "mounts.c=1:2:1000", "--speed-rpm",
      "1000:2000:20", "--allow-large"], "more than 10,000,000; split the sweep"),
])
def test_bad_sweeps_are_one_line_errors_with_status_2(tmp_path, args, expected):
    out = tmp_path / "bad.csv"
    res = CliRunner().invoke(main, ["sweep", *args, "--out", str(out), "--no-progress"])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), res.output
    assert expected in lines[0]
    assert not out.exists(), "nothing is written before the plan is valid"


@pytest.mark.slow
def test_bad_out_extension_and_plot_columns(tmp_path, reference):
    res = CliRunner().invoke(main, [*CLI_ARGS, "--out", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and "must end with .csv or .parquet" in res.output
    table = tmp_path / "t.csv"
    reference.to_csv(table, index=False)
    res = CliRunner().invoke(main, ["plot", str(table), "--x", "mounts.kk", "--z",
                                    "transmitted_force_amplitude_N"])
    assert res.exit_code == 2 and "input columns: mounts.k, mounts.c" in res.output


def test_size_limit_and_allow_large(monkeypatch):
    """The limit counts every point (grid x speeds, or sample x speeds) before any
    value is made; allow_large lifts it."""
    engine = load_engine()
    monkeypatch.setattr(sweep_plan, "MAX_POINTS", 11)
    vary = {"mounts.k": [1e5, 2e5, 3e5], "mounts.c": [500.0, 1000.0]}
    assert make_plan(engine, vary).n_points == 6
    with pytest.raises(MountoptInputError, match=r"12 points \(3 x 2 x 2 speeds\)"):
        make_plan(engine, vary, speeds_rpm=[1000, 2000])
    with pytest.raises(MountoptInputError, match=r"12 points \(lhs sample\)"):
        make_plan(engine, vary, sample=("lhs", 12, 0))
    assert make_plan(engine, vary, speeds_rpm=[1000, 2000], allow_large=True).n_points == 12


# -- (d) unconverged points ------------------------------------------------------------
def test_unconverged_point_is_a_row_with_empty_metrics(tmp_path):
    # 20 r/min: the gas torque cannot carry the crank over compression (no running
    # steady state; 1e6 r/min, used before, is now refused as an implausible input).
    out = tmp_path / "slow.csv"
    res = CliRunner().invoke(main, ["sweep", "--vary", "mounts.k=2.5e5", "--speed-rpm",
                                    "20", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "0 solved, 1 not converged" in res.output
    header, row = out.read_text().splitlines()
    cells = dict(zip(header.split(","), row.split(","), strict=True))
    assert cells["converged"] == "False" and cells["message"] not in ("", "converged")
    assert all(cells[m] == "" for m in metric_columns(load_engine())), "metrics must be empty cells"
    df = read_table(out)
    assert not df["converged"].iloc[0] and df[metric_columns(load_engine())].isna().all(axis=None)


def test_retry_failed_solves_recorded_failures_again(tmp_path, reference):
    """A table with a failed row (as the old Ctrl-C bug wrote them): a plain resume
    keeps it; --retry-failed solves its chunk again and gives the reference table."""
    out = tmp_path / "sweep.csv"
    sweep(None, VARY, speeds_rpm=[3000], out=out, log=["mounts.k"])  # the full table
    text = out.read_text().splitlines()
    header = text[0].split(",")
    cells = text[5].split(",")  # point 4, in the middle of chunk [3, 4, 5]
    for i, col in enumerate(header):
        if col in metric_columns(load_engine()):
            cells[i] = ""
    cells[header.index("converged")] = "False"
    cells[header.index("message")] = "solver error: KeyboardInterrupt"
    text[5] = ",".join(cells)
    out.write_text("\n".join(text) + "\n")
    res = CliRunner().invoke(main, [*CLI_ARGS, "--out", str(out)])
    assert res.exit_code == 0 and "9 skipped" in res.output, res.output
    assert not read_table(out)["converged"].iloc[4]
    res = CliRunner().invoke(main, [*CLI_ARGS, "--out", str(out), "--retry-failed"])
    assert res.exit_code == 0, res.output
    assert "1 solved, 0 not converged, 8 skipped" in res.output
    assert "1 failed before, solved again" in res.output
    assert_same_table(read_table(out), reference)


def test_plan_and_header_are_written_before_the_first_solve(tmp_path, monkeypatch):
    out = tmp_path / "sweep.csv"
    seen = []

    def first_solve(task):
        seen.append((json.loads(sidecar_path(out).read_text())["plan_hash"],
                     out.read_text().splitlines(), lock_path(out).exists()))
        raise KeyboardInterrupt  # stop here: only the state before the solve matters

    monkeypatch.setattr(sweep_runner, "solve_points", first_solve)
    with pytest.raises(KeyboardInterrupt):
        sweep(None, {"mounts.k": "1e5:1e6:3"}, out=out)
    (plan_hash, lines, locked), = seen
    assert plan_hash == make_plan(load_engine(), {"mounts.k": "1e5:1e6:3"}).plan_hash()
    assert lines == [",".join(make_plan(load_engine(), {"mounts.k": [1.0]}).columns)]
    assert locked and not lock_path(out).exists(), "held while solving, released after"


# -- (e) agreement with a direct solve ------------------------------------------------------
@pytest.mark.slow
def test_sweep_metrics_equal_a_direct_periodic_solve(reference):
    row = reference.iloc[8]  # last of its chunk: reached by two warm starts
    sol = solve_periodic(None, speed_rpm=3000, overrides={
        "mounts.k": float(row["mounts.k"]), "mounts.c": float(row["mounts.c"])})
    direct = compute_metrics(sol.require_converged(), spectra=False)
    for key in metric_columns(load_engine()):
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


@pytest.mark.slow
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
