"""Geometry of triangle surfaces: the closest point on a triangle, one routine for target
planning and the collision-accuracy check."""

import numpy as np

from larynx_sim.models.anatomy.surfaces import closest_points_on_triangles


def test_closest_point_regions_of_a_triangle():
    tri = np.array([[[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]]])
    cases = {(0.2, 0.2, 1.0): (0.2, 0.2, 0), (-1, -1, 0): (0, 0, 0), (2, -1, 0): (1, 0, 0),
             (0.5, -1, 0): (0.5, 0, 0), (1, 1, 0): (0.5, 0.5, 0), (-1, 0.5, 3): (0, 0.5, 0)}
    for p, expected in cases.items():
        np.testing.assert_allclose(closest_points_on_triangles(np.array([p], float), tri)[0], expected, atol=1e-12)


def test_closest_points_on_triangles_match_a_dense_sampling():
    rng = np.random.default_rng(3)
    tri = rng.normal(size=(20, 3, 3))
    point = rng.normal(size=3) * 2.0
    closest = closest_points_on_triangles(point, tri)
    a, b = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = a + b <= 1.0
    a, b = a[keep], b[keep]
    for t, c in zip(tri, closest):
        samples = t[0] + a[:, None] * (t[1] - t[0]) + b[:, None] * (t[2] - t[0])
        best = np.linalg.norm(samples - point, axis=1).min()
        assert best - 0.02 <= np.linalg.norm(c - point) <= best + 1e-12


def test_one_point_for_all_triangles_equals_one_point_per_triangle():
    rng = np.random.default_rng(4)
    tri = rng.normal(size=(50, 3, 3))
    point = rng.normal(size=3)
    np.testing.assert_array_equal(closest_points_on_triangles(point, tri),
                                  closest_points_on_triangles(np.tile(point, (50, 1)), tri))
