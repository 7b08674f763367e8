"""Default classes and collision bits shared by every MjSpec builder (menagerie style)."""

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


# Longest collision cylinder along an instrument [m]: the part inside the working
# channel is told apart per geom (by its centre), so long straight runs are split.
MAX_COLLISION_SEGMENT = 2e-3


def split_span(z0: float, z1: float, max_length: float = MAX_COLLISION_SEGMENT) -> list[tuple[float, float]]:
    """[z0, z1] cut into equal pieces no longer than `max_length`."""
    count = max(1, int(-(-(z1 - z0) // max_length)))
    edges = [z0 + (z1 - z0) * i / count for i in range(count + 1)]
    return list(zip(edges[:-1], edges[1:]))
