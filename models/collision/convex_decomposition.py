"""Convex collision hulls of a tissue wall by CoACD, cached on disk.

CoACD gets the wall in millimetres; hulls come back in metres. It runs in a child
process (`_in_child`) that Ctrl-C kills at once; the cache entry is written only after
it answers. The cache key is a
SHA-256 over the wall's digest, the parameters and CoACD's version; one .npz per key
in ``cache_dir()/coacd/``, written atomically with a checksum of its contents and the
key it came from (models.files.checked_npz), and only after the hulls compile in MuJoCo. An
entry that fails to load or to verify is removed with a one-line note and rebuilt.

Defaults, chosen on the three micro-CT scans' closed shells (tissue.stl, 0.15-0.5 mm
thick): threshold 0.02 with a small tree search (10 nodes, 60 iterations, depth 2), no
preprocessing. That gives 470-610 hulls in 32-45 s a scan on 2 cores, with 0.02-0.04 %
of the airway (points over 0.3 mm from the wall) inside a hull, against 5-10 % at
CoACD's usual threshold 0.05 (and its voxel preprocessing, which thickens the shell).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import hashlib
import importlib.metadata
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_wall import boundary_edges
from larynx_sim.models.errors import InternalError, ParameterError
from larynx_sim.models.files.cache import cache_dir
from larynx_sim.models.files.checked_npz import load_checked_npz, save_checked_npz

CACHE_FORMAT = 2  # bump when the stored layout or the hull post-processing changes
CHILD_POLL_S = 0.1  # how often the parent looks for CoACD's answer, and the child for its parent [s]
_MIN_HULL_VOLUME = 1.0e-15  # hulls smaller than this are dropped [m^3] (1e-6 mm^3)


@dataclass(frozen=True)
class DecompositionParams:
    """CoACD settings (names as in ``coacd.run_coacd``; lengths there are in mm).

    threshold: concavity at which CoACD stops cutting [-], relative to the part size.
    max_convex_hull: cap on the number of hulls (-1: none).
    preprocess_mode: "off", "on" or "auto" (voxel remeshing; it thickens thin walls).
    preprocess_resolution, resolution: voxel and sampling resolutions [-].
    mcts_nodes, mcts_iterations, mcts_max_depth: the cutting-plane tree search.
    merge: merge neighbouring hulls where that keeps the concavity below threshold.
    decimate, max_ch_vertex: with decimate, at most max_ch_vertex vertices per hull
        (CoACD ignores max_ch_vertex otherwise).
    seed: CoACD's random seed.
    """

    threshold: float = 0.02
    max_convex_hull: int = -1
    preprocess_mode: str = "off"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 10  # CoACD's 20/150/3 took 3.5x longer for the same hulls
    mcts_iterations: int = 60
    mcts_max_depth: int = 2
    merge: bool = True
    decimate: bool = False
    max_ch_vertex: int = 64
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.threshold, (int, float)) and math.isfinite(self.threshold)
                and 0.0 < self.threshold <= 1.0):
            raise ParameterError(f"threshold {self.threshold!r} is not allowed: must be in (0, 1]")
        if self.preprocess_mode not in ("off", "on", "auto"):
            raise ParameterError(
                f"preprocess_mode {self.preprocess_mode!r} is not allowed: use 'off', 'on' or 'auto'"
            )
        ints = {
            "preprocess_resolution": 1, "resolution": 1, "mcts_nodes": 1,
            "mcts_iterations": 1, "mcts_max_depth": 1, "max_ch_vertex": 4, "seed": 0,
        }
        for name, low in ints.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ParameterError(f"{name} {value!r} is not allowed: must be an integer >= {low}")
        if (isinstance(self.max_convex_hull, bool) or not isinstance(self.max_convex_hull, int)
                or not (self.max_convex_hull == -1 or self.max_convex_hull >= 1)):
            raise ParameterError(
                f"max_convex_hull {self.max_convex_hull!r} is not allowed: must be -1 or >= 1"
            )
        for name in ("merge", "decimate"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(
                    f"{name} {getattr(self, name)!r} is not allowed: must be true or false"
                )


@dataclass(frozen=True)
class HullSet:
    """Convex hulls [m] of one wall; `key` is the cache key, `from_cache` where they came from."""

    hulls: tuple[TriangleMesh, ...]
    from_cache: bool
    key: str


def coacd_version() -> str:
    """Installed CoACD version (part of the cache key)."""
    return importlib.metadata.version("coacd")


def cache_key(wall: TriangleMesh, params: DecompositionParams) -> str:
    """SHA-256 hex over the wall digest, the parameters and the CoACD version."""
    payload = {
        "format": CACHE_FORMAT,
        "wall": wall.digest(),
        "params": asdict(params),
        "coacd": coacd_version(),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def convex_hull_mesh(points: np.ndarray) -> TriangleMesh | None:
    """The outward-wound convex hull of `points` [m], or None if it has no volume."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=np.float64)
    if len(points) < 4 or not np.isfinite(points).all():
        return None
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None  # coplanar or collinear
    if hull.volume < _MIN_HULL_VOLUME:
        return None
    used = hull.vertices
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[hull.simplices]
    vertices = points[used]
    # Wind every face so that its normal agrees with Qhull's outward plane normal.
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    return TriangleMesh(vertices=vertices, faces=faces)


def coacd_parts(vertices_mm: np.ndarray, faces: np.ndarray, params: dict) -> list[np.ndarray]:
    """The vertices [mm] of each part CoACD cuts the mesh into (in this process)."""
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices_mm, faces), **params)
    return [np.asarray(v, dtype=np.float64) for v, _ in parts]


def _child_main() -> None:
    """The child process of `_in_child` (`python -c`): reads the wall and the parameters
    from the .npz named by argv[1], writes the parts to the .npz named by argv[2]. Ctrl-C
    is the parent's, which kills it; it ends with the parent, also after a SIGKILL that no
    handler sees."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(CHILD_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    with np.load(sys.argv[1], allow_pickle=False) as data:
        vertices_mm, faces, params = data["vertices"], data["faces"], json.loads(str(data["params"]))
    parts = coacd_parts(vertices_mm, faces, params)
    np.savez(sys.argv[2] + ".part.npz", count=np.array(len(parts)), **{f"part_{i}": v for i, v in enumerate(parts)})
    os.replace(sys.argv[2] + ".part.npz", sys.argv[2])


def _in_child(vertices_mm: np.ndarray, faces: np.ndarray, params: dict) -> list[np.ndarray]:
    """`coacd_parts` in a child process, so that Ctrl-C ends it within CHILD_POLL_S
    (CoACD's C++ loop never sees the signal: 52 s to end in this process) and nothing
    half-done is kept: the cache entry is written by the caller, after it answers. The
    child is a fresh interpreter (`python -c`, this process's import path), not a
    multiprocessing one, so a script without a `__main__` guard is not run again."""
    with tempfile.TemporaryDirectory(prefix="larynx-sim-coacd-") as folder:
        given, answer = os.path.join(folder, "wall.npz"), os.path.join(folder, "parts.npz")
        np.savez(given, vertices=vertices_mm, faces=faces, params=np.array(json.dumps(params)))
        environment = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        code = f"from {__name__} import _child_main; _child_main()"
        child = subprocess.Popen([sys.executable, "-c", code, given, answer], env=environment,
                                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            while True:
                try:
                    child.wait(timeout=CHILD_POLL_S)
                    break
                except subprocess.TimeoutExpired:
                    continue
        except BaseException:
            child.kill()
            child.wait()
            raise
        failure = child.stderr.read().decode("utf-8", "replace").strip().splitlines()
        child.stderr.close()
        if child.returncode != 0 or not os.path.exists(answer):
            last = failure[-1] if failure else f"exit code {child.returncode}"
            raise InternalError(f"CoACD failed on the tissue wall ({' '.join(last.split())[:300]})")
        with np.load(answer, allow_pickle=False) as data:
            return [data[f"part_{i}"] for i in range(int(data["count"]))]


def _run_coacd(wall: TriangleMesh, params: DecompositionParams) -> list[TriangleMesh]:
    vertices_mm = np.asarray(wall.vertices) * 1e3
    faces = np.asarray(wall.faces, dtype=np.int32)
    parts = _in_child(vertices_mm, faces, asdict(params))
    hulls = [convex_hull_mesh(v * 1e-3) for v in parts]
    return [h for h in hulls if h is not None]


def _save(path, hulls: list[TriangleMesh], key: str) -> None:
    save_checked_npz(
        path, key,
        vertices=np.concatenate([h.vertices for h in hulls]) if hulls else np.zeros((0, 3)),
        faces=np.concatenate([h.faces for h in hulls]) if hulls else np.zeros((0, 3), np.int64),
        vertex_counts=np.array([len(h.vertices) for h in hulls], dtype=np.int64),
        face_counts=np.array([len(h.faces) for h in hulls], dtype=np.int64),
    )


def _load(path, key: str) -> tuple[TriangleMesh, ...] | None:
    """Hulls stored under `key`, or None if the file is missing, foreign, damaged or
    edited (models.files.checked_npz), or holds hulls that are not valid meshes."""
    data = load_checked_npz(path, key)
    if data is None:
        return None
    try:
        vertices, faces = data["vertices"], data["faces"].astype(np.int64)
        v_counts, f_counts = data["vertex_counts"], data["face_counts"]
    except KeyError:
        return None
    if v_counts.sum() != len(vertices) or f_counts.sum() != len(faces) or not np.isfinite(vertices).all():
        return None
    hulls = tuple(
        TriangleMesh(vertices=v, faces=f)
        for v, f in zip(np.split(vertices, np.cumsum(v_counts)[:-1]),
                        np.split(faces, np.cumsum(f_counts)[:-1]))
        if len(f)
    )
    if any(len(h.vertices) < 4 or h.faces.min() < 0 or h.faces.max() >= len(h.vertices) for h in hulls):
        return None
    return hulls


def check_hulls_compile(hulls: list[TriangleMesh] | tuple[TriangleMesh, ...]) -> None:
    """ParameterError unless MuJoCo compiles every hull as a collision mesh (a wall too
    thin or too small for CoACD gives degenerate pieces)."""
    import mujoco

    if not hulls:
        raise ParameterError("the tissue mesh gives no collision hulls: it encloses no volume")
    spec = mujoco.MjSpec()
    for i, hull in enumerate(hulls):
        spec.add_mesh(name=f"hull_{i}", uservert=hull.vertices.ravel().tolist(), userface=hull.faces.ravel().tolist())
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"hull_{i}")
    try:
        spec.compile()
    except ValueError as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError(f"the tissue mesh gives collision hulls MuJoCo cannot use ({message}): "
                             f"a mesh needs a closed volume of at least 4 vertices") from None


def decompose(wall: TriangleMesh, params: DecompositionParams = DecompositionParams(),
              cache: bool = True) -> HullSet:
    """Convex hulls [m] covering the closed `wall` [m], from the cache when there.

    cache: read and write ``cache_dir()/coacd/<key>.npz``; False always runs CoACD
    and writes nothing. An open wall (boundary edges) is refused: CoACD without
    preprocessing needs a closed 2-manifold.
    """
    if len(wall.faces) == 0:
        raise ParameterError("wall mesh has no faces: nothing to decompose")
    n_open = len(boundary_edges(np.asarray(wall.faces)))
    if n_open:
        raise ParameterError(
            f"wall mesh is open ({n_open} boundary edges): close it with build_tissue_wall first"
        )
    key = cache_key(wall, params)
    path = cache_dir() / "coacd" / f"{key}.npz" if cache else None
    if path is not None:
        stored = _load(path, key)
        if stored is not None:
            return HullSet(hulls=stored, from_cache=True, key=key)
    hulls = _run_coacd(wall, params)
    check_hulls_compile(hulls)
    if path is not None:
        _save(path, hulls, key)
    return HullSet(hulls=tuple(hulls), from_cache=False, key=key)
