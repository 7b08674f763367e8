"""The coverage ray stage: a laser shot from every sampled tip, and the camera check of
each hit (paper section IV).

Per configuration, `rays` directions uniform over the beam's spherical cap (around the
instrument's beam axis: the tip's z, or an angled fiber's offset axis) leave the fiber
tip; the first face each one hits within the laser range is reached (as in the
lab framework, only faces whose three vertices lie within `candidate_radius`, 7 mm, of
the tip are candidates: a ray passes the others), and counts as seen when the
endoscope camera of the same configuration sees that hit point (`camera_check`:
"rays", occlusion rays as in sim.scene.rays.visible_from, or "render", a depth render, see
sim.coverage.depth_check): the strict protocol's test.

Configurations are processed in batches so that each backend call gets tens of
thousands of rays. With the Embree backend the stage talks to Embree in its own
float32 millimetre frame and skips the float64 re-intersection that
`RayEngine.first_hits` adds (the range cut is then decided in float32, about 1e-6 mm),
which keeps it close to raw Embree speed; other backends go through `first_hits`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.sim.coverage.laser import laser_directions
from larynx_sim.sim.scene.rays import EmbreeRayEngine, RayEngine, first_candidate_hits, max_edge_lengths, visible_from

BATCH = 64  # configurations per backend call


@dataclass
class RayStageResult:
    """Per scored face: laser hits within range, and of those the ones the camera sees;
    the configurations whose laser reached the face, and those whose camera saw it
    lased (the incidence counts of the coverage estimate, analysis.coverage_estimate);
    the first configuration that reached the face, and the first whose camera saw it
    lased (-1: none); ray counts (laser and camera-check rays)."""

    hits: np.ndarray
    seen_hits: np.ndarray
    laser_rays: int
    camera_rays: int
    first_reached: np.ndarray | None = None
    first_seen: np.ndarray | None = None
    configs_reached: np.ndarray | None = None
    configs_seen: np.ndarray | None = None


def _count_configs(counts: np.ndarray, faces: np.ndarray, configs: np.ndarray) -> None:
    """counts[f] += the number of distinct configurations among the (face, config) hits."""
    if len(faces):
        pairs = np.unique(configs.astype(np.int64) * len(counts) + faces)
        counts += np.bincount(pairs % len(counts), minlength=len(counts))


def _note_first(first: np.ndarray, faces: np.ndarray, configs: np.ndarray) -> None:
    """first[f] = the smallest configuration in `configs` for faces still unset (-1);
    batches come in configuration order, so earlier batches win."""
    new = first[faces] < 0
    if new.any():
        f, c = faces[new], configs[new]
        order = np.lexsort((c, f))
        f, c = f[order], c[order]
        lead = np.r_[True, f[1:] != f[:-1]]
        first[f[lead]] = c[lead]


# A camera check answers, for hits of one configuration, which ones the camera sees:
# (configuration index, points [m] (n, 3), faces (n,)) -> (n,) bool.
CameraCheck = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def _embree_visible(engine: EmbreeRayEngine, cameras_local: np.ndarray, views: np.ndarray,
                    points_local: np.ndarray, faces: np.ndarray, endoscope: EndoscopeDesign,
                    eps_mm: float = 1e-3) -> tuple[np.ndarray, int]:
    """visible_from in Embree's frame (mm, float32), one camera per point: in the view
    cone and range, and the occlusion ray from the camera meets nothing before the
    point but the point's own face. Returns (seen, occlusion rays cast)."""
    v = points_local - cameras_local
    dist = np.sqrt(np.einsum("ij,ij->i", v, v))
    cos_angle = np.einsum("ij,ij->i", v, views) / np.where(dist > 0.0, dist, 1.0)
    seen = ((dist >= endoscope.camera_near * 1e3) & (dist <= endoscope.camera_far * 1e3)
            & (cos_angle >= math.cos(0.5 * endoscope.camera_fov)))
    # Unnormalised directions: Embree's t is then the fraction of the way to the point.
    if seen.all():
        first = engine.first_faces_local(cameras_local, v, 1.0 - eps_mm / dist)
        return (first == -1) | (first == faces), len(seen)
    idx = np.flatnonzero(seen)
    if len(idx):
        first = engine.first_faces_local(cameras_local[idx], v[idx], 1.0 - eps_mm / dist[idx])
        seen[idx] = (first == -1) | (first == faces[idx])
    return seen, len(idx)


def embree_candidate_hits(engine: EmbreeRayEngine, o_local: np.ndarray, directions: np.ndarray,
                           reach: float, radius: float, max_edge: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`first_candidate_hits` in Embree's frame (float32 mm): faces and distances [mm];
    only the rare rays whose face may reach beyond `radius` leave the fast path."""
    face, t_mm = engine.first_hits_local(o_local, directions, reach * 1e3)
    check = np.flatnonzero((face >= 0) & (t_mm + max_edge[np.maximum(face, 0)] * 1e3 > radius * 1e3))
    if len(check):
        origins = engine.from_local(o_local[check])
        again = first_candidate_hits(engine, origins, directions[check].astype(np.float64), reach, radius, max_edge)
        face[check] = again.face
        t_mm[check] = np.where(again.hit, again.distance * 1e3, np.inf).astype(np.float32)
    return face, t_mm


class LaserPass:
    """The laser pass of one run, fed its configurations in order (`cast`, as often as
    the run grows): the rays come from one stream in configuration order, so casting
    configurations in any number of steps gives the result of casting them at once.

    engine: the scored surface's ray engine; rays per configuration; half_angle [rad] of
    the beam cone around `beam_axis` (unit, tip frame; None: the tip's +z, an angled
    fiber's is models.endoscope.instrument_choice.Instrument.beam_axis); laser_range [m];
    camera_check: None for occlusion rays on `engine`, else a CameraCheck (it answers
    for configuration indices counted from the first cast); candidate_radius [m];
    marks: configuration counts at which to keep the incidence counts as they stand
    (`prefix_counts`: the estimators' rates at earlier counts of the same run)."""

    def __init__(self, engine: RayEngine, rays: int, half_angle: float, laser_range: float,
                 endoscope: EndoscopeDesign, rng: np.random.Generator, camera_check: CameraCheck | None = None,
                 candidate_radius: float = 7e-3, beam_axis: np.ndarray | None = None, marks=()):
        self.engine, self.rays, self.half_angle, self.laser_range = engine, rays, half_angle, laser_range
        self.endoscope, self.rng, self.camera_check = endoscope, rng, camera_check
        self.candidate_radius, self.beam_axis = candidate_radius, beam_axis
        faces = len(engine.mesh.faces)
        self.hits, self.seen_hits = np.zeros(faces, dtype=np.int64), np.zeros(faces, dtype=np.int64)
        self.first_reached, self.first_seen = np.full(faces, -1, dtype=np.int64), np.full(faces, -1, dtype=np.int64)
        self.configs_reached, self.configs_seen = np.zeros(faces, dtype=np.int64), np.zeros(faces, dtype=np.int64)
        self.fast = isinstance(engine, EmbreeRayEngine)
        self.max_edge = max_edge_lengths(engine.mesh)
        self.configs, self.camera_rays = 0, 0
        self.marks = set(marks)
        self.prefix_counts: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # n -> (configs_reached, configs_seen)

    def result(self) -> RayStageResult:
        """The pass so far, as copies."""
        return RayStageResult(hits=self.hits.copy(), seen_hits=self.seen_hits.copy(),
                              laser_rays=self.configs * self.rays, camera_rays=self.camera_rays,
                              first_reached=self.first_reached.copy(), first_seen=self.first_seen.copy(),
                              configs_reached=self.configs_reached.copy(), configs_seen=self.configs_seen.copy())

    def cast(self, tip_poses: np.ndarray, camera_poses: np.ndarray) -> None:
        """Cast the next configurations: tip_poses, camera_poses (N, 4, 4) world [m]."""
        offset, end = self.configs, self.configs + len(tip_poses)
        cuts = sorted({m for m in self.marks if offset < m < end} | {end})
        done = offset
        for cut in cuts:  # batches end at the marks (the rays do not depend on the batching)
            for start in range(done, cut, BATCH):
                stop = min(start + BATCH, cut)
                self._batch(start, tip_poses[start - offset:stop - offset], camera_poses[start - offset:stop - offset])
            done = cut
            if cut in self.marks:
                self.prefix_counts[cut] = (self.configs_reached.copy(), self.configs_seen.copy())
        self.configs = end

    def _batch(self, start: int, tips: np.ndarray, cameras: np.ndarray) -> None:
        engine, faces, rays, endoscope = self.engine, len(self.hits), self.rays, self.endoscope
        k = len(tips)
        local = laser_directions(rays * k, self.half_angle, self.rng, self.beam_axis).reshape(k, rays, 3)
        rotations = tips[:, :3, :3].transpose(0, 2, 1)
        config = np.repeat(np.arange(start, start + k), rays)
        if self.fast:
            directions = np.matmul(local, rotations.astype(np.float32)).reshape(-1, 3)
            o_local = np.repeat(engine.to_local(tips[:, :3, 3]), rays, axis=0)
            face, t_mm = embree_candidate_hits(engine, o_local, directions, self.laser_range, self.candidate_radius,
                                               self.max_edge)
            ok = face >= 0
            face, config = face[ok], config[ok]
            point_local = o_local[ok] + t_mm[ok, None] * directions[ok]
        else:
            directions = np.matmul(local, rotations).reshape(-1, 3)
            reached = first_candidate_hits(engine, np.repeat(tips[:, :3, 3], rays, axis=0), directions,
                                           self.laser_range, self.candidate_radius, self.max_edge)
            ok = reached.hit
            face, config, point = reached.face[ok], config[ok], reached.point[ok]
        self.hits += np.bincount(face, minlength=faces)
        _note_first(self.first_reached, face, config)
        _count_configs(self.configs_reached, face, config - start)
        if self.camera_check is None and self.fast:
            per_config = np.bincount(config - start, minlength=k)  # config is sorted
            seen, cast = _embree_visible(engine, np.repeat(engine.to_local(cameras[:, :3, 3]), per_config, axis=0),
                                         np.repeat(cameras[:, :3, 2].astype(np.float32), per_config, axis=0),
                                         point_local, face, endoscope)
            self.camera_rays += cast
            self.seen_hits += np.bincount(face[seen], minlength=faces)
            _note_first(self.first_seen, face[seen], config[seen])
            _count_configs(self.configs_seen, face[seen], config[seen] - start)
            return
        bounds = np.searchsorted(config, np.arange(start, start + k + 1))  # config is sorted
        for c in range(start, start + k):
            mine = slice(bounds[c - start], bounds[c - start + 1])
            if mine.start == mine.stop:
                continue
            camera = cameras[c - start]
            points = engine.from_local(point_local[mine]) if self.fast else point[mine]
            if self.camera_check is not None:
                seen = self.camera_check(c, points, face[mine])
            else:
                seen = visible_from(engine, camera[:3, 3], points, face[mine], camera[:3, 2],
                                    endoscope.camera_fov, endoscope.camera_near, endoscope.camera_far)
                self.camera_rays += mine.stop - mine.start
            np.add.at(self.seen_hits, face[mine][seen], 1)
            _note_first(self.first_seen, face[mine][seen], config[mine][seen])
            self.configs_seen[np.unique(face[mine][seen])] += 1


def cast_coverage(engine: RayEngine, tip_poses: np.ndarray, camera_poses: np.ndarray, rays: int,
                  half_angle: float, laser_range: float, endoscope: EndoscopeDesign,
                  rng: np.random.Generator, camera_check: CameraCheck | None = None,
                  candidate_radius: float = 7e-3, beam_axis: np.ndarray | None = None) -> RayStageResult:
    """Laser hits and camera-seen hits per face of `engine.mesh` over all configurations
    (one `LaserPass` cast at once): tip_poses, camera_poses (N, 4, 4) world [m]; the rest
    as LaserPass's. Same rng state -> same result."""
    laser = LaserPass(engine, rays, half_angle, laser_range, endoscope, rng, camera_check, candidate_radius,
                      beam_axis)
    laser.cast(tip_poses, camera_poses)
    return laser.result()
