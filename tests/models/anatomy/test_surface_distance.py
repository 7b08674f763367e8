import numpy as np

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.anatomy.surface_distance import SurfaceDistance, area_samples
from larynx_sim.models.anatomy.surfaces import TriangleMesh, closest_points_on_triangles


def test_distances_are_exact_against_every_face():
    mesh = build_phantom("phantom-2").scored
    rng = np.random.default_rng(0)
    lo, hi = mesh.bounds
    points = lo + rng.random((200, 3)) * (hi - lo)
    tri = mesh.vertices[mesh.faces]
    brute = np.array([np.linalg.norm(closest_points_on_triangles(p, tri) - p, axis=1).min() for p in points])
    assert np.allclose(SurfaceDistance(mesh).distances(points), brute, atol=1e-12)


def test_a_big_face_is_cut_into_proxies_and_the_cap_only_loosens_far_points():
    square = TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    d = SurfaceDistance(square)
    points = np.array([[0.5, 0.5, 0.2], [0.99, 0.01, 0.001], [3.0, 0.5, 0.0]])
    assert np.allclose(d.distances(points), [0.2, 0.001, 2.0])
    capped = d.distances(points, cap=0.5)
    assert np.allclose(capped[:2], [0.2, 0.001]) and capped[2] >= 0.5


def test_area_samples_spread_the_area_evenly():
    mesh = build_phantom("phantom-1").scored
    points, weights = area_samples(mesh, 0.1e-3)
    assert np.isclose(weights.sum(), mesh.face_areas.sum())
    assert abs(len(points) - mesh.face_areas.sum() / 0.01e-6) / len(points) < 0.1
