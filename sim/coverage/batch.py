"""Running many coverage jobs: any `concurrent.futures.Executor` will do.

Workers get a `CoverageJob` (a small, picklable description) and rebuild the scene
themselves; the hulls come from the disk cache, which `warm_hull_cache` fills first in
the calling process so that workers never decompose the same wall at once. Workers of
the own pool ignore Ctrl-C: the parent gets it, cancels what has not started and ends
them, so an interrupt prints no traceback per worker; a worker whose parent is gone
(killed with SIGKILL) ends itself within a second. sim.coverage.outputs turns the
runs into the output folder of `larynx-sim coverage` (`CoverageBatch`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
import multiprocessing
import os
import signal
import threading
import time

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.run_limits import STUDY_RUNS, check_workers
from larynx_sim.sim.coverage.run import CoverageJob, CoverageRun, run_coverage
from larynx_sim.sim.scene.builder import load_scene_anatomy, tissue_hulls, tissue_volume


def warm_hull_cache(jobs: Sequence[CoverageJob]) -> None:
    """Load every anatomy once (bad input fails here, before any work) and make sure
    its hulls, and for the paper protocol its tissue volume, are in the cache."""
    seen = set()
    for job in jobs:
        d = job.description
        key = (d.anatomy, d.units, d.entry_mm, d.toward_mm, d.decomposition, job.params.protocol)
        if key not in seen:
            seen.add(key)
            anatomy = load_scene_anatomy(d)
            tissue_hulls(anatomy, d.decomposition)
            if job.params.protocol == "paper":
                tissue_volume(anatomy)


def single_threaded_blas() -> None:
    """Pool initializer: one BLAS thread and one ray thread per worker. A run alone
    gains from more (sim.scene.rays.set_ray_threads); runs side by side on every core only
    fight over them."""
    from threadpoolctl import threadpool_limits

    from larynx_sim.sim.scene.rays import set_ray_threads

    threadpool_limits(limits=1, user_api="blas")
    set_ray_threads(1)


PARENT_POLL_S = 0.5  # how often a pool worker checks that its parent still lives [s]


def _exit_with_parent(parent: int) -> None:
    """Watch from a daemon thread: end this worker as soon as `parent` is gone (also
    after a SIGKILL of the parent, which no handler sees: the worker is then reparented)."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def pool_worker_start(parent: int) -> None:
    """Pool initializer: Ctrl-C is the parent's to handle; the worker ends with its
    parent (pid `parent`, passed in: it may be gone before this runs); one BLAS and ray
    thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True, name="larynx-sim-parent-watch").start()
    single_threaded_blas()


def stop_pool(executor: ProcessPoolExecutor) -> None:
    """Cancel the jobs not started and end the workers now (after Ctrl-C or a failed
    run), rather than wait for the running ones."""
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of `workers` spawned processes (no MuJoCo state is forked) that leave
    Ctrl-C to this process and end with it (`pool_worker_start`); end it early with
    `stop_pool`."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=pool_worker_start, initargs=(os.getpid(),))


def run_coverage_batch(jobs: Sequence[CoverageJob], executor: Executor | None = None, workers: int = 1,
                       on_done: Callable[[CoverageRun], None] | None = None) -> list[CoverageRun]:
    """Run `jobs`, results in job order. Without an executor: in this process for one
    worker, else a process pool of `workers` (spawned, so no MuJoCo state is forked).
    `workers` and the number of jobs are bounded as on the command line (models.run_limits)."""
    check_workers(workers, "workers =")  # issue 24: the library checks what the CLI checks
    if len(jobs) > STUDY_RUNS:
        raise ParameterError(f"{len(jobs)} jobs are not allowed: at most {STUDY_RUNS} runs in one coverage batch")
    warm_hull_cache(jobs)
    if executor is None and workers <= 1:
        runs = []
        for job in jobs:
            runs.append(run_coverage(job))
            if on_done:
                on_done(runs[-1])
        return runs
    own = executor is None
    if own:
        executor = process_pool(workers)
    futures, runs = [], []
    try:
        futures.extend(executor.submit(run_coverage, job) for job in jobs)
        for future in futures:
            runs.append(future.result())
            if on_done:
                on_done(runs[-1])
    except BaseException:
        if own:
            stop_pool(executor)
        else:
            for future in futures:
                future.cancel()
        raise
    if own:
        executor.shutdown()
    return runs
