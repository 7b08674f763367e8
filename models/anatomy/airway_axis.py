"""The airway's axis from its wall: plane sections, the centerline, the glottis, and the
scored region between planes normal to the centerline.

Geometry of a surface only (any airway wall: an imported CT, a scan folder, a phantom),
so the CT import writes it and the endoscope placement reads or recomputes it.

- Sections: the closed loops where a plane cuts the surface, chained through the cut
  edges (exact topology, no tolerance); a loop's area and centroid by the shoelace sum.
- Centerline: planes normal to the superior direction every `step`, from the lowest
  level with a closed loop upward, following the loop that holds the previous centroid
  (else the one whose centroid is nearest, within MAX_JUMP); tracking stops where no
  loop is found for MAX_GAP (an airway that opens into a trough). Then twice: planes
  through each point normal to the smoothed centerline, and the centroid of the loop
  holding the point; smoothed (moving average of 7) and resampled every `step` of arc
  length. The section areas are those of the normal sections through the final points.
- Glottis: the narrowest normal section, median of three neighbours, at least END_MARGIN
  from either tracked end (sections there are partial). In a neck CT the trachea below
  and the pharynx above are wider than the glottis, so the narrowest section of the
  air column is the laryngeal one.
- Height above the glottis: arc length along the centerline from the glottis to a
  point's nearest centerline point; past the tracked ends it runs on straight along the
  superior direction.
All lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import InputFileError, ParameterError

STEP = 1.0e-3
MAX_JUMP = 5.0e-3  # a centroid moves at most this far from one section to the next
MAX_GAP = 3.0e-3  # tracking stops after this much of the axis without a loop
MIN_LOOP_AREA = 1.0e-6  # [m^2] loops smaller than this are specks
END_MARGIN = 2.0e-3
MIN_TRACK = 10.0e-3  # an airway is tracked over at least this much
_SMOOTH = 7  # points of the moving average of the centerline


def plane_loops(mesh: TriangleMesh, origin: np.ndarray, normal: np.ndarray) -> list[np.ndarray]:
    """The closed loops (K, 3) of the surface's section by the plane (origin, unit normal)."""
    v, faces = mesh.vertices, mesh.faces
    side = (v - origin) @ normal >= 0.0
    s = side[faces]
    count = s.sum(axis=1)
    cut = np.flatnonzero((count == 1) | (count == 2))
    if len(cut) == 0:
        return []
    f, s = faces[cut], s[cut]
    pairs = np.stack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=1)
    crossed = np.stack([s[:, 0] != s[:, 1], s[:, 1] != s[:, 2], s[:, 2] != s[:, 0]], axis=1)
    edges = np.sort(pairs[crossed].reshape(-1, 2, 2), axis=2)
    nodes, segment = np.unique(edges.reshape(-1, 2), axis=0, return_inverse=True)
    segment = segment.reshape(-1, 2)
    d = (v - origin) @ normal
    a, b = nodes[:, 0], nodes[:, 1]
    t = d[a] / (d[a] - d[b])
    points = v[a] + t[:, None] * (v[b] - v[a])
    n = len(nodes)
    ends = np.concatenate([segment, segment[:, ::-1]])
    order = np.argsort(ends[:, 0], kind="stable")
    ends = ends[order]
    degree = np.bincount(ends[:, 0], minlength=n)
    first = np.concatenate([[0], np.cumsum(degree)[:-1]])
    loops, seen = [], np.zeros(n, dtype=bool)
    for start in np.flatnonzero(degree == 2):
        if seen[start]:
            continue
        loop, prev, cur = [start], -1, start
        seen[start] = True
        closed = False
        while True:
            a0, a1 = ends[first[cur], 1], ends[first[cur] + 1, 1]
            nxt = a0 if a0 != prev else a1
            if degree[nxt] != 2:
                break
            if nxt == start:
                closed = True
                break
            if seen[nxt]:
                break
            seen[nxt] = True
            loop.append(nxt)
            prev, cur = cur, nxt
        if closed and len(loop) >= 3:
            loops.append(points[loop])
    return loops


def loop_area_centroid(loop: np.ndarray, normal: np.ndarray) -> tuple[float, np.ndarray]:
    """Area [m^2] and centroid of a planar loop (K, 3) in the plane of `normal`."""
    centre = loop.mean(axis=0)
    r, r_next = loop - centre, np.roll(loop - centre, -1, axis=0)
    w = np.cross(r, r_next) @ normal
    total = w.sum()
    if abs(total) < 1e-300:
        return 0.0, centre
    return abs(0.5 * total), centre + ((r + r_next) * w[:, None]).sum(axis=0) / (3.0 * total)


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def loop_holds(loop: np.ndarray, point: np.ndarray, normal: np.ndarray) -> bool:
    """Whether `point`, projected onto the loop's plane, lies inside the loop (crossings)."""
    basis = _plane_basis(normal)
    p = (loop - point) @ basis.T
    x, y = p[:, 0], p[:, 1]
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    crosses = (y > 0) != (y2 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = x + (0 - y) * (x2 - x) / (y2 - y)
    return bool(np.count_nonzero(crosses & (at > 0)) % 2)


def _pick(loops: list[np.ndarray], normal: np.ndarray, previous: np.ndarray | None):
    """(area, centroid) of the loop to follow, or None."""
    found = [(loop, *loop_area_centroid(loop, normal)) for loop in loops]
    found = [f for f in found if f[1] >= MIN_LOOP_AREA]
    if not found:
        return None
    if previous is None:
        _, area, centre = max(found, key=lambda f: f[1])
        return area, centre
    holding = [f for f in found if loop_holds(f[0], previous, normal)]
    if holding:
        _, area, centre = min(holding, key=lambda f: f[1])  # the innermost loop that holds it
        return area, centre
    _, area, centre = min(found, key=lambda f: np.linalg.norm(f[2] - previous))
    return (area, centre) if np.linalg.norm(centre - previous) <= MAX_JUMP else None


def _smooth(points: np.ndarray, window: int = _SMOOTH) -> np.ndarray:
    if len(points) < window:
        return points.copy()
    half = window // 2
    padded = np.concatenate([np.repeat(points[:1], half, 0), points, np.repeat(points[-1:], half, 0)])
    kernel = np.ones(window) / window
    return np.column_stack([np.convolve(padded[:, c], kernel, mode="valid") for c in range(3)])


def _tangents(points: np.ndarray) -> np.ndarray:
    t = np.gradient(points, axis=0)
    return t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)


def _resample(points: np.ndarray, step: float) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.arange(0.0, arc[-1] + 1e-12, step)
    return np.column_stack([np.interp(s, arc, points[:, c]) for c in range(3)])


@dataclass(frozen=True)
class AirwayAxis:
    """The airway's centerline `points` (N, 3) [m], inferior to superior, a `step` apart
    along it; `areas` (N,) [m^2] of the normal sections there; the glottis's station
    `glottis`; `superior` (3,) unit; `target` (3,): a point inside the glottis's section
    (the smoothed centerline may cut a corner of a bent airway; None: its station)."""

    points: np.ndarray
    areas: np.ndarray
    glottis: int
    superior: np.ndarray
    target: np.ndarray | None = None

    @property
    def arc(self) -> np.ndarray:
        """(N,) arc length from the inferior end [m]."""
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.points, axis=0), axis=1))])

    @property
    def tangents(self) -> np.ndarray:
        """(N, 3) unit tangents, pointing superior."""
        return _tangents(self.points)

    @property
    def glottis_point(self) -> np.ndarray:
        """A point in the air of the glottis's section [m]."""
        return self.points[self.glottis] if self.target is None else self.target

    @property
    def glottis_area(self) -> float:
        return float(self.areas[self.glottis])

    def height_above_glottis(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n,) height of each point above the glottis along the centerline [m] (module
        doc) and (n, 3) the centerline's direction there (unit, superior)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        a, b = self.points[:-1], self.points[1:]
        ab = b - a
        t = np.clip(np.einsum("nsi,si->ns", p[:, None] - a[None], ab) / np.einsum("si,si->s", ab, ab), 0.0, 1.0)
        near = a[None] + t[..., None] * ab[None]
        seg = np.argmin(np.linalg.norm(near - p[:, None], axis=2), axis=1)
        arc = self.arc
        s = arc[seg] + t[np.arange(len(p)), seg] * np.diff(arc)[seg]
        direction = self.tangents[seg].copy()
        top, bottom = (seg == len(ab) - 1) & (t[np.arange(len(p)), seg] >= 1.0), \
            (seg == 0) & (t[np.arange(len(p)), seg] <= 0.0)
        s[top] = arc[-1] + (p[top] - self.points[-1]) @ self.superior
        s[bottom] = (p[bottom] - self.points[0]) @ self.superior
        direction[top | bottom] = self.superior
        return s - arc[self.glottis], direction

    def station_at(self, height: float) -> tuple[np.ndarray, np.ndarray]:
        """The centerline's point and unit direction `height` [m] above the glottis (past
        the ends, straight on along the superior direction)."""
        arc = self.arc - self.arc[self.glottis]
        if height > arc[-1]:
            return self.points[-1] + (height - arc[-1]) * self.superior, self.superior.copy()
        if height < arc[0]:
            return self.points[0] + (height - arc[0]) * self.superior, self.superior.copy()
        point = np.array([np.interp(height, arc, self.points[:, c]) for c in range(3)])
        i = int(np.clip(np.searchsorted(arc, height), 0, len(arc) - 1))
        return point, self.tangents[i]

    def to_toml_table(self) -> dict:
        """The `[airway]` table of anatomy.toml, in mm."""
        return {"superior": [round(float(x), 6) for x in self.superior],
                "glottis_mm": [round(float(x), 3) for x in self.glottis_point * 1e3],
                "glottis_area_mm2": round(self.glottis_area * 1e6, 2),
                "centerline_mm": [[round(float(x), 3) for x in p] for p in self.points * 1e3],
                "section_area_mm2": [round(float(a) * 1e6, 2) for a in self.areas]}

    @classmethod
    def from_toml_table(cls, table: dict, where: str) -> "AirwayAxis":
        try:
            points = np.asarray(table["centerline_mm"], dtype=np.float64) * 1e-3
            areas = np.asarray(table["section_area_mm2"], dtype=np.float64) * 1e-6
            glottis = np.asarray(table["glottis_mm"], dtype=np.float64) * 1e-3
            superior = np.asarray(table["superior"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputFileError(f"{where}: [airway] needs centerline_mm (N x 3), section_area_mm2 (N), glottis_mm "
                                 f"(3) and superior (3) ({exc})") from None
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3 or areas.shape != (len(points),) or \
                glottis.shape != (3,) or superior.shape != (3,) or not np.isfinite(points).all() or \
                not np.isfinite(superior).all() or not np.isfinite(glottis).all() or not np.isfinite(areas).all() \
                or np.linalg.norm(superior) < 1e-9:
            raise InputFileError(f"{where}: [airway] has arrays of the wrong shape or non-finite values")
        station = int(np.argmin(np.linalg.norm(points - glottis, axis=1)))
        return cls(points=points, areas=areas, glottis=station, superior=superior / np.linalg.norm(superior),
                   target=glottis)


def _track(mesh: TriangleMesh, superior: np.ndarray, step: float) -> np.ndarray:
    """Centroids of the followed loop on planes normal to `superior`, lowest first."""
    height = mesh.vertices @ superior
    centres, previous, gap = [], None, 0.0
    for level in np.arange(height.min() + step / 2, height.max(), step):
        picked = _pick(plane_loops(mesh, level * superior, superior), superior, previous)
        if picked is None:
            if previous is not None:
                gap += step
                if gap > MAX_GAP:
                    break
            continue
        gap, previous = 0.0, picked[1]
        centres.append(previous)
    return np.array(centres).reshape(-1, 3)


def _refine(mesh: TriangleMesh, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroids and areas of the normal sections through `points` (a point whose
    normal section holds no loop around it keeps its place, area nan)."""
    out, areas = points.copy(), np.full(len(points), np.nan)
    for i, (p, t) in enumerate(zip(points, _tangents(_smooth(points)))):
        loops = [loop for loop in plane_loops(mesh, p, t) if loop_holds(loop, p, t)]
        found = [loop_area_centroid(loop, t) for loop in loops]
        found = [f for f in found if f[0] >= MIN_LOOP_AREA]
        if found:
            areas[i], out[i] = min(found, key=lambda f: f[0])
    return out, areas


def airway_axis(mesh: TriangleMesh, superior, step: float = STEP) -> AirwayAxis:
    """The centerline, section areas and glottis of the airway wall `mesh` [m] (module
    doc); `superior`: a vector toward the patient's head (the mouth)."""
    up = np.asarray(superior, dtype=np.float64).reshape(-1)
    if up.shape != (3,) or not np.isfinite(up).all() or np.linalg.norm(up) < 1e-9:
        raise ParameterError(f"superior direction {up.tolist()} is not allowed: must be 3 finite numbers, not all 0")
    up = up / np.linalg.norm(up)
    points = _track(mesh, up, step)
    if len(points) * step < MIN_TRACK:
        raise InputFileError(f"the airway surface holds closed sections over {len(points) * step * 1e3:.0f} mm of its "
                             f"axis (superior {np.round(up, 3).tolist()}): a centerline needs "
                             f"{MIN_TRACK * 1e3:.0f} mm (is it a tube, and is that the superior direction?)")
    for _ in range(2):
        refined, _ = _refine(mesh, points)
        points = _resample(_smooth(refined), step)
    _, areas = _refine(mesh, points)  # the points stay: smooth, a step apart
    margin = int(np.ceil(END_MARGIN / step))
    profile = np.array([np.nanmedian(areas[max(0, i - 1):i + 2]) if np.isfinite(areas[max(0, i - 1):i + 2]).any()
                        else np.nan for i in range(len(areas))])
    inner = np.arange(len(points))
    inner = inner[(inner >= margin) & (inner < len(points) - margin)]
    inner = inner[np.isfinite(profile[inner])]
    if len(inner) == 0:
        raise InputFileError("the airway surface has no closed normal section away from its ends: no glottis found")
    glottis = int(inner[np.argmin(profile[inner])])
    areas = np.where(np.isfinite(areas), areas, profile)
    areas = np.where(np.isfinite(areas), areas, 0.0)
    target = section_interior(mesh, points[glottis], _tangents(points)[glottis])
    return AirwayAxis(points=points, areas=areas, glottis=glottis, superior=up, target=target)


def loop_interior(loop: np.ndarray, normal: np.ndarray, samples: int = 41) -> np.ndarray:
    """The point inside a planar loop farthest from its edges (on a grid of samples^2)."""
    basis = _plane_basis(normal)
    centre = loop.mean(axis=0)
    p = (loop - centre) @ basis.T
    lo, hi = p.min(axis=0), p.max(axis=0)
    u, v = np.meshgrid(np.linspace(lo[0], hi[0], samples), np.linspace(lo[1], hi[1], samples))
    grid = np.column_stack([u.ravel(), v.ravel()])
    a, b = p, np.roll(p, -1, axis=0)
    crosses = ((a[None, :, 1] > grid[:, None, 1]) != (b[None, :, 1] > grid[:, None, 1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[None, :, 0] + (grid[:, None, 1] - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / \
            (b[None, :, 1] - a[None, :, 1])
    inside = (np.count_nonzero(crosses & (at > grid[:, None, 0]), axis=1) % 2) == 1
    if not inside.any():
        return centre
    ab = b - a
    t = np.clip(np.einsum("gsi,si->gs", grid[:, None] - a[None], ab) / np.maximum(np.einsum("si,si->s", ab, ab),
                                                                                 1e-30), 0.0, 1.0)
    gap = np.linalg.norm(a[None] + t[..., None] * ab[None] - grid[:, None], axis=2).min(axis=1)
    best = np.flatnonzero(inside)[np.argmax(gap[inside])]
    return centre + grid[best] @ basis


def section_interior(mesh: TriangleMesh, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """A point in the air of the normal section at `point`: the interior point of the loop
    holding it, else of the largest loop within MAX_JUMP (else `point`)."""
    loops = plane_loops(mesh, point, normal)
    holding = [loop for loop in loops if loop_holds(loop, point, normal)]
    near = holding or [loop for loop in loops if np.linalg.norm(loop.mean(axis=0) - point) <= MAX_JUMP]
    if not near:
        return point.copy()
    loop = max(near, key=lambda loop: loop_area_centroid(loop, normal)[0]) if not holding else \
        min(holding, key=lambda loop: loop_area_centroid(loop, normal)[0])
    return loop_interior(loop, normal)


def section_points(mesh: TriangleMesh, point: np.ndarray, normal: np.ndarray, count: int = 12,
                   fraction: float = 0.7) -> np.ndarray:
    """(count, 3) points spread round the normal section holding `point` (else the
    nearest loop), each `fraction` of the way from `point` to the loop [m]; empty where
    the plane cuts no loop."""
    loops = plane_loops(mesh, point, normal)
    holding = [loop for loop in loops if loop_holds(loop, point, normal)]
    if not (holding or loops):
        return np.zeros((0, 3))
    loop = min(holding or loops, key=lambda loop: np.linalg.norm(loop.mean(axis=0) - point))
    picks = loop[np.linspace(0, len(loop), count, endpoint=False).astype(int)]
    return point + fraction * (picks - point)


def crop_between(mesh: TriangleMesh, axis: AirwayAxis, below: float, above: float) -> TriangleMesh:
    """The faces of `mesh` between the planes normal to the centerline `below` and
    `above` [m] from the glottis (a face by its centroid: on the inner side of both
    planes, and nearest to the centerline between them give or take 10 mm)."""
    tri = mesh.vertices[mesh.faces]
    centre = tri.mean(axis=1)
    height, _ = axis.height_above_glottis(centre)
    lo_point, lo_dir = axis.station_at(-below)
    hi_point, hi_dir = axis.station_at(above)
    keep = ((centre - lo_point) @ lo_dir >= 0.0) & ((centre - hi_point) @ hi_dir <= 0.0) & \
        (height >= -below - 10e-3) & (height <= above + 10e-3)
    if not keep.any():
        raise InputFileError(f"no airway wall lies between {below * 1e3:g} mm below and {above * 1e3:g} mm above the "
                             "glottis")
    faces = mesh.faces[keep]
    used = np.unique(faces)
    remap = np.full(len(mesh.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriangleMesh(vertices=mesh.vertices[used], faces=remap[faces])
