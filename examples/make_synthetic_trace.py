"""Write examples/synthetic_pressure_trace.csv: a SYNTHETIC cylinder-pressure trace.

Not a measurement: the pressure of the paper's Fourier series (Karabulut 2012,
Table 1, the built-in engine's ``[gas]``) sampled every 1 deg over one cycle, plus
Gaussian noise of 0.02 bar + 0.5 % of the pressure (seed 2012), as a pressure
transducer might add. It exists
so that ``mountopt pressure fit`` can be tried without data of one's own:

    mountopt pressure fit examples/synthetic_pressure_trace.csv --out fitted.toml

The fit recovers Table 1 to within the noise (tests/test_pressure.py checks it).
Run from the repository root: ``python examples/make_synthetic_trace.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.description.engine import load_engine
from mountopt.model.gas import gas_pressure
from mountopt.model.pressure import gas_coefficients

NOISE_BAR = 0.02
NOISE_REL = 0.005
SEED = 2012
OUT = Path(__file__).with_name("synthetic_pressure_trace.csv")


def trace_text() -> str:
    """The CSV text of the synthetic trace (deterministic: fixed seed)."""
    a, b = gas_coefficients(load_engine())  # Pa
    theta_deg = np.arange(720.0)
    p_bar = gas_pressure(np.radians(theta_deg), a, b) / 1e5
    sigma = NOISE_BAR + NOISE_REL * p_bar
    p_bar += sigma * np.random.default_rng(SEED).standard_normal(theta_deg.size)
    lines = [
        "# SYNTHETIC cylinder-pressure trace, not a measurement: Karabulut 2012 Table 1",
        f"# (the built-in engine's gas series) every 1 deg, plus Gaussian noise of "
        f"{NOISE_BAR} bar + {100 * NOISE_REL:g} % (seed {SEED}).",
        "# Written by examples/make_synthetic_trace.py; crank angle 0 = firing TDC of "
        "cylinder 1.",
        "crank_angle_deg,pressure_bar",
    ]
    lines += [f"{t:g},{p:.4f}" for t, p in zip(theta_deg, p_bar, strict=True)]
    return "\n".join(lines) + "\n"


def main() -> None:
    OUT.write_text(trace_text())
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
