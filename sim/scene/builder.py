"""From a scene description to a compiled MuJoCo scene with its configurator.

A `SceneDescription` is small and picklable: batch workers rebuild the scene from it
(the convex decomposition comes from the disk cache), never from pickled MuJoCo state.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import mujoco
import numpy as np

from larynx_sim.models.anatomy.loader import load_anatomy
from larynx_sim.models.anatomy.surfaces import Anatomy, TriangleMesh
from larynx_sim.models.anatomy.tissue_wall import build_tissue_wall
from larynx_sim.models.collision.convex_decomposition import DecompositionParams, HullSet, decompose
from larynx_sim.models.collision.tissue_volume import TissueVolume, cached_tissue_volume
from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import StartCollision
from larynx_sim.models.scene import build_scene
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.feasibility import check_fits_channel
from larynx_sim.sim.scene.configuration import HULL_TOLERANCE, ConfigurationBox, SceneConfigurator, format_q

WALL_THICKNESS = 1.0e-3  # [m] built behind open airway surfaces for collisions


@dataclass(frozen=True)
class SceneDescription:
    """Everything needed to rebuild a scene: anatomy (id, folder or mesh file), its
    units and entry pose for bare meshes (mm), the instrument (models.endoscope.instrument_choice:
    "steerable", "traditional" or "angled:DEG", the traditional body), designs, the
    decomposition parameters, how far the tendon axis of q reaches
    (sim.scene.configuration.TENDON_RANGES), and a start configuration q [SI] that
    replaces the anatomy's initial_configuration (None: the anatomy's; `place` tries poses)."""

    anatomy: str = "phantom-1"
    instrument: str = "steerable"
    units: str | None = None
    entry_mm: tuple[float, float, float] | None = None
    toward_mm: tuple[float, float, float] | None = None
    design: Design = field(default_factory=Design)
    endoscope: EndoscopeDesign = field(default_factory=EndoscopeDesign)
    decomposition: DecompositionParams = field(default_factory=DecompositionParams)
    tendon_range: str = "closure"
    initial_configuration: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        # The canonical instrument name ("angled:30" for "Angled:30.0"); a bad one is refused here.
        object.__setattr__(self, "instrument", parse_instrument(self.instrument).name)
        if self.design is not None:  # None: a job key's description without its design
            check_fits_channel(self.design, "design")  # as the design-file reader does (library callers too)


@dataclass
class BuiltScene:
    """A compiled scene: spec, model, the anatomy it holds, its configurator, and
    whether the hulls came from the cache. `start_configuration` is the q of the
    `start` keyframe (the lab's start rule, `start_configuration`)."""

    description: SceneDescription
    anatomy: Anatomy
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    configurator: SceneConfigurator
    hulls: HullSet
    start_configuration: np.ndarray

    def new_data(self) -> mujoco.MjData:
        """Fresh data at the `start` keyframe."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, self.model.key("start").id)
        mujoco.mj_forward(self.model, data)
        return data


@lru_cache(maxsize=8)
def _anatomy(anatomy: str, units, entry_mm, toward_mm) -> Anatomy:
    return load_anatomy(anatomy, units=units, entry_mm=entry_mm, toward_mm=toward_mm)


def load_scene_anatomy(description: SceneDescription) -> Anatomy:
    """The description's anatomy (loaded once per process), with the description's start."""
    anatomy = _anatomy(description.anatomy, description.units, description.entry_mm, description.toward_mm)
    if description.initial_configuration is None:
        return anatomy
    return replace(anatomy, start_configuration=np.asarray(description.initial_configuration, dtype=float))


_WALLS: dict[tuple[str, bytes], TriangleMesh] = {}


def tissue_wall(anatomy: Anatomy) -> TriangleMesh:
    """The anatomy's tissue as a closed solid: its surface closed into a wall behind it
    if open, else the surface itself (built once per process)."""
    key = (anatomy.tissue.digest(), np.asarray(anatomy.entry_point, dtype="<f8").tobytes())
    if key not in _WALLS:
        if len(_WALLS) >= 8:
            _WALLS.pop(next(iter(_WALLS)))
        _WALLS[key] = build_tissue_wall(anatomy.tissue, anatomy.entry_point, WALL_THICKNESS)
    return _WALLS[key]


def tissue_hulls(anatomy: Anatomy, params: DecompositionParams) -> HullSet:
    """Convex hulls of the anatomy's tissue wall, cached."""
    return decompose(tissue_wall(anatomy), params)


def volume_voxel(anatomy: Anatomy) -> float:
    """Voxel of the tissue-volume grid [m]: a quarter of the surface's mean edge, within
    0.1-0.25 mm (0.1 mm on the micro-CT scans, 0.25 mm on the coarser clinical CT)."""
    tri = anatomy.tissue.vertices[anatomy.tissue.faces]
    mean_edge = float(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1).mean())
    return float(np.clip(mean_edge / 4.0, 0.1e-3, 0.25e-3))


def tissue_volume(anatomy: Anatomy) -> TissueVolume:
    """Which points are inside the anatomy's tissue wall (models.collision.tissue_volume), cached."""
    return cached_tissue_volume(tissue_wall(anatomy), volume_voxel(anatomy))


def start_configuration(anatomy: Anatomy, box: ConfigurationBox) -> np.ndarray:
    """The lab framework's start (facts.md): the anatomy's start configuration with the
    fiber advance at its minimum (3 mm out of the channel); a component outside its
    bounds (or undefined, a fixed one) is replaced by its lower bound."""
    q = np.asarray(anatomy.start_configuration, dtype=float).copy()
    q[Q.FIBER_ADVANCE] = box.lower[Q.FIBER_ADVANCE]
    outside = ~((q >= box.lower) & (q <= box.upper))
    q[outside] = box.lower[outside]
    return q


def _checked_start(configurator: SceneConfigurator, model: mujoco.MjModel, anatomy: Anatomy) -> np.ndarray:
    """The start, or a StartCollision naming the anatomy and the pose if it touches the
    tissue: a start is never searched around."""
    q = start_configuration(anatomy, configurator.box)
    data = mujoco.MjData(model)
    depth = configurator.penetration(data, q)
    if depth > HULL_TOLERANCE:
        raise StartCollision(
            f"anatomy {anatomy.name}: the start configuration puts the {_touching(configurator, data)} "
            f"{depth * 1e3:.2f} mm into the tissue (entry point {_mm(anatomy.entry_point)} mm, axis "
            f"{np.round(anatomy.entry_direction, 4).tolist()}, q = {format_q(q)}); give another entry pose "
            "(anatomy.toml, or --entry-mm / --toward-mm) or initial_configuration")
    return q


def _touching(configurator: SceneConfigurator, data: mujoco.MjData) -> str:
    counted = configurator.touching(data)
    bodies = {configurator.model.body(configurator.model.geom_bodyid[g]).name.split("/")[0]
              for g in data.contact.geom[counted].ravel()}
    return " and the ".join(name for name in ("endoscope", "instrument") if name in bodies) or "scene"


def _mm(point: np.ndarray) -> list[float]:
    return np.round(np.asarray(point) * 1e3, 3).tolist()


def build(description: SceneDescription) -> BuiltScene:
    """Load the anatomy, get its hulls (cached), compose and compile the scene, add the
    `start` keyframe."""
    anatomy = load_scene_anatomy(description)
    hulls = tissue_hulls(anatomy, description.decomposition)
    spec = build_scene(anatomy, hulls.hulls, description.instrument, description.design, description.endoscope)
    model = spec.compile()
    configurator = _configurator(model, description)
    start = _checked_start(configurator, model, anatomy)
    spec.add_key(name="start", qpos=configurator.qpos(start).tolist(), ctrl=configurator.ctrl(start).tolist())
    model = spec.compile()
    configurator = _configurator(model, description)
    return BuiltScene(description=description, anatomy=anatomy, spec=spec, model=model,
                      configurator=configurator, hulls=hulls, start_configuration=start)


def _configurator(model: mujoco.MjModel, description: SceneDescription) -> SceneConfigurator:
    return SceneConfigurator(model, description.instrument, description.design, description.endoscope,
                             description.tendon_range)


def with_instrument(description: SceneDescription, instrument: str) -> SceneDescription:
    """The same scene with another instrument."""
    return replace(description, instrument=instrument)
