"""build_tissue_wall: a closed, outward-wound solid behind an open airway surface."""

import tomllib

import numpy as np
import pytest
import trimesh

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_wall import boundary_edges, build_tissue_wall
from larynx_sim.models.errors import ParameterError
from tests.paths import SCANS

R, L, N_AROUND, N_RINGS = 20e-3, 40e-3, 64, 20  # open tube [m]
T = 1e-3  # wall thickness [m]


def open_cylinder(flip_every: int = 0) -> TriangleMesh:
    """Open tube along z, normals pointing away from the axis; optionally mis-wound faces."""
    th = np.linspace(0, 2 * np.pi, N_AROUND, endpoint=False)
    z = np.linspace(0, L, N_RINGS + 1)
    v = np.array([[R * np.cos(a), R * np.sin(a), zz] for zz in z for a in th])
    faces = []
    for j in range(N_RINGS):
        for i in range(N_AROUND):
            a, b = j * N_AROUND + i, j * N_AROUND + (i + 1) % N_AROUND
            faces += [[a, b, b + N_AROUND], [a, b + N_AROUND, a + N_AROUND]]
    f = np.array(faces, dtype=np.int64)
    if flip_every:
        f[::flip_every] = f[::flip_every, ::-1]
    return TriangleMesh(v, f)


def polygon_annulus_volume(r_in: float, r_out: float) -> float:
    """Volume between two regular N_AROUND-gon prisms of length L [m^3]."""
    k = 0.5 * N_AROUND * np.sin(2 * np.pi / N_AROUND)
    return k * (r_out**2 - r_in**2) * L


def as_trimesh(m: TriangleMesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(m.vertices, m.faces, process=False)


AXIS_POINT = np.array([0.0, 0.0, L / 2])


@pytest.mark.parametrize("flip_every", [0, 1, 3])
def test_open_tube_becomes_watertight_outward_solid(flip_every):
    tube = open_cylinder(flip_every)
    wall = build_tissue_wall(tube, AXIS_POINT, T)
    tm = as_trimesh(wall)
    assert tm.is_watertight and tm.is_winding_consistent
    assert len(boundary_edges(wall.faces)) == 0
    # Outward winding gives a positive volume; it equals the prism annulus exactly.
    assert tm.volume == pytest.approx(polygon_annulus_volume(R, R + T), rel=1e-9)
    area = tube.face_areas.sum()
    assert tm.volume == pytest.approx(area * T, rel=0.03)  # 1 + T / (2 R) = 1.025
    # Two layers plus one quad per boundary edge (two loops of N_AROUND edges).
    assert len(wall.faces) == 2 * len(tube.faces) + 2 * 2 * N_AROUND


def test_air_layer_is_the_input_and_offset_goes_away_from_the_lumen():
    tube = open_cylinder()
    wall = build_tissue_wall(tube, AXIS_POINT, T)
    n = len(tube.vertices)
    assert len(wall.vertices) == 2 * n
    np.testing.assert_array_equal(wall.vertices[:n], tube.vertices)
    radial = np.linalg.norm(wall.vertices[n:, :2], axis=1)
    np.testing.assert_allclose(radial, R + T, rtol=1e-9)
    np.testing.assert_array_equal(wall.vertices[n:, 2], tube.vertices[:, 2])


def test_air_side_faces_point_into_the_lumen():
    tube = open_cylinder(flip_every=2)
    wall = build_tissue_wall(tube, AXIS_POINT, T)
    tm = as_trimesh(wall)
    inner = np.arange(len(tube.faces))
    to_axis = -tm.triangles_center[inner, :2]
    assert np.all(np.einsum("ij,ij->i", tm.face_normals[inner, :2], to_axis) > 0)


def test_lumen_point_outside_the_tube_puts_the_wall_inside():
    tube = open_cylinder()
    outside = np.array([3 * R, 0.0, L / 2])  # the "air" is now around the tube
    wall = build_tissue_wall(tube, outside, T)
    n = len(tube.vertices)
    np.testing.assert_allclose(np.linalg.norm(wall.vertices[n:, :2], axis=1), R - T, rtol=1e-9)
    tm = as_trimesh(wall)
    assert tm.is_watertight
    assert tm.volume == pytest.approx(polygon_annulus_volume(R - T, R), rel=1e-9)


def test_offset_stops_half_way_to_a_surface_behind():
    inner = open_cylinder()
    gap = 0.8e-3  # a second sheet 0.8 mm behind the airway surface: less than 2 x T
    outer_v = inner.vertices * np.array([(R + gap) / R, (R + gap) / R, 1.0])
    n = len(inner.vertices)
    both = TriangleMesh(np.vstack([inner.vertices, outer_v]),
                        np.vstack([inner.faces, inner.faces + n]))
    wall = build_tissue_wall(both, AXIS_POINT, T)
    radial = np.linalg.norm(wall.vertices[2 * n:, :2], axis=1)
    np.testing.assert_allclose(radial[:n], R + gap / 2, rtol=1e-6)  # clamped
    np.testing.assert_allclose(radial[n:], R + gap + T, rtol=1e-6)  # nothing behind
    assert as_trimesh(wall).is_watertight


def test_closed_mesh_comes_back_unchanged():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.02)
    mesh = TriangleMesh(np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64))
    assert build_tissue_wall(mesh, np.zeros(3), T) is mesh


def test_zero_thickness_is_refused():
    with pytest.raises(ParameterError, match=r"wall thickness 0.0 m is not allowed: must be > 0"):
        build_tissue_wall(open_cylinder(), AXIS_POINT, 0.0)


def test_nan_thickness_is_refused():
    with pytest.raises(ParameterError, match=r"wall thickness nan m is not allowed"):
        build_tissue_wall(open_cylinder(), AXIS_POINT, float("nan"))


def test_non_finite_lumen_point_is_refused():
    with pytest.raises(ParameterError, match=r"lumen point \[0.0, nan, 0.0\] must be 3 finite"):
        build_tissue_wall(open_cylinder(), [0.0, float("nan"), 0.0], T)


def test_lumen_point_that_sees_nothing_is_refused():
    with pytest.raises(ParameterError, match=r"sees no part of the surface: it must lie inside"):
        build_tissue_wall(open_cylinder(), [100.0, 0.0, 0.0], T)


@pytest.mark.skipif(not SCANS.is_dir(), reason="shared scans not present")
@pytest.mark.parametrize("scan", ["larynx3_c1", "larynx5_c1", "larynx7a"])
def test_real_cropped_scans_close_into_walls(scan):
    from larynx_sim.models.anatomy.mesh_io import load_mesh

    cropped = load_mesh(SCANS / scan / "tissue_cropped.stl", "mm")
    entry = np.array(tomllib.loads((SCANS / scan / "anatomy.toml").read_text(encoding="utf-8"))["entry_point"]) * 1e-3
    wall = build_tissue_wall(cropped, entry, T)
    tm = as_trimesh(wall)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume == pytest.approx(cropped.face_areas.sum() * T, rel=0.05)
    # 4-8 % of the vertices have tissue less than 2 mm thick behind them: offset less.
    step = np.linalg.norm(wall.vertices[len(cropped.vertices):] - cropped.vertices, axis=1)
    assert 0.01 < (step < 0.999 * T).mean() < 0.15 and step.min() > 0
    # The closed shell (tissue.stl, 0.15-0.5 mm thick) lies behind the airway surface,
    # on the side of the offset: 0.1 mm behind is in it, 0.1 mm in front is not.
    shell = as_trimesh(load_mesh(SCANS / scan / "tissue.stl", "mm"))
    n = len(cropped.vertices)
    step = 0.1 * (wall.vertices[n:] - wall.vertices[:n])[::20]
    assert shell.contains(wall.vertices[:n:20] + step).mean() > 0.85
    assert shell.contains(wall.vertices[:n:20] - step).mean() < 0.05
