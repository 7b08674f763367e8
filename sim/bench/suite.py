"""Benchmarks: each figure is printed with the machine that measured it.

`larynx-sim bench` runs them all. Timings are medians over repeated runs, on one
thread (MuJoCo steps single-threaded).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import statistics
import sys
import time

import numpy as np

from larynx_sim.models.sheath.design import Design
from larynx_sim.sim.physics.sheath_sim import SheathSimulator


@dataclass(frozen=True)
class BenchResult:
    """One benchmark figure: median and 90th percentile [s] over `repeats` runs."""

    name: str
    median_s: float
    p90_s: float
    repeats: int
    target_s: float | None
    detail: str

    def as_dict(self) -> dict:
        return {"name": self.name, "median_s": self.median_s, "p90_s": self.p90_s,
                "repeats": self.repeats, "target_s": self.target_s, "detail": self.detail}


def _summary(name: str, times: list[float], target: float | None, detail: str) -> BenchResult:
    return BenchResult(name=name, median_s=statistics.median(times),
                       p90_s=float(np.percentile(times, 90)), repeats=len(times),
                       target_s=target, detail=detail)


def bench_settle(design: Design, repeats: int = 200, seed: int = 0) -> list[BenchResult]:
    """Time of one quasi-static settle of the sheath: from rest to a random tendon
    displacement (reset included), and from the previous equilibrium to a new one."""
    simulator = SheathSimulator(design)
    full = simulator.kinematics.tendon_full_closure
    rng = np.random.default_rng(seed)
    targets = rng.uniform(0.0, full, size=repeats)
    simulator.settle(float(targets[0]))  # warm-up
    cold, warm, steps = [], [], []
    for dl in targets:
        start = time.perf_counter()
        simulator.reset()
        steps.append(simulator.settle(float(dl)).steps)
        cold.append(time.perf_counter() - start)
    for dl in targets:
        start = time.perf_counter()
        simulator.settle(float(dl))
        warm.append(time.perf_counter() - start)
    detail = (f"n={design.sheath.n_notches} notches, random dl in [0, {full * 1e3:.3f}] mm, "
              f"median {int(statistics.median(steps))} steps of {simulator.model.opt.timestep * 1e3:g} ms")
    return [_summary("settle_from_rest", cold, 2e-3, detail),
            _summary("settle_from_previous", warm, 2e-3, detail)]


def bench_collision_query(anatomy: str = "phantom-1", repeats: int = 2000, seed: int = 0) -> list[BenchResult]:
    """Time of one configuration query (q -> joint positions, kinematics, collision
    check, tip and camera pose), paper design, uniform random q in the protocol box."""
    from larynx_sim.sim.scene.builder import SceneDescription, build

    built = build(SceneDescription(anatomy=anatomy, instrument="steerable"))
    configurator, data = built.configurator, built.new_data()
    rng = np.random.default_rng(seed)
    configs = configurator.box.denormalize(rng.random((repeats, 6)))
    times, collisions = [], 0
    for q in configs:
        start = time.perf_counter()
        collisions += configurator.query(data, q).collides
        times.append(time.perf_counter() - start)
    detail = (f"{anatomy}, steerable, {len(built.hulls.hulls)} tissue hulls, "
              f"{collisions / repeats:.0%} of random q collide")
    return [_summary("collision_query", times, 100e-6, detail)]


def _sampled(anatomy: str, instrument: str, configs: int, seed: int = 0):
    from larynx_sim.sim.coverage.sampler import sample_configurations
    from larynx_sim.sim.scene.builder import SceneDescription, build

    built = build(SceneDescription(anatomy=anatomy, instrument=instrument))
    return built, sample_configurations(built, configs, seed=seed)


def bench_ray_stage(anatomy: str = "phantom-1", configs: int = 500, repeats: int = 3,
                    seed: int = 0) -> list[BenchResult]:
    """Throughput of the coverage ray stage (laser shots + camera occlusion rays,
    1000 rays per configuration, the FP200ERT's 60 deg, 3 mm) next to raw Embree on the same rays:
    the two `scene.run` calls alone on pre-built float32 arrays."""
    from larynx_sim.sim.coverage.ray_stage import cast_coverage
    from larynx_sim.sim.coverage.run import CoverageParams
    from larynx_sim.sim.scene.rays import EmbreeRayEngine

    params = CoverageParams()
    built, samples = _sampled(anatomy, "steerable", configs, seed)
    engine = EmbreeRayEngine(built.anatomy.scored)
    endoscope = built.description.endoscope
    recorded = []  # the stage's Embree calls, to replay raw
    first_hits, first_faces = engine.first_hits_local, engine.first_faces_local

    def record_hits(o, d, r):
        recorded.append(("hits", np.ascontiguousarray(o, np.float32), np.asarray(d, np.float32),
                         np.full(len(o), r, np.float32)))
        return first_hits(o, d, r)

    def record_faces(o, d, r):
        recorded.append(("faces", np.ascontiguousarray(o, np.float32), np.asarray(d, np.float32),
                         np.asarray(r, np.float32)))
        return first_faces(o, d, r)

    def stage(record: bool = False):
        if record:
            engine.first_hits_local, engine.first_faces_local = record_hits, record_faces
        try:
            return cast_coverage(engine, samples.tip_poses, samples.camera_poses, params.rays,
                                 built.description.design.beam_cone("steerable") / 2.0, params.laser_range,
                                 endoscope,
                                 np.random.default_rng(seed))
        finally:
            engine.first_hits_local, engine.first_faces_local = first_hits, first_faces

    result = stage(record=True)
    stage_times, raw_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        stage()
        stage_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        for kind, o, d, r in recorded:
            engine._scene.run(o, d, dists=r, output=1 if kind == "hits" else None)
        raw_times.append(time.perf_counter() - start)
    rays = result.laser_rays + result.camera_rays
    stage_s, raw_s = statistics.median(stage_times), statistics.median(raw_times)
    detail = (f"{anatomy}, {configs} steerable configurations: {result.laser_rays} laser + "
              f"{result.camera_rays} camera rays; {rays / stage_s / 1e6:.2f} Mrays/s, raw Embree "
              f"{rays / raw_s / 1e6:.2f} Mrays/s: {raw_s / stage_s:.2f} of raw (target >= 0.7)")
    return [_summary("ray_stage_per_config", [t / configs for t in stage_times], None, detail),
            _summary("raw_embree_per_config", [t / configs for t in raw_times], None, detail)]


def bench_protocol(anatomy: str = "phantom-1", instrument: str = "steerable", configs: int = 10_000,
                   rays: int = 1_000, protocol: str = "paper", target_s: float | None = 15.0) -> list[BenchResult]:
    """Wall time of one full coverage run (scene with cached hulls and tissue volume, RRT
    sampling, laser pass, camera pass, strict visibility) in this process, one core."""
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, run_coverage
    from larynx_sim.sim.scene.builder import SceneDescription

    design = LAB_DESIGN if protocol == "paper" else Design()
    description = SceneDescription(anatomy=anatomy, instrument=instrument, design=design)
    job = CoverageJob(description, CoverageParams(protocol=protocol, configs=configs, rays=rays))
    run_coverage(CoverageJob(description, CoverageParams(protocol=protocol, configs=10, rays=10)))  # caches
    start = time.perf_counter()
    run = run_coverage(job)
    wall = time.perf_counter() - start
    t = run.timings
    target = f" (target <= {target_s:g} s)" if target_s else ""
    detail = (f"{anatomy}, {instrument}, --protocol {protocol}, {configs} configurations x {rays} rays: scene "
              f"{t['scene_s']:.2f} s, sampling {t['sampling_s']:.2f} s ({run.attempts} candidates), rays and camera "
              f"pass {t['rays_s']:.2f} s{target}")
    return [_summary(f"coverage_{protocol}", [wall], target_s, detail)]


def bench_table2(anatomy: str, workers: int = 2) -> list[BenchResult]:
    """Wall time of Table II on one larynx: both fibers, seeds 1-3, --protocol paper,
    10,000 x 1,000, on `workers` processes (hulls and tissue volume cached first)."""
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.sim.coverage.batch import run_coverage_batch, warm_hull_cache
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.scene.builder import SceneDescription

    jobs = [CoverageJob(SceneDescription(anatomy=anatomy, instrument=fiber, design=LAB_DESIGN),
                        CoverageParams(protocol="paper", seed=seed))
            for fiber in ("traditional", "steerable") for seed in (1, 2, 3)]
    warm_hull_cache(jobs)
    start = time.perf_counter()
    runs = run_coverage_batch(jobs, workers=workers)
    wall = time.perf_counter() - start
    areas: dict[str, list[float]] = {}
    for run in runs:
        areas.setdefault(run.job.description.instrument, []).append(_area(run))
    means = ", ".join(f"{fiber} {np.mean(a):.2f} +- {np.std(a, ddof=1):.2f} cm2" for fiber, a in areas.items())
    detail = f"{anatomy}: six runs (2 fibers x seeds 1-3) on {workers} workers: {means} (target <= 40 s)"
    return [_summary("table2_six_runs", [wall], 40.0, detail)]


def _area(run) -> float:
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    scored = load_scene_anatomy(run.job.description).scored
    return float(scored.face_areas[run.covered].sum() * 1e4)


def bench_render(anatomy: str = "phantom-1", frames: int = 60) -> list[BenchResult]:
    """Offscreen frame time at 640x480 for both cameras, beam on (sim.render.scene_renderer)."""
    from larynx_sim.sim.render.scene_renderer import CAMERAS, rendering_fps
    from larynx_sim.sim.scene.builder import SceneDescription, build

    built = build(SceneDescription(anatomy=anatomy, instrument="steerable"))
    results = []
    for camera in CAMERAS:
        fps = rendering_fps(built, 640, 480, frames=frames, camera=camera)
        results.append(_summary(f"render_{camera}_640x480", [1.0 / fps], None,
                                f"{anatomy}, {camera} camera, beam on: {fps:.1f} frames/s "
                                f"(pose, beam ray, draw, read-back; physics excluded)"))
    return results


@dataclass(frozen=True)
class ContactSweep:
    """Instrument-tissue contacts over a physics sweep: steps run, the deepest
    penetration [m] (positive), steps with one deeper than 0.2 mm / 0.5 mm, MuJoCo
    warnings, steps with a NaN and steps with any instrument-hull contact (touching
    or within the contact margin)."""

    steps: int
    deepest: float
    over_0_2mm: int
    over_0_5mm: int
    warnings: int
    nans: int
    touching: int = 0


def physics_contact_sweep(built, targets: int = 2000, hold_steps: int = 20, seed: int = 0,
                          start=None, model=None) -> ContactSweep:
    """Random fiber targets (tendon, roll, advance uniform in the box; the scope held at
    the start) through sim.physics.controller.Controller, each held `hold_steps` steps, with
    the deepest instrument-hull contact of every step (geometric overlap: a contact
    still inside the instrument's margin, at a positive distance, is no depth).
    start: the q [SI] the controller and the data start from (default the scene's).
    model: the model stepped (default the scene's; `exported_model` gives the one its
    scene.xml loads to, the model a user of that file steps)."""
    import mujoco

    from larynx_sim.sim.physics.controller import Controller

    controller = Controller(built)
    if model is not None:
        controller.model = model
    model = controller.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    mujoco.mj_forward(model, data)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]
    tissue = np.array([n.startswith("tissue/hull") for n in names])
    instrument = np.array([n.startswith("instrument/") for n in names])
    if start is not None:  # the instrument's joints where the kinematics put them at q
        data.qpos[:] = built.configurator.qpos(start)
        mujoco.mj_forward(model, data)
    start = np.asarray(built.start_configuration if start is None else start, dtype=float)
    box = built.configurator.box
    controller.reset(start)
    rng = np.random.default_rng(seed)
    deepest, over_02, over_05, steps, nans, touching = 0.0, 0, 0, 0, 0, 0
    for _ in range(targets):
        q = start.copy()
        q[3:] = box.lower[3:] + rng.random(3) * (box.upper[3:] - box.lower[3:])
        controller.set_target(q)
        for _ in range(hold_steps):
            controller.step(data, 1)
            steps += 1
            if not np.isfinite(data.qpos).all():
                nans += 1
                break
            n = data.ncon
            g1, g2, dist = data.contact.geom1[:n], data.contact.geom2[:n], data.contact.dist[:n]
            pair = (tissue[g1] & instrument[g2]) | (tissue[g2] & instrument[g1])
            depth = max(float(-dist[pair].min()), 0.0) if pair.any() else 0.0
            touching += bool(pair.any())
            deepest = max(deepest, depth)
            over_02 += depth > 0.2e-3
            over_05 += depth > 0.5e-3
    warnings = int(sum(w.number for w in data.warning))
    return ContactSweep(steps, deepest, over_02, over_05, warnings, nans, touching)


def exported_model(built):
    """The MjModel that the scene.xml `larynx-sim build` writes for `built` loads to: the
    scene written to a temporary folder (sim.scene.files.write_scene) and read back."""
    import tempfile

    import mujoco

    from larynx_sim.sim.scene.files import write_scene

    with tempfile.TemporaryDirectory(prefix="larynx-sim-exported-") as folder:
        path = write_scene(built.spec, f"{folder}/scene")
        return mujoco.MjModel.from_xml_path(str(path))


def _sweep_detail(what: str, targets: int, sweep: ContactSweep) -> str:
    return (f"{what}, {targets} random fiber targets x 20 steps: deepest instrument-hull contact "
            f"{sweep.deepest * 1e3:.3f} mm; steps deeper than 0.2 mm {sweep.over_0_2mm} of {sweep.steps}, "
            f"deeper than 0.5 mm {sweep.over_0_5mm}; MuJoCo warnings {sweep.warnings}; NaN steps {sweep.nans}; "
            f"steps with a contact {sweep.touching}")


def bench_physics(anatomy: str = "phantom-1", targets: int = 2000) -> list[BenchResult]:
    """Time and contact depth of the physics sweep (`physics_contact_sweep`), on the
    built scene and on the scene.xml it exports (600 targets: 12,000 steps)."""
    from larynx_sim.sim.scene.builder import SceneDescription, build

    built = build(SceneDescription(anatomy=anatomy, instrument="steerable"))
    start = time.perf_counter()
    sweep = physics_contact_sweep(built, targets)
    wall = time.perf_counter() - start
    exported = physics_contact_sweep(built, EXPORTED_TARGETS, model=exported_model(built))
    return [_summary("physics_sweep_per_step", [wall / max(sweep.steps, 1)], None,
                     _sweep_detail(f"{anatomy}, steerable", targets, sweep)),
            _summary("physics_exported_deepest", [exported.deepest], None,
                     _sweep_detail(f"{anatomy}, steerable, the exported scene.xml", EXPORTED_TARGETS, exported))]


EXPORTED_TARGETS = 600  # the sweep on the exported scene: 12,000 steps (issue 24)


def bench_sweep_figures(anatomy: str = "phantom-1") -> list[BenchResult]:
    """Design-study throughput (sim.bench.sweep.bench_sweep): jobs per minute on the process
    pool and on Dask, the Dask speedup from one to two workers, its overhead per job."""
    from larynx_sim.sim.bench.sweep import bench_sweep

    b = bench_sweep(anatomy)
    what = f"{anatomy}, {b.jobs} steerable jobs of {b.configs} x {b.rays}"
    results = [_summary(f"sweep_{kind}_{w}_workers_per_job", [seconds / b.jobs], None,
                        f"{what}: {b.jobs_per_minute(kind, w):.1f} jobs/min")
               for kind in ("pool", "dask") for w, seconds in getattr(b, f"{kind}_s").items()]
    results.append(_summary("sweep_dask_overhead_per_job", [max(b.dask_overhead_per_job_s, 0.0)], None,
                            f"{what}: Dask 1 worker against the process pool's 1; 2 Dask workers run "
                            f"{b.dask_speedup_2_vs_1:.2f}x the jobs per minute of 1 (goal >= 1.8x)"))
    return results


def shared_scan(name: str) -> str | None:
    """The shared scan `name` beside the working folder or this checkout (None if absent)."""
    from larynx_sim.models.study import default_shared_root

    root = default_shared_root()
    return str(root / name) if root is not None and (root / name).is_dir() else None


def bench_reach(anatomy: str, target_s: float = 30.0) -> list[BenchResult]:
    """Wall time of `larynx-sim reach`'s planning (sim.planning.reach.plan_reach: scene builds, the
    hulls from the disk cache, sampling, search, fraction; not the stills) for its three
    default instruments at the default settings, on a 2 mm target around the scored face
    nearest to the point 16 mm into the airway along the endoscope's axis (a point on
    the cropped surface)."""
    from larynx_sim.models.planning.reach_target import target_from_point
    from larynx_sim.sim.planning.reach import DEFAULT_INSTRUMENTS, ReachParams, plan_reach
    from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy

    description = SceneDescription(anatomy=anatomy)
    scene = load_scene_anatomy(description)
    centroids = scene.scored.vertices[scene.scored.faces].mean(axis=1)
    ahead = scene.entry_point + 16e-3 * scene.entry_direction
    point_mm = centroids[int(np.argmin(np.linalg.norm(centroids - ahead, axis=1)))] * 1e3
    target = target_from_point(scene.scored, point_mm, 2.0)
    start = time.perf_counter()
    plan = plan_reach(description, target, DEFAULT_INSTRUMENTS, ReachParams())
    wall = time.perf_counter() - start
    answers = ", ".join(f"{r.instrument.name} {'yes' if r.reachable else 'no'} {r.fraction_seen:.0%}"
                        for r in plan.results)
    detail = (f"{scene.name}, target {np.round(point_mm, 2).tolist()} mm r 2 mm, {ReachParams().configs} "
              f"configurations per body: {answers} (target <= {target_s:g} s)")
    return [_summary("reach_three_instruments", [wall], target_s, detail)]


def bench_report_page(opens: int = 5, fresh: int = 3) -> list[BenchResult]:
    """The design-review page of the README's main job (sim.bench.report): its first
    openings in `fresh` fresh headless Chromiums and later ones in one (target < 3 s),
    its size (budget 15 MB)."""
    from larynx_sim.sim.bench.report import OPEN_TARGET_S, PAGE_BUDGET_BYTES, bench_report

    b = bench_report(opens=opens, fresh=fresh)
    what = (f"README main job (phantom-1, phantom-2 x traditional, steerable, 10,000 x 1,000): report.html "
            f"{b.size / 1e6:.1f} MB (budget {PAGE_BUDGET_BYTES / 1e6:.0f} MB), written in {b.write_s:.2f} s, "
            f"{len(b.errors)} console errors")
    return [_summary("report_first_open", list(b.first_open_s), OPEN_TARGET_S,
                     f"{what}; each in a fresh headless Chromium (new profile)"),
            _summary("report_open", list(b.open_s), OPEN_TARGET_S, f"{what}; opened again in the same browser"),
            _summary("report_reference_3d_open", list(b.reference_open_s), None,
                     "the page's plotly.js and a 3D view of one triangle, opened in the same browser: the floor the "
                     "browser's WebGL start sets (software GL in headless Chromium)")]


def bench_ct_path(anatomy: str | None) -> list[BenchResult]:
    """`import-ct` on the shared CT (target <= 60 s) and `place` on what it wrote, or on
    `anatomy` where it is a folder (target <= 5 min), with 2 workers: the two steps from
    a scan to a coverage answer (sim.planning.placement)."""
    import tempfile

    from larynx_sim.models.anatomy.loader import load_anatomy
    from larynx_sim.models.ct.anatomy_folder import import_airway, write_anatomy_folder
    from larynx_sim.models.errors import LarynxSimError
    from larynx_sim.models.study import default_shared_root
    from larynx_sim.sim.planning.anatomy_pose import anatomy_axis
    from larynx_sim.sim.planning.placement import PlacementParams, place_endoscope

    results = []
    root = default_shared_root()
    ct = Path("/nonexistent") if root is None else root.parent / "ct" / "TCGA-BA-4074" / "ct.nrrd"
    with tempfile.TemporaryDirectory(prefix="larynx-sim-bench-ct-") as scratch:
        folder = Path(scratch)
        if ct.is_file():
            start = time.perf_counter()
            imported = import_airway(ct)
            write_anatomy_folder(folder, "TCGA-BA-4074", imported)
            wall = time.perf_counter() - start
            results.append(_summary("import_ct", [wall], 60.0, f"{ct}: {len(imported.wall.faces)} faces, "
                                    f"threshold {imported.source['threshold_hu']:g} HU"))
        target = Path(anatomy) if anatomy and Path(anatomy).is_dir() else folder if ct.is_file() else None
        if target is None:
            print("larynx-sim bench: place skipped: needs ../shared/data/ct or --anatomy FOLDER", file=sys.stderr)
            return results
        start = time.perf_counter()
        loaded = load_anatomy(str(target))
        axis, _ = anatomy_axis(loaded, target)
        try:
            result = place_endoscope(str(target), loaded, axis, PlacementParams(workers=2))
        except LarynxSimError as exc:  # TCGA-BA-4074 has no pose the protocol can sample from: time the answer
            wall = time.perf_counter() - start
            results.append(_summary("place", [wall], 300.0, f"{target.name}: no pose ({exc})"))
            return results
        wall = time.perf_counter() - start
        results.append(_summary("place", [wall], 300.0, f"{target.name}: {result.candidates} poses, "
                                f"{len(result.estimates)} coverage runs, steerable {result.confirmed_cm2:.2f} cm2 "
                                f"(hulls and volumes from the cache where they were there)"))
    return results


BENCHMARKS = ("settle", "collision", "rays", "protocol", "strict", "table2", "render", "physics", "sweep", "reach",
              "report", "convergence", "rays_per_config", "import_ct", "place")


def bench_convergence(anatomy: str = "phantom-1", configs: int = 10_000) -> list[BenchResult]:
    """sim.bench.convergence's four cells (larynx2_c2 from ../shared, or `anatomy` for it)."""
    from larynx_sim.sim.bench.convergence import CELLS, convergence_detail, convergence_row

    results = []
    for name, fiber in CELLS:
        where = real_anatomy(anatomy, name) if name == "larynx2_c2" else name
        if where is None:
            print(f"larynx-sim bench: convergence on {name} skipped: needs ../shared/data/larynx/{name}",
                  file=sys.stderr)
            continue
        row = convergence_row(where, fiber, configs)
        results.append(_summary(f"convergence_{name}_{fiber}", [row["wall_s"]], None, convergence_detail(row)))
    return results


def bench_rays_per_config(anatomy: str) -> list[BenchResult]:
    """1,000 against 4,000 rays per configuration, both fibers (sim.bench.convergence.rays_row)."""
    from larynx_sim.sim.bench.convergence import rays_row

    results = []
    for fiber in ("traditional", "steerable"):
        r = rays_row(anatomy, fiber)
        detail = (f"{anatomy}, {fiber}, paper, {r['configs']} configurations, seed 1: 1000 rays "
                  f"{r['area_1000_cm2']:.3f} cm2, 4000 rays {r['area_4000_cm2']:.3f} cm2 "
                  f"({r['difference_pct']:+.2f} %)")
        results.append(_summary(f"rays_per_config_{fiber}", [r["wall_s"]], None, detail))
    return results


def real_anatomy(anatomy: str, scan: str) -> str | None:
    """`anatomy` if it is not a built-in phantom, else the shared scan `scan` (None if absent)."""
    return anatomy if not anatomy.startswith("phantom-") else shared_scan(scan)


def table2_anatomy(anatomy: str) -> str | None:
    """Table II's larynx: `anatomy` if it is not a built-in phantom, else larynx2_c2 from
    the shared data beside the working folder or this checkout (None if absent)."""
    return real_anatomy(anatomy, "larynx2_c2")


def run_benchmarks(repeats: int = 200, only: tuple[str, ...] = BENCHMARKS,
                   anatomy: str = "phantom-1") -> list[BenchResult]:
    """The benchmarks named in `only`, paper design; `anatomy` for all but the settle."""
    results = []
    if "settle" in only:
        results += bench_settle(Design(), repeats=repeats)
    if "collision" in only:
        results += bench_collision_query(anatomy, repeats=10 * repeats)
    if "rays" in only:
        results += bench_ray_stage(anatomy)
    if "protocol" in only:
        results += bench_protocol(anatomy)
    if "strict" in only:
        results += bench_protocol(anatomy, protocol="strict", target_s=None)
    if "convergence" in only:
        results += bench_convergence(anatomy)
    for name, scan, bench in (("table2", "larynx2_c2", bench_table2), ("reach", "larynx3_c1", bench_reach),
                              ("rays_per_config", "larynx2_c2", bench_rays_per_config)):
        if name not in only:
            continue
        real = real_anatomy(anatomy, scan)
        if real is None:
            print(f"larynx-sim bench: {name} skipped: needs ../shared/data/larynx/{scan} or --anatomy",
                  file=sys.stderr)
        else:
            results += bench(real)
    if "physics" in only:
        results += bench_physics(anatomy)
    if "sweep" in only:
        results += bench_sweep_figures(anatomy)
    if "report" in only:
        from larynx_sim.sim.review.browser import find_chromium

        if find_chromium() is None:
            print("larynx-sim bench: report skipped: needs Chromium (Debian's `chromium`)", file=sys.stderr)
        else:
            results += bench_report_page()
    if "import_ct" in only or "place" in only:
        figures = bench_ct_path(None if anatomy.startswith("phantom-") else anatomy)
        results += [r for r in figures if r.name in only]
    if "render" in only:
        from larynx_sim.sim.render.coverage_picture import RenderError

        try:
            results += bench_render(anatomy)
        except RenderError as exc:
            print(f"larynx-sim bench: render skipped: {exc}", file=sys.stderr)
    return results
