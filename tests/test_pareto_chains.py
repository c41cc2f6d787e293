"""A Pareto walk cut into chains on several processes (mountopt.runs.pareto_chains): the
same rows as one process's walk, balanced contiguous chains, a failing worker raised as
a bug, and no worker outliving its parent (not even one killed with SIGKILL), whose
table the same call then resumes."""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import mountopt.runs.pareto as pareto
from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec
from mountopt.runs.pareto_chains import ChainWorkers, split

SPEC = dict(speeds_rpm=[1200.0], max_fluctuation=None,
            bounds={"mounts.k": (1e5, 4e5), "mounts.c": (200.0, 4000.0)})
COLUMNS = ["objective_transmitted_force_amplitude_N", "objective_top_displacement_amplitude_m",
           "mounts.k", "mounts.c"]


def test_split_is_contiguous_balanced_and_skips_done_points():
    order = list(range(10))[::-1]
    chains = split(order, set(), 2, 3)
    assert [i for c in chains for i in c] == order and [len(c) for c in chains] == [3, 4, 3]
    # Done points (point = 2 + index) count for no chain's share of the work.
    chains = split(order, {2 + 9, 2 + 8, 2 + 7, 2 + 6}, 2, 2)
    assert [i for c in chains for i in c] == order
    assert [sum(2 + i not in {11, 10, 9, 8} for i in c) for c in chains] == [3, 3]
    assert split(order, set(), 2, 50) == [[i] for i in order]
    assert split([3], {5}, 2, 4) == [[3]]


@pytest.mark.slow
def test_two_chains_give_the_rows_of_one(tmp_path):
    """Both walks converge every point to IPOPT's tolerance (1e-8 on the scaled KKT
    conditions); each front design is pinned by its active eps constraint, so designs
    and objectives agree to O(1e-8) relative (measured 3e-10): 1e-7 is the bound."""
    engine = load_engine()
    spec = OptimizationSpec(**SPEC)
    one = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec, points=10,
                              n_intervals=20, out=tmp_path / "one.csv")
    two = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec, points=10,
                              n_intervals=20, out=tmp_path / "two.csv", jobs=2)
    assert one.attrs["chains"] == 1 and two.attrs["chains"] == 2
    assert list(one["point"]) == list(two["point"]) and two["converged"].all()
    for c in COLUMNS:
        np.testing.assert_allclose(two[c].to_numpy(), one[c].to_numpy(), rtol=1e-7)
    assert list(two["pareto_rank"]) == list(one["pareto_rank"])
    assert mp.active_children() == []
    # Too few points to cut (fewer than 2 x MIN_CHAIN still to solve): one chain.
    few = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec, points=6,
                              n_intervals=20, out=tmp_path / "few.csv", jobs=2)
    assert few.attrs["chains"] == 1


def test_failing_worker_is_raised_as_a_bug():
    spec = OptimizationSpec(target="min:no_such_metric", **SPEC)
    row = functools.partial(pareto._front_row, names=["a", "b"])
    workers = ChainWorkers(1, load_engine(), spec, 8, row)
    try:
        workers.start([("unused",)])
        with pytest.raises(RuntimeError, match="(?s)worker failed.*no_such_metric"):
            workers.finish(lambda rows: None)
    finally:
        workers.close()
    assert all(not p.is_alive() for p in workers.procs)


def test_jobs_must_be_a_positive_integer():
    with pytest.raises(pareto.MountoptInputError, match="--jobs 0: must be an integer >= 1"):
        pareto.pareto_front(load_engine(), ["mount-force", "block-amplitude"],
                            OptimizationSpec(**SPEC), points=5, jobs=0)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killed_parent_takes_its_workers(tmp_path):
    out = tmp_path / "front.csv"
    script = textwrap.dedent(f"""
        from pathlib import Path
        import mountopt.runs.pareto as pareto
        from mountopt.description.engine import load_engine
        from mountopt.design import OptimizationSpec
        if __name__ == "__main__":
            pareto.pareto_front(load_engine(), ["mount-force", "block-amplitude"],
                                OptimizationSpec(**{SPEC!r}), points=40, n_intervals=20,
                                out=Path({str(out)!r}), jobs=2)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 120
        workers: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [c for c in _children(proc.pid)
                       if b"multiprocessing" in Path(f"/proc/{c}/cmdline").read_bytes()]
            if workers and out.exists() and len(out.read_text().splitlines()) > 4:
                break
            time.sleep(0.2)
        assert proc.poll() is None and workers, "the front ended before the check"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists()
                                                  for w in workers):
            time.sleep(0.1)
        alive = [w for w in workers if Path(f"/proc/{w}").exists()
                 and "Z" not in (Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1]
                                 .split()[0])]
        assert not alive, f"workers {alive} outlived their killed parent"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # The same command again resumes the killed run's table to a complete front.
    done = len(out.read_text().splitlines()) - 1
    df = pareto.pareto_front(load_engine(), ["mount-force", "block-amplitude"],
                             OptimizationSpec(**SPEC), points=40, n_intervals=20, out=out,
                             jobs=2)
    assert 4 <= done < 40 and len(df) == 40 and df["converged"].all()
    assert sorted(df["point"]) == list(range(40))
