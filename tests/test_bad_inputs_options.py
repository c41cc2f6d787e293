"""Issue 26, defect classes 5 and 8: solver noise and partial output with an error;
silent nonsense accepted and options silently ignored.

Every refused request must be refused before any solve: the solver entry points of
every command (and CasADi's ``nlpsol``) are replaced by a guard that records the call
and raises, so a case that needed a solve to fail shows as a recorded call (and exit
3). A refusal is exactly one stderr line ``mountopt: error: ...`` naming the option or
key and the value, exit 2, nothing on stdout. A request without an answer (a solve that
did not converge, a fit beyond its error bound) is exit 1 with one line and nothing on
stdout, nothing written. Cases that must still work reach the guarded solver.
"""

from __future__ import annotations

import hashlib
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.errors import MountoptInputError, NotConvergedError

SPATIAL = ["optimize", "--engine", "inline4-transverse"]
DECOUPLE = [*SPATIAL, "--target", "decouple"]

#: The commands' solves: replaced by a guard in every test of this file.
SOLVERS = [
    ("mountopt.cli.optimize_cmd", "optimize"),
    ("mountopt.design.mount_design", "MountDesignProblem"),
    ("mountopt.design.mount_design", "combined_design"),
    ("mountopt.runs.robust.design", "robust_design"),
    ("mountopt.cli.pareto_cmd", "pareto_front"),
    ("mountopt.cli.sweep_cmd", "sweep"),
    ("mountopt.cli.robust_cmd", "robustness"),
    ("mountopt.cli.mount_cmd", "fit_mount"),
    ("casadi", "nlpsol"),
]


class SolverReached(Exception):
    """Raised by the guard: the request got past every check."""


@pytest.fixture
def reached(monkeypatch):
    """The names of the guarded solvers a command called (in order)."""
    calls: list[str] = []
    for module, name in SOLVERS:
        def guard(*args, _name=name, **kwargs):
            calls.append(_name)
            raise SolverReached(_name)

        monkeypatch.setattr(f"{module}.{name}", guard)
    return calls


def run(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


def refused(result, reached, *fragments: str) -> str:
    """Exit 2, one line naming every fragment, nothing on stdout, no solve started."""
    line = one_line_error(result, *fragments, code=2, quiet_stdout=True)
    assert reached == [], reached
    return line


def accepted(result, reached, solver: str) -> None:
    """The request passed every check and called ``solver`` (the guard stopped it)."""
    assert reached and reached[0] == solver, (reached, result.stderr)


def digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


# -- class 5: non-finite and impossible limits, refused at parse time -------------------
MOUNT_LIMITS = [
    (["--frequency-window", "6:inf"], ["--frequency-window", "6:inf"]),
    (["--frequency-window", "inf"], ["--frequency-window", "inf"]),
    (["--frequency-window", "nan:10"], ["--frequency-window", "nan:10"]),
    (["--frequency-window", "6:nan"], ["--frequency-window", "6:nan"]),
    (["--frequency-window", "-1:10"], ["--frequency-window", "-1:10", "0 <= LO < HI"]),
    (["--frequency-window", "16:6"], ["--frequency-window", "16:6", "0 <= LO < HI"]),
    (["--frequency-window", "5:5"], ["--frequency-window", "5:5"]),
    (["--frequency-window", "6:5000"], ["--frequency-window", "6:5000", "1000"]),
    (["--frequency-window", "6:"], ["--frequency-window", "HI missing"]),
    (["--frequency-window", "abc"], ["--frequency-window", "abc"]),
    # LO alone: above the default HI (order 2 at 3000 r/min / sqrt 2 = 70.7 Hz)
    (["--frequency-window", "80"], ["--frequency-window", "80", "the default"]),
    (["--min-separation", "inf"], ["--min-separation", "inf"]),
    (["--min-separation", "nan"], ["--min-separation", "nan"]),
    (["--min-separation", "-1"], ["--min-separation", "-1"]),
    (["--min-separation", "0"], ["--min-separation", "0"]),
    (["--min-separation", "5000"], ["--min-separation", "5000"]),
    # six modes 2 Hz apart need 10 Hz: not inside 5..10 Hz
    (["--frequency-window", "5:10", "--min-separation", "2"],
     ["--min-separation", "2", "--frequency-window"]),
    (["--max-rotation", "inf"], ["--max-rotation", "inf"]),
    (["--max-rotation", "nan"], ["--max-rotation", "nan"]),
    (["--max-rotation", "0"], ["--max-rotation", "0"]),
    (["--max-rotation", "2"], ["--max-rotation", "2"]),
    (["--max-rotation", "90deg"], ["--max-rotation", "90deg"]),
    (["--max-rotation", "-1deg"], ["--max-rotation", "-1deg"]),
    (["--max-deflection", "inf"], ["--max-deflection", "inf"]),
    (["--max-deflection", "infmm"], ["--max-deflection", "infmm"]),
    (["--max-deflection", "0mm"], ["--max-deflection", "0mm", "must be > 0"]),
    (["--max-deflection", "-1mm"], ["--max-deflection", "-1mm", "must be > 0"]),
    (["--max-deflection", "2m"], ["--max-deflection", "2m"]),
    (["--max-deflection", "u=5mm,u=6mm"], ["--max-deflection", "u=5mm,u=6mm", "twice"]),
    (["--max-deflection", "q=5mm"], ["--max-deflection", "q=5mm", "axes"]),
    (["--max-deflection", "u=nan"], ["--max-deflection", "u=nan"]),
    (["--torque", "inf", "--max-rotation", "0.01"], ["--torque", "inf"]),
    (["--torque", "nan", "--max-rotation", "0.01"], ["--torque", "nan"]),
    (["--torque", "1e6", "--max-rotation", "0.01"], ["--torque = 1e6", "100000"]),
    (["--torque", "150"], ["--torque", "give the limits too"]),
    (["--load-case", "bump=0,0,inf", "--max-rotation", "0.01"], ["--load-case", "inf"]),
    (["--load-case", "bump=0,0,-300", "--max-rotation", "0.01"], ["--load-case", "-300"]),
    (["--load-case", "bump=0,0", "--max-rotation", "0.01"], ["--load-case", "bump=0,0"]),
    (["--load-case", "gravity=0,0,-2", "--max-rotation", "0.01"],
     ["--load-case", "gravity", "taken"]),
    (["--load-case", "bump=0,0,-2", "--load-case", "bump=0,0,-3", "--max-rotation",
      "0.01"], ["--load-case", "bump", "taken"]),
    (["--decouple-modes", ""], ["--decouple-modes", "''"]),
    (["--decouple-modes", "z,"], ["--decouple-modes", "z,", "empty"]),
    (["--decouple-modes", "z,z"], ["--decouple-modes", "z,z", "twice"]),
    (["--decouple-modes", "roll"], ["--decouple-modes", "roll"]),
]


@pytest.mark.parametrize("show_bounds", [False, True], ids=["solve", "show-bounds"])
@pytest.mark.parametrize("extra, fragments", MOUNT_LIMITS,
                         ids=[" ".join(e) for e, _ in MOUNT_LIMITS])
def test_mount_limits_refused_before_any_solve(reached, extra, fragments, show_bounds):
    """`--frequency-window 6:inf` let CasADi print NaN warnings before an error line;
    every limit is now refused while the options are read, and `--show-bounds` (no
    solve) refuses them too instead of exiting 0."""
    bounds = ["--show-bounds"] if show_bounds else []
    refused(run(*DECOUPLE, *extra, *bounds), reached, *fragments)


def test_valid_mount_limits_still_reach_the_solver(reached):
    result = run(*DECOUPLE, "--frequency-window", "5:20", "--min-separation", "0.5",
                 "--max-rotation", "2deg", "--max-deflection", "u=5mm,w=10mm", "--torque",
                 "150", "--load-case", "bump=0,0,-3", "--decouple-modes", "z,rx")
    accepted(result, reached, "MountDesignProblem")


def test_show_bounds_of_a_valid_request_prints_the_variables(reached):
    result = run(*DECOUPLE, "--frequency-window", "5:20", "--show-bounds")
    assert result.exit_code == 0, result.stderr
    assert "mount.engine.k_w" in result.stdout and reached == []


def test_library_refuses_the_same_limits_before_building():
    """The library checks its own spec (not only the CLI): MountDesignProblem raises
    before any NLP is built."""
    from mountopt.design.mount_design import MountDesignProblem
    from mountopt.design.mount_rows import MountSystemSpec

    engine = load_engine("inline4-transverse")
    bad = [MountSystemSpec(frequency_window=(6.0, math.inf)),
           MountSystemSpec(min_separation=math.inf),
           MountSystemSpec(constraints=[("freq", "z", "<=", -5.0)]),
           MountSystemSpec(constraints=[("ke", "z", ">=", 1.5)]),
           MountSystemSpec(constraints=[("tra_force", None, "<=", math.nan)]),
           MountSystemSpec(max_deflection=(math.inf, None, None)),
           MountSystemSpec(max_rotation=0.0),
           MountSystemSpec(decouple=True, decouple_modes=[])]
    for spec in bad:
        with pytest.raises(MountoptInputError) as err:
            MountDesignProblem(engine, spec)
        assert "\n" not in str(err.value) and str(err.value).startswith("--"), err.value


# -- class 5: no answer is one line on stderr, nothing on stdout -------------------------
def test_infeasible_mount_system_is_one_line_and_empty_stdout(tmp_path):
    """A window no rates within 5x the baseline reach (every frequency <= sqrt 5 x
    11.98 Hz = 26.8 Hz < 30 Hz): IPOPT's diagnosis is the one stderr line, with its
    status and the unmet rows; nothing on stdout (neither table nor JSON), no file."""
    out, png = tmp_path / "never.toml", tmp_path / "never.png"
    for extra in ([], ["--json", "--out", out, "--plot", png]):
        result = run(*DECOUPLE, "--frequency-window", "30:40", *extra)
        line = one_line_error(result, "no optimum", "target decouple",
                              "Infeasible_Problem_Detected", ">= 30 Hz",
                              "no design is reported", code=1, quiet_stdout=True)
        assert "iterations" in line
    assert not out.exists() and not png.exists()


def _unconverged(**kw):
    base = dict(converged=False, status="Maximum_Iterations_Exceeded", iterations=300,
                message="IPOPT: Maximum_Iterations_Exceeded; not met at the last iterate: "
                        "speed_fluctuation <= 0.001 @ 3000 r/min",
                target="min-mount-force")
    return SimpleNamespace(**{**base, **kw})


def test_unconverged_planar_optimum_prints_nothing_on_stdout(tmp_path, monkeypatch):
    """The planar path: the table header "target ...; IPOPT ..." and the JSON are not
    printed; the one line carries the status, iterations and what was not met."""
    from mountopt.cli import optimize_cmd

    monkeypatch.setattr(optimize_cmd, "optimize", lambda *a, **k: _unconverged())
    out, png = tmp_path / "o.toml", tmp_path / "o.png"
    for extra in ([], ["--json"], ["--out", out, "--plot", png]):
        result = run("optimize", "--free", "flywheel", *extra)
        one_line_error(result, "no optimum", "target min-mount-force",
                       "Maximum_Iterations_Exceeded after 300 iterations",
                       "not met at the last iterate: speed_fluctuation", "may be infeasible",
                       code=1, quiet_stdout=True)
    assert not out.exists() and not png.exists()


def test_unconverged_combined_and_checked_designs_print_nothing(tmp_path, monkeypatch):
    """A combined design that did not converge, and a modal design whose independent
    check fails at IPOPT's optimum: exit 1, one line, empty stdout, no --out."""
    import mountopt.design.mount_design as md

    failed = _unconverged(target="min:transmitted_force_z_rms_N",
                          message="IPOPT: Restoration_Failed", status="Restoration_Failed",
                          iterations=17)
    monkeypatch.setattr(md, "combined_design", lambda *a, **k: failed)
    out = tmp_path / "c.toml"
    result = run(*SPATIAL, "--target", "min:transmitted_force_z_rms_N", "--frequency-window",
                 "5:16", "--json", "--out", out)
    one_line_error(result, "Restoration_Failed after 17 iterations",
                   "target min:transmitted_force_z_rms_N", code=1, quiet_stdout=True)

    checked = _unconverged(target="decouple", status="Solve_Succeeded", iterations=40,
                           message="the independent check at the optimum fails: "
                                   "freq:z >= 9 Hz")

    class Problem:
        def __init__(self, *a, **k):
            pass

        def solve(self):
            return checked

    monkeypatch.setattr(md, "MountDesignProblem", Problem)
    result = run(*DECOUPLE, "--constraint", "freq:z>=9", "--out", out)
    one_line_error(result, "Solve_Succeeded after 40 iterations",
                   "the independent check at the optimum fails: freq:z >= 9 Hz",
                   code=1, quiet_stdout=True)
    assert not out.exists()


def test_unconverged_robust_design_prints_nothing(tmp_path, monkeypatch):
    import mountopt.runs.robust.design as rd

    cmp = SimpleNamespace(robust=_unconverged(message="IPOPT: Infeasible_Problem_Detected",
                                              status="Infeasible_Problem_Detected"),
                          nominal=_unconverged())
    monkeypatch.setattr(rd, "robust_design", lambda *a, **k: cmp)
    out = tmp_path / "r.toml"
    result = run("optimize", "--robust", "corners", "--tolerance", "mounts.k=+-5%",
                 "--out", out, "--no-progress")
    one_line_error(result, "no optimum", "robust", "Infeasible_Problem_Detected", code=1,
                   quiet_stdout=True)
    assert not out.exists()


# -- class 8: options the chosen target does not read -----------------------------------
UNREAD = [
    # the examples: --target decouple ignored them and printed the same result
    (DECOUPLE, ["--robust", "corners"], ["--robust = corners", "--target decouple"]),
    (DECOUPLE, ["--force-metric", "rms"], ["--force-metric = rms", "--target decouple"]),
    (DECOUPLE, ["--weights", "force=1"], ["--weights = force=1", "--target weighted"]),
    (DECOUPLE, ["--max-fluctuation", "0.1"], ["--max-fluctuation = 0.1",
                                               "--target decouple"]),
    (DECOUPLE, ["--intervals", "10"], ["--intervals = 10", "--target decouple"]),
    (DECOUPLE, ["--jit", "on"], ["--jit = on", "--target decouple"]),
    (DECOUPLE, ["--starts", "3"], ["--starts = 3", "--target decouple"]),
    (DECOUPLE, ["--aggregate", "sum"], ["--aggregate = sum", "--target decouple"]),
    (DECOUPLE, ["--no-isolation"], ["--no-isolation", "--target decouple"]),
    (DECOUPLE, ["--isolation"], ["--isolation", "--target decouple"]),
    (DECOUPLE, ["--damping-ratio", "none"], ["--damping-ratio = none"]),
    (DECOUPLE, ["--max-static-roll", "none"], ["--max-static-roll = none"]),
    (DECOUPLE, ["--max-static-bounce", "0.01"], ["--max-static-bounce = 0.01"]),
    (DECOUPLE, ["--tolerance", "mount.engine.k_w=+-5%"], ["--tolerance", "decouple"]),
    (DECOUPLE, ["--robust-measure", "mean"], ["--robust-measure = mean"]),
    # --speed-rpm: only for the default HI of the window
    (DECOUPLE, ["--speed-rpm", "2000"], ["--speed-rpm = 2000", "default HI"]),
    (DECOUPLE, ["--speed-rpm", "2000", "--frequency-window", "5:20"],
     ["--speed-rpm = 2000", "default HI"]),
    # planar targets
    (["optimize"], ["--weights", "force=1"], ["--weights = force=1", "--target weighted",
                                              "min-mount-force"]),
    (["optimize", "--target", "min-block-amplitude"], ["--force-metric", "rms"],
     ["--force-metric = rms", "min-block-amplitude"]),
    (["optimize", "--target", "min-speed-fluctuation"], ["--force-metric", "peak"],
     ["--force-metric = peak", "min-speed-fluctuation"]),
    (["optimize", "--target", "min:speed_fluctuation"], ["--force-metric", "rms"],
     ["--force-metric = rms", "min:speed_fluctuation"]),
    (["optimize", "--target", "weighted", "--weights", "block=1"], ["--force-metric", "rms"],
     ["--force-metric = rms", "force term"]),
    (["optimize"], ["--seed", "3"], ["--seed = 3", "--starts N > 1"]),
    (["optimize", "--starts", "1"], ["--seed", "3"], ["--seed = 3", "--starts N > 1"]),
    (["optimize", "--robust", "corners", "--tolerance", "mounts.k=+-5%"], ["--seed", "3"],
     ["--seed = 3", "samples:N"]),
    (["optimize"], ["--aggregate", "sum"], ["--aggregate = sum", "several --speed-rpm"]),
    (["optimize", "--speed-rpm", "3000"], ["--aggregate", "max"],
     ["--aggregate = max", "several --speed-rpm"]),
    (["optimize"], ["--robust-measure", "mean+2std"], ["--robust-measure = mean+2std",
                                                      "--robust"]),
    (["optimize"], ["--tolerance", "mounts.k=+-5%"], ["--tolerance = mounts.k=+-5%",
                                                      "--robust"]),
    (["optimize"], ["--tolerance-group", "rubber=mounts.*"], ["--tolerance-group",
                                                              "--robust"]),
    (["optimize"], ["--decouple-modes", "z"], ["--decouple-modes = z",
                                               "--target decouple"]),
    # a force target with mount-system rows (combined design)
    ([*SPATIAL, "--frequency-window", "5:20"], ["--starts", "3"],
     ["--starts = 3", "combined design"]),
    ([*SPATIAL, "--frequency-window", "5:20"], ["--robust", "corners"],
     ["--robust = corners", "combined design"]),
    ([*SPATIAL, "--max-rotation", "0.02"], ["--decouple-modes", "z"],
     ["--decouple-modes = z", "--target decouple"]),
    # --show-bounds: no solve, nothing written
    ([*DECOUPLE, "--show-bounds"], ["--out", "{tmp}/b.toml"], ["--out", "--show-bounds"]),
    ([*DECOUPLE, "--show-bounds"], ["--plot", "{tmp}/b.png"], ["--plot", "--show-bounds"]),
    ([*DECOUPLE, "--show-bounds"], ["--json"], ["--json", "--show-bounds"]),
    # pareto: --force-metric measures the mount-force objective only
    (["pareto", "--objectives", "block-amplitude,static-roll", "--out", "{tmp}/f.csv"],
     ["--force-metric", "rms"], ["--force-metric = rms", "mount-force"]),
    (["pareto", "--out", "{tmp}/f.csv"], ["--aggregate", "sum"],
     ["--aggregate = sum", "several --speed-rpm"]),
    # robust: corners has no sample size and no random numbers
    (["robust", "--tolerance", "mounts.k=+-5%", "--method", "corners", "--out",
      "{tmp}/r.csv"], ["--samples", "16"], ["--samples = 16", "--method corners"]),
    (["robust", "--tolerance", "mounts.k=+-5%", "--method", "corners", "--out",
      "{tmp}/r.csv"], ["--seed", "1"], ["--seed = 1", "--method corners"]),
]


@pytest.mark.parametrize("base, extra, fragments", UNREAD,
                         ids=[" ".join(b[1:] + e) for b, e, _ in UNREAD])
def test_options_the_request_does_not_read_are_refused(tmp_path, reached, base, extra,
                                                      fragments):
    args = [a.format(tmp=tmp_path) for a in (*base, *extra)]
    refused(run(*args), reached, *fragments)
    assert list(tmp_path.iterdir()) == []  # nothing written


USED = [
    (["optimize", "--starts", "3", "--seed", "2"], "optimize"),
    (["optimize", "--speed-rpm", "1000,2000", "--aggregate", "sum"], "optimize"),
    (["optimize", "--target", "weighted", "--weights", "force=1,block=1", "--force-metric",
      "rms"], "optimize"),
    (["optimize", "--target", "weighted", "--force-metric", "rms"], "optimize"),
    (["optimize", "--target", "min-mount-force", "--force-metric", "max-mount",
      "--no-isolation", "--damping-ratio", "none", "--max-fluctuation", "none",
      "--intervals", "8", "--jit", "off"], "optimize"),
    (["optimize", "--robust", "samples:4", "--seed", "1", "--tolerance", "mounts.k=+-5%",
      "--robust-measure", "mean+1std", "--tolerance-group", "rubber=mounts.*"],
     "robust_design"),
    ([*DECOUPLE, "--frequency-window", "5", "--speed-rpm", "2000"], "MountDesignProblem"),
    ([*DECOUPLE, "--constraint", "ke:z>=1"], "MountDesignProblem"),
    ([*DECOUPLE, "--constraint", "freq:z<=20", "--constraint", "tra_force<=0",
      "--constraint", "tra_angle<=89deg", "--json"], "MountDesignProblem"),
    ([*SPATIAL, "--frequency-window", "5:20", "--force-metric", "rms", "--speed-rpm",
      "850,6000", "--aggregate", "sum", "--intervals", "8", "--no-isolation"],
     "combined_design"),
    ([*SPATIAL, "--target", "weighted", "--weights", "force=1", "--max-rotation", "0.02"],
     "combined_design"),
    (["pareto", "--objectives", "mount-force,static-roll", "--force-metric", "rms",
      "--out", "{tmp}/f.csv"], "pareto_front"),
    (["pareto", "--objectives", "block-amplitude,static-roll", "--speed-rpm", "1000,2000",
      "--aggregate", "sum", "--out", "{tmp}/f.csv"], "pareto_front"),
    (["robust", "--tolerance", "mounts.k=+-5%", "--method", "lhs", "--samples", "8",
      "--seed", "3", "--out", "{tmp}/r.csv"], "robustness"),
]


@pytest.mark.parametrize("args, solver", USED, ids=[" ".join(a[:6]) for a, _ in USED])
def test_options_the_request_reads_still_work(tmp_path, reached, args, solver):
    accepted(run(*[a.format(tmp=tmp_path) for a in args]), reached, solver)


def test_combined_weighted_design_gets_its_weights(monkeypatch):
    """--weights with a force target and mount-system rows used to be dropped; the
    combined design now receives them."""
    import mountopt.design.mount_design as md

    seen = {}

    def recording(engine, spec, ospec, *args, **kwargs):
        seen["ospec"] = ospec
        raise SolverReached("combined_design")

    monkeypatch.setattr(md, "combined_design", recording)
    run(*SPATIAL, "--target", "weighted", "--weights", "force=2,block=0.5",
        "--max-rotation", "0.02")
    assert seen["ospec"].target == "weighted"
    assert seen["ospec"].weights == {"force": 2.0, "block": 0.5}


def test_the_option_table_names_every_option_of_optimize():
    """Every option of `optimize` is declared in the table (a new option must be too)."""
    from mountopt.cli import optimize_cmd as oc

    names = {p.name for p in oc.optimize_cmd.params}
    declared = set(oc.ALWAYS).union(*oc.TARGET_OPTIONS.values())
    assert names == declared, names ^ declared


# -- class 8: bounded constraint values ---------------------------------------------------
CONSTRAINTS = [
    ("freq:z<=-5", "a frequency limit"), ("freq:z>=0", "a frequency limit"),
    ("freq:z<=inf", "finite"), ("freq:z<=nan", "finite"), ("freq:rx>=5000", "1000 Hz"),
    ("ke:z>=0", "fraction"), ("ke:z>=1.5", "fraction in (0, 1]"), ("ke:z>=-0.5", "fraction"),
    ("ke:z<=1", "(0, 1)"), ("ke:z>=nan", "finite"), ("ke:q>=0.5", "not a mode label"),
    ("tra_angle<=90deg", "(0, 90) deg"), ("tra_angle<=0", "(0, 90) deg"),
    ("tra_angle>=-5deg", "(0, 90) deg"), ("tra_angle<=2", "(0, 90) deg"),
    ("tra_force<=-1", "force per radian"), ("tra_force<=inf", "finite"),
    ("tra_force<=1e20", "force per radian"), ("freq:z=5", "must be ke:DIR>=F"),
]


@pytest.mark.parametrize("text, fragment", CONSTRAINTS, ids=[c for c, _ in CONSTRAINTS])
def test_modal_constraint_values_are_bounded(reached, text, fragment):
    """`--constraint freq:z<=-5` ran 200 IPOPT iterations; every value of the
    mount-system constraint grammar is bounded while the options are read."""
    refused(run(*DECOUPLE, "--constraint", text), reached, "--constraint", text, fragment)
    # the same in a combined design (a force target with the modal rows)
    reached.clear()
    refused(run(*SPATIAL, "--constraint", text), reached, "--constraint", text, fragment)


def test_periodic_constraints_with_decouple_name_the_constraint(reached):
    refused(run(*DECOUPLE, "--constraint", "speed_fluctuation<=0.05"), reached,
            "--constraint speed_fluctuation<=0.05", "force target")


# -- class 8: ties join keys of the same unit --------------------------------------------
TIES = [
    ("mount.engine.k_w=mount.engine.c_w", ["N s/m", "N/m", "same unit"]),
    ("mount.engine.k_w=mount.transmission.x", ["mount.transmission.x", "same unit"]),
    ("mount.engine.x=mount.engine.rx", ["rad", "same unit"]),
    ("mount.engine.k_w=mount.engine.k_u=mount.torque_rod.c_u", ["mount.torque_rod.c_u"]),
    ("mount.engine.k_w=-mount.transmission.k_w", ["-mount.transmission.k_w",
                                                  "cannot be negative"]),
]


@pytest.mark.parametrize("tie, fragments", TIES, ids=[t for t, _ in TIES])
def test_ties_join_keys_of_the_same_unit(reached, tie, fragments):
    free = "mount.engine.k_w,mount.engine.x"
    refused(run(*DECOUPLE, "--free", free, "--tie", tie), reached, "--tie", *fragments)
    reached.clear()
    refused(run(*DECOUPLE, "--free", free, "--tie", tie, "--show-bounds"), reached,
            "--tie", *fragments)


def test_ties_of_one_unit_still_work(reached):
    result = run(*DECOUPLE, "--free", "mount.engine.k_w,mount.engine.y", "--tie",
                 "mount.engine.k_w=mount.transmission.k_w", "--tie",
                 "mount.engine.y=-mount.torque_rod.y", "--show-bounds")
    assert result.exit_code == 0, result.stderr
    assert "mount.transmission.k_w" in result.stdout and "-mount.torque_rod.y" in result.stdout
    accepted(run(*DECOUPLE, "--free", "mount.engine.k_w", "--tie",
                 "mount.engine.k_w=mount.transmission.k_w"), reached, "MountDesignProblem")


# -- class 8: a mount fit beyond its error bound, datasheet rates out of range ----------
FREQS = np.geomspace(1.0, 100.0, 12)


def _datasheet(path, stiffness, loss=None, comment_lines: int = 0) -> str:
    loss = np.full(len(FREQS), 5.0) if loss is None else loss
    rows = [f"{f:.4g},{k},{d:.4g}" for f, k, d in zip(FREQS, stiffness, loss, strict=True)]
    text = "".join(f"# comment {i}\n" for i in range(comment_lines))
    path.write_text(text + "frequency_hz,stiffness_N_per_m,loss_angle_deg\n"
                    + "\n".join(rows) + "\n")
    return str(path)


# (values, engine options, comment lines above the header, the bad value's file line)
@pytest.mark.parametrize("values, engine, comments, line, key", [
    (["1e300"] * 12, [], 0, 2, "mounts.k"),
    # two comment lines, the header on line 3, data row i (from 0) on line 4 + i
    (["2e5"] * 3 + ["2e12"] + ["2e5"] * 8, [], 2, 7, "mounts.k"),
    (["2e5"] * 11 + ["5e9"], ["--engine", "inline4-transverse", "--name", "engine"], 0, 13,
     "mount.engine.k_w"),
    (["2e5"] * 4 + ["1e10"] + ["2e5"] * 7,
     ["--engine", "inline4-transverse", "--name", "torque_rod", "--direction", "u"], 0, 6,
     "mount.torque_rod.k_u"),
], ids=["1e300", "2e12 after comments", "spatial 5e9", "spatial k_u 1e10"])
def test_datasheet_rates_outside_the_schema_range_are_refused(tmp_path, reached, values,
                                                              engine, comments, line, key):
    sheet = _datasheet(tmp_path / "sheet.csv", values, comment_lines=comments)
    before = digest(sheet)
    out = tmp_path / "e.toml"
    bad = next(v for v in values if float(v) > 1e6)
    refused(run("mount", "fit", sheet, "--model", "maxwell:2", "--out", out, *engine),
            reached, f"datasheet {sheet}, line {line}", "stiffness_N_per_m",
            f"{float(bad):g}", key)
    assert not out.exists() and digest(sheet) == before


@pytest.mark.parametrize("stiffness, loss, model", [
    (np.full(12, 1e11), None, "maxwell:2"),  # in mounts.k's range, beyond any fit's
    (np.where(np.arange(12) % 2 == 0, 1e5, 1e8), None, "maxwell:3"),  # a zigzag
    (np.full(12, 2e5), np.where(np.arange(12) % 2 == 0, 1.0, 80.0), "hydraulic"),
], ids=["1e11", "zigzag stiffness", "zigzag loss angle"])
def test_a_fit_beyond_its_error_bound_is_exit_1_and_writes_nothing(tmp_path, stiffness,
                                                                   loss, model):
    from mountopt.design.mount_fit import MAX_LOSS_ANGLE_RMS_ERROR_DEG, MAX_RMS_ERROR_PERCENT

    sheet = _datasheet(tmp_path / "sheet.csv", [f"{k:g}" for k in stiffness], loss)
    before = digest(sheet)
    out, png = tmp_path / "e.toml", tmp_path / "fit.png"
    for extra in ([], ["--json", "--plot", png]):
        result = run("mount", "fit", sheet, "--model", model, "--out", out, *extra)
        line = one_line_error(result, f"datasheet {sheet}", f"no {model} fit", "rms error",
                              f"the bound is {MAX_RMS_ERROR_PERCENT:g} % and "
                              f"{MAX_LOSS_ANGLE_RMS_ERROR_DEG:g} deg", "nothing written",
                              code=1, quiet_stdout=True)
        rms = float(line.split("rms error ")[1].split(" %")[0])
        deg = float(line.split("(stiffness) and ")[1].split(" deg")[0])
        assert rms > MAX_RMS_ERROR_PERCENT or deg > MAX_LOSS_ANGLE_RMS_ERROR_DEG
    assert not out.exists() and not png.exists() and digest(sheet) == before


def test_check_fit_passes_a_fit_within_the_bound_and_names_a_failed_one():
    """The library's check: the errors are recomputed here from the fitted curve."""
    from mountopt.design.mount_fit import (
        MAX_RMS_ERROR_PERCENT,
        Datasheet,
        check_fit,
        fit_mount,
        synthetic_datasheet,
    )
    from mountopt.model.mount_models import MountModel

    par = dict(k=3e5, c=0.0, k1=5e4, tau1=2e-4, k2=1e5, tau2=2e-3)
    good = fit_mount(synthetic_datasheet(MountModel("maxwell", 2), par, FREQS, 0.02, 0.5),
                     "maxwell:2")
    check_fit(good)
    bad = fit_mount(Datasheet(FREQS, np.full(12, 1e11), np.full(12, 5.0), None, "s.csv"),
                    "maxwell:2")
    rms = 100 * np.sqrt(np.mean((bad.stiffness / 1e11 - 1) ** 2))
    assert rms > MAX_RMS_ERROR_PERCENT
    with pytest.raises(NotConvergedError, match="no maxwell:2 fit") as err:
        check_fit(bad)
    assert "\n" not in str(err.value) and "at a bound of the search" in str(err.value)


# -- class 8: relative tolerances on a zero nominal --------------------------------------
@pytest.mark.parametrize("spec", ["+-15%", "normal:5%"])
def test_relative_tolerance_on_a_zero_nominal_is_refused(tmp_path, reached, spec):
    """mounts.height is 0 in the paper's engine: +-15 % of it is no tolerance."""
    assert load_engine(None).get("mounts.height") == 0.0
    out = tmp_path / "r.csv"
    for args in (["robust", "--tolerance", f"mounts.height={spec}", "--out", out],
                 ["optimize", "--robust", "corners", "--tolerance", f"mounts.height={spec}"]):
        refused(run(*args), reached, f"--tolerance mounts.height={spec}", "is 0",
                "give an absolute one", "+-0.01")
    # a wildcard that matches a zero nominal among others names that key
    refused(run("robust", "--engine", "inline4-transverse", "--tolerance",
                f"mount.*.y={spec}", "--out", out), reached, "mount.engine.y", "is 0")
    assert not out.exists()


def test_engine_file_tolerances_go_through_the_same_check(tmp_path, reached):
    base = tmp_path / "base.toml"
    assert run("engine", "export", "--out", base).exit_code == 0
    engine = tmp_path / "tol.toml"
    engine.write_text(base.read_text() + '\n[tolerances]\n"mounts.k" = "+-10%"\n'
                      '"mounts.height" = "+-15%"\n')
    before = digest(engine)
    out = tmp_path / "r.csv"
    refused(run("robust", "--engine", engine, "--out", out), reached,
            "[tolerances] mounts.height=+-15%", "is 0", "absolute")
    refused(run("optimize", "--engine", engine, "--robust", "corners"), reached,
            "[tolerances] mounts.height", "is 0")
    assert not out.exists() and digest(engine) == before
    engine.write_text(base.read_text() + '\n[tolerances]\n"mounts.height" = "+-0.01"\n')
    accepted(run("robust", "--engine", engine, "--out", out), reached, "robustness")


@pytest.mark.parametrize("args, fragments", [
    (["--tolerance", "mounts.k=+-5%", "--tolerance", "mounts.k=+-10%"],
     ["mounts.k", "has a tolerance already"]),
    (["--tolerance", "mounts.*=+-5%", "--tolerance", "mounts.c=+-10%"],
     ["mounts.c", "has a tolerance already"]),
    (["--tolerance", "mounts.k=uniform:1e5:2e5"], ["uniform:1e5:2e5", "outside"]),
    (["--tolerance", "mounts.k=+-5%", "--tolerance", "mounts.c=+-5%", "--tolerance-group",
      "a=mounts.*", "--tolerance-group", "b=mounts.c"], ["--tolerance-group b=mounts.c",
                                                         "in group a already"]),
])
def test_tolerances_given_twice_or_off_nominal_are_refused(tmp_path, reached, args,
                                                            fragments):
    refused(run("robust", *args, "--out", tmp_path / "r.csv"), reached, *fragments)


# -- class 8: empty or repeated lists -----------------------------------------------------
@pytest.mark.parametrize("text, fragment", [
    ("", "at least one metric"), (" , ", "at least one metric"),
    ("speed_fluctuation,,roll_amplitude_rad", "empty name"),
    ("speed_fluctuation,speed_fluctuation", "twice"),
])
def test_robust_metrics_list_must_name_metrics(tmp_path, reached, text, fragment):
    refused(run("robust", "--tolerance", "mounts.k=+-5%", "--metrics", text, "--out",
                tmp_path / "r.csv"), reached, "--metrics", fragment)


@pytest.mark.parametrize("args, fragments", [
    (["optimize", "--speed-rpm", "3000,3000"], ["--speed-rpm = 3000,3000", "twice"]),
    (["optimize", "--speed-rpm", "1000,3000,1000", "--aggregate", "sum"],
     ["--speed-rpm", "1000 r/min twice"]),
    ([*DECOUPLE, "--frequency-window", "5", "--speed-rpm", "2000,2000"],
     ["--speed-rpm", "twice"]),
    (["pareto", "--speed-rpm", "3000,3000", "--out", "{tmp}/f.csv"],
     ["--speed-rpm", "twice"]),
    (["sweep", "--vary", "mounts.k=1e5,1e5", "--out", "{tmp}/s.csv"],
     ["--vary mounts.k = 1e5,1e5", "twice"]),
    (["sweep", "--vary", "mounts.k=1e5,2e5", "--speed-rpm", "3000,3000", "--out",
      "{tmp}/s.csv"], ["--speed-rpm = 3000,3000", "twice"]),
    (["sweep", "--vary", "mounts.k=1e5,2e5", "--log", "mounts.k", "--out", "{tmp}/s.csv"],
     ["--log mounts.k", "list", "does not change"]),
])
def test_repeated_values_and_ignored_spacing_are_refused(tmp_path, reached, args,
                                                         fragments):
    refused(run(*[a.format(tmp=tmp_path) for a in args]), reached, *fragments)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, fragments", [
    (["optimize", "--bound", "k=1e5:2e5", "--bound", "mounts.k=1e5:3e5"],
     ["--bound mounts.k=1e5:3e5", "has a bound already", "k=1e5:2e5"]),
    ([*DECOUPLE, "--bound", "mount.engine.k_w=1e5:3e5", "--bound",
      "mount.engine.k_w=2e5:3e5"], ["--bound mount.engine.k_w=2e5:3e5", "already"]),
    (["pareto", "--bound", "c=100:900", "--bound", "c=200:800", "--out", "{tmp}/f.csv"],
     ["--bound c=200:800", "already"]),
    ([*DECOUPLE, "--free", "mount.engine.k_w,mount.engine.k_w"],
     ["--free mount.engine.k_w", "twice"]),
    ([*DECOUPLE, "--free", "mount.*.k_w,mount.engine.k_w"],
     ["--free mount.engine.k_w", "pattern"]),
    ([*DECOUPLE, "--free", "mount.*.k_w,mount.engine.k_?,mount.*.k_w"],
     ["--free mount.*.k_w", "twice"]),
    ([*DECOUPLE, "--free", "mount.engine.k_w,mount.engine.k_[w]"],
     ["--free mount.engine.k_[w]", "adds no variable"]),
    ([*DECOUPLE, "--constraint", "ke:z>=0.5", "--constraint", "ke:z>=0.6"],
     ["--constraint = ke:z>=0.6", "a second ke:z >= limit"]),
    ([*DECOUPLE, "--constraint", "tra_force<=10", "--constraint", "tra_force<=20"],
     ["--constraint = tra_force<=20", "second"]),
    (["robust", "--tolerance", "mounts.k=+-5%", "--speed-rpm", "2000,2000", "--out",
      "{tmp}/r.csv"], ["--speed-rpm = 2000,2000", "twice"]),
])
def test_an_option_repeated_for_the_same_thing_is_refused(tmp_path, reached, args,
                                                          fragments):
    """The later --bound of a key, a --free name given twice or already matched by a
    pattern, a second limit of one kind: never the last one silently."""
    refused(run(*[a.format(tmp=tmp_path) for a in args]), reached, *fragments)
    assert list(tmp_path.iterdir()) == []


def test_bounds_and_limits_of_different_things_still_work(reached):
    accepted(run(*DECOUPLE, "--free", "mount.*.k_w,mount.engine.rx", "--bound",
                 "mount.engine.k_w=1e5:3e5", "--bound", "mount.transmission.k_w=1e5:3e5",
                 "--constraint", "freq:z>=5", "--constraint", "freq:z<=20"), reached,
             "MountDesignProblem")


@pytest.mark.parametrize("args, fragments", [
    (["--piston-area", "0.01"], ["--piston-area = 0.01", "--model hydraulic",
                                 "maxwell:3"]),
    (["--model", "maxwell:2", "--compliance-lower", "2e-8"],
     ["--compliance-lower = 2e-08", "--model hydraulic"]),
    (["--direction", "u"], ["--direction = u", "spatial engine"]),
    (["--direction", "w"], ["--direction = w", "spatial engine"]),
])
def test_mount_fit_options_its_model_does_not_use_are_refused(tmp_path, reached, args,
                                                              fragments):
    sheet = _datasheet(tmp_path / "sheet.csv", ["2e5"] * 12)
    before = digest(sheet)
    out = tmp_path / "e.toml"
    refused(run("mount", "fit", sheet, "--out", out, *args), reached, *fragments)
    assert not out.exists() and digest(sheet) == before


def test_mount_fit_options_its_model_uses_still_work(tmp_path, reached):
    sheet = _datasheet(tmp_path / "sheet.csv", ["2e5"] * 12)
    accepted(run("mount", "fit", sheet, "--model", "hydraulic", "--piston-area", "0.004",
                 "--compliance-lower", "2e-8", "--out", tmp_path / "e.toml"), reached,
             "fit_mount")
    reached.clear()
    accepted(run("mount", "fit", sheet, "--engine", "inline4-transverse", "--name", "engine",
                 "--direction", "u", "--out", tmp_path / "e.toml"), reached, "fit_mount")


def test_lists_used_as_given_still_work(tmp_path, reached):
    accepted(run("sweep", "--vary", "mounts.k=1e5:2e5:3", "--log", "mounts.k", "--out",
                 tmp_path / "s.csv"), reached, "sweep")
    reached.clear()
    accepted(run("sweep", "--vary", "mounts.k=1e5,2e5", "--log", "mounts.k", "--sample",
                 "lhs:4", "--out", tmp_path / "s.csv"), reached, "sweep")
    reached.clear()
    accepted(run("robust", "--tolerance", "mounts.k=+-5%", "--metrics",
                 "speed_fluctuation, roll_amplitude_rad", "--out", tmp_path / "r.csv"),
             reached, "robustness")


def test_refusals_are_json_free_and_single_line_for_json_requests(reached):
    """--json does not change a refusal: one line, nothing (no JSON) on stdout."""
    result = run(*DECOUPLE, "--json", "--frequency-window", "6:inf")
    refused(result, reached, "--frequency-window")
    with pytest.raises(json.JSONDecodeError):
        json.loads(result.stdout)


@pytest.mark.parametrize("args, named", [
    (["--target", "decouple"], "--target decouple"),
    (["--constraint", "ke:rx>=0.9"], "--constraint ke:rx>=0.9"),
    (["--constraint", "freq:z<=20"], "--constraint freq:z<=20"),
    (["--free", "mount.*.k_w"], "--free mount.*.k_w"),
    (["--frequency-window", "6:16"], "--frequency-window"),
])
def test_a_planar_engine_names_the_option_that_asked_for_a_mount_system(args, named):
    """Issue 26 class 10: the refusal names the option that made the request a
    mount-system design, not only that it needs a spatial engine."""
    res = CliRunner().invoke(main, ["optimize", *args])
    one_line_error(res, named, "six-degree-of-freedom body", "'planar'")
