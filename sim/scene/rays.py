"""First-hit ray casting on a triangle surface, and camera visibility by occlusion rays.

Two backends behind one interface (:class:`RayEngine`), both over the same
:class:`TriangleMesh` in metres and both answering, per ray, the first face hit within
`max_distance`, its distance [m] and the hit point [m]:

- :class:`EmbreeRayEngine` (embreex, the binding trimesh uses): gives triangle ids; the
  faster one (about 10x on the larynx scans), so it is the default.
- :class:`MujocoRayEngine` (``mujoco.mj_multiRay``): gives a distance but no triangle id;
  the face is recovered from the hit (see :meth:`MujocoRayEngine._faces_at`).

Precision: both backends hold the vertices in float32. Embree gets them shifted to the
mesh's bounding-box centre and in millimetres (a scan 30 mm off the origin would
otherwise lose about 4 bits); MuJoCo recentres meshes itself at compile. Each backend
picks the face, then the distance is recomputed in float64 on that face
(Moller-Trumbore), so both report the same double-precision distance for the same face.
Both backends hit either side of a triangle (no back-face culling). Neither float32
test is watertight: about 1 ray in 100,000 (one passing within ~1e-6 edge lengths of a
shared edge) slips through to a farther face; the two backends slip on different rays.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import os
from typing import Protocol, runtime_checkable

from embreex import mesh_construction, rtcore_scene
import mujoco
import numpy as np
from scipy.spatial import cKDTree

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import ParameterError

BACKENDS = ("embree", "mujoco")
_MM_PER_M = 1.0e3
_GRAZING = 1.0e-12  # |det| below this fraction of |e1| |e2| keeps the backend's distance


@dataclass(frozen=True)
class RayHits:
    """First hit per ray: face (n,) int64 (-1: none within range), distance (n,) [m]
    (inf: none), point (n, 3) [m] (nan: none)."""

    face: np.ndarray
    distance: np.ndarray
    point: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(n,) bool: the ray hit a face within range."""
        return self.face >= 0


@runtime_checkable
class RayEngine(Protocol):
    """Casts rays against one fixed triangle surface (`mesh`, metres)."""

    mesh: TriangleMesh

    def first_hits(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: float
    ) -> RayHits:
        """First face hit by each ray within `max_distance` [m].

        origins: (n, 3) or (3,) [m]; directions: (n, 3), normalised here."""
        ...


class _Faces:
    """Per-face arrays in float64 for the exact ray-triangle test."""

    def __init__(self, mesh: TriangleMesh):
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ParameterError(
                f"mesh needs vertices (V, 3) and at least one face (F, 3), got "
                f"{v.shape} and {f.shape}"
            )
        if not np.all(np.isfinite(v)) or f.min() < 0 or f.max() >= len(v):
            raise ParameterError("mesh vertices must be finite and faces index into them")
        self.v0 = v[f[:, 0]]
        self.e1 = v[f[:, 1]] - self.v0
        self.e2 = v[f[:, 2]] - self.v0
        self.scale = np.linalg.norm(self.e1, axis=1) * np.linalg.norm(self.e2, axis=1)

    def intersect(self, o: np.ndarray, d: np.ndarray, face: np.ndarray):
        """Ray (o, d) against faces `face` (broadcast): t [m], barycentric u, v, det ok."""
        e1, e2 = self.e1[face], self.e2[face]
        pvec = np.cross(d, e2)
        det = np.einsum("...i,...i", e1, pvec)
        ok = np.abs(det) > _GRAZING * self.scale[face]
        inv = np.where(ok, 1.0, 0.0) / np.where(ok, det, 1.0)
        tvec = o - self.v0[face]
        qvec = np.cross(tvec, e1)
        u = np.einsum("...i,...i", tvec, pvec) * inv
        v = np.einsum("...i,...i", d, qvec) * inv
        t = np.einsum("...i,...i", e2, qvec) * inv
        return t, u, v, ok


def _check_rays(origins, directions, max_distance) -> tuple[np.ndarray, np.ndarray, float]:
    d = np.asarray(directions, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ParameterError(f"directions must have shape (n, 3), got {d.shape}")
    o = np.asarray(origins, dtype=np.float64)
    if o.shape == (3,):
        o = np.broadcast_to(o, d.shape)
    if o.shape != d.shape:
        raise ParameterError(f"origins must have shape (3,) or {d.shape}, got {o.shape}")
    norm = np.linalg.norm(d, axis=1)
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(norm)) and np.all(norm > 0.0)):
        raise ParameterError("origins must be finite and directions finite and non-zero")
    max_distance = float(max_distance)
    if not max_distance > 0.0:  # inf allowed, nan refused
        raise ParameterError(f"max_distance must be > 0 m (inf allowed), got {max_distance!r}")
    return np.ascontiguousarray(o), d / norm[:, None], max_distance


def _result(faces: _Faces, o, d, face, t_backend, max_distance) -> RayHits:
    """Exact float64 distance on the chosen face, then drop hits beyond range."""
    face = np.asarray(face, dtype=np.int64).copy()
    t = np.full(len(face), np.inf)
    hit = face >= 0
    t_exact, _, _, ok = faces.intersect(o[hit], d[hit], face[hit])
    t[hit] = np.maximum(np.where(ok, t_exact, t_backend[hit]), 0.0)
    face[t > max_distance] = -1
    t[face < 0] = np.inf
    point = np.where((face >= 0)[:, None], o + np.where(np.isinf(t), 0.0, t)[:, None] * d, np.nan)
    return RayHits(face=face, distance=t, point=point)


def _empty() -> RayHits:
    return RayHits(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 3)))


_RAY_THREADS = [min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)]
_POOL: list[ThreadPoolExecutor | None] = [None]
_PARALLEL_MIN = 20_000  # rays below which one thread casts them all


def set_ray_threads(threads: int) -> None:
    """Threads that Embree queries of this process are split over (default: the cores
    this process may use, at most 4). Embree releases the GIL, so they run at once;
    pool workers that already fill every core take 1."""
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 64:
        raise ParameterError(f"ray threads {threads!r} is not allowed: must be an integer in [1, 64]")
    _RAY_THREADS[0] = threads
    if _POOL[0] is not None:
        _POOL[0].shutdown(wait=False)
        _POOL[0] = None


def _run_parallel(scene, origins: np.ndarray, directions: np.ndarray, dists: np.ndarray, hits: bool):
    """scene.run over row chunks on the thread pool: per ray the same answer as one call."""
    threads = _RAY_THREADS[0]
    n = len(origins)
    if threads == 1 or n < _PARALLEL_MIN:
        out = scene.run(origins, directions, dists=dists, output=1 if hits else None)
        return (out["primID"], out["tfar"]) if hits else out
    if _POOL[0] is None:
        _POOL[0] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="embree")
    bounds = np.linspace(0, n, threads + 1).astype(int)
    parts = list(_POOL[0].map(lambda i: scene.run(origins[bounds[i]:bounds[i + 1]], directions[bounds[i]:bounds[i + 1]],
                                                  dists=dists[bounds[i]:bounds[i + 1]], output=1 if hits else None),
                              range(threads)))
    if hits:
        return np.concatenate([p["primID"] for p in parts]), np.concatenate([p["tfar"] for p in parts])
    return np.concatenate(parts)


class EmbreeRayEngine:
    """Embree (embreex) first-hit queries; face ids are Embree's primitive ids."""

    name = "embree"

    def __init__(self, mesh: TriangleMesh):
        self.mesh = mesh
        self._faces = _Faces(mesh)
        v = np.asarray(mesh.vertices, dtype=np.float64)
        self._centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        self._scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(
            self._scene,
            ((v - self._centre) * _MM_PER_M).astype(np.float32),
            np.asarray(mesh.faces).astype(np.int32),
        )

    def first_hits(self, origins, directions, max_distance: float) -> RayHits:
        """First face hit by each ray within `max_distance` [m] (see RayEngine)."""
        o, d, max_distance = _check_rays(origins, directions, max_distance)
        if len(d) == 0:
            return _empty()
        # Slightly longer rays than asked: the exact float64 distance decides the cut.
        limit = min(max_distance * _MM_PER_M * (1.0 + 1.0e-5) + 1.0e-6, 1.0e30)
        out = self._scene.run(
            ((o - self._centre) * _MM_PER_M).astype(np.float32),
            d.astype(np.float32),
            dists=np.full(len(d), limit, dtype=np.float32),
            output=1,
        )
        t_backend = out["tfar"].astype(np.float64) / _MM_PER_M
        return _result(self._faces, o, d, out["primID"], t_backend, max_distance)

    # Embree's own frame, for the coverage hot path (sim.coverage.ray_stage): float32 millimetres
    # relative to the mesh's bounding-box centre; inputs are trusted (no checks).
    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points [m] -> Embree frame (float32 mm)."""
        return ((np.asarray(points, dtype=np.float64) - self._centre) * _MM_PER_M).astype(np.float32)

    def from_local(self, points: np.ndarray) -> np.ndarray:
        """Embree frame (float32 mm) -> world points [m]."""
        return np.asarray(points, dtype=np.float64) / _MM_PER_M + self._centre

    def first_hits_local(self, origins: np.ndarray, directions: np.ndarray,
                         max_distance_mm: float) -> tuple[np.ndarray, np.ndarray]:
        """First face (-1: none) within `max_distance_mm` and its distance [mm] (float32),
        origins in the Embree frame, unit directions."""
        dists = np.full(len(origins), max_distance_mm, dtype=np.float32)
        return _run_parallel(self._scene, np.ascontiguousarray(origins, dtype=np.float32),
                             np.ascontiguousarray(directions, dtype=np.float32), dists, hits=True)

    def first_faces_local(self, origins: np.ndarray, directions: np.ndarray,
                          max_distances_mm: np.ndarray) -> np.ndarray:
        """First face (-1: none) before each ray's own distance [mm], Embree frame."""
        return _run_parallel(self._scene, np.ascontiguousarray(origins, dtype=np.float32),
                             np.ascontiguousarray(directions, dtype=np.float32),
                             np.ascontiguousarray(max_distances_mm, dtype=np.float32), hits=False)


class MujocoRayEngine:
    """MuJoCo ``mj_multiRay`` first-hit queries on one static mesh geom.

    The model holds the mesh as one mesh geom of the world body, contype = conaffinity =
    0. MuJoCo recentres and rotates the mesh at compile (mesh_pos / mesh_quat, undone by
    the geom pose), so hits are taken in the world as origin + distance * direction.
    Ray queries use the mesh's own triangles, not its convex hull, on both sides.
    mj_multiRay casts rays from one point: one call per run of rays with the same origin
    (pass the rays of one shot together; scattered origins cost one call per ray).
    """

    name = "mujoco"
    _K_NEAR = (4, 32)  # centroid neighbours tried before testing every face

    def __init__(self, mesh: TriangleMesh):
        self.mesh = mesh
        self._faces = _Faces(mesh)
        v = np.asarray(mesh.vertices, dtype=np.float64)
        if len(v) < 4:  # MuJoCo refuses meshes with fewer than 4 vertices
            v = np.concatenate([v, np.repeat(v[:1], 4 - len(v), axis=0)])
        spec = mujoco.MjSpec()
        spec.modelname = "ray_surface"
        surface = spec.add_mesh()
        surface.name = "surface"
        surface.uservert = v.ravel()
        surface.userface = np.asarray(mesh.faces).astype(np.int32).ravel()
        surface.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open surfaces
        geom = spec.worldbody.add_geom()
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = "surface"
        geom.contype = geom.conaffinity = 0
        try:
            self._model = spec.compile()
        except ValueError as exc:
            raise ParameterError(f"MuJoCo cannot compile the ray mesh: {exc}") from None
        self._data = mujoco.MjData(self._model)
        mujoco.mj_kinematics(self._model, self._data)
        self._tree = cKDTree(self._faces.v0 + (self._faces.e1 + self._faces.e2) / 3.0)

    def first_hits(self, origins, directions, max_distance: float) -> RayHits:
        """First face hit by each ray within `max_distance` [m] (see RayEngine)."""
        o, d, max_distance = _check_rays(origins, directions, max_distance)
        n = len(d)
        if n == 0:
            return _empty()
        # One mj_multiRay call per run of consecutive rays sharing an origin.
        starts = np.flatnonzero(np.any(o[1:] != o[:-1], axis=1)) + 1
        groups = np.split(np.arange(n), starts)
        cutoff = min(max_distance * (1.0 + 1.0e-5) + 1.0e-9, mujoco.mjMAXVAL)
        geom = np.empty(n, dtype=np.int32)
        t_backend = np.empty(n)
        for idx in groups:
            g, t = np.empty(len(idx), np.int32), np.empty(len(idx))
            vec = np.ascontiguousarray(d[idx]).ravel()
            mujoco.mj_multiRay(self._model, self._data, o[idx[0]], vec, None, True, -1,
                               g, t, None, len(idx), cutoff)
            geom[idx], t_backend[idx] = g, t
        hit = (geom >= 0) & (t_backend >= 0.0)
        face = np.full(n, -1, dtype=np.int64)
        face[hit] = self._faces_at(o[hit], d[hit], t_backend[hit])
        return _result(self._faces, o, d, face, t_backend, max_distance)

    def _faces_at(self, o: np.ndarray, d: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The face each ray hit, recovered from MuJoCo's distance t [m].

        Candidates are the faces whose centroids are nearest the hit point o + t d; each
        is intersected with the ray in float64 and scored by how far the crossing lies
        outside the triangle (barycentric) plus how far its distance is from t. Rays
        with no candidate containing the hit try more neighbours, then every face.
        """
        face = np.full(len(t), -1, dtype=np.int64)
        todo = np.arange(len(t))
        n_faces = len(self._faces.v0)
        for k in self._K_NEAR + (n_faces,):
            if len(todo) == 0:
                break
            k = min(k, n_faces)
            chunk = max(1, 2_000_000 // k)
            for start in range(0, len(todo), chunk):
                idx = todo[start:start + chunk]
                if k == n_faces:
                    cand = np.broadcast_to(np.arange(n_faces), (len(idx), n_faces))
                else:
                    p = o[idx] + t[idx, None] * d[idx]
                    cand = self._tree.query(p, k=k)[1].reshape(len(idx), k)
                face[idx] = self._best(o[idx], d[idx], t[idx], cand, final=k == n_faces)
            todo = todo[face[todo] < 0]
        return face

    def _best(self, o, d, t, cand, final: bool) -> np.ndarray:
        """Best candidate face per ray, or -1 where none qualifies."""
        tc, u, v, ok = self._faces.intersect(o[:, None], d[:, None], cand)
        outside = np.maximum.reduce([-u, -v, u + v - 1.0, np.zeros_like(u)])
        gap = np.abs(tc - t[:, None]) / np.sqrt(np.maximum(self._faces.scale[cand], 1e-300))
        score = np.where(ok, outside + gap, np.inf)
        j = np.argmin(score, axis=1)
        rows = np.arange(len(j))
        best = cand[rows, j].astype(np.int64)
        # Not final: only a candidate that contains the hit; final: any crossing at all.
        best[~(score[rows, j] < (np.inf if final else 1.0e-4))] = -1
        return best


def make_ray_engine(mesh: TriangleMesh, backend: str = "embree") -> RayEngine:
    """A ray engine over `mesh` [m]; backend "embree" (default, faster) or "mujoco"."""
    if backend == "embree":
        return EmbreeRayEngine(mesh)
    if backend == "mujoco":
        return MujocoRayEngine(mesh)
    raise ParameterError(f"unknown ray backend {backend!r}: allowed are {', '.join(BACKENDS)}")


def visible_from(
    engine: RayEngine,
    camera_pos: np.ndarray,
    points: np.ndarray,
    point_faces: np.ndarray,
    view_dir: np.ndarray,
    fov: float,
    near: float,
    far: float,
    eps: float = 1.0e-6,
) -> np.ndarray:
    """(n,) bool: each surface point is seen by its camera.

    camera_pos [m] and view_dir: (3,), one camera for every point, or (n, 3), a camera
    per point. Seen: inside the circular viewing cone (half-angle fov / 2 [rad] around
    view_dir), near <= |point - camera| <= far [m], and the occlusion ray from the camera
    towards the point first hits the point's own face (point_faces, -1 for unknown) or
    hits at a distance >= |point - camera| - eps [m].
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pf = np.asarray(point_faces, dtype=np.int64).reshape(-1)
    c = np.asarray(camera_pos, dtype=np.float64)
    axis = np.asarray(view_dir, dtype=np.float64)
    single = c.shape == (3,) and axis.shape == (3,)
    if len(pf) != len(p) or {c.shape, axis.shape} - {(3,), p.shape}:
        raise ParameterError(f"point_faces has {len(pf)} entries, camera_pos {c.shape} and view_dir {axis.shape} "
                             f"for {len(p)} points: need one face per point, and one camera or one per point")
    if not single:
        c, axis = np.broadcast_to(c, p.shape), np.broadcast_to(axis, p.shape)
    norms = np.linalg.norm(axis, axis=-1)
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(p)) and np.all(norms > 0)):
        raise ParameterError("camera_pos and points must be finite and view_dir non-zero")
    if not (0.0 < fov <= 2.0 * np.pi and 0.0 <= near <= far and eps >= 0.0):
        raise ParameterError(
            f"need 0 < fov <= 2 pi rad, 0 <= near <= far [m], eps >= 0; got fov={fov!r}, "
            f"near={near!r}, far={far!r}, eps={eps!r}"
        )
    v = p - c
    dist = np.linalg.norm(v, axis=1)
    along = v @ (axis / norms) if single else np.einsum("ij,ij->i", v, axis / norms[:, None])
    cos_angle = along / np.where(dist > 0.0, dist, 1.0)
    seen = (dist > 0.0) & (cos_angle >= np.cos(0.5 * fov)) & (dist >= near) & (dist <= far)
    idx = np.flatnonzero(seen)
    if len(idx):
        hits = engine.first_hits(c if single else c[idx], v[idx] / dist[idx, None], float(dist[idx].max() + eps))
        seen[idx] = (hits.face == pf[idx]) | (hits.distance >= dist[idx] - eps)
    return seen


def max_edge_lengths(mesh: TriangleMesh) -> np.ndarray:
    """(F,) longest edge of every face [m]."""
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
    edges = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], axis=1)
    return np.sqrt(np.einsum("fei,fei->fe", edges, edges)).max(axis=1)


_MAX_PASSES = 64  # faces a ray may pass because they are not candidates
_PASS_STEP = 1e-7  # [m] a ray starts again this far past a face it passed


def _corners_within(mesh: TriangleMesh, faces: np.ndarray, sources: np.ndarray, radius: float) -> np.ndarray:
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[faces]] - sources[:, None, :]
    return np.einsum("nki,nki->nk", corners, corners).max(axis=1) <= radius * radius


def first_candidate_hits(engine: RayEngine, origins: np.ndarray, directions: np.ndarray, reach: float,
                         radius: float, max_edge: np.ndarray) -> RayHits:
    """First hit within `reach` [m] along each ray on a face whose three vertices lie
    within `radius` [m] of the ray's origin (the lab framework's candidate faces); a
    ray passes the other faces. origins (n, 3) [m], unit directions (n, 3); max_edge:
    `max_edge_lengths(engine.mesh)`. Any backend (world frame, float64 distances)."""
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    hits = engine.first_hits(o, d, reach)
    face, dist, point = hits.face.copy(), hits.distance.copy(), hits.point.copy()
    check = np.flatnonzero((face >= 0) & (dist + max_edge[np.maximum(face, 0)] > radius))
    for _ in range(_MAX_PASSES):
        if len(check) == 0:
            break
        check = check[~_corners_within(engine.mesh, face[check], o[check], radius)]
        if len(check) == 0:
            break
        start = dist[check] + _PASS_STEP
        again = engine.first_hits(o[check] + start[:, None] * d[check], d[check], max(reach - start.min(), 1e-12))
        total = start + again.distance
        ok = again.hit & (total <= reach)
        face[check] = np.where(ok, again.face, -1)
        dist[check] = np.where(ok, total, np.inf)
        point[check] = np.where(ok[:, None], again.point, np.nan)
        check = check[ok & (total + max_edge[np.maximum(again.face, 0)] > radius)]
    return RayHits(face=face, distance=dist, point=point)
