"""The phantom experiment (paper section V): tissue reached from tracked tip poses.

The fiber tip's position and beam direction were tracked in photos of the printed
phantom, in the phantom's frame. Registered onto the mesh (analysis.registration),
each pose fires the same laser cone as a coverage run (sim.coverage: `rays` rays
uniform over the cone of full angle `divergence`, first hits within `laser_range` on
the scored surface). Where the pose file also gives the endoscope camera's pose, a hit
counts only if that camera sees it (sim.scene.rays.visible_from with the endoscope's field of
view and depth range); without camera columns every hit counts (the bench camera
watched from outside).

Pose file (CSV, phantom frame, mm): `x_mm,y_mm,z_mm,dx,dy,dz` (tip position and beam
direction, any length), optionally `cam_x_mm,cam_y_mm,cam_z_mm,cam_dx,cam_dy,cam_dz`
(camera position and view direction) on every row.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from larynx_sim.models.anatomy.surfaces import Anatomy
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.endoscope.tracked_poses import TipPoses
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.se3 import perpendicular
from larynx_sim.models.sheath.design import Design
from larynx_sim.sim.coverage.laser import beam_rays
from larynx_sim.sim.coverage.run import CoverageParams
from larynx_sim.sim.scene.rays import make_ray_engine, visible_from

_DEFAULTS = CoverageParams()


@dataclass(frozen=True)
class PhantomParams:
    """Laser rays per pose, full beam divergence [rad], laser range [m], seed and ray
    backend; the defaults are those of a coverage run with the steerable sheath's fiber
    (2 asin(NA) = 60 deg for the FP200ERT)."""

    rays: int = _DEFAULTS.rays
    divergence: float = Design().beam_cone("steerable")
    laser_range: float = _DEFAULTS.laser_range
    seed: int = _DEFAULTS.seed
    backend: str = _DEFAULTS.backend

    def __post_init__(self) -> None:
        CoverageParams(rays=self.rays, divergence=self.divergence, laser_range=self.laser_range,
                       seed=self.seed, backend=self.backend)  # the same checks and messages


@dataclass
class PhantomRun:
    """Per face of the scored surface: laser hits and hits the camera saw (the same
    where no camera was tracked); `poses_reaching`: poses with at least one hit;
    `outside_bounds`: tip positions outside the mesh's bounding box (a wrong
    registration shows here first)."""

    hits: np.ndarray
    seen_hits: np.ndarray
    camera_check: str
    poses_reaching: int
    outside_bounds: int
    params: PhantomParams = field(default_factory=PhantomParams)

    @property
    def covered(self) -> np.ndarray:
        """(F,) bool: reached (and seen, with a camera) at least once."""
        return self.seen_hits > 0


def beam_pose(position: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """4x4 tip pose [m] with its z axis along the unit `direction` (the beam; the
    roll about it is fixed by the direction alone, so equal directions give equal rays)."""
    z = np.asarray(direction, dtype=np.float64)
    x = perpendicular(z)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    pose[:3, 3] = position
    return pose


RAYS_PER_CALL = 262_144  # rays of whole poses cast together (about 50 MB of arrays), not one pose at a time
MAX_RAYS = 100_000_000  # poses x rays of one experiment: about 2.5 min here (SECONDS_PER_RAY)
SECONDS_PER_RAY = 1.5e-6  # the estimate's rate: phantom-1 with camera columns, AMD EPYC, 2 logical cores


def run_phantom_experiment(anatomy: Anatomy, poses: TipPoses, params: PhantomParams = PhantomParams(),
                           endoscope: EndoscopeDesign | None = None, progress=None) -> PhantomRun:
    """Cast the laser from every pose, given in the mesh frame [m], onto the scored
    surface; the camera check uses `endoscope`'s camera (default: the Pentax's). The rays
    of as many whole poses as fit in RAYS_PER_CALL are cast together, each pose's drawn in
    turn from one stream (the same rays as one pose at a time), so time is linear in
    poses x rays (at most MAX_RAYS) and memory flat: `progress(n)` is told of every n
    poses done."""
    if len(poses.positions) * params.rays > MAX_RAYS:
        raise ParameterError(f"{len(poses.positions)} tip poses x {params.rays} rays = "
                             f"{len(poses.positions) * params.rays:.3g} rays are not allowed: at most {MAX_RAYS:.0e} "
                             "(fewer poses or fewer --rays)")
    per_call = max(1, RAYS_PER_CALL // params.rays)
    endoscope = endoscope or EndoscopeDesign()
    scored = anatomy.scored
    engine = make_ray_engine(scored, params.backend)
    hits = np.zeros(len(scored.faces), dtype=np.int64)
    seen_hits = np.zeros(len(scored.faces), dtype=np.int64)
    rng = np.random.default_rng(np.random.SeedSequence([params.seed, 1]))  # as sim.coverage
    reaching = 0
    for first in range(0, len(poses.positions), per_call):
        chunk = range(first, min(first + per_call, len(poses.positions)))
        shots = [beam_rays(beam_pose(poses.positions[i], poses.directions[i]), params.rays,
                           params.divergence / 2.0, rng) for i in chunk]
        origins, directions = np.concatenate([o for o, _ in shots]), np.concatenate([d for _, d in shots])
        owner = np.repeat(np.arange(first, chunk.stop), params.rays)  # the pose of each ray
        reached = engine.first_hits(origins, directions, params.laser_range)
        ok = reached.hit
        reaching += len(np.unique(owner[ok]))
        face, point = reached.face[ok], reached.point[ok]
        np.add.at(hits, face, 1)
        if poses.camera_positions is not None and ok.any():
            seen = visible_from(engine, poses.camera_positions[owner[ok]], point, face,
                                poses.camera_directions[owner[ok]], endoscope.camera_fov, endoscope.camera_near,
                                endoscope.camera_far)
            np.add.at(seen_hits, face[seen], 1)
        if progress is not None:
            progress(len(chunk))
    lo, hi = scored.bounds
    outside = int(np.sum(np.any((poses.positions < lo) | (poses.positions > hi), axis=1)))
    return PhantomRun(hits=hits, seen_hits=hits.copy() if poses.camera_positions is None else seen_hits,
                      camera_check="none" if poses.camera_positions is None else "rays",
                      poses_reaching=reaching, outside_bounds=outside, params=params)
