"""Several cylinder-pressure traces for different speeds and loads (``[[gas.traces]]``).

The model interpolates the Fourier coefficients piecewise-linearly in the
instantaneous crank speed (r/min) and in ``gas.load``, held at the end traces beyond
the table (docs/pressure.md, "Several traces"). Checked here: the single-series form
is unchanged; the model's pressure equals each trace at its speed/load, the linear
mix between them and the nearest trace beyond; identical traces reproduce the
single-series periodic solution; and the load torque against speed follows the
traces, within a bound set by the cycle's speed fluctuation.

Reference coefficients come from the Table 1 CSV file read here with the csv module,
not through the code under test.
"""

from __future__ import annotations

import csv
import math
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from click.testing import CliRunner

import mountopt
from mountopt.cli import main
from mountopt.cli.common import warn_at_speeds
from mountopt.description.engine import EngineError, engine_to_toml, load_engine
from mountopt.model.cylinders import cylinders
from mountopt.model.gas import GasTable, gas_pressure, hat_weights, piston_area
from mountopt.model.params import Params
from mountopt.model.pressure import gas_coefficients, gas_traces, trace_range_warning


def _table1_kpa() -> tuple[np.ndarray, np.ndarray]:
    text = (resources.files("mountopt.data") / "karabulut2012_gas.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    a = np.array([float(r["A_k"]) for r in rows])
    b = np.array([float(r["B_k"]) for r in rows[1:]])
    return a, b


A1, B1 = _table1_kpa()  # kPa, Table 1 (20 harmonics)
BASE = load_engine()


def trace(speed, scale=1.0, load=None, harmonics=20):
    """A [[gas.traces]] entry: Table 1 times ``scale``, truncated to ``harmonics``."""
    out = {"speed_rpm": speed, "a": list(scale * A1[:harmonics + 1]),
           "b": list(scale * B1[:harmonics])}
    if load is not None:
        out["load"] = load
    return out


def traces_engine(traces, **values):
    return BASE.with_values({"gas.file": None, "gas.traces": traces, **values})


def single_engine(scale=1.0, harmonics=20):
    return BASE.with_values({"gas.file": None, "gas.a": list(scale * A1[:harmonics + 1]),
                             "gas.b": list(scale * B1[:harmonics])})


def model_pressure(engine, gas=None):
    """f(theta, rpm, load) -> (p_1, p_2) in Pa: the cylinder pressures the model uses
    (cylinder force over crown area at a numeric bore), via ``cylinders()``."""
    keys = engine.numeric_keys()
    th, thd, load = ca.SX.sym("th"), ca.SX.sym("thd"), ca.SX.sym("load")
    values = [float(engine.get(k)) for k in keys]
    vec = ca.vertcat(*[load if k == "gas.load" else values[i] for i, k in enumerate(keys)])
    P = Params(keys, vec)
    cyls = cylinders(th, thd, 0.0, P, GasTable.from_engine(engine) if gas is None else gas[0],
                     None if gas is None else gas[1])
    f = ca.Function("p", [th, thd, load], [c.cylinder_force for c in cyls])
    area = float(piston_area(engine.geometry.bore))

    def p(theta, rpm, load_value=1.0):
        out = f(theta, rpm * math.pi / 30, load_value)
        return np.array([float(v) / area for v in out])

    return p, f


THETAS = np.linspace(0, 4 * np.pi, 37)


def pressures(p, rpm, load=1.0):
    return np.array([p(t, rpm, load) for t in THETAS])


# -- the single series is unchanged ------------------------------------------------
def test_builtin_engine_pressure_is_table1_exactly():
    a, b = gas_coefficients(BASE)
    np.testing.assert_array_equal(a, A1 * 1e3)
    np.testing.assert_array_equal(b, B1 * 1e3)
    table = GasTable.from_engine(BASE)
    assert table.single and table.a.shape == (1, 1, 21)
    # The model's cylinder force with the table equals the old call with (a, b)
    # bit for bit, at any speed and load.
    _, f_new = model_pressure(BASE)
    _, f_old = model_pressure(BASE, (A1 * 1e3, B1 * 1e3))
    fire = BASE.geometry.firing_interval
    area = float(piston_area(BASE.geometry.bore))
    for theta in THETAS:
        for rad_s in (0.0, 100.0, 314.159, 600.0):
            new = [float(v) for v in f_new(theta, rad_s, 0.3)]
            assert new == [float(v) for v in f_old(theta, rad_s, 0.3)]
            expect = [gas_pressure(theta, A1 * 1e3, B1 * 1e3),
                      gas_pressure(theta - fire, A1 * 1e3, B1 * 1e3)]
            np.testing.assert_allclose(np.array(new) / area, expect, rtol=1e-14)


def test_builtin_parameters_and_export_unchanged():
    keys = BASE.numeric_keys()
    assert "gas.load" in keys and BASE.get("gas.load") == 1.0
    i = keys.index("gas.load")
    assert keys[i - 1].startswith("friction.") and keys[i + 1].startswith("operation.")
    text = engine_to_toml(BASE)
    gas = text[text.index("[gas]"):text.index("[operation]")]
    assert "load" not in gas and "traces" not in gas  # the export format as before
    # gas.load is an ordinary numeric key: --set, export and reload keep it.
    e = load_engine(None, {"gas.load": 0.6})
    assert e.gas.load == 0.6 and e.numeric_keys() == keys
    assert "load = 0.6" in engine_to_toml(e)


def test_single_trace_table_equals_single_series():
    e = traces_engine([trace(2500.0)])
    p_tab, _ = model_pressure(e)
    p_one, _ = model_pressure(single_engine())
    for rpm in (0.0, 1000.0, 2500.0, 6000.0):
        np.testing.assert_array_equal(pressures(p_tab, rpm), pressures(p_one, rpm))


# -- interpolation in speed and load ---------------------------------------------
def test_speed_interpolation_hits_traces_mixes_between_and_clamps():
    # Trace 2 has only 8 harmonics: padded with zeros.
    e = traces_engine([trace(2000.0, 0.9), trace(4000.0, 1.1, harmonics=8)])
    p, _ = model_pressure(e)
    p1 = pressures(model_pressure(single_engine(0.9))[0], 3000.0)
    p2 = pressures(model_pressure(single_engine(1.1, harmonics=8))[0], 3000.0)
    np.testing.assert_array_equal(pressures(p, 2000.0), p1)
    np.testing.assert_array_equal(pressures(p, 4000.0), p2)
    np.testing.assert_allclose(pressures(p, 3000.0), (p1 + p2) / 2, rtol=1e-14)
    np.testing.assert_allclose(pressures(p, 2500.0), 0.75 * p1 + 0.25 * p2, rtol=1e-14)
    for rpm in (1999.0, 1000.0, 0.0, -300.0):  # held at the lowest trace (start-up)
        np.testing.assert_array_equal(pressures(p, rpm), p1)
    for rpm in (4001.0, 8000.0):
        np.testing.assert_array_equal(pressures(p, rpm), p2)


def test_bilinear_in_speed_and_load_on_an_uneven_grid():
    scale = {(1000.0, 0.5): 0.6, (2000.0, 0.5): 0.7, (5000.0, 0.5): 0.9,
             (1000.0, 1.0): 1.0, (2000.0, 1.0): 1.2, (5000.0, 1.0): 1.3}
    # Listed in a shuffled order: the table sorts itself.
    items = sorted(scale.items(), key=lambda kv: (-kv[0][1], kv[0][0] % 3000))
    e = traces_engine([trace(s, c, load=v) for (s, v), c in items])
    p, _ = model_pressure(e)
    unit = pressures(model_pressure(single_engine(1.0))[0], 0.0)
    for (s, v), c in scale.items():
        np.testing.assert_allclose(pressures(p, s, v), c * unit, rtol=1e-14)

    def expect(s, v):  # bilinear in the scale, clamped
        s, v = min(max(s, 1000.0), 5000.0), min(max(v, 0.5), 1.0)
        speeds = [1000.0, 2000.0, 5000.0]
        by_load = {w: np.interp(s, speeds, [scale[(x, w)] for x in speeds])
                   for w in (0.5, 1.0)}
        return np.interp(v, [0.5, 1.0], [by_load[0.5], by_load[1.0]])

    for s, v in ((1500.0, 0.75), (3500.0, 0.5), (3500.0, 0.9), (4999.0, 0.6),
                 (200.0, 0.2), (9000.0, 1.7), (2000.0, 2.0), (600.0, 0.8)):
        np.testing.assert_allclose(pressures(p, s, v), expect(s, v) * unit, rtol=1e-13,
                                   err_msg=f"{s} r/min, load {v}")


def test_hat_weights_sum_to_one_and_are_differentiable_between_traces():
    nodes = np.array([1000.0, 2000.0, 5000.0])
    for x in np.linspace(0, 6000, 61):
        w = hat_weights(float(x), nodes)
        assert all(v >= 0 for v in w) and abs(sum(w) - 1) < 1e-15
    # d p / d theta_dot inside the range is the slope between the traces, 0 outside.
    e = traces_engine([trace(2000.0, 0.9), trace(4000.0, 1.1)])
    _, f = model_pressure(e)
    th, thd, load = ca.SX.sym("th"), ca.SX.sym("thd"), ca.SX.sym("load")
    p1 = f(th, thd, load)[0]
    df = ca.Function("df", [th, thd, load], [ca.jacobian(p1, thd),
                                             ca.hessian(p1, ca.vertcat(th, thd))[0]])
    area = float(piston_area(e.geometry.bore))
    theta = 0.2
    unit = gas_pressure(theta, A1 * 1e3, B1 * 1e3)
    slope = 0.2 * unit / 2000.0 * 30 / math.pi  # Pa per rad/s
    for rpm, expect in ((3000.0, slope), (2500.0, slope), (1500.0, 0.0), (4500.0, 0.0)):
        d, _ = df(theta, rpm * math.pi / 30, 1.0)
        assert float(d) / area == pytest.approx(expect, rel=1e-12, abs=1e-9)


def test_gas_coefficients_of_a_table_are_at_the_operating_point():
    e = traces_engine([trace(2000.0, 0.9), trace(4000.0, 1.1)],
                      **{"operation.speed_rpm": 2500.0})
    a, b = gas_coefficients(e)
    np.testing.assert_allclose(a, 0.95 * A1 * 1e3, rtol=1e-14)
    np.testing.assert_allclose(b, 0.95 * B1 * 1e3, rtol=1e-14)


# -- periodic solutions ----------------------------------------------------------
@pytest.mark.slow
def test_identical_traces_give_the_single_series_periodic_solution():
    ref = mountopt.solve_periodic(BASE, speed_rpm=3000)
    e = traces_engine([trace(2000.0), trace(4000.0)])
    sol = mountopt.solve_periodic(e, speed_rpm=3000)
    assert ref.converged and sol.converged
    # (1 - t) A + t A differs from A by rounding only: the solutions agree to the
    # solver's tolerance (measured: identical to the last bit).
    assert sol.load_torque == pytest.approx(ref.load_torque, rel=1e-9)
    np.testing.assert_allclose(sol.states, ref.states, rtol=1e-8, atol=1e-10)


@pytest.mark.slow
def test_torque_against_speed_follows_the_traces():
    """Traces 0.9 x Table 1 at 2000 and 1.1 x Table 1 at 4000 r/min.

    At a trace speed the model is not exactly the single-trace engine: the crank speed
    fluctuates within the cycle (measured: +2.9 %/-5.7 % at 2000, +1.1 %/-1.4 % at
    4000 r/min), and while it is inside the table's range the pressure scale moves
    off the trace's by 0.2 * (speed - 2000)/2000, i.e. at most ``0.2 * delta`` (delta
    the fluctuation towards the other trace). The load torque is the time mean of the
    gas torque minus friction, so to first order it moves by at most
    ``0.2 * delta * mean|gas torque of Table 1|``: measured 0.11 N m (bound 0.61) at
    2000 and 0.033 N m (bound 0.63) at 4000 r/min. The single-trace engines with the
    *other* trace differ by 8.6 and 8.7 N m, so the check tells the traces apart.
    """
    e = traces_engine([trace(2000.0, 0.9), trace(4000.0, 1.1)])
    results = {}
    for rpm, own, other in ((2000.0, 0.9, 1.1), (4000.0, 1.1, 0.9)):
        multi = mountopt.solve_periodic(e, speed_rpm=rpm)
        ref = mountopt.solve_periodic(single_engine(own), speed_rpm=rpm)
        far = mountopt.solve_periodic(single_engine(other), speed_rpm=rpm)
        assert multi.converged and ref.converged and far.converged
        df = ref.samples()
        speed = df["crank_speed_rad_s"].to_numpy() * 30 / math.pi
        delta = (speed.max() / rpm - 1) if rpm == 2000.0 else (1 - speed.min() / rpm)
        assert 0 < delta < 0.06
        tau_unit = df["gas_torque_Nm"].to_numpy() / own  # gas torque of Table 1
        bound = 0.2 * delta * ref.time_mean(np.abs(tau_unit))
        dev = abs(multi.load_torque - ref.load_torque)
        assert dev <= bound, (rpm, dev, bound)
        assert abs(far.load_torque - ref.load_torque) > 10 * bound
        results[rpm] = multi.load_torque
    # Torque rises with speed here (more pressure at 4000), unlike 0.9 or 1.1 alone.
    single = [mountopt.solve_periodic(single_engine(0.9), speed_rpm=s).load_torque
              for s in (2000.0, 4000.0)]
    assert single[1] < single[0] and results[4000.0] > results[2000.0]


# -- range warning ---------------------------------------------------------------
def test_trace_range_warning(capsys):
    e = traces_engine([trace(2000.0, load=0.5), trace(4000.0, load=0.5),
                       trace(2000.0, load=1.0), trace(4000.0, load=1.0)])
    assert trace_range_warning(BASE, [100.0, 9000.0]) is None  # one series: no range
    assert trace_range_warning(e, [2000.0, 3000.0, 4000.0]) is None
    text = trace_range_warning(e, [1500.0, 3000.0])
    assert "1500" in text and "2000 .. 4000 r/min" in text and "nearest trace" in text
    assert "\n" not in text
    assert "gas.load = 1.2" in trace_range_warning(e.with_values({"gas.load": 1.2}), 3000)
    assert warn_at_speeds(e, 5000.0)
    err = capsys.readouterr().err
    assert err.startswith("mountopt: warning: speed 5000 r/min") and err.count("\n") == 1
    assert not warn_at_speeds(e, 2500.0)


# -- validation ------------------------------------------------------------------
def run_cli(*args):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    return runner.invoke(main, list(args))


def assert_one_line_error(result, *fragments):
    assert result.exit_code == 2, result.output
    err = result.stderr.strip()
    assert err.startswith("mountopt: error: ") and "\n" not in err, err
    assert "Traceback" not in err
    for frag in fragments:
        assert frag in err, (frag, err)


BAD_TABLES = {
    "both forms": ('gas.traces=[{speed_rpm=2000, a=[1.0, 2.0], b=[1.0]}]', None,
                   ["gas.traces", "gas.file", "either"]),
    "empty": ("gas.traces=[]", "none", ["gas.traces", "[]", "at least one"]),
    "no series": ("gas.traces=[{speed_rpm=2000}]", "none",
                  ["gas.traces[0]", "file", "a and"]),
    "file and inline": ('gas.traces=[{speed_rpm=2000, file="x.csv", a=[1.0, 2.0], '
                        'b=[1.0]}]', "none", ["gas.traces[0]", "either"]),
    "b length": ("gas.traces=[{speed_rpm=2000, a=[1.0, 2.0, 3.0], b=[1.0]}]", "none",
                 ["gas.traces[0].b", "1 values", "len(gas.traces[0].a) - 1 = 2"]),
    "speed zero": ("gas.traces=[{speed_rpm=0, a=[1.0, 2.0], b=[1.0]}]", "none",
                   ["gas.traces", "speed_rpm", "0", "> 0"]),
    "speed boolean": ("gas.traces=[{speed_rpm=true, a=[1.0, 2.0], b=[1.0]}]", "none",
                      ["speed_rpm", "true", "not a boolean"]),
    "load text": ('gas.traces=[{speed_rpm=2000, load="full", a=[1.0, 2.0], b=[1.0]}]',
                  "none", ["load", "full", "must be a number, not a string"]),
    "unknown trace key": ("gas.traces=[{speed_rpm=2000, rpm=3, a=[1.0, 2.0], b=[1.0]}]",
                          "none", ["gas.traces", "rpm", "not permitted"]),
    "duplicate": ("gas.traces=[{speed_rpm=2000, a=[1.0, 2.0], b=[1.0]}, "
                  "{speed_rpm=2000.0, load=1.0, a=[1.0, 2.0], b=[1.0]}]", "none",
                  ["gas.traces[1]", "speed_rpm = 2000", "load = 1", "gas.traces[0]",
                   "at most once"]),
    "not a grid": ("gas.traces=[{speed_rpm=2000, load=1.0, a=[1.0, 2.0], b=[1.0]}, "
                   "{speed_rpm=4000, load=0.5, a=[1.0, 2.0], b=[1.0]}]", "none",
                   ["gas.traces", "no trace at speed_rpm = 2000, load = 0.5",
                    "full grid"]),
    "missing trace file": ('gas.traces=[{speed_rpm=2000, file="no_such.csv"}]', "none",
                           ["gas.traces[0].file", "no_such.csv", "not found"]),
    "load boolean": ("gas.load=true", None, ["gas.load", "true", "number"]),
    "load nan": ("gas.load=nan", None, ["gas.load", "nan", "finite"]),
}


@pytest.mark.parametrize("assignment, clear, fragments", list(BAD_TABLES.values()),
                         ids=list(BAD_TABLES))
def test_bad_traces_are_one_line_errors(tmp_path, assignment, clear, fragments):
    engine = tmp_path / "e.toml"
    text = engine_to_toml(BASE)
    if clear == "none":  # an engine whose [gas] is only the unit
        i, j = text.index("[gas]"), text.index("[operation]")
        text = text[:i] + '[gas]\nunit = "kPa"\n\n' + text[j:]
    engine.write_text(text)
    assert_one_line_error(run_cli("engine", "show", "--engine", str(engine),
                                  "--set", assignment), *fragments)
    from mountopt.description.engine import parse_assignment

    with pytest.raises(EngineError) as err:
        load_engine(engine, dict([parse_assignment(assignment)]))
    assert fragments[0] in str(err.value)


def test_trace_files_resolve_beside_the_engine_and_export_inline(tmp_path):
    rows = ["k,A_k,B_k", f"0,{float(0.9 * A1[0])!r},"]
    rows += [f"{k},{float(0.9 * A1[k])!r},{float(0.9 * B1[k - 1])!r}" for k in range(1, 21)]
    (tmp_path / "low.csv").write_text("\n".join(rows) + "\n")
    text = engine_to_toml(BASE)
    i, j = text.index("[gas]"), text.index("[operation]")
    gas = ('[gas]\nunit = "kPa"\nload = 0.8\n\n[[gas.traces]]\nspeed_rpm = 2000\n'
           'file = "low.csv"\n\n[[gas.traces]]\nspeed_rpm = 4000\na = '
           + repr([float(v) for v in 1.1 * A1]) + "\nb = "
           + repr([float(v) for v in 1.1 * B1]) + "\n\n")
    path = tmp_path / "e.toml"
    path.write_text(text[:i] + gas + text[j:])
    e = load_engine(path)
    assert e.gas.load == 0.8 and len(e.gas.traces) == 2
    np.testing.assert_allclose(gas_traces(e)[0][2], 0.9 * A1 * 1e3, rtol=1e-15)
    # The export writes every trace inline and reloads to the same table.
    out = tmp_path / "x.toml"
    out.write_text(engine_to_toml(e))
    again = load_engine(out)
    assert again.numeric_keys() == e.numeric_keys()
    t1, t2 = GasTable.from_engine(e), GasTable.from_engine(again)
    np.testing.assert_array_equal(t1.speeds_rpm, t2.speeds_rpm)
    np.testing.assert_array_equal(t1.a, t2.a)
    np.testing.assert_array_equal(t1.b, t2.b)
    assert "[[gas.traces]]" in out.read_text()
    (tmp_path / "low.csv").unlink()
    with pytest.raises(EngineError, match=r"gas.traces\[0\].file = 'low.csv'"):
        load_engine(path)


# -- mountopt pressure fit with several traces -------------------------------------
def write_trace(path, scale):
    theta = np.arange(1440) * 0.5
    p = gas_pressure(np.radians(theta), scale * A1 * 1e3, scale * B1 * 1e3)
    lines = ["crank_angle_deg,pressure_bar"]
    lines += [f"{float(t)!r},{float(v) / 1e5!r}" for t, v in zip(theta, p, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.slow
def test_pressure_fit_writes_a_table_of_traces(tmp_path):
    files = [write_trace(tmp_path / f"t{i}.csv", s)
             for i, s in enumerate((0.6, 0.9, 0.8, 1.1))]
    out = tmp_path / "gas.toml"
    result = run_cli("pressure", "fit", *files, "--speed-rpm", "2000,2000,4000,4000",
                     "--load", "0.5,1,0.5,1", "--out", str(out), "--set", "mounts.k=3e5")
    assert result.exit_code == 0, result.output
    assert result.stdout.count("fit error: RMS") == 4
    assert "at 4000 r/min, load 0.5" in result.stdout and "4 traces" in result.stdout
    e = load_engine(out)
    assert e.mounts.k == 3e5 and e.gas.file is None and e.gas.a is None
    table = GasTable.from_engine(e)
    np.testing.assert_array_equal(table.speeds_rpm, [2000.0, 4000.0])
    np.testing.assert_array_equal(table.loads, [0.5, 1.0])
    for (i, j), s in {(0, 0): 0.6, (0, 1): 0.9, (1, 0): 0.8, (1, 1): 1.1}.items():
        np.testing.assert_allclose(table.a[i, j], s * A1 * 1e3, rtol=1e-8)
        np.testing.assert_allclose(table.b[i, j], s * B1 * 1e3, rtol=1e-8)
    # Two traces without --load: load 1 each; a plot per trace.
    png = tmp_path / "fit.png"
    result = run_cli("pressure", "fit", files[1], files[3], "--speed-rpm", "2000,4000",
                     "--out", str(out), "--plot", str(png))
    assert result.exit_code == 0, result.output
    assert [t.load for t in load_engine(out).gas.traces] == [1.0, 1.0]
    assert (tmp_path / "fit_2000rpm_load1.png").stat().st_size > 10_000
    assert (tmp_path / "fit_4000rpm_load1.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, fragments", [
    (["--speed-rpm", "2000"], ["--speed-rpm 2000", "1 value(s) for 2 trace(s)"]),
    ([], ["2 traces", "--speed-rpm"]),
    (["--speed-rpm", "2000,abc"], ["--speed-rpm 2000,abc", "'abc' is not a number"]),
    (["--speed-rpm", "2000,inf"], ["--speed-rpm", "finite"]),
    (["--speed-rpm", "2000,-4000"], ["--speed-rpm", "-4000", "> 0"]),
    (["--speed-rpm", "2000,4000", "--load", "1"], ["--load 1", "1 value(s) for 2"]),
    (["--speed-rpm", "2000,2000"], ["--speed-rpm 2000,2000", "gas.traces[1]",
                                    "at most once"]),
    (["--speed-rpm", "2000,4000", "--load", "1,0.5"], ["--load 1,0.5", "full grid"]),
])
def test_pressure_fit_bad_table_options(tmp_path, args, fragments):
    files = [write_trace(tmp_path / f"t{i}.csv", s) for i, s in enumerate((0.9, 1.1))]
    out = tmp_path / "gas.toml"
    assert_one_line_error(run_cli("pressure", "fit", *files, *args, "--out", str(out)),
                          *fragments)
    assert not out.exists()


def test_pressure_fit_load_needs_speed(tmp_path):
    f = write_trace(tmp_path / "t.csv", 1.0)
    assert_one_line_error(run_cli("pressure", "fit", f, "--load", "1", "--out",
                                  str(tmp_path / "o.toml")), "--load", "--speed-rpm")


def test_optimiser_default_bounds_of_gas_load_are_the_traces_loads():
    """Outside the traces' loads the pressure is held (zero gradient), so ``--free
    gas.load`` defaults to their range; one load only: nothing to choose, an error."""
    from mountopt.design.design import resolve_free

    eng = traces_engine([trace(2000, 1.0, 0.5), trace(2000, 1.0, 1.0),
                         trace(4000, 1.0, 0.5), trace(4000, 1.0, 1.0)])
    variables, _ = resolve_free(["gas.load"], eng, {})
    assert (variables[0].low, variables[0].high) == (0.5, 1.0)
    with pytest.raises(ValueError, match="gas.load"):
        resolve_free(["gas.load"], traces_engine([trace(2000), trace(4000)]), {})


@pytest.mark.slow
def test_commands_warn_when_the_speed_is_outside_the_traces(tmp_path):
    from mountopt.description.engine import engine_to_toml

    path = tmp_path / "traces.toml"
    path.write_text(engine_to_toml(traces_engine([trace(2000.0), trace(4000.0)])))
    r = run_cli("periodic", "--engine", str(path), "--speed-rpm", "5000")
    assert r.exit_code == 0, r.output
    assert "mountopt: warning: speed 5000 r/min" in r.stderr
    r = run_cli("periodic", "--engine", str(path), "--speed-rpm", "3000")
    assert r.exit_code == 0 and "warning" not in r.stderr


def test_engine_keys_prints_traces_as_toml_and_errors_index_them(tmp_path):
    import tomllib

    from mountopt.description.engine import engine_to_toml

    path = tmp_path / "traces.toml"
    path.write_text(engine_to_toml(traces_engine([trace(2000.0), trace(4000.0)])))
    r = run_cli("engine", "keys", "--engine", str(path))
    assert r.exit_code == 0, r.output
    line = next(ln for ln in r.output.splitlines() if ln.startswith("gas.traces = "))
    value = tomllib.loads("v = " + line.removeprefix("gas.traces = "))["v"]
    assert [t["speed_rpm"] for t in value] == [2000.0, 4000.0] and "file" not in value[0]
    r = run_cli("periodic", "--engine", str(path), "--set",
                "gas.traces=[{speed_rpm=0, a=[1.0, 2.0], b=[1.0]}]")
    assert_one_line_error(r, "gas.traces[0].speed_rpm = 0")
