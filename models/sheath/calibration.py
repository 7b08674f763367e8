"""A measured tendon-to-angle map and how the simulated sheath takes it on.

The paper's bench test (section V) fits phi = a dl + b: a [rad/m] is the measured
bending per tendon displacement, b [rad] the pre-curvature at rest. The simulator
takes both on as
- pre-curvature: the design's `precurvature` becomes b (so phi(0) = b), and
- tendon gain: a commanded displacement dl drives the model's tendon by
  g dl with g = a (ri + ybar), since the model bends 1 / (ri + ybar) rad per metre
  of tendon per notch chain until the notches close.
With g = 1 and b = 0 the calibration is the nominal model.

File format (TOML, deg and mm at the edge):

    [calibration]
    slope_deg_per_mm = 58.1
    intercept_deg = 10.2
    r2 = 0.998            # optional, informative
    source = "bench.csv"  # optional, informative
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import tomli_w

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.input_files import parse_toml, read_text
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics

SECTION = "calibration"
# Bounds of a measured line: a bend per tendon displacement up to 17x the paper's sheath
# (58 deg/mm) and a pre-curvature up to a half turn either way.
MAX_SLOPE_DEG_PER_MM = 1000.0
MAX_INTERCEPT_DEG = 180.0
_REQUIRED = ("slope_deg_per_mm", "intercept_deg")
_OPTIONAL = ("r2", "source")


@dataclass(frozen=True)
class TendonCalibration:
    """phi = slope dl + intercept, in SI: slope [rad/m], intercept [rad]."""

    slope: float
    intercept: float
    r2: float | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        slope_deg_per_mm = math.degrees(self.slope) * 1e-3
        if not (math.isfinite(self.slope) and 0.0 < slope_deg_per_mm <= MAX_SLOPE_DEG_PER_MM):
            raise ParameterError(f"calibration slope_deg_per_mm = {slope_deg_per_mm:g} is not allowed: must be in "
                                 f"(0, {MAX_SLOPE_DEG_PER_MM:g}] (the paper's sheath bends about 60 deg per mm)")
        if not (math.isfinite(self.intercept) and abs(math.degrees(self.intercept)) <= MAX_INTERCEPT_DEG):
            raise ParameterError(f"calibration intercept_deg = {math.degrees(self.intercept):g} is not allowed: "
                                 f"must be in [-{MAX_INTERCEPT_DEG:g}, {MAX_INTERCEPT_DEG:g}]")

    def angle(self, displacement: float) -> float:
        """Measured bending angle [rad] at a tendon displacement [m] (the fitted line)."""
        return self.slope * displacement + self.intercept

    def apply(self, design: Design) -> Design:
        """The design with the measured pre-curvature (an intercept <= 0 means none).

        Raises ParameterError when the pre-curvature is past the design's full bend."""
        return design.with_sheath(precurvature=max(self.intercept, 0.0))

    def tendon_gain(self, design: Design) -> float:
        """g: model tendon displacement per commanded displacement [-], for `design`."""
        return self.slope * SheathKinematics(self.apply(design).sheath).moment_arm

    def model_displacement(self, displacement: float, design: Design) -> float:
        """The model's tendon displacement [m] for a commanded one [m], clamped to the
        calibrated design's full closure (past it nothing moves)."""
        full = SheathKinematics(self.apply(design).sheath).tendon_full_closure
        return min(max(self.tendon_gain(design) * displacement, 0.0), full)

    def to_toml(self) -> str:
        """The calibration as TOML text (deg, mm)."""
        table: dict = {"slope_deg_per_mm": math.degrees(self.slope) * 1e-3,
                       "intercept_deg": math.degrees(self.intercept)}
        if self.r2 is not None:
            table["r2"] = self.r2
        if self.source is not None:
            table["source"] = self.source
        return tomli_w.dumps({SECTION: table})


def calibration_from_toml(text: str, source: str = "<string>") -> TendonCalibration:
    """Parse a calibration from TOML text (see the module docstring)."""
    doc = parse_toml(text, source)
    table = doc.get(SECTION)
    if not isinstance(table, dict) or set(doc) != {SECTION}:
        raise InputFileError(f"{source}: must hold exactly one table [{SECTION}]")
    unknown = sorted(set(table) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise ParameterError(f"{source}: unknown key {unknown[0]!r} in [{SECTION}]; allowed: "
                             f"{', '.join(_REQUIRED + _OPTIONAL)}")
    for key in _REQUIRED:
        value = table.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{source}: {SECTION}.{key} = {value!r} is not allowed: must be a finite number")
    return TendonCalibration(slope=math.radians(table["slope_deg_per_mm"]) * 1e3,
                             intercept=math.radians(table["intercept_deg"]),
                             r2=table.get("r2"), source=table.get("source"))


def load_calibration(path: str | Path) -> TendonCalibration:
    """Read a calibration TOML file."""
    return calibration_from_toml(read_text(path, "calibration file"), source=str(path))
