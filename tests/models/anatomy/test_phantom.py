"""The built-in phantoms: API, mesh validity, anatomy dimensions, endoscope access.

Measurements are taken on the mesh itself (plane sections, ray casts), in millimetres.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree
import trimesh

from larynx_sim.models.anatomy.phantom import PHANTOM_NAMES, build_phantom
from larynx_sim.models.anatomy.surfaces import REGION_NAMES, Anatomy
from larynx_sim.models.errors import ParameterError

MM = 1e3  # mm per m
SCOPE_RADIUS_MM = 5.38 / 2


@pytest.fixture(scope="module", params=PHANTOM_NAMES)
def phantom(request) -> Anatomy:
    return build_phantom(request.param)


def _tm(anatomy: Anatomy) -> trimesh.Trimesh:
    """The tissue mesh in millimetres, unprocessed (same vertex and face order)."""
    return trimesh.Trimesh(anatomy.tissue.vertices * MM, anatomy.tissue.faces, process=False)


def _section(mesh, z):
    """Segments (n, 2, 3) of the horizontal section at height z [mm]."""
    return trimesh.intersections.mesh_plane(mesh, [0, 0, 1], [0, 0, z])


def _section_area(seg):
    """Area [mm^2] of a section star-shaped about the axis (sum of wedges)."""
    a, b = seg[:, 0], seg[:, 1]
    return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()


def _coronal_profile(mesh):
    """(z, x) of the left wall in the plane y = 0, sorted by z [mm]."""
    seg = trimesh.intersections.mesh_plane(mesh, [0, 1, 0], [0, 1e-4, 0])
    pts = seg.reshape(-1, 3)
    pts = pts[pts[:, 0] > 0]
    return pts[np.argsort(pts[:, 2])][:, [2, 0]]


def _landmarks(mesh):
    """Heights and half-widths [mm] of the true-fold edge, ventricle, false-fold edge."""
    prof = _coronal_profile(mesh)
    z, x = prof[:, 0], prof[:, 1]
    inner = (z > z.min() + 3) & (z < z.max() - 3)
    g = np.flatnonzero(inner)[np.argmin(x[inner])]
    above = (z > z[g]) & (z < z[g] + 8)
    v = np.flatnonzero(above)[np.argmax(x[above])]
    over = (z > z[v]) & (z < z[v] + 8)
    f = np.flatnonzero(over)[np.argmin(x[over])]
    pouch = (z > z[g]) & (z < z[f]) & (x > x[f])
    return {"z_true": z[g], "x_true": x[g], "z_vent": z[v], "x_vent": x[v],
            "z_false": z[f], "x_false": x[f],
            "vent_height": z[pouch].max() - z[pouch].min()}


def _glottis(mesh):
    """Length (AP), width (lateral) [mm] and area [mm^2] of the narrowest section."""
    lm = _landmarks(mesh)
    zs = np.linspace(lm["z_true"] - 1.0, lm["z_true"] + 1.0, 21)
    z = zs[np.argmin([_section_area(_section(mesh, zi)) for zi in zs])]
    seg = _section(mesh, z)
    p = seg.reshape(-1, 3)
    return np.ptp(p[:, 1]), np.ptp(p[:, 0]), _section_area(seg)


# ---------------------------------------------------------------- API


def test_unknown_name_is_refused_in_one_line():
    for bad in ("phantom-3", "", None, 1):
        with pytest.raises(ParameterError) as err:
            build_phantom(bad)
        msg = str(err.value)
        assert "\n" not in msg and repr(bad) in msg
        assert all(n in msg for n in PHANTOM_NAMES)


def test_fields(phantom):
    assert phantom.name in PHANTOM_NAMES and phantom.source == "built-in"
    assert phantom.scored is phantom.tissue
    assert phantom.region_names == REGION_NAMES
    np.testing.assert_array_equal(phantom.start_configuration, np.zeros(6))
    np.testing.assert_array_equal(phantom.entry_direction, [0.0, 0.0, -1.0])
    assert phantom.entry_point[:2].tolist() == [0.0, 0.0]
    assert phantom.tissue.vertices.dtype == np.float64
    assert phantom.tissue.faces.dtype == np.int64
    assert phantom.scored_regions.dtype == np.int8
    assert phantom.scored_regions.shape == (len(phantom.tissue.faces),)


def test_deterministic_and_distinct():
    for name in PHANTOM_NAMES:
        a, b = build_phantom(name), build_phantom(name)
        assert a.tissue.digest() == b.tissue.digest()
        np.testing.assert_array_equal(a.scored_regions, b.scored_regions)
        np.testing.assert_array_equal(a.fiducials, b.fiducials)
        np.testing.assert_array_equal(a.entry_point, b.entry_point)
    one, two = (build_phantom(n).tissue.digest() for n in PHANTOM_NAMES)
    assert one != two


# ---------------------------------------------------------------- mesh validity


def test_one_open_manifold_tube(phantom):
    mesh = _tm(phantom)
    assert 20_000 <= len(mesh.faces) <= 60_000
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() <= 2
    assert mesh.is_winding_consistent
    parts = trimesh.graph.connected_components(mesh.face_adjacency,
                                               nodes=np.arange(len(mesh.faces)))
    assert len(parts) == 1
    once = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    boundary = mesh.edges_sorted[once]
    loops = trimesh.graph.connected_components(boundary)
    assert len(loops) == 2
    heights = sorted(float(np.ptp(mesh.vertices[list(lp), 2])) for lp in loops)
    assert heights[1] < 1e-9  # each loop is flat: the top and bottom rims
    loop_z = sorted(float(mesh.vertices[list(lp)[0], 2]) for lp in loops)
    assert loop_z == pytest.approx([mesh.bounds[0, 2], mesh.bounds[1, 2]])


def test_no_degenerate_faces(phantom):
    assert phantom.tissue.face_areas.min() > 1e-10  # m^2, i.e. 1e-4 mm^2
    assert np.isfinite(phantom.tissue.vertices).all()


def test_normals_point_into_the_lumen(phantom):
    mesh = _tm(phantom)
    c = mesh.triangles_center
    to_axis = -c.copy()
    to_axis[:, 2] = 0.0
    assert ((mesh.face_normals * to_axis).sum(axis=1) > 0).all()


def _segment_hits(p, q, tri):
    """Möller-Trumbore: does segment p-q cross triangle tri (all (n, 3)/(n, 3, 3))?"""
    d = q - p
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(d, e2)
    det = (e1 * h).sum(1)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p - tri[:, 0]
    u = inv * (s * h).sum(1)
    qv = np.cross(s, e1)
    v = inv * (d * qv).sum(1)
    t = inv * (e2 * qv).sum(1)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def test_no_self_intersections(phantom):
    mesh = _tm(phantom)
    tri = mesh.triangles
    centre = tri.mean(axis=1)
    reach = np.linalg.norm(tri - centre[:, None], axis=2).max()
    assert reach < 1.5  # mm: no face is large (and the neighbour search stays small)
    pairs = cKDTree(centre).query_pairs(2.0 * reach, output_type="ndarray")
    f = mesh.faces
    shared = (f[pairs[:, 0]][:, :, None] == f[pairs[:, 1]][:, None, :]).any(axis=(1, 2))
    pairs = pairs[~shared]
    assert len(pairs) > 10_000  # the check did look at near neighbours
    for a, b in ((0, 1), (1, 0)):
        edge_tri, other = tri[pairs[:, a]], tri[pairs[:, b]]
        for i, j in ((0, 1), (1, 2), (2, 0)):
            assert not _segment_hits(edge_tri[:, i], edge_tri[:, j], other).any()


def test_self_intersection_check_detects_a_crossing():
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    below, above = np.array([[0.2, 0.2, -1.0]]), np.array([[0.2, 0.2, 1.0]])
    assert _segment_hits(below, above, tri).all()
    assert not _segment_hits(below + 0.6, above + 0.6, tri).any()  # beside the triangle


# ---------------------------------------------------------------- regions


def test_every_region_present_and_ordered_bottom_to_top(phantom):
    areas = phantom.tissue.face_areas
    z = phantom.tissue.vertices[phantom.tissue.faces, 2].mean(axis=1)
    heights = []
    for k in range(len(REGION_NAMES)):
        sel = phantom.scored_regions == k
        assert areas[sel].sum() > 0.1e-4  # > 0.1 cm^2
        heights.append(z[sel].mean())
    order = ["subglottis", "vocal_folds_inferior", "vocal_folds_superior", "ventricles",
             "false_folds", "supraglottis"]
    assert np.all(np.diff([heights[REGION_NAMES.index(n)] for n in order]) > 0)


def test_fold_surfaces_face_the_right_way(phantom):
    mesh = _tm(phantom)
    nz = mesh.face_normals[:, 2]
    lateral = np.abs(mesh.triangles_center[:, 0]) > np.abs(mesh.triangles_center[:, 1])
    for name, sign in (("vocal_folds_superior", 1), ("vocal_folds_inferior", -1)):
        sel = (phantom.scored_regions == REGION_NAMES.index(name)) & lateral
        assert np.mean(sign * nz[sel] > 0) > 0.95
    roof = (phantom.scored_regions == REGION_NAMES.index("ventricles")) & lateral & (nz < 0)
    assert roof.sum() > 100  # the ventricle has a downward-facing roof


def test_ventricles_extend_beyond_both_fold_edges(phantom):
    lm = _landmarks(_tm(phantom))
    assert lm["x_vent"] > lm["x_false"] + 2.0
    assert lm["x_vent"] > lm["x_true"] + 2.0
    assert lm["z_true"] < lm["z_vent"] < lm["z_false"]
    # The faces labelled ventricles lie in the recess, lateral to the false-fold edge.
    v = phantom.tissue.vertices * MM
    f = phantom.tissue.faces[phantom.scored_regions == REGION_NAMES.index("ventricles")]
    col = np.unique(f)
    col = col[(np.abs(v[col, 1]) < 1e-9) & (v[col, 0] > 0)]
    assert v[col, 0].min() > lm["x_false"] - 0.3


def test_ventricles_are_hidden_from_the_entry_point(phantom):
    """Little of the ventricle is in straight line of sight from the entry point."""
    mesh = _tm(phantom)
    eye = phantom.entry_point * MM
    seen = {}
    for name in ("ventricles", "vocal_folds_superior"):
        idx = np.flatnonzero(phantom.scored_regions == REGION_NAMES.index(name))
        target = mesh.triangles_center[idx]
        d = target - eye
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        hit = mesh.ray.intersects_first(np.repeat(eye[None], len(idx), 0), d)
        w = mesh.area_faces[idx]
        seen[name] = w[hit == idx].sum() / w.sum()
    assert seen["ventricles"] < 0.3
    assert seen["vocal_folds_superior"] > 0.6


# ---------------------------------------------------------------- dimensions

# Published adult ranges (see models.anatomy.phantom): (phantom-1 male, phantom-2 female) [mm].
GLOTTIS_LENGTH = {"phantom-1": (15.0, 20.0), "phantom-2": (9.0, 13.0)}  # Sundberg 1987
GLOTTIS_WIDTH = (5.7, 10.1)  # Brancatisano et al. 1983, tidal breathing
GLOTTIS_AREA_MAX = 126.0  # mm^2, same source
TRACHEA = {"phantom-1": (13.0, 25.0), "phantom-2": (10.0, 21.0)}  # Breatnach et al. 1984
VENTRICLE_HEIGHT = (2.5, 5.5)  # ~3 mm at rest to ~5 mm in phonation (Acta Oto-Laryngol 1967)
FOLD_SPACING = (3.0, 8.0)  # derived: ventricle height plus the rounded fold edges
TOTAL_AREA_CM2 = (15.5, 28.8)  # scored surfaces of the Bailly et al. 2018 larynges


def test_glottis_is_an_open_slit_in_range(phantom):
    length, width, area = _glottis(_tm(phantom))
    assert GLOTTIS_LENGTH[phantom.name][0] <= length <= GLOTTIS_LENGTH[phantom.name][1]
    assert GLOTTIS_WIDTH[0] <= width <= GLOTTIS_WIDTH[1]
    assert length > 1.5 * width  # slit-like
    # Open (not closed at the folds); about the tidal-breathing glottic area 70-126 mm^2
    # (Brancatisano et al. 1983, men and women pooled), a smaller woman a little below.
    assert 50.0 <= area <= GLOTTIS_AREA_MAX


def test_subglottis_is_round_and_in_range(phantom):
    mesh = _tm(phantom)
    p = _section(mesh, mesh.bounds[0, 2] + 1.0).reshape(-1, 3)
    lateral, ap = np.ptp(p[:, 0]), np.ptp(p[:, 1])
    lo, hi = TRACHEA[phantom.name]
    assert lo <= lateral <= hi and lo <= ap <= hi
    assert abs(lateral - ap) < 0.05 * lateral
    assert 15.0 <= lateral <= 20.0


def test_folds_and_ventricle_heights_in_range(phantom):
    lm = _landmarks(_tm(phantom))
    assert FOLD_SPACING[0] <= lm["z_false"] - lm["z_true"] <= FOLD_SPACING[1]
    assert VENTRICLE_HEIGHT[0] <= lm["vent_height"] <= VENTRICLE_HEIGHT[1]
    assert lm["x_false"] > lm["x_true"]  # false folds stand wider apart than the true folds


def test_total_area_in_range(phantom):
    area_cm2 = phantom.tissue.face_areas.sum() * 1e4
    assert TOTAL_AREA_CM2[0] <= area_cm2 <= TOTAL_AREA_CM2[1]


def test_phantom_1_is_larger_than_phantom_2():
    big, small = (_tm(build_phantom(n)) for n in PHANTOM_NAMES)
    assert big.area > 1.1 * small.area
    assert (np.ptp(big.bounds, axis=0) > np.ptp(small.bounds, axis=0)).all()
    gb, gs = _glottis(big), _glottis(small)
    assert gb[0] > gs[0] and gb[1] > gs[1]
    db = np.ptp(_section(big, big.bounds[0, 2] + 1.0).reshape(-1, 3)[:, 0])
    ds = np.ptp(_section(small, small.bounds[0, 2] + 1.0).reshape(-1, 3)[:, 0])
    assert db > ds


# ---------------------------------------------------------------- endoscope access


def test_straight_scope_clears_the_wall_for_20_mm(phantom):
    mesh = _tm(phantom)
    tip = phantom.entry_point * MM
    path = tip + np.outer(np.linspace(0.0, 20.0, 161), phantom.entry_direction)
    _, dist, _ = trimesh.proximity.closest_point(mesh, path)
    assert dist.min() >= SCOPE_RADIUS_MM
    # ...and the scope path runs inside the airway, between the rims.
    assert mesh.bounds[0, 2] < path[:, 2].min() and path[:, 2].max() < mesh.bounds[1, 2]


def test_true_folds_within_camera_range(phantom):
    lm = _landmarks(_tm(phantom))
    depth = phantom.entry_point[2] * MM - lm["z_true"]
    assert 15.0 <= depth <= 35.0


def test_fiducials_on_the_wall_and_not_coplanar(phantom):
    fid = phantom.fiducials * MM
    assert fid.shape == (4, 3)
    _, dist, _ = trimesh.proximity.closest_point(_tm(phantom), fid)
    assert dist.max() < 1e-6
    volume = abs(np.linalg.det(fid[1:] - fid[0])) / 6.0
    assert volume > 50.0  # mm^3
    assert len(np.unique(np.round(fid[:, 2], 3))) == 4
