"""Default classes and collision bits shared by every MjSpec builder (menagerie style).

Instrument-tissue contacts (`set_instrument_contacts`, and the scene's noslip): the
sheath's links weigh milligrams and MuJoCo scales a contact's stiffness by the
effective mass it sees, so the default contact (solref 20 ms, solimp 0.9-0.95) is a
spring of about 100 N/m at the tip, and the tendon pushed the tip 2 mm into the hulls. The
instrument's collision geoms therefore carry their own parameters, which win over the
tissue's through a higher geom priority (the endoscope-tissue contacts keep MuJoCo's):
- solref (2 dt, 1): the time constant is the smallest MuJoCo allows (two timesteps),
  critically damped; it follows the timestep the scene is built for.
- solimp: MuJoCo's default (0.9, 0.95, 1 mm). Stiffer impedance (0.99-0.999 over
  0.2 mm) keeps no more out of the wall here, and a tip resting on the wall then crept
  along it for seconds (settle 3-6 s after a tendon step, against 0.07-0.27 s before).
- margin 0.4 mm: the contact is in the solver before the geoms touch, so a link
  arriving fast (the tip moves up to ~0.9 mm in one step when the tendon is at its
  force limit) is stopped before it goes in, and a link resting on the wall never loses
  its contact for a step (it would spring in by its elastic preload). It is in the
  scene itself, so the exported scene.xml is as wall-tight as the controller's physics
  (issue 24). The kinematic collision checks of the protocols count only contacts at
  dist <= 0, measured on a margin-free copy (sim.scene.configuration): with a margin
  MuJoCo's convex collider returns depths up to 4 um off, which flipped a few decisions
  of the 0.1 mm hull guard; so the protocols' areas are those of a scene without it.
- noslip (10 iterations, models.scene's option): friction that holds, so a tip pressed
  on the wall stops instead of sliding slowly to rest.
Measured over 2,000 random targets x 20 steps (sim.bench.suite.physics_contact_sweep), with the
sheath's in-scene tuning (models.sheath.sheath_spec): deepest overlap 0.000 mm on phantom-1,
larynx2_c2, larynx5_c1 and larynx3_c1, 0.167 mm on TCGA-BA-4077; a 0.3 mm margin left
0.22-0.42 mm on larynx2_c2 and TCGA-BA-4077. Settle after a tendon or roll step with the
tip on phantom-1's wall: 71, 360 and 339 steps (tendon 0 to 0.85 and 1.70 mm, roll 90
deg), against 70, 146 and 268 before these contacts (when the tip sank into the hull)
and 3,013, 5,932 and 4,475 with the stiff impedance and no noslip.
"""

from dataclasses import dataclass

import mujoco

# Collision bits: instrument and endoscope geoms collide with tissue hulls, never with
# each other (the instrument runs inside the scope's channel). As in the lab's
# protocol, both the instrument and the endoscope are checked against the tissue.
INSTRUMENT_BIT = 1
TISSUE_BIT = 2
ENDOSCOPE_BIT = 4

VISUAL_GROUP = 2
COLLISION_GROUP = 3


def new_spec(name: str, timestep: float | None = None) -> mujoco.MjSpec:
    """An empty spec in radians; with `timestep` [s] also the implicit integrator that
    the sheath's quasi-static damping is tuned for."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    if timestep is not None:
        spec.option.timestep = timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return spec


@dataclass(frozen=True)
class DefaultClasses:
    """The spec's default classes, to pass as `default=` to `add_geom`."""

    visual: mujoco.MjsDefault
    collision: mujoco.MjsDefault


def add_default_classes(spec: mujoco.MjSpec) -> DefaultClasses:
    """Add the `visual` (group 2, no contacts, no mass) and `collision` (group 3,
    instrument) default classes to `spec`."""
    visual = spec.add_default("visual", spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = VISUAL_GROUP
    visual.geom.density = 0.0
    collision = spec.add_default("collision", spec.default)
    collision.geom.contype = INSTRUMENT_BIT
    collision.geom.conaffinity = TISSUE_BIT
    collision.geom.group = COLLISION_GROUP
    collision.geom.rgba = [0.2, 0.6, 0.9, 0.4]
    return DefaultClasses(visual=visual, collision=collision)


# Instrument-tissue contact parameters (module docstring).
CONTACT_TIMECONST_STEPS = 2.0  # solref time constant in timesteps: MuJoCo's smallest safe value
CONTACT_SOLIMP = (0.9, 0.95, 1e-3, 0.5, 2.0)  # dmin, dmax, width [m], midpoint, power: MuJoCo's default
CONTACT_MARGIN = 0.4e-3  # [m]
NOSLIP_ITERATIONS = 10  # of the scene's solver (models.scene)
INSTRUMENT_CONTACT_PRIORITY = 1  # above the tissue's 0: the instrument's solref/solimp/friction apply


def contact_solref(timestep: float) -> list[float]:
    """solref (time constant [s], damping ratio) of instrument contacts at `timestep` [s]."""
    return [CONTACT_TIMECONST_STEPS * timestep, 1.0]


def set_instrument_contacts(collision: mujoco.MjsDefault, timestep: float) -> None:
    """Give an instrument's `collision` class its contact parameters for `timestep` [s],
    its CONTACT_MARGIN included."""
    collision.geom.priority = INSTRUMENT_CONTACT_PRIORITY
    collision.geom.solref = contact_solref(timestep)
    collision.geom.solimp = list(CONTACT_SOLIMP)
    collision.geom.margin = CONTACT_MARGIN


# Longest collision cylinder along an instrument [m]: the part inside the working
# channel is told apart per geom (by its centre), so long straight runs are split.
MAX_COLLISION_SEGMENT = 2e-3


def split_span(z0: float, z1: float, max_length: float = MAX_COLLISION_SEGMENT) -> list[tuple[float, float]]:
    """[z0, z1] cut into equal pieces no longer than `max_length`."""
    count = max(1, int(-(-(z1 - z0) // max_length)))
    edges = [z0 + (z1 - z0) * i / count for i in range(count + 1)]
    return list(zip(edges[:-1], edges[1:]))
