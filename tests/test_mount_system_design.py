"""Mount-system design (issue 14, "What must be shown"):

* known optimum: a symmetric V arrangement (two inclined mounts per cross-section,
  mirror images) on a body with a diagonal inertia tensor; the optimiser, the mount
  angle its only variable and the y and rx shares its decoupling target, returns the
  focalisation angle of docs/optimize.md section 8,
  ``h (r tan^2 a + 1) = b (r - 1) tan a`` (r = k_w / k_v), to 1e-6;
* an infeasible request (a frequency window above what rates within 5 x the baseline
  reach) ends as not converged, exit 1, the unmet constraint named;
* design variables: patterns, ties (also mirrored), default bounds, --show-bounds.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.design.mount_design import design_mount_system
from mountopt.design.mount_rows import MountSystemSpec
from mountopt.design.mount_variables import mount_variables
from spatial_engines import decoupled_data, engine_from

B, H, K_P, K_Q = 0.2, 0.05, 3.0e5, 1.0e5  # half track, depth below G (m), k_w, k_v (N/m)
START = math.radians(20.0)


def focal_angle(b: float, h: float, r: float) -> float:
    """The smaller root of ``h r t^2 - b (r - 1) t + h = 0``, t = tan(angle)."""
    t = (b * (r - 1) - math.sqrt(b**2 * (r - 1) ** 2 - 4 * h**2 * r)) / (2 * h * r)
    return math.atan(t)


def v_engine(tmp_path):
    """decoupled_data's body (diagonal inertia at G, G at y = z = 0) on four mounts:
    a V pair at x_G +- 0.2 m, each pair at y = +-B, H below G, rates (2e5, K_Q, K_P),
    inclined by +-START about x (axis w leaning towards the plane of symmetry)."""
    data = decoupled_data()
    x_g = data["powertrain"]["centre_of_mass"][0]
    data["mount"] = [
        {"name": f"{side}{end}", "x": x_g + dx, "y": s * B, "z": -H, "k_u": 2.0e5,
         "k_v": K_Q, "k_w": K_P, "c_u": 100.0, "c_v": 100.0, "c_w": 100.0, "rx": s * START}
        for side, s in (("left", 1), ("right", -1)) for end, dx in (("F", 0.2), ("R", -0.2))]
    return engine_from(tmp_path, data)


TIE = ("mount.leftF.rx", ["mount.leftR.rx", "-mount.rightF.rx", "-mount.rightR.rx"])


def test_focalisation_angle_is_the_textbook_formula(tmp_path):
    engine = v_engine(tmp_path)
    res = design_mount_system(engine, MountSystemSpec(decouple=True,
                                                      decouple_modes=["y", "rx"]),
                              ["mount.leftF.rx"], ties=[TIE])
    assert res.converged, res.message
    want = focal_angle(B, H, K_P / K_Q)
    got = res.design["mount.leftF.rx"]
    print(f"focal angle {math.degrees(want):.9f} deg, optimiser {math.degrees(got):.9f} deg")
    # IPOPT's KKT tolerance 1e-10 on a share 1 - c (a - a*)^2: the stationarity
    # 2 c |a - a*| <= 1e-10 puts the angle within ~1e-10 rad; 1e-6 is the bar.
    assert abs(got - want) < 1e-6
    # The mirrored ties hold and the lateral and roll modes are pure (100 %).
    e = res.engine_optimum
    assert e.get("mount.rightR.rx") == pytest.approx(-got, abs=0)
    rows = {r["label"]: r for r in res.to_dict()["modes_optimum"]}
    assert rows["y"]["label_share_percent"] > 100 - 1e-6
    assert rows["rx"]["label_share_percent"] > 100 - 1e-6


def test_infeasible_window_exit_1_names_the_constraint():
    # Every rate <= 5 x its baseline: K <= 5 K0, so every frequency <= sqrt 5 x the
    # baseline's highest (11.98 Hz): 26.8 Hz < 30 Hz.
    res = CliRunner().invoke(main, ["optimize", "--engine", "inline4-transverse",
                                    "--target", "decouple", "--frequency-window", "30:40"])
    # No answer: exit 1, the diagnosis (IPOPT's status, the unmet rows) as the one
    # stderr line, nothing on stdout (README, exit status 1).
    err = one_line_error(res, "frequency mode", ">= 30 Hz", "no design is reported",
                         "Infeasible_Problem_Detected", code=1, quiet_stdout=True)
    assert "target decouple" in err


def test_cli_decouple_json_and_table(tmp_path):
    args = ["optimize", "--engine", "inline4-transverse", "--target", "decouple",
            "--frequency-window", "6:16", "--constraint", "ke:rx>=0.9"]
    res = CliRunner().invoke(main, [*args, "--json", "--plot", str(tmp_path / "ke.png")])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["converged"] and (tmp_path / "ke.png").stat().st_size > 0
    rows = {r["label"]: r for r in d["modes_optimum"]}
    assert rows["rx"]["label_share_percent"] >= 90 - 1e-4
    assert all(6 - 1e-6 <= r["frequency_hz"] <= 16 + 1e-6 for r in d["modes_optimum"])
    assert all(c["satisfied"] for c in d["check"])
    assert len(d["static_baseline"]) == len(d["static_optimum"]) == 1  # gravity
    # The README quotes this command's table (a selection, '...' for the rest). What
    # does not depend on which local optimum IPOPT reaches (the status, the baseline
    # columns, the requirements met) must be the command's output; the optimum's
    # columns are one local optimum's (the README says so) and are checked against the
    # requirements instead: every mode in the window, every share at least the quoted
    # smallest share's requirement (here: >= 90 % for rx; the rest improved).
    table = CliRunner().invoke(main, args)
    assert table.exit_code == 0, table.output
    out = table.output.rstrip("\n").splitlines()
    text = (ROOT / "README.md").read_text()
    start = text.index("```\ntarget decouple") + 4
    quoted = [x for x in text[start:text.index("```", start)].splitlines()
              if x and x != "..."]
    assert len(quoted) >= 10

    def stable(line: str) -> str:
        line = re.sub(r"Solve_Succeeded, \d+ iterations, [0-9.]+ s$", "Solve_Succeeded", line)
        line = re.sub(r"(share: [0-9.]+ %) -> [0-9.]+ %$", r"\1", line)
        if re.match(r"^\d\s", line):  # a mode row: mode, label, f and share before
            line = " ".join(line.split()[:4])
        return line

    assert [stable(x) for x in quoted] == [stable(x) for x in out
                                           if stable(x) in map(stable, quoted)]
    assert all(stable(x) in map(stable, out) for x in quoted)
    for row in d["modes_optimum"]:
        assert row["label_share_percent"] > min(
            r["label_share_percent"] for r in d["modes_baseline"])


ROOT = Path(__file__).resolve().parents[1]


def _without_time(line: str) -> str:
    return re.sub(r", [0-9.]+ s$", ", T s", line)


def test_variables_patterns_ties_and_default_bounds():
    engine = load_engine("inline4-transverse")
    variables, follow, eng = mount_variables(
        engine, ["mount.*.k_w", "mount.engine.x", "mount.torque_rod.ry"], {},
        [("mount.engine.k_w", ["mount.transmission.k_w"])])
    keys = [v.key for v in variables]
    assert keys == ["mount.engine.k_w", "mount.torque_rod.k_w", "mount.engine.x",
                    "mount.torque_rod.ry"]
    assert follow == {"mount.transmission.k_w": "mount.engine.k_w"}
    assert eng.get("mount.transmission.k_w") == 250000.0
    b = {v.key: (v.low, v.high) for v in variables}
    assert b["mount.engine.k_w"] == pytest.approx((5e4, 1.25e6))
    assert b["mount.engine.x"] == pytest.approx((-0.13, -0.03))
    ry = engine.get("mount.torque_rod.ry")
    assert b["mount.torque_rod.ry"] == pytest.approx((ry - math.pi / 6, ry + math.pi / 6))
    res = CliRunner().invoke(main, ["optimize", "--engine", "inline4-transverse",
                                    "--target", "decouple", "--show-bounds", "--bound",
                                    "mount.engine.k_w=1e5:3e5"])
    assert res.exit_code == 0 and "mount.engine.k_w" in res.output
    assert "100000" in res.output and "300000" in res.output
    bad = CliRunner().invoke(main, ["optimize", "--engine", "inline4-transverse",
                                    "--target", "decouple", "--free", "mount.engine.k_w",
                                    "--tie", "mount.transmission.k_w=mount.engine.k_w"])
    assert bad.exit_code == 2 and "first key must be a free variable" in bad.output


def test_static_rows_equal_mountopt_static():
    """The NLP's load-case rows (gravity, full torque 150 N m, a 3 g bump) at the
    baseline reproduce ``mountopt static``'s mount deflections and block rotations."""
    from mountopt.design.mount_design import MountDesignProblem
    from mountopt.model.spatial.static import LoadCase, static_cases

    engine = load_engine("inline4-transverse")
    spec = MountSystemSpec(torque_Nm=150.0, load_cases=[LoadCase("bump", (0, 0, -3))],
                           max_deflection=(0.01, 0.01, 0.01), max_rotation=0.05)
    pb = MountDesignProblem(engine, spec, ["mount.engine.k_w"])
    rows = {r["constraint"]: r["scaled_value"] for r in pb.report(pb.x0)}
    res = static_cases(engine, spec.cases())
    assert [r.case.name for r in res] == ["gravity", "full torque", "bump"]
    n = 0
    for r in res:
        for i, a in enumerate(("rx", "ry", "rz")):
            v = rows[f"static {a} <= 0.05 rad ({r.case.name})"]
            assert 0.05 * math.sqrt(1 + v) == pytest.approx(abs(r.block[3 + i]), rel=1e-9)
            n += 1
        for name, d in r.mounts.items():
            for i, a in enumerate("uvw"):
                v = rows[f"static deflection {name} {a} <= 10 mm ({r.case.name})"]
                want = abs(d["deflection_local_m"][i])
                assert 0.01 * math.sqrt(1 + v) == pytest.approx(want, rel=1e-9, abs=1e-14)
                n += 1
    assert n == 3 * (3 + 9)


def test_torque_roll_axis_alignment_and_elastic_decoupling():
    """tra_angle <= 5 deg and tra_force <= 1 kN/rad (baseline 8.7 deg, 31.5 kN/rad),
    rates and angles free: met, as `mountopt modes` recomputes them."""
    from mountopt.design.mount_design import tra_force

    engine = load_engine("inline4-transverse")
    spec = MountSystemSpec(decouple=True, constraints=[("tra_force", None, "<=", 1000.0),
                                                       ("tra_angle", None, "<=",
                                                        math.radians(5.0))])
    res = design_mount_system(engine, spec, ["mount.*.k_?", "mount.*.r?"])
    assert res.converged, res.message
    assert tra_force(res.modes_optimum) <= 1000.0 * (1 + 1e-6)
    assert res.modes_optimum.roll_axis_angle_deg <= 5.0 * (1 + 1e-6)
    assert all(c["satisfied"] for c in res.check)


def test_bad_mount_system_requests_exit_2():
    base = ["optimize", "--engine", "inline4-transverse", "--target", "decouple"]
    for extra, text in ((["--load-case", "bump=0,0", "--max-deflection", "5mm"],
                         "NAME=AX,AY,AZ"),
                        (["--constraint", "ke:rz>=1.5"], "fraction in (0, 1]"),
                        (["--constraint", "ke:roll>=0.5"], "not a mode label"),
                        (["--frequency-window", "16:6"], "0 <= LO < HI"),
                        (["--torque", "150"], "give the limits too"),
                        (["--max-deflection", "-1mm"], "must be > 0")):
        res = CliRunner().invoke(main, [*base, *extra])
        assert res.exit_code == 2, (extra, res.output)
        assert text in res.output, (extra, res.output)
    planar = CliRunner().invoke(main, ["optimize", "--target", "decouple"])
    assert planar.exit_code == 2 and "model.dof = \"spatial\"" in planar.output



def test_free_key_pattern_goes_to_the_mount_system_design():
    """`--free 'mount.*.k_w'` is a mount-system request (only that design expands key
    patterns); a plain key list is not."""
    from mountopt.cli import mount_design_cmd as mdc

    none = {k: None for k in mdc.PARAMS}
    assert mdc.wanted("min:transmitted_force_z_rms_N", none, [], "mount.*.k_w")
    assert mdc.wanted(None, none, [], "mount.engine.k_?")
    assert not mdc.wanted("min:transmitted_force_z_rms_N", none, [], "mount.engine.k_w")
    assert not mdc.wanted(None, none, [], None)
