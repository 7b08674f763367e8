import numpy as np

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.anatomy.surface_distance import SurfaceDistance
from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics, base_pose
from larynx_sim.sim.planning.clearance import DistanceGrid, bodies_from_tips


def test_a_start_from_its_tip_is_the_lab_kinematics_start():
    rng = np.random.default_rng(1)
    n = 50
    tips, directions, toward = rng.normal(size=(n, 3)) * 0.01, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    directions[0] = [0.0, 0.0, -1.0]
    bodies = bodies_from_tips(tips, directions, toward, rng.uniform(0.0, 40.0, n))
    for i in range(n):
        kinematics = EndoscopeKinematics(base_pose(bodies.entry[i], bodies.entry[i] + bodies.axis[i]))
        q = np.array([[bodies.curvature[i], bodies.roll[i], 0.0, 0.0, 0.0, 0.0]])
        assert np.allclose(kinematics.tip(q)[0], bodies.tip[i], atol=1e-12)
        backbone = kinematics.backbone(q, 1e-3).centres[0]
        assert np.allclose(backbone[[0, -1]], bodies.backbone[i, [-1, 0]], atol=1e-12)
        assert abs(bodies.roll[i]) <= np.radians(100.0) + 1e-12


def test_the_grid_bounds_the_distance_from_below_within_its_slack():
    mesh = build_phantom("phantom-2").scored
    grid = DistanceGrid(mesh, voxel=0.5e-3)
    rng = np.random.default_rng(2)
    lo, hi = mesh.bounds
    points = lo + rng.random((2000, 3)) * (hi - lo)
    exact = SurfaceDistance(mesh).distances(points)
    bound = grid.lower_bound(points)
    assert np.all(bound <= exact + 1e-12) and np.all(exact - bound <= 2 * grid.slack + 1e-12)
