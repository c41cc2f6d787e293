"""Bad engine input gives one line ``mountopt: error: ...``, exit status 2, no traceback.

Every case goes through the real command line (``mountopt engine show``) and checks
that the message names the key, the offending value and what is allowed. The same
checks hold for values given in an engine file and for ``--set`` overrides.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from importlib import resources
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import EngineError, load_engine, parse_assignment
from mountopt.description.schema import range_of, unit_of
from mountopt.description.sections import sections as declared_sections
from mountopt.model.kinds.crank_train import GasTrace
from mountopt.model.pressure import gas_coefficients


def run_cli(*args: str):
    return CliRunner().invoke(main, list(args))


def builtin_data() -> dict:
    """The built-in engine as a plain dict (what a user's TOML file would hold)."""
    text = (resources.files("mountopt.data") / "karabulut2012.toml").read_text()
    return tomllib.loads(text)


def write_engine(tmp_path: Path, data: dict, name: str = "engine.toml") -> str:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return str(path)


# -- --set overrides -----------------------------------------------------------------
# (assignment, fragments the message must contain: key, value, what is allowed)
BAD_SETS = {
    "unknown key": ("mounts.kk=1", ["mounts.kk", "unknown key", "k, c, spacing"]),
    "unknown section": ("mountz.k=1", ["mountz", "unknown section", "mounts", "geometry"]),
    "negative mass": ("masses.block_mass=-1",
                      ["masses.block_mass", "-1", "> 0 and <= 1e+10 kg"]),
    "negative stiffness": ("mounts.k=-5", ["mounts.k", "-5", "> 0 and <= 1e+12 N/m"]),
    "negative damping": ("mounts.c=-1", ["mounts.c", "-1", ">= 0 and <= 1e+08"]),
    "conrod shorter than crank": (
        "geometry.conrod_length=0.01",
        ["geometry.conrod_length", "0.01", "greater than geometry.crank_radius"]),
    "nan": ("mounts.k=nan", ["mounts.k", "nan", "finite"]),
    "inf": ("mounts.k=inf", ["mounts.k", "inf", "finite"]),
    "minus inf": ("mounts.k=-inf", ["mounts.k", "-inf", "finite"]),
    "overflow to inf": ("mounts.k=1e400", ["mounts.k", "inf", "finite"]),
    "string for number": ("mounts.k=abc", ["mounts.k", "abc", "a number, not a string"]),
    "quoted string for number": ('mounts.k="abc"', ["mounts.k", "abc",
                                                    "a number, not a string"]),
    "empty value": ("mounts.k=", ["mounts.k", "must be a number, not a string"]),
    "list for number": ("mounts.k=[1, 2]", ["mounts.k", "[1, 2]", "a number, not an array"]),
    "firing interval vs pin angle": (
        "geometry.firing_interval=1.0",
        ["geometry.firing_interval", "1.0", "geometry.crank_pin_angle", "modulo 2 pi"]),
    "above upper bound": (
        "model.side_force_iterations=30",
        ["model.side_force_iterations", "30", "<= 20"]),
    "non-integer count": ("model.side_force_iterations=2.5",
                          ["model.side_force_iterations", "2.5", "must be a whole number"]),
    "angle out of range": ("counterweights.angle=20.0",
                           ["counterweights.angle", "20.0", "<= 12.5664", "rad"]),
    "bad formulation": ("model.formulation=xyz",
                        ["model.formulation", "xyz", "'paper' or 'consistent'"]),
    "missing equals sign": ("mounts.k", ["mounts.k", "section.key=value"]),
    "key without section": ("k=1", ["'k'", "section.key"]),
    "missing gas file": ("gas.file=no_such_gas.csv",
                         ["gas.file", "no_such_gas.csv", "not found"]),
}


@pytest.mark.parametrize("assignment, fragments", list(BAD_SETS.values()),
                         ids=list(BAD_SETS))
def test_bad_set_gives_one_line_error(assignment, fragments):
    one_line_error(run_cli("engine", "show", "--set", assignment), *fragments, quiet_stdout=True)


def test_boolean_for_number_is_rejected():
    one_line_error(run_cli("engine", "show", "--set", "mounts.k=true"),
                          "mounts.k", "true", "number", quiet_stdout=True)


def test_bad_gas_unit_names_the_allowed_units_verbatim():
    one_line_error(run_cli("engine", "show", "--set", "gas.unit=psi"),
                          "gas.unit", "psi", "'Pa', 'kPa' or 'bar'", quiet_stdout=True)


def test_bad_set_is_reported_by_every_engine_subcommand(tmp_path):
    for sub in (["show"], ["keys"], ["export", "--out", str(tmp_path / "x.toml")]):
        result = run_cli("engine", *sub, "--set", "mounts.k=-5")
        one_line_error(result, "mounts.k", "-5", quiet_stdout=True)
    assert not (tmp_path / "x.toml").exists()


def test_set_accepts_integers_spaces_and_bare_words():
    key, value = parse_assignment(" mounts.k = 300000 ")
    assert (key, value) == ("mounts.k", 300000)
    assert load_engine(None, {key: value}).mounts.k == 300000.0
    assert parse_assignment("model.formulation=consistent")[1] == "consistent"
    assert parse_assignment("mounts.k=5e5")[1] == 5e5


# -- engine files --------------------------------------------------------------------
def _set(data: dict, key: str, value) -> dict:
    section, name = key.split(".")
    data[section][name] = value
    return data


# (how to spoil the built-in engine's data, fragments of the message)
BAD_FILES = {
    "unknown key": (lambda d: _set(d, "mounts.kk", 1.0), ["mounts.kk", "unknown key"]),
    "unknown section": (lambda d: {**d, "mountz": {"k": 1.0}},
                        ["mountz", "unknown section", "mounts"]),
    "negative mass": (lambda d: _set(d, "masses.block_mass", -1.0),
                      ["masses.block_mass", "-1.0", "> 0"]),
    "negative stiffness": (lambda d: _set(d, "mounts.k", -5.0),
                           ["mounts.k", "-5.0", "> 0"]),
    "conrod shorter than crank": (
        lambda d: _set(d, "geometry.conrod_length", 0.01),
        ["geometry.conrod_length", "0.01", "greater than geometry.crank_radius"]),
    "nan": (lambda d: _set(d, "mounts.k", math.nan), ["mounts.k", "nan", "finite"]),
    "inf": (lambda d: _set(d, "mounts.k", math.inf), ["mounts.k", "inf", "finite"]),
    "string for number": (lambda d: _set(d, "mounts.k", "abc"),
                          ["mounts.k", "abc", "must be a number, not a string"]),
    "firing interval vs pin angle": (
        lambda d: _set(d, "geometry.firing_interval", 3.0),
        ["geometry.firing_interval", "3.0", "crank_pin_angle", "modulo 2 pi"]),
    "missing required key": (lambda d: {**d, "mounts": {"c": 2000.0, "spacing": 0.24}},
                             ["mounts.k", "required"]),
    "missing section": (lambda d: {k: v for k, v in d.items() if k != "masses"},
                        ["masses", "required"]),
    "gas file and inline both": (lambda d: _set(d, "gas.a", [1.0, 2.0]),
                                 ["gas.file", "gas.a"]),
    "inline gas of wrong length": (
        lambda d: {**d, "gas": {"unit": "kPa", "a": [1.0, 2.0, 3.0], "b": [1.0]}},
        ["gas.b", "1 values", "len(gas.a) - 1 = 2"]),
}


@pytest.mark.parametrize("spoil, fragments", list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_bad_engine_file_gives_one_line_error(tmp_path, spoil, fragments):
    path = write_engine(tmp_path, spoil(builtin_data()))
    one_line_error(run_cli("engine", "show", "--engine", path), *fragments, quiet_stdout=True)


def _gas_engine(tmp_path: Path, csv_text: str) -> str:
    (tmp_path / "gas.csv").write_text(csv_text)
    data = builtin_data()
    data["gas"] = {"file": "gas.csv", "unit": "kPa"}
    return write_engine(tmp_path, data)


def test_gas_file_with_missing_column(tmp_path):
    path = _gas_engine(tmp_path, "k,A_k\n0,1349.8\n1,1030.2\n2,801.0\n")
    one_line_error(run_cli("engine", "show", "--engine", path),
                          "gas.file", "gas.csv", "'A_k', 'k'", "k, A_k, B_k", quiet_stdout=True)


def test_gas_file_with_non_numeric_entry(tmp_path):
    path = _gas_engine(tmp_path, "k,A_k,B_k\n0,1349.8,\n1,abc,193.5\n")
    one_line_error(run_cli("engine", "show", "--engine", path),
                          "gas.file", "gas.csv", "abc", "non-numeric", quiet_stdout=True)


def test_gas_file_with_k_out_of_order(tmp_path):
    path = _gas_engine(tmp_path, "k,A_k,B_k\n0,1349.8,\n2,1030.2,193.5\n")
    one_line_error(run_cli("engine", "show", "--engine", path),
                          "gas.file", "gas.csv", "0, 1, 2", quiet_stdout=True)


def test_gas_file_resolved_beside_the_engine_file(tmp_path):
    path = _gas_engine(tmp_path, "k,A_k,B_k\n0,200.0,\n1,50.0,10.0\n")
    a, b = gas_coefficients(load_engine(path))
    assert list(a) == [200e3, 50e3] and list(b) == [10e3]


def test_nonexistent_engine_file(tmp_path):
    missing = str(tmp_path / "no_such_engine.toml")
    one_line_error(run_cli("engine", "show", "--engine", missing),
                          "no_such_engine.toml", "no such file", "karabulut2012", quiet_stdout=True)


def test_invalid_toml_syntax(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[mounts]\nk = = 250000\n")
    err = one_line_error(run_cli("engine", "show", "--engine", str(path)),
                                "broken.toml", "not valid TOML", "line 2", quiet_stdout=True)
    assert "column" in err


def test_error_messages_are_engine_errors_for_library_users(tmp_path):
    """The library raises EngineError (a ValueError) with the same one-line message."""
    with pytest.raises(EngineError,
                       match=r"^mounts\.k = -5: outside the plausible range > 0 and <= 1e\+12 N/m"):
        load_engine(None, {"mounts.k": -5})
    with pytest.raises(EngineError, match="unknown key"):
        load_engine(None, {"mounts.kk": 1.0})
    with pytest.raises(ValueError, match="no such file"):
        load_engine(tmp_path / "none.toml")


def test_model_params_validates_like_set():
    """The low-level ``EngineModel.params`` checks its overrides like ``--set``."""
    from mountopt.model import build_model

    m = build_model(load_engine())
    assert m.params({"mounts.k": 3e5})[m.param_index("mounts.k")] == 3e5
    for bad in (-1.0, math.nan):
        with pytest.raises(EngineError, match="mounts.k"):
            m.params({"mounts.k": bad})
    with pytest.raises(EngineError, match="mounts.stiffness"):
        m.params({"mounts.stiffness": 1.0})
    # Opting out (values validated elsewhere) skips the check.
    assert m.params({"mounts.k": -1.0}, validate=False)[m.param_index("mounts.k")] == -1.0


# -- docs/engine_format.md agrees with the schema ----------------------------------------
DOC = Path(__file__).resolve().parents[1] / "docs" / "engine_format.md"


def doc_tables() -> dict[str, list[dict[str, str]]]:
    """``{section: [row as {column: cell}]}`` of the key tables of engine_format.md."""
    tables: dict[str, list[dict[str, str]]] = {}
    section, header = None, None
    for line in DOC.read_text().splitlines():
        m = re.match(r"^##+ .*`\[\[?([a-z._]+)\]\]?`", line)
        if m:
            section, header = m.group(1), None
        elif line.startswith("| Key |"):
            header = [c.strip() for c in line.strip().strip("|").split("|")]
        elif header and section and line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            tables.setdefault(section, []).append(dict(zip(header, cells, strict=True)))
    return tables


def test_docs_tables_list_every_key_with_the_schemas_unit_range_and_default():
    tables = doc_tables()
    sections = {name: s.schema.model_fields for name, s in declared_sections().items()}
    sections["gas.traces"] = GasTrace.model_fields
    assert set(tables) == set(sections)
    for section, fields in sections.items():
        documented = {}
        for row in tables[section]:
            for key in re.findall(r"`([a-z][a-z0-9_]*)`", row["Key"]):
                documented[key] = row
        assert set(documented) == set(fields), section
        for key, row in documented.items():
            f, where = fields[key], f"{section}.{key}"
            if "Unit" in row:
                assert row["Unit"] == unit_of(f), where
            if range_of(f):
                assert f"`{range_of(f)}`" in row["Allowed"], (where, row["Allowed"])
            default = row["Default"]
            if f.is_required():
                assert default == "required", where
            elif f.default is None:
                assert default.startswith(("unset", "-")), (where, default)
            elif isinstance(f.default, bool):
                assert default == f"`{str(f.default).lower()}`", where
            elif isinstance(f.default, str):
                assert default == f"`{json.dumps(f.default)}`", where
            elif isinstance(f.default, list):
                assert json.loads(default.strip("`")) == f.default, (where, default)
            else:
                shown = default.strip("`")
                value = math.pi if shown == "pi" else float(shown)
                assert value == f.default, (where, default)
