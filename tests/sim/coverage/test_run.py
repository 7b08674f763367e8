"""Coverage runs (sim.coverage) under both protocols, small enough for the suite."""

from dataclasses import replace

import numpy as np
import pytest

from larynx_sim.analysis.coverage_map import coverage_areas
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import LAB_DESIGN
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, protocol_description, run_coverage
from larynx_sim.sim.scene.builder import SceneDescription, build
from larynx_sim.sim.scene.configuration import HULL_TOLERANCE

SMALL = CoverageParams(configs=150, rays=200, seed=3)
PHANTOM = SceneDescription(anatomy="phantom-1", instrument="steerable", design=LAB_DESIGN)


@pytest.fixture(scope="module")
def small_run(phantom_scenes):
    return run_coverage(CoverageJob(PHANTOM, SMALL))


@pytest.fixture(scope="module")
def strict_run(phantom_scenes):
    return run_coverage(CoverageJob(SceneDescription(anatomy="phantom-1", instrument="steerable"),
                                    replace(SMALL, protocol="strict")))


def test_same_seed_same_counts(small_run):
    again = run_coverage(small_run.job)
    np.testing.assert_array_equal(again.hits, small_run.hits)
    np.testing.assert_array_equal(again.seen_hits, small_run.seen_hits)
    np.testing.assert_array_equal(again.camera_seen, small_run.camera_seen)
    np.testing.assert_array_equal(again.q, small_run.q)


@pytest.mark.parametrize("which", ["paper", "strict"])
def test_reached_faces_lie_within_laser_range_of_a_tip(small_run, strict_run, which):
    """Independent check: every face with hits has its centroid close to one of the
    sampled tips (within the laser range plus the face size), the tips posed by MuJoCo."""
    run = small_run if which == "paper" else strict_run
    built = build(protocol_description(run.job.description, which))
    data = built.new_data()
    tips = np.array([built.configurator.query(data, q).tip_pose[:3, 3] for q in run.q])
    scored = built.anatomy.scored
    reached = np.flatnonzero(run.hits)
    assert len(reached) > 20
    centroids = scored.vertices[scored.faces[reached]].mean(axis=1)
    nearest = np.min(np.linalg.norm(centroids[:, None, :] - tips[None, :, :], axis=2), axis=1)
    assert nearest.max() <= SMALL.laser_range + 1.5e-3  # phantom faces are at most 1.5 mm across
    assert np.all(run.seen_hits <= run.hits)
    assert run.covered.sum() > 0


def test_three_areas_nest(small_run, strict_run):
    for run in (small_run, strict_run):
        masks = run.masks
        assert not (masks["paper"] & ~masks["laser"]).any() and not (masks["strict"] & ~masks["laser"]).any()
        assert masks["paper"].sum() > 0 and masks["strict"].sum() > 0
    assert np.array_equal(small_run.covered, small_run.masks["paper"])
    assert np.array_equal(strict_run.covered, strict_run.masks["strict"])
    assert small_run.beam_cone == pytest.approx(np.radians(60.0))  # the FP200ERT's own cone


@pytest.mark.parametrize("protocol", ["paper", "strict"])
def test_valid_configurations_keep_scope_and_instrument_out_of_the_hulls(small_run, strict_run, protocol):
    run = small_run if protocol == "paper" else strict_run
    built = build(protocol_description(run.job.description, protocol))
    data = built.new_data()
    depths = np.array([built.configurator.penetration(data, q) for q in run.q])
    assert depths.max() <= (HULL_TOLERANCE if protocol == "paper" else 0.0)


def test_scan_paper_configurations_keep_out_of_the_hulls(scan_scenes):
    built = scan_scenes["steerable"]
    run = run_coverage(CoverageJob(replace(built.description, design=LAB_DESIGN), replace(SMALL, configs=300)))
    scene = build(protocol_description(run.job.description, "paper"))
    data = scene.new_data()
    assert max(scene.configurator.penetration(data, q) for q in run.q) <= HULL_TOLERANCE


def test_checkpoints_are_the_areas_of_shorter_runs(small_run):
    long = run_coverage(CoverageJob(PHANTOM, replace(SMALL, checkpoints=(60,))))
    short = run_coverage(CoverageJob(PHANTOM, replace(SMALL, configs=60)))
    np.testing.assert_array_equal(long.q[:60], short.q)
    for measure, mask in short.masks.items():
        assert np.array_equal(long.checkpoints[60][measure], mask), measure


@pytest.mark.parametrize("protocol", ["paper", "strict"])
def test_ray_backends_agree(protocol, phantom_scenes):
    """MuJoCo's mj_multiRay and Embree reach the same area within 0.5 % on one seed: the
    same configurations (the sampler is the same) and the same rays."""
    params = CoverageParams(configs=60, rays=100, seed=2, protocol=protocol)
    anatomy = phantom_scenes["steerable"].anatomy
    runs = [run_coverage(CoverageJob(PHANTOM, replace(params, backend=b))) for b in ("embree", "mujoco")]
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    for measure in ("laser", "paper", "strict"):
        a, b = (coverage_areas(anatomy.scored, r.masks[measure])["area_cm2"] for r in runs)
        assert a > 0 and abs(a - b) <= 0.005 * a, measure


def test_bad_parameters_are_refused():
    with pytest.raises(ParameterError, match="--configs 0"):
        CoverageParams(configs=0)
    with pytest.raises(ParameterError, match="--laser-range-mm -1"):
        CoverageParams(laser_range=-1e-3)
    with pytest.raises(ParameterError, match="--divergence-deg 200"):
        CoverageParams(divergence=np.radians(200))
    with pytest.raises(ParameterError, match="--protocol 'lab' is not allowed: one of paper, strict"):
        CoverageParams(protocol="lab")
    with pytest.raises(ParameterError, match=r"--checkpoints 200 is not allowed: .*\[1, --configs = 150\]"):
        CoverageParams(configs=150, checkpoints=(200,))
    with pytest.raises(ParameterError, match="--configs 1000000 x --rays 100000 is not allowed"):
        CoverageParams(configs=1_000_000, rays=100_000)


def test_incidence_is_counted_under_each_protocol(small_run):
    """A face is covered exactly where its count under that measure is > 0, and the
    paper protocol counts the laser's configurations where its camera pass saw the face."""
    for measure, counts in small_run.incidences.items():
        np.testing.assert_array_equal(counts > 0, small_run.masks[measure], err_msg=measure)
    np.testing.assert_array_equal(small_run.incidences["paper"][small_run.camera_seen],
                                  small_run.configs_reached[small_run.camera_seen])
    assert small_run.configs_reached.max() <= SMALL.configs and small_run.configs_reached.max() > 1
    assert set(small_run.prefix_counts) == {18, 37, 75}  # configs / 8, / 4, / 2


def test_a_converging_run_is_a_prefix_of_a_longer_run(monkeypatch):
    """--until-converged grows one tree with one random stream: where it stops, it is
    the run of that many configurations; its record says how far it grew and why."""
    from larynx_sim.sim.coverage import run as run_module

    monkeypatch.setattr(run_module, "FIRST_STAGE", 40)
    grown = run_coverage(CoverageJob(PHANTOM, replace(SMALL, configs=200, rays=60, until_converged_pct=0.1)))
    plain = run_coverage(CoverageJob(PHANTOM, replace(SMALL, configs=200, rays=60)))
    assert grown.growth["stopped"] == "cap" and grown.growth["configs"] == 200 == len(grown.q)
    assert [s["configs"] for s in grown.growth["stages"]] == [40, 80, 160, 200]
    for name in ("hits", "seen_hits", "camera_seen", "configs_reached", "configs_seen", "q"):
        np.testing.assert_array_equal(getattr(grown, name), getattr(plain, name), err_msg=name)
    assert grown.growth["stages"][0]["last_doubling_pct"] is None
    areas = [s["area_cm2"] for s in grown.growth["stages"]]
    assert areas == sorted(areas)  # each stage holds the one before it


@pytest.mark.parametrize("undetected, stopped, cap", [(0.0, "converged", 2560), (None, "cap", 320)])
def test_a_converging_run_stops_once_both_criteria_hold(monkeypatch, undetected, stopped, cap):
    """The rule, with the estimate standing in: nothing left to find stops the run at the
    first doubling that added under PCT % (50 here); an estimate that cannot bound what is left
    (None) runs it to the cap."""
    from larynx_sim.analysis import coverage_estimate
    from larynx_sim.sim.coverage import run as run_module

    class Nothing:
        def __init__(self, areas, counts):
            self.undetected = undetected

    monkeypatch.setattr(run_module, "FIRST_STAGE", 40)
    monkeypatch.setattr(coverage_estimate, "discovery_extrapolation", Nothing)
    run = run_coverage(CoverageJob(PHANTOM, replace(SMALL, configs=cap, rays=60, until_converged_pct=50.0)))
    stages = run.growth["stages"]
    assert run.growth["stopped"] == stopped and len(run.q) == stages[-1]["configs"]
    gains = [s["last_doubling_pct"] for s in stages[1:]]
    if stopped == "converged":
        assert gains[-1] < 50.0 and all(g >= 50.0 for g in gains[:-1]) and len(run.q) < cap, gains
    else:
        assert len(run.q) == cap and stages[-1]["undetected_pct"] is None


@pytest.mark.parametrize("changes, message", [
    ({"until_converged_pct": 0.0}, "a percentage in"),
    ({"until_converged_pct": 2.0, "configs": 9_000}, "the cap must be at least 10000"),
    ({"until_converged_pct": 2.0, "configs": 20_000, "checkpoints": (100,)}, "--checkpoints is not allowed"),
])
def test_bad_stopping_rules_are_refused(changes, message):
    with pytest.raises(ParameterError, match=message):
        replace(SMALL, **changes)
