"""A front that collapses to a point says so; the default pair is a real trade-off.

At 3000 r/min (above the block resonances) the transmitted force and the block
motion both fall as the mounts soften: with the stiffness free, both are minimised by
the softest mounts the static-roll limit allows, the two single-objective optima are
the same design and there is no front (COLLAPSE_RTOL argues the tolerance). (With the
damping free too the block motion is flat in it to 0.3 % over 300..4000 N s/m and
not convex: a poor optimisation problem, not a test of the collapse.) Transmitted
force against static roll under load (isolation against motion control) is the
trade-off designers face: soft mounts isolate, stiff mounts hold the engine still.
"""

from __future__ import annotations

import pytest

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec
from mountopt.runs.pareto import COLLAPSE_RTOL, pareto_front

SPEC = dict(speeds_rpm=[3000.0],
            bounds={"mounts.k": (1e5, 1e6)})


def test_force_and_block_motion_collapse_to_one_design():
    df = pareto_front(load_engine(), ["mount-force", "block-amplitude"],
                      OptimizationSpec(**SPEC, free=["k"]), points=5)
    assert df.attrs["collapsed"] and "collapses to a point" in df.attrs["collapsed"]
    assert len(df) == 2 and df["converged"].all()
    a, b = (df[c].to_numpy() for c in ("objective_top_displacement_amplitude_m",
                                       "objective_transmitted_force_amplitude_N"))
    assert a[0] == pytest.approx(a[1], rel=COLLAPSE_RTOL)
    assert b[0] == pytest.approx(b[1], rel=COLLAPSE_RTOL)


def test_force_against_static_roll_is_a_trade_off():
    df = pareto_front(load_engine(), ["mount-force", "static-roll"],
                      OptimizationSpec(**SPEC, free=["k", "c"]), points=4)
    assert not df.attrs.get("collapsed")
    assert len(df) == 4 and df["converged"].all() and (df["pareto_rank"] == 0).all()
    force = df["objective_transmitted_force_amplitude_N"].to_numpy()
    roll = df["objective_static_roll_rad"].to_numpy()
    # Along the front: less roll costs more force, monotonically, by a real margin.
    order = roll.argsort()
    assert all(force[order][i] > force[order][i + 1] for i in range(len(df) - 1))
    assert force.max() > 1.5 * force.min() and roll.max() > 1.5 * roll.min()
