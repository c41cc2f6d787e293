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

from mountopt.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.spatial.modes import engine_modes
from mountopt.orders import order_map
from mountopt.periodic import CollocationSolver, OperatingPoint
from mountopt.periodic.continuation import continuation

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
    return CollocationSolver(build_model(engine, jit=True),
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


def twin_variants() -> dict[str, dict]:
    """Engine data of the rocking study: one block, mounts and cylinder geometry (the
    paper's, spatial), different crank trains, without and with a balance shaft."""
    base = builtin("karabulut2012-spatial")
    out = {}
    g = base["geometry"]
    m_p, R = base["masses"]["reciprocating"], g["crank_radius"]
    x_mid = base["powertrain"]["centre_of_mass"][0]
    for layout, n in (("inline-2-360", 2), ("inline-2-180", 2), ("inline-3", 3)):
        data = copy.deepcopy(base)
        data["geometry"]["layout"] = layout
        data["engine"]["name"] = f"{layout} on the paper's block"
        if layout != "inline-2-360":
            # Counterweights on every throw against its own pin at full first-order
            # balance of the rotating part, as the paper's rule does per throw.
            data["counterweights"] = {"mass": base["counterweights"]["mass"],
                                      "radius": R, "angle": math.pi}
        out[layout] = data
        if layout in ("inline-2-180", "inline-3"):
            # A pair of first-order balance shafts (one turning with the crank, one
            # against it, at the ends of the block) whose unbalances, phased against the
            # rocking couple, cancel its first order: mass m_b at radius r_b with
            # m_b r_b L = m_p R s (s the cylinder pitch moment arm, L the shaft spacing).
            shafts = copy.deepcopy(data)
            spacing = g["cylinder_spacing"]
            arm = spacing if n == 2 else math.sqrt(3) * spacing
            L = 0.3
            mb_rb = 0.5 * m_p * R * arm / L
            shafts["balance_shaft"] = [
                {"name": name, "ratio": ratio, "x": x_mid + sx * L / 2, "y": 0.0,
                 "z": -0.05, "mass": mb_rb / 0.03, "radius": 0.03, "phase": phase}
                for name, ratio, sx, phase in (("front", 1, -1, math.pi), ("rear", -1, 1, 0.0))]
            shafts["engine"]["name"] = f"{layout} with a first-order balance-shaft pair"
            out[f"{layout} + balance shafts"] = shafts
    return out


def rocking(quick: bool, tmp: Path) -> pd.DataFrame:
    rows = []
    op = OperatingPoint.from_rpm(3000.0)
    for label, data in twin_variants().items():
        path = tmp / (label.replace(" ", "_").replace("+", "plus") + ".toml")
        path.write_text(tomli_w.dumps(data))
        engine = load_engine(str(path))
        sol = solver_for(engine, quick).solve(op)
        m = compute_metrics(sol)
        row = {"engine": label, "converged": m["converged"]}
        if m["converged"]:
            for key in ("free_moment_vector_amplitude_Nm", "free_force_vector_amplitude_N",
                        "free_moment_z_order_1", "free_moment_y_order_1",
                        "free_moment_z_order_2", "transmitted_moment_vector_amplitude_Nm",
                        "transmitted_force_vector_amplitude_N", "block_ry_amplitude_rad",
                        "block_rz_amplitude_rad", "block_rx_amplitude_rad"):
                row[key] = m[key]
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
    from mountopt.model.spatial.modes import engine_modes as _modes
    from mountopt.plotting.modes import plot_modes
    from mountopt.plotting.orders import plot_order_map

    plot_modes(_modes(load_engine("inline4-transverse")), out / "inline4_modes.png")
    plot_order_map(omap, out / "inline4_orders.png", "transmitted_force_z")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
