"""The configuration space q: its six components by name, their units, and one configuration.

q = [endoscope curvature (1/m), endoscope roll (rad), endoscope advance (m),
     tendon displacement (m), fiber roll (rad), fiber advance (m)]   (SI, this order)

A batch of configurations is an (N, 6) float array indexed by the constants of `Q`
(`q[:, Q.TENDON]`); `Configuration` is one configuration with named fields. At the
edges (files, flags, messages) lengths are in mm, angles in deg, curvature in 1/m:
`COMPONENTS` is the one table of names, units and factors.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

import numpy as np

from larynx_sim.models.errors import ParameterError


class Q:
    """Index of each component in q (plain ints: as fast as a literal when indexing
    numpy arrays in the sampler's hot loops)."""

    ENDOSCOPE_CURVATURE = 0
    ENDOSCOPE_ROLL = 1
    ENDOSCOPE_ADVANCE = 2
    TENDON = 3
    FIBER_ROLL = 4
    FIBER_ADVANCE = 5
    ENDOSCOPE = slice(0, 3)  # the hand-held endoscope's three
    INSTRUMENT = slice(3, 6)  # the actuation unit's three (tendon, fiber roll, fiber advance)


@dataclass(frozen=True)
class Component:
    """One component of q: `name`, `key` (its name at the edges, unit included, as in
    trajectory files), SI and edge unit, and `to_edge` (edge value = SI value x to_edge)."""

    name: str
    key: str
    si_unit: str
    edge_unit: str
    to_edge: float

    @property
    def to_si(self) -> float:
        """SI value = edge value x to_si (exactly pi/180 for deg, 1e-3 for mm)."""
        return 1.0 / self.to_edge


_DEG = 180.0 / math.pi
COMPONENTS = (
    Component("endoscope_curvature", "endoscope_curvature_per_m", "1/m", "1/m", 1.0),
    Component("endoscope_roll", "endoscope_roll_deg", "rad", "deg", _DEG),
    Component("endoscope_advance", "endoscope_advance_mm", "m", "mm", 1e3),
    Component("tendon_displacement", "tendon_mm", "m", "mm", 1e3),
    Component("fiber_roll", "fiber_roll_deg", "rad", "deg", _DEG),
    Component("fiber_advance", "fiber_advance_mm", "m", "mm", 1e3),
)
Q_SIZE = len(COMPONENTS)
Q_NAMES = tuple(c.name for c in COMPONENTS)
Q_KEYS = tuple(c.key for c in COMPONENTS)
Q_EDGE_UNITS = tuple(c.edge_unit for c in COMPONENTS)
Q_TO_EDGE = tuple(c.to_edge for c in COMPONENTS)
Q_TO_SI = tuple(c.to_si for c in COMPONENTS)
_TO_EDGE = np.array(Q_TO_EDGE)
_TO_SI = np.array(Q_TO_SI)


def q_to_edge_units(q) -> np.ndarray:
    """q (..., 6) [SI] -> the same in edge units (1/m, deg, mm, mm, deg, mm)."""
    return np.asarray(q, dtype=float) * _TO_EDGE


def q_from_edge_units(values) -> np.ndarray:
    """Values (..., 6) in edge units (1/m, deg, mm, mm, deg, mm) -> q [SI]."""
    return np.asarray(values, dtype=float) * _TO_SI


def format_q(q) -> str:
    """q in edge units, e.g. `endoscope_curvature=0 1/m, ..., fiber_advance=-13 mm`."""
    return ", ".join(f"{c.name}={value * c.to_edge:.4g} {c.edge_unit}" for c, value in zip(COMPONENTS, q))


@dataclass(frozen=True)
class Configuration:
    """One configuration q with named fields [SI: 1/m, rad, m, m, rad, m], in q's order."""

    endoscope_curvature: float = 0.0
    endoscope_roll: float = 0.0
    endoscope_advance: float = 0.0
    tendon_displacement: float = 0.0
    fiber_roll: float = 0.0
    fiber_advance: float = 0.0

    @classmethod
    def from_array(cls, q) -> Configuration:
        """From a 6-vector [SI] in q's order."""
        q = np.asarray(q, dtype=float)
        if q.shape != (Q_SIZE,):
            raise ParameterError(f"configuration must have 6 values {Q_NAMES}, got shape {q.shape}")
        return cls(*q.tolist())

    @classmethod
    def from_edge_units(cls, values: Sequence[float] | Mapping[str, float]) -> Configuration:
        """From edge units (1/m, deg, mm, mm, deg, mm): six values in q's order, or a
        mapping by name (`tendon_displacement=1.2`, ...; components left out are 0)."""
        if isinstance(values, Mapping):
            unknown = [name for name in values if name not in Q_NAMES]
            if unknown:
                raise ParameterError(f"unknown component {unknown[0]!r} of q; allowed: {', '.join(Q_NAMES)}")
            values = [values.get(name, 0.0) for name in Q_NAMES]
        return cls.from_array(q_from_edge_units(values))

    def as_array(self) -> np.ndarray:
        """q as a (6,) float array [SI]."""
        return np.array([getattr(self, name) for name in Q_NAMES], dtype=float)

    def to_edge_units(self) -> np.ndarray:
        """q as a (6,) float array in edge units (1/m, deg, mm, mm, deg, mm)."""
        return q_to_edge_units(self.as_array())

    def __str__(self) -> str:
        return format_q(self.as_array())
