"""The kinematics report: analytic figures of a design and its bend curve, optionally
compared with the MuJoCo sheath at every step. Values in mm and deg."""

from __future__ import annotations

import math

import numpy as np

from larynx_sim.analysis.tables import format_table
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.units import m_to_mm, rad_to_deg

_DIGITS = 6  # rounding of reported numbers: stable JSON, far below the model's accuracy


def displacement_steps(full_closure: float, step: float) -> list[float]:
    """0, step, 2 step, ... below full closure [m], then full closure itself."""
    count = int(math.floor(full_closure / step * (1.0 + 1e-12)))
    values = [i * step for i in range(count + 1)]
    if full_closure - values[-1] > 1e-12:
        values.append(full_closure)
    else:
        values[-1] = full_closure
    return values


def _mm(value_m: float) -> float:
    return round(m_to_mm(value_m), _DIGITS)


def _deg(value_rad: float) -> float:
    return round(rad_to_deg(value_rad), _DIGITS)


def kinematics_report(design: Design, step: float = 0.1e-3, simulator=None) -> dict:
    """Analytic figures and the bend curve at `step` [m] increments of tendon displacement.

    With a `simulator` of the same design (sim.physics.sheath_sim.SheathSimulator, given by the
    caller: this layer runs no simulation itself), each step also gets `phi_sim_deg`
    (MuJoCo's settled bend) and `tip_error_mm` (distance between MuJoCo's `fiber_tip`
    and the analytic tip).
    """
    kin = SheathKinematics(design.sheath)
    steps = []
    for dl in displacement_steps(kin.tendon_full_closure, step):
        tip = kin.tip_transform(dl)[:3, 3]
        row = {"dl_mm": _mm(dl), "phi_deg": _deg(kin.bending_angle(dl)),
               "tip_x_mm": _mm(tip[0]), "tip_z_mm": _mm(tip[2])}
        if simulator is not None:
            settled = simulator.settle(dl)
            row["phi_sim_deg"] = _deg(settled.bend_angle)
            row["tip_error_mm"] = _mm(float(np.linalg.norm(settled.tip_pose[:3, 3] - tip)))
        steps.append(row)
    return {
        "neutral_axis_mm": _mm(kin.neutral_axis),
        "phi_max_deg": _deg(kin.phi_max),
        "min_bend_radius_mm": _mm(kin.min_bend_radius),
        "tendon_full_closure_mm": _mm(kin.tendon_full_closure),
        "steering_length_mm": _mm(kin.steering_length),
        "design": {"sheath": design.sheath.to_toml_table(), "fiber": design.fiber.to_toml_table()},
        "steps": steps,
    }


def format_kinematics_report(report: dict) -> str:
    """The report as a readable summary and table."""
    summary = [
        f"neutral axis ybar        {report['neutral_axis_mm']:.4f} mm",
        f"max bending angle        {report['phi_max_deg']:.2f} deg",
        f"min bending radius       {report['min_bend_radius_mm']:.2f} mm",
        f"tendon at full closure   {report['tendon_full_closure_mm']:.4f} mm",
        f"steering section length  {report['steering_length_mm']:.2f} mm",
        "",
    ]
    compare = "phi_sim_deg" in report["steps"][0]
    headers = ["dl_mm", "phi_deg", "tip_x_mm", "tip_z_mm"]
    if compare:
        headers += ["phi_sim_deg", "phi_diff_deg", "tip_error_mm"]
    rows = []
    for s in report["steps"]:
        row = [f"{s['dl_mm']:.4f}", f"{s['phi_deg']:.2f}", f"{s['tip_x_mm']:.3f}", f"{s['tip_z_mm']:.3f}"]
        if compare:
            row += [f"{s['phi_sim_deg']:.2f}", f"{s['phi_sim_deg'] - s['phi_deg']:+.2f}",
                    f"{s['tip_error_mm']:.4f}"]
        rows.append(row)
    return "\n".join(summary) + format_table(headers, rows)
