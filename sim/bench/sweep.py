"""Design-study throughput (`larynx-sim bench --only sweep`): the same coverage jobs on
sim.studies.sweep's own process pool and on a Dask LocalCluster, with 1 and 2 workers."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
import os
import time

from larynx_sim.sim.coverage.batch import process_pool, single_threaded_blas, warm_hull_cache
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
from larynx_sim.sim.scene.builder import SceneDescription
from larynx_sim.sim.studies.sweep import run_job


@dataclass(frozen=True)
class SweepBench:
    """Wall time [s] of the same jobs on the process pool and on a Dask LocalCluster
    (workers -> seconds, after the workers started and imported larynx-sim)."""

    jobs: int
    configs: int
    rays: int
    pool_s: dict
    dask_s: dict

    def jobs_per_minute(self, kind: str, workers: int) -> float:
        return 60.0 * self.jobs / getattr(self, f"{kind}_s")[workers]

    @property
    def dask_speedup_2_vs_1(self) -> float:
        """Throughput of 2 Dask workers over 1."""
        return self.dask_s[1] / self.dask_s[2]

    @property
    def dask_overhead_per_job_s(self) -> float:
        """Extra wall time per job of Dask over the process pool, one worker each [s]."""
        return (self.dask_s[1] - self.pool_s[1]) / self.jobs

    def as_dict(self) -> dict:
        return {"jobs": self.jobs, "configs": self.configs, "rays_per_config": self.rays,
                "pool_s": self.pool_s, "dask_s": self.dask_s,
                "jobs_per_minute": {f"{k}_{w}": round(self.jobs_per_minute(k, w), 3)
                                    for k in ("pool", "dask") for w in getattr(self, f"{k}_s")},
                "dask_speedup_2_vs_1": round(self.dask_speedup_2_vs_1, 3),
                "dask_overhead_per_job_s": round(self.dask_overhead_per_job_s, 4)}


def _warm_worker(pause_s: float = 0.0) -> int:
    """Worker warm-up: one BLAS and ray thread, the simulator imported."""
    import larynx_sim.sim.coverage.run  # noqa: F401

    single_threaded_blas()
    time.sleep(pause_s)
    return os.getpid()


def _drain(executor: Executor, jobs: Sequence[CoverageJob]) -> float:
    start = time.perf_counter()
    for future in [executor.submit(run_job, job) for job in jobs]:
        future.result()
    return time.perf_counter() - start


def bench_sweep(anatomy: str = "phantom-1", jobs: int = 6, configs: int = 300, rays: int = 100,
                workers: Sequence[int] = (1, 2)) -> SweepBench:
    """Time `jobs` steerable runs (seeds 0..jobs-1) on the own process pool and on
    distributed.LocalCluster(n_workers=w, threads_per_worker=1, processes=True) for
    each w in `workers` (1 and 2 give the Dask speedup and overhead)."""
    import logging

    from distributed import Client, LocalCluster

    batch = [CoverageJob(SceneDescription(anatomy=anatomy, instrument="steerable"),
                         CoverageParams(configs=configs, rays=rays, seed=seed)) for seed in range(jobs)]
    warm_hull_cache(batch)
    pool_s, dask_s = {}, {}
    for w in workers:
        pool = process_pool(w)
        try:
            for future in [pool.submit(_warm_worker, 0.5) for _ in range(w)]:
                future.result()
            pool_s[w] = round(_drain(pool, batch), 3)
        finally:
            pool.shutdown()
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            client.run(_warm_worker)
            dask_s[w] = round(_drain(client.get_executor(pure=False), batch), 3)
    return SweepBench(jobs, configs, rays, pool_s, dask_s)
