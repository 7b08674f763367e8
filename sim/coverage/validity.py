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

from larynx_sim.models.collision.tissue_volume import TissueVolume
from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics
from larynx_sim.models.endoscope.instrument_choice import instrument_body
from larynx_sim.models.se3 import Stations
from larynx_sim.models.sheath.instrument_kinematics import InstrumentChain
from larynx_sim.sim.scene.configuration import HULL_TOLERANCE
from larynx_sim.sim.scene.rays import EmbreeRayEngine

REASONS = ("out_of_view", "hidden", "collision", "out_of_bounds")
GROUP = 8  # stations cleared together when their middle one is far from the tissue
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
            return built.configurator.sinks_deeper(data, q, tolerance)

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
        whose centre is farther from the tissue than their radius are skipped (their
        points are not even placed), and so are the instrument's rings still inside the
        working channel: they lie inside the scope, whose own rings (and the guard's
        solid geoms) check that part."""
        _, instrument = self.instrument.frames(poses.exit, q, spacing=self.points.instrument_ring_spacing)
        hit = self.volume.contains(poses.tip[:, :3, 3])
        todo = np.flatnonzero(~hit)
        if len(todo):
            centres = instrument.centres[todo]
            exit_pose = poses.exit[todo]
            ahead = np.einsum("nsi,ni->ns", centres - exit_pose[:, None, :3, 3], exit_pose[:, :3, 2]) >= -1e-9
            hit[todo[self._rings_inside(instrument, todo, centres, ahead, self._instrument_ring)]] = True
        todo = np.flatnonzero(~hit)
        if len(todo):
            scope = self.endoscope.backbone(q[todo], self.points.scope_ring_spacing)
            hit[todo[self._rings_inside(scope, np.arange(len(todo)), scope.centres, None, self._scope_ring)]] = True
        return hit

    def _rings_inside(self, stations: Stations, rows: np.ndarray, centres: np.ndarray, keep: np.ndarray | None,
                      offsets: np.ndarray) -> np.ndarray:
        """Indices into `rows` of the configurations with a ring point inside the tissue:
        `stations` of all configurations, `rows` the ones asked about, `centres` (R, S, 3)
        their station centres, `keep` (R, S) the stations to test (None: all), `offsets`
        (P, 3) the ring in a station's frame."""
        radius = self.radius_of(offsets)
        candidate = self._near_groups(centres, radius)
        if keep is not None:
            candidate &= keep
        config, station = np.nonzero(candidate)
        near = self.volume.distance_bound(centres[config, station]) <= radius
        config, station = config[near], station[near]
        if len(config) == 0:
            return config
        rotations = stations.rotations(rows[config], station)
        points = centres[config, station][:, None, :] + sum(
            rotations[:, None, :, axis] * offsets[None, :, axis, None] for axis in range(3) if offsets[:, axis].any())
        inside = self.volume.contains(points.reshape(-1, 3)).reshape(len(config), len(offsets)).any(axis=1)
        return np.unique(config[inside])

    def _near_groups(self, centres: np.ndarray, radius: float) -> np.ndarray:
        """(R, S) bool: stations whose group of GROUP consecutive stations may come within
        `radius` of the tissue. A group is cleared when its middle station's distance
        bound exceeds `radius` plus the group's own extent: every station of it is then
        farther than `radius` from the tissue, and so is every point of its ring (an exact
        shortcut: the stations it clears could hold no ring point inside)."""
        r, s, _ = centres.shape
        groups = -(-s // GROUP)
        padded = np.concatenate([centres, np.repeat(centres[:, -1:], groups * GROUP - s, axis=1)], axis=1)
        grouped = padded.reshape(r, groups, GROUP, 3)
        middle = grouped[:, :, GROUP // 2]
        offset = grouped - middle[:, :, None]
        extent = np.sqrt(np.einsum("rgkj,rgkj->rgk", offset, offset).max(axis=2))
        close = self.volume.distance_bound(middle.reshape(-1, 3)).reshape(r, groups) <= radius + extent
        return np.repeat(close, GROUP, axis=1)[:, :s]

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
