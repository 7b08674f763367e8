"""Design parameters of the steerable sheath and its laser fiber.

Values are stored in SI (m, rad, Pa, kg/m^3). TOML files carry millimetres and
degrees, with the unit in the key (``notch_height_mm``). Defaults are the paper's
prototype (Table I and section III-A of the reference paper; facts.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
import math
from typing import Any

import tomli_w

from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.input_files import parse_toml
from larynx_sim.models.sheath.section import notch_section
from larynx_sim.models.units import M_PER_MM

# File unit -> (to SI, from SI). Millimetres divide by 1000 so that 1.31 mm round-trips
# to the same float as the literal 1.31e-3.
LASER_RANGE = 3e-3  # [m] a ray's first hit within it reaches the tissue (paper section IV, facts.md)

_UNITS = {
    "": (float, float),
    "mm": (lambda v: v / 1000.0, lambda v: v * 1000.0),
    "deg": (math.radians, math.degrees),
    "GPa": (lambda v: v * 1e9, lambda v: v / 1e9),
    "%": (lambda v: v / 100.0, lambda v: v * 100.0),
}


@dataclass(frozen=True)
class _Key:
    """How one dataclass field appears in TOML: key name, file unit, integer or not."""

    toml: str
    unit: str = ""
    integer: bool = False

    def to_si(self, value: float) -> float:
        return int(value) if self.integer else _UNITS[self.unit][0](float(value))

    def from_si(self, value: float) -> float:
        return int(value) if self.integer else _UNITS[self.unit][1](value)


def _check_number(section: str, key: _Key, value: Any) -> None:
    """Refuse anything that is not a finite real number (or an integer where required)."""
    name = f"{section}.{key.toml}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if key.integer else "a number"
        raise ParameterError(f"{name} = {value!r} is not allowed: must be {kind}")
    if key.integer and not float(value).is_integer():
        raise ParameterError(f"{name} = {value!r} is not allowed: must be an integer")
    if not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} is not allowed: must be finite")


def _fail(section: str, key: _Key, value_si: float, allowed: str) -> ParameterError:
    shown = key.from_si(value_si)
    return ParameterError(f"{section}.{key.toml} = {shown:g} is not allowed: {allowed}")


class _TomlMixin:
    """Reading and writing a frozen dataclass as one TOML table in file units."""

    SECTION: str
    KEYS: dict[str, _Key]
    OPTIONAL: tuple[str, ...] = ()  # fields that may be None (left out of the file)
    RANGES: dict[str, tuple[float, float, str]] = {}  # attr -> physical [low, high] in SI, and why

    def _validate_numbers(self) -> None:
        """Every field a finite number, and inside its physical range (RANGES)."""
        for attr, key in self.KEYS.items():
            value = getattr(self, attr)
            if value is not None or attr not in self.OPTIONAL:
                _check_number(self.SECTION, key, value)
        for attr, (low, high, why) in self.RANGES.items():
            value = getattr(self, attr)
            if value is not None and not low <= value <= high:
                key = self.KEYS[attr]
                raise _fail(self.SECTION, key, value, f"must be in [{key.from_si(low):g}, {key.from_si(high):g}] "
                                                      f"{key.unit or ''}".rstrip() + f" ({why})")

    def _positive(self, *attrs: str) -> None:
        for attr in attrs:
            value = getattr(self, attr)
            if not value > 0.0:
                raise _fail(self.SECTION, self.KEYS[attr], value, "must be > 0")

    def to_toml_table(self) -> dict[str, Any]:
        """This object as a TOML table in file units (mm, deg, GPa)."""
        table: dict[str, Any] = {}
        for attr, key in self.KEYS.items():
            value = getattr(self, attr)
            if value is None:
                continue
            table[key.toml] = key.from_si(value) if key.integer else round(key.from_si(value), 12)
        return table

    @classmethod
    def from_toml_table(cls, table: dict[str, Any]):
        """Build from a TOML table in file units; missing keys keep their defaults."""
        by_toml = {key.toml: (attr, key) for attr, key in cls.KEYS.items()}
        unknown = sorted(set(table) - set(by_toml))
        if unknown:
            raise ParameterError(
                f"[{cls.SECTION}] has unknown key {unknown[0]!r}; allowed: {', '.join(sorted(by_toml))}"
            )
        values = {}
        for name, raw in table.items():
            attr, key = by_toml[name]
            _check_number(cls.SECTION, key, raw)
            values[attr] = key.to_si(raw)
        return cls(**values)


@dataclass(frozen=True)
class SheathDesign(_TomlMixin):
    """Tendon-driven Nitinol tube with asymmetric notches (Swaney et al. 2017).

    n_notches: number of notches n [-].
    notch_width: cut depth w into the tube, measured from the outer surface [m].
    notch_spacing: uncut length u between consecutive notches [m].
    notch_height: axial length h of one notch [m].
    outer_diameter, inner_diameter: tube diameters [m].
    end_cap_length: distal offset from the last uncut segment to the laser exit [m].
        The paper does not give it; 1.0 mm is our assumption for the press-fit cap.
    precurvature: bending angle at rest, shared equally by the notches [rad]. The
        nominal design has none; the prototype showed about 10 deg (paper, Fig. 7).
    youngs_modulus: Nitinol modulus, linear region [Pa] (lab mechanics code: ~40 GPa).
    density: Nitinol density [kg/m^3] (6450, standard handbook value).
    recoverable_strain: strain the Nitinol recovers [-], the limit models.sheath.feasibility
        holds the peak notch strain to (8 %, the usual figure for superelastic Nitinol).
    """

    SECTION = "sheath"
    KEYS = {
        "n_notches": _Key("n_notches", integer=True),
        "notch_width": _Key("notch_width_mm", "mm"),
        "notch_spacing": _Key("notch_spacing_mm", "mm"),
        "notch_height": _Key("notch_height_mm", "mm"),
        "outer_diameter": _Key("outer_diameter_mm", "mm"),
        "inner_diameter": _Key("inner_diameter_mm", "mm"),
        "end_cap_length": _Key("end_cap_length_mm", "mm"),
        "precurvature": _Key("precurvature_deg", "deg"),
        "youngs_modulus": _Key("youngs_modulus_gpa", "GPa"),
        "density": _Key("density_kg_m3"),
        "recoverable_strain": _Key("recoverable_strain_pct", "%"),
    }

    # Physical ranges (issue 24): lengths of a sheath that fits a larynx and a scope's
    # channel (the channel itself is models.sheath.feasibility's rule), constants of a
    # real tube material; the smallest design in range still compiles in MuJoCo.
    RANGES = {
        "notch_width": (0.01e-3, 10e-3, "a cut into a tube of at most 10 mm"),
        "notch_spacing": (0.05e-3, 10e-3, "the uncut length between notches of a sheath"),
        "notch_height": (0.02e-3, 2e-3, "the axial length of one notch"),
        "outer_diameter": (0.3e-3, 10e-3, "a tube of 0.3-10 mm"),
        "inner_diameter": (0.1e-3, 10e-3, "a lumen of 0.1-10 mm"),
        "end_cap_length": (0.0, 20e-3, "a tip cap shorter than the airway it works in"),
        "youngs_modulus": (10e9, 1000e9, "a metal tube: Nitinol is 28-83 GPa"),
        "density": (1000.0, 25000.0, "a solid tube material: Nitinol is 6450 kg/m^3"),
        "recoverable_strain": (0.001, 0.2, "superelastic Nitinol recovers about 8 %"),
    }
    MAX_LENGTH = 60e-3  # [m] notched section and end cap: a larynx is 40-60 mm from the epiglottis down
    MAX_FULL_BEND = 2.0 * math.pi  # [rad] past one full turn the closed tube would run through itself

    n_notches: int = 10
    notch_width: float = 0.94e-3
    notch_spacing: float = 1.31e-3
    notch_height: float = 0.19e-3
    outer_diameter: float = 1.1e-3
    inner_diameter: float = 0.9e-3
    end_cap_length: float = 1.0e-3
    precurvature: float = 0.0
    youngs_modulus: float = 40e9
    density: float = 6450.0
    recoverable_strain: float = 0.08

    def __post_init__(self) -> None:
        self._validate_numbers()
        if not 1 <= self.n_notches <= 100:
            raise ParameterError(
                f"sheath.n_notches = {self.n_notches} is not allowed: must be between 1 and 100"
            )
        self._positive("notch_width", "notch_spacing", "notch_height", "outer_diameter",
                       "inner_diameter", "youngs_modulus", "density")
        length = self.n_notches * (self.notch_height + self.notch_spacing) + self.end_cap_length
        if not length <= self.MAX_LENGTH:
            raise ParameterError(f"[sheath] n_notches x (notch_height_mm + notch_spacing_mm) + end_cap_length_mm = "
                                 f"{length / M_PER_MM:g} mm is not allowed: at most {self.MAX_LENGTH / M_PER_MM:g} mm "
                                 "(the steered section must fit in a larynx)")
        if not self.inner_diameter < self.outer_diameter:
            raise _fail(self.SECTION, self.KEYS["inner_diameter"], self.inner_diameter,
                        f"must be < outer_diameter_mm = {self.outer_diameter / M_PER_MM:g}")
        if not self.notch_width < self.outer_diameter:
            raise _fail(self.SECTION, self.KEYS["notch_width"], self.notch_width,
                        f"the cut must leave material: must be < outer_diameter_mm = "
                        f"{self.outer_diameter / M_PER_MM:g}")
        phi_max = self.n_notches * self.notch_height / (self.outer_radius + self.section.neutral_axis)
        if not phi_max <= self.MAX_FULL_BEND:
            closing = self.n_notches * self.notch_height / M_PER_MM
            raise ParameterError(f"[sheath] n_notches x notch_height_mm = {closing:g}"
                                 f" mm is not allowed: the full bend would be {math.degrees(phi_max):.0f} deg, at most "
                                 "360 deg can be built (past one turn the tube runs through itself)")
        if not 0.0 <= self.precurvature < phi_max:
            raise _fail(self.SECTION, self.KEYS["precurvature"], self.precurvature,
                        f"must be in [0, {math.degrees(phi_max):.2f}) deg (0 up to the full bend)")

    @property
    def outer_radius(self) -> float:
        """ro [m]."""
        return self.outer_diameter / 2.0

    @property
    def inner_radius(self) -> float:
        """ri [m]."""
        return self.inner_diameter / 2.0

    @cached_property
    def section(self):
        """The notch spine's neutral axis, area and second moment (models.sheath.section)."""
        return notch_section(self.outer_radius, self.inner_radius, self.notch_width)


@dataclass(frozen=True)
class FiberDesign(_TomlMixin):
    """Laser fiber inside the sheath; defaults are the Thorlabs FP200ERT.

    core_diameter, cladding_diameter [m]; numerical_aperture [-];
    min_bend_radius: smallest bend radius the fiber survives [m] (6 mm, paper);
    beam_divergence: full cone angle alpha of the beam [rad], or None for the fiber's
        own, 2 asin(NA) (60 deg for the FP200ERT, the lab code's laserFOV for this
        fiber, which reproduces Table II; the paper's text says 40 deg once without
        saying for which fiber). A measured value may be given; it must not exceed
        2 asin(NA), which a bare fiber cannot (facts.md, "Which cone for which fiber").
    """

    SECTION = "fiber"
    KEYS = {
        "core_diameter": _Key("core_diameter_mm", "mm"),
        "cladding_diameter": _Key("cladding_diameter_mm", "mm"),
        "numerical_aperture": _Key("numerical_aperture"),
        "min_bend_radius": _Key("min_bend_radius_mm", "mm"),
        "beam_divergence": _Key("beam_divergence_deg", "deg"),
    }
    OPTIONAL = ("beam_divergence",)
    RANGES = {
        "core_diameter": (0.005e-3, 2e-3, "a laser fiber's core"),
        "cladding_diameter": (0.01e-3, 2e-3, "a laser fiber in a sheath through a 2 mm channel"),
        "numerical_aperture": (0.01, 1.0, "a fiber's NA"),
        "min_bend_radius": (0.1e-3, 1.0, "a fiber's bend limit"),
    }

    core_diameter: float = 0.200e-3
    cladding_diameter: float = 0.225e-3
    numerical_aperture: float = 0.50
    min_bend_radius: float = 6.0e-3
    beam_divergence: float | None = None

    def __post_init__(self) -> None:
        self._validate_numbers()
        self._positive("core_diameter", "cladding_diameter", "min_bend_radius")
        if not self.core_diameter <= self.cladding_diameter:
            raise _fail(self.SECTION, self.KEYS["core_diameter"], self.core_diameter,
                        f"must be <= cladding_diameter_mm = {self.cladding_diameter / M_PER_MM:g}")
        if not 0.0 < self.numerical_aperture <= 1.0:
            raise _fail(self.SECTION, self.KEYS["numerical_aperture"], self.numerical_aperture,
                        "must be in (0, 1]")
        if self.beam_divergence is not None:
            limit = 2.0 * math.asin(self.numerical_aperture)
            if not 0.0 < self.beam_divergence <= limit * (1.0 + 1e-9):
                raise _fail(self.SECTION, self.KEYS["beam_divergence"], self.beam_divergence,
                            f"must be in (0, {math.degrees(limit):.6g}] deg: a fiber of NA "
                            f"{self.numerical_aperture:g} diverges at most 2 asin(NA)")

    @property
    def beam_cone(self) -> float:
        """The beam's full cone angle [rad]: `beam_divergence`, else 2 asin(NA)."""
        if self.beam_divergence is not None:
            return self.beam_divergence
        return 2.0 * math.asin(self.numerical_aperture)


@dataclass(frozen=True)
class TraditionalFiberDesign(_TomlMixin):
    """The clinical bare fiber of the traditional approach (lab code: an Endostat fiber).

    diameter: outer diameter [m] (lab code: 0.6 mm);
    beam_divergence: full cone angle of its beam [rad] (lab code: laserFOV = 40 deg).
    """

    SECTION = "traditional_fiber"
    KEYS = {
        "diameter": _Key("diameter_mm", "mm"),
        "beam_divergence": _Key("beam_divergence_deg", "deg"),
    }

    RANGES = {"diameter": (0.05e-3, 10e-3, "a bare fiber; the channel is models.sheath.feasibility's rule")}

    diameter: float = 0.6e-3
    beam_divergence: float = math.radians(40.0)

    def __post_init__(self) -> None:
        self._validate_numbers()
        self._positive("diameter")
        if not 0.0 < self.beam_divergence < math.pi:
            raise _fail(self.SECTION, self.KEYS["beam_divergence"], self.beam_divergence, "must be in (0, 180) deg")


@dataclass(frozen=True)
class AngledFiberDesign(_TomlMixin):
    """Angled-tip (side-firing) clinical fibers, `--fiber angled:DEG`: the traditional
    fiber's body with the beam leaving DEG off its axis (the angle is the instrument's).

    beam_divergence: full cone angle of their beam [rad], or None for the traditional
        fiber's (the lab's angled-tip study used the same clinical fiber family; no
        measured divergence of an angled tip is at hand, so this is our assumption).
    """

    SECTION = "angled_fiber"
    KEYS = {"beam_divergence": _Key("beam_divergence_deg", "deg")}
    OPTIONAL = ("beam_divergence",)

    beam_divergence: float | None = None

    def __post_init__(self) -> None:
        self._validate_numbers()
        if self.beam_divergence is not None and not 0.0 < self.beam_divergence < math.pi:
            raise _fail(self.SECTION, self.KEYS["beam_divergence"], self.beam_divergence, "must be in (0, 180) deg")


@dataclass(frozen=True)
class Design:
    """A sheath with its fiber; the fiber must fit in the sheath's lumen."""

    sheath: SheathDesign = field(default_factory=SheathDesign)
    fiber: FiberDesign = field(default_factory=FiberDesign)
    traditional: TraditionalFiberDesign = field(default_factory=TraditionalFiberDesign)
    angled: AngledFiberDesign = field(default_factory=AngledFiberDesign)

    def __post_init__(self) -> None:
        if not self.fiber.cladding_diameter < self.sheath.inner_diameter:
            raise ParameterError(
                f"fiber.cladding_diameter_mm = {self.fiber.cladding_diameter / M_PER_MM:g} is not "
                f"allowed: the fiber must fit in the sheath, < inner_diameter_mm = "
                f"{self.sheath.inner_diameter / M_PER_MM:g}"
            )

    def with_sheath(self, **changes: Any) -> Design:
        """A copy with some sheath fields changed (SI values)."""
        return replace(self, sheath=replace(self.sheath, **changes))

    def beam_cone(self, instrument: str) -> float:
        """Full cone angle [rad] of the beam of `instrument` ("steerable": the sheath's
        fiber; "traditional": the clinical bare fiber; "angled:DEG": [angled_fiber]'s,
        else the clinical bare fiber's)."""
        chosen = parse_instrument(instrument)
        if chosen.body == "steerable":
            return self.fiber.beam_cone
        if chosen.is_angled and self.angled.beam_divergence is not None:
            return self.angled.beam_divergence
        return self.traditional.beam_divergence

    def check_beam_cone(self, instrument: str, cone: float, name: str = "--divergence-deg") -> float:
        """`cone` [rad], a beam cone given for `instrument` in place of its own (a flag),
        if that fiber can emit it; else ParameterError naming `name`: the sheath's fiber
        diverges at most 2 asin(NA), as its design file's beam_divergence_deg may (the
        clinical bare fibers, whose NA is not modelled, below 180 deg)."""
        limit = math.pi
        why = "a cone below 180 deg"
        if parse_instrument(instrument).body == "steerable":
            limit = 2.0 * math.asin(self.fiber.numerical_aperture) * (1.0 + 1e-9)
            why = (f"the sheath's fiber of NA {self.fiber.numerical_aperture:g} diverges at most 2 asin(NA) = "
                   f"{math.degrees(limit):.6g} deg")
        if not (math.isfinite(cone) and 0.0 < cone <= limit and cone < math.pi):
            raise ParameterError(f"{name} {math.degrees(cone):g} is not allowed for the {instrument} fiber: must be "
                                 f"in (0, {min(math.degrees(limit), 180.0):.6g}{']' if limit < math.pi else ')'} "
                                 f"deg ({why})")
        return cone

    def to_toml_tables(self) -> dict[str, dict[str, Any]]:
        """The design as TOML tables in file units; an empty table (an [angled_fiber] that
        sets nothing) is left out, so designs without one keep their earlier digests."""
        tables = {name: getattr(self, attr).to_toml_table() for name, attr in _TABLES.items()}
        return {name: table for name, table in tables.items() if table}


# TOML table -> Design attribute.
_TABLES = {"sheath": "sheath", "fiber": "fiber", "traditional_fiber": "traditional", "angled_fiber": "angled"}

# The lab framework's model of the prototype (facts.md): cut depth 0.935 mm and no end
# cap, so the sheath is n (h + u) = 15 mm long. The paper protocol's default design.
LAB_DESIGN = Design(sheath=SheathDesign(notch_width=0.935e-3, end_cap_length=0.0))


def design_to_toml(design: Design) -> str:
    """The design as TOML text, in mm and deg."""
    return tomli_w.dumps(design.to_toml_tables())


def design_from_toml(text: str, source: str = "<string>", base: Design | None = None) -> Design:
    """Parse a design from TOML text; tables and keys left out keep their values in
    `base` (default: the paper's design)."""
    base = Design() if base is None else base
    doc = parse_toml(text, source)
    unknown = sorted(set(doc) - set(_TABLES))
    if unknown:
        raise ParameterError(f"{source}: unknown table [{unknown[0]}]; allowed: "
                             + ", ".join(f"[{name}]" for name in _TABLES))
    parts = {}
    for name, attr in _TABLES.items():
        table = doc.get(name, {})
        if not isinstance(table, dict):
            raise ParameterError(f"{source}: {name} must be a table [{name}]")
        current = getattr(base, attr)
        merged = {**current.to_toml_table(), **table}
        if name == "fiber" and "numerical_aperture" in table and "beam_divergence_deg" not in table:
            merged.pop("beam_divergence_deg", None)  # a new NA gets its own cone
        parts[attr] = type(current).from_toml_table(merged)
    return Design(**parts)
