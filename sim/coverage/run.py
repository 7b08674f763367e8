"""One coverage run: sample configurations, fire the laser from each, keep what the
camera sees (paper section IV; the lab framework in facts.md).

Two protocols share the flow and differ in how configurations are sampled and how the
camera decides (both check the endoscope and the instrument against the tissue):

- "paper": the lab framework's, which produced Table II. The lab's validity test
  (sim.coverage.validity: its surface points inside the tissue volume, guarded by the hulls),
  then a laser pass (reached faces) and a camera pass over the reached faces only
  (sim.coverage.camera_pass); coverage = reached and seen by some configuration's camera.
- "strict": this project's. No scope or instrument geom may touch a tissue hull, the
  tip must be 3-50 mm from the camera, and a hit counts only when the camera of the
  configuration that lases it sees it.

Both sample with the same plain RRT (sim.coverage.rrt).

Every run computes all three areas (laser-reached, paper, strict) from its own
configurations; the protocol picks the sampler and the headline.

`run_coverage(job)` is what a batch worker executes: it rebuilds the scene from the
job's description (hulls and tissue volume from the disk cache), so any
`concurrent.futures.Executor` (a process pool, or a Dask client's) can run it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
import time

import numpy as np

from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.run_limits import CONFIG_RAYS as _CONFIG_RAYS
from larynx_sim.models.run_limits import LIMITS, MAX_CHECKPOINTS, SEED_END
from larynx_sim.models.sheath.design import LASER_RANGE
from larynx_sim.sim.coverage.ray_stage import cast_coverage
from larynx_sim.sim.scene.builder import SceneDescription, build
from larynx_sim.sim.scene.rays import BACKENDS, make_ray_engine

CAMERA_CHECKS = ("rays", "render")  # occlusion rays; depth renders (slower, for validation)
PROTOCOLS = ("paper", "strict")


@dataclass(frozen=True)
class CoverageParams:
    """The protocol's knobs, SI: protocol, configurations, rays per configuration (laser
    shot and camera pass), beam divergence override (full cone angle [rad]; None: each
    fiber's own, models.sheath.design), laser range [m], seed, ray backend, camera check of
    the strict protocol, and configuration counts at which to report the areas too
    (convergence; each <= configs)."""

    protocol: str = "paper"
    configs: int = 10_000
    rays: int = 1_000
    divergence: float | None = None
    laser_range: float = LASER_RANGE
    seed: int = 0
    backend: str = "embree"
    camera_check: str = "rays"
    checkpoints: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ParameterError(f"--protocol {self.protocol!r} is not allowed: one of {', '.join(PROTOCOLS)}")
        for name, low in (("configs", 1), ("rays", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= LIMITS[name]:
                raise ParameterError(f"--{name} {value!r} is not allowed: must be an integer in "
                                     f"[{low}, {LIMITS[name]}]")
        if self.configs * self.rays > _CONFIG_RAYS:
            raise ParameterError(f"--configs {self.configs} x --rays {self.rays} is not allowed: at most "
                                 f"{_CONFIG_RAYS:.0e} rays per run")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < SEED_END:
            raise ParameterError(f"--seed {self.seed!r} is not allowed: must be an integer in [0, 2^32)")
        if self.divergence is not None and not (math.isfinite(self.divergence) and 0.0 < self.divergence < math.pi):
            raise ParameterError(f"--divergence-deg {math.degrees(self.divergence):g} is not allowed: "
                                 "must be in (0, 180)")
        if not (math.isfinite(self.laser_range) and 0.0 < self.laser_range <= 0.1):
            raise ParameterError(f"--laser-range-mm {self.laser_range * 1e3:g} is not allowed: must be in (0, 100]")
        if self.backend not in BACKENDS:
            raise ParameterError(f"--ray-backend {self.backend!r} is not allowed: one of {', '.join(BACKENDS)}")
        if self.camera_check not in CAMERA_CHECKS:
            raise ParameterError(f"--camera-check {self.camera_check!r} is not allowed: "
                                 f"one of {', '.join(CAMERA_CHECKS)}")
        if len(self.checkpoints) > MAX_CHECKPOINTS:  # issue 24: each keeps three per-face masks
            raise ParameterError(f"--checkpoints: {len(self.checkpoints)} counts are not allowed: at most "
                                 f"{MAX_CHECKPOINTS}")
        for n in self.checkpoints:
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= self.configs:
                raise ParameterError(f"--checkpoints {n!r} is not allowed: each must be an integer in "
                                     f"[1, --configs = {self.configs}]")


@dataclass(frozen=True)
class CoverageJob:
    """One anatomy with one fiber, and the protocol to run on it."""

    description: SceneDescription
    params: CoverageParams = field(default_factory=CoverageParams)

    def __post_init__(self) -> None:
        if self.params.divergence is not None:  # issue 24: the flag is refused where the design file's value is
            self.description.design.check_beam_cone(self.description.instrument, self.params.divergence)


@dataclass
class CoverageRun:
    """Per-face results on the scored surface: `hits` (laser rays that reached the face
    within range), `seen_hits` (of those, seen by the camera of the configuration
    that lased them: strict), `camera_seen` (bool: seen in the camera pass over the
    reached faces: paper); `first_reached` (configuration index at which each face
    was first reached, -1 never); `checkpoints`: configuration count -> the three
    masks of the first that many configurations; beam cone [rad]; timings [s]."""

    job: CoverageJob
    anatomy_name: str
    hits: np.ndarray
    seen_hits: np.ndarray
    camera_seen: np.ndarray
    q: np.ndarray
    attempts: int
    rejections: dict
    timings: dict
    beam_cone: float
    checkpoints: dict = field(default_factory=dict)

    @property
    def reached(self) -> np.ndarray:
        """(F,) bool: reached by the laser at least once."""
        return self.hits > 0

    @property
    def masks(self) -> dict[str, np.ndarray]:
        """The three coverage masks: laser-reached, paper (reached and seen in the
        camera pass), strict (seen while lased)."""
        return {"laser": self.reached, "paper": self.reached & self.camera_seen, "strict": self.seen_hits > 0}

    @property
    def covered(self) -> np.ndarray:
        """(F,) bool: covered under the run's protocol."""
        return self.masks[self.job.params.protocol]


def protocol_description(description: SceneDescription, protocol: str) -> SceneDescription:
    """The scene a protocol runs on: the paper's tendon axis reaches n h, as in the lab's
    code (past closure nothing moves); the strict one's stops at closure."""
    return replace(description, tendon_range="lab" if protocol == "paper" else "closure")


def _sample(built, params: CoverageParams, progress):
    """Configurations by the plain RRT with the protocol's validity test."""
    from larynx_sim.sim.coverage.sampler import sample_configurations

    return sample_configurations(built, params.configs, seed=params.seed, protocol=params.protocol,
                                 progress=progress)


def _camera_pass(built, reached: np.ndarray, cameras: np.ndarray, params: CoverageParams) -> np.ndarray:
    from larynx_sim.sim.coverage.camera_pass import camera_pass

    endoscope = built.description.endoscope
    return camera_pass(built.anatomy.scored, reached, cameras, params.rays, 0.5 * endoscope.camera_fov,
                       endoscope.camera_far, np.random.default_rng(np.random.SeedSequence([params.seed, 2])),
                       params.backend)


def _rays(built, tips: np.ndarray, cameras: np.ndarray, params: CoverageParams, half_angle: float):
    """Laser pass (with the strict camera check) and the paper camera pass."""
    scored = built.anatomy.scored
    endoscope = built.description.endoscope
    engine = make_ray_engine(scored, params.backend)
    check = None
    if params.camera_check == "render":
        from larynx_sim.sim.coverage.depth_check import DepthCameraCheck

        check = DepthCameraCheck(scored, cameras, endoscope)
    try:
        stage = cast_coverage(engine, tips, cameras, params.rays, half_angle, params.laser_range, endoscope,
                              np.random.default_rng(np.random.SeedSequence([params.seed, 1])), camera_check=check,
                              beam_axis=parse_instrument(built.description.instrument).beam_axis)
    finally:
        if check is not None:
            check.close()
    return stage, _camera_pass(built, stage.hits > 0, cameras, params)


def run_coverage(job: CoverageJob, progress=None) -> CoverageRun:
    """Sample `configs` valid configurations by the job's protocol, cast `rays` laser
    rays from each tip and the camera pass, and return the per-face results."""
    params = job.params
    start = time.perf_counter()
    built = build(protocol_description(job.description, params.protocol))
    scene_s = time.perf_counter() - start
    start = time.perf_counter()
    samples = _sample(built, params, progress)
    sample_s = time.perf_counter() - start

    design = job.description.design
    cone = params.divergence if params.divergence is not None else design.beam_cone(job.description.instrument)
    start = time.perf_counter()
    stage, seen = _rays(built, samples.tip_poses, samples.camera_poses, params, cone / 2.0)
    rays_s = time.perf_counter() - start
    # The first n configurations of this run are those a run of n would sample, and the
    # rays come in configuration order from one stream: the areas at n are that run's.
    checkpoints = {}
    for n in sorted(set(params.checkpoints) - {params.configs}):
        reached = (stage.first_reached >= 0) & (stage.first_reached < n)
        seen_n = _camera_pass(built, reached, samples.camera_poses[:n], params)
        checkpoints[n] = {"laser": reached, "paper": reached & seen_n,
                          "strict": (stage.first_seen >= 0) & (stage.first_seen < n)}
    return CoverageRun(job=job, anatomy_name=built.anatomy.name, hits=stage.hits, seen_hits=stage.seen_hits,
                       camera_seen=seen, q=samples.q, attempts=samples.attempts, rejections=dict(samples.rejections),
                       timings={"scene_s": scene_s, "sampling_s": sample_s, "rays_s": rays_s}, beam_cone=cone,
                       checkpoints=checkpoints)
