"""One coverage run: sample configurations, fire the laser from each, keep what the
camera sees (paper section IV, lab protocol in facts.md).

`run_coverage(job)` is what a batch worker executes: it rebuilds the scene from the
job's description (hulls from the disk cache), so any `concurrent.futures.Executor`
(a process pool, or a Ray or Dask client's executor) can run it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time

import numpy as np

from models.errors import ParameterError
from sim.ray_stage import cast_coverage
from sim.rays import BACKENDS, make_ray_engine
from sim.scene_builder import SceneDescription, build

CAMERA_CHECKS = ("rays", "render")  # occlusion rays; depth renders (slower, for validation)


@dataclass(frozen=True)
class CoverageParams:
    """The protocol's knobs, SI: configurations, rays per configuration, beam
    divergence (full cone angle) [rad], laser range [m], seed, ray backend, camera check."""

    configs: int = 10_000
    rays: int = 1_000
    divergence: float = math.radians(40.0)
    laser_range: float = 3e-3
    seed: int = 0
    backend: str = "embree"
    camera_check: str = "rays"

    def __post_init__(self) -> None:
        for name, low in (("configs", 1), ("rays", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ParameterError(f"--{name} {value!r} is not allowed: must be an integer >= {low}")
        if not (math.isfinite(self.divergence) and 0.0 < self.divergence < math.pi):
            raise ParameterError(f"--divergence-deg {math.degrees(self.divergence):g} is not allowed: "
                                 "must be in (0, 180)")
        if not (math.isfinite(self.laser_range) and self.laser_range > 0.0):
            raise ParameterError(f"--laser-range-mm {self.laser_range * 1e3:g} is not allowed: must be > 0")
        if self.backend not in BACKENDS:
            raise ParameterError(f"ray backend {self.backend!r} is not allowed: one of {', '.join(BACKENDS)}")
        if self.camera_check not in CAMERA_CHECKS:
            raise ParameterError(f"--camera-check {self.camera_check!r} is not allowed: "
                                 f"one of {', '.join(CAMERA_CHECKS)}")


@dataclass(frozen=True)
class CoverageJob:
    """One anatomy with one fiber, and the protocol to run on it."""

    description: SceneDescription
    params: CoverageParams = field(default_factory=CoverageParams)


@dataclass
class CoverageRun:
    """Per-face results on the scored surface: `hits` (laser rays that reached the face
    within range) and `seen_hits` (of those, seen by the camera); timings [s]."""

    job: CoverageJob
    anatomy_name: str
    hits: np.ndarray
    seen_hits: np.ndarray
    q: np.ndarray
    rejections: dict
    timings: dict

    @property
    def covered(self) -> np.ndarray:
        """(F,) bool: reached and seen at least once."""
        return self.seen_hits > 0


def run_coverage(job: CoverageJob, progress=None) -> CoverageRun:
    """Sample `configs` valid configurations, cast `rays` laser rays from each tip, and
    count per scored face the hits within range and the hits the camera sees."""
    from sim.sampler import sample_configurations

    params = job.params
    start = time.perf_counter()
    built = build(job.description)
    scene_s = time.perf_counter() - start
    start = time.perf_counter()
    samples = sample_configurations(built, params.configs, seed=params.seed, progress=progress)
    sample_s = time.perf_counter() - start

    start = time.perf_counter()
    engine = make_ray_engine(built.anatomy.scored, params.backend)
    rng = np.random.default_rng(np.random.SeedSequence([params.seed, 1]))
    endoscope = job.description.endoscope
    check = None
    if params.camera_check == "render":
        from sim.depth_check import DepthCameraCheck

        check = DepthCameraCheck(built.anatomy.scored, samples.camera_poses, endoscope)
    try:
        stage = cast_coverage(engine, samples.tip_poses, samples.camera_poses, params.rays,
                              params.divergence / 2.0, params.laser_range, endoscope, rng, camera_check=check)
    finally:
        if check is not None:
            check.close()
    hits, seen_hits = stage.hits, stage.seen_hits
    rays_s = time.perf_counter() - start
    return CoverageRun(job=job, anatomy_name=built.anatomy.name, hits=hits, seen_hits=seen_hits, q=samples.q,
                       rejections=dict(samples.rejections),
                       timings={"scene_s": scene_s, "sampling_s": sample_s, "rays_s": rays_s})
