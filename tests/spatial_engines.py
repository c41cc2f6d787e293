"""Engine descriptions for the spatial-model tests, built from the built-in files.

Not a test module: helpers shared by tests/test_spatial_*.py.
"""

from __future__ import annotations

import copy
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
import tomli_w

from mountopt.description.engine import Engine, load_engine

LOSSLESS = {  # gas, crankcase pressure and friction off (mount damping: per mount)
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
    "operation.crankcase_pressure": 0.0,
    "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
    "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
    "friction.big_end_bearing": 0.0,
}


@cache
def _builtin(name: str) -> dict:
    return tomllib.loads((resources.files("mountopt.data") / f"{name}.toml").read_text())


def builtin_data(name: str) -> dict:
    """A built-in engine as plain data (what a TOML file holds), a fresh copy."""
    return copy.deepcopy(_builtin(name))


def write(tmp: Path, data: dict, name: str = "engine.toml") -> str:
    """Write engine data as TOML (the gas file resolved as a built-in) and return the
    path."""
    path = Path(tmp) / name
    path.write_text(tomli_w.dumps(data))
    return str(path)


def engine_from(tmp: Path, data: dict, overrides: dict | None = None) -> Engine:
    return load_engine(write(tmp, data), overrides)


def lossless(data: dict) -> dict:
    """``data`` with every mount damper off (the rest of LOSSLESS goes as overrides)."""
    data = copy.deepcopy(data)
    for m in data["mount"]:
        m["c_u"] = m["c_v"] = m["c_w"] = 0.0
    return data


# -- a symmetric layout whose modes decouple (test_spatial_modes, test_spatial_static) --
A, B = 0.20, 0.15  # mounts at x_G +- A, y = +-B, in the plane of the centre of mass
K_U, K_V, K_W = 1.0e5, 2.0e5, 3.0e5
R_U = 0.076  # counterweight radius making the crank train's centre of mass z = 0


def decoupled_data() -> dict:
    """karabulut2012-spatial on four equal mounts at x_G +- A, y = +-B in the plane of
    the held assembly's centre of mass, axes aligned."""
    data = builtin_data("karabulut2012-spatial")
    g, m = data["geometry"], data["masses"]
    x_g = data["powertrain"]["centre_of_mass"][0]
    # m_u R_u = m_p (R + l): pistons at TDC and counterweights balance about the axis.
    data["counterweights"].update({
        "mass": m["reciprocating"] * (g["crank_radius"] + g["conrod_length"]) / R_U,
        "radius": R_U})
    data["mount"] = [
        {"name": f"m{i}", "x": x_g + sx * A, "y": sy * B, "z": 0.0, "k_u": K_U, "k_v": K_V,
         "k_w": K_W, "c_u": 100.0, "c_v": 100.0, "c_w": 100.0}
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1)))]
    return data


def decoupled_closed_forms(data: dict) -> np.ndarray:
    """sqrt(K_ii / M_ii) / 2 pi of each direction (Hz), sorted.

    Table 2's reading (docs/model.md 13.3): the powertrain's mass and tensor and I_CR
    include the counterweights, counted on the crank axis at their x; the held assembly
    has them at radius R_u instead, which adds m_u R_u^2 to I_yy only (their polar part
    about x is I_CR's, their axial offsets are already in the powertrain's tensor).
    """
    g, m, cw, pt = data["geometry"], data["masses"], data["counterweights"], data["powertrain"]
    m_p, m_u, R_u = m["reciprocating"], cw["mass"], cw["radius"]
    s = g["crank_radius"] + g["conrod_length"]  # gudgeon-pin height at TDC
    dx = g["cylinder_spacing"] / 2  # both cylinders +-dx from the centre of mass
    mass = pt["mass"] + 2 * m_p
    I = np.diag(pt["inertia"])
    I_xx = I[0] + m["crank_flywheel_inertia"] + 2 * m["conrod_inertia"] + 2 * m_p * s**2
    I_yy = I[1] + 2 * m_p * (s**2 + dx**2) + 2 * m_u * R_u**2
    I_zz = I[2] + 2 * m_p * dx**2
    k = [4 * K_U / mass, 4 * K_V / mass, 4 * K_W / mass, 4 * K_W * B**2 / I_xx,
         4 * K_W * A**2 / I_yy, 4 * (K_U * B**2 + K_V * A**2) / I_zz]
    return np.sort(np.sqrt(k) / (2 * np.pi))
