"""The placement search's treatment of the anatomy's own pose, and who gets the full run."""

import numpy as np
import pytest

from larynx_sim.models.anatomy.airway_axis import airway_axis
from larynx_sim.models.anatomy.loader import load_anatomy
from larynx_sim.sim.planning.placement import CONTENDERS, Estimate, PlacementParams, Pose, PoseGeometry, _contenders


@pytest.fixture(scope="module")
def phantom():
    anatomy = load_anatomy("phantom-2")
    return anatomy, PoseGeometry(anatomy, airway_axis(anatomy.scored, -anatomy.entry_direction))


def test_the_phantoms_own_pose_is_a_contender_and_a_pose_in_the_wall_is_not(phantom):
    anatomy, geometry = phantom
    q = np.array([0.0, 0.0, 2e-3, 1e-3, 0.3, -5e-3])  # advance folds into the entry; the instrument part is dropped
    pose, note = geometry.existing_pose(anatomy.entry_point, anatomy.entry_direction, q, PlacementParams())
    assert note == "a contender" and pose.start == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert np.allclose(pose.entry, anatomy.entry_point + 2e-3 * anatomy.entry_direction, atol=1e-12)
    assert 10e-3 <= pose.height <= 40e-3 and pose.tilt < 1e-6 and pose.clearance >= 0.5e-3
    sideways = np.cross(anatomy.entry_direction, [1.0, 0.0, 0.0])
    wall = anatomy.entry_point + 6e-3 * sideways / np.linalg.norm(sideways)
    none, why = geometry.existing_pose(wall, anatomy.entry_direction, np.zeros(6), PlacementParams())
    assert none is None and "clears the tissue by -" in why, why
    none, why = geometry.existing_pose(anatomy.entry_point, anatomy.entry_direction, np.zeros(6),
                                       PlacementParams(above_mm=(0.0, 5.0)))
    assert none is None and "envelope 0-5 mm" in why


def _pose(height: float) -> Pose:
    return Pose(entry=np.zeros(3), axis=np.array([0.0, 0.0, -1.0]), roll=0.0, curvature=0.0, height=height, tilt=0.0,
                clearance=1e-3, glottis_angle=0.0)


def test_the_full_run_goes_to_the_best_estimate_and_the_existing_pose_else_the_second_best():
    ranked = [Estimate(_pose(h), 4000, 1, area) for h, area in ((35e-3, 9.0), (20e-3, 8.0), (15e-3, 7.0))]
    existing = _pose(22e-3)
    assert CONTENDERS == 2
    assert _contenders(ranked, existing) == [ranked[0].pose, existing]
    assert _contenders(ranked, None) == [ranked[0].pose, ranked[1].pose]
    assert _contenders([], existing) == [existing]
