"""Files on the command line (issue 26, classes 6 and 7).

Class 6: an output path that is one of the call's inputs (an input argument, the
``--engine`` file, a pressure file the engine names) or another of its outputs is
refused before any work, with one line naming both options and the path, exit 2; the
paths are compared resolved (``./a``, ``d/../a``, a symlink, a hard link are one file).
Every file in the directory is hashed before and after each refused call: none may
change, none may appear. Every command gets the check (it lives in the command class).

Class 7: every reader of a CSV or TOML file (datasheet, pressure trace, engine TOML,
gas coefficient CSV, a table for ``mountopt plot``) gives the same parsed result for
the file as written, with a UTF-8 byte-order mark (Excel's "CSV UTF-8"), with Windows
line ends (CRLF), and with both.
"""

from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import _Command, _Group, main
from mountopt.cli.common import EngineSource, InputFile, OutputFile
from mountopt.cli.plot_cmd import read_any_table
from mountopt.description.engine import load_engine
from mountopt.design.mount_fit import read_datasheet
from mountopt.design.pressure_fit import read_trace
from mountopt.model.pressure import gas_coefficients

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BOM = b"\xef\xbb\xbf"


def _builtin_text() -> str:
    return (resources.files("mountopt.data") / "karabulut2012.toml").read_text()


def snapshot(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (symlinks: their target text), by path."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = str(path.relative_to(root))
        if path.is_symlink():
            out[rel] = "-> " + os.readlink(path)
        elif path.is_file():
            out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


@pytest.fixture
def files(tmp_path):
    """Inputs of the collision cases in ``tmp_path`` (the working directory)."""
    text = _builtin_text()
    gas = (resources.files("mountopt.data") / "karabulut2012_gas.csv").read_text()
    (tmp_path / "sub").mkdir()
    (tmp_path / "engine.toml").write_text(text)
    (tmp_path / "gas.csv").write_text(gas)
    # an engine whose relative gas.file is beside it
    (tmp_path / "sub" / "own_gas.csv").write_text(gas)
    (tmp_path / "sub" / "gas_engine.toml").write_text(
        text.replace("karabulut2012_gas.csv", "own_gas.csv"))
    (tmp_path / "sheet.csv").write_bytes((EXAMPLES / "synthetic_rubber_mount.csv")
                                         .read_bytes())
    (tmp_path / "sheet.toml").write_bytes((tmp_path / "sheet.csv").read_bytes())
    (tmp_path / "trace.csv").write_bytes((EXAMPLES / "synthetic_pressure_trace.csv")
                                         .read_bytes())
    (tmp_path / "t.toml").write_bytes((tmp_path / "trace.csv").read_bytes())
    (tmp_path / "table.csv").write_text(
        "point,mounts.k,speed_rpm,converged,message,transmitted_force_amplitude_N\n"
        "0,100000.0,3000.0,True,,10.0\n1,200000.0,3000.0,True,,12.0\n")
    # names that lead to the inputs
    os.symlink("engine.toml", tmp_path / "link.toml")
    os.symlink("table.csv", tmp_path / "table_link.png")
    os.symlink("table.csv", tmp_path / "table.png")  # what `plot table.csv` writes
    os.symlink("trace.csv", tmp_path / "trace_link.toml")
    os.link(tmp_path / "engine.toml", tmp_path / "hard.png")
    (tmp_path / "geometry.png").write_text(text)  # an engine file under that name
    (tmp_path / "old.png").write_bytes(b"\x89PNG an earlier figure")
    return tmp_path


#: The work of the commands: a guard that raises, so a case refused only after it
#: started would show as a bug (exit 3) instead of the one-line error.
WORK = [("mountopt.cli.common", "load_engine"), ("mountopt.cli.plot_cmd", "read_any_table"),
        ("mountopt.cli.mount_cmd", "read_datasheet"),
        ("mountopt.cli.pressure_cmd", "read_trace")]


@pytest.fixture
def no_work(monkeypatch):
    def guard(*args, **kwargs):
        raise RuntimeError("work started before the collision was refused")

    for module, name in WORK:
        monkeypatch.setattr(f"{module}.{name}", guard)


# (id, arguments, fragments of the one line: both options and the path)
COLLISIONS = [
    # an output over an input argument
    ("mount fit: --out over DATASHEET", "mount fit sheet.toml --out sheet.toml",
     ["--out = sheet.toml", "DATASHEET"]),
    ("mount fit: --out over --engine, spelled ./", "mount fit sheet.csv --engine "
     "engine.toml --out ./engine.toml", ["--out = ./engine.toml", "--engine", "engine.toml"]),
    ("mount fit: --out over --engine, via sub/..", "mount fit sheet.csv --engine "
     "engine.toml --out sub/../engine.toml", ["--out = sub/../engine.toml", "--engine"]),
    ("mount fit: --plot a hard link to --engine", "mount fit sheet.csv --engine engine.toml "
     "--out m.toml --plot hard.png", ["--plot = hard.png", "--engine", "engine.toml"]),
    ("pressure fit: --out over TRACE", "pressure fit t.toml --out t.toml",
     ["--out = t.toml", "TRACE"]),
    ("pressure fit: --out over the second TRACE", "pressure fit trace.csv t.toml "
     "--speed-rpm 2000,4000 --out ./t.toml", ["--out = ./t.toml", "TRACE", "(t.toml)"]),
    ("pressure fit: --out a symlink to TRACE", "pressure fit trace.csv --out "
     "trace_link.toml", ["--out = trace_link.toml", "TRACE", "(trace.csv)"]),
    ("pressure fit: --out over --engine", "pressure fit trace.csv --engine engine.toml "
     "--out engine.toml", ["--out = engine.toml", "--engine"]),
    ("plot: --out a symlink to TABLE", "plot table.csv --x mounts.k --z "
     "transmitted_force_amplitude_N --out table_link.png",
     ["--out = table_link.png", "TABLE", "(table.csv)"]),
    ("plot: the default --out (TABLE as .png) a symlink to TABLE", "plot table.csv --x "
     "mounts.k --z transmitted_force_amplitude_N",
     ["--out (default: TABLE as .png) = table.png", "TABLE", "(table.csv)"]),
    # an output over the engine file or a file it reads
    ("engine export: --out over --engine", "engine export --engine engine.toml --out "
     "engine.toml", ["--out = engine.toml", "--engine"]),
    ("engine export: --out a symlink to --engine", "engine export --engine engine.toml "
     "--out link.toml", ["--out = link.toml", "--engine", "(engine.toml)"]),
    ("engine export: --out over the engine's gas.file", "engine export --engine "
     "sub/gas_engine.toml --out sub/own_gas.csv",
     ["--out = sub/own_gas.csv", "gas.file of the engine"]),
    ("engine export: --out over --set gas.file", "engine export --set gas.file=gas.csv "
     "--out gas.csv", ["--out = gas.csv", "gas.file of the engine"]),
    ("engine draw: the default --out over --engine", "engine draw --engine geometry.png",
     ["--out = geometry.png", "--engine"]),
    ("mount show: --plot a hard link to --engine", "mount show --engine engine.toml --plot "
     "hard.png", ["--plot = hard.png", "--engine", "(engine.toml)"]),
    ("sweep: --out over the engine's gas.file", "sweep --engine sub/gas_engine.toml --vary "
     "mounts.k=1e5,2e5 --out sub/own_gas.csv",
     ["--out = sub/own_gas.csv", "gas.file of the engine"]),
    ("pareto: --out over --set gas.file", "pareto --set gas.file=gas.csv --out gas.csv",
     ["--out = gas.csv", "gas.file of the engine"]),
    ("robust: --out over the engine's gas.file", "robust --tolerance mounts.k=+-5% "
     "--engine sub/gas_engine.toml --out sub/../sub/own_gas.csv",
     ["--out = sub/../sub/own_gas.csv", "gas.file of the engine"]),
    ("optimize: --out over --engine", "optimize --engine engine.toml --out engine.toml",
     ["--out = engine.toml", "--engine"]),
    ("optimize: --out a symlink to --engine", "optimize --engine engine.toml --out "
     "link.toml", ["--out = link.toml", "--engine"]),
    # one output over another
    ("modes: --plot over --out", "modes --out m.png --plot m.png",
     ["--plot = m.png", "--out"]),
    ("modes: --plot over an existing --out", "modes --out old.png --plot ./old.png",
     ["--plot = ./old.png", "--out", "(old.png)"]),
    ("simulate: --plot over --out", "simulate --out r.png --plot sub/../r.png",
     ["--plot = sub/../r.png", "--out", "(r.png)"]),
    ("periodic: --plot over --out", "periodic --out p.svg --plot p.svg",
     ["--plot = p.svg", "--out"]),
    ("orders: --plot over --out", "orders --out o.png --plot ./o.png",
     ["--plot = ./o.png", "--out"]),
    ("optimize: --plot over --out", "optimize --out o.pdf --plot o.pdf",
     ["--plot = o.pdf", "--out"]),
]


@pytest.mark.parametrize("args, fragments", [pytest.param(a, f, id=i)
                                             for i, a, f in COLLISIONS])
def test_an_output_over_an_input_or_output_is_refused(files, args, fragments, monkeypatch,
                                                      no_work):
    monkeypatch.chdir(files)
    before = snapshot(files)
    result = CliRunner().invoke(main, args.split())
    line = one_line_error(result, *fragments, code=2)
    assert "another file name" in line or "its own file name" in line, line
    assert snapshot(files) == before, "a file changed or appeared"


def test_the_cases_cover_every_writing_command():
    covered = {" ".join(a.split()[:2]) if a.split()[0] in ("mount", "pressure", "engine")
               else a.split()[0] for _, a, _ in COLLISIONS}
    assert covered >= {"engine export", "engine draw", "simulate", "periodic", "sweep",
                       "pareto", "robust", "orders", "pressure fit", "mount fit",
                       "mount show", "plot", "optimize", "modes"}


def _commands(group: _Group, path: str = "mountopt"):
    for name, cmd in group.commands.items():
        if isinstance(cmd, _Group):
            yield from _commands(cmd, f"{path} {name}")
        else:
            yield f"{path} {name}", cmd


def test_every_command_declares_its_files_and_gets_the_check():
    """The check runs in :class:`_Command`: every command is one; every --out/--plot is
    an OutputFile, every --engine an EngineSource, every file argument an InputFile
    (what the check reads)."""
    seen = 0
    for path, cmd in _commands(main):
        assert isinstance(cmd, _Command), path
        for param in cmd.params:
            opts = getattr(param, "opts", [])
            if "--out" in opts or "--plot" in opts:
                assert isinstance(param.type, OutputFile), (path, opts)
                seen += 1
            if "--engine" in opts:
                assert isinstance(param.type, EngineSource), path
        if path.endswith(("mount fit", "pressure fit", "mountopt plot")):
            args = [p for p in cmd.params if p.param_type_name == "argument"]
            assert args and all(isinstance(p.type, InputFile) for p in args), path
    assert seen >= 20


def test_distinct_files_and_a_resumed_table_are_not_collisions(files, monkeypatch):
    """Control: the same commands with other names run (the check refuses only a real
    collision), and a resumable command's existing --out (its own table) is accepted."""
    monkeypatch.chdir(files)
    before = (files / "engine.toml").read_bytes()
    result = CliRunner().invoke(main, ["engine", "export", "--engine", "./engine.toml",
                                       "--out", "copy.toml"])
    assert result.exit_code == 0, result.output
    copy, original = load_engine("copy.toml").to_dict(), load_engine("engine.toml").to_dict()
    assert copy["mounts"] == original["mounts"]  # (export writes the gas series inline)
    assert (files / "engine.toml").read_bytes() == before

    from mountopt.cli.common import check_file_collisions

    sweep = main.commands["sweep"]
    (files / "s.csv").write_text("point\n")  # an earlier run's table, to resume
    ctx = sweep.make_context("sweep", ["--vary", "mounts.k=1e5,2e5", "--out", "s.csv",
                                       "--engine", "engine.toml"])
    check_file_collisions(ctx)  # no error
    os.symlink("engine.toml", files / "engine_link.csv")
    ctx = sweep.make_context("sweep", ["--vary", "mounts.k=1e5,2e5", "--out",
                                       "engine_link.csv", "--engine", "engine.toml"])
    from mountopt.errors import MountoptInputError

    with pytest.raises(MountoptInputError,
                       match="--out = engine_link.csv: is the input --engine"):
        check_file_collisions(ctx)


# -- class 7: UTF-8 with a byte-order mark, CRLF line ends ------------------------------------
VARIANTS = {"plain": lambda b: b, "bom": lambda b: BOM + b,
            "crlf": lambda b: b.replace(b"\n", b"\r\n"),
            "bom+crlf": lambda b: BOM + b.replace(b"\n", b"\r\n")}


def variants(tmp_path: Path, name: str, data: bytes) -> dict[str, Path]:
    """``data`` (LF, no BOM) written as every variant, each in its own directory under
    the same file name; the paths by variant."""
    assert not data.startswith(BOM) and b"\r" not in data
    out = {}
    for kind, make in VARIANTS.items():
        d = tmp_path / kind.replace("+", "_")
        d.mkdir(exist_ok=True)
        (d / name).write_bytes(make(data))
        out[kind] = d / name
    assert (out["bom"].read_bytes()[:3] == BOM and b"\r\n" in out["crlf"].read_bytes())
    return out


def test_datasheet_with_bom_or_crlf_reads_the_same(tmp_path):
    paths = variants(tmp_path, "sheet.csv",
                     (EXAMPLES / "synthetic_rubber_mount.csv").read_bytes())
    ref = read_datasheet(paths["plain"])
    assert ref.frequency_hz.size == 40
    for kind, path in paths.items():
        got = read_datasheet(path)
        for field in ("frequency_hz", "stiffness", "loss_angle_deg"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), kind)
        assert got.amplitude_mm == ref.amplitude_mm


def test_mount_fit_of_a_bom_crlf_datasheet_writes_the_same_engine(tmp_path):
    paths = variants(tmp_path, "sheet.csv",
                     (EXAMPLES / "synthetic_rubber_mount.csv").read_bytes())
    written = {}
    for kind in ("plain", "bom+crlf"):
        out = paths[kind].parent / "fitted.toml"
        result = CliRunner().invoke(main, ["mount", "fit", str(paths[kind]), "--model",
                                           "maxwell:2", "--out", str(out)])
        assert result.exit_code == 0, result.output + result.stderr
        written[kind] = load_engine(str(out)).to_dict()
    assert written["bom+crlf"] == written["plain"]


def test_pressure_trace_with_bom_or_crlf_reads_the_same(tmp_path):
    paths = variants(tmp_path, "trace.csv",
                     (EXAMPLES / "synthetic_pressure_trace.csv").read_bytes())
    theta0, p0 = read_trace(paths["plain"])
    assert theta0.size > 700
    for kind, path in paths.items():
        theta, p = read_trace(path)
        np.testing.assert_array_equal(theta, theta0, kind)
        np.testing.assert_array_equal(p, p0, kind)
    fitted = {}
    for kind in ("plain", "bom+crlf"):
        out = paths[kind].parent / "engine.toml"
        result = CliRunner().invoke(main, ["pressure", "fit", str(paths[kind]), "--out",
                                           str(out)])
        assert result.exit_code == 0, result.output + result.stderr
        fitted[kind] = gas_coefficients(load_engine(str(out)))
    for x, y in zip(fitted["bom+crlf"], fitted["plain"], strict=True):
        np.testing.assert_array_equal(x, y)


def test_engine_toml_and_gas_csv_with_bom_or_crlf_read_the_same(tmp_path):
    text = _builtin_text().replace("karabulut2012_gas.csv", "gas.csv")
    gas = (resources.files("mountopt.data") / "karabulut2012_gas.csv").read_bytes()
    assert b"\r" not in gas and not gas.startswith(BOM)
    engines = variants(tmp_path, "engine.toml", text.encode())
    gases = variants(tmp_path, "gas.csv", gas)  # beside each engine, same variant
    assert {p.parent for p in engines.values()} == {p.parent for p in gases.values()}
    ref = load_engine(str(engines["plain"]))
    a0, b0 = gas_coefficients(ref)
    assert a0.size > 5
    for kind, path in engines.items():
        engine = load_engine(str(path))
        assert engine.to_dict() == ref.to_dict(), kind
        a, b = gas_coefficients(engine)
        np.testing.assert_array_equal(a, a0, kind)
        np.testing.assert_array_equal(b, b0, kind)
    # a plain engine file naming a BOM/CRLF gas file (the CSV alone saved by Excel)
    for kind in ("bom", "crlf", "bom+crlf"):
        engine = load_engine(str(engines["plain"]), {"gas.file": str(gases[kind])})
        a, b = gas_coefficients(engine)
        np.testing.assert_array_equal(a, a0, kind)
        np.testing.assert_array_equal(b, b0, kind)


def test_a_table_for_plot_with_bom_or_crlf_reads_the_same(tmp_path):
    data = (b"point,mounts.k,speed_rpm,converged,message,transmitted_force_amplitude_N\n"
            b"0,100000.0,3000.0,True,,10.0\n1,200000.0,3000.0,True,,12.5\n"
            b"2,300000.0,3000.0,False,no convergence,\n")
    paths = variants(tmp_path, "table.csv", data)
    ref = read_any_table(paths["plain"])
    assert list(ref.columns)[0] == "point" and len(ref) == 3
    for kind, path in paths.items():
        pd.testing.assert_frame_equal(read_any_table(path), ref, check_exact=True)
        out = path.parent / "t.png"
        result = CliRunner().invoke(main, ["plot", str(path), "--x", "mounts.k", "--z",
                                           "transmitted_force_amplitude_N", "--out",
                                           str(out)])
        assert result.exit_code == 0, (kind, result.output, result.stderr)
        assert out.read_bytes()[:4] == b"\x89PNG"


def test_bom_or_crlf_without_the_fix_would_fail(tmp_path):
    """Control: the BOM is really there; read naively, the first header cell is not
    ``frequency_hz`` (what the readers got wrong before)."""
    paths = variants(tmp_path, "sheet.csv", b"frequency_hz,stiffness_N_per_m\n1,2\n")
    first = paths["bom"].read_text(encoding="utf-8").split(",")[0]
    assert first != "frequency_hz" and first.endswith("frequency_hz")
