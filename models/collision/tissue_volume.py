"""Which points lie inside the tissue: an occupancy grid of a closed tissue solid.

The lab framework tests points on the endoscope's and the instrument's surfaces for
being inside the tissue volume (facts.md). Here the volume is a closed, outward-wound
solid (models.anatomy.tissue_wall: an open surface closed into a wall behind it, a closed
surface as it is), sampled once on a two-level grid and cached on disk:

- blocks of `block`^3 voxels; a block that no face's bounding box touches lies wholly
  inside or outside, decided once at its centre;
- every voxel of the other blocks decided at its centre.

A centre is inside when the surface crossings below it along a grid line are odd in
number, by majority over the three axes: exact for a closed solid whatever its
winding, robust to a line grazing an edge, and one ray per grid line (with a recast
past each crossing), not per voxel. Points outside the grid are
outside. Lookups are array indexing, tens of nanoseconds per point.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import json

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.cache import cache_dir
from larynx_sim.models.files.checked_npz import load_checked_npz, save_checked_npz

CACHE_FORMAT = 2
AIR, TISSUE = -1, -2  # block codes; >= 0: index of a refined block
_SHIFT = 1 << 40  # voxels; far beyond any grid
_MAX_CROSSINGS = 256  # surfaces a ray may cross before it counts as escaped
_STEP_MM = 1e-4  # how far past a crossing a ray starts again [mm]


@dataclass(frozen=True)
class TissueVolume:
    """origin (3,) [m] of voxel (0, 0, 0)'s corner; voxel edge [m]; block edge in
    voxels; blocks (bx, by, bz) int32 codes; fine (K, block^3) bool occupancy of the
    refined blocks (voxel order x, y, z within a block, x fastest); clearance
    (bx, by, bz) float32: a lower bound on the distance from any point of a block to
    the tissue [m] (0 for blocks that hold some)."""

    origin: np.ndarray
    voxel: float
    block: int
    blocks: np.ndarray
    fine: np.ndarray
    clearance: np.ndarray

    def _block_index(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel indices (M, 3), flat block indices (M,) and whether inside the grid."""
        # +_SHIFT keeps the truncation a floor for points below the grid, which then
        # come out negative and, seen as unsigned, larger than any block count.
        voxel = ((p - self.origin) * (1.0 / self.voxel) + _SHIFT).astype(np.int64) - _SHIFT
        b = voxel // self.block
        nx, ny, nz = self.blocks.shape
        u = b.view(np.uint64)
        ok = (u[:, 0] < nx) & (u[:, 1] < ny) & (u[:, 2] < nz)
        flat = np.where(ok, (b[:, 0] * ny + b[:, 1]) * nz + b[:, 2], 0)
        return voxel, flat, ok

    def distance_bound(self, points: np.ndarray) -> np.ndarray:
        """(M,) a lower bound on each point's distance to the tissue [m]. Outside the
        grid: the distance to the grid plus its margin of one block, which holds no
        tissue."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        _, flat, ok = self._block_index(p)
        out = self.clearance.reshape(-1)[flat].astype(np.float64)
        far = np.flatnonzero(~ok)
        if len(far):
            edge = self.voxel * self.block
            hi = self.origin + np.array(self.blocks.shape) * edge
            gap = np.maximum(np.maximum(self.origin - p[far], p[far] - hi), 0.0)
            out[far] = np.sqrt(np.einsum("ij,ij->i", gap, gap)) + edge
        return out

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(M,) bool: each point (M, 3) [m] is inside the tissue."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        voxel, flat, ok = self._block_index(p)
        code = np.where(ok, self.blocks.reshape(-1)[flat], AIR)
        inside = code == TISSUE
        refined = np.flatnonzero(code >= 0)
        if len(refined):
            local = voxel[refined] % self.block
            bit = local[:, 0] + self.block * (local[:, 1] + self.block * local[:, 2])
            inside[refined] = self.fine.reshape(-1)[code[refined] * self.block ** 3 + bit]
        return inside

    @property
    def size_bytes(self) -> int:
        return int(self.blocks.nbytes + self.fine.nbytes)


def _column_parity(scene, centre: np.ndarray, lo: np.ndarray, voxel: float, index: np.ndarray,
                   axis: int) -> np.ndarray:
    """Crossing parity of voxels `index` (M, 3) along grid columns of `axis`: one ray
    per column from below the grid, its crossings found by casting again past each hit."""
    other = [a for a in range(3) if a != axis]
    width = int(index[:, other[1]].max()) + 1
    keys, column_of = np.unique(index[:, other[0]] * width + index[:, other[1]], return_inverse=True)
    columns = np.column_stack([keys // width, keys % width])
    origin = np.empty((len(columns), 3))
    origin[:, other] = lo[other] + (columns + 0.5) * voxel
    origin[:, axis] = lo[axis] - voxel
    direction = np.zeros(3, dtype=np.float32)
    direction[axis] = 1.0
    o = ((origin - centre) * 1e3).astype(np.float32)
    travelled = np.zeros(len(columns))
    todo = np.arange(len(columns))
    found_column, found_at = [], []
    for _ in range(_MAX_CROSSINGS):
        out = scene.run(o, np.broadcast_to(direction, o.shape).copy(), output=1)
        hit = out["primID"] >= 0
        todo, o, travelled = todo[hit], o[hit], travelled[hit] + out["tfar"][hit]
        if len(todo) == 0:
            break
        found_column.append(todo)
        found_at.append(travelled.copy())
        o[:, axis] += out["tfar"][hit] + _STEP_MM
        travelled += _STEP_MM
    if not found_column:
        return np.zeros(len(index), dtype=bool)
    hit_column, hit_at = np.concatenate(found_column), np.concatenate(found_at) * 1e-3  # [m] from the origin
    span = (index.max(axis=0)[axis] + 4) * voxel
    keys = np.sort(hit_column * span + hit_at)
    query = (index[:, axis] + 1.5) * voxel  # voxel centre, [m] from the origin
    below = np.searchsorted(keys, column_of * span + query) - np.searchsorted(keys, column_of * span)
    return below % 2 == 1


def _inside(scene, centre: np.ndarray, lo: np.ndarray, voxel: float, index: np.ndarray) -> np.ndarray:
    """Inside by majority over the parities along the three axes."""
    votes = sum(_column_parity(scene, centre, lo, voxel, index, axis).astype(np.int8) for axis in range(3))
    return votes >= 2


def _surface_blocks(mesh: TriangleMesh, origin: np.ndarray, edge: float, shape: np.ndarray) -> np.ndarray:
    """(bx, by, bz) bool: blocks that some face's bounding box touches."""
    tri = mesh.vertices[mesh.faces]
    lo = np.floor((tri.min(axis=1) - origin) / edge - 1e-6).astype(np.int64)
    hi = np.floor((tri.max(axis=1) - origin) / edge + 1e-6).astype(np.int64)
    lo, hi = np.clip(lo, 0, shape - 1), np.clip(hi, 0, shape - 1)
    marked = np.zeros(tuple(shape), dtype=bool)
    span = hi - lo
    for dx in range(int(span[:, 0].max()) + 1):
        for dy in range(int(span[:, 1].max()) + 1):
            for dz in range(int(span[:, 2].max()) + 1):
                d = np.array([dx, dy, dz])
                sel = np.all(span >= d, axis=1)
                c = lo[sel] + d
                marked[c[:, 0], c[:, 1], c[:, 2]] = True
    return marked


def build_tissue_volume(solid: TriangleMesh, voxel: float = 0.1e-3, block: int = 4) -> TissueVolume:
    """Sample the closed, outward-wound `solid` [m] on the two-level grid (module doc)."""
    from embreex import mesh_construction, rtcore_scene

    if not (np.isfinite(voxel) and voxel > 0.0):
        raise ParameterError(f"voxel {voxel!r} m is not allowed: must be > 0")
    if not 1 <= block <= 32:
        raise ParameterError(f"block {block!r} is not allowed: must be 1-32 voxels")
    v = np.asarray(solid.vertices, dtype=np.float64)
    f = np.asarray(solid.faces, dtype=np.int64)
    edge = voxel * block
    lo, hi = v.min(axis=0) - edge, v.max(axis=0) + edge
    shape = np.ceil((hi - lo) / edge).astype(np.int64)
    if np.prod(shape) > 50_000_000:
        raise ParameterError(f"tissue volume grid of {shape.tolist()} blocks is too large: "
                             f"use a coarser voxel than {voxel * 1e3:g} mm")
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    scene = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(scene, ((v - centre) * 1e3).astype(np.float32), f.astype(np.int32))

    marked = _surface_blocks(solid, lo, edge, shape)
    blocks = np.full(tuple(shape), AIR, dtype=np.int32)
    refined = np.argwhere(marked)
    blocks[tuple(refined.T)] = np.arange(len(refined), dtype=np.int32)
    plain = np.argwhere(~marked)
    grid = np.stack(np.meshgrid(np.arange(block), np.arange(block), np.arange(block), indexing="ij"), -1)
    local = grid.transpose(2, 1, 0, 3).reshape(-1, 3)  # x fastest
    fine_index = (refined[:, None, :] * block + local[None, :, :]).reshape(-1, 3)
    index = np.concatenate([fine_index, plain * block + block // 2])
    inside = _inside(scene, centre, lo, voxel, index)
    fine = inside[:len(fine_index)].reshape(len(refined), block ** 3)
    blocks[tuple(plain[inside[len(fine_index):]].T)] = TISSUE
    return TissueVolume(origin=lo, voxel=float(voxel), block=int(block), blocks=blocks, fine=fine,
                        clearance=_clearance(blocks, fine, edge))


def _clearance(blocks: np.ndarray, fine: np.ndarray, edge: float) -> np.ndarray:
    """Per block, a lower bound on the distance from its points to tissue [m]: the
    distance between block centres to the nearest block holding tissue, less one
    block diagonal (both blocks' half diagonals)."""
    from scipy.ndimage import distance_transform_edt

    holds = blocks == TISSUE
    refined = blocks >= 0
    holds[refined] = fine[blocks[refined]].any(axis=1)
    if not holds.any():
        return np.full(blocks.shape, np.inf, dtype=np.float32)
    centres = distance_transform_edt(~holds) * edge
    return np.maximum(centres - np.sqrt(3.0) * edge, 0.0).astype(np.float32)


def volume_key(solid: TriangleMesh, voxel: float, block: int) -> str:
    """Cache key of a tissue volume: the solid's digest and the grid parameters."""
    text = json.dumps({"solid": solid.digest(), "voxel": voxel, "block": block, "format": CACHE_FORMAT})
    return hashlib.sha256(text.encode()).hexdigest()


def cached_tissue_volume(solid: TriangleMesh, voxel: float = 0.1e-3, block: int = 4) -> TissueVolume:
    """`build_tissue_volume`, from the disk cache when it holds this solid's grid."""
    key = volume_key(solid, voxel, block)
    path = cache_dir() / "volume" / f"{key}.npz"
    data = load_checked_npz(path, key)  # a damaged or edited entry is removed with a note
    if data is not None:
        try:
            fine = np.unpackbits(data["fine"], axis=1, count=block ** 3).astype(bool)
            return TissueVolume(origin=data["origin"], voxel=float(data["voxel"]), block=int(data["block"]),
                                blocks=data["blocks"], fine=fine, clearance=data["clearance"])
        except (KeyError, ValueError):
            path.unlink(missing_ok=True)
    volume = build_tissue_volume(solid, voxel, block)
    save_checked_npz(path, key, origin=volume.origin, voxel=np.float64(volume.voxel), block=np.int64(volume.block),
                     blocks=volume.blocks, fine=np.packbits(volume.fine, axis=1), clearance=volume.clearance)
    return volume
