"""Spatial engines: what the six-degree-of-freedom powertrain shows that the planar
model cannot (issue 13, item 7). Writes to results/spatial_engines/.

1. ``reduction``: the paper's engine in spatial form (``karabulut2012-spatial``, each
   planar mount split front/rear) against the planar consistent model with lateral
   motion at 3000 r/min: roll, bounce, lateral and transmitted forces agree; pitch,
   yaw and fore-aft stay at solver-tolerance level.
2. ``rocking``: the 180 deg twin and an inline three on the same block and mounts,
   without and with a balance shaft: the first-order free moment (the rocking couple
   the planar model cannot see), the block's pitch and yaw, the transmitted moment.
3. ``inline4``: the built-in ``inline4-transverse`` on three mounts: modes table,
   periodic steady state at idle (850 r/min), 3000 and 6000 r/min, order map of the
   vertical transmitted force.

Run: ``python studies/spatial_engines/run.py [--quick]`` (``--quick``: a coarse mesh
and a short order map, for the test suite).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import tomli_w

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modes import engine_modes
from mountopt.runs.orders import order_map
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint
from mountopt.solvers.periodic.continuation import continuation

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "spatial_engines"

#: planar metric -> spatial metric of the same quantity (planar right = spatial +y,
#: up = +z, roll = rotation about +x; docs/model.md section 13)
REDUCTION = {
    "roll_amplitude_rad": "block_rx_amplitude_rad",
    "roll_mean_rad": "block_rx_mean_rad",
    "bounce_amplitude_m": "block_z_amplitude_m",
    "lateral_amplitude_m": "block_y_amplitude_m",
    "transmitted_force_amplitude_N": "transmitted_force_z_amplitude_N",
    "transmitted_force_rms_N": "transmitted_force_z_rms_N",
    "transmitted_lateral_force_amplitude_N": "transmitted_force_y_amplitude_N",
    "load_torque_Nm": "load_torque_Nm",
    "speed_fluctuation": "speed_fluctuation",
}
#: spatial motions the planar model does not have
OUT_OF_PLANE = ["block_x_amplitude_m", "block_ry_amplitude_rad", "block_rz_amplitude_rad"]


def builtin(name: str) -> dict:
    return tomllib.loads((resources.files("mountopt.data") / f"{name}.toml").read_text())


def solver_for(engine, quick: bool) -> CollocationSolver:
    # The full study solves ~60 points per engine: compiled code pays for itself. The
    # quick form (the test) solves a few and would spend most of its time in the C
    # compiler on a machine with an empty cache.
    return CollocationSolver(build_model(engine, jit=not quick),
                             **({"n_intervals": 30} if quick else {}))


def reduction(quick: bool) -> pd.DataFrame:
    op = OperatingPoint.from_rpm(3000.0)
    planar = load_engine(None, {"model.formulation": "consistent", "model.lateral": True})
    spatial = load_engine("karabulut2012-spatial")
    mp = compute_metrics(solver_for(planar, quick).solve(op).require_converged())
    ms = compute_metrics(solver_for(spatial, quick).solve(op).require_converged())
    rows = [{"quantity": k, "planar": mp[k], "spatial": ms[v], "spatial metric": v,
             "relative difference": abs(ms[v] - mp[k]) / max(abs(mp[k]), 1e-300)}
            for k, v in REDUCTION.items()]
    rows += [{"quantity": f"(out of plane) {v}", "planar": 0.0, "spatial": ms[v],
              "spatial metric": v, "relative difference": float("nan")}
             for v in OUT_OF_PLANE]
    return pd.DataFrame(rows)


#: Axial spacing (m) of the two unbalances on each balance shaft, and their radius (m).
SHAFT_SPACING, SHAFT_RADIUS = 0.30, 0.03


def first_order_pitch_couple(engine) -> complex:
    """The crank train's first-order free moment about y per unit crank speed squared
    (N m s^2): ``c`` with ``M_y = Re(c exp(i theta)) omega^2``, from the model's own
    ``free_loads`` (block held, constant speed)."""
    model = build_model(engine)
    theta = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    m_y = np.array([float(np.array(model.free_loads(t, 1.0, model.p0)[1])[1, 0])
                    for t in theta])
    return 2 * np.mean(m_y * np.exp(-1j * theta))


def shaft_pair(data: dict, couple: complex) -> list[dict]:
    """Two first-order balance shafts (one with the crank, one against it), each with two
    opposite unbalances SHAFT_SPACING apart about the centre of mass, cancelling a
    first-order pitch couple ``M_y = C cos(theta + alpha)`` (``couple = C e^{i alpha}``):
    each shaft gives half, and their yaw couples cancel (docs: the counter-rotating
    pair). Unbalance m r = C / (2 L)."""
    C, alpha = abs(couple), float(np.angle(couple))
    x_g = data["powertrain"]["centre_of_mass"][0]
    L = SHAFT_SPACING
    mass = C / (2 * L) / SHAFT_RADIUS
    out = []
    for ratio, phase in ((1, alpha), (-1, -alpha)):
        for side, extra in ((1, 0.0), (-1, math.pi)):
            name = f"{'with' if ratio > 0 else 'against'}_{'rear' if side > 0 else 'front'}"
            out.append({"name": name, "ratio": ratio, "x": x_g + side * L / 2, "y": 0.0, "z": -0.05,
                        "mass": mass, "radius": SHAFT_RADIUS, "phase": phase + extra})
    return out


def twin_variants(tmp: Path) -> dict[str, object]:
    """Engines of the rocking study: the paper's block, mounts and cylinder geometry
    (spatial), with different crank trains; the 180 deg twin and the inline three
    without counterweights (their first-order forces cancel between the throws; what
    is left is the rocking couple), without and with a counter-rotating pair of
    first-order balance shafts designed from the model's own free moment."""
    base = builtin("karabulut2012-spatial")
    out = {}

    def load(label: str, data: dict):
        path = tmp / (label.replace(" ", "_").replace("+", "plus") + ".toml")
        path.write_text(tomli_w.dumps(data))
        return load_engine(str(path))

    out["inline-2-360 (the paper's crank)"] = load("paper", base)
    for layout in ("inline-2-180", "inline-3"):
        data = copy.deepcopy(base)
        data["geometry"]["layout"] = layout
        data["counterweights"]["mass"] = 0.0
        data["engine"]["name"] = f"{layout} on the paper's block"
        plain = load(layout, data)
        out[layout] = plain
        shafts = copy.deepcopy(data)
        shafts["balance_shaft"] = shaft_pair(data, first_order_pitch_couple(plain))
        shafts["engine"]["name"] = f"{layout} with a counter-rotating balance-shaft pair"
        out[f"{layout} + balance shafts"] = load(f"{layout}_shafts", shafts)
    return out


def rocking(quick: bool, tmp: Path) -> pd.DataFrame:
    rows = []
    op = OperatingPoint.from_rpm(3000.0)
    keys = ("free_moment_vector_amplitude_Nm", "free_moment_y_order_1",
            "free_moment_z_order_1", "free_moment_y_order_2", "free_force_vector_amplitude_N",
            "transmitted_moment_vector_amplitude_Nm", "transmitted_force_vector_amplitude_N",
            "block_ry_amplitude_rad", "block_rz_amplitude_rad", "block_rx_amplitude_rad")
    for label, engine in twin_variants(tmp).items():
        sol = solver_for(engine, quick).solve(op)
        m = compute_metrics(sol)
        row = {"engine": label, "converged": m["converged"]}
        if m["converged"]:
            row.update({k: m[k] for k in keys})
        rows.append(row)
    return pd.DataFrame(rows)


def inline4(quick: bool) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, dict]:
    engine = load_engine("inline4-transverse")
    modes = engine_modes(engine)
    table = pd.DataFrame(modes.kinetic_energy_percent,
                         index=["x", "y", "z", "rx", "ry", "rz"],
                         columns=[f"{f:.2f} Hz" for f in modes.frequencies_hz])
    solver = solver_for(engine, quick)
    speeds = [850.0, 3000.0, 6000.0]
    sols = list(continuation(solver, [OperatingPoint.from_rpm(s) for s in speeds]))
    keep = ["load_torque_Nm", "speed_fluctuation", "transmitted_force_vector_amplitude_N",
            "transmitted_moment_vector_amplitude_Nm", "block_rx_amplitude_rad",
            "block_ry_amplitude_rad", "block_z_amplitude_m",
            *[f"mount_{n}_force_vector_amplitude_N" for n in solver.model.mount_names]]
    periodic = pd.DataFrame([{"speed_rpm": s, **{k: compute_metrics(sol)[k] for k in keep}}
                             for s, sol in zip(speeds, sols, strict=True)
                             if sol.converged])
    grid = np.linspace(800, 6000, 8 if quick else 53)
    omap = order_map(solver, grid, "transmitted_force_z")
    info = {"frequencies_hz": [float(f) for f in modes.frequencies_hz],
            "dominant": modes.dominant(),
            "torque_roll_axis": [float(v) for v in modes.torque_roll_axis],
            "roll_axis_angle_deg": modes.roll_axis_angle_deg}
    return table, periodic, omap, info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    red = reduction(args.quick)
    red.to_csv(out / "reduction.csv", index=False)
    print(red.to_string(index=False, float_format="%.6g"))
    with tempfile.TemporaryDirectory() as tmp:
        rock = rocking(args.quick, Path(tmp))
    rock.to_csv(out / "rocking.csv", index=False)
    print(rock.to_string(index=False, float_format="%.4g"))
    ke, periodic, omap, info = inline4(args.quick)
    ke.to_csv(out / "inline4_modes_ke_percent.csv")
    periodic.to_csv(out / "inline4_periodic.csv", index=False)
    omap.to_csv(out / "inline4_orders.csv", index=False)
    (out / "inline4_modes.json").write_text(json.dumps(info, indent=2))
    print(ke.round(1).to_string())
    print(periodic.to_string(index=False, float_format="%.4g"))
    from mountopt.model.modes import engine_modes as _modes
    from mountopt.plotting.modes import plot_modes
    from mountopt.plotting.orders import plot_order_map

    plot_modes(_modes(load_engine("inline4-transverse")), out / "inline4_modes.png")
    plot_order_map(omap, out / "inline4_orders.png", "transmitted_force_z")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
