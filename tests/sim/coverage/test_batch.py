from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from larynx_sim.sim.coverage.batch import run_coverage_batch
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
from larynx_sim.sim.scene.builder import SceneDescription


def test_any_executor_gives_the_same_runs_in_job_order(phantom_scenes):
    params = CoverageParams(configs=60, rays=100, seed=5)
    jobs = [CoverageJob(SceneDescription(anatomy="phantom-1", instrument=f), params)
            for f in ("traditional", "steerable")]
    local = run_coverage_batch(jobs)
    with ThreadPoolExecutor(max_workers=2) as pool:
        pooled = run_coverage_batch(jobs, executor=pool)
    for a, b, job in zip(local, pooled, jobs):
        assert a.job == b.job == job
        np.testing.assert_array_equal(a.seen_hits, b.seen_hits)


def _small_jobs(**changes):
    import dataclasses

    params = CoverageParams(configs=60, rays=100, seed=5)
    return [CoverageJob(SceneDescription(anatomy="phantom-1", instrument="steerable"), params),
            CoverageJob(SceneDescription(anatomy="phantom-1", instrument="traditional"),
                        dataclasses.replace(params, **changes))]


def test_batch_parameters_are_the_shared_ones_in_mm_and_deg():
    import math

    from larynx_sim.sim.coverage.outputs import batch_parameters

    jobs = _small_jobs(seed=7)
    jobs = [CoverageJob(j.description, __import__("dataclasses").replace(j.params, divergence=math.radians(50.0)))
            for j in jobs]
    parameters = batch_parameters(jobs)
    assert parameters["seeds"] == [5, 7] and parameters["configs"] == 60 and parameters["rays_per_config"] == 100
    assert parameters["divergence_deg"] == 50.0 and parameters["laser_range_mm"] == 3.0
    assert parameters["design"] == jobs[0].description.design.to_toml_tables()


def test_a_mixed_batch_is_refused_before_any_work(monkeypatch):
    import pytest

    from larynx_sim.models.errors import ParameterError
    from larynx_sim.sim.coverage import outputs as coverage_outputs

    def must_not_run(*args, **kwargs):
        raise AssertionError("ran")

    monkeypatch.setattr(coverage_outputs, "run_coverage_batch", must_not_run)
    with pytest.raises(ParameterError, match="must share every parameter"):
        coverage_outputs.CoverageBatch.run(_small_jobs(rays=200))
    with pytest.raises(ParameterError, match="at least one job"):
        coverage_outputs.CoverageBatch.run([])


def test_two_runs_of_one_file_are_refused(phantom_scenes):
    import pytest

    from larynx_sim.models.errors import ParameterError
    from larynx_sim.sim.coverage.outputs import CoverageBatch

    job = _small_jobs()[0]
    (run,) = run_coverage_batch([job])
    with pytest.raises(ParameterError, match="would write phantom-1_steerable.ply"):
        CoverageBatch.from_runs([run, run])


def test_pool_workers_leave_ctrl_c_to_the_parent_which_ends_them():
    """A worker of the own pool survives SIGINT (no traceback per worker); the parent's
    stop ends a running job at once instead of waiting for it."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    import os
    import signal
    import time

    from larynx_sim.sim.coverage.batch import pool_worker_start, stop_pool

    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=pool_worker_start, initargs=(os.getpid(),))
    worker_pid = pool.submit(os.getpid).result(timeout=120)  # the worker is up, its initializer has run
    future = pool.submit(time.sleep, 120)
    (process,) = pool._processes.values()
    assert process.pid == worker_pid
    time.sleep(0.5)
    assert future.running()
    os.kill(process.pid, signal.SIGINT)
    time.sleep(0.5)
    assert process.is_alive() and not future.done()  # the job was not interrupted either
    started = time.monotonic()
    stop_pool(pool)
    assert not process.is_alive() and time.monotonic() - started < 10


_ORPHAN_SCRIPT = """
import multiprocessing, os, sys, time
from concurrent.futures import ProcessPoolExecutor
from larynx_sim.sim.coverage.batch import pool_worker_start
if __name__ == "__main__":
    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"), initializer=pool_worker_start,
                               initargs=(os.getpid(),))
    futures = [pool.submit(time.sleep, 120) for _ in range(2)]
    time.sleep(0.5)
    while len(pool._processes) < 2:
        time.sleep(0.1)
    print(" ".join(str(p) for p in pool._processes), flush=True)
    time.sleep(120)
"""


def test_pool_workers_end_within_seconds_of_a_sigkilled_parent(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(_ORPHAN_SCRIPT, encoding="utf-8")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, encoding="utf-8")
    try:
        workers = [int(p) for p in parent.stdout.readline().split()]
        assert len(workers) == 2
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        alive = workers
        while alive and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = [p for p in alive if _running(p)]
        assert alive == [], f"workers {alive} outlived their SIGKILLed parent by 10 s"
    finally:
        parent.kill()


def _running(pid: int) -> bool:
    """Whether `pid` runs (a zombie, dead but not yet reaped by init, does not)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="utf-8") as handle:
            return handle.read().split(") ")[-1][0] != "Z"
    except FileNotFoundError:
        return False


def test_the_output_folder_s_maps_and_json_carry_the_incidence_and_the_estimate(phantom_scenes, tmp_path):
    import json

    from larynx_sim.analysis.coverage_map import read_coverage_map
    from larynx_sim.sim.coverage.outputs import CoverageBatch
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.scene.builder import SceneDescription

    job = CoverageJob(SceneDescription("phantom-1", "steerable"), CoverageParams(configs=120, rays=80, seed=2))
    batch = CoverageBatch.run([job])
    batch.write(tmp_path / "out", pictures=False, report=False)
    run, stored = batch.runs[0], read_coverage_map(tmp_path / "out" / "phantom-1_steerable.ply")
    np.testing.assert_array_equal(stored.configs, run.configs_reached)
    np.testing.assert_array_equal(stored.counted, run.incidence)
    estimate = json.loads((tmp_path / "out" / "coverage.json").read_text(encoding="utf-8"))["runs"][0]["estimate"]
    assert estimate["witnessed_cm2"] == pytest.approx(batch.records[0]["area_cm2"], abs=1e-5)
    assert estimate["units"] == 120 and set(estimate) >= {"iid", "extrapolation", "sample_coverage"}
