"""Measured cylinder pressure: trace reading, Fourier fit and ``mountopt pressure fit``.

Coefficient recovery: the built-in Table 1 series (20 harmonics) sampled at 1440
points over 720 deg and re-fitted with 20 harmonics must return Table 1. The data
are exactly in the span of the basis, so the least-squares solution is the table
itself and only rounding separates them: the basis matrix is well conditioned
(uniform samples: orthogonal columns), so the coefficients come back to about
eps * cond * max|p| / max|coef| ~ 1e-15 relative to the largest one. The test asks
1e-8 of the largest coefficient (A_0 = 1349.8 kPa) *and* 1e-8 elementwise: the
smallest Table 1 entry (A_20 = 2.60 kPa) is 2e-3 of A_0, so the rounding floor in
elementwise terms is ~1e-12, still far below 1e-8 -- elementwise relative error is
meaningful here because no coefficient is zero. The same holds for non-uniform
sampling (the matrix is then not orthogonal but still well conditioned).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.design.pressure_fit import check_trace, fit_fourier, read_trace
from mountopt.model.gas import gas_pressure
from mountopt.model.pressure import gas_coefficients

A_TABLE, B_TABLE = gas_coefficients(load_engine())  # Pa
THETA = np.arange(1440) * 0.5  # deg, 0 .. 719.5
P_TABLE = gas_pressure(np.radians(THETA), A_TABLE, B_TABLE)
RTOL = 1e-8


def run(*args: str):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    return runner.invoke(main, ["pressure", "fit", *args])


def write_trace(path, theta, p, header=("crank_angle_deg", "pressure_bar"), scale=1e5):
    lines = [",".join(header)]
    lines += [f"{float(t)!r},{float(v) / scale!r}" for t, v in zip(theta, p, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_recovers_table(a, b):
    top = np.max(np.abs(A_TABLE))
    assert np.max(np.abs(a - A_TABLE)) <= RTOL * top
    assert np.max(np.abs(b - B_TABLE)) <= RTOL * top
    np.testing.assert_allclose(a, A_TABLE, rtol=RTOL, atol=0)
    np.testing.assert_allclose(b, B_TABLE, rtol=RTOL, atol=0)


# -- the fit ---------------------------------------------------------------------------
def test_table1_recovered_from_uniform_samples():
    a, b, err, th, _ = fit_fourier(THETA, P_TABLE, 20)
    assert_recovers_table(a, b)
    assert th.size == 1440
    assert err.max_rel < 1e-12 and err.rms_pa <= err.max_abs_pa
    assert err.peak_pa == pytest.approx(P_TABLE.max())


def test_table1_recovered_from_nonuniform_samples_with_endpoint():
    """Jittered angles starting at -360 deg, the closing sample at +360 included."""
    rng = np.random.default_rng(3)
    th = -360 + (np.arange(360) + rng.uniform(0.1, 0.9, 360)) * 2.0
    th = np.concatenate([[-360.0], th, [360.0]])
    p = gas_pressure(np.radians(th), A_TABLE, B_TABLE)
    a, b, _, used, _ = fit_fourier(th, p, 20)
    assert used.size == th.size - 1  # the repeated crank position was dropped
    assert_recovers_table(a, b)


def test_truncated_fit_is_the_leading_coefficients_and_reports_its_error():
    """Uniform samples: orthogonal basis, so fitting 10 harmonics to the 20-harmonic
    series returns its first 10 exactly; the error is the dropped part's."""
    a, b, err, _, _ = fit_fourier(THETA, P_TABLE, 10)
    top = np.max(np.abs(A_TABLE))
    assert np.max(np.abs(a - A_TABLE[:11])) <= RTOL * top
    assert np.max(np.abs(b - B_TABLE[:10])) <= RTOL * top
    dropped = gas_pressure(np.radians(THETA), np.r_[0.0, [0.0] * 10, A_TABLE[11:]],
                           np.r_[[0.0] * 10, B_TABLE[10:]])
    assert err.rms_pa == pytest.approx(np.sqrt(np.mean(dropped**2)), rel=1e-9)
    assert err.max_abs_pa == pytest.approx(np.max(np.abs(dropped)), rel=1e-9)
    assert err.rms_rel == pytest.approx(err.rms_pa / P_TABLE.max())
    assert 1e-3 < err.rms_rel < 0.05


# -- bad traces --------------------------------------------------------------------------
def _bad_traces():
    th, p = THETA, P_TABLE
    p_nan = p.copy()
    p_nan[100] = np.nan
    th_back = th.copy()
    th_back[[500, 501]] = th_back[[501, 500]]
    p_neg = p.copy()
    p_neg[700] = -1e3
    return {  # name: (theta, p, header, harmonics, words in the message)
        "short span": (th[:1400], p[:1400], None, 20, "spans only"),
        "more than a cycle": (np.arange(1460) * 0.5, gas_pressure(
            np.radians(np.arange(1460) * 0.5), A_TABLE, B_TABLE), None, 20, "more than one"),
        "not monotonic": (th_back, p, None, 20, "not strictly increasing"),
        "negative pressure": (th, p_neg, None, 20, "must be > 0"),
        "NaN": (th, p_nan, None, 20, "finite"),
        "unknown unit": (th, p, ("crank_angle_deg", "pressure_psi"), 20, "unknown unit"),
        "angle in rad": (th, p, ("crank_angle_rad", "pressure_bar"), 20, "degrees"),
        "no pressure column": (th, p, ("crank_angle_deg", "p"), 20, "no pressure column"),
        "too few samples": (np.arange(40) * 18.0, gas_pressure(
            np.radians(np.arange(40) * 18.0), A_TABLE, B_TABLE), None, 20, "too few"),
        "gap too wide": (np.r_[th[:400], th[480:]], np.r_[p[:400], p[480:]], None, 20,
                         "too wide"),
    }


BAD = _bad_traces()


@pytest.mark.parametrize("name", list(BAD))
def test_bad_trace_one_line_error_exit_2(tmp_path, name):
    th, p, header, n, words = BAD[name]
    path = write_trace(tmp_path / "trace.csv", th, p,
                       header or ("crank_angle_deg", "pressure_bar"))
    result = run(str(path), "--harmonics", str(n), "--out", str(tmp_path / "e.toml"))
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: trace "), result.stderr
    assert words in lines[0], lines[0]
    assert "Traceback" not in result.output
    assert not (tmp_path / "e.toml").exists()


def test_missing_file_and_bad_harmonics(tmp_path):
    result = run(str(tmp_path / "nope.csv"), "--out", str(tmp_path / "e.toml"))
    assert result.exit_code == 2 and "no such file" in result.stderr
    with pytest.raises(ValueError, match="harmonics"):
        fit_fourier(THETA, P_TABLE, 0)


def test_check_trace_direct_arrays():
    check_trace(THETA, P_TABLE)  # a good trace passes
    with pytest.raises(ValueError, match="equal length"):
        check_trace(THETA, P_TABLE[:-1])


def test_read_trace_units_comments_and_extra_columns(tmp_path):
    text = ["# measured at 3000 r/min", "time_s, crank_angle_deg ,pressure_kPa"]
    text += [f"{i * 1e-4},{float(t)!r},{float(v) / 1e3!r}" for i, (t, v) in
             enumerate(zip(THETA, P_TABLE, strict=True))]
    (tmp_path / "t.csv").write_text("\n".join(text))
    th, p = read_trace(tmp_path / "t.csv")
    np.testing.assert_array_equal(th, THETA)
    np.testing.assert_allclose(p, P_TABLE, rtol=1e-15)


# -- the command --------------------------------------------------------------------------
def test_cli_writes_engine_that_reproduces_the_fit(tmp_path):
    trace = write_trace(tmp_path / "trace.csv", THETA, P_TABLE * 1.05,
                        ("crank_angle_deg", "pressure_Pa"), scale=1.0)
    out, png = tmp_path / "fitted.toml", tmp_path / "fit.png"
    result = run(str(trace), "--harmonics", "16", "--out", str(out), "--plot", str(png),
                 "--set", "mounts.k=3e5")
    assert result.exit_code == 0, result.output
    assert "fit error: RMS" in result.stdout and "% of the" in result.stdout
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    fit = fit_fourier(*read_trace(trace), 16)
    engine = load_engine(out)
    assert engine.gas.file is None and engine.gas.unit == "kPa"
    assert engine.mounts.k == 3e5  # the base engine with --set, only [gas] replaced
    assert engine.geometry == load_engine().geometry
    a, b = gas_coefficients(engine)
    np.testing.assert_allclose(a, fit.a, rtol=1e-14, atol=1e-12 * fit.error.peak_pa)
    np.testing.assert_allclose(b, fit.b, rtol=1e-14, atol=1e-12 * fit.error.peak_pa)
    th = np.radians(np.linspace(0, 720, 1441))
    assert np.max(np.abs(gas_pressure(th, a, b) - gas_pressure(th, fit.a, fit.b))) <= (
        1e-12 * fit.error.peak_pa)
    # The reported RMS is the fit's.
    assert f"RMS {fit.error.rms_pa / 1e3:.4g} kPa" in result.stdout


# -- the shipped synthetic example trace -------------------------------------------------
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_example_trace_is_the_scripts_output_and_marked_synthetic():
    spec = importlib.util.spec_from_file_location("make_synthetic_trace",
                                                  EXAMPLES / "make_synthetic_trace.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    text = (EXAMPLES / "synthetic_pressure_trace.csv").read_text()
    assert text == script.trace_text()
    assert text.startswith("# SYNTHETIC")


def test_fit_of_the_example_trace_recovers_table1_within_its_noise(tmp_path):
    """``mountopt pressure fit examples/...`` (the README's command) gives Table 1 back,
    each coefficient within 5 standard deviations of the least-squares estimate under
    the trace's known noise (0.02 bar + 0.5 % per sample, and the 1e-4 bar rounding)."""
    out = tmp_path / "fitted.toml"
    result = CliRunner().invoke(main, ["pressure", "fit",
                                       str(EXAMPLES / "synthetic_pressure_trace.csv"),
                                       "--out", str(out)])
    assert result.exit_code == 0, result.output
    a, b = gas_coefficients(load_engine(out))
    theta = np.radians(np.arange(720.0))
    k = np.arange(1, 21)
    # the least-squares matrix of the series, built here independently of the module
    A = np.hstack([np.full((720, 1), 0.5), np.cos(np.outer(theta / 2, k)),
                   np.sin(np.outer(theta / 2, k))])
    p_true = A @ np.concatenate([A_TABLE, B_TABLE])
    sigma = 0.02e5 + 0.005 * p_true
    var = sigma**2 + (10.0**2) / 12  # Pa^2; rounding to 1e-4 bar = 10 Pa
    pinv = np.linalg.pinv(A)
    std = np.sqrt(np.einsum("ij,j,ij->i", pinv, var, pinv))
    err = np.concatenate([a - A_TABLE, b - B_TABLE])
    assert np.all(np.abs(err) <= 5 * std), np.max(np.abs(err) / std)
    assert np.max(np.abs(err) / std) > 0.5  # the noise is really there
