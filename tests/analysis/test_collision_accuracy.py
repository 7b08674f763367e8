"""MuJoCo's hull contacts against the real surface, over a sweep of configurations."""

import numpy as np
import pytest

from larynx_sim.analysis.collision_accuracy import ClosedSolid, SurfaceSide, sweep


def _into_the_larynx(built) -> np.ndarray:
    """The start with the scope and the fiber half advanced (normalised): the sweep
    around it sees both colliding and free configurations."""
    u = built.configurator.box.normalize(built.start_configuration)
    u[2], u[5] = 0.5, 0.6
    return u


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_hull_contacts_match_the_real_surface(phantom_scenes, instrument):
    built = phantom_scenes[instrument]
    box = built.configurator.box
    rng = np.random.default_rng(7)
    around_start = np.clip(_into_the_larynx(built) + rng.normal(0, 0.2, (160, 6)), 0, 1)
    side = SurfaceSide(built.anatomy.tissue, built.anatomy.entry_point, built.anatomy.entry_direction)
    result = sweep(built, box.denormalize(around_start), side)
    assert result.configurations >= 100
    assert 0.2 < result.truth_collisions / result.configurations < 0.9  # the sweep sees both kinds
    assert result.false_free_rate <= 0.03
    assert result.false_collision_rate <= 0.08


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_hull_contacts_match_a_real_scan(scan_scenes, instrument):
    """Truth: instrument surface points inside the scan's closed shell (ray parity)."""
    built = scan_scenes[instrument]
    box = built.configurator.box
    rng = np.random.default_rng(0)
    around_start = np.clip(_into_the_larynx(built) + rng.normal(0, 0.2, (300, 6)), 0, 1)
    result = sweep(built, box.denormalize(around_start), ClosedSolid(built.anatomy.tissue))
    assert result.configurations >= 200 and 50 <= result.truth_collisions <= 0.9 * result.configurations
    assert result.false_free_rate <= 0.08
    assert result.false_collision_rate <= 0.12
