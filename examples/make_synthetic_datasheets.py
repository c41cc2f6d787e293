"""Write the two SYNTHETIC example mount datasheets (not measurements).

``synthetic_rubber_mount.csv``: a generalised Maxwell (Prony, 3 branches) rubber mount;
``synthetic_hydromount.csv``: a hydraulic mount tuned near 10 Hz (idle shake). Both are
the closed-form dynamic stiffness of :mod:`mountopt.model.mount_models` at the stated
parameters, |K| times (1 + 2 % Gaussian noise) and the loss angle plus 0.5 deg Gaussian
noise (seeded), so a new user can try ``mountopt mount fit`` and compare the fit with
the stated values::

    python examples/make_synthetic_datasheets.py
    mountopt mount fit examples/synthetic_hydromount.csv --model hydraulic --out hydro.toml
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.design.mount_fit import synthetic_datasheet, write_datasheet
from mountopt.model.mount_models import MountModel

HERE = Path(__file__).resolve().parent
FREQUENCIES_HZ = np.geomspace(1.0, 500.0, 40)
NOISE, LOSS_NOISE_DEG = 0.02, 0.5
RUBBER = dict(k=2.5e5, c=0.0, k1=6e4, tau1=2e-2, k2=8e4, tau2=2e-3, k3=1.2e5, tau3=2e-4)
HYDROMOUNT = dict(k=2e5, c=20.0, piston_area=5e-3, compliance_upper=8e-11,
                  compliance_lower=1e-8, track_inertance=2e6, track_resistance=1.2e8)
EXAMPLES = {
    "synthetic_rubber_mount.csv": (MountModel("maxwell", 3), RUBBER, 11),
    "synthetic_hydromount.csv": (MountModel("hydraulic"), HYDROMOUNT, 12),
}


def main() -> None:
    for name, (model, par, seed) in EXAMPLES.items():
        sheet = synthetic_datasheet(model, par, FREQUENCIES_HZ, NOISE, LOSS_NOISE_DEG, seed)
        stated = ", ".join(f"{k} = {v:g}" for k, v in par.items())
        write_datasheet(sheet, HERE / name, header=(
            "SYNTHETIC datasheet (not a measurement), written by "
            "examples/make_synthetic_datasheets.py:\n"
            f"model {model.label} at {stated} (SI units),\n"
            f"|K| times (1 + {NOISE:g} N(0,1)), loss angle + {LOSS_NOISE_DEG:g} deg N(0,1), "
            f"seed {seed}"))
        print(f"wrote {HERE / name}")


if __name__ == "__main__":
    main()
