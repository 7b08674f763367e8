"""The tissue-volume grid (models.collision.tissue_volume) against exact tests on simple solids."""

import numpy as np
import pytest
import trimesh

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.collision.tissue_volume import build_tissue_volume, cached_tissue_volume

MM = 1e-3


def mesh_of(tm: trimesh.Trimesh, flip: bool = False) -> TriangleMesh:
    faces = np.asarray(tm.faces)[:, ::-1] if flip else np.asarray(tm.faces)
    return TriangleMesh(vertices=np.asarray(tm.vertices) * MM, faces=faces.astype(np.int64))


@pytest.fixture(scope="module")
def shell():
    """A hollow sphere: radius 5 mm, wall 0.8 mm (like a thin tissue shell)."""
    outer = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    inner = trimesh.creation.icosphere(subdivisions=4, radius=4.2)
    inner.invert()
    return mesh_of(trimesh.util.concatenate([outer, inner]))


def test_points_away_from_the_surface_are_classified_exactly(shell):
    volume = build_tissue_volume(shell, voxel=0.1 * MM)
    rng = np.random.default_rng(0)
    points = rng.uniform(-6 * MM, 6 * MM, (20000, 3))
    r = np.linalg.norm(points, axis=1)
    truth = (r > 4.2 * MM) & (r < 5.0 * MM)
    # The faceted sphere lies within 0.02 mm of the true one; a voxel is 0.1 mm.
    clear = (np.abs(r - 4.2 * MM) > 0.2 * MM) & (np.abs(r - 5.0 * MM) > 0.2 * MM)
    got = volume.contains(points)
    assert np.array_equal(got[clear], truth[clear])
    assert truth[clear].sum() > 1000  # the test sees tissue, not only air


def test_winding_does_not_matter(shell):
    flipped = TriangleMesh(shell.vertices, shell.faces[:, ::-1].copy())
    a, b = build_tissue_volume(shell, 0.2 * MM), build_tissue_volume(flipped, 0.2 * MM)
    assert np.array_equal(a.blocks, b.blocks) and np.array_equal(a.fine, b.fine)


def test_outside_the_grid_is_air_and_distance_bound_is_a_lower_bound(shell):
    volume = build_tissue_volume(shell, voxel=0.1 * MM)
    far = np.array([[50 * MM, 0, 0], [0, -1.0, 0]])
    assert not volume.contains(far).any()
    assert np.all(volume.distance_bound(far) >= np.linalg.norm(far, axis=1) - 5.8 * MM)
    rng = np.random.default_rng(1)
    points = rng.uniform(-8 * MM, 8 * MM, (5000, 3))
    r = np.linalg.norm(points, axis=1)
    true_distance = np.where((r > 4.2 * MM) & (r < 5 * MM), 0.0, np.minimum(np.abs(r - 4.2 * MM), np.abs(r - 5 * MM)))
    assert np.all(volume.distance_bound(points) <= true_distance + 0.03 * MM)
    assert volume.distance_bound(np.zeros((1, 3)))[0] > 1.5 * MM  # the hollow centre is 4.2 mm from tissue


def test_cache_round_trip_and_damaged_file(shell, tmp_path, monkeypatch):
    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path))
    first = cached_tissue_volume(shell, 0.2 * MM)
    files = list((tmp_path / "volume").glob("*.npz"))
    assert len(files) == 1
    again = cached_tissue_volume(shell, 0.2 * MM)
    assert np.array_equal(first.fine, again.fine) and np.array_equal(first.clearance, again.clearance)
    files[0].write_bytes(files[0].read_bytes()[:100])  # truncated
    rebuilt = cached_tissue_volume(shell, 0.2 * MM)
    assert np.array_equal(first.blocks, rebuilt.blocks)
