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
    the first configuration that reached the face, and the first whose camera saw it
    lased (-1: none); ray counts (laser and camera-check rays)."""

    hits: np.ndarray
    seen_hits: np.ndarray
    laser_rays: int
    camera_rays: int
    first_reached: np.ndarray | None = None
    first_seen: np.ndarray | None = None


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


def cast_coverage(engine: RayEngine, tip_poses: np.ndarray, camera_poses: np.ndarray, rays: int,
                  half_angle: float, laser_range: float, endoscope: EndoscopeDesign,
                  rng: np.random.Generator, camera_check: CameraCheck | None = None,
                  candidate_radius: float = 7e-3, beam_axis: np.ndarray | None = None) -> RayStageResult:
    """Laser hits and camera-seen hits per face of `engine.mesh` over all configurations.

    tip_poses, camera_poses: (N, 4, 4) world [m]; rays per configuration; half_angle
    [rad] of the beam cone around `beam_axis` (unit, tip frame; None: the tip's +z, an
    angled fiber's is models.endoscope.instrument_choice.Instrument.beam_axis); laser_range [m];
    camera_check: None for occlusion rays on `engine`, else a CameraCheck;
    candidate_radius [m]. Same rng state -> same result.
    """
    faces = len(engine.mesh.faces)
    hits = np.zeros(faces, dtype=np.int64)
    seen_hits = np.zeros(faces, dtype=np.int64)
    first_reached, first_seen = np.full(faces, -1, dtype=np.int64), np.full(faces, -1, dtype=np.int64)
    fast = isinstance(engine, EmbreeRayEngine)
    max_edge = max_edge_lengths(engine.mesh)
    n, camera_rays = len(tip_poses), 0
    for start in range(0, n, BATCH):
        tips = tip_poses[start:start + BATCH]
        k = len(tips)
        local = laser_directions(rays * k, half_angle, rng, beam_axis).reshape(k, rays, 3)
        rotations = tips[:, :3, :3].transpose(0, 2, 1)
        config = np.repeat(np.arange(start, start + k), rays)
        if fast:
            directions = np.matmul(local, rotations.astype(np.float32)).reshape(-1, 3)
            o_local = np.repeat(engine.to_local(tips[:, :3, 3]), rays, axis=0)
            face, t_mm = embree_candidate_hits(engine, o_local, directions, laser_range, candidate_radius, max_edge)
            ok = face >= 0
            face, config = face[ok], config[ok]
            point_local = o_local[ok] + t_mm[ok, None] * directions[ok]
        else:
            directions = np.matmul(local, rotations).reshape(-1, 3)
            reached = first_candidate_hits(engine, np.repeat(tips[:, :3, 3], rays, axis=0), directions,
                                           laser_range, candidate_radius, max_edge)
            ok = reached.hit
            face, config, point = reached.face[ok], config[ok], reached.point[ok]
        hits += np.bincount(face, minlength=faces)
        _note_first(first_reached, face, config)
        if camera_check is None and fast:
            per_config = np.bincount(config - start, minlength=k)  # config is sorted
            cameras = camera_poses[start:start + k]
            seen, cast = _embree_visible(engine, np.repeat(engine.to_local(cameras[:, :3, 3]), per_config, axis=0),
                                         np.repeat(cameras[:, :3, 2].astype(np.float32), per_config, axis=0),
                                         point_local, face, endoscope)
            camera_rays += cast
            seen_hits += np.bincount(face[seen], minlength=faces)
            _note_first(first_seen, face[seen], config[seen])
            continue
        bounds = np.searchsorted(config, np.arange(start, start + k + 1))  # config is sorted
        for c in range(start, start + k):
            mine = slice(bounds[c - start], bounds[c - start + 1])
            if mine.start == mine.stop:
                continue
            camera = camera_poses[c]
            points = engine.from_local(point_local[mine]) if fast else point[mine]
            if camera_check is not None:
                seen = camera_check(c, points, face[mine])
            else:
                seen = visible_from(engine, camera[:3, 3], points, face[mine], camera[:3, 2],
                                    endoscope.camera_fov, endoscope.camera_near, endoscope.camera_far)
                camera_rays += mine.stop - mine.start
            np.add.at(seen_hits, face[mine][seen], 1)
            _note_first(first_seen, face[mine][seen], config[mine][seen])
    return RayStageResult(hits=hits, seen_hits=seen_hits, laser_rays=n * rays, camera_rays=camera_rays,
                          first_reached=first_reached, first_seen=first_seen)
