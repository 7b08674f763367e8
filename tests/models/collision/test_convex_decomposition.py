"""decompose: convex hulls in metres covering a small synthetic wall, cached on disk."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import ConvexHull
import trimesh

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_wall import build_tissue_wall
from larynx_sim.models.collision import convex_decomposition as cd
from larynx_sim.models.collision.convex_decomposition import (
    DecompositionParams,
    HullSet,
    cache_key,
    convex_hull_mesh,
    decompose,
)
from larynx_sim.models.errors import ParameterError

R, L, T = 10e-3, 10e-3, 1e-3  # ring wall: inner radius, length, thickness [m]
CHEAP = DecompositionParams(threshold=0.05, resolution=1000, mcts_nodes=10,
                            mcts_iterations=60, mcts_max_depth=2)


def ring_wall(n_around: int = 48, n_rings: int = 10) -> TriangleMesh:
    """A closed tube wall (about 2,100 faces) around the z axis, air inside."""
    th = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, L, n_rings + 1)
    v = np.array([[R * np.cos(a), R * np.sin(a), zz] for zz in z for a in th])
    f = []
    for j in range(n_rings):
        for i in range(n_around):
            a, b = j * n_around + i, j * n_around + (i + 1) % n_around
            f += [[a, b, b + n_around], [a, b + n_around, a + n_around]]
    return build_tissue_wall(TriangleMesh(v, np.array(f)), [0, 0, L / 2], T)


@pytest.fixture(scope="module")
def wall() -> TriangleMesh:
    return ring_wall()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / "coacd"


@pytest.fixture(scope="module")
def hulls(wall, tmp_path_factory) -> HullSet:
    mp = pytest.MonkeyPatch()
    mp.setenv("LARYNX_SIM_CACHE", str(tmp_path_factory.mktemp("c")))
    try:
        return decompose(wall, CHEAP)
    finally:
        mp.undo()


def inside_any(points: np.ndarray, hs: HullSet, tol: float = 1e-9) -> np.ndarray:
    inside = np.zeros(len(points), dtype=bool)
    for h in hs.hulls:
        eq = ConvexHull(h.vertices).equations
        inside |= np.all(points @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return inside


def test_hulls_are_convex_outward_and_in_metres(wall, hulls):
    assert 4 <= len(hulls.hulls) <= 60  # a ring is no single convex piece
    lo, hi = wall.bounds
    for h in hulls.hulls:
        tm = trimesh.Trimesh(h.vertices, h.faces, process=False)
        assert tm.is_watertight and tm.is_convex
        assert tm.volume > 0  # outward winding
        assert np.all(h.vertices >= lo - 1e-4) and np.all(h.vertices <= hi + 1e-4)


def test_hulls_cover_the_wall_and_leave_the_lumen_open(wall, hulls):
    rng = np.random.default_rng(0)
    r = rng.uniform(R + 0.1 * T, R + 0.9 * T, 2000)
    a = rng.uniform(0, 2 * np.pi, 2000)
    z = rng.uniform(0.1 * L, 0.9 * L, 2000)
    in_wall = np.column_stack([r * np.cos(a), r * np.sin(a), z])
    assert inside_any(in_wall, hulls).mean() > 0.97
    lumen = np.column_stack([0.5 * R * np.cos(a), 0.5 * R * np.sin(a), z])
    assert not inside_any(lumen, hulls).any()
    total = sum(trimesh.Trimesh(h.vertices, h.faces).volume for h in hulls.hulls)
    wall_volume = trimesh.Trimesh(wall.vertices, wall.faces).volume
    assert wall_volume < total < 2.0 * wall_volume


def test_second_call_comes_from_the_cache(wall, cache):
    first = decompose(wall, CHEAP)
    assert not first.from_cache
    assert (cache / f"{first.key}.npz").is_file()
    second = decompose(wall, CHEAP)
    assert second.from_cache and second.key == first.key
    assert len(second.hulls) == len(first.hulls)
    for a, b in zip(first.hulls, second.hulls):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.faces, b.faces)
    assert [p.name for p in cache.iterdir()] == [f"{first.key}.npz"]  # no temp files left


def test_cache_false_runs_and_writes_nothing(wall, cache):
    hs = decompose(wall, CHEAP, cache=False)
    assert not hs.from_cache and len(hs.hulls) > 0
    assert not cache.exists() or not any(cache.iterdir())


def test_damaged_cache_file_is_recomputed_and_rewritten(wall, cache):
    key = cache_key(wall, CHEAP)
    cache.mkdir(parents=True)
    (cache / f"{key}.npz").write_bytes(b"not an npz")
    hs = decompose(wall, CHEAP)
    assert not hs.from_cache and len(hs.hulls) > 0
    assert decompose(wall, CHEAP).from_cache


def _damage_truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _damage_flip(path):
    data = bytearray(path.read_bytes())
    for i in range(len(data) // 3, len(data) // 3 + 300):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def _damage_edit(path):
    """A valid archive whose vertices are scaled: loads fine, must fail its checksum."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["vertices"] = arrays["vertices"] * 1.01
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)


def _damage_zero(path):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["vertices"] = np.zeros_like(arrays["vertices"])
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)


@pytest.mark.parametrize("damage", [_damage_truncate, _damage_flip, _damage_edit, _damage_zero])
def test_a_damaged_or_edited_entry_is_discarded_with_a_note_and_rebuilt(wall, cache, damage, capsys):
    first = decompose(wall, CHEAP)
    path = cache / f"{first.key}.npz"
    damage(path)
    again = decompose(wall, CHEAP)
    assert not again.from_cache  # recomputed, not used as is
    assert len(again.hulls) == len(first.hulls)
    for a, b in zip(first.hulls, again.hulls):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    note = capsys.readouterr().err.strip().splitlines()
    assert len(note) == 1 and str(path) in note[0] and "computing it again" in note[0]
    assert decompose(wall, CHEAP).from_cache  # rewritten whole


def test_hulls_mujoco_cannot_compile_are_refused_and_not_cached(wall, cache, monkeypatch):
    import coacd

    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-9, 1e-9, 1e-12]], float)
    monkeypatch.setattr(cd, "_in_child", cd.coacd_parts)  # the stand-in below runs in this process
    monkeypatch.setattr(coacd, "run_coacd", lambda mesh, **kw: [[flat, np.array([[0, 1, 2]])]])
    with pytest.raises(ParameterError, match="no collision hulls|cannot use"):
        decompose(wall, CHEAP)
    assert not cache.exists() or not any(cache.iterdir())


def test_key_depends_on_wall_params_and_coacd_version(wall, monkeypatch):
    base = cache_key(wall, CHEAP)
    assert cache_key(wall, dataclasses.replace(CHEAP)) == base
    assert cache_key(wall, dataclasses.replace(CHEAP, threshold=0.06)) != base
    assert cache_key(wall, dataclasses.replace(CHEAP, seed=1)) != base
    moved = TriangleMesh(wall.vertices + 1e-6, wall.faces)
    assert cache_key(moved, CHEAP) != base
    monkeypatch.setattr(cd, "coacd_version", lambda: "0.0.0")
    assert cache_key(wall, CHEAP) != base


def test_coacd_gets_millimetres_and_degenerate_parts_are_dropped(wall, cache, monkeypatch):
    import coacd

    seen = {}
    tet_mm = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]], float)
    flat_mm = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)

    def fake_run(mesh, **kwargs):
        seen["vertices"], seen["kwargs"] = mesh.vertices, kwargs
        tri = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
        return [[tet_mm, tri], [flat_mm, tri], [tet_mm[:3], tri[:1]]]

    monkeypatch.setattr(cd, "_in_child", cd.coacd_parts)  # the stand-in runs in this process
    monkeypatch.setattr(coacd, "run_coacd", fake_run)
    hs = decompose(wall, CHEAP)
    np.testing.assert_allclose(seen["vertices"], wall.vertices * 1e3)
    assert seen["kwargs"]["threshold"] == CHEAP.threshold
    assert seen["kwargs"]["preprocess_mode"] == "off"
    (only,) = hs.hulls  # the coplanar and the three-point parts are gone
    np.testing.assert_allclose(np.sort(only.vertices, axis=0), np.sort(tet_mm * 1e-3, axis=0))
    assert decompose(wall, CHEAP).hulls[0].vertices.shape == (4, 3)  # and cached so


def test_convex_hull_mesh_winds_outward_and_refuses_flat_sets():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(50, 3)) * 1e-3
    h = convex_hull_mesh(pts)
    tm = trimesh.Trimesh(h.vertices, h.faces, process=False)
    assert tm.is_watertight and tm.volume == pytest.approx(ConvexHull(pts).volume)
    assert convex_hull_mesh(pts[:3]) is None
    flat = pts.copy()
    flat[:, 2] = 0.0
    assert convex_hull_mesh(flat) is None
    assert convex_hull_mesh(pts * 1e-5) is None  # below 1e-6 mm^3


def test_empty_wall_is_refused():
    with pytest.raises(ParameterError, match=r"wall mesh has no faces"):
        decompose(TriangleMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64)), CHEAP)


def test_open_wall_is_refused(wall):
    open_part = TriangleMesh(wall.vertices, wall.faces[:-10])
    with pytest.raises(ParameterError, match=r"wall mesh is open \(\d+ boundary edges\): close it "
                                             r"with build_tissue_wall first"):
        decompose(open_part, CHEAP)


@pytest.mark.parametrize("field, value, fragment", [
    ("threshold", 0.0, r"threshold 0.0 is not allowed: must be in \(0, 1\]"),
    ("threshold", float("nan"), r"threshold nan is not allowed"),
    ("preprocess_mode", "maybe", r"preprocess_mode 'maybe' is not allowed: use 'off', 'on'"),
    ("mcts_nodes", 0, r"mcts_nodes 0 is not allowed: must be an integer >= 1"),
    ("resolution", 2.5, r"resolution 2.5 is not allowed: must be an integer >= 1"),
    ("max_ch_vertex", 3, r"max_ch_vertex 3 is not allowed: must be an integer >= 4"),
    ("max_convex_hull", 0, r"max_convex_hull 0 is not allowed: must be -1 or >= 1"),
    ("merge", 1, r"merge 1 is not allowed: must be true or false"),
    ("decimate", "yes", r"decimate 'yes' is not allowed: must be true or false"),
    ("seed", -1, r"seed -1 is not allowed: must be an integer >= 0"),
])
def test_bad_params_are_refused(field, value, fragment):
    with pytest.raises(ParameterError, match=fragment):
        DecompositionParams(**{field: value})


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        CHEAP.threshold = 0.1  # type: ignore[misc]
