"""Bad input, table-driven: exactly one stderr line ``mountopt: error: ...``, exit 2.

Each case runs the real command line in-process (click's ``CliRunner``) and checks the
whole contract: exit status 2, exactly one line on stderr, starting
``mountopt: error:``, no traceback, and a fragment of the message that names the
offending option, key or file. Every case must be refused *before any work starts*:
the entry points of the solvers are replaced by a guard that raises (which would
show as a bug, exit 3), so a case that needed a solve to fail would fail here.

The files the cases read (engine files, pressure traces, tables) and the paths they
write to are made in a temporary directory; ``{tmp}``, ``{engine_...}``,
``{trace_...}`` etc. in the arguments are filled in from :func:`files`.
"""

from __future__ import annotations

import os
import tomllib
from importlib import resources

import pytest
import tomli_w
from click.testing import CliRunner

from mountopt.cli import main

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def _builtin_text() -> str:
    return (resources.files("mountopt.data") / "karabulut2012.toml").read_text()


def _trace(rows: list[str], header: str = "crank_angle_deg,pressure_bar") -> str:
    return "\n".join([header, *rows]) + "\n"


GOOD_TRACE_ROWS = [f"{t},{1.0 + 50.0 * (t < 30)}" for t in range(0, 720, 2)]


@pytest.fixture
def files(tmp_path):
    """Paths of the inputs the cases use, by name."""
    paths = make_files(tmp_path)
    yield paths
    os.chmod(paths["read_only"], 0o755)  # let pytest clean up


def make_files(tmp_path) -> dict[str, str]:
    """Write the cases' input files into ``tmp_path``; their paths by name."""
    text = _builtin_text()
    p = {"tmp": str(tmp_path)}

    def put(name: str, content: str | bytes) -> None:
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        p[name.replace(".", "_")] = str(path)

    put("engine_bad_toml.toml", text + "\n[mounts\n")
    put("engine_latin1.toml", "# moteur \xe9t\xe9\n".encode("latin-1") + text.encode())
    put("engine_unknown_section.toml", text + "\n[mountz]\nk = 1.0\n")
    put("engine_unknown_key.toml", text.replace("spacing = 0.24", "spacing = 0.24\nkk = 1.0"))
    data = tomllib.loads(text)
    del data["mounts"]
    put("engine_no_mounts.toml", tomli_w.dumps(data))
    put("engine_gas_huge.toml", text.replace('file = "karabulut2012_gas.csv"',
                                             "a = [1e12, 1.0]\nb = [1.0]"))
    put("engine_huge_k.toml", text.replace("k = 250000.0", "k = 1e300"))
    put("engine_text_k.toml", text.replace("k = 250000.0", 'k = "abc"'))
    put("engine_missing_gas.toml", text.replace('"karabulut2012_gas.csv"', '"no_gas.csv"'))
    put("gas_columns.csv", "k,A,B\n0,1,\n1,2,3\n")
    put("engine_gas_columns.toml", text.replace("karabulut2012_gas.csv", "gas_columns.csv"))
    put("gas_latin1.csv", "k,A_k,B_k\n0,1,\n# \xe9\n".encode("latin-1"))
    put("engine_gas_latin1.toml", text.replace("karabulut2012_gas.csv", "gas_latin1.csv"))
    put("gas_text.csv", "k,A_k,B_k\n0,1,\n1,abc,3\n")
    put("engine_gas_text.toml", text.replace("karabulut2012_gas.csv", "gas_text.csv"))
    put("trace_good.csv", _trace(GOOD_TRACE_ROWS))
    put("trace_good2.csv", _trace(GOOD_TRACE_ROWS))
    put("trace_no_pressure.csv", _trace(GOOD_TRACE_ROWS, "crank_angle_deg,p"))
    put("trace_psi.csv", _trace(GOOD_TRACE_ROWS, "crank_angle_deg,pressure_psi"))
    put("trace_text.csv", _trace(["0,1.0", "1,abc", *GOOD_TRACE_ROWS[1:]]))
    put("trace_negative.csv", _trace([r.replace(",1.0", ",-1.0") for r in GOOD_TRACE_ROWS]))
    put("trace_short.csv", _trace(GOOD_TRACE_ROWS[:100]))
    put("trace_latin1.csv", "crank_angle_deg,pressure_bar\n# \xe9\n".encode("latin-1"))
    put("trace_sparse.csv", _trace(GOOD_TRACE_ROWS[::20]))
    put("table.txt", "point,converged\n0,True\n")
    put("table_other.csv", "a,b\n1,2\n")
    put("table_sweep.csv", "point,mounts.k,speed_rpm,converged,message,"
                           "transmitted_force_amplitude_N\n0,100000.0,3000.0,True,,10.0\n"
                           "1,200000.0,3000.0,True,,12.0\n")
    put("a_file", "not a directory\n")
    ro = tmp_path / "read_only"
    ro.mkdir()
    ro.chmod(0o555)
    p["read_only"] = str(ro)
    ro_file = tmp_path / "read_only_file.csv"
    ro_file.write_text("x\n")
    ro_file.chmod(0o444)
    p["read_only_file"] = str(ro_file)
    return p


#: The commands' work: replaced by a guard, so every case must be refused before it.
WORK = [
    ("mountopt.cli.simulate_cmd", "simulate_startup"),
    ("mountopt.cli.periodic_cmd", "make_solver"),
    ("mountopt.cli.orders_cmd", "build_model"),
    ("mountopt.cli.optimize_cmd", "optimize"),
    ("mountopt.cli.sweep_cmd", "sweep"),
    ("mountopt.cli.pareto_cmd", "pareto_front"),
]


@pytest.fixture(autouse=True)
def no_work(monkeypatch):
    def guard(*args, **kwargs):
        raise RuntimeError("work started before the bad input was refused")

    for module, name in WORK:
        monkeypatch.setattr(f"{module}.{name}", guard)


# (id, arguments, fragment the message must contain)
CASES = [
    # -- engine files ---------------------------------------------------------------
    ("engine: no such file", "engine show --engine {tmp}/nope.toml", "no such file"),
    ("engine: a directory", "engine show --engine {tmp}", "is a directory"),
    ("engine: /dev/null", "engine show --engine /dev/null", "not a regular file"),
    ("engine: not UTF-8", "engine show --engine {engine_latin1_toml}", "byte offset 9"),
    ("engine: bad TOML", "engine show --engine {engine_bad_toml_toml}", "not valid TOML"),
    ("engine: unknown section", "engine keys --engine {engine_unknown_section_toml}",
     "[mountz]: unknown section"),
    ("engine: unknown key", "engine show --engine {engine_unknown_key_toml}",
     "mounts.kk: unknown key"),
    ("engine: missing section", "engine show --engine {engine_no_mounts_toml}",
     "[mounts]: missing; a required section"),
    ("engine: implausible gas coefficient", "engine show --engine {engine_gas_huge_toml}",
     "gas.a[0] = 1000000000000.0: must be within"),
    ("engine: implausible value", "engine show --engine {engine_huge_k_toml}",
     "plausible range > 0 and <= 1e+12 N/m"),
    ("engine: text for a number", "engine show --engine {engine_text_k_toml}",
     'mounts.k = "abc"'),
    ("engine: gas file missing", "engine show --engine {engine_missing_gas_toml}",
     "gas.file = 'no_gas.csv': file not found"),
    ("engine: gas file columns", "engine show --engine {engine_gas_columns_toml}",
     "must have columns k, A_k, B_k"),
    ("engine: gas file not UTF-8", "engine show --engine {engine_gas_latin1_toml}",
     "not UTF-8"),
    ("engine: gas file text", "engine show --engine {engine_gas_text_toml}",
     "non-numeric"),
    ("engine: gas.file a directory", "engine show --set gas.file={tmp}", "is a directory"),
    ("engine: bad file in periodic", "periodic --engine {engine_bad_toml_toml}",
     "not valid TOML"),
    ("engine: bad file in optimize", "optimize --engine {engine_huge_k_toml}",
     "plausible range"),
    # -- --set ---------------------------------------------------------------------
    ("set: implausible stiffness", "engine show --set mounts.k=1e300",
     "mounts.k = 1e+300: outside the plausible range"),
    ("set: nan", "engine show --set mounts.k=nan", "finite"),
    ("set: negative", "periodic --set mounts.k=-5", "mounts.k = -5"),
    ("set: unknown key", "engine show --set mounts.kk=1", "did you mean mounts.k"),
    ("set: unknown section", "engine show --set nosection.k=1", "unknown section"),
    ("set: no equals sign", "engine show --set mounts.k", "section.key=value"),
    ("set: no section", "engine show --set k=1", "section.key"),
    ("set: bad formulation", "engine show --set model.formulation=xyz", "'consistent'"),
    ("set: conrod too short", "engine show --set geometry.conrod_length=0.01",
     "greater than geometry.crank_radius"),
    ("set: bad gas unit", "engine show --set gas.unit=psi", "gas.unit"),
    ("set: implausible flywheel", "simulate --out {tmp}/r.csv --set "
     "masses.crank_flywheel_inertia=1e11", "<= 1e+10 kg m^2"),
    ("set: implausible speed", "periodic --set operation.speed_rpm=1e6", "<= 30000 r/min"),
    ("set: boolean for number", "engine show --set mounts.k=true", "not a boolean"),
    ("set: bad trace table", "engine show --set gas.traces=[{{speed_rpm=0,a=[1.0,2.0],"
     "b=[1.0]}}]", "gas.traces"),
    ("set: implausible block mass", "engine show --set masses.block_mass=1e11",
     "masses.block_mass = 100000000000.0: outside the plausible range > 0 and <= 1e+10 kg"),
    # -- grids and operating points ------------------------------------------------
    ("grid: not a number", "periodic --speed-rpm abc", "--speed-rpm = 'abc'"),
    ("grid: start > stop", "periodic --speed-rpm 5000:1000:3", "START must be less"),
    ("grid: zero speed", "periodic --speed-rpm 0", "> 0"),
    ("grid: nan", "periodic --speed-rpm nan", "finite"),
    ("grid: no count", "periodic --speed-rpm 1000:5000", "START:STOP:COUNT"),
    ("grid: implausible speed", "periodic --speed-rpm 1e6", "plausible range"),
    ("grid: count 0", "periodic --speed-rpm 1000:5000:0", "COUNT"),
    ("grid: empty item", "periodic --speed-rpm 1000,,2000", "empty value"),
    ("grid: orders negative", "orders --speed-rpm -5", "--speed-rpm"),
    ("grid: orders bad count", "orders --speed-rpm 800:5000:x", "COUNT"),
    ("grid: optimize list", "optimize --speed-rpm 3000,abc", "'abc' is not a number"),
    ("periodic: speed and load", "periodic --speed-rpm 3000 --load-torque 30",
     "give one, not both"),
    ("periodic: load nan", "periodic --load-torque nan", "--load-torque = nan"),
    ("periodic: load implausible", "periodic --load-torque 1e9", "<= 100000 N m"),
    ("periodic: method", "periodic --method foo", "--method = foo: one of collocation"),
    ("periodic: intervals text", "periodic --intervals abc",
     "--intervals = abc: an integer"),
    ("periodic: intervals too few", "periodic --intervals 2", "from 4 to 2000"),
    ("periodic: degree", "periodic --degree 12", "--degree = 12"),
    ("periodic: intervals with shooting", "periodic --method shooting --intervals 40",
     "only for --method collocation"),
    ("periodic: several speeds and --out", "periodic --speed-rpm 1000,2000 --out "
     "{tmp}/c.csv", "single operating point"),
    ("orders: quantity", "orders --quantity foo", "--quantity = foo: one of"),
    ("orders: lateral quantity", "orders --quantity lateral", "model.lateral=true"),
    # -- simulate ------------------------------------------------------------------
    ("simulate: t-end negative", "simulate --out {tmp}/r.csv --t-end -1", "--t-end = -1"),
    ("simulate: t-end nan", "simulate --out {tmp}/r.csv --t-end nan", "finite"),
    ("simulate: t-end implausible", "simulate --out {tmp}/r.csv --t-end 1e9", "<= 3600 s"),
    ("simulate: dt-out zero", "simulate --out {tmp}/r.csv --dt-out 0", "--dt-out = 0"),
    ("simulate: load-at after end", "simulate --out {tmp}/r.csv --load-at 5",
     "--t-end = 3.0"),
    ("simulate: load torque negative", "simulate --out {tmp}/r.csv --load-torque -3",
     ">= 0"),
    ("simulate: load torque implausible", "simulate --out {tmp}/r.csv --load-torque 1e9",
     "<= 100000 N m"),
    ("simulate: load-at after t-end", "simulate --out {tmp}/r.csv --t-end 1 --load-at 2",
     "--load-at = 2.0"),
    ("simulate: dt-out > t-end", "simulate --out {tmp}/r.csv --t-end 0.5 --dt-out 0.9",
     "--dt-out = 0.9"),
    # -- sweeps --------------------------------------------------------------------
    ("sweep: vary without grid", "sweep --vary mounts.k --out {tmp}/s.csv",
     "section.key=GRID"),
    ("sweep: unknown key", "sweep --vary mounts.kk=1:2:3 --out {tmp}/s.csv",
     "unknown engine key"),
    ("sweep: implausible grid", "sweep --vary mounts.k=1e5:1e300:3 --out {tmp}/s.csv",
     "mounts.k = 5e+299: outside the plausible range"),
    ("sweep: text grid", "sweep --vary mounts.k=abc --out {tmp}/s.csv", "not a number"),
    ("sweep: descending grid", "sweep --vary mounts.k=1e6:1e5:10 --out {tmp}/s.csv",
     "START must be less than STOP"),
    ("sweep: the speed as key", "sweep --vary operation.speed_rpm=1000:2000:3 --out "
     "{tmp}/s.csv", "its own dimension"),
    ("sweep: non-numeric key", "sweep --vary model.formulation=1,2 --out {tmp}/s.csv",
     "not a numeric engine value"),
    ("sweep: key twice", "sweep --vary mounts.k=1e5,2e5 --vary mounts.k=3e5 --out "
     "{tmp}/s.csv", "given twice"),
    ("sweep: log of a key not varied", "sweep --vary mounts.k=1e5:1e6:3 --log mounts.c "
     "--out {tmp}/s.csv", "--log mounts.c"),
    ("sweep: sample count", "sweep --vary mounts.k=1e5:1e6:3 --sample lhs:x --out "
     "{tmp}/s.csv", "--sample"),
    ("sweep: sample kind", "sweep --vary mounts.k=1e5:1e6:3 --sample foo --out {tmp}/s.csv",
     "'full' or 'lhs:N'"),
    ("sweep: seed without lhs", "sweep --vary mounts.k=1e5:1e6:3 --seed 3 --out {tmp}/s.csv",
     "--seed"),
    ("sweep: jobs 0", "sweep --jobs 0 --out {tmp}/s.csv", "--jobs = 0"),
    ("sweep: jobs text", "sweep --jobs abc --out {tmp}/s.csv", "--jobs = abc"),
    ("sweep: jobs and scheduler", "sweep --jobs 2 --scheduler tcp://x:1 --out {tmp}/s.csv",
     "give one, not both"),
    ("sweep: jit", "sweep --jit maybe --out {tmp}/s.csv", "--jit = maybe: one of auto"),
    ("sweep: table format", "sweep --out {tmp}/s.txt", "must end with .csv or .parquet"),
    ("sweep: zero speed", "sweep --speed-rpm 0 --out {tmp}/s.csv", "--speed-rpm"),
    # -- pressure traces -----------------------------------------------------------
    ("trace: no such file", "pressure fit {tmp}/nope.csv --out {tmp}/g.toml",
     "TRACE = {tmp}/nope.csv: no such file"),
    ("trace: a directory", "pressure fit {tmp} --out {tmp}/g.toml", "is a directory"),
    ("trace: /dev/null", "pressure fit /dev/null --out {tmp}/g.toml", "not a regular file"),
    ("trace: no pressure column", "pressure fit {trace_no_pressure_csv} --out {tmp}/g.toml",
     "no pressure column"),
    ("trace: unknown unit", "pressure fit {trace_psi_csv} --out {tmp}/g.toml",
     "unknown unit 'psi'"),
    ("trace: text", "pressure fit {trace_text_csv} --out {tmp}/g.toml", "line 3"),
    ("trace: negative pressure", "pressure fit {trace_negative_csv} --out {tmp}/g.toml",
     "absolute pressure"),
    ("trace: short span", "pressure fit {trace_short_csv} --out {tmp}/g.toml", "spans only"),
    ("trace: not UTF-8", "pressure fit {trace_latin1_csv} --out {tmp}/g.toml",
     "not UTF-8 text (byte 0xe9 at byte offset 31)"),
    ("trace: too sparse", "pressure fit {trace_sparse_csv} --out {tmp}/g.toml",
     "too few for 20 harmonics"),
    ("trace: harmonics 0", "pressure fit {trace_good_csv} --harmonics 0 --out {tmp}/g.toml",
     "--harmonics = 0"),
    ("trace: harmonics text", "pressure fit {trace_good_csv} --harmonics abc --out "
     "{tmp}/g.toml", "--harmonics = abc"),
    ("trace: two without speeds", "pressure fit {trace_good_csv} {trace_good2_csv} --out "
     "{tmp}/g.toml", "give --speed-rpm"),
    ("trace: speed count", "pressure fit {trace_good_csv} {trace_good2_csv} --speed-rpm "
     "2000 --out {tmp}/g.toml", "1 value(s) for 2 trace(s)"),
    ("trace: load without speeds", "pressure fit {trace_good_csv} --load 1 --out "
     "{tmp}/g.toml", "needs --speed-rpm"),
    ("trace: zero speed", "pressure fit {trace_good_csv} {trace_good2_csv} --speed-rpm "
     "0,2000 --out {tmp}/g.toml", "gas.traces.speed_rpm = 0.0: outside the plausible"),
    ("trace: repeated speed", "pressure fit {trace_good_csv} {trace_good2_csv} --speed-rpm "
     "2000,2000 --out {tmp}/g.toml", "repeats"),
    ("trace: none given", "pressure fit --out {tmp}/g.toml", "TRACE: missing"),
    # -- optimiser -----------------------------------------------------------------
    ("optimize: target", "optimize --target foo", "--target = foo: one of"),
    ("optimize: target metric", "optimize --target min:nosuch_metric",
     "unknown metric 'nosuch_metric'"),
    ("optimize: force metric", "optimize --force-metric foo", "--force-metric = foo"),
    ("optimize: free unknown", "optimize --free nope", "--free nope"),
    ("optimize: free twice", "optimize --free k,k", "already free"),
    ("optimize: bound nan", "optimize --bound k=nan:1e6", "finite numbers"),
    ("optimize: bound reversed", "optimize --bound k=5e5:1e5", "LO must be less than HI"),
    ("optimize: bound implausible", "optimize --bound k=1:1e300", "plausible range"),
    ("optimize: bound not free", "optimize --bound cw_mass=0:1", "not a free variable"),
    ("optimize: bound malformed", "optimize --bound k", "KEY=LO:HI"),
    ("optimize: constraint nan", "optimize --constraint speed_fluctuation<=nan",
     "finite number"),
    ("optimize: constraint metric", "optimize --constraint speed_fluctuaton<=0.1",
     "nearest: speed_fluctuation"),
    ("optimize: constraint malformed", "optimize --constraint speed_fluctuation=0.1",
     "NAME<=VALUE"),
    ("optimize: constraint bounded below", "optimize --constraint roll_amplitude_rad>=1e-3",
     "only be bounded above"),
    ("optimize: fluctuation text", "optimize --max-fluctuation abc", "--max-fluctuation"),
    ("optimize: fluctuation negative", "optimize --max-fluctuation -1", "(0, 10]"),
    ("optimize: roll nan", "optimize --max-static-roll nan", "--max-static-roll = nan"),
    ("optimize: bounce implausible", "optimize --max-static-bounce 5", "(0, 1]"),
    ("optimize: damping reversed", "optimize --damping-ratio 0.5:0.1", "LO < HI"),
    ("optimize: damping text", "optimize --damping-ratio abc", "--damping-ratio = abc"),
    ("optimize: weights without weighted", "optimize --weights force=1",
     "only with --target weighted"),
    ("optimize: weight nan", "optimize --target weighted --weights force=nan",
     "finite number >= 0"),
    ("optimize: weight term", "optimize --target weighted --weights foo=1",
     "unknown term 'foo'"),
    ("optimize: weights all zero", "optimize --target weighted --weights force=0,block=0",
     "at least one weight"),
    ("optimize: starts 0", "optimize --starts 0", "--starts = 0"),
    ("optimize: seed negative", "optimize --seed -1", "--seed = -1"),
    ("optimize: aggregate", "optimize --aggregate mean", "--aggregate = mean: one of max"),
    ("optimize: intervals 1", "optimize --intervals 1", "--intervals = 1"),
    # -- Pareto ----------------------------------------------------------------------
    ("pareto: one objective", "pareto --objectives mount-force --out {tmp}/f.csv",
     "two or three"),
    ("pareto: unknown objective", "pareto --objectives mount-force,nosuch --out {tmp}/f.csv",
     "unknown metric 'nosuch'"),
    ("pareto: same objective twice", "pareto --objectives mount-force,"
     "transmitted_force_amplitude_N --out {tmp}/f.csv", "same metric twice"),
    ("pareto: four objectives", "pareto --objectives a,b,c,d --out {tmp}/f.csv",
     "two or three"),
    ("pareto: points 1", "pareto --points 1 --out {tmp}/f.csv", "--points 1: must be >= 2"),
    ("pareto: points text", "pareto --points abc --out {tmp}/f.csv", "--points = abc"),
    ("pareto: points 0", "pareto --points 0 --out {tmp}/f.csv", "--points = 0"),
    ("pareto: points fewer than objectives", "pareto --objectives mount-force,"
     "block-amplitude,speed-fluctuation --points 2 --out {tmp}/f.csv", "must be >= 3"),
    ("pareto: table format", "pareto --out {tmp}/f.txt", ".csv"),
    ("pareto: no --out", "pareto", "--out: missing"),
    ("pareto: constraint metric", "pareto --constraint nosuch<=1 --out {tmp}/f.csv",
     "unknown metric"),
    ("pareto: bound nan", "pareto --bound k=nan:1 --out {tmp}/f.csv", "finite"),
    ("pareto: free unknown", "pareto --free nope --out {tmp}/f.csv", "--free nope"),
    # -- output paths ----------------------------------------------------------------
    ("out: missing directory", "simulate --out {tmp}/missing/r.csv", "does not exist"),
    ("out: a directory", "simulate --out {tmp}", "is a directory"),
    ("out: under a regular file", "simulate --out {a_file}/r.csv", "is a file, not a "
     "directory"),
    ("out: unwritable directory", "simulate --out /proc/1/r.csv", "is not writable"),
    ("out: existing read-only file", "periodic --out {read_only_file}", "not writable"),
    ("out: read-only directory", "simulate --out {read_only}/r.csv", "is not writable"),
    ("plot: unknown format", "periodic --plot {tmp}/x.xyz",
     "--plot = {tmp}/x.xyz: format '.xyz' not supported; must end with .png"),
    ("plot: no extension", "simulate --out {tmp}/r.csv --plot {tmp}/x", "no file extension"),
    ("plot: missing directory", "periodic --plot {tmp}/missing/x.png", "does not exist"),
    ("optimize: --out missing directory", "optimize --out {tmp}/missing/o.toml",
     "does not exist"),
    ("optimize: --plot a directory", "optimize --plot {tmp}", "is a directory"),
    ("sweep: --out missing directory", "sweep --out {tmp}/missing/s.csv", "does not exist"),
    ("orders: --out under a file", "orders --out {a_file}/o.csv", "is a file"),
    ("export: --out a directory", "engine export --out {tmp}", "is a directory"),
    ("pressure: --out missing directory", "pressure fit {trace_good_csv} --out "
     "{tmp}/missing/g.toml", "does not exist"),
    ("pressure: --plot format", "pressure fit {trace_good_csv} --out {tmp}/g.toml --plot "
     "{tmp}/p.gif", "'.gif' not supported"),
    ("pareto: --plot missing directory", "pareto --out {tmp}/f.csv --plot "
     "{tmp}/missing/p.png", "does not exist"),
    ("plot: --out format", "plot {table_sweep_csv} --x mounts.k --z "
     "transmitted_force_amplitude_N --out {tmp}/p.xyz", "'.xyz' not supported"),
    ("plot: default --out not writable", "plot /proc/1/status", "--out (default"),
    # -- mountopt plot TABLE ---------------------------------------------------------
    ("table: no such file", "plot {tmp}/nope.csv", "TABLE = {tmp}/nope.csv: no such file"),
    ("table: a directory", "plot {tmp}", "is a directory"),
    ("table: suffix", "plot {table_txt}", "must be a .csv or .parquet file"),
    ("table: not a sweep", "plot {table_other_csv}", "not a mountopt sweep table"),
    ("table: where malformed", "plot {table_sweep_csv} --where x", "COLUMN=NUMBER"),
    ("table: no --z", "plot {table_sweep_csv} --x mounts.k", "needs --x and --z"),
    ("table: unknown metric", "plot {table_sweep_csv} --x mounts.k --z nosuch",
     "--z nosuch: not a metric column"),
    ("table: none given", "plot", "TABLE: missing"),
    # -- the command line itself -----------------------------------------------------
    ("cli: unknown command", "optimise", "did you mean optimize?"),
    ("cli: unknown option", "--bogus", "--bogus: no such option"),
    ("cli: unknown subcommand option", "periodic --bogus", "--bogus: no such option"),
    ("cli: option without value", "periodic --intervals", "--intervals: needs a value"),
]

ROOT_ONLY_WRITABLE = {"out: existing read-only file", "out: read-only directory"}


def _params():
    for case_id, args, fragment in CASES:
        marks = [pytest.mark.skipif(IS_ROOT, reason="root may write a read-only path")
                 ] if case_id in ROOT_ONLY_WRITABLE else []
        yield pytest.param(args, fragment, id=case_id, marks=marks)


def test_table_has_enough_cases():
    ids = [c[0] for c in CASES]
    assert len(set(ids)) == len(ids)
    assert len(CASES) - len(ROOT_ONLY_WRITABLE) >= 80
    kinds = {i.split(":")[0] for i in ids}
    for kind in ("engine", "set", "grid", "sweep", "trace", "optimize", "pareto", "out"):
        assert kind in kinds, kind


@pytest.mark.parametrize("args, fragment", list(_params()))
def test_bad_input_is_one_line_exit_2(files, args, fragment, monkeypatch):
    monkeypatch.chdir(files["tmp"])
    result = CliRunner().invoke(main, args.format(**files).split())
    err = result.stderr
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert "Traceback" not in result.output
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mountopt: error: "), err
    assert fragment.format(**files) in lines[0], lines[0]

