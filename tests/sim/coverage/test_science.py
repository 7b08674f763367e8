"""Tests that fail when the science breaks: coverage on phantom-1 at a small budget.

Every other test checks that the pieces work; these check the numbers they produce.
One run per protocol and fiber, phantom-1, seed 0, 2,000 configurations x 500 rays
(the paper protocol on models.sheath.design.LAB_DESIGN, as `larynx-sim coverage` runs it; the
strict one on the paper design); four runs, 10-20 s on two shared cores.

The seed-to-seed spread, measured on seeds 0-9 at this budget (total covered area under
each run's protocol, cm2; mean, sample standard deviation, seed 0):

    protocol  fiber        mean     std     seed 0
    paper     traditional   4.762   0.190    4.793
    paper     steerable    10.541   0.520   10.703
    strict    traditional   4.395   0.126    4.376
    strict    steerable     8.843   0.343    8.842

`test_total_area_is_pinned` holds seed 0's area to within 4 standard deviations of that
spread, rounded up to 0.05 cm2: a change that moves the area by more than a different
seed would is a change of the science, not of the random numbers (floating-point
differences between machines or library versions act like another seed, and stay
inside). The bands are 13-20 % of the area, so a halving or a doubling fails every one
of them by far (the widest, paper steerable: 10.70 +- 2.10 cm2, while halved is 5.35 and
doubled 21.4); so does halving --configs (the area is not converged at this budget: it
was 2.69 / 6.81 cm2, paper traditional / steerable means, at 1,000 configurations).

`test_steerable_reaches_more_where_the_traditional_fiber_cannot` asks the paper's
point: the steerable fiber reaches the ventricles and the underside of the vocal folds,
which a straight fiber cannot face. Per seed (0-9), its area there was, over the
traditional one's (min / mean / standard deviation):

    protocol  ventricles        vocal_folds_inferior  both together
    paper     2.60 3.87 0.87    2.39 3.36 0.96        3.23 3.61 0.44
    strict    2.32 3.25 0.55    2.05 3.17 0.80        2.47 3.20 0.49

and with a straight fiber that has the steerable one's 60 deg cone (the traditional
fiber's scene, the steerable fiber's beam; seed 0) 1.51 / 1.66 / 1.58 (paper) and
1.52 / 1.38 / 1.47 (strict): the wider cone alone gives about 1.5 times. The test asks, on
seed 0, for 1.5 times in each region and 2 times in both together: the latter fails
when the steering stops mattering. The margins lie 1.9 to 3.7 standard deviations
under the means (the closest: paper vocal_folds_inferior), and every one of the ten
seeds passes them.

When a change of the science is intended, measure the ten seeds again at this budget
and replace the tables, PINNED and, if the spread changed, the tolerances:

    larynx-sim coverage --anatomy phantom-1 --protocol paper --configs 2000 --rays 500 --seeds 10 --out DIR --json

prints each seed's area (runs) and their mean and standard deviation (summary), per
region too; the same with --protocol strict. Its seed 0 runs are the ones this module runs.
"""

import pytest

from larynx_sim.analysis.coverage_map import coverage_areas
from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, run_coverage
from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy

CONFIGS, RAYS, SEED = 2_000, 500, 0
PROTOCOLS = ("paper", "strict")
FIBERS = ("traditional", "steerable")

# (protocol, fiber): (seed 0's area [cm2], tolerance [cm2] = 4 x the seed std, rounded up)
PINNED = {
    ("paper", "traditional"): (4.79279, 0.80),
    ("paper", "steerable"): (10.70266, 2.10),
    ("strict", "traditional"): (4.37592, 0.55),
    ("strict", "steerable"): (8.84197, 1.40),
}
REGIONS = ("ventricles", "vocal_folds_inferior")
MARGIN = 1.5  # steerable / traditional area in each of REGIONS, at least
MARGIN_TOGETHER = 2.0  # ... and in all of REGIONS together; holding the fiber straight gives < 1.6


def _areas(protocol: str, fiber: str) -> dict:
    design = LAB_DESIGN if protocol == "paper" else Design()
    description = SceneDescription(anatomy="phantom-1", instrument=fiber, design=design)
    run = run_coverage(CoverageJob(description, CoverageParams(protocol=protocol, configs=CONFIGS, rays=RAYS,
                                                               seed=SEED)))
    anatomy = load_scene_anatomy(description)
    return coverage_areas(anatomy.scored, run.covered, anatomy.scored_regions, anatomy.region_names)


@pytest.fixture(scope="module")
def areas() -> dict:
    """(protocol, fiber) -> analysis.coverage_map.coverage_areas of that run."""
    return {(protocol, fiber): _areas(protocol, fiber) for protocol in PROTOCOLS for fiber in FIBERS}


@pytest.mark.parametrize("protocol, fiber", list(PINNED))
def test_total_area_is_pinned(areas, protocol, fiber):
    pinned, tolerance = PINNED[(protocol, fiber)]
    area = areas[(protocol, fiber)]["area_cm2"]
    assert abs(area - pinned) <= tolerance, (
        f"{protocol} {fiber}: {area:.5f} cm2, pinned {pinned:.5f} +- {tolerance:.2f} cm2 (4 seed standard "
        f"deviations): the science changed; if that was meant, re-measure the seed spread (module docstring)")


@pytest.mark.parametrize("protocol, fiber", list(PINNED))
def test_same_seed_same_area_as_before_the_sampler_was_made_faster(areas, protocol, fiber):
    """The sampler and ray stage were rewritten for speed (issue 22) without changing what
    they compute: seed 0 gives the areas of the code before, within 0.1 % (a
    floating-point reordering may flip a borderline validity test, no more)."""
    assert areas[(protocol, fiber)]["area_cm2"] == pytest.approx(PINNED[(protocol, fiber)][0], rel=1e-3)


def _region_area(values: dict, regions: tuple[str, ...]) -> float:
    return sum(values["regions"][region]["area_cm2"] for region in regions)


@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("regions, margin", [((r,), MARGIN) for r in REGIONS] + [(REGIONS, MARGIN_TOGETHER)],
                         ids=list(REGIONS) + ["together"])
def test_steerable_reaches_more_where_the_traditional_fiber_cannot(areas, protocol, regions, margin):
    steerable = _region_area(areas[(protocol, "steerable")], regions)
    traditional = _region_area(areas[(protocol, "traditional")], regions)
    assert traditional > 0.0, f"{protocol}: the traditional fiber reaches none of {regions}"
    assert steerable >= margin * traditional, (
        f"{protocol} {' + '.join(regions)}: steerable {steerable:.4f} cm2 is not {margin} x traditional "
        f"{traditional:.4f} cm2 ({steerable / traditional:.2f} x)")


def test_regions_lie_on_the_scored_surface(areas):
    """The per-region areas sum to the total, and the regions named here exist: a renamed
    or dropped region would otherwise make the comparison above vacuous."""
    for values in areas.values():
        assert set(REGIONS) <= set(values["regions"])
        assert sum(r["area_cm2"] for r in values["regions"].values()) == pytest.approx(values["area_cm2"], rel=1e-9)
