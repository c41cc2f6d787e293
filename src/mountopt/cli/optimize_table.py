"""The readable table of an optimisation result (``mountopt optimize``): the design
against the baseline with its bounds, the metrics at every speed, the active
constraints, the spread of multiple starts."""

from __future__ import annotations

REPORT_METRICS = [
    ("transmitted_force_amplitude_N", "F_A + F_B amplitude", 1, "N"),
    ("transmitted_force_rms_N", "F_A + F_B RMS", 1, "N"),
    ("transmitted_force_peak_N", "F_A + F_B peak", 1, "N"),
    ("mount_a_force_amplitude_N", "mount A force amplitude", 1, "N"),
    ("mount_b_force_amplitude_N", "mount B force amplitude", 1, "N"),
    ("max_mount_force_amplitude_N", "max mount force amplitude", 1, "N"),
    ("top_displacement_amplitude_m", "cylinder-top amplitude", 1e3, "mm"),
    ("roll_amplitude_rad", "roll amplitude", 1e3, "mrad"),
    ("roll_mean_rad", "roll mean", 1e3, "mrad"),
    ("bounce_amplitude_m", "bounce amplitude", 1e3, "mm"),
    ("speed_fluctuation", "speed fluctuation", 100, "%"),
    ("load_torque_Nm", "load torque", 1, "N m"),
    ("friction_loss_W", "friction loss", 1e-3, "kW"),
]


# -- which options a request reads (declared once) --------------------------------------
#: What every request of ``optimize`` reads (names as they reach the command function).


def number_cell(v) -> str:
    return "-" if v is None else f"{v:.6g}"


def format_result(result) -> str:
    """Readable table: design and metrics, baseline against optimum, at every speed."""
    lines = [f"target {result.target} ({', '.join(result.objective_metrics)}); IPOPT "
             f"{result.status}, {result.iterations} iterations, {result.solve_time:.1f} s"]
    if not result.converged:
        lines.append("NOT CONVERGED: no optimum is reported.")
        return "\n".join(lines)
    lines.append("")
    lines.append(f"{'design variable':<34}{'baseline':>14}{'optimum':>14}{'bounds':>26}")
    for v in result.variables:
        lines.append(f"{v.key:<34}{v.baseline:>14.6g}{result.design[v.key]:>14.6g}"
                     f"{f'[{v.low:.4g}, {v.high:.4g}]':>26}")
    for j, rpm in enumerate(result.speeds_rpm):
        mb, mo = result.metrics_baseline[j], result.metrics_optimum[j]
        lines.append("")
        lines.append(f"{f'at {rpm:g} r/min':<34}{'baseline':>14}{'optimum':>14}{'change':>10}")
        rows = [r for r in REPORT_METRICS if r[0] in mb]
        rows += [(k, k, 1, "") for k in result.objective_metrics
                 if k not in {r[0] for r in rows}]
        for key, label, scale, unit in rows:
            b, o = mb[key] * scale, mo[key] * scale
            change = f"{(o - b) / abs(b) * 100:+.1f}%" if b else ""
            name = f"{label} ({unit})" if unit else label
            lines.append(f"{name:<34}{b:>14.5g}{o:>14.5g}{change:>10}")
    active = [c["constraint"] for c in result.constraint_report if c["active"]]
    lines.append("")
    lines.append("active constraints: " + ("; ".join(active) if active else "none"))
    if len(result.starts) > 1:
        fs = [s["objective"] for s in result.starts if s["success"]]
        lines.append(f"multi-start: {len(fs)}/{len(result.starts)} converged, objective "
                     f"{min(fs):.6g} .. {max(fs):.6g}" if fs else "multi-start: none converged")
    return "\n".join(lines)
