"""Analytic kinematics of the notched sheath (Swaney et al. 2017, as in the paper).

Frame {b} sits on the tube axis at the proximal edge of the first notch, z along the
axis; the notches bend the tip toward +x (the cut side). Per notch, a tendon
displacement dl_i [m] gives the arc

    kappa = dl_i / (h (ri + ybar) - dl_i ybar),    s = h / (1 + ybar kappa)

so its bending angle is kappa s = dl_i / (ri + ybar), up to the hard stop
theta_max = h / (ro + ybar) where the cut faces touch. The tendon is shared equally;
a notch that closes passes its excess to the others. The tip is

    T_robot = prod_i (exp(xi_i s_i) exp(zeta u)) T_distal,  xi = [0 0 1 0 kappa 0].

Pre-curvature (an angle at rest, shared by the notches) acts as an initial tendon
displacement of each notch: it uses up part of the travel to closure.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math

import numpy as np

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.se3 import exp_twist, translation_z
from larynx_sim.models.sheath.design import SheathDesign

# Relative slack when checking a displacement against full closure, so that the
# closure value itself, printed and parsed back, is accepted.
_CLOSURE_TOLERANCE = 1e-9


def share_tendon(displacement: float, capacities: np.ndarray) -> np.ndarray:
    """Split a tendon displacement [m] equally over notches with travel `capacities` [m].

    A notch never takes more than its capacity; what a closed notch cannot take goes
    to the open ones in equal parts (water filling). The caller ensures
    0 <= displacement <= sum(capacities).
    """
    capacities = np.asarray(capacities, dtype=float)
    shares = np.zeros_like(capacities)
    remaining = displacement
    open_notches = np.ones(capacities.shape, dtype=bool)
    while remaining > 0.0 and open_notches.any():
        equal = remaining / open_notches.sum()
        room = capacities - shares
        closing = open_notches & (room <= equal)
        if not closing.any():
            shares[open_notches] += equal
            break
        remaining -= room[closing].sum()
        shares[closing] = capacities[closing]
        open_notches &= ~closing
    return shares


@dataclass(frozen=True)
class SheathKinematics:
    """Swaney kinematics of one sheath design; every method takes SI units."""

    design: SheathDesign

    @cached_property
    def neutral_axis(self) -> float:
        """ybar [m], from the tube axis toward the spine."""
        return self.design.section.neutral_axis

    @cached_property
    def moment_arm(self) -> float:
        """ri + ybar [m]: tendon displacement per radian of notch bending."""
        return self.design.inner_radius + self.neutral_axis

    @cached_property
    def notch_closure_angle(self) -> float:
        """theta_max = h / (ro + ybar) [rad], the hard stop of one notch."""
        return self.design.notch_height / (self.design.outer_radius + self.neutral_axis)

    @cached_property
    def rest_notch_angle(self) -> float:
        """Per-notch angle at rest from pre-curvature [rad]."""
        return self.design.precurvature / self.design.n_notches

    @cached_property
    def phi_max(self) -> float:
        """Bending angle with every notch closed, n h / (ro + ybar) [rad]."""
        return self.design.n_notches * self.notch_closure_angle

    @cached_property
    def notch_capacities(self) -> np.ndarray:
        """Tendon travel [m] each notch takes from rest to closure."""
        travel = (self.notch_closure_angle - self.rest_notch_angle) * self.moment_arm
        return np.full(self.design.n_notches, travel)

    @cached_property
    def tendon_full_closure(self) -> float:
        """Tendon displacement [m] that closes every notch."""
        return float(self.notch_capacities.sum())

    @cached_property
    def steering_length(self) -> float:
        """Straight length n (h + u) [m] of the notched chain, from frame {b} to the
        distal end of the last uncut segment (the end cap not included)."""
        d = self.design
        return d.n_notches * (d.notch_height + d.notch_spacing)

    @cached_property
    def min_bend_radius(self) -> float:
        """Smallest mean bend radius of the steering section [m], with all notches closed.

        It is the tube-axis arc length over which the bend happens, from the proximal
        edge of the first notch to the distal edge of the last, n s_closed + (n - 1) u
        with s_closed = h ro / (ro + ybar), divided by the total angle phi_max. The
        fiber runs on that axis, so this is the radius it is bent to.
        """
        d = self.design
        closed_arc = d.notch_height * d.outer_radius / (d.outer_radius + self.neutral_axis)
        bent_length = d.n_notches * closed_arc + (d.n_notches - 1) * d.notch_spacing
        return bent_length / self.phi_max

    def check_displacement(self, displacement: float) -> float:
        """Return `displacement` [m] as float if it is within 0..full closure, else raise."""
        full = self.tendon_full_closure
        if not (isinstance(displacement, (int, float, np.floating)) and math.isfinite(displacement)):
            raise ParameterError(f"tendon displacement {displacement!r} is not a finite number")
        if not -_CLOSURE_TOLERANCE * full <= displacement <= full * (1.0 + _CLOSURE_TOLERANCE):
            raise ParameterError(
                f"tendon displacement {displacement * 1e3:.7g} mm is not allowed: must be in "
                f"[0, {full * 1e3:.7g}] mm (0 to full closure of every notch)"
            )
        return float(min(max(displacement, 0.0), full))

    def notch_displacements(self, displacement: float) -> np.ndarray:
        """Effective displacement of each notch [m]: its rest offset plus its share."""
        displacement = self.check_displacement(displacement)
        shares = share_tendon(displacement, self.notch_capacities)
        return self.rest_notch_angle * self.moment_arm + shares

    def notch_arcs(self, displacement: float) -> tuple[np.ndarray, np.ndarray]:
        """Curvature kappa [1/m] and tube-axis arc length s [m] of every notch."""
        h, ybar = self.design.notch_height, self.neutral_axis
        dl = self.notch_displacements(displacement)
        kappa = dl / (h * self.moment_arm - dl * ybar)
        return kappa, h / (1.0 + ybar * kappa)

    def notch_angles(self, displacement: float) -> np.ndarray:
        """Bending angle kappa s of every notch [rad]."""
        kappa, s = self.notch_arcs(displacement)
        return kappa * s

    def free_notch_angles(self, displacement: float, free: np.ndarray) -> np.ndarray:
        """Notch angles [rad] when only the notches marked `free` can bend (the others are
        held straight, e.g. inside the working channel). The tendon is shared among the
        free notches; past their closure it stalls, so `displacement` [m] is clamped."""
        displacement = self.check_displacement(displacement)
        capacities = np.where(free, self.notch_capacities, 0.0)
        shares = share_tendon(min(displacement, float(capacities.sum())), capacities)
        return np.where(free, self.rest_notch_angle + shares / self.moment_arm, 0.0)

    def bending_angle(self, displacement: float) -> float:
        """Total bending angle phi [rad] at a tendon displacement [m]."""
        return float(self.notch_angles(displacement).sum())

    def tip_transform(self, displacement: float) -> np.ndarray:
        """T_robot: pose of the laser exit (end-cap face) in frame {b}, 4x4, metres."""
        kappa, s = self.notch_arcs(displacement)
        uncut = translation_z(self.design.notch_spacing)
        transform = np.eye(4)
        for kappa_i, s_i in zip(kappa, s):
            notch = exp_twist(np.array([0.0, 0.0, 1.0, 0.0, kappa_i, 0.0]), s_i)
            transform = transform @ notch @ uncut
        return transform @ translation_z(self.design.end_cap_length)
