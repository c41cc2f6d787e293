"""`mountopt modes` and `mountopt static` never print NaN or inf with exit 0 (issue 26,
class B).

Over the built-in engines and extreme but valid layouts (rates and dampers at the ends
of their plausible ranges, a mount 5 m out, hydromounts with heavy damping) every text,
``--json`` and ``--out`` CSV output is scanned: exit 0 and only finite numbers (the one
documented blank: an over-damped mode's ``damped_frequency_hz`` cell, which the
``overdamped`` column flags). What is refused is refused on one line, exit 2, naming the
option or key and the value: loads outside the plausible ranges (``--torque`` within
+/- 1e5 N m, ``--accel`` within +/- 100 g), an ill-conditioned mount set, and
``static`` on the planar engine.
"""

from __future__ import annotations

import io
import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main

I4 = "inline4-transverse"
I4_MOUNTS = ("engine", "transmission", "torque_rod")
PAPER_MOUNTS = ("A_front", "A_rear", "B_front", "B_rear")
HYD = {"piston_area_w": 5e-3, "compliance_upper_w": 8e-11, "compliance_lower_w": 1e-8,
       "track_inertance_w": 2e6, "track_resistance_w": 1.2e8}


def _all(mounts, keys, value):
    return {f"mount.{m}.{k}": value for m in mounts for k in keys}


#: (engine, overrides): every one valid (inside the key ranges and the mount-set bound)
LAYOUTS = {
    "karabulut2012": ("karabulut2012", {}),
    "karabulut2012-spatial": ("karabulut2012-spatial", {}),
    "inline4-transverse": (I4, {}),
    "planar stiffest mounts": ("karabulut2012", {"mounts.k": 1e12}),
    "planar heaviest damping": ("karabulut2012", {"mounts.c": 1e8}),
    "planar undamped lateral": ("karabulut2012", {"mounts.c": 0.0, "mounts.c_lateral": 0.0,
                                                  "model.lateral": True,
                                                  "model.formulation": "consistent"}),
    "stiffest mounts": (I4, _all(I4_MOUNTS, ("k_u", "k_v", "k_w"), 1e9)),
    "soft mounts 1e3": (I4, _all(I4_MOUNTS, ("k_u", "k_v", "k_w"), 1e3)),
    "heaviest damping": (I4, _all(I4_MOUNTS, ("c_u", "c_v", "c_w"), 1e7)),
    "undamped": (I4, _all(I4_MOUNTS, ("c_u", "c_v", "c_w"), 0.0)),
    "c_w 1e5 everywhere": (I4, _all(I4_MOUNTS, ("c_w",), 1e5)),
    "engine mount 5 m out": (I4, {"mount.engine.x": -5.0, "mount.engine.c_w": 2e4}),
    "torque rod far out": (I4, {"mount.torque_rod.y": 5.0, "mount.torque_rod.z": -5.0}),
    "paper spatial c_w 1e5": ("karabulut2012-spatial", _all(PAPER_MOUNTS, ("c_w",), 1e5)),
    "hydromount heavily damped": (I4, {"mount.engine.model_w": "hydraulic",
                                       **{f"mount.engine.{k}": v for k, v in HYD.items()},
                                       "mount.transmission.model_u": "maxwell",
                                       "mount.transmission.k1_u": 4e4,
                                       "mount.transmission.tau1_u": 2e-3,
                                       **_all(("engine", "transmission"), ("c_w",), 2e4)}),
}

#: a NaN or inf token as Python, numpy, pandas or click would print it
NONFINITE = re.compile(r"(?i)(?<![a-z])[-+]?(nan|inf|infinity)(?![a-z])")


def _args(engine, overrides):
    out = ["--engine", engine]
    for k, v in overrides.items():
        text = json.dumps(v) if isinstance(v, (str, bool)) else repr(v)
        out += ["--set", f"{k}={text}"]
    return out


def _run(*args):
    r = CliRunner().invoke(main, list(args))
    assert "Traceback" not in r.output + r.stderr, r.output + r.stderr
    return r


def _finite_json(text):
    def refuse(const):
        raise AssertionError(f"{const} in the JSON output")

    doc = json.loads(text, parse_constant=refuse)

    def walk(x):
        if isinstance(x, float):
            assert math.isfinite(x)
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    walk(doc)
    return doc


@pytest.mark.parametrize("case", list(LAYOUTS))
def test_modes_outputs_are_finite(tmp_path, case):
    engine, overrides = LAYOUTS[case]
    args = _args(engine, overrides)
    text = _run("modes", *args)
    assert text.exit_code == 0, text.output
    assert not NONFINITE.search(text.stdout), text.stdout
    csv = tmp_path / "modes.csv"
    js = _run("modes", *args, "--json", "--out", str(csv))
    assert js.exit_code == 0, js.output
    doc = _finite_json(js.stdout)
    over = doc["overdamped"]
    assert [v is None for v in doc["damped_frequencies_hz"]] == over
    assert [v is not None for v in doc["real_roots_per_s"]] == over
    assert all(v is not None for v in doc["damping_ratios"] + doc["frequencies_hz"])
    raw = csv.read_text()
    assert not NONFINITE.search(raw), raw
    table = pd.read_csv(io.StringIO(raw))
    assert table["overdamped"].tolist() == over
    blank = table.isna()
    assert blank["damped_frequency_hz"].tolist() == over
    assert not blank.drop(columns="damped_frequency_hz").to_numpy().any()
    numbers = table.drop(columns="damped_frequency_hz").select_dtypes("number")
    assert numbers.shape[1] >= 18 and np.isfinite(numbers.to_numpy()).all()
    assert np.isfinite(table["damped_frequency_hz"].dropna().to_numpy()).all()
    print(case, "over-damped:", over, "damped (Hz):", doc["damped_frequencies_hz"])


@pytest.mark.parametrize("case", [c for c in LAYOUTS if LAYOUTS[c][0] != "karabulut2012"])
def test_static_outputs_are_finite(case):
    """The largest loads allowed (+/- 1e5 N m, 100 g on each axis) on every spatial
    layout: exit 0, finite."""
    engine, overrides = LAYOUTS[case]
    loads = ["--torque", "1e5", "--torque", "-1e5", "--accel", "100,-100,100",
             "--accel", "-100,100,-100"]
    text = _run("static", *_args(engine, overrides), *loads)
    assert text.exit_code == 0, text.output
    assert not NONFINITE.search(text.stdout), text.stdout
    js = _run("static", *_args(engine, overrides), *loads, "--json")
    assert js.exit_code == 0, js.output
    assert len(_finite_json(js.stdout)["cases"]) == 5


@pytest.mark.parametrize("case", [c for c in LAYOUTS if LAYOUTS[c][0] == "karabulut2012"])
def test_static_refuses_the_planar_engine(case):
    engine, overrides = LAYOUTS[case]
    for extra in ([], ["--json"]):
        one_line_error(_run("static", *_args(engine, overrides), *extra),
                       "--engine karabulut2012", 'model.dof = "planar"', "model.dof = \"spatial\"",
                       quiet_stdout=True)


def test_static_refuses_the_default_engine():
    one_line_error(_run("static"), "--engine karabulut2012", 'model.dof = "planar"',
                   "karabulut2012-spatial", quiet_stdout=True)


@pytest.mark.parametrize("value", ["1e308", "-1e308", "100001", "inf", "nan"])
def test_torque_outside_the_plausible_range(value):
    one_line_error(_run("static", "--engine", I4, f"--torque={value}"), "--torque", value,
                   "100000", "N m", quiet_stdout=True)


@pytest.mark.parametrize("value", ["1e308,0,0", "0,0,-100.5", "0,inf,0", "0,0"])
def test_accel_outside_the_plausible_range(value):
    one_line_error(_run("static", "--engine", I4, f"--accel={value}"), "--accel", value,
                   "100 g", quiet_stdout=True)


def test_range_stated_in_help():
    out = _run("static", "--help").stdout
    assert "+/- 1e5" in out and "+/- 100 g" in out


ILL = {**_all(("engine", "transmission"), ("k_u", "k_v", "k_w"), 1e-3)}  # issue 26


@pytest.mark.parametrize("command", ["static", "modes"])
def test_ill_conditioned_mount_set_refused(command):
    """Two of the three mounts at 1e-3 N/m: the softest motion of the scaled stiffness has
    2.6e-9 of the stiffest (static printed a 257 km deflection); refused below 1e-7."""
    err = one_line_error(_run(command, *_args(I4, ILL)), "[[mount]]", "ill-conditioned",
                         "2.6e-09", "1e-7", "mount.engine.k_u = 0.001 N/m",
                         quiet_stdout=True)
    print(err)


def test_mount_set_bound_leaves_physical_sets_alone():
    """The softest physical sets named in docs/engine_format.md pass: rubber at 1e4 N/m
    beside a 1e7 N/m mount, and a torque rod at 1e3 N/m in its soft directions."""
    soft_beside_stiff = {**_all(("engine",), ("k_u", "k_v", "k_w"), 1e7),
                         **_all(("transmission", "torque_rod"), ("k_u", "k_v", "k_w"), 1e4)}
    soft_rod = {"mount.torque_rod.k_v": 1e3, "mount.torque_rod.k_w": 1e3,
                **_all(("engine", "transmission"), ("k_u", "k_v", "k_w"), 1e7)}
    for overrides in (soft_beside_stiff, soft_rod):
        r = _run("static", *_args(I4, overrides))
        assert r.exit_code == 0, r.output
