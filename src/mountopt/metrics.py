"""Metrics of a periodic steady state, defined once (formulas in docs/metrics.md).

Every table, sweep, optimisation target and plot uses these functions. Conventions:
*mean* is the time average over the cycle; *amplitude* is (max - min) / 2 over one
cycle; *RMS* is that of the alternating part (value minus its mean); engine order
n/2 is the n-th harmonic of the cycle in time (the cycle is two revolutions, so
order 1 is once per revolution).
"""

from __future__ import annotations

import numpy as np

from .periodic.solution import PeriodicSolution

#: Orders reported in spectra: 0.5, 1.0, ..., MAX_ORDER.
MAX_ORDER = 10.0
ORDERS = np.arange(1, int(2 * MAX_ORDER) + 1) / 2

#: Signals with full statistics (name in the metric keys -> sample column).
FORCE_SIGNALS = {
    "mount_a_force": "mount_a_force_N",
    "mount_b_force": "mount_b_force_N",
    "transmitted_force": "transmitted_force_N",
}
#: ... and those of a model with lateral block motion (``model.lateral``).
LATERAL_FORCE_SIGNALS = {
    "mount_a_lateral_force": "mount_a_lateral_force_N",
    "mount_b_lateral_force": "mount_b_lateral_force_N",
    "transmitted_lateral_force": "transmitted_lateral_force_N",
    "lateral_free_force": "lateral_free_force_N",
}
SPECTRUM_SIGNALS = {
    **FORCE_SIGNALS, "roll": "roll_rad", "bounce": "bounce_m",
    "top_lateral": "top_lateral_m", "top_vertical": "top_vertical_m",
}
LATERAL_SPECTRUM_SIGNALS = {**LATERAL_FORCE_SIGNALS, "lateral": "lateral_m"}


def force_signals(lateral: bool) -> dict[str, str]:
    """Force signals of a 3-DOF (``lateral`` False) or 4-DOF model."""
    return {**FORCE_SIGNALS, **(LATERAL_FORCE_SIGNALS if lateral else {})}


def spectrum_signals(lateral: bool) -> dict[str, str]:
    """Signals whose engine-order spectra are reported."""
    return {**SPECTRUM_SIGNALS, **(LATERAL_SPECTRUM_SIGNALS if lateral else {})}


def amplitude(values: np.ndarray) -> float:
    """(max - min) / 2 over the cycle."""
    return float((np.max(values) - np.min(values)) / 2)


def top_displacement_amplitude(sol: PeriodicSolution) -> float:
    """Cylinder-top displacement amplitude (m): sqrt(A_lateral^2 + A_vertical^2).

    The top of the cylinder (``geometry.cylinder_top_height`` above the crank
    centre) moves laterally by roll and vertically by bounce; the combined amplitude
    is the root-sum-square of the two components' amplitudes.
    """
    return float(np.hypot(amplitude(sol.outputs["top_lateral_m"].to_numpy()),
                          amplitude(sol.outputs["top_vertical_m"].to_numpy())))


def order_spectrum(sol: PeriodicSolution, values: np.ndarray,
                   orders: np.ndarray = ORDERS) -> np.ndarray:
    """Amplitude of each engine order of a cycle-periodic signal (signal units).

    Fourier coefficients in time, c_n = (1/T) integral_0^T v e^{-2 pi i n t/T} dt,
    computed with the solution's own quadrature in crank angle (dt = dtheta/omega);
    order n/2 has amplitude 2 |c_n|.
    """
    w_t = sol.dt_weights
    phase = 2j * np.pi * np.outer(2 * np.asarray(orders), sol.time) / sol.period
    c = (np.exp(-phase) @ (w_t * values)) / sol.period
    return 2 * np.abs(c)


def signal(sol: PeriodicSolution, column: str) -> np.ndarray:
    """A sampled signal of the solution by its ``--out`` column name."""
    return sol.samples()[column].to_numpy()


def compute_metrics(sol: PeriodicSolution, spectra: bool = True) -> dict:
    """All scalar metrics of a periodic solution as a flat dict (SI units).

    An unconverged solution gives ``{"converged": False, "message": ...}`` and no
    numbers: its values are never passed off as results.
    """
    out: dict = {"converged": bool(sol.converged), "message": sol.message,
                 "method": sol.method}
    if not sol.converged:
        return out
    samples = sol.samples()
    lateral = "lateral_m" in samples
    omega = samples["crank_speed_rad_s"].to_numpy()
    mean_speed = sol.mean_speed
    mean = sol.time_mean
    out.update({
        "load_torque_Nm": sol.load_torque,
        "mean_speed_rad_s": mean_speed,
        "mean_speed_rpm": mean_speed * 30 / np.pi,
        "mean_power_W": sol.load_torque * mean_speed,
        "friction_loss_W": mean(samples["friction_power_W"].to_numpy()),
        "speed_fluctuation": float((omega.max() - omega.min()) / mean_speed),
        "crank_speed_min_rad_s": float(omega.min()),
        "crank_speed_max_rad_s": float(omega.max()),
    })
    for name, col in (("roll", "roll_rad"), ("bounce", "bounce_m")):
        unit = "rad" if name == "roll" else "m"
        v = samples[col].to_numpy()
        out[f"{name}_mean_{unit}"] = mean(v)
        out[f"{name}_amplitude_{unit}"] = amplitude(v)
    out["top_lateral_amplitude_m"] = amplitude(samples["top_lateral_m"].to_numpy())
    out["top_vertical_amplitude_m"] = amplitude(samples["top_vertical_m"].to_numpy())
    out["top_displacement_amplitude_m"] = top_displacement_amplitude(sol)
    for name, col in force_signals(lateral).items():
        v = samples[col].to_numpy()
        m = mean(v)
        out[f"{name}_mean_N"] = m
        out[f"{name}_amplitude_N"] = amplitude(v)
        out[f"{name}_peak_to_peak_N"] = float(np.ptp(v))
        out[f"{name}_rms_N"] = float(np.sqrt(mean((v - m) ** 2)))
        out[f"{name}_peak_N"] = float(np.max(np.abs(v)))
    out["max_mount_force_amplitude_N"] = max(out["mount_a_force_amplitude_N"],
                                             out["mount_b_force_amplitude_N"])
    if lateral:
        v = samples["lateral_m"].to_numpy()
        out["lateral_mean_m"] = mean(v)
        out["lateral_amplitude_m"] = amplitude(v)
        fv, fl = (samples[c].to_numpy() for c in
                  ("transmitted_force_N", "transmitted_lateral_force_N"))
        # The transmitted force as a vector in the crank plane (docs/metrics.md).
        out["transmitted_force_vector_rms_N"] = float(np.hypot(
            out["transmitted_force_rms_N"], out["transmitted_lateral_force_rms_N"]))
        out["transmitted_force_vector_amplitude_N"] = float(np.max(np.hypot(
            fv - out["transmitted_force_mean_N"], fl - out["transmitted_lateral_force_mean_N"])))
    torque = samples["crank_inertia_torque_Nm"].to_numpy()
    out["crank_torque_min_Nm"] = float(torque.min())
    out["crank_torque_max_Nm"] = float(torque.max())
    out["crank_torque_range_Nm"] = float(np.ptp(torque))
    if spectra:
        for name, col in spectrum_signals(lateral).items():
            amps = order_spectrum(sol, samples[col].to_numpy())
            for order, a in zip(ORDERS, amps, strict=True):
                out[f"{name}_order_{order:g}"] = float(a)
    return out
