"""Target planning: can an instrument lase this lesion while the endoscope sees the
spot, how much of it, and from which configuration (issue 15, `larynx-sim reach`).

"Lased while seen" is the strict coverage protocol's rule (sim.coverage): the
configuration is valid under the strict test (sim.coverage.validity: no scope or instrument
geom touches a tissue hull, the tip 3-50 mm from the camera and in its view), and the
camera *of the same configuration* sees the spot it lases (in its view cone and range,
the occlusion ray from the camera meets nothing before it): the surgeon sees what
they burn, as they fire.

For each instrument:
1. configurations: the coverage sampler (sim.coverage.sampler, strict RRT), `configs` of them;
   shared by instruments with one body (the straight and angled fibers): validity
   does not depend on where the beam leaves the tip;
2. focus: FOCUS_ROUNDS rounds of Gaussian draws in the normalised box around the
   configurations whose beam axis comes nearest to the target (sigma halving each
   round), the valid ones joining the set;
3. refine: Nelder-Mead (scipy) on the normalised box from the best `starts`
   configurations, on the objective below;
4. fraction: the beam cone (`rays` rays per configuration, sim.coverage.ray_stage, as in the
   strict coverage) of every configuration whose tip is within the laser range of the
   target; the target area lased while seen, over the target's area (it can be > 0
   where nothing is reachable: a cone's edge may graze a target its axis cannot aim at).

Reachable: some configuration puts the aiming spot (the beam axis's first tissue hit
within the laser range) on the target while its camera sees it. The best of those
maximises the score, each term in [0, 1]:
- clearance (weight 0.4): distance of the scope and instrument from the tissue hulls,
  saturating at CLEARANCE_CAP (2 mm): touching the mucosa smears the lens and injures;
  beyond 2 mm breathing and tremor are absorbed, so more gains nothing;
- beam incidence (0.35): cos of the angle between the beam and the surface normal at
  the spot: the fluence on the tissue falls as cos, and an oblique beam spreads and
  chars instead of cutting;
- centring (0.25): 1 - (angle of the spot off the camera axis) / (half field of view):
  a centred spot is easiest to hold, but any spot in view can be treated, so it weighs
  least.
Objective minimised by the refinement: -score where the spot is on the target and
seen; else 1 + miss / 50 mm (valid), 3 + miss / 50 mm (invalid), miss being the
distance [m] of the target from the beam axis up to its hit (or the laser range).
Everything is seeded from `seed` and the instrument's name: same seed, same answer.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
import math
import time

import mujoco
import numpy as np
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.endoscope.instrument_choice import Instrument, parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.planning.reach_params import (  # noqa: F401 (re-exported: the planning API in one place)
    CLEARANCE_CAP,
    DEFAULT_INSTRUMENTS,
    FOCUS_ROUNDS,
    FOCUS_SEEDS,
    FOCUS_SIGMAS,
    LIMITS,
    WEIGHTS,
    ReachParams,
)
from larynx_sim.models.planning.reach_target import ReachTarget
from larynx_sim.sim.coverage.ray_stage import cast_coverage
from larynx_sim.sim.coverage.run import protocol_description
from larynx_sim.sim.coverage.validity import VALID, Validity
from larynx_sim.sim.scene.builder import BuiltScene, SceneDescription, build, with_instrument
from larynx_sim.sim.scene.rays import EmbreeRayEngine, max_edge_lengths, visible_from

SAME_FACE = 1e-9  # [m] a scored face's centroid on the tissue face it was cropped from
MISS_SCALE = 50.0e-3  # [m] the miss distance's scale in the objective
_SEGMENT_SAMPLES = 13  # points along the beam axis for the miss distance

@dataclass
class Aim:
    """Where the beam axis of each configuration lands: face (-1: nothing within the
    laser range), spot [m], on the target, seen by the configuration's camera, miss
    distance [m], beam angle to the surface normal [rad], spot angle off the camera
    axis [rad]."""

    face: np.ndarray
    spot: np.ndarray
    on_target: np.ndarray
    seen: np.ndarray
    miss: np.ndarray
    beam_angle: np.ndarray
    off_centre: np.ndarray

    @property
    def eligible(self) -> np.ndarray:
        """(N,) bool: the spot is on the target and seen."""
        return self.on_target & self.seen


@dataclass
class BestConfiguration:
    """The best configuration found: q [SI], score and its terms (clearance [m],
    beam angle and off-centre angle [rad]), the spot [m] and its face (of the scored
    surface)."""

    q: np.ndarray
    score: float
    clearance: float
    beam_angle: float
    off_centre: float
    spot: np.ndarray
    face: int


@dataclass
class InstrumentReach:
    """One instrument's answer: fraction of the target area lased while seen (and
    lased at all), the best configuration (None: not reachable), configuration counts
    and timings [s]."""

    instrument: Instrument
    fraction_seen: float
    fraction_lased: float
    best: BestConfiguration | None
    counts: dict
    timings: dict = field(default_factory=dict)

    @property
    def reachable(self) -> bool:
        return self.best is not None


class BodyScene:
    """One instrument body's strict scene: built scene, validity test, the surface the
    rays meet (`surface`, `engine`; `scored_faces`: the surface face of each scored
    face), a model copy whose tissue geoms have a CLEARANCE_CAP margin (MuJoCo then
    reports the distance of near pairs), and the sampled configurations.

    The rays meet the whole tissue surface, not only its scored crop as in coverage:
    tissue outside the crop still blocks the beam and the camera's view. The scored
    faces are found on it by their centroids; where the crop is not a subset of the
    tissue's faces the scored surface stands alone (coverage's convention)."""

    def __init__(self, description: SceneDescription, params: ReachParams, progress=None):
        from larynx_sim.sim.coverage.sampler import sample_configurations

        start = time.perf_counter()
        self.built: BuiltScene = build(protocol_description(description, "strict"))
        self.validity = Validity.for_scene(self.built, "strict")
        self.surface, self.scored_faces = _ray_surface(self.built.anatomy)
        self.engine = self.validity.surface if self.surface is self.built.anatomy.tissue else \
            EmbreeRayEngine(self.surface)
        self.box = self.built.configurator.box
        self.free = np.flatnonzero(self.box.upper > self.box.lower)
        self._margin_model = copy.deepcopy(self.built.model)
        self._margin_model.geom_margin[self.built.configurator.is_tissue] = CLEARANCE_CAP
        self._margin_data = mujoco.MjData(self._margin_model)
        self.scene_s = time.perf_counter() - start
        start = time.perf_counter()
        self.samples = sample_configurations(self.built, params.configs, seed=params.seed, protocol="strict",
                                             progress=progress)
        self.sampling_s = time.perf_counter() - start

    def clearance(self, q: np.ndarray) -> np.ndarray:
        """(N,) distance [m] of the scope and instrument from the tissue hulls, at most
        CLEARANCE_CAP (negative: penetration)."""
        configurator, model, data = self.built.configurator, self._margin_model, self._margin_data
        out = np.full(len(q), CLEARANCE_CAP)
        for i, qpos in enumerate(configurator.qpos_many(q)):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            counted = configurator.counted_contacts(data)
            if len(counted):
                out[i] = min(CLEARANCE_CAP, float(data.contact.dist[counted].min()))
        return out


def _ray_surface(anatomy) -> tuple[TriangleMesh, np.ndarray]:
    """The surface the rays meet and the index in it of each scored face (BodyScene)."""
    scored, tissue = anatomy.scored, anatomy.tissue
    identity = np.arange(len(scored.faces))
    if tissue is scored:
        return scored, identity
    distance, index = cKDTree(tissue.vertices[tissue.faces].mean(axis=1)).query(
        scored.vertices[scored.faces].mean(axis=1))
    if distance.max() > SAME_FACE:
        return scored, identity
    return tissue, index.astype(np.int64)


class _TargetGeometry:
    """The target on the ray surface: face mask, areas [m^2], area, centroid and
    vertex trees, longest edge, unit normals, scored face of each surface face (-1)."""

    def __init__(self, target: ReachTarget, body: BodyScene):
        mesh = body.surface
        faces = body.scored_faces[target.faces]
        self.mask = np.zeros(len(mesh.faces), dtype=bool)
        self.mask[faces] = True
        self.scored_of = np.full(len(mesh.faces), -1, dtype=np.int64)
        self.scored_of[body.scored_faces] = np.arange(len(body.scored_faces))
        self.areas = mesh.face_areas
        self.area = float(self.areas[self.mask].sum())
        tri = mesh.vertices[mesh.faces[faces]]
        self.centroids = cKDTree(tri.mean(axis=1))
        self.vertices = cKDTree(tri.reshape(-1, 3))
        self.max_edge = float(max_edge_lengths(mesh)[faces].max())
        normals = np.cross(mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]],
                           mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]])
        self.normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)


def aim(body: BodyScene, geometry: _TargetGeometry, tips: np.ndarray, cameras: np.ndarray, axis: np.ndarray,
        laser_range: float) -> Aim:
    """The beam axes (tip frame `axis`) of tip poses (N, 4, 4) against the target, seen
    by camera poses (N, 4, 4)."""
    origins = tips[:, :3, 3]
    directions = np.einsum("nij,j->ni", tips[:, :3, :3], axis)
    hits = body.engine.first_hits(origins, directions, laser_range)
    hit = hits.face >= 0
    length = np.where(hit, hits.distance, laser_range)
    spot = np.where(hit[:, None], hits.point, origins + laser_range * directions)
    on_target = hit & geometry.mask[np.maximum(hits.face, 0)]
    # Miss: the target's distance from the axis up to its end (the hit or the range).
    t = np.linspace(0.0, 1.0, _SEGMENT_SAMPLES)
    points = origins[:, None, :] + (t[None, :, None] * length[:, None, None]) * directions[:, None, :]
    miss = geometry.centroids.query(points.reshape(-1, 3))[0].reshape(len(tips), -1).min(axis=1)
    miss = np.where(on_target, 0.0, miss)
    normal = geometry.normals[np.maximum(hits.face, 0)]
    cos_beam = np.abs(np.einsum("ij,ij->i", normal, directions))
    beam_angle = np.where(hit, np.arccos(np.clip(cos_beam, 0.0, 1.0)), math.pi / 2)
    seen, off_centre = _seen(body, cameras, spot, np.where(hit, hits.face, -1))
    return Aim(face=np.where(hit, hits.face, -1), spot=spot, on_target=on_target, seen=seen & hit, miss=miss,
               beam_angle=beam_angle, off_centre=off_centre)


def _seen(body: BodyScene, cameras: np.ndarray, points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) whether each camera (N, 4, 4) sees its point (sim.scene.rays.visible_from, one
    camera per point) and the point's angle off the camera axis [rad]."""
    endoscope = body.built.description.endoscope
    v = points - cameras[:, :3, 3]
    dist = np.linalg.norm(v, axis=1)
    cos_angle = np.einsum("ij,ij->i", v, cameras[:, :3, 2]) / np.where(dist > 0.0, dist, 1.0)
    off_centre = np.arccos(np.clip(cos_angle, -1.0, 1.0))
    seen = visible_from(body.engine, cameras[:, :3, 3], points, faces, cameras[:, :3, 2], endoscope.camera_fov,
                        endoscope.camera_near, endoscope.camera_far)
    return seen, off_centre


def score_terms(clearance: np.ndarray, beam_angle: np.ndarray, off_centre: np.ndarray,
                half_fov: float) -> np.ndarray:
    """(N,) weighted score in [0, 1] (module docstring)."""
    return (WEIGHTS["clearance"] * np.clip(clearance / CLEARANCE_CAP, 0.0, 1.0)
            + WEIGHTS["beam_incidence"] * np.cos(beam_angle)
            + WEIGHTS["centring"] * np.clip(1.0 - off_centre / half_fov, 0.0, 1.0))


class _Pool:
    """The growing set of valid configurations of one instrument, with their aims."""

    def __init__(self, q: np.ndarray, tips: np.ndarray, cameras: np.ndarray, aims: Aim):
        self.q, self.tips, self.cameras, self.aims = q, tips, cameras, aims

    def normalized(self, box) -> np.ndarray:
        """(N, 6) q in the normalised box (fixed components 0)."""
        span = box.upper - box.lower
        return np.divide(self.q - box.lower, span, out=np.zeros_like(self.q), where=span > 0)

    def add(self, q: np.ndarray, tips: np.ndarray, cameras: np.ndarray, aims: Aim) -> None:
        self.q = np.concatenate([self.q, q])
        self.tips = np.concatenate([self.tips, tips])
        self.cameras = np.concatenate([self.cameras, cameras])
        self.aims = Aim(*(np.concatenate([getattr(self.aims, f), getattr(aims, f)])
                          for f in Aim.__dataclass_fields__))

    def cost(self) -> np.ndarray:
        """Lower is nearer: the miss [m], and 1 mm more where the spot is on the target
        but hidden."""
        a = self.aims
        return a.miss + 1e-3 * (a.on_target & ~a.seen)


def _spread(u: np.ndarray, order: np.ndarray, count: int, separation: float) -> np.ndarray:
    """Up to `count` of the rows of `u` taken in `order`, none within `separation`
    (normalised box) of one taken before."""
    chosen: list[int] = []
    for i in order:
        if all(np.linalg.norm(u[i] - u[j]) >= separation for j in chosen):
            chosen.append(int(i))
            if len(chosen) == count:
                break
    return np.array(chosen, dtype=int)


def _focus(body: BodyScene, geometry: _TargetGeometry, pool: _Pool, axis: np.ndarray, params: ReachParams,
           rng: np.random.Generator) -> int:
    """The focus rounds (module docstring); returns the configurations added."""
    draws = max(1, params.configs // (FOCUS_ROUNDS * FOCUS_SEEDS))
    added = 0
    for sigma in FOCUS_SIGMAS:
        u_pool = pool.normalized(body.box)
        cost = pool.cost()
        seeds = _spread(u_pool, np.lexsort((np.arange(len(cost)), cost)), FOCUS_SEEDS, sigma)
        u = np.repeat(u_pool[seeds], draws, axis=0)
        noise = rng.standard_normal((len(u), len(body.free)))
        u[:, body.free] = np.clip(u[:, body.free] + sigma * noise, 0.0, 1.0)
        q = body.box.denormalize(u)
        reasons, poses = body.validity.reasons(q)
        ok = np.flatnonzero(reasons == VALID)
        if len(ok):
            tips, cameras = poses.tip[ok], poses.camera[ok]
            pool.add(q[ok], tips, cameras, aim(body, geometry, tips, cameras, axis, params.laser_range))
            added += len(ok)
    return added


def _objective(body: BodyScene, geometry: _TargetGeometry, axis: np.ndarray, params: ReachParams,
               half_fov: float, log: list):
    """f(u_free) of the refinement (module docstring); every eligible point it meets is
    appended to `log` as (score, q, clearance, its Aim)."""
    def f(u_free: np.ndarray) -> float:
        u = np.zeros(len(body.box.lower))
        u[body.free] = np.clip(u_free, 0.0, 1.0)
        q = body.box.denormalize(u)[None]
        reasons, poses = body.validity.reasons(q)
        a = aim(body, geometry, poses.tip, poses.camera, axis, params.laser_range)
        if reasons[0] != VALID:
            return 3.0 + min(float(a.miss[0]), MISS_SCALE) / MISS_SCALE
        if not a.eligible[0]:
            return 1.0 + min(float(a.miss[0]), MISS_SCALE) / MISS_SCALE
        clearance = body.clearance(q)
        score = float(score_terms(clearance, a.beam_angle, a.off_centre, half_fov)[0])
        log.append((score, q[0], float(clearance[0]), a))
        return -score
    return f


def _best(body: BodyScene, geometry: _TargetGeometry, pool: _Pool, axis: np.ndarray, params: ReachParams,
          half_fov: float) -> tuple[BestConfiguration | None, int]:
    """The best configuration: scored over the pool's eligible ones, then refined by
    Nelder-Mead from the best `starts` (or, none eligible, the nearest); returns it
    and the objective evaluations spent."""
    a = pool.aims
    eligible = np.flatnonzero(a.eligible)
    log: list = []
    if len(eligible):
        clearance = body.clearance(pool.q[eligible])
        scores = score_terms(clearance, a.beam_angle[eligible], a.off_centre[eligible], half_fov)
        for k, i in enumerate(eligible):
            sub = Aim(*(getattr(a, f)[i:i + 1] for f in Aim.__dataclass_fields__))
            log.append((float(scores[k]), pool.q[i], float(clearance[k]), sub))
        order = eligible[np.lexsort((eligible, -scores))]
    else:
        cost = pool.cost()
        order = np.lexsort((np.arange(len(cost)), cost))
    u_pool = pool.normalized(body.box)
    starts = _spread(u_pool, order, params.starts, FOCUS_SIGMAS[-1])
    f = _objective(body, geometry, axis, params, half_fov, log)
    evaluations = 0
    for i in starts:
        x0 = u_pool[i, body.free]
        simplex = np.vstack([x0] + [np.clip(x0 + FOCUS_SIGMAS[-1] * np.eye(len(x0))[k] * (1 if x0[k] < 0.5 else -1),
                                            0.0, 1.0) for k in range(len(x0))])
        result = minimize(f, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(x0),
                          options={"maxfev": params.evaluations, "initial_simplex": simplex,
                                   "xatol": 1e-4, "fatol": 1e-4})
        evaluations += int(result.nfev)
    if not log:
        return None, evaluations
    score, q, clearance, best_aim = max(log, key=lambda entry: entry[0])  # first of equal scores: deterministic
    return BestConfiguration(q=np.asarray(q, dtype=float), score=score, clearance=clearance,
                             beam_angle=float(best_aim.beam_angle[0]), off_centre=float(best_aim.off_centre[0]),
                             spot=best_aim.spot[0].copy(), face=int(geometry.scored_of[best_aim.face[0]])), \
        evaluations


def _fraction(body: BodyScene, geometry: _TargetGeometry, pool: _Pool, instrument: Instrument, cone: float,
              params: ReachParams, rng: np.random.Generator) -> tuple[float, float, int]:
    """Fractions of the target area lased while seen and lased at all, by the beam
    cones of the pool's configurations whose tip is within reach of the target; and
    how many those are."""
    near = geometry.vertices.query(pool.tips[:, :3, 3])[0] <= params.laser_range + geometry.max_edge
    idx = np.flatnonzero(near)
    if len(idx) == 0 or geometry.area == 0.0:
        return 0.0, 0.0, 0
    # Every face a ray meets within range is a candidate: coverage keeps the lab's rule
    # (all three vertices within 7 mm of the tip), under which a --laser-range-mm past
    # about 6 mm would let rays pass faces that reach farther.
    candidates = params.laser_range + float(max_edge_lengths(body.surface).max())
    stage = cast_coverage(body.engine, pool.tips[idx], pool.cameras[idx], params.rays, cone / 2.0,
                          params.laser_range, body.built.description.endoscope, rng,
                          candidate_radius=candidates,
                          beam_axis=parse_instrument(instrument).beam_axis)
    seen = float(geometry.areas[geometry.mask & (stage.seen_hits > 0)].sum()) / geometry.area
    lased = float(geometry.areas[geometry.mask & (stage.hits > 0)].sum()) / geometry.area
    return seen, lased, len(idx)


def _rng(params: ReachParams, instrument: Instrument, stream: int) -> np.random.Generator:
    """A generator of its own for each seed, instrument and stage."""
    return np.random.default_rng(np.random.SeedSequence([params.seed, stream, *instrument.name.encode()]))


def reach_instrument(body: BodyScene, target: ReachTarget, instrument: Instrument,
                     params: ReachParams) -> InstrumentReach:
    """The answer for one instrument on its body's scene (module docstring)."""
    start = time.perf_counter()
    geometry = _TargetGeometry(target, body)
    axis = instrument.beam_axis
    samples = body.samples
    pool = _Pool(samples.q, samples.tip_poses, samples.camera_poses,
                 aim(body, geometry, samples.tip_poses, samples.camera_poses, axis, params.laser_range))
    focused = _focus(body, geometry, pool, axis, params, _rng(params, instrument, 1))
    focus_s = time.perf_counter() - start
    start = time.perf_counter()
    half_fov = 0.5 * body.built.description.endoscope.camera_fov
    best, evaluations = _best(body, geometry, pool, axis, params, half_fov)
    if best is not None:  # the refined configuration counts towards the fraction too
        poses = body.validity.poses(best.q[None])
        pool.add(best.q[None], poses.tip, poses.camera, aim(body, geometry, poses.tip, poses.camera, axis,
                                                             params.laser_range))
    refine_s = time.perf_counter() - start
    start = time.perf_counter()
    cone = body.built.description.design.beam_cone(instrument.name)
    seen, lased, cast = _fraction(body, geometry, pool, instrument, cone, params, _rng(params, instrument, 2))
    counts = {"sampled": len(samples.q), "focused": focused, "near_target": cast,
              "aimed_on_target": int(np.count_nonzero(pool.aims.eligible)), "refine_evaluations": evaluations}
    timings = {"focus_s": focus_s, "refine_s": refine_s, "rays_s": time.perf_counter() - start}
    return InstrumentReach(instrument=instrument, fraction_seen=seen, fraction_lased=lased, best=best,
                           counts=counts, timings=timings)


@dataclass
class ReachPlan:
    """The answers, in the instruments' order, with the body scenes that made them
    (for the stills): body name -> BodyScene."""

    target: ReachTarget
    results: list[InstrumentReach]
    bodies: dict[str, BodyScene]


def plan_reach(description: SceneDescription, target: ReachTarget, instruments, params: ReachParams,
               progress=None) -> ReachPlan:
    """Answer `reach` for each of `instruments` (names or Instruments) on the anatomy
    of `description`; each body's scene is built and sampled once. progress(message)
    is told as each stage starts."""
    chosen = [parse_instrument(i) for i in instruments]
    if not chosen:
        raise ParameterError("reach needs at least one instrument")
    names = [i.name for i in chosen]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ParameterError(f"--instrument {twice} is given twice: each instrument once")
    bodies: dict[str, BodyScene] = {}
    results = []
    for instrument in chosen:
        if instrument.body not in bodies:
            if progress:
                progress(f"{instrument.body}: scene and {params.configs} configurations")
            bodies[instrument.body] = BodyScene(with_instrument(description, instrument.body), params)
        if progress:
            progress(f"{instrument.name}: aiming")
        results.append(reach_instrument(bodies[instrument.body], target, instrument, params))
    return ReachPlan(target=target, results=results, bodies=bodies)


def best_motor_turns(q: np.ndarray, design, box) -> dict:
    """The actuation unit's motor turns for q's instrument joints (models.sheath.actuation):
    bending from the tendon, rotation from the fiber roll, translation from the
    carriage advance, counted from its proximal stop taken at the box's shortest
    advance (3 mm of protrusion); `within_travel` says whether that advance fits the
    carriage's travel (17 mm; the box spans more). The endoscope's joints are the
    surgeon's hand, not motors."""
    from larynx_sim.models.endoscope.configuration_space import Q
    from larynx_sim.models.sheath.actuation import ActuationUnit

    unit = ActuationUnit(sheath=design.sheath)
    carriage = float(q[Q.FIBER_ADVANCE] - box.lower[Q.FIBER_ADVANCE])
    turns = unit.motor_turns(float(q[Q.TENDON]), 0.0, float(q[Q.FIBER_ROLL]))
    return {"translation": round(carriage / unit.lead, 6), "rotation": round(turns.rotation, 6),
            "bending": round(turns.bending, 6), "carriage_advance_mm": round(carriage * 1e3, 6),
            "travel_mm": round(unit.travel * 1e3, 6), "within_travel": bool(carriage <= unit.travel)}
