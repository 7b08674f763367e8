"""The paper protocol's camera pass (sim.coverage.camera_pass) on hand-made surfaces."""

import math

import numpy as np
import pytest

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.sim.coverage.camera_pass import camera_pass

MM = 1e-3


def square(z_mm: float, half_mm: float, n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A square of side 2 half_mm at height z_mm, facing the camera, as 2 n^2 triangles."""
    xs = np.linspace(-half_mm, half_mm, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    vertices = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z_mm)]) * MM
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return vertices, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def two_layers(near_z=10.0, far_z=20.0, far_n=8):
    v1, f1 = square(near_z, 30.0)
    v2, f2 = square(far_z, 30.0, far_n)
    mesh = TriangleMesh(np.concatenate([v1, v2]), np.concatenate([f1, f2 + len(v1)]).astype(np.int64))
    return mesh, len(f1)


CAMERA = np.eye(4)[None]  # at the origin, looking along +z


def run(mesh, reached, far=50 * MM, rays=4000, backend="embree"):
    return camera_pass(mesh, reached, CAMERA, rays, math.radians(42.5), far, np.random.default_rng(0), backend)


@pytest.mark.parametrize("backend", ["embree", "mujoco"])
def test_unreached_tissue_never_blocks_the_view(backend):
    mesh, n_near = two_layers()
    reached = np.zeros(len(mesh.faces), dtype=bool)
    reached[n_near:] = True  # only the far layer was lased
    seen = run(mesh, reached, backend=backend)
    assert not seen[:n_near].any()
    assert seen[n_near:].sum() > 0.2 * (len(mesh.faces) - n_near)


def test_a_reached_face_in_front_hides_the_one_behind():
    mesh, n_near = two_layers()
    seen = run(mesh, np.ones(len(mesh.faces), dtype=bool))
    assert seen[:n_near].sum() > 0 and not seen[n_near:].any()


def test_faces_with_a_vertex_beyond_range_are_not_candidates():
    mesh, n_near = two_layers(near_z=10.0, far_z=49.9, far_n=60)  # most far faces have a corner beyond 50 mm
    reached = np.zeros(len(mesh.faces), dtype=bool)
    reached[n_near:] = True
    seen = run(mesh, reached)
    corners = np.linalg.norm(mesh.vertices[mesh.faces[n_near:]], axis=2).max(axis=1)
    assert not seen[n_near:][corners > 50 * MM].any()
    assert seen[n_near:][corners <= 50 * MM].any()


def test_nothing_reached_nothing_seen():
    mesh, _ = two_layers()
    assert not run(mesh, np.zeros(len(mesh.faces), dtype=bool)).any()
