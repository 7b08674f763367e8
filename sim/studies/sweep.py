"""Design studies: every (design, anatomy, fiber, seed) of a study file as one coverage
job, on a local process pool or a Dask cluster, resumable (`larynx-sim sweep`).

    result = run_sweep(load_study("study.toml"), "results/sweep", workers=2)

Feasibility: each design point is assessed first (models.sheath.feasibility.assess); an
infeasible one is not simulated, it appears in sweep.json and sweep.csv with its reasons.

Executors (`open_executor`): one worker and no scheduler run the jobs in this process;
more workers a spawned process pool (sim.coverage.batch's: workers ignore Ctrl-C and end with
their parent); a scheduler address `tcp://host:port` a `distributed.Client` and its
`get_executor()`. Workers rebuild each scene from the job's description. Hulls and
tissue volumes are made once per anatomy in this process first (sim.coverage.batch.warm_hull_cache)
and reach the workers through the disk cache ($LARYNX_SIM_CACHE) only: nothing else is
sent. Workers on other machines need that folder shared, or each computes them itself
(minutes per anatomy, the same result).

Store and folder: DIR/jobs/<key>.json is one finished job (its run record and, beside
it under "map", the scored surface's reached and covered faces as packed bits:
`face_map`), written atomically the moment it comes back; key = SHA-256 of the job's full
description (`job_description`: design tables, anatomy, fiber, scene, protocol,
configs, rays, seed, larynx-sim and MuJoCo versions). A sweep makes DIR an output
folder (absent, empty or an earlier larynx-sim output; a folder of the user's own is
refused) and fills DIR/jobs as jobs finish, so Ctrl-C, a failed job or a killed process
leaves the finished ones. When all are done, DIR is replaced whole (models.files.atomic_files
.staged_folder) by a folder with this study's jobs, sweep.json, sweep.csv and the plots:
everything else in DIR goes. Without `resume` every job is computed again; with it DIR
must hold jobs/ (an earlier sweep, finished or not) and the jobs found there are read,
not run. The key does not see the contents of an anatomy file or a code change without
a version bump: give such a sweep a new DIR.

Outputs: `objective` is the protocol's covered area [cm2] ("area_cm2"), or where the
study names target regions their sum ("target_cm2", regions the anatomy lacks count
0). The plots (analysis.sweep_plots): `coverage_vs_<key>.png` (per swept key, mean over anatomies and seeds,
error bars their standard deviation) and `pareto_<fiber slug>.png` (mean objective against
the mechanical cost: tendon force at closure [N], feasibility's tendon_force_n; lower is
better; dominated designs grey). The same study and seeds give the same sweep.json
byte for byte, keys ending in _s (timings) aside.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from contextlib import contextmanager
import dataclasses
from dataclasses import dataclass, field
import hashlib
import json
import math
import os
from pathlib import Path
import re
import shutil
import time

import numpy as np

from larynx_sim.analysis.coverage_map import JOBS, coverage_areas, face_map, write_coverage_csv
from larynx_sim.analysis.coverage_report import MEASURES, run_record, summarize
from larynx_sim.analysis.seed_statistics import paired_difference
from larynx_sim.analysis.sweep_plots import write_plots
from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import InternalError, LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_text, check_output_folder, staged_folder
from larynx_sim.models.files.input_files import RESULT_LIMIT, read_text
from larynx_sim.models.run_limits import check_workers
from larynx_sim.sim.coverage.batch import process_pool, stop_pool, warm_hull_cache
from larynx_sim.sim.coverage.outputs import write_review_page
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, run_coverage
from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy
from larynx_sim.sim.studies.sweep_folder import (
    claim_folder,
    prepare_folder,
    study_record,
    sweep_lock,
    write_study_record,
)

DEFAULT_WORKERS = 2
CONNECT_TIMEOUT_S = 10.0  # to reach a Dask scheduler [s]
COST_KEY = "tendon_force_n"  # mechanical cost of the Pareto front (feasibility record), lower is better
_AREAS = ("area",) + MEASURES


@dataclass(frozen=True)
class SweepJob:
    """One job of a sweep: its key, design label, anatomy (as the study names it),
    fiber, seed, the coverage job and the description its key hashes."""

    key: str
    design: str
    anatomy: str
    fiber: str
    seed: int
    job: CoverageJob
    description: dict = field(compare=False, repr=False)


@dataclass(frozen=True)
class SweepPlan:
    """A study's feasibility per design label, anatomy names, and the jobs of the
    feasible designs in study order."""

    study: object
    feasibility: dict
    anatomy_names: dict
    jobs: tuple[SweepJob, ...]


@dataclass(frozen=True)
class SweepProgress:
    """Counts for a progress bar: jobs in all, finished (reused ones included), reused,
    running now, failed."""

    total: int
    done: int
    reused: int
    running: int
    failed: int


@dataclass(frozen=True)
class SweepResult:
    """sweep.json's document, the output folder and how many jobs ran or were reused."""

    document: dict
    out: Path
    computed: int
    reused: int
    report_failure: str | None = None  # why report.html is missing, where the page failed


def _code_versions() -> dict:
    from importlib.metadata import version

    from larynx_sim.models import __version__

    return {"larynx_sim": __version__, "mujoco": version("mujoco")}


def job_description(job: CoverageJob) -> dict:
    """Everything that makes a job's result: design in file units, the rest of the
    scene and the protocol parameters (SI), larynx-sim and MuJoCo versions."""
    scene = dataclasses.asdict(dataclasses.replace(job.description, design=None))
    return {"design": job.description.design.to_toml_tables(), "scene": scene,
            "params": dataclasses.asdict(job.params), "versions": _code_versions()}


def job_key(description: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of a job description."""
    text = json.dumps(description, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def study_job(study, design, anatomy: str, fiber: str, seed: int) -> CoverageJob:
    """The coverage job of one (design, anatomy, fiber, seed) under the study's protocol,
    configurations and rays."""
    return CoverageJob(SceneDescription(anatomy=str(anatomy), instrument=fiber, design=design),
                       CoverageParams(protocol=study.protocol, configs=study.configs, rays=study.rays, seed=int(seed)))


def plan_sweep(study) -> SweepPlan:
    """Assess every design point, load every anatomy (bad input fails here, before
    any work) and list the jobs of the feasible designs."""
    from larynx_sim.models.sheath.feasibility import assess

    labels = [point.label for point in study.designs]
    if len(set(labels)) != len(labels):
        twice = next(label for label in labels if labels.count(label) > 1)
        raise ParameterError(f"{study.source}: design label {twice!r} appears twice: labels must be unique")
    feasibility = {point.label: assess(point.design) for point in study.designs}
    names = {str(a): load_scene_anatomy(SceneDescription(anatomy=str(a))).name for a in study.anatomies}
    jobs = []
    for point in study.designs:
        if not feasibility[point.label].feasible:
            continue
        for anatomy in names:
            for fiber in study.fibers:
                for seed in study.seeds:
                    job = study_job(study, point.design, anatomy, fiber, seed)
                    description = job_description(job)
                    jobs.append(SweepJob(job_key(description), point.label, anatomy, fiber, int(seed), job,
                                         description))
    return SweepPlan(study, feasibility, names, tuple(jobs))


def run_mapped_job(job: CoverageJob) -> tuple[dict, dict]:
    """What a sweep's worker runs: one coverage run, returned as its run record (areas
    in cm2, per region) and its `face_map` (small: packed bits, no per-face arrays)."""
    run = run_coverage(job)
    anatomy = load_scene_anatomy(job.description)
    areas = {m: coverage_areas(anatomy.scored, mask, anatomy.scored_regions, anatomy.region_names)
             for m, mask in run.masks.items()}
    return run_record(run, areas), face_map(run.reached, run.covered)


def run_job(job: CoverageJob) -> dict:
    """One coverage run's record only (`run_mapped_job` without the map)."""
    return run_mapped_job(job)[0]


# --- the store -----------------------------------------------------------------------------------------------------

def entry_text(sweep_job: SweepJob, record: dict, entry_map: dict | None = None) -> str:
    """The text of DIR/jobs/<key>.json (its map, where given, under "map")."""
    entry = {"key": sweep_job.key, "job": sweep_job.description, "record": record}
    if entry_map is not None:
        entry["map"] = entry_map
    return json.dumps(entry, indent=1) + "\n"


def read_entry(folder: Path, sweep_job: SweepJob) -> tuple[dict, str] | None:
    """(record, text) of a stored job, None where its file is missing or is not this
    job's (it is then computed again). An entry without "map" (an earlier larynx-sim's)
    is kept: that job has no map on the page."""
    try:
        text = read_text(folder / f"{sweep_job.key}.json", "job record", limit=RESULT_LIMIT)
        entry = json.loads(text)
    except (LarynxSimError, ValueError, RecursionError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != sweep_job.key or not isinstance(entry.get("record"), dict):
        return None
    return entry["record"], text


# --- executors -----------------------------------------------------------------------------------------------------

def connect(address: str):
    """A `distributed.Client` of the scheduler at `address`; ParameterError (one line)
    where Dask is missing or no scheduler answers within CONNECT_TIMEOUT_S."""
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler needs Dask: pip install 'dask[distributed]'") from None
    if not address.strip():
        raise ParameterError("--scheduler '' is not allowed: give the address of a Dask scheduler, tcp://host:port")
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TypeError) as exc:
        raise ParameterError(f"--scheduler {address!r}: no Dask scheduler reached ({' '.join(str(exc).split())}); "
                             "give tcp://host:port of a running `dask scheduler`") from None


@contextmanager
def open_executor(scheduler: str | None = None, workers: int = DEFAULT_WORKERS):
    """Yield (executor, slots): (None, 1) for this process (one worker, no scheduler),
    a process pool of `workers`, or a Dask client's executor and its thread count."""
    if scheduler is not None:
        client = connect(scheduler)
        try:
            yield client.get_executor(pure=False), max(1, sum(client.nthreads().values()))
        finally:
            client.close()
        return
    if workers <= 1:
        yield None, 1
        return
    pool = process_pool(workers)
    try:
        yield pool, workers
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown()


def _compute_here(pending, finish, report) -> list:
    """Run `pending` in this process in order; failures (job, exception) are returned,
    Ctrl-C goes through (the finished jobs are stored)."""
    failures = []
    for sweep_job in pending:
        report(1, len(failures))
        try:
            result = run_mapped_job(sweep_job.job)
        except Exception as exc:
            failures.append((sweep_job, exc))
            continue
        finish(sweep_job, result)
    return failures


def _compute_on(executor: Executor, slots: int, pending, finish, report) -> list:
    """Run `pending` on `executor`, storing each job as it finishes; on Ctrl-C the
    jobs not finished are cancelled."""
    futures = {executor.submit(run_mapped_job, sweep_job.job): sweep_job for sweep_job in pending}
    order = {future: i for i, future in enumerate(futures)}
    waiting, failures = set(futures), []
    try:
        while waiting:
            report(min(len(waiting), slots), len(failures))
            finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=order.get):
                exc = future.exception()
                if exc is None:
                    finish(futures[future], future.result())
                else:
                    failures.append((futures[future], exc))
    except BaseException:
        for future in waiting:
            future.cancel()
        raise
    return failures


def _failed(failures: list, total: int, jobs: Path) -> Exception:
    """One error for the failed jobs: the first one's message, what is kept."""
    sweep_job, exc = failures[0]
    text = (f"{len(failures)} of {total} jobs failed; first: design {sweep_job.design}, {sweep_job.anatomy}, "
            f"{sweep_job.fiber}, seed {sweep_job.seed}: {type(exc).__name__}: {' '.join(str(exc).split())}; the "
            f"finished jobs are kept in {jobs}/ (--resume computes the rest)")
    return ParameterError(text) if isinstance(exc, LarynxSimError) else InternalError(text)


# --- the sweep -----------------------------------------------------------------------------------------------------

def run_sweep(study, out: str | os.PathLike, scheduler: str | None = None, workers: int = DEFAULT_WORKERS,
              resume: bool = False, on_progress: Callable[[SweepProgress], None] | None = None,
              report: bool = True, force: bool = False) -> SweepResult:
    """Run the study's feasible jobs not yet stored (all of them without `resume`),
    then write DIR whole (see the module doc; with `report`, report.html too) and
    return the result. DIR belongs to one study and one sweep at a time
    (sim.studies.sweep_folder): another study's folder is refused unless `force`."""
    started = time.perf_counter()
    out = check_output_folder(out)
    check_workers(workers, "workers =")
    plan = plan_sweep(study)
    unique = list({sj.key: sj for sj in plan.jobs}.values())
    with sweep_lock(out):
        created = claim_folder(out, study, {sj.key for sj in unique}, resume, force)
        stored: dict[str, tuple[dict, str]] = {}
        if resume:
            stored = {sj.key: entry for sj in unique if (entry := read_entry(out / JOBS, sj)) is not None}
        pending = [sj for sj in unique if sj.key not in stored]
        reused = len(stored)
        try:
            warm_hull_cache([sj.job for sj in pending])  # before DIR is touched: Ctrl-C here leaves it as it was
            with open_executor(scheduler, workers) as (executor, slots):
                folder = prepare_folder(out, study, force)

                def report_progress(running: int, failed: int) -> None:
                    if on_progress:
                        on_progress(SweepProgress(len(unique), len(stored), reused, running, failed))

                def finish(sweep_job: SweepJob, result: tuple[dict, dict]) -> None:
                    record, entry_map = result
                    text = entry_text(sweep_job, record, entry_map)
                    atomic_write_text(folder / f"{sweep_job.key}.json", text)
                    stored[sweep_job.key] = (record, text)

                failures = (_compute_here(pending, finish, report_progress) if executor is None
                            else _compute_on(executor, slots, pending, finish, report_progress))
                report_progress(0, len(failures))
        except BaseException:
            if created and not stored:  # a new folder and nothing finished: leave nothing behind
                shutil.rmtree(out, ignore_errors=True)
            raise
        if failures:
            raise _failed(failures, len(unique), folder)
        document, report_failure = write_sweep_folder(out, plan, stored, time.perf_counter() - started, report)
    return SweepResult(document, out, len(pending), reused, report_failure)


def write_sweep_folder(out: Path, plan: SweepPlan, stored: dict, elapsed_s: float,
                       report: bool = True) -> tuple[dict, str | None]:
    """Replace DIR whole with the study's jobs, sweep.json, sweep.csv, the plots and,
    with `report`, report.html (sim.review.page, in the staging folder like the rest; a page
    that fails costs nothing else). sweep.json's document, and why the page is missing
    (None where it was written or not asked for)."""
    records = {key: record for key, (record, _) in stored.items()}
    document = sweep_document(plan, records, elapsed_s)
    with staged_folder(out) as staging:
        write_study_record(staging, study_record(plan.study))
        (staging / JOBS).mkdir()
        for key, (_, text) in sorted(stored.items()):
            atomic_write_text(staging / JOBS / f"{key}.json", text)
        write_plots(staging, document)
        atomic_write_text(staging / "sweep.json", json.dumps(document, indent=2) + "\n")
        rows, columns = sweep_csv_rows(document)
        write_coverage_csv(staging / "sweep.csv", rows, columns)
        failure = write_review_page(staging) if report else None
    return document, failure


# --- the document --------------------------------------------------------------------------------------------------

def objective_key(study) -> str:
    """The coverage the plots and the Pareto front rank by (see the module doc)."""
    return "target_cm2" if tuple(study.target_regions or ()) else "area_cm2"


def with_target(record: dict, regions: Sequence[str]) -> dict:
    """The record with target_cm2: the sum of its protocol's area over `regions`."""
    if not regions:
        return record
    total = sum(record["regions"][r]["area_cm2"] for r in regions if r in record["regions"])
    return {**record, "target_cm2": round(total, 6)}


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    return round(float(arr.mean()), 6), round(float(arr.std(ddof=1)), 6) if len(arr) > 1 else 0.0


def _summary(plan: SweepPlan, jobs: list[dict], regions: Sequence[str]) -> list[dict]:
    """Per design, anatomy, fiber and region: mean and std over seeds (coverage_report)."""
    rows = []
    for label in plan.feasibility:
        mine = [j for j in jobs if j["design"] == label]
        for row in summarize(mine) if mine else []:
            row = {"design": label, **row}
            if regions and row["region"] is None:
                picked = [j["target_cm2"] for j in mine if (j["anatomy"], j["fiber"]) == (row["anatomy"], row["fiber"])]
                row["target_cm2_mean"], row["target_cm2_std"] = _mean_std(picked)
            rows.append(row)
    return rows


def _pareto(points: list[dict]) -> list[str]:
    """Labels of the points no other beats: cost no higher and coverage no lower, one
    of them strictly; by cost. Costs are compared to 1e-6 (the tendon force of designs
    with the same cut differs by round-off only)."""
    def key(p):
        return round(p["cost"], 6), p["mean"]

    def beaten(p):
        return any(key(q)[0] <= key(p)[0] and key(q)[1] >= key(p)[1] and key(q) != key(p) for q in points)

    return [p["design"] for p in sorted(points, key=lambda p: (p["cost"], -p["mean"])) if not beaten(p)]


def _per_design(plan: SweepPlan, jobs: list[dict], objective: str) -> dict:
    """Per fiber: each feasible design's objective over anatomies and seeds (mean,
    std), its paired difference from the study's baseline design over the same
    (anatomy, seed) runs (analysis.seed_statistics: resolved or not), its cost, and the
    Pareto front."""
    result = {}
    baseline = plan.study.baseline
    for fiber in plan.study.fibers:
        by_design: dict[str, dict] = {}
        for j in jobs:
            if j["fiber"] == fiber:
                by_design.setdefault(j["design"], {})[(j["anatomy"], j["seed"])] = j[objective]
        points = []
        for label, feasibility in plan.feasibility.items():
            values = by_design.get(label)
            cost = feasibility.as_record().get(COST_KEY)
            if values:
                mean, std = _mean_std(list(values.values()))
                point = {"design": label, "mean": mean, "std": std, "cost": None if cost is None else float(cost)}
                if baseline in by_design and label != baseline:
                    point["vs_baseline"] = paired_difference(values, by_design[baseline])
                points.append(point)
        ranked = [p for p in points if p["cost"] is not None and math.isfinite(p["cost"])]
        result[fiber] = {"points": points, "front": _pareto(ranked), "baseline": baseline}
    return result


def _study_record(study) -> dict:
    return {"name": study.name, "source": str(study.source), "swept_keys": list(study.swept_keys),
            "anatomies": [str(a) for a in study.anatomies], "fibers": list(study.fibers),
            "protocol": study.protocol, "configs": study.configs, "rays_per_config": study.rays,
            "seeds": [int(s) for s in study.seeds], "target_regions": list(study.target_regions or ()),
            "search": {k: list(v) for k, v in dict(study.search or {}).items()},
            "base_design": study.base.to_toml_tables(), "baseline": study.baseline}


def _parameters(study) -> dict:
    """The coverage parameters every job shares, mm / deg."""
    params = CoverageParams(protocol=study.protocol, configs=study.configs, rays=study.rays)
    return {"protocol": params.protocol, "configs": params.configs, "rays_per_config": params.rays,
            "seeds": [int(s) for s in study.seeds], "divergence_deg": None,
            "laser_range_mm": round(params.laser_range * 1e3, 9), "ray_backend": params.backend,
            "camera_check": params.camera_check}


def plot_names(study, fibers_with_points: Sequence[str]) -> list[str]:
    """File names of the plots: one per swept key, one Pareto front per fiber with
    simulated designs (call it only where some fiber has)."""
    safe = [re.sub(r"[^A-Za-z0-9_.-]+", "_", key) for key in study.swept_keys]
    return [f"coverage_vs_{s}.png" for s in safe] + [f"pareto_{parse_instrument(f).slug}.png"
                                                      for f in fibers_with_points]


def sweep_document(plan: SweepPlan, records: dict[str, dict], elapsed_s: float) -> dict:
    """sweep.json: study, designs with feasibility, jobs, summary, per-design objective
    and Pareto fronts, parameters, versions (records: key -> run record)."""
    from larynx_sim.models.files.provenance import versions

    study, regions = plan.study, tuple(plan.study.target_regions or ())
    objective = objective_key(study)
    jobs = [{"key": sj.key, "design": sj.design, **with_target(records[sj.key], regions)} for sj in plan.jobs]
    designs = [{"label": p.label, "swept": dict(p.swept), "design": p.design.to_toml_tables(),
                "simulated": bool(plan.feasibility[p.label].feasible),
                "feasibility": plan.feasibility[p.label].as_record()} for p in study.designs]
    per_design = _per_design(plan, jobs, objective)
    plotted = [f for f, v in per_design.items() if v["points"]]
    return {"study": _study_record(study), "objective": objective, "mechanical_cost": COST_KEY,
            "designs": designs, "jobs": jobs, "summary": _summary(plan, jobs, regions), "per_design": per_design,
            "plots": plot_names(study, plotted) if plotted else [],
            "parameters": _parameters(study), "versions": versions(), "elapsed_s": round(elapsed_s, 3)}


def sweep_csv_rows(document: dict) -> tuple[list[dict], list[str]]:
    """sweep.csv: a row per design, anatomy and fiber (whole surface): mean and std
    over seeds, then the feasibility columns (reasons joined by '; ')."""
    swept = document["study"]["swept_keys"]
    areas = [f"{k}_cm2_{s}" for k in _AREAS + (("target",) if document["objective"] == "target_cm2" else ())
             for s in ("mean", "std")]
    feasibility = list(dict.fromkeys(k for d in document["designs"] for k in d["feasibility"]))
    columns = ["design", *swept, "anatomy", "fiber", "protocol", "seeds", *areas, "scored_area_cm2", *feasibility]
    summary = {(r["design"], r["anatomy"], r["fiber"]): r for r in document["summary"] if r["region"] is None}
    names = dict(zip(document["study"]["anatomies"], _anatomy_names(document)))
    rows = []
    for design in document["designs"]:
        checks = {k: "; ".join(v) if isinstance(v, (list, tuple)) else v for k, v in design["feasibility"].items()}
        for anatomy in document["study"]["anatomies"]:
            for fiber in document["study"]["fibers"]:
                row = {"design": design["label"], **{k: design["swept"].get(k) for k in swept},
                       "anatomy": names[anatomy], "fiber": fiber, "protocol": document["parameters"]["protocol"]}
                found = summary.get((design["label"], names[anatomy], fiber))
                if found:
                    row.update({k: found[k] for k in areas + ["scored_area_cm2"]},
                               seeds=";".join(map(str, found["seeds"])))
                rows.append({**row, **checks})
    return rows, columns


def _anatomy_names(document: dict) -> list[str]:
    """Anatomy names in study order (from the jobs; the source where none ran)."""
    found = {j["anatomy_source"]: j["anatomy"] for j in document["jobs"]}
    return [found.get(a) or load_scene_anatomy(SceneDescription(anatomy=a)).name
            for a in document["study"]["anatomies"]]
