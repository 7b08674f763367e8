"""How far the coverage estimate at N configurations sees (`larynx-sim bench --only
convergence`), and what more rays per configuration change (`--only rays_per_config`).

convergence: on larynx2_c2 and phantom-1, both fibers, paper protocol, seed 1, a run of
N = 10,000 configurations and the same seed's run of 8N (the RRT's prefix property
makes the first its first N). From the N run alone: the witnessed area, the iid
incidence estimate's prediction for 8N (analysis.coverage_estimate.estimate) and the
discovery-rate extrapolation's (discovery_extrapolation); against them the area
measured at 8N. Then the asymptote estimated at 8N against the interval estimated at N.
"""

from __future__ import annotations

import time

CELLS = (("larynx2_c2", "traditional"), ("larynx2_c2", "steerable"), ("phantom-1", "traditional"),
         ("phantom-1", "steerable"))


def _job(anatomy: str, fiber: str, configs: int, rays: int = 1_000, seed: int = 1):
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.scene.builder import SceneDescription

    return CoverageJob(SceneDescription(anatomy=anatomy, instrument=fiber, design=LAB_DESIGN),
                       CoverageParams(protocol="paper", configs=configs, rays=rays, seed=seed))


def _estimate(run) -> dict:
    from larynx_sim.analysis.coverage_estimate import estimate_record
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    areas = load_scene_anatomy(run.job.description).scored.face_areas * 1e4
    return estimate_record(areas, run.incidence_at())


def _pct(value: float | None, truth: float) -> str:
    return "-" if value is None else f"{100.0 * (value / truth - 1.0):+.1f} %"


def convergence_row(anatomy: str, fiber: str, configs: int = 10_000, factor: int = 8) -> dict:
    """One cell: the estimates of the N run and what the run of `factor` N measured."""
    from larynx_sim.sim.coverage.run import run_coverage

    start = time.perf_counter()
    short, long = (run_coverage(_job(anatomy, fiber, n)) for n in (configs, factor * configs))
    wall = time.perf_counter() - start
    at_n, at_8n = _estimate(short), _estimate(long)
    measured = at_8n["witnessed_cm2"]
    extrapolated = at_n["extrapolation"]
    interval = extrapolated["asymptote_interval_cm2"] if extrapolated else None
    asymptote_8n = at_8n["extrapolation"]["asymptote_cm2"] if at_8n["extrapolation"] else None
    inside = None
    if interval is not None and asymptote_8n is not None:
        inside = interval[0] <= asymptote_8n and (interval[1] is None or asymptote_8n <= interval[1])
    return {"anatomy": anatomy, "fiber": fiber, "configs": configs, "factor": factor, "wall_s": wall,
            "witnessed_cm2": at_n["witnessed_cm2"], "iid_at_8x_cm2": at_n["iid"]["at_8x_cm2"],
            "extrapolated_at_8x_cm2": extrapolated["at_8x_cm2"] if extrapolated else None,
            "measured_at_8x_cm2": measured, "asymptote_interval_cm2": interval,
            "asymptote_at_8x_cm2": asymptote_8n, "asymptote_inside": inside}


def _cm2(area: float | None) -> str:
    """An area [cm2] to two decimals, "-" where nothing could be estimated."""
    return "-" if area is None else f"{area:.2f}"


def convergence_detail(row: dict) -> str:
    """One line of the convergence bench: the N run's estimates against the 8N run."""
    truth, configs = row["measured_at_8x_cm2"], row["configs"]
    return (f"{row['anatomy']}, {row['fiber']}, paper, seed 1: at {configs} witnessed {row['witnessed_cm2']:.2f} "
            f"cm2 ({_pct(row['witnessed_cm2'], truth)}); predicted for {8 * configs}: iid "
            f"{_cm2(row['iid_at_8x_cm2'])} ({_pct(row['iid_at_8x_cm2'], truth)}), discovery-rate "
            f"{_cm2(row['extrapolated_at_8x_cm2'])} ({_pct(row['extrapolated_at_8x_cm2'], truth)}); measured "
            f"{truth:.2f} cm2; asymptote at {8 * configs}: {row['asymptote_at_8x_cm2']}, interval at {configs}: "
            f"{row['asymptote_interval_cm2']} ({'inside' if row['asymptote_inside'] else 'outside'})")


def rays_row(anatomy: str, fiber: str, configs: int = 10_000) -> dict:
    """1,000 against 4,000 rays per configuration: the witnessed areas of the same
    configurations (seed 1) and the time of both runs."""
    from larynx_sim.sim.coverage.run import run_coverage

    start = time.perf_counter()
    areas = {rays: _estimate(run_coverage(_job(anatomy, fiber, configs, rays)))["witnessed_cm2"]
             for rays in (1_000, 4_000)}
    return {"anatomy": anatomy, "fiber": fiber, "configs": configs, "wall_s": time.perf_counter() - start,
            "area_1000_cm2": areas[1000], "area_4000_cm2": areas[4000],
            "difference_pct": 100.0 * (areas[4000] / areas[1000] - 1.0)}
