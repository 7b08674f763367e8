"""Ray engine: both backends on hand-made meshes, the phantom and a real scan; visibility."""

import tomllib

import numpy as np
import pytest
import trimesh

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.scene.rays import (
    BACKENDS,
    EmbreeRayEngine,
    MujocoRayEngine,
    RayEngine,
    RayHits,
    make_ray_engine,
    visible_from,
)
from tests.paths import SCANS

SCAN = "larynx3_c1"
MM = 1e-3  # m per mm


def _engines(mesh):
    return [make_ray_engine(mesh, b) for b in BACKENDS]


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _square(z=0.0, half=0.01, offset=(0.0, 0.0, 0.0)):
    """Two triangles: the square |x|, |y| <= half at height z [m], shifted by offset."""
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return TriangleMesh(v + offset, np.array([[0, 1, 2], [0, 2, 3]]))


@pytest.fixture(scope="module")
def phantom():
    return build_phantom("phantom-1")


@pytest.fixture(scope="module")
def phantom_engines(phantom):
    return {b: make_ray_engine(phantom.scored, b) for b in BACKENDS}


def _origins_along(entry, direction, n_origins, per_origin):
    """Ray origins on the segment entry -> entry + 25 mm * direction, rays in runs."""
    s = np.linspace(0.0, 25.0 * MM, n_origins)
    return np.repeat(entry + s[:, None] * _unit(direction), per_origin, axis=0)


def _random_directions(n, seed):
    return _unit(np.random.default_rng(seed).normal(size=(n, 3)))


# --- the interface on hand-made meshes ---------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
def test_known_hit_distance(backend):
    offset = (0.03, -0.02, 0.05)  # off the origin, as scans are
    eng = make_ray_engine(_square(offset=offset), backend)
    assert isinstance(eng, RayEngine)
    o = np.array([[0.003, 0.002, 0.5e-3], [0.003, 0.002, -0.7e-3], [-0.004, 0.001, 0.01]])
    o = o + offset
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 2.0], [0.0, 0.0, -1.0]])  # not normalised
    h = eng.first_hits(o, d, 1.0)
    assert isinstance(h, RayHits) and h.face.dtype == np.int64
    np.testing.assert_array_equal(h.face, [0, 0, 1])  # y > x is face 1; back side hits too
    np.testing.assert_allclose(h.distance, [0.5e-3, 0.7e-3, 0.01], rtol=1e-12)
    np.testing.assert_allclose(h.point[:, 2], offset[2], atol=1e-15)
    np.testing.assert_allclose(h.point[:, :2], o[:, :2], atol=1e-15)


@pytest.mark.parametrize("backend", BACKENDS)
def test_distances_are_double_precision(backend):
    """Float32 inside the backends, float64 out: far-off plane, random oblique rays."""
    z0, offset = 0.3, np.array([0.5, -0.4, 0.0])
    eng = make_ray_engine(_square(z=z0, half=0.05, offset=offset), backend)
    rng = np.random.default_rng(0)
    o = offset + np.c_[rng.uniform(-0.01, 0.01, (500, 2)), rng.uniform(0.31, 0.33, 500)]
    d = _unit(np.c_[rng.uniform(-0.3, 0.3, (500, 2)), -np.ones(500)])
    h = eng.first_hits(o, d, 1.0)
    assert np.all(h.hit)
    np.testing.assert_allclose(h.distance, (z0 - o[:, 2]) / d[:, 2], rtol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_miss_and_range(backend):
    eng = make_ray_engine(_square(), backend)
    o = np.array([0.001, 0.002, 0.004])
    d = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    # Sideways and upwards miss; downwards hits at 4 mm.
    h = eng.first_hits(o, d, 1.0)
    np.testing.assert_array_equal(h.face[:2], [-1, -1])
    assert np.all(np.isinf(h.distance[:2])) and np.all(np.isnan(h.point[:2]))
    np.testing.assert_array_equal(h.hit, [False, False, True, True])
    # A hit beyond max_distance is dropped; one just inside is kept.
    far = eng.first_hits(o, d[2:], 3.999e-3)
    np.testing.assert_array_equal(far.face, [-1, -1])
    assert np.all(np.isinf(far.distance))
    near = eng.first_hits(o, d[2:], 4.0e-3 + 1e-12)
    assert np.all(near.hit)
    assert eng.first_hits(o, np.zeros((0, 3)), 1.0).face.shape == (0,)


@pytest.mark.parametrize("backend", BACKENDS)
def test_first_of_several_hits(backend):
    """Stacked squares: the nearer one wins; unreferenced ids map to the input faces."""
    a, b = _square(z=0.0), _square(z=0.002)
    mesh = TriangleMesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + 4]))
    eng = make_ray_engine(mesh, backend)
    h = eng.first_hits([0.003, 0.001, 0.005], [[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]], 1.0)
    np.testing.assert_array_equal(h.face, [2, 2])
    up = eng.first_hits([0.003, 0.001, -0.005], [[0.0, 0.0, 1.0]], 1.0)
    np.testing.assert_array_equal(up.face, [0])
    np.testing.assert_allclose(up.distance, [0.005], rtol=1e-12)


def test_mujoco_uses_triangles_not_the_convex_hull():
    """An open cup: a ray through the open top reaches the bottom, not the hull's lid."""
    v = 0.01 * np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0],
                         [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)
    f = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                  [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    cup = TriangleMesh(v + [0.02, 0.0, 0.01], f)
    for eng in _engines(cup):
        h = eng.first_hits([0.022, 0.001, 0.04], [[0.0, 0.0, -1.0], [1.0, 0.0, -1.0]], 1.0)
        np.testing.assert_array_equal(h.face[0], 0)  # bottom, face 0 holds x > y
        np.testing.assert_allclose(h.distance[0], 0.03, rtol=1e-12)
        # From inside, sideways: the wall at x = +1 cm.
        side = eng.first_hits([0.022, 0.001, 0.015], [[1.0, 0.0, 0.0]], 1.0)
        np.testing.assert_allclose(side.distance, [0.008], rtol=1e-12)


def test_bad_input_and_backend():
    eng = EmbreeRayEngine(_square())
    for o, d, m in [([0, 0, 1], [[0, 0, 0]], 1.0), ([[0, 0, 1]] * 2, [[0, 0, 1]] * 3, 1.0),
                    ([0, 0, np.nan], [[0, 0, 1]], 1.0), ([0, 0, 1], [[0, 0, 1]], 0.0),
                    ([0, 0, 1], [[0, 0, 1]], np.nan), ([0, 0, 1], [0, 0, 1], 1.0)]:
        with pytest.raises(ParameterError):
            eng.first_hits(o, d, m)
    with pytest.raises(ParameterError, match="unknown ray backend"):
        make_ray_engine(_square(), "optix")
    with pytest.raises(ParameterError):
        MujocoRayEngine(TriangleMesh(np.zeros((3, 3)), np.array([[0, 1, 5]])))
    assert isinstance(make_ray_engine(_square()), EmbreeRayEngine)  # the default


# --- the two backends agree ----------------------------------------------------------------

def _assert_agree(engines, origins, dirs, max_distance, min_hit_fraction):
    hits = [e.first_hits(origins, dirs, max_distance) for e in engines]
    a, b = hits
    agree = a.face == b.face
    assert agree.mean() >= 0.999, f"faces agree on {agree.mean():.5f} of the rays"
    assert a.hit.mean() >= min_hit_fraction
    same = agree & a.hit
    np.testing.assert_allclose(a.distance[same], b.distance[same], rtol=0, atol=1e-12)
    # Where they differ it is nearly always a tie on a shared edge (same distance); rarely
    # a float32 ray slips through an edge (Embree's test is not watertight) to a far face.
    with np.errstate(invalid="ignore"):
        tie = ~agree & (np.abs(a.distance - b.distance) <= 1e-7)
    slips = np.count_nonzero(~agree & ~tie)
    assert slips <= max(2, 1e-4 * len(dirs)), f"{slips} rays hit faces at other distances"
    return a


def test_backends_agree_on_the_phantom(phantom, phantom_engines):
    origins = _origins_along(phantom.entry_point, phantom.entry_direction, 50, 1000)
    dirs = _random_directions(len(origins), seed=1)
    h = _assert_agree(list(phantom_engines.values()), origins, dirs, 0.2, 0.8)
    # Hit points lie on their faces.
    mesh = phantom.scored
    tri = mesh.vertices[mesh.faces[h.face[h.hit]]]
    n = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    gap = np.einsum("ij,ij->i", h.point[h.hit] - tri[:, 0], n)
    assert np.abs(gap).max() < 1e-12


def _scan():
    folder = SCANS / SCAN
    if not (folder / "tissue_cropped.stl").is_file():
        pytest.skip(f"real scans not present ({folder})")
    tm = trimesh.load(folder / "tissue_cropped.stl", process=False)
    info = tomllib.loads((folder / "anatomy.toml").read_text(encoding="utf-8"))
    assert info["units"] == "mm"
    mesh = TriangleMesh(np.asarray(tm.vertices) * MM, np.asarray(tm.faces, dtype=np.int64))
    entry = np.array(info["entry_point"]) * MM
    return mesh, entry, np.array(info["tip_base"]) * MM - entry


def test_backends_agree_on_a_real_scan():
    mesh, entry, direction = _scan()
    origins = _origins_along(entry, direction, 100, 1000)  # 100,000 rays
    dirs = _random_directions(len(origins), seed=2)
    _assert_agree(_engines(mesh), origins, dirs, 0.2, 0.6)


def test_laser_range_on_a_real_scan():
    """The 3 mm laser range: both backends drop the same far hits."""
    mesh, entry, direction = _scan()
    origins = _origins_along(entry, direction, 20, 1000)
    dirs = _random_directions(len(origins), seed=3)
    h = _assert_agree(_engines(mesh), origins, dirs, 3.0 * MM, 0.05)
    assert np.all(h.distance[h.hit] <= 3.0 * MM)


# --- camera visibility ---------------------------------------------------------------------

FOV, NEAR, FAR = np.deg2rad(85.0), 3.0 * MM, 50.0 * MM


def _centroids(mesh):
    return mesh.vertices[mesh.faces].mean(axis=1)


def test_visibility_cone_and_range():
    wall = _square(z=0.0, half=0.2)
    eng = make_ray_engine(wall)
    cam = np.array([0.0, 0.0, 0.01])
    # On the wall, 10 mm below the camera: on axis, 40 deg and 45 deg off axis.
    pts = np.array([[0.0, 0.0, 0.0], [0.01 * np.tan(np.deg2rad(40)), 0.0, 0.0],
                    [0.0, 0.01 * np.tan(np.deg2rad(45)), 0.0]])
    seen = visible_from(eng, cam, pts, np.array([0, 0, -1]), [0, 0, -1], FOV, NEAR, FAR)
    np.testing.assert_array_equal(seen, [True, True, False])
    # Range: 10 mm is beyond far = 9 mm, inside near = 11 mm.
    assert not visible_from(eng, cam, pts[:1], [0], [0, 0, -1], FOV, NEAR, 9.0 * MM).any()
    assert not visible_from(eng, cam, pts[:1], [0], [0, 0, -1], FOV, 11.0 * MM, FAR).any()
    # Looking away.
    assert not visible_from(eng, cam, pts[:1], [0], [0, 0, 1], FOV, NEAR, FAR).any()
    with pytest.raises(ParameterError):
        visible_from(eng, cam, pts, [0, 0], [0, 0, -1], FOV, NEAR, FAR)
    with pytest.raises(ParameterError):
        visible_from(eng, cam, pts, [0, 0, 0], [0, 0, -1], FOV, FAR, NEAR)


@pytest.mark.parametrize("backend", BACKENDS)
def test_visibility_synthetic_occluder(backend):
    """A 4 mm square 5 mm below the camera hides exactly its shadow on the wall."""
    wall, cover = _square(z=0.0, half=0.03), _square(z=0.015, half=0.002)
    mesh = TriangleMesh(np.vstack([wall.vertices, cover.vertices]),
                        np.vstack([wall.faces, cover.faces + 4]))
    eng = make_ray_engine(mesh, backend)
    cam = np.array([0.0, 0.0, 0.02])
    rng = np.random.default_rng(4)
    pts = np.c_[rng.uniform(-0.015, 0.015, (4000, 2)), np.zeros(4000)]
    faces = np.where(pts[:, 1] > pts[:, 0], 1, 0)
    seen = visible_from(eng, cam, pts, faces, [0, 0, -1], FOV, NEAR, FAR)
    in_shadow = np.all(np.abs(pts[:, :2] * 0.25) <= 0.002, axis=1)  # scaled to z = 15 mm
    in_cone = np.hypot(pts[:, 0], pts[:, 1]) <= 0.02 * np.tan(FOV / 2)
    np.testing.assert_array_equal(seen, in_cone & ~in_shadow)
    assert in_shadow.sum() > 50 and seen.sum() > 1000
    # Unknown faces (-1): the distance test alone decides, with the same result.
    unknown = visible_from(eng, cam, pts, np.full(4000, -1), [0, 0, -1], FOV, NEAR, FAR)
    np.testing.assert_array_equal(unknown, seen)


def test_visibility_on_the_phantom(phantom, phantom_engines):
    """From the entry point looking down the airway: the false folds hide the ventricles."""
    mesh = phantom.scored
    pts, faces = _centroids(mesh), np.arange(len(mesh.faces))
    cam, view = phantom.entry_point, phantom.entry_direction
    seen = {b: visible_from(e, cam, pts, faces, view, FOV, NEAR, FAR)
            for b, e in phantom_engines.items()}
    assert np.mean(seen["embree"] == seen["mujoco"]) > 0.999
    s = seen["embree"]
    v = pts - cam
    dist = np.linalg.norm(v, axis=1)
    in_view = (v @ view >= dist * np.cos(FOV / 2)) & (dist >= NEAR) & (dist <= FAR)
    assert np.all(in_view[s])
    assert 0.1 < s.sum() / in_view.sum() < 0.95  # some of the view is occluded

    def region(name):
        return phantom.scored_regions == phantom.region_names.index(name)

    # Facing the camera: every face in view is seen.
    for name in ("false_folds", "vocal_folds_superior"):
        assert np.all(s[region(name) & in_view]) and np.any(s[region(name)])
    # Recessed under the false folds: most ventricle faces are in view but hidden.
    ventricles = region("ventricles")
    assert in_view[ventricles].mean() > 0.9 and s[ventricles].mean() < 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_camera_per_point_sees_what_each_camera_alone_sees(backend):
    """Target planning's form: one camera (position, view) per point gives, point by
    point, the one-camera answer; one camera broadcast to every point gives the same too."""
    wall, cover = _square(z=0.0, half=0.03), _square(z=0.015, half=0.002)
    mesh = TriangleMesh(np.vstack([wall.vertices, cover.vertices]), np.vstack([wall.faces, cover.faces + 4]))
    eng = make_ray_engine(mesh, backend)
    rng = np.random.default_rng(5)
    pts = np.c_[rng.uniform(-0.015, 0.015, (300, 2)), np.zeros(300)]
    faces = np.where(pts[:, 1] > pts[:, 0], 1, 0)
    cams = np.c_[rng.uniform(-0.004, 0.004, (300, 2)), rng.uniform(0.018, 0.03, 300)]
    views = np.c_[rng.normal(0.0, 0.2, (300, 2)), -np.ones(300)]
    each = visible_from(eng, cams, pts, faces, views, FOV, NEAR, FAR)
    alone = [visible_from(eng, c, p[None], [f], v, FOV, NEAR, FAR)[0] for c, p, f, v in zip(cams, pts, faces, views)]
    np.testing.assert_array_equal(each, alone)
    assert 0 < each.sum() < len(each)  # some hidden by the cover or outside a cone, some seen
    one = visible_from(eng, cams[0], pts, faces, views[0], FOV, NEAR, FAR)
    np.testing.assert_array_equal(visible_from(eng, np.tile(cams[0], (300, 1)), pts, faces,
                                               np.tile(views[0], (300, 1)), FOV, NEAR, FAR), one)
    with pytest.raises(ParameterError, match="one camera or one per point"):
        visible_from(eng, cams[:2], pts, faces, views[0], FOV, NEAR, FAR)
