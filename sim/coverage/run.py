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

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
import math
import time

import numpy as np

from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.run_limits import CONFIG_RAYS as _CONFIG_RAYS
from larynx_sim.models.run_limits import LIMITS, MAX_CHECKPOINTS, SEED_END
from larynx_sim.models.sheath.design import LASER_RANGE
from larynx_sim.sim.coverage.ray_stage import LaserPass
from larynx_sim.sim.scene.builder import SceneDescription, build
from larynx_sim.sim.scene.rays import BACKENDS, make_ray_engine

CAMERA_CHECKS = ("rays", "render")  # occlusion rays; depth renders (slower, for validation)
FIRST_STAGE = 5_000  # configurations of a converging run's first stage; it doubles from there
LASER_STEP = 1_024  # configurations sampled between hand-overs to the laser thread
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
    until_converged_pct: float | None = None  # grow until converged within this % (configs: the cap)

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
        pct = self.until_converged_pct
        if pct is not None:
            if isinstance(pct, bool) or not isinstance(pct, (int, float)) or not 0.1 <= pct <= 50.0:
                raise ParameterError(f"--until-converged {pct!r} is not allowed: a percentage in [0.1, 50]")
            if self.checkpoints:
                raise ParameterError("--checkpoints is not allowed with --until-converged: the run reports the area "
                                     "at every doubling itself")
            if self.configs < 2 * FIRST_STAGE:
                raise ParameterError(f"--configs {self.configs} is not allowed with --until-converged: the cap must "
                                     f"be at least {2 * FIRST_STAGE} (the run doubles from {FIRST_STAGE})")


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
    reached faces: paper); `configs_reached` and `configs_seen` (configurations whose
    laser reached the face, and whose camera saw it lased: the incidence counts);
    `checkpoints`: configuration count -> the three masks of the first that many
    configurations; beam cone [rad]; timings [s]."""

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
    configs_reached: np.ndarray | None = None
    configs_seen: np.ndarray | None = None
    prefix_counts: dict = field(default_factory=dict)  # n < configs -> (configs_reached, configs_seen) of the first n
    growth: dict | None = None  # a converging run's stages and why it stopped (run_until_converged)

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

    @property
    def incidences(self) -> dict[str, np.ndarray]:
        """Per measure, (F,) the configurations that reached each face and counted: laser
        (reached), paper (reached, where the camera pass saw the face), strict (seen by
        the camera of the configuration lasing it). Face f is covered iff its count > 0."""
        return {"laser": self.configs_reached, "paper": np.where(self.camera_seen, self.configs_reached, 0),
                "strict": self.configs_seen}

    @property
    def incidence(self) -> np.ndarray:
        """(F,) the run's protocol's incidence counts (`incidences`)."""
        return self.incidences[self.job.params.protocol]

    def incidence_at(self) -> dict[int, np.ndarray]:
        """Configuration count -> the protocol's incidence counts over that many first
        configurations, for the counts kept (`prefix_counts`) and the run's own. The paper
        protocol's judges every prefix by the run's camera pass (its camera pass over the
        prefix's cameras alone differs in a few faces, and the estimators' rates not at all)."""
        protocol = self.job.params.protocol
        counts = {**self.prefix_counts, len(self.q): (self.configs_reached, self.configs_seen)}
        pick = {"laser": lambda r, s: r, "paper": lambda r, s: np.where(self.camera_seen, r, 0),
                "strict": lambda r, s: s}[protocol]
        return {n: pick(*pair) for n, pair in sorted(counts.items())}


def protocol_description(description: SceneDescription, protocol: str) -> SceneDescription:
    """The scene a protocol runs on: the paper's tendon axis reaches n h, as in the lab's
    code (past closure nothing moves); the strict one's stops at closure."""
    return replace(description, tendon_range="lab" if protocol == "paper" else "closure")


def _camera_pass(built, reached: np.ndarray, cameras: np.ndarray, params: CoverageParams) -> np.ndarray:
    from larynx_sim.sim.coverage.camera_pass import camera_pass

    endoscope = built.description.endoscope
    return camera_pass(built.anatomy.scored, reached, cameras, params.rays, 0.5 * endoscope.camera_fov,
                       endoscope.camera_far, np.random.default_rng(np.random.SeedSequence([params.seed, 2])),
                       params.backend)


class CoverageGrowth:
    """One coverage job, grown in steps: `grow(n)` samples the RRT on to n configurations
    (the same tree, the same random stream: sim.coverage.rrt.RRT), casts the new
    configurations' laser rays (sim.coverage.ray_stage.LaserPass) and runs the camera
    pass over them all, and returns the run of n configurations: the very run
    `run_coverage` gives with configs = n. Use as a context manager (a depth-render
    camera check holds a GL context). marks: the configuration counts at which to keep
    the incidence counts (the estimators' prefixes of every count it will grow to)."""

    def __init__(self, job: CoverageJob, progress=None, marks=()):
        from larynx_sim.sim.coverage.rrt import RRT, normalized_start
        from larynx_sim.sim.coverage.validity import Validity

        self.job, params = job, job.params
        start = time.perf_counter()
        self.built = build(protocol_description(job.description, params.protocol))
        self.timings = {"scene_s": time.perf_counter() - start, "sampling_s": 0.0, "rays_s": 0.0}
        box = self.built.configurator.box
        self.rrt = RRT(Validity.for_scene(self.built, params.protocol), box,
                       normalized_start(box, self.built.start_configuration), params.seed, progress=progress)
        design = job.description.design
        self.cone = params.divergence if params.divergence is not None else design.beam_cone(job.description.instrument)
        scored, endoscope = self.built.anatomy.scored, self.built.description.endoscope
        self._check = None
        if params.camera_check == "render":
            from larynx_sim.sim.coverage.depth_check import DepthCameraCheck

            self._check = DepthCameraCheck(scored, np.zeros((0, 4, 4)), endoscope)
        self._sent = 0  # configurations handed to the laser pass
        self.laser = LaserPass(make_ray_engine(scored, params.backend), params.rays, self.cone / 2.0,
                               params.laser_range, endoscope,
                               np.random.default_rng(np.random.SeedSequence([params.seed, 1])),
                               camera_check=self._check,
                               beam_axis=parse_instrument(job.description.instrument).beam_axis, marks=marks)

    def __enter__(self) -> CoverageGrowth:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._check is not None:
            self._check.close()
            self._check = None

    def _sample_and_cast(self, configs: int) -> None:
        """Grow the tree to `configs` in steps of LASER_STEP configurations and cast each
        step's laser rays on a second thread while the tree grows on (Embree and numpy
        release the GIL): the rays are the same in any steps (the prefix property), only
        earlier. With a depth-render camera check, whose GL context belongs to this
        thread, the rays are cast here after each step."""
        budget = 100 * configs  # the one-step run's: growing in steps gives up where it would
        start, sampling = time.perf_counter(), 0.0
        laser = ThreadPoolExecutor(max_workers=1, thread_name_prefix="laser")
        try:
            cast = []
            while self.rrt.accepted < configs:
                t = time.perf_counter()
                self.rrt.extend(min(configs, self.rrt.accepted + LASER_STEP), budget)
                sampling += time.perf_counter() - t
                new = slice(self._sent, self.rrt.accepted)
                tips, cameras = self.rrt.tips[new].copy(), self.rrt.cameras[new].copy()
                self._sent = self.rrt.accepted
                if self._check is None:
                    cast.append(laser.submit(self.laser.cast, tips, cameras))
                else:
                    self._check.camera_poses = self.rrt.cameras[:self.rrt.accepted].copy()
                    self.laser.cast(tips, cameras)
            for done in cast:
                done.result()
        finally:  # an interrupt or a failure does not wait for the steps still queued
            laser.shutdown(wait=True, cancel_futures=True)
        self.timings["sampling_s"] += sampling
        self.timings["rays_s"] += time.perf_counter() - start - sampling  # the laser's time not overlapped

    def grow(self, configs: int, checkpoints: tuple[int, ...] = ()) -> CoverageRun:
        """The run of `configs` configurations (>= those grown so far), with the areas of
        its first n configurations for each n of `checkpoints`."""
        if configs < self.laser.configs:
            raise ParameterError(f"a run cannot shrink: {configs} configurations after {self.laser.configs}")
        params = self.job.params
        self._sample_and_cast(configs)
        start = time.perf_counter()
        samples = self.rrt.samples(configs)
        stage = self.laser.result()
        seen = _camera_pass(self.built, stage.hits > 0, samples.camera_poses, params)
        # The first n configurations of this run are those a run of n would sample, and the
        # rays come in configuration order from one stream: the areas at n are that run's.
        marks = {}
        for n in sorted(set(checkpoints) - {configs}):
            reached = (stage.first_reached >= 0) & (stage.first_reached < n)
            seen_n = _camera_pass(self.built, reached, samples.camera_poses[:n], params)
            marks[n] = {"laser": reached, "paper": reached & seen_n,
                        "strict": (stage.first_seen >= 0) & (stage.first_seen < n)}
        self.timings["rays_s"] += time.perf_counter() - start
        return CoverageRun(job=self.job, anatomy_name=self.built.anatomy.name, hits=stage.hits,
                           seen_hits=stage.seen_hits, camera_seen=seen, q=samples.q, attempts=samples.attempts,
                           rejections=dict(samples.rejections), timings=dict(self.timings), beam_cone=self.cone,
                           checkpoints=marks, configs_reached=stage.configs_reached,
                           configs_seen=stage.configs_seen,
                           prefix_counts={n: c for n, c in self.laser.prefix_counts.items() if n in prefixes(configs)})


def prefixes(configs: int) -> tuple[int, ...]:
    """The earlier counts of a run of `configs` whose incidence the estimators use:
    configs / 8, / 4 and / 2 (analysis.coverage_estimate.discovery_extrapolation)."""
    return tuple(sorted({configs // k for k in (8, 4, 2)} - {0}))


def run_coverage(job: CoverageJob, progress=None) -> CoverageRun:
    """Sample `configs` valid configurations by the job's protocol, cast `rays` laser
    rays from each tip and the camera pass, and return the per-face results (with
    `until_converged_pct`, grow until converged: `run_until_converged`)."""
    if job.params.until_converged_pct is not None:
        return run_until_converged(job, progress)
    with CoverageGrowth(job, progress, marks=prefixes(job.params.configs)) as growth:
        return growth.grow(job.params.configs, job.params.checkpoints)


def stages(cap: int) -> list[int]:
    """The configuration counts a converging run stops at to decide: FIRST_STAGE,
    doubling, and the cap last."""
    out = [FIRST_STAGE]
    while out[-1] * 2 < cap:
        out.append(out[-1] * 2)
    return out + [cap]


def run_until_converged(job: CoverageJob, progress=None) -> CoverageRun:
    """Grow the job's run by doublings until two things hold at a stage n: the area not
    yet found (analysis.coverage_estimate.discovery_extrapolation) is under
    `until_converged_pct` % of the estimated asymptote, and the last doubling (n/2 to n)
    added under that % of the area; or until `configs`, the cap. Every stage is a run
    of that many configurations (the prefix property), and the run returned is the
    last, with `growth`: its stages and why it stopped."""
    from larynx_sim.analysis.coverage_estimate import discovery_extrapolation
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    params = job.params
    pct, plan = params.until_converged_pct, stages(params.configs)
    areas = load_scene_anatomy(job.description).scored.face_areas * 1e4  # cm2
    log, previous, reason = [], None, "cap"
    with CoverageGrowth(job, progress, marks={n for stage in plan for n in prefixes(stage)}) as growth:
        for n in plan:
            run = growth.grow(n)
            counts = run.incidence_at()
            area = float(areas[counts[n] > 0].sum())
            extrapolation = discovery_extrapolation(areas, counts)
            undetected = None if extrapolation is None else extrapolation.undetected
            entry = {"configs": n, "area_cm2": round(area, 6),
                     "last_doubling_pct": None if previous is None or area <= 0.0  # nothing reached yet
                     else round(100 * (area - previous) / area, 4),
                     "undetected_pct": None if undetected is None else round(100 * undetected / (area + undetected),
                                                                             4)}
            log.append(entry)
            previous = area
            if (entry["last_doubling_pct"] is not None and entry["last_doubling_pct"] < pct
                    and entry["undetected_pct"] is not None and entry["undetected_pct"] < pct):
                reason = "converged"
                break
    run.growth = {"target_pct": pct, "configs": len(run.q), "stopped": reason, "stages": log}
    return run
