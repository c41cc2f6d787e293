"""Engine descriptions for the spatial-model tests, built from the built-in files.

Not a test module: helpers shared by tests/test_spatial_*.py.
"""

from __future__ import annotations

import copy
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path

import tomli_w

from mountopt.engine import Engine, load_engine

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
