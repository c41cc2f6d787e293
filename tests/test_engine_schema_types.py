"""Property test over the engine schema: every numeric key of every section, planar and
spatial, refuses a string, a boolean, NaN, inf and an empty array with a one-line error
that names the key (issue 26, classes 1-3).

The keys are enumerated from the schema itself (``mountopt.description.sections.sections()``),
not listed here, so a key added later is covered without editing this file. Each bad
value is written into a copy of a built-in engine's TOML data (TOML has ``nan`` and
``inf`` literals, so the file route sees them as a user's file would) and loaded.
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from importlib import resources

import pytest
import tomli_w
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import EngineError, load_engine
from mountopt.description.sections import sections

BAD_VALUES = {"string": "12.5", "boolean": True, "nan": math.nan, "inf": math.inf,
              "empty array": []}
#: Where each section's keys are tried: a built-in engine that has the section.
PLANAR_SECTIONS = ("model", "mounts", "geometry", "masses", "counterweights", "friction",
                   "gas", "operation")
LIST_SECTIONS = {"cylinder": "1", "counterweight": "1", "balance_shaft": "1",
                 "mount": "A"}


def _numeric(annotation) -> bool:
    """Whether a field holds numbers: float, int, a Literal of numbers, lists of them
    (optional or not); booleans and strings are not numeric."""
    if annotation in (float, int):
        return True
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Literal:
        return all(isinstance(a, int | float) and not isinstance(a, bool) for a in args)
    if origin in (typing.Union, types.UnionType):
        return any(_numeric(a) for a in args if a is not type(None))
    if origin is list:
        return _numeric(args[0])
    return False


def _numeric_fields(section: str) -> list[str]:
    return [name for name, f in sections()[section].schema.model_fields.items()
            if _numeric(f.annotation)]


def _data(name: str) -> dict:
    return tomllib.loads((resources.files("mountopt.data") / f"{name}.toml").read_text())


def _spatial_data() -> dict:
    """karabulut2012-spatial with an explicit cylinder table, a counterweight and a
    balance shaft entry, so that every list section is present."""
    data = _data("karabulut2012-spatial")
    engine = load_engine("karabulut2012-spatial")
    from mountopt.model.cylinder_table import cylinder_table

    cyls = [{k: v for k, v in c.items() if v is not None and k != "spacings"}
            for c in cylinder_table(engine)]
    data["cylinder"] = cyls
    data["geometry"].pop("layout", None)
    data["geometry"].pop("cylinder_spacing", None)
    data["counterweight"] = [{"cylinder": cyls[0]["name"], "mass": 0.1, "radius": 0.03}]
    data["balance_shaft"] = [{"ratio": 2, "x": 0.0, "y": 0.0, "z": -0.1, "mass": 0.0,
                              "radius": 0.02}]
    data["mount"][0]["name"] = "A"
    return data


def _cases():
    for section in PLANAR_SECTIONS:
        for name in _numeric_fields(section):
            yield "karabulut2012", section, None, name
    for name in _numeric_fields("powertrain"):
        yield "spatial", "powertrain", None, name
    for section, entry in LIST_SECTIONS.items():
        for name in _numeric_fields(section):
            yield "spatial", section, entry, name


CASES = list(_cases())


def test_the_enumeration_sees_the_schema():
    """The enumeration is not empty by accident: it holds keys of every kind."""
    keys = {f"{s}.{n}" for _, s, _, n in CASES}
    for key in ("mounts.k", "mounts.k_b", "model.side_force_iterations", "gas.a",
                "powertrain.inertia", "powertrain.centre_of_mass", "mount.k_u",
                "mount.k1_w", "cylinder.x", "balance_shaft.ratio", "counterweight.mass"):
        assert key in keys, key
    assert len(CASES) > 150


def test_the_unmodified_data_loads():
    """The base data of the cases is itself a valid engine (so each refusal below is
    the bad value's doing)."""
    load_engine(None)
    path_data = _spatial_data()
    from mountopt.description.engine import _validate

    _validate(path_data, None)


@pytest.mark.parametrize("bad", list(BAD_VALUES), ids=list(BAD_VALUES))
@pytest.mark.parametrize("base, section, entry, name", CASES,
                         ids=[f"{s}.{e + '.' if e else ''}{n}" for _, s, e, n in CASES])
def test_numeric_key_refuses(base, section, entry, name, bad, tmp_path):
    data = _data(base) if base != "spatial" else _spatial_data()
    value = BAD_VALUES[bad]
    if entry is None:
        data.setdefault(section, {})[name] = value
        key = f"{section}.{name}"
    else:
        target = next(e for e in data[section]
                      if e.get("name", str(data[section].index(e) + 1)) == entry)
        target[name] = value
        key = f"{section}.{entry}.{name}"
    if base != "spatial" and section == "gas" and name in ("a", "b"):
        data["gas"].pop("file", None)  # inline series instead of the file
        data["gas"].setdefault("a", [100.0, 1.0])
        data["gas"].setdefault("b", [1.0])
        data["gas"][name] = value
    path = tmp_path / "engine.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(EngineError) as err:
        load_engine(str(path))
    msg = str(err.value)
    assert "\n" not in msg
    assert key in msg, msg


@pytest.mark.parametrize("text, fragment", [
    ('mass = "165"', "powertrain.mass"),
    ("inertia = [[[[1.0]]], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]", "powertrain.inertia"),
    ("centre_of_mass = [0.0, \"0.1\", 0.0]", "powertrain.centre_of_mass"),
])
def test_cli_names_the_key(text, fragment, tmp_path):
    """Through the command line: one line, exit 2, the key named (spot checks; the
    property test above covers every key through the library)."""
    src = (resources.files("mountopt.data") / "inline4-transverse.toml").read_text()
    head, body = src.split("[powertrain]", 1)
    lines = body.split("\n")
    key = text.split(" =")[0]
    lines = [text if line.startswith(f"{key} ") or line.startswith(f"{key}=") else line
             for line in lines]
    path = tmp_path / "e.toml"
    path.write_text(head + "[powertrain]" + "\n".join(lines))
    res = CliRunner().invoke(main, ["modes", "--engine", str(path)])
    one_line_error(res, fragment)


def test_empty_list_sections_and_empty_file(tmp_path):
    """``cylinder = []`` is a slip, not "no cylinders"; an empty file says it is empty."""
    src = (resources.files("mountopt.data") / "inline4-transverse.toml").read_text()
    for section in ("cylinder", "mount", "balance_shaft", "counterweight"):
        path = tmp_path / f"{section}.toml"
        path.write_text(f"{section} = []\n" + src.replace("[[mount]]", "[[mountX]]")
                        if section == "mount" else f"{section} = []\n" + src)
        if section == "mount":  # [[mount]] tables and mount = [] cannot both be TOML
            data = tomllib.loads(src)
            data["mount"] = []
            path.write_text(tomli_w.dumps(data))
        res = CliRunner().invoke(main, ["modes", "--engine", str(path)])
        one_line_error(res, f"{section} = []")
    for text in ("", "# only a comment\n", "\n\n"):
        path = tmp_path / "empty.toml"
        path.write_text(text)
        res = CliRunner().invoke(main, ["periodic", "--engine", str(path)])
        one_line_error(res, "empty")


def test_crank_radius_error_names_the_keys(tmp_path):
    """The crank radius and conrod length are reported against the keys they come from:
    geometry's, or a cylinder's own override."""
    data = _spatial_data()
    data["cylinder"][0]["conrod_length"] = 0.05
    data["geometry"]["crank_radius"] = 0.06
    path = tmp_path / "e.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(EngineError, match=r"^geometry\.crank_radius = 0\.06: must be less "
                       r"than cylinder\.1\.conrod_length = 0\.05"):
        load_engine(str(path))
    data["geometry"]["crank_radius"] = 0.04
    data["cylinder"][1]["crank_radius"] = 0.2
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(EngineError, match=r"^cylinder\.2\.crank_radius = 0\.2: must be less "
                       r"than geometry\.conrod_length"):
        load_engine(str(path))
