"""Exit statuses and the help text of the command line (``mountopt.cli``).

0 success; 1 no answer (a solve that did not converge, a stalled simulation);
2 bad input, one line; 3 a bug: any other exception, shown with its traceback and
never passed off as bad input. Bad inputs one by one are in tests/test_bad_inputs.py.
"""

from __future__ import annotations

import subprocess
import sys

import click
import pandas as pd
import pytest
from click.testing import CliRunner

import mountopt.cli.common
from mountopt.cli import EXIT_BUG, main
from mountopt.errors import MountoptInputError, NotConvergedError


def run_cli(*args: str):
    return CliRunner().invoke(main, list(args))


def one_line(result) -> str:
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("mountopt: error: "), lines[0]
    assert "Traceback" not in result.output
    return lines[0]


# -- the exit-status rules -------------------------------------------------------------
@pytest.mark.parametrize("exc", [ValueError("a library bug"), KeyError("mounts.k"),
                                 ZeroDivisionError("division by zero"),
                                 RuntimeError("oops"), OSError(5, "I/O error")],
                         ids=["ValueError", "KeyError", "ZeroDivisionError", "RuntimeError",
                              "OSError"])
def test_an_exception_that_is_not_bad_input_is_a_bug_exit_3(monkeypatch, exc):
    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(mountopt.cli.common, "load_engine", broken)
    result = run_cli("engine", "show")
    assert result.exit_code == EXIT_BUG == 3
    assert "Traceback (most recent call last)" in result.stderr
    assert type(exc).__name__ in result.stderr
    assert "this is a bug in mountopt" in result.stderr
    # never passed off as bad input
    assert "mountopt: error:" not in result.stderr


def test_bad_input_is_still_one_line_exit_2(monkeypatch):
    def refused(*args, **kwargs):
        raise MountoptInputError("mounts.k = -5: must be > 0")

    monkeypatch.setattr(mountopt.cli.common, "load_engine", refused)
    result = run_cli("engine", "show")
    assert result.exit_code == 2
    assert one_line(result) == "mountopt: error: mounts.k = -5: must be > 0"
    # and the real thing, without any injection
    monkeypatch.undo()
    result = run_cli("engine", "show", "--set", "mounts.k=-5")
    assert result.exit_code == 2 and "mounts.k = -5" in one_line(result)


def test_not_converged_is_one_line_exit_1(monkeypatch):
    def unconverged(*args, **kwargs):
        raise NotConvergedError("periodic solve at 3000 r/min did not converge")

    monkeypatch.setattr(mountopt.cli.common, "load_engine", unconverged)
    result = run_cli("engine", "show")
    assert result.exit_code == 1
    assert "did not converge" in one_line(result)


@pytest.mark.slow
def test_a_bug_exits_3_from_the_installed_command():
    """The real process (not CliRunner): a non-input exception gives status 3."""
    code = ("import sys, mountopt.cli.common as c\n"
            "def broken(*a, **k): raise ValueError('injected bug')\n"
            "c.load_engine = broken\n"
            "from mountopt.cli import main\n"
            "sys.argv = ['mountopt', 'engine', 'show']\n"
            "main()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 3
    assert "Traceback" in r.stderr and "ValueError: injected bug" in r.stderr
    r = subprocess.run([sys.executable, "-c", "from mountopt.cli import main; main()",
                        "engine", "show", "--set", "mounts.k=1e300"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1


# -- a stalled simulation is no answer ---------------------------------------------------
@pytest.mark.slow
def test_simulate_reports_a_stall_and_exits_1(tmp_path):
    """With 1e4 N m of load (the engine carries ~50) the crank stops within
    milliseconds: the run ends there, says so, and no running summary is printed."""
    out = tmp_path / "stall.csv"
    result = run_cli("simulate", "--t-end", "0.5", "--load-at", "0.3", "--load-torque",
                     "1e4", "--out", str(out))
    assert result.exit_code == 1
    err = [ln for ln in result.stderr.splitlines() if ln.startswith("mountopt: error:")]
    assert len(err) == 1 and "stalled at t = 0.30" in err[0] and "10000 N m" in err[0]
    assert "r/min" not in result.stdout  # no summary of a stopped engine
    table = pd.read_csv(out)
    speed = table["crank_speed_rad_s"].to_numpy()
    # the table ends at the first sample at rest, all samples before it turn forwards
    assert speed[-1] <= 0 and (speed[1:-1] > 0).all()
    assert 0.3 < table["time_s"].iloc[-1] < 0.31


# -- help ----------------------------------------------------------------------------
def test_mountopt_alone_prints_help_and_exits_0():
    result = run_cli()
    assert result.exit_code == 0
    assert result.stdout.startswith("Usage: mountopt")
    assert result.stdout == run_cli("--help").stdout


def _commands(group: click.Group, prefix: str = ""):
    for name, cmd in group.commands.items():
        yield f"{prefix}{name}", cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, f"{prefix}{name} ")


def test_top_level_help_lists_every_command_with_its_whole_first_line():
    text = " ".join(run_cli("--help").stdout.split())  # undo the wrapping
    for name, cmd in main.commands.items():
        first = cmd.help.strip().splitlines()[0]
        assert f"{name} {first}" in text, (name, first)


@pytest.mark.parametrize("path", [p for p, _ in _commands(main)])
def test_every_option_has_help_text(path):
    cmd = dict(_commands(main))[path]
    missing = [p.name for p in cmd.params if isinstance(p, click.Option) and not p.help]
    assert not missing, f"mountopt {path}: options without help: {missing}"
    assert run_cli(*path.split(), "--help").exit_code == 0


# -- metric names are known before any solve ----------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("lateral", [False, True])
def test_metric_names_without_a_solve_are_those_of_compute_metrics(lateral):
    """The CLI refuses unknown metric names before solving, from a list that must be
    exactly the keys compute_metrics returns (a real solve here)."""
    import mountopt
    from mountopt.cli.common import optimiser_metrics
    from mountopt.description.engine import load_engine
    from mountopt.metrics import STATUS_FIELDS, compute_metrics

    sol = mountopt.solve_periodic(speed_rpm=3000, overrides={"model.lateral": lateral},
                                  n_intervals=30)
    keys = set(compute_metrics(sol.require_converged())) - set(STATUS_FIELDS)
    names = optimiser_metrics(load_engine(None, {"model.lateral": lateral}))
    assert len(names) == len(set(names))
    assert set(names) == keys
