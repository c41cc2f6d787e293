"""Which engine orders excite the block: from the model itself, for any engine."""

from __future__ import annotations

import numpy as np

from mountopt.description.engine import Engine
from mountopt.model.system import EngineModel, build_model

#: An order counts as excited above this fraction of the largest order's amplitude in
#: some direction. Orders that cancel by symmetry come out at 1e-12 (rounding) to 1e-6
#: (the inline four's half orders: the side-force fixed point's residual asymmetry
#: between cylinders); an order below 0.1 % of the largest is no excitation to isolate.
EXCITED_FRACTION = 1e-3


def excitation_orders(model: EngineModel, params: np.ndarray | None = None,
                      samples: int = 720, max_order: float = 10.0) -> dict[float, float]:
    """Relative amplitude (largest = 1) of each engine order 0.5, 1, ... in the block's
    excitation: the spectrum, over one cycle at the engine's speed, of the block
    accelerations with the block held at rest and the crank turning at constant speed
    (gas, inertia and friction forces of every cylinder included, mounts unloaded)."""
    p = model.p0 if params is None else np.asarray(params, float)
    n_q = model.n_q
    omega = float(model.engine.operation.speed_rpm) * np.pi / 30
    theta = np.linspace(0.0, 4 * np.pi, samples, endpoint=False)
    X = np.zeros((model.n_x, samples))
    X[0], X[n_q] = theta, omega
    nu = model.dynamics.size1_in(2)
    xdot = np.array(model.dynamics.map(samples)(X, p, np.zeros((nu, samples))))
    acc = xdot[n_q + 1:2 * n_q]  # block accelerations (the model contract's x order)
    spec = np.abs(np.fft.rfft(acc, axis=1))[:, 1:int(2 * max_order) + 1]
    scale = np.maximum(spec.max(axis=1, keepdims=True), 1e-300)
    rel = (spec / scale).max(axis=0)
    return {k / 2: float(r) for k, r in enumerate(rel, start=1)}


def lowest_excitation_order(engine: Engine, model: EngineModel | None = None) -> float:
    """Lowest engine order that excites the block (:func:`excitation_orders` above
    :data:`EXCITED_FRACTION`): 1 for the paper's in-phase twin firing every revolution,
    0.5 for a 180 deg twin, 2 for a balanced inline four."""
    model = build_model(engine) if model is None else model
    orders = excitation_orders(model)
    return min(o for o, r in orders.items() if r > EXCITED_FRACTION)
