"""``mountopt optimize`` from the command line (in-process, click's CliRunner).

Checks the JSON keys and values, the readable baseline/optimum/change table, the
``--out`` engine file (accepted by ``mountopt periodic``), the ``--plot`` image and the
multi-start spread; and that infeasible or malformed requests give one line
``mountopt: error: ...`` and a non-zero exit (1: no optimum, 2: bad input), never a
design.

Each solve runs once: the readable table is produced by a second invocation whose
``optimize`` call returns the first invocation's result (the CLI path is the same,
only the minutes of IPOPT are saved).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

import mountopt.cli.optimize_cmd as optimize_cmd
from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import load_engine, parse_assignment
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

JSON_KEYS = {"converged", "target", "objective_baseline", "objective_optimum", "design",
             "metrics_baseline", "metrics_optimum"}
#: A box around the default problem's optimum (k 123 400 N/m at the static-roll limit,
#: c 321 N s/m at the roll damping-ratio limit), narrow enough that all three
#: Latin-hypercube starts converge quickly.
SOLVED_ARGS = ["--intervals", "20", "--starts", "3", "--bound", "k=1e5:4e5",
               "--bound", "c=200:3000"]
INFEASIBLE_ARGS = ["--free", "flywheel", "--max-fluctuation", "0.001", "--intervals", "12"]


def run(*args: str):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:  # click >= 8.2: stdout and stderr always kept apart
        runner = CliRunner()
    return runner.invoke(main, ["optimize", *args])


def run_recording(*args: str):
    """Run the CLI and keep the OptimizationResult it computed."""
    seen = []

    def recording(*a, **k):
        seen.append(original(*a, **k))
        return seen[-1]

    original = optimize_cmd.optimize
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(optimize_cmd, "optimize", recording)
        result = run(*args)
    assert len(seen) == 1
    return result, seen[0]


def run_replaying(recorded, *args: str):
    """Run the CLI with its optimize call answered by an earlier result."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(optimize_cmd, "optimize", lambda *a, **k: recorded)
        return run(*args)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    d = tmp_path_factory.mktemp("optimize")
    out, plot = d / "optimum.toml", d / "optimum.png"
    result, recorded = run_recording(*SOLVED_ARGS, "--json", "--out", str(out),
                                     "--plot", str(plot))
    assert result.exit_code == 0, (result.output, result.stderr)
    return json.loads(result.stdout), recorded, out, plot


@pytest.mark.slow
def test_json_keys_and_values(solved):
    data, _, _, _ = solved
    assert JSON_KEYS <= set(data)
    assert data["converged"] is True and data["target"] == "min-mount-force"
    # Objectives are normalised by the baseline: 1 at the baseline design.
    assert data["objective_baseline"] == pytest.approx(1.0, rel=1e-12)
    base, opt = data["metrics_baseline"], data["metrics_optimum"]
    assert len(base) == len(opt) == 1  # one entry per speed
    metric = data["objective_metrics"][0]
    assert metric == "transmitted_force_amplitude_N"
    # The NLP's objective and the independent re-solve agree (test_optimize argues
    # the tolerance: IPOPT's 1e-8 on the epigraph rows; measured 7e-8).
    assert data["objective_optimum"] == pytest.approx(opt[0][metric] / base[0][metric],
                                                      rel=1e-6)
    assert data["objective_optimum"] < 0.2  # 119.8 N -> 22.4 N
    design = data["design"]
    assert set(design) == {"mounts.k", "mounts.c"}
    assert design["mounts.k"] == pytest.approx(123_400, rel=1e-3)
    assert design["mounts.c"] == pytest.approx(320.7, rel=1e-3)
    # Engine keys exactly as --set takes them.
    for key, value in design.items():
        assert parse_assignment(f"{key}={value!r}") == (key, pytest.approx(value))
    load_engine(None, design)
    assert all(math.isfinite(v) for m in base + opt for v in m.values()
               if isinstance(v, float))


@pytest.mark.slow
def test_multistart_spread(solved):
    data, recorded, _, _ = solved
    starts = data["starts"]
    assert len(starts) == 3 and all(s["success"] for s in starts)
    fs = [s["objective"] for s in starts]
    # All three reach the same vertex optimum, to what IPOPT's tol 1e-8 on the scaled
    # KKT conditions leaves (constraint violations 1e-8 times O(1) multipliers; measured
    # spread 1.2e-7 relative at 20 intervals).
    assert max(fs) - min(fs) <= 1e-6 * min(fs)
    assert data["objective_optimum"] == pytest.approx(min(fs), rel=1e-12)
    table = run_replaying(recorded, *SOLVED_ARGS)
    assert table.exit_code == 0, table.stderr
    assert f"multi-start: 3/3 converged, objective {min(fs):.6g} .. {max(fs):.6g}" in (
        table.stdout)


@pytest.mark.slow
def test_readable_table(solved):
    data, recorded, _, _ = solved
    result = run_replaying(recorded, *SOLVED_ARGS)
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("target min-mount-force (transmitted_force_amplitude_N); "
                               "IPOPT Solve_Succeeded")
    header = next(line for line in lines if line.startswith("design variable"))
    assert header.split()[2:] == ["baseline", "optimum", "bounds"]
    rows = {line.split()[0]: line.split() for line in lines if line.startswith("mounts.")}
    assert float(rows["mounts.k"][1]) == 250000 and float(rows["mounts.c"][1]) == 2000
    assert float(rows["mounts.k"][2]) == pytest.approx(data["design"]["mounts.k"], rel=1e-5)
    assert next(line for line in lines if line.startswith("at 3000 r/min")).split()[3:] == [
        "baseline", "optimum", "change"]
    amp = next(line for line in lines if line.startswith("F_A + F_B amplitude (N)"))
    b, o, change = amp.split()[-3:]
    m_b = data["metrics_baseline"][0]["transmitted_force_amplitude_N"]
    m_o = data["metrics_optimum"][0]["transmitted_force_amplitude_N"]
    assert float(b) == pytest.approx(m_b, rel=1e-4) and float(o) == pytest.approx(m_o,
                                                                                rel=1e-4)
    assert change == f"{(m_o - m_b) / m_b * 100:+.1f}%"
    active = next(line for line in lines if line.startswith("active constraints:"))
    assert "|static roll| <= 0.01 rad" in active and "damping ratio roll >= 0.05" in active


@pytest.mark.slow
def test_out_engine_file_runs_in_periodic(solved):
    data, _, out, _ = solved
    engine = load_engine(out)
    for key, value in data["design"].items():
        assert engine.get(key) == value  # written exactly (TOML keeps every digit)
    assert engine.mounts.spacing == load_engine().mounts.spacing
    try:
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    res = runner.invoke(main, ["periodic", "--engine", str(out), "--intervals", "20",
                               "--json"])
    assert res.exit_code == 0, res.stderr
    periodic = json.loads(res.stdout)
    # A cold-started solve of the written engine is the optimiser's re-solve (both
    # Newton-converged to 1e-10 on the same mesh).
    assert periodic["transmitted_force_amplitude_N"] == pytest.approx(
        data["metrics_optimum"][0]["transmitted_force_amplitude_N"], rel=1e-8)


@pytest.mark.slow
def test_plot_is_png(solved):
    _, _, _, plot = solved
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10000


# -- infeasible and malformed requests ---------------------------------------------------
@pytest.mark.slow
def test_unreachable_fluctuation_limit_is_reported_not_faked(tmp_path):
    """The largest flywheel allowed (0.5 kg m^2) still leaves ~0.7 % fluctuation, so a
    0.1 % limit is infeasible: IPOPT says so, the CLI exits 1 with one line and
    reports no design (JSON: converged false, design null), writes no files."""
    # The request is infeasible indeed (not a solver failure): at the upper bound
    # (0.67 % on the default 60-interval mesh; a 12-interval mesh keeps IPOPT's ~70
    # iterations to infeasibility cheap and changes that by far less than 0.1 %).
    engine = load_engine(None, {"masses.crank_flywheel_inertia": 0.5})
    sol = CollocationSolver(build_model(engine), n_intervals=12).solve(
        OperatingPoint.from_rpm(3000))
    from mountopt.metrics import compute_metrics

    assert compute_metrics(sol, spectra=False)["speed_fluctuation"] > 0.005
    out = tmp_path / "never.toml"
    result, recorded = run_recording(*INFEASIBLE_ARGS, "--json", "--out", str(out))
    # No answer: the diagnosis is the one stderr line, nothing on stdout (no JSON
    # either: README, exit status 1).
    msg = one_line_error(result, "Infeasible_Problem_Detected", code=1, quiet_stdout=True)
    assert "no optimum" in msg and "infeasible" in msg.lower()
    assert "no design is reported" in msg
    # The library's document of the failed solve holds no design either.
    data = json.loads(json.dumps(recorded.to_dict()))
    assert data["converged"] is False and data["design"] is None
    assert data["objective_optimum"] is None and data["metrics_optimum"] is None
    assert "Infeasible" in data["status"]
    assert not out.exists()
    readable = run_replaying(recorded, *INFEASIBLE_ARGS)
    one_line_error(readable, "Infeasible_Problem_Detected", code=1, quiet_stdout=True)
    assert "design variable" not in readable.stdout
    assert "masses.crank_flywheel_inertia" not in readable.stdout  # no design row


@pytest.mark.parametrize("args, words", [
    (["--bound", "k=5e5:1e5"], ["LO must be less than HI"]),
    (["--bound", "k=abc:1e5"], ["numbers"]),
    (["--bound", "cw_mass=0:1"], ["not a free variable"]),
    (["--target", "min-foo"], ["--target", "min-foo"]),
    (["--free", "kk"], ["--free kk", "unknown design variable"]),
    (["--constraint", "speed_fluctuation=0.05"], ["NAME<=VALUE"]),
    (["--max-fluctuation", "-1"], ["--max-fluctuation"]),
    (["--intervals", "12", "--constraint", "foo_force<=10"], ["unknown metric", "foo_force"]),
    (["--intervals", "12", "--constraint", "transmitted_force_amplitude_N>=10"],
     ["max/min metric", "<="]),
])
def test_bad_requests_exit_2_with_one_line(args, words):
    msg = one_line_error(run(*args), code=2)
    for word in words:
        assert word in msg, msg


# -- the numbers the docs quote -----------------------------------------------------------
ROOT = Path(__file__).resolve().parents[1]


def _quoted_block(path: Path, first: str) -> list[str]:
    """The lines of the fenced block of ``path`` whose first line starts with ``first``."""
    text = path.read_text()
    start = text.index("```\n" + first) + 4
    return text[start:text.index("```", start)].rstrip("\n").splitlines()


def _without_time(line: str) -> str:
    return re.sub(r", [0-9.]+ s$", ", T s", line)


@pytest.mark.slow
def test_docs_quote_the_default_run():
    """README and docs/optimize.md section 6 print `mountopt optimize`'s output: every
    line they show (README: a selection, '...' for the rest) is the command's, the
    solve time aside (timings are not asserted; benchmarks/optimize.py measures them)."""
    result = run()
    assert result.exit_code == 0, result.output
    output = [_without_time(x) for x in result.stdout.rstrip("\n").splitlines()]
    docs = [_without_time(x) for x in _quoted_block(ROOT / "docs" / "optimize.md",
                                                     "target min-mount-force")]
    assert docs == output
    readme = [_without_time(x) for x in _quoted_block(ROOT / "README.md",
                                                      "target min-mount-force")]
    shown = [x for x in readme if x != "..."]
    assert len(shown) >= 5 and all(x in output for x in shown)
    iterations = re.search(r"(\d+) iterations", output[0]).group(1)
    assert f"{iterations} IPOPT iterations" in (ROOT / "docs" / "optimize.md").read_text()
    assert f"IPOPT takes {iterations} iterations" in (ROOT / "README.md").read_text()
