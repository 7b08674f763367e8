"""The bench calibration (paper section V): fit phi = a dl + b to measured bending
angles and set it beside what the simulator predicts.

Input: a CSV table `trial,dl_mm,phi_deg`, one row per photo (several trials of the
same displacements). The fit is ordinary least squares over every row; the slope a
becomes the calibration's tendon gain and the intercept b its pre-curvature
(models.sheath.calibration). Each distinct displacement gets the mean and sample standard
deviation over its rows, and the nominal simulator's prediction there, analytic
(Swaney model) and MuJoCo (settled), with residual = measured mean - prediction; the
calibrated MuJoCo sheath's angle shows that the calibration reproduces the fit.
Numbers inside are SI; the report is in mm and deg.
"""

from __future__ import annotations

from dataclasses import dataclass
import io
import math
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from larynx_sim.analysis.tables import format_table
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.csv_table import read_csv_table
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics

COLUMNS = ("trial", "dl_mm", "phi_deg")
_DIGITS = 6  # rounding of reported numbers: stable JSON, far below the bench's accuracy
_SAME_DL_MM = 1e-6  # displacements closer than this [mm] count as one
MAX_DISPLACEMENTS = 1_000  # distinct displacements of one table: 2,000 settles, about a second


class SettlesSheath(Protocol):
    """What the report needs of a simulated sheath (sim.physics.sheath_sim.SheathSimulator):
    settle(dl [m]) -> an equilibrium with `bend_angle` [rad]."""

    def settle(self, displacement: float): ...


@dataclass(frozen=True)
class Measurements:
    """Bench rows: trial labels (n,), tendon displacements [m] (n,), bending angles
    [rad] (n,), and where they came from."""

    trial: tuple[str, ...]
    displacement: np.ndarray
    angle: np.ndarray
    source: str = "<memory>"


@dataclass(frozen=True)
class LineFit:
    """phi = slope dl + intercept: slope [rad/m], intercept [rad], r2 [-]."""

    slope: float
    intercept: float
    r2: float


def read_measurements(path: str | Path, design: Design) -> Measurements:
    """Read and check a `trial,dl_mm,phi_deg` CSV: numbers, dl from 0 to the design's
    full closure, unsigned angles in [0, 180) deg (as `measure-angle` gives them), at
    least two distinct displacements."""
    table = read_csv_table(path, COLUMNS, what="measurements file")
    dl_mm, phi_deg = table.numbers("dl_mm"), table.numbers("phi_deg")
    kinematics = SheathKinematics(design.sheath)
    full_mm = kinematics.tendon_full_closure * 1e3
    for i, value in enumerate(dl_mm):
        if value < 0.0:
            raise ParameterError(f"{table.where(i)}: dl_mm = {table.rows[i]['dl_mm']} is not allowed: "
                                 "must be >= 0")
        if value > full_mm * (1.0 + 1e-9) + 1e-9:
            raise ParameterError(f"{table.where(i)}: dl_mm = {table.rows[i]['dl_mm']} is not allowed: past "
                                 f"full closure of the design's notches ({full_mm:.4f} mm; see --design)")
    for i, value in enumerate(phi_deg):
        if not (math.isfinite(value) and 0.0 <= value < 180.0):
            raise ParameterError(f"{table.where(i)}: phi_deg = {table.rows[i]['phi_deg']} is not allowed: must be "
                                 f"in [0, 180) (an unsigned bending angle; the design closes at "
                                 f"{math.degrees(kinematics.phi_max):.1f} deg)")
    distinct = len(np.unique(np.round(dl_mm / _SAME_DL_MM)))
    if distinct > MAX_DISPLACEMENTS:  # each is settled twice in MuJoCo for the report
        raise ParameterError(f"{table.source}: {distinct} distinct displacements are not allowed: at most "
                             f"{MAX_DISPLACEMENTS} (a bench test has about ten)")
    if distinct < 2:
        raise ParameterError(f"{table.source}: all {len(dl_mm)} rows have dl_mm = {table.rows[0]['dl_mm']}: "
                             "a line needs at least 2 distinct displacements")
    return Measurements(trial=tuple(row["trial"] for row in table.rows), displacement=dl_mm * 1e-3,
                        angle=np.radians(phi_deg), source=table.source)


def fit_line(displacement: np.ndarray, angle: np.ndarray) -> LineFit:
    """Least-squares line through (dl [m], phi [rad]) with its coefficient of
    determination (1 where every angle is the same and the line fits it exactly)."""
    x, y = np.asarray(displacement, float), np.asarray(angle, float)
    if x.shape != y.shape or x.ndim != 1 or len(np.unique(x)) < 2:
        raise ParameterError("a line fit needs matching 1-D arrays with at least 2 distinct displacements")
    (slope, intercept), *_ = np.linalg.lstsq(np.stack([x, np.ones_like(x)], axis=1), y, rcond=None)
    residual = float(np.sum((y - (slope * x + intercept)) ** 2))
    total = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - residual / total if total > 0.0 else 1.0
    return LineFit(slope=float(slope), intercept=float(intercept), r2=float(r2))


def calibration_from_fit(fit: LineFit, design: Design, source: str | None = None) -> TendonCalibration:
    """The TendonCalibration of a fit, checked against the design (the slope must be
    positive and the pre-curvature below the full bend)."""
    if not fit.slope > 0.0:
        raise ParameterError(f"the fitted slope is {math.degrees(fit.slope) * 1e-3:.4g} deg/mm: the measured "
                             "angle must grow with the tendon displacement")
    calibration = TendonCalibration(slope=fit.slope, intercept=fit.intercept, r2=round(fit.r2, _DIGITS),
                                    source=source)
    calibration.apply(design)  # raises where the intercept is past the design's full bend
    return calibration


def _deg(value_rad: float) -> float:
    return round(math.degrees(value_rad), _DIGITS)


def calibration_report(measurements: Measurements, design: Design,
                       simulator: Callable[[Design], SettlesSheath]) -> tuple[dict, TendonCalibration]:
    """The fit, per-displacement statistics and predictions (mm, deg), and the
    calibration it gives. simulator(design): the MuJoCo sheath of a design (the caller
    passes sim.physics.sheath_sim.SheathSimulator: this layer runs no simulation of its own)."""
    m = measurements
    fit = fit_line(m.displacement, m.angle)
    calibration = calibration_from_fit(fit, design, source=Path(m.source).name)
    kinematics = SheathKinematics(design.sheath)
    nominal = simulator(design)
    calibrated = simulator(calibration.apply(design))
    keys = np.round(m.displacement * 1e3 / _SAME_DL_MM)
    rows = []
    for key in np.unique(keys):
        pick = keys == key
        dl = float(np.mean(m.displacement[pick]))
        dl = kinematics.check_displacement(min(dl, kinematics.tendon_full_closure))
        angles = m.angle[pick]
        mean = float(angles.mean())
        std = float(angles.std(ddof=1)) if len(angles) > 1 else None
        analytic = kinematics.bending_angle(dl)
        mujoco_angle = nominal.settle(dl).bend_angle
        rows.append({
            "dl_mm": round(dl * 1e3, _DIGITS), "trials": int(pick.sum()), "mean_deg": _deg(mean),
            "std_deg": None if std is None else _deg(std), "fit_deg": _deg(fit.slope * dl + fit.intercept),
            "analytic_deg": _deg(analytic), "mujoco_deg": _deg(mujoco_angle),
            "residual_analytic_deg": _deg(mean - analytic), "residual_mujoco_deg": _deg(mean - mujoco_angle),
            "calibrated_mujoco_deg": _deg(calibrated.settle(calibration.model_displacement(dl, design)).bend_angle),
        })
    report = {
        "source": m.source, "rows": len(m.angle), "trials": len(set(m.trial)),
        "slope_deg_per_mm": round(math.degrees(fit.slope) * 1e-3, _DIGITS),
        "intercept_deg": _deg(fit.intercept), "r2": round(fit.r2, _DIGITS),
        "tendon_gain": round(calibration.tendon_gain(design), _DIGITS),
        "nominal_slope_deg_per_mm": round(math.degrees(1.0 / kinematics.moment_arm) * 1e-3, _DIGITS),
        "full_closure_mm": round(kinematics.tendon_full_closure * 1e3, _DIGITS),
        "displacements": rows,
        "design": {"sheath": design.sheath.to_toml_table(), "fiber": design.fiber.to_toml_table()},
        "warnings": closure_warnings(fit, kinematics),
    }
    return report, calibration


def closure_warnings(fit: LineFit, kinematics: SheathKinematics) -> list[str]:
    """One line per implausibility of the fit: a slope that implies a bend at full
    closure past the design's full bend (the notches cannot bend further)."""
    at_closure = fit.slope * kinematics.tendon_full_closure + fit.intercept
    if at_closure <= kinematics.phi_max * (1.0 + 1e-9):
        return []
    return [f"the fit implies {math.degrees(at_closure):.1f} deg at full closure "
            f"({kinematics.tendon_full_closure * 1e3:.3f} mm), past the design's full bend of "
            f"{math.degrees(kinematics.phi_max):.1f} deg: check the measurements and --design"]


def format_calibration_report(report: dict) -> str:
    """The report as a terminal table."""
    head = (f"fit: phi = {report['slope_deg_per_mm']:.4f} deg/mm * dl + {report['intercept_deg']:.4f} deg  "
            f"(r2 {report['r2']:.5f}; {report['rows']} rows, {report['trials']} trials; "
            f"tendon gain {report['tendon_gain']:.4f}, nominal slope {report['nominal_slope_deg_per_mm']:.4f} "
            "deg/mm)")
    rows = [[f"{r['dl_mm']:.4f}", r["trials"], f"{r['mean_deg']:.3f}",
             "-" if r["std_deg"] is None else f"{r['std_deg']:.3f}", f"{r['fit_deg']:.3f}",
             f"{r['analytic_deg']:.3f}", f"{r['mujoco_deg']:.3f}", f"{r['residual_analytic_deg']:+.3f}",
             f"{r['residual_mujoco_deg']:+.3f}", f"{r['calibrated_mujoco_deg']:.3f}"]
            for r in report["displacements"]]
    table = format_table(["dl_mm", "trials", "mean_deg", "std_deg", "fit_deg", "analytic_deg", "mujoco_deg",
                          "resid_analytic", "resid_mujoco", "calibrated_deg"], rows)
    return head + "\n" + table


def calibration_plot_png(report: dict, design: Design) -> bytes:
    """PNG of the measured means with +-1 std error bars, the fitted line, the nominal
    simulator (analytic curve, MuJoCo points) and the calibrated MuJoCo sheath."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = report["displacements"]
    dl = np.array([r["dl_mm"] for r in rows])
    figure = Figure(figsize=(7.0, 4.8), dpi=110)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    std = np.array([0.0 if r["std_deg"] is None else r["std_deg"] for r in rows])
    ax.errorbar(dl, [r["mean_deg"] for r in rows], yerr=std, fmt="o", color="black", capsize=3,
                label="measured mean ± 1 std")
    line = np.array([0.0, report["full_closure_mm"]])
    ax.plot(line, report["slope_deg_per_mm"] * line + report["intercept_deg"], color="tab:blue",
            label=f"fit {report['slope_deg_per_mm']:.2f} deg/mm, {report['intercept_deg']:+.2f} deg "
                  f"(r² {report['r2']:.4f})")
    curve = analytic_curve(design)
    ax.plot(curve["dl_mm"], curve["phi_deg"], color="tab:orange", linestyle="--",
            label="simulator, nominal (analytic)")
    ax.plot(dl, [r["mujoco_deg"] for r in rows], "s", color="tab:orange", markerfacecolor="none",
            label="simulator, nominal (MuJoCo)")
    ax.plot(dl, [r["calibrated_mujoco_deg"] for r in rows], "^", color="tab:green", markerfacecolor="none",
            label="simulator, calibrated (MuJoCo)")
    ax.set_xlabel("tendon displacement dl [mm]")
    ax.set_ylabel("bending angle phi [deg]")
    ax.set_title(f"Tendon calibration: {Path(report['source']).name}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def analytic_curve(design: Design, points: int = 50) -> dict:
    """The nominal analytic bend curve from 0 to full closure (mm, deg)."""
    kinematics = SheathKinematics(design.sheath)
    dl = np.linspace(0.0, kinematics.tendon_full_closure, points)
    return {"dl_mm": [round(v * 1e3, _DIGITS) for v in dl],
            "phi_deg": [_deg(kinematics.bending_angle(float(v))) for v in dl]}
