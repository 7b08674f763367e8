"""The bounds of the configuration space q and the fast kinematic query of a scene.

q = [endoscope curvature (1/m), endoscope roll (rad), endoscope advance (m),
     tendon displacement (m), fiber roll (rad), fiber advance (m)]   (SI, this order;
named in models.endoscope.configuration_space: `q[:, Q.TENDON]`, Configuration, the unit table)

Kinematic mode: joint positions come straight from q (the Swaney model for the
notches; notches still inside the working channel are held straight), then MuJoCo's
forward kinematics and collision detection answer where the tip and camera are and
whether the instrument or the endoscope touches the tissue hulls.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
import math

import mujoco
import numpy as np

from larynx_sim.models.endoscope.configuration_space import COMPONENTS, Q_NAMES, Q_SIZE, Configuration, Q
from larynx_sim.models.endoscope.configuration_space import (
    format_q as format_q,  # re-exported: callers import it from here
)
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign, segment_name
from larynx_sim.models.endoscope.instrument_choice import instrument_body
from larynx_sim.models.endoscope.instrument_mount import InstrumentMount
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.scene import instrument_length
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import notch_name

# Actuator name in the scene -> component of q it servoes.
_ACTUATOR_OF_Q = (("endoscope/curvature", Q.ENDOSCOPE_CURVATURE), ("endoscope/roll", Q.ENDOSCOPE_ROLL),
                  ("endoscope/advance", Q.ENDOSCOPE_ADVANCE), ("instrument/tendon", Q.TENDON),
                  ("instrument/roll", Q.FIBER_ROLL), ("instrument/advance", Q.FIBER_ADVANCE))


@dataclass(frozen=True)
class ConfigurationBox:
    """Bounds of q [SI]; a component with lower == upper is fixed (the traditional
    fiber's tendon)."""

    lower: np.ndarray
    upper: np.ndarray

    def normalize(self, q: np.ndarray) -> np.ndarray:
        """q -> [0, 1]^6 (fixed components map to 0)."""
        span = self.upper - self.lower
        return np.divide(q - self.lower, span, out=np.zeros(Q_SIZE), where=span > 0)

    def denormalize(self, u: np.ndarray) -> np.ndarray:
        """[0, 1]^6 -> q."""
        return self.lower + np.asarray(u) * (self.upper - self.lower)

    def check(self, q) -> np.ndarray:
        """q as a float array, or a ParameterError naming the first bad component."""
        q = np.asarray(q, dtype=float)
        if q.shape != (Q_SIZE,):
            raise ParameterError(f"configuration must have 6 values {Q_NAMES}, got shape {q.shape}")
        for c, value, lo, hi in zip(COMPONENTS, q, self.lower, self.upper):
            if not (math.isfinite(value) and lo - 1e-12 <= value <= hi + 1e-12):
                f, unit = c.to_edge, c.edge_unit
                raise ParameterError(f"{c.name} = {value * f:g} {unit} is not allowed: must be in "
                                     f"[{lo * f:g}, {hi * f:g}] {unit}")
        return q


TENDON_RANGES = ("closure", "lab")
# Deepest contact with the tissue hulls [m] that a start or a paper-protocol
# configuration may have (the hulls approximate the wall to about this).
HULL_TOLERANCE = 0.1e-3


def configuration_box(instrument: str, design: Design = Design(),
                      endoscope: EndoscopeDesign = EndoscopeDesign(),
                      tendon_range: str = "closure") -> ConfigurationBox:
    """The protocol's bounds (facts.md). The tendon goes to full closure ("closure"), or
    to n h as in the lab's code ("lab": it overshoots closure, past which nothing
    moves); the traditional fiber has none."""
    if tendon_range not in TENDON_RANGES:
        raise ParameterError(f"tendon range {tendon_range!r} is not allowed: one of {', '.join(TENDON_RANGES)}")
    mount = InstrumentMount.for_length(instrument_length(design))
    tendon = 0.0
    if instrument_body(instrument) == "steerable":
        s = design.sheath
        tendon = SheathKinematics(s).tendon_full_closure if tendon_range == "closure" else s.n_notches * s.notch_height
    lower = Configuration(endoscope_curvature=-endoscope.max_curvature, endoscope_roll=-endoscope.max_roll,
                          fiber_roll=-mount.max_roll, fiber_advance=mount.min_advance)
    upper = Configuration(endoscope_curvature=endoscope.max_curvature, endoscope_roll=endoscope.max_roll,
                          endoscope_advance=endoscope.max_advance, tendon_displacement=tendon,
                          fiber_roll=mount.max_roll, fiber_advance=mount.max_advance)
    return ConfigurationBox(lower=lower.as_array(), upper=upper.as_array())


@dataclass(frozen=True)
class ConfigurationQuery:
    """Answer for one q: fiber-tip pose (z along the fiber axis: the beam of a straight
    fiber; an angled fiber's beam is Instrument.beam_axis in this frame, so the fiber
    roll aims it) and camera pose (z along the viewing direction, x as the image's x),
    4x4 in the world frame [m], and whether the instrument or the endoscope touches
    the tissue hulls."""

    tip_pose: np.ndarray
    camera_pose: np.ndarray
    collides: bool


def _without_margins(model: mujoco.MjModel) -> mujoco.MjModel:
    """`model` itself where no geom has a contact margin, else a copy with none."""
    if not model.geom_margin.any():
        return model
    bare = copy.deepcopy(model)
    bare.geom_margin[:] = 0.0
    return bare


def _pose(pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = mat.reshape(3, 3)
    pose[:3, 3] = pos
    return pose


class SceneConfigurator:
    """Maps q to joint positions of a compiled scene and answers queries on `data`."""

    def __init__(self, model: mujoco.MjModel, instrument: str, design: Design = Design(),
                 endoscope: EndoscopeDesign = EndoscopeDesign(), tendon_range: str = "closure"):
        self.model, self.instrument = model, instrument
        # Issue 24: the scene's instrument geoms carry the physics' 0.4 mm contact margin, and
        # with a margin MuJoCo's convex collider returns depths a few um off, which flipped
        # sampler decisions at the 0.1 mm hull guard. The kinematic checks measure geometry
        # on a copy without margins (same seed, same areas as before), and `touching`
        # counts only dist <= 0.
        self._contact_model = _without_margins(model)
        self.box = configuration_box(instrument, design, endoscope, tendon_range)
        self._segment = endoscope.segment_length
        adr = lambda name: int(model.jnt_qposadr[model.joint(name).id])  # noqa: E731
        self._scope_advance, self._scope_roll = adr("endoscope/advance"), adr("endoscope/roll")
        self._bend = np.array([adr(f"endoscope/{segment_name(i)}_hinge") for i in range(endoscope.n_segments)])
        self._fiber_advance, self._fiber_roll = adr("instrument/advance"), adr("instrument/roll")
        self._tip = model.site("instrument/fiber_tip").id
        self._camera = model.site("endoscope/camera").id  # site: posed by mj_kinematics
        self._exit = model.site("endoscope/channel_exit").id
        self._base = model.body("endoscope/base").id
        bodies = [model.body(model.geom_bodyid[g]).name for g in range(model.ngeom)]
        self._is_instrument = np.array([name.startswith("instrument/") for name in bodies])
        self._is_scope = np.array([name.startswith("endoscope/") for name in bodies])
        self._is_shaft = np.array([name == "endoscope/shaft" for name in bodies])
        self.is_tissue = ~(self._is_instrument | self._is_scope)  # (ngeom,) bool: the anatomy's geoms
        self._qpos = model.qpos0.copy()
        self._kin = None
        if instrument_body(instrument) == "steerable":
            s = design.sheath
            self._kin = SheathKinematics(s)
            self._notches = np.array([adr(f"instrument/{notch_name(i)}_hinge") for i in range(s.n_notches)])
            # Hinge of notch i sits at advance + h/2 + i (h + u) beyond the channel exit.
            self._notch_z = s.notch_height / 2 + np.arange(s.n_notches) * (s.notch_height + s.notch_spacing)

    def qpos(self, q) -> np.ndarray:
        """Full qpos for configuration q [SI]; raises ParameterError outside the box."""
        return self.qpos_many(self.box.check(q)[None])[0]

    def qpos_many(self, q: np.ndarray) -> np.ndarray:
        """(N, nq) qpos for configurations q (N, 6) [SI]; ParameterError naming the first
        component outside the box. The tendon is shared by the notches past the channel
        exit (identical notches: each takes min(dl / free, its travel to closure), the
        water filling of models.sheath.kinematics.share_tendon); past closure nothing moves."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != Q_SIZE:
            raise ParameterError(f"configurations must have shape (N, 6) {Q_NAMES}, got {q.shape}")
        inside = np.all(np.isfinite(q) & (q >= self.box.lower - 1e-12) & (q <= self.box.upper + 1e-12), axis=1)
        if not inside.all():
            self.box.check(q[np.flatnonzero(~inside)[0]])  # raises, naming the component
        qpos = np.repeat(self._qpos[None], len(q), axis=0)
        qpos[:, self._scope_advance], qpos[:, self._scope_roll] = q[:, Q.ENDOSCOPE_ADVANCE], q[:, Q.ENDOSCOPE_ROLL]
        qpos[:, self._bend] = q[:, Q.ENDOSCOPE_CURVATURE, None] * self._segment
        qpos[:, self._fiber_advance], qpos[:, self._fiber_roll] = q[:, Q.FIBER_ADVANCE], q[:, Q.FIBER_ROLL]
        if self._kin is not None:
            free = self._notch_z[None, :] + q[:, Q.FIBER_ADVANCE, None] >= 0.0
            count = np.maximum(free.sum(axis=1), 1)
            share = np.minimum(np.clip(q[:, Q.TENDON], 0.0, None) / count, self._kin.notch_capacities[0])
            angles = self._kin.rest_notch_angle + share / self._kin.moment_arm
            qpos[:, self._notches] = np.where(free, angles[:, None], 0.0)
        return qpos

    def ctrl(self, q) -> np.ndarray:
        """Actuator targets that hold configuration q in the physical mode."""
        q = self.box.check(q)
        ctrl = np.zeros(self.model.nu)
        for name, index in _ACTUATOR_OF_Q:
            actuator = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if actuator >= 0:
                ctrl[actuator] = q[index]
        return ctrl

    def apply(self, data: mujoco.MjData, q) -> None:
        """Set data to configuration q and run forward kinematics."""
        data.qpos[:] = self.qpos(q)
        mujoco.mj_kinematics(self.model, data)

    def counted_contacts(self, data: mujoco.MjData) -> np.ndarray:
        """Indices of the contacts (after `apply` and mj_collision) that count: an
        instrument geom beyond the channel exit (the scope around the rest is checked
        itself), or a scope geom not behind the scope's base."""
        n = data.ncon
        if n == 0:
            return np.zeros(0, dtype=int)
        geoms = data.contact.geom[:n]
        mine = np.where(self._is_instrument[geoms[:, 0]] | self._is_scope[geoms[:, 0]], geoms[:, 0], geoms[:, 1])
        counted = np.zeros(n, dtype=bool)
        instrument = self._is_instrument[mine]
        if instrument.any():
            exit_z = data.site_xmat[self._exit].reshape(3, 3)[:, 2]
            beyond = (data.geom_xpos[mine[instrument]] - data.site_xpos[self._exit]) @ exit_z > 0.0
            counted[np.flatnonzero(instrument)[beyond]] = True
        scope = self._is_scope[mine]
        if scope.any():
            base_z = data.xmat[self._base].reshape(3, 3)[:, 2]
            ahead = (data.geom_xpos[mine[scope]] - data.xpos[self._base]) @ base_z > 0.0
            counted[np.flatnonzero(scope)[ahead | ~self._is_shaft[mine[scope]]]] = True
        return np.flatnonzero(counted)

    def touching(self, data: mujoco.MjData) -> np.ndarray:
        """The counted contacts (after mj_collision) whose geoms touch: dist <= 0. The
        instrument's contact margin (models.mjcf_defaults) also reports pairs up to 0.4 mm
        apart, which are no collision (issue 24: the margin lives in the scene)."""
        counted = self.counted_contacts(data)
        return counted[data.contact.dist[counted] <= 0.0]

    def contacts(self, data: mujoco.MjData) -> bool:
        """Whether the instrument or the endoscope touches the tissue hulls (after `apply`)."""
        mujoco.mj_collision(self._contact_model, data)
        return len(self.touching(data)) > 0

    def penetration(self, data: mujoco.MjData, q) -> float:
        """Deepest counted contact of configuration q with the tissue hulls [m] (0: none)."""
        return float(self.penetrations(data, np.asarray(q, dtype=float)[None])[0])

    def penetrations(self, data: mujoco.MjData, q: np.ndarray) -> np.ndarray:
        """(N,) deepest counted contact of each configuration (N, 6) with the tissue hulls [m]."""
        out = np.zeros(len(q))
        for i, qpos in enumerate(self.qpos_many(q)):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_collision(self._contact_model, data)
            counted = self.counted_contacts(data)
            if len(counted):  # a contact within a margin (dist > 0) is no depth
                out[i] = max(0.0, -data.contact.dist[counted].min())
        return out

    def sinks_deeper(self, data: mujoco.MjData, q: np.ndarray, depth: float) -> np.ndarray:
        """(N,) bool: configuration i (N, 6) has a counted contact deeper than `depth` [m]
        (`penetrations(data, q) > depth`, without sorting out the contacts of a
        configuration whose every contact is shallower: the sampler's hull guard)."""
        out = np.zeros(len(q), dtype=bool)
        for i, qpos in enumerate(self.qpos_many(q)):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_collision(self._contact_model, data)
            n = data.ncon
            if n and data.contact.dist[:n].min() < -depth:
                counted = self.counted_contacts(data)
                out[i] = len(counted) > 0 and -data.contact.dist[counted].min() > depth
        return out

    def collides(self, data: mujoco.MjData) -> bool:
        """Whether the instrument out of the channel or the scope touches the tissue hulls
        (after `apply`)."""
        return self.contacts(data)

    def query(self, data: mujoco.MjData, q) -> ConfigurationQuery:
        """Tip pose, camera pose and collision for configuration q."""
        self.apply(data, q)
        return ConfigurationQuery(tip_pose=_pose(data.site_xpos[self._tip], data.site_xmat[self._tip]),
                                  camera_pose=_pose(data.site_xpos[self._camera], data.site_xmat[self._camera]),
                                  collides=self.contacts(data))
