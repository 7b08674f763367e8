"""Whether a configuration is valid, vectorised: the protocols' tests (facts.md).

In this order, the first failure naming the rejection:
1. "out_of_view": the fiber tip, in the camera frame, has z <= far (50 mm) and lies
   within fov / 2 (42.5 deg) of the camera axis; the strict protocol also asks for at
   least `near` (3 mm) between camera and tip, the lab's test for none;
2. "hidden": the segment from the camera to the tip crosses no face of the tissue
   surface before the tip;
3. "collision": paper: none of the lab's surface points is inside the tissue volume:
   10 points around each ring of the endoscope (radius 2.69 mm, rings at most 0.7 mm
   apart along its backbone from the base to the tip face), 10 around each ring of
   the instrument (its outer radius, at most 0.3 mm apart, from the channel exit to
   the tip), and the tip itself; and, this project's addition, no scope or instrument
   geom of the MuJoCo scene sinks deeper than HULL_TOLERANCE into the tissue hulls
   (between the lab's points 3-5 % of its valid configurations do, by up to 0.4 mm).
   Strict: no scope or instrument geom touches a tissue hull at all;
4. "out_of_bounds": the tip lies inside the tissue surface's axis-aligned bounds.
The order only decides which reason a rejection is counted under: a configuration is
valid when it passes all four. Poses come from the analytic kinematics
(models.endoscope.endoscope_kinematics, models.sheath.instrument_kinematics), which the MuJoCo scene
follows within 0.05 mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from larynx_sim.models.anatomy.tissue_volume import TissueVolume
from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics
from larynx_sim.models.endoscope.instrument_choice import instrument_body
from larynx_sim.models.sheath.instrument_kinematics import InstrumentChain
from larynx_sim.sim.scene.configuration import HULL_TOLERANCE
from larynx_sim.sim.scene.rays import EmbreeRayEngine

REASONS = ("out_of_view", "hidden", "collision", "out_of_bounds")
VALID = -1  # reason code of a valid configuration; else the index into REASONS


@dataclass(frozen=True)
class LabSurfacePoints:
    """How the lab samples the robot's surface for its collision test [m]."""

    scope_ring_spacing: float = 0.7e-3
    instrument_ring_spacing: float = 0.3e-3
    points_per_ring: int = 10


def ring(radius: float, count: int) -> np.ndarray:
    """(count, 3) points on a circle of `radius` [m] in a frame's x-y plane."""
    phi = 2.0 * np.pi * np.arange(count) / count
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros(count)])


def ring_points(frames: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(K * P, 3) points `offsets` (P, 3) placed in each of `frames` (K, 4, 4)."""
    points = np.matmul(frames[:, :3, :3], offsets.T) + frames[:, :3, 3:4]
    return points.transpose(0, 2, 1).reshape(-1, 3)


@dataclass
class LabPoses:
    """Poses of a batch of configurations, world [m]: tips (N, 4, 4), cameras
    (N, 4, 4), channel exits (N, 4, 4)."""

    tip: np.ndarray
    camera: np.ndarray
    exit: np.ndarray


class Validity:
    """The lab's test on one scene: endoscope and instrument kinematics, the tissue
    volume, and a ray engine on the tissue surface (occlusion, bounds)."""

    def __init__(self, endoscope: EndoscopeKinematics, instrument: InstrumentChain, instrument_radius: float,
                 volume: TissueVolume | None, surface: EmbreeRayEngine,
                 points: LabSurfacePoints | None = LabSurfacePoints(), eps: float = 1e-6,
                 guard: Callable[[np.ndarray], np.ndarray] | None = None, near: float = 0.0):
        """volume and points: the lab's point test (None: none); guard(q) -> (N,) bool:
        which configurations collide otherwise (the MuJoCo hulls); near [m]: the
        camera's near limit."""
        if (volume is None) != (points is None):
            raise ValueError("give both the tissue volume and the surface points, or neither")
        self.endoscope, self.instrument, self.volume, self.surface = endoscope, instrument, volume, surface
        self.points, self.eps, self.guard, self.near = points, float(eps), guard, float(near)
        design = endoscope.design
        self.cos_half_fov = float(np.cos(0.5 * design.camera_fov))
        self.far = float(design.camera_far)
        self.bounds = np.asarray(surface.mesh.bounds, dtype=float)
        count = points.points_per_ring if points is not None else 1
        self._scope_ring = ring(design.radius, count)
        self._instrument_ring = ring(instrument_radius, count)

    @classmethod
    def for_scene(cls, built, protocol: str = "paper", points: LabSurfacePoints = LabSurfacePoints()) -> "Validity":
        """The protocol's test on a `BuiltScene`: its placement, instrument and designs,
        its tissue surface, and for "paper" the tissue volume of its wall (cached)."""
        from larynx_sim.models.endoscope.endoscope_kinematics import base_pose
        from larynx_sim.sim.scene.builder import tissue_volume

        d = built.description
        anatomy = built.anatomy
        endoscope = EndoscopeKinematics(base_pose(anatomy.entry_point, anatomy.entry_point + anatomy.entry_direction,
                                                  d.endoscope), d.endoscope)
        steerable = instrument_body(d.instrument) == "steerable"  # an angled fiber is the traditional body
        instrument = InstrumentChain(d.design, steerable=steerable)
        radius = d.design.sheath.outer_radius if steerable else d.design.traditional.diameter / 2.0
        data = built.new_data()
        tolerance = HULL_TOLERANCE if protocol == "paper" else 0.0

        def touches(q: np.ndarray) -> np.ndarray:
            return built.configurator.penetrations(data, q) > tolerance

        surface = EmbreeRayEngine(anatomy.tissue)
        if protocol == "paper":
            return cls(endoscope, instrument, radius, tissue_volume(anatomy), surface, points, guard=touches)
        return cls(endoscope, instrument, radius, None, surface, None, guard=touches, near=d.endoscope.camera_near)

    def poses(self, q: np.ndarray) -> LabPoses:
        """Tip, camera and channel-exit poses of configurations q (N, 6) SI."""
        q = np.atleast_2d(q)
        scope_tip = self.endoscope.tip(q)
        exit_pose = self.endoscope.channel(scope_tip)
        tip, _ = self.instrument.frames(exit_pose, q)
        return LabPoses(tip=tip, camera=self.endoscope.camera(scope_tip), exit=exit_pose)

    def collides(self, q: np.ndarray, poses: LabPoses) -> np.ndarray:
        """(N,) bool: some surface point of configuration i is inside the tissue. Rings
        whose centre is farther from the tissue than their radius are skipped, and so are
        the instrument's rings still inside the working channel: they lie inside the
        scope, whose own rings (and the guard's solid geoms) check that part."""
        scope = self.endoscope.backbone(q, self.points.scope_ring_spacing)
        tip, instrument = self.instrument.frames(poses.exit, q, spacing=self.points.instrument_ring_spacing)
        hit = self.volume.contains(tip[:, :3, 3])
        parts = ((instrument, self._instrument_ring, True), (scope, self._scope_ring, False))
        for frames, offsets, in_channel in parts:
            todo = np.flatnonzero(~hit)
            if len(todo) == 0:
                break
            frames = frames[todo]
            stations = frames.shape[1]
            centres = frames[:, :, :3, 3]
            near = self.volume.distance_bound(centres.reshape(-1, 3)) <= self.radius_of(offsets)
            if in_channel:
                ahead = np.einsum("nsi,ni->ns", centres - poses.exit[todo, None, :3, 3], poses.exit[todo, :3, 2])
                near &= ahead.reshape(-1) >= -1e-9
            if not near.any():
                continue
            flat = frames.reshape(-1, 4, 4)[near]
            owner = np.repeat(np.flatnonzero(near) // stations, len(offsets))
            inside = self.volume.contains(ring_points(flat, offsets))
            hit[todo[np.unique(owner[inside])]] = True
        return hit

    def blocked(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool: configurations q (N, 6) fail the collision test (step 3)."""
        q = np.atleast_2d(q)
        hit = np.zeros(len(q), dtype=bool)
        if self.volume is not None:
            hit |= self.collides(q, self.poses(q))
        if self.guard is not None:
            hit[~hit] = self.guard(q[~hit])
        return hit

    @staticmethod
    def radius_of(offsets: np.ndarray) -> float:
        return float(np.sqrt((offsets ** 2).sum(axis=1)).max())

    def reasons(self, q: np.ndarray) -> tuple[np.ndarray, LabPoses]:
        """Reason codes (N,) (VALID or an index into REASONS) and the poses."""
        q = np.atleast_2d(q)
        poses = self.poses(q)
        reason = np.full(len(q), VALID, dtype=np.int8)
        camera, view = poses.camera[:, :3, 3], poses.camera[:, :3, 2]
        v = poses.tip[:, :3, 3] - camera
        dist = np.sqrt(np.einsum("ij,ij->i", v, v))
        along = np.einsum("ij,ij->i", v, view)
        in_view = (along <= self.far) & (along >= self.cos_half_fov * dist) & (dist > 0.0) & (dist >= self.near)
        reason[~in_view] = 0
        todo = np.flatnonzero(in_view)
        if len(todo):
            local_camera = self.surface.to_local(camera[todo])
            direction = (v[todo] * 1e3).astype(np.float32)  # unnormalised: t = fraction of the way
            first = self.surface.first_faces_local(local_camera, direction,
                                                   (1.0 - self.eps / dist[todo]).astype(np.float32))
            hidden = first >= 0
            reason[todo[hidden]] = 1
            todo = todo[~hidden]
        if len(todo) and self.volume is not None:
            hit = self.collides(q[todo], LabPoses(poses.tip[todo], poses.camera[todo], poses.exit[todo]))
            reason[todo[hit]] = 2
            todo = todo[~hit]
        if len(todo) and self.guard is not None:
            hit = self.guard(q[todo])
            reason[todo[hit]] = 2
            todo = todo[~hit]
        if len(todo):
            tip = poses.tip[todo, :3, 3]
            out = np.any((tip < self.bounds[0]) | (tip > self.bounds[1]), axis=1)
            reason[todo[out]] = 3
        return reason, poses
