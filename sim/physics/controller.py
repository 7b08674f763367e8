"""Rate-limited joint control of a built larynx scene in the physical mode.

A `Controller` holds a target configuration and a setpoint, both in the commanded
q of sim.scene.configuration (SI; the tendon as pulled at the actuation unit). Each physics
step the setpoint moves toward the target by at most max_rates * dt per component,
and the scene's position servos get it (sim.scene.configuration.SceneConfigurator.ctrl):

    controller = Controller(built)            # or Controller(built, calibration)
    controller.set_target(q)
    controller.step(data, nstep=500)          # sets data.ctrl, calls mj_step

Limits: the fiber's rates come from the motors (models.sheath.actuation); the endoscope is
turned by hand, its rates are assumptions (`ENDOSCOPE_RATES`). The tendon is never
commanded past the displacement at which the bent section's mean radius reaches the
fiber's bend limit (design.fiber.min_bend_radius); for the paper's design the sheath
closes at 6.85 mm > 6 mm, so only tighter designs meet that clamp.

Notches behind the channel exit are held straight by their `in_channel` joint
equalities (models.sheath.sheath_spec), switched each step from the carriage's advance: the
endoscope itself does not collide with the instrument.

Physics (models.sheath.sheath_spec, models.mjcf_defaults): the controller steps the scene's
own model (`model`), whose instrument geoms carry the contact margin and whose solver
has noslip, as the exported scene.xml does (the kinematic collision checks count only
contacts at dist <= 0, so the margin does not change them). The tendon's
ctrl leads the setpoint by its speed times kv / kp of the servo, so the servo's damping
does not hold the tendon back while it moves at the commanded speed.

Calibration (models.sheath.calibration): a commanded displacement drives the model's tendon
by calibration.model_displacement(dl, design), and the sheath carries the measured
pre-curvature, so the scene must be built from `calibrated_description(...)`.
"""

from __future__ import annotations

from dataclasses import replace
import math

import mujoco
import numpy as np

from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import in_channel_name
from larynx_sim.sim.scene.builder import BuiltScene, SceneDescription
from larynx_sim.sim.scene.configuration import ConfigurationBox

# Hand-operated endoscope (assumption, not in the paper or the lab code): the whole
# curvature range one way in 1 s, a quarter turn of roll per second, 10 mm/s advance.
ENDOSCOPE_RATES = (40.0, math.radians(90.0), 10e-3)  # [1/m/s, rad/s, m/s]

_BISECTION_STEPS = 60


def calibrated_description(description: SceneDescription,
                           calibration: TendonCalibration | None) -> SceneDescription:
    """The scene description to build for `calibration`: its design carries the measured
    pre-curvature (unchanged when calibration is None)."""
    if calibration is None:
        return description
    return replace(description, design=calibration.apply(description.design))


def mean_bend_radius(kinematics: SheathKinematics, displacement: float) -> float:
    """Mean bend radius [m] of the notched section at a model tendon displacement [m]:
    tube-axis arc length from the first notch's proximal edge to the last notch's distal
    edge, over the total bend angle (inf when straight). At full closure it is
    kinematics.min_bend_radius."""
    kappa, s = kinematics.notch_arcs(displacement)
    angle = float(np.sum(kappa * s))
    length = float(np.sum(s)) + (kinematics.design.n_notches - 1) * kinematics.design.notch_spacing
    return length / angle if angle > 0.0 else math.inf


def bend_limited_displacement(design: Design) -> float:
    """Largest model tendon displacement [m] whose mean bend radius stays at or above the
    fiber's bend limit: full closure when the sheath cannot bend that tight, 0 when its
    pre-curvature alone is tighter."""
    kin = SheathKinematics(design.sheath)
    limit, full = design.fiber.min_bend_radius, kin.tendon_full_closure
    if mean_bend_radius(kin, full) >= limit:
        return full
    if mean_bend_radius(kin, 0.0) < limit:
        return 0.0
    low, high = 0.0, full  # radius(low) >= limit > radius(high); the radius falls with dl
    for _ in range(_BISECTION_STEPS):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if mean_bend_radius(kin, middle) >= limit else (low, middle)
    return low


def max_rates(actuation: ActuationUnit | None = None,
              endoscope_rates: tuple[float, float, float] = ENDOSCOPE_RATES) -> np.ndarray:
    """Largest speed of each component of q [SI per second]: the endoscope's assumed
    hand rates, then the fiber's from the motors (tendon, roll, advance)."""
    unit = (actuation or ActuationUnit()).joint_rates()
    return np.array([*endoscope_rates, unit.tendon, unit.roll, unit.advance], dtype=float)


class Controller:
    """Rate-limited servo of the six degrees of freedom of a built scene.

    built: the scene (with a calibration, built from `calibrated_description`).
    calibration: the measured tendon-to-angle map, or None for the nominal model.
    rates: largest speed per component of q [SI/s] (default `max_rates()`).

    Attributes: `box` (commanded bounds; the tendon's upper bound is the calibrated full
    closure), `tendon_limit` (the bend-limit clamp, commanded [m]), `start` (the scene's
    start configuration, commanded), `target`, `setpoint`, `model` (the scene's model,
    to step with), `tendon_lead` (kv / kp of the tendon servo
    [s], 0 without a tendon).
    """

    def __init__(self, built: BuiltScene, calibration: TendonCalibration | None = None,
                 rates: np.ndarray | None = None):
        design = built.description.design
        steerable = built.description.instrument == "steerable"
        if calibration is not None and not steerable:
            raise ParameterError("a tendon calibration applies to the steerable fiber only, not to "
                                 f"--fiber {built.description.instrument}")
        if calibration is not None and calibration.apply(design) != design:
            raise ParameterError("the scene was built without the calibration's pre-curvature "
                                 f"({math.degrees(calibration.intercept):.2f} deg); build it from "
                                 "larynx_sim.sim.physics.controller.calibrated_description(description, calibration)")
        self.model = built.model
        self.configurator = built.configurator
        self.design, self.calibration = design, calibration
        self.dt = float(built.model.opt.timestep)
        self.rates = max_rates(ActuationUnit(sheath=design.sheath)) if rates is None else np.asarray(rates, float)
        if self.rates.shape != (6,) or not np.all(np.isfinite(self.rates) & (self.rates > 0.0)):
            raise ParameterError(f"rates must be 6 finite numbers > 0, got {self.rates!r}")
        model_box = built.configurator.box
        self._gain = calibration.tendon_gain(design) if calibration is not None else 1.0
        upper = model_box.upper.copy()
        upper[Q.TENDON] /= self._gain
        self.box = ConfigurationBox(lower=model_box.lower.copy(), upper=upper)
        model_limit = min(bend_limited_displacement(design), model_box.upper[Q.TENDON]) if steerable else 0.0
        self.tendon_limit = model_limit / self._gain
        self.start = self.box.check(self.commanded(built.start_configuration)).copy()
        self.held_equalities, self.tendon_lead = None, 0.0
        if steerable:  # notch equalities, on while the notch is behind the channel exit
            s = design.sheath
            self.held_equalities = np.array([built.model.equality(f"instrument/{in_channel_name(i)}").id
                                   for i in range(s.n_notches)])
            self._notch_z = s.notch_height / 2 + np.arange(s.n_notches) * (s.notch_height + s.notch_spacing)
            self._advance = int(built.model.jnt_qposadr[built.model.joint("instrument/advance").id])
            tendon = built.model.actuator("instrument/tendon")
            self._tendon_actuator = tendon.id
            self.tendon_lead = -float(tendon.biasprm[2]) / float(tendon.gainprm[0])  # kv / kp [s]
        self.reset()

    def commanded(self, q_model) -> np.ndarray:
        """Commanded q [SI] for a model configuration (the inverse of
        `model_configuration` short of full closure)."""
        q = np.array(q_model, dtype=float)
        q[Q.TENDON] /= self._gain
        return q

    def model_configuration(self, q=None) -> np.ndarray:
        """The model's q [SI] for a commanded q (default: the setpoint): the tendon through
        the calibration, clamped to full closure."""
        q = np.array(self.setpoint if q is None else q, dtype=float)
        if self.calibration is not None:
            q[Q.TENDON] = self.calibration.model_displacement(q[Q.TENDON], self.design)
        else:
            q[Q.TENDON] = min(max(q[Q.TENDON], 0.0), self.configurator.box.upper[Q.TENDON])
        return q

    def set_target(self, q) -> None:
        """New target (commanded q, SI); ParameterError outside `box`. The tendon is
        clamped to `tendon_limit`."""
        q = self.box.check(q).copy()
        q[Q.TENDON] = min(q[Q.TENDON], self.tendon_limit)
        self.target = q

    def reset(self, q=None) -> None:
        """Setpoint and target jump to q (default: the scene's start configuration),
        e.g. after resetting the data to a keyframe."""
        self.set_target(self.start if q is None else q)
        self.setpoint = self.target.copy()

    @property
    def at_target(self) -> bool:
        """Whether the setpoint has reached the target."""
        return bool(np.array_equal(self.setpoint, self.target))

    def update(self, data: mujoco.MjData) -> None:
        """Move the setpoint one timestep toward the target and write data.ctrl."""
        reach = self.rates * self.dt
        before = self.model_configuration(self.setpoint)[Q.TENDON]
        self.setpoint = self.setpoint + np.clip(self.target - self.setpoint, -reach, reach)
        model_q = self.model_configuration(self.setpoint)
        data.ctrl[:] = self.configurator.ctrl(model_q)
        if self.held_equalities is not None:
            data.eq_active[self.held_equalities] = data.qpos[self._advance] + self._notch_z < 0.0
            speed = (model_q[Q.TENDON] - before) / self.dt  # [m/s]
            data.ctrl[self._tendon_actuator] += self.tendon_lead * speed

    def step(self, data: mujoco.MjData, nstep: int = 1) -> None:
        """`nstep` physics steps, each after `update`."""
        for _ in range(nstep):
            self.update(data)
            mujoco.mj_step(self.model, data)
