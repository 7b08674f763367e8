"""Analytic kinematics of the instrument in the working channel, vectorised over many
configurations (the lab framework's model, facts.md).

From the channel exit frame, per configuration (tendon displacement dl [m], roll [rad],
advance [m]):

    T = T_exit Tz(advance) Rz(roll) prod_i (Arc(kappa_i, s_i) Tz(u)) Tz(end_cap)

with the Swaney arcs of models.sheath.kinematics (bending toward +x, the cut side). The
traditional fiber is the same chain with no tendon: a straight fiber of the same
length. `bend_in_channel` chooses what the notches still inside the channel do: bend
with the tendon like the others (True, the lab's model) or stay straight while the
free notches share the tendon (False, the physical one; models.sheath.kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.endoscope.endoscope_kinematics import arc_transforms, roll_advance
from larynx_sim.models.se3 import Stations
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics


@dataclass(frozen=True)
class InstrumentChain:
    """One instrument's chain: the design, whether it bends (steerable) and whether
    notches inside the channel bend too."""

    design: Design
    steerable: bool = True
    bend_in_channel: bool = False

    @cached_property
    def kinematics(self) -> SheathKinematics:
        return SheathKinematics(self.design.sheath)

    @cached_property
    def length(self) -> float:
        """From the base frame to the tip [m]: n (h + u) + end cap."""
        return self.kinematics.steering_length + self.design.sheath.end_cap_length

    @cached_property
    def notch_z(self) -> np.ndarray:
        """(n,) z of each notch's middle in the base frame at zero advance [m]."""
        s = self.design.sheath
        return s.notch_height / 2 + np.arange(s.n_notches) * (s.notch_height + s.notch_spacing)

    def notch_angles(self, tendon: np.ndarray, advance: np.ndarray) -> np.ndarray:
        """(N, n) bending angle of every notch [rad] for tendon displacements and
        advances (N,) [m]. Past full closure nothing moves."""
        kin = self.kinematics
        tendon, advance = np.atleast_1d(tendon).astype(float), np.atleast_1d(advance).astype(float)
        n = self.design.sheath.n_notches
        rest = kin.rest_notch_angle
        if not self.steerable:
            return np.zeros((len(tendon), n))
        capacity = float(kin.notch_capacities[0])  # identical notches
        if self.bend_in_channel:
            free = np.ones((len(tendon), n), dtype=bool)
        else:
            free = self.notch_z[None, :] + advance[:, None] >= 0.0
        count = np.maximum(free.sum(axis=1), 1)
        share = np.minimum(np.clip(tendon, 0.0, None) / count, capacity)
        angles = rest + share[:, None] / kin.moment_arm
        return np.where(free, angles, 0.0)

    def notch_arcs(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Curvature [1/m] and arc length [m] of notches bent by `angles` [rad]:
        dl_i = theta (ri + ybar), kappa = dl_i / (h (ri + ybar) - dl_i ybar),
        s = h / (1 + ybar kappa)."""
        kin, h = self.kinematics, self.design.sheath.notch_height
        dl = angles * kin.moment_arm
        kappa = dl / (h * kin.moment_arm - dl * kin.neutral_axis)
        return kappa, h / (1.0 + kin.neutral_axis * kappa)

    def frames(self, exit_pose: np.ndarray, q: np.ndarray, spacing: float | None = None,
               max_advance: float = 20e-3) -> tuple[np.ndarray, Stations | None]:
        """Tip poses (N, 4, 4) and, with `spacing` [m], the frames along the backbone
        (models.se3.Stations): the straight advance from the exit (its longest length, the
        larger of |min advance| and `max_advance`, split into equal parts), each notch
        arc, each uncut segment in parts no longer than `spacing`, the end cap.

        exit_pose: (N, 4, 4) channel exit; q: (N, 6) configurations (SI)."""
        q = np.atleast_2d(q)
        s = self.design.sheath
        base = exit_pose @ roll_advance(q[:, Q.FIBER_ROLL], q[:, Q.FIBER_ADVANCE])
        kappa, arc = self.notch_arcs(self.notch_angles(q[:, Q.TENDON], q[:, Q.FIBER_ADVANCE]))
        notch = arc_transforms(kappa, arc)  # (N, n, 4, 4)
        stations = None if spacing is None else Stations(len(q))

        def station_run(frame: np.ndarray, offsets) -> None:  # frame @ Tz(offset) for each offset
            if stations is not None:
                stations.straight(frame[:, :3, :3], frame[:, :3, 3], offsets)

        if stations is not None:
            longest = max(abs(self.length - 3e-3), max_advance)
            n_adv = max(1, int(np.ceil(longest / spacing - 1e-9)))
            # exit Rz(roll) Tz(part): the base's rotation, along the exit's z from the exit
            stations.straight(base[:, :3, :3], exit_pose[:, :3, 3],
                              q[:, Q.FIBER_ADVANCE, None] * (np.arange(n_adv) / n_adv)[None, :])
            n_uncut = max(1, int(np.ceil(s.notch_spacing / spacing - 1e-9)))
            uncut_steps = s.notch_spacing * np.arange(n_uncut) / n_uncut
        frame = base
        uncut = roll_advance(0.0, s.notch_spacing)
        for i in range(s.n_notches):
            station_run(frame, [0.0])
            frame = frame @ notch[:, i]
            if stations is not None:
                station_run(frame, uncut_steps)
            frame = frame @ uncut
        if s.end_cap_length > 0.0:
            station_run(frame, [0.0])
            frame = frame @ roll_advance(0.0, s.end_cap_length)
        station_run(frame, [0.0])
        return frame, stations
