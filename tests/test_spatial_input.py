"""Bad spatial engine input: one line ``mountopt: error: ...`` naming the field, exit 2
(issue 13, "What must be shown"), through the real command line."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from cli_checks import one_line_error as assert_one_line_error
from mountopt.cli import main
from mountopt.description.engine import load_engine
from spatial_engines import builtin_data, write


def show(*args: str):
    return CliRunner().invoke(main, ["engine", "show", *args])


def _two_cylinders(firing2: float, pin2: float = 0.0) -> list[dict]:
    return [{"x": 0.0, "firing_angle": 0.0},
            {"x": 0.096, "pin_angle": pin2, "firing_angle": firing2}]


def _edit(kind: str):
    """Engine data with one kind of bad input (karabulut2012-spatial otherwise)."""
    d = builtin_data("karabulut2012-spatial")
    pt = d["powertrain"]
    if kind == "non-symmetric inertia":
        pt["inertia"] = [[2.4, 0.2, 0.0], [0.1, 3.0, 0.0], [0.0, 0.0, 2.6]]
    elif kind == "indefinite inertia":
        pt["inertia"] = [[2.4, 2.9, 0.0], [2.9, 3.0, 0.0], [0.0, 0.0, 2.6]]
    elif kind == "triangle inequality":
        pt["inertia"] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.5]]
    elif kind == "two mounts":
        d["mount"] = d["mount"][:2]
    elif kind == "collinear mounts":
        for m, x in zip(d["mount"][:3], (-0.1, 0.05, 0.2), strict=True):
            m.update({"x": x, "y": 0.0, "z": 0.0})
        d["mount"] = d["mount"][:3]
    elif kind == "zero rates":
        for m in d["mount"]:
            m["k_u"] = 0.0
    elif kind == "colliding firing angles":
        del d["geometry"]["layout"]
        d["cylinder"] = _two_cylinders(4 * 3.141592653589793)  # 4 pi = 0 (mod 4 pi)
    elif kind == "firing off its TDC":
        del d["geometry"]["layout"]
        d["cylinder"] = _two_cylinders(1.0)
    elif kind == "unknown layout":
        d["geometry"]["layout"] = "inline-5"
    elif kind == "paper with spatial":
        d["model"]["formulation"] = "paper"
    elif kind == "planar key in a spatial engine":
        d["masses"]["block_mass"] = 75.0
    elif kind == "counterweight on no cylinder":
        d["counterweight"] = [{"cylinder": "7", "mass": 0.5, "radius": 0.03}]
    elif kind == "layout without spacing":
        del d["geometry"]["cylinder_spacing"]
    elif kind == "mount without a name":
        del d["mount"][0]["name"]
    elif kind == "unknown mount key":
        d["mount"][0]["k_q"] = 1.0
    return d


BAD_FILES = {  # kind -> fragments of the message
    "non-symmetric inertia": ["powertrain.inertia", "not symmetric", "0.2", "0.1"],
    "indefinite inertia": ["powertrain.inertia", "not positive definite"],
    "triangle inequality": ["powertrain.inertia", "triangle inequality"],
    "two mounts": ["[[mount]]", "without stiffness", "three mounts"],
    "collinear mounts": ["[[mount]]", "without stiffness", "mostly rx"],
    "zero rates": ["[[mount]]", "without stiffness", "mostly x"],
    "colliding firing angles": ["cylinder.2.firing_angle", "collides",
                                "cylinder.1.firing_angle"],
    "firing off its TDC": ["cylinder.2.firing_angle", "top dead centre"],
    "unknown layout": ["geometry.layout", "inline-5", "unknown layout", "inline-4"],
    "paper with spatial": ["model.formulation", "paper", "model.dof", "planar"],
    "planar key in a spatial engine": ["masses.block_mass", "not used", "spatial"],
    "counterweight on no cylinder": ["counterweight.1.cylinder", "'7'", "no such cylinder"],
    "layout without spacing": ["geometry.cylinder_spacing", "required", "inline-2-360"],
    "mount without a name": ["mount[0].name", "non-empty string"],
    "unknown mount key": ["mount.A_front", "k_q"],
}


@pytest.mark.parametrize("kind", list(BAD_FILES))
def test_bad_spatial_file(tmp_path, kind):
    path = write(tmp_path, _edit(kind))
    assert_one_line_error(show("--engine", path), *BAD_FILES[kind])


BAD_SETS = {
    "indefinite by --set": ("powertrain.inertia.xx=-1",
                            ["powertrain.inertia", "not positive definite"]),
    "unknown mount": ("mount.C.k_u=1e5", ["mount.C", "no mount named", "A_front"]),
    "negative rate": ("mount.A_front.k_w=-5", ["mount.A_front.k_w", "-5",
                                               "plausible range >= 0", "N/m"]),
    "boolean rate": ("mount.A_front.k_w=true", ["mount.A_front.k_w", "not a boolean"]),
    "unknown key": ("mount.A_front.stiffness=1", ["mount.A_front.stiffness", "k_u"]),
    "unknown inertia entry": ("powertrain.inertia.xq=1", ["powertrain.inertia.xq", "xy"]),
    "generated cylinder": ("cylinder.1.x=0.1", ["cylinder.1", "geometry.layout"]),
    "unknown layout": ('geometry.layout="v12"', ["geometry.layout", "v12", "boxer-2"]),
    "paper with spatial": ("model.formulation=paper", ["model.formulation", "spatial"]),
}


@pytest.mark.parametrize("kind", list(BAD_SETS))
def test_bad_spatial_set(kind):
    assignment, fragments = BAD_SETS[kind]
    assert_one_line_error(show("--engine", "karabulut2012-spatial", "--set", assignment),
                          *fragments)


def test_spatial_sections_refused_on_the_planar_model(tmp_path):
    d = builtin_data("karabulut2012")
    d["mount"] = builtin_data("karabulut2012-spatial")["mount"]
    assert_one_line_error(show("--engine", write(tmp_path, d)), "[mount]",
                          "model.dof = \"spatial\"")
    assert_one_line_error(show("--set", 'geometry.layout="inline-4"'), "geometry.layout",
                          "spatial")
    # and the planar engine's own section is refused on the spatial body
    assert_one_line_error(show("--set", "model.dof=spatial"), "[mounts]",
                          "only with model.dof = \"planar\"")


def test_three_part_keys_round_trip(tmp_path):
    e = load_engine("karabulut2012-spatial", {"powertrain.inertia.xy": 0.1,
                                              "mount.B_rear.k_v": 2.0e5,
                                              "powertrain.centre_of_mass.z": 0.01})
    assert e.powertrain.inertia[0][1] == e.powertrain.inertia[1][0] == 0.1
    assert e.get("mount.B_rear.k_v") == 2.0e5 and e.get("powertrain.centre_of_mass.z") == 0.01
    assert "mount.B_rear.k_v" in e.numeric_keys()
    r = CliRunner().invoke(main, ["engine", "keys", "--engine", "karabulut2012-spatial",
                                  "--set", "mount.B_rear.k_v=2e5"])
    assert r.exit_code == 0 and "mount.B_rear.k_v = 200000.0" in r.output
    out = tmp_path / "exported.toml"
    for name in ("karabulut2012-spatial", "inline4-transverse"):
        r = CliRunner().invoke(main, ["engine", "export", "--engine", name, "--set",
                                      "powertrain.inertia.yz=0.05", "--out", str(out)])
        assert r.exit_code == 0, r.output
        a, b = load_engine(name, {"powertrain.inertia.yz": 0.05}), load_engine(str(out))
        assert a.numeric_keys() == b.numeric_keys()
        assert all(a.get(k) == b.get(k) for k in a.numeric_keys())


def test_powertrain_must_exceed_the_counterweights_it_includes():
    """Table 2's reading: the powertrain and I_CR include the counterweights."""
    assert_one_line_error(show("--engine", "karabulut2012-spatial", "--set",
                               "counterweights.mass=40"), "powertrain.mass", "counterweights")
    assert_one_line_error(show("--engine", "karabulut2012-spatial", "--set",
                               "counterweights.radius=0.3"),
                          "masses.crank_flywheel_inertia", "counterweights")
