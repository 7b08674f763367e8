"""Automatic endoscope placement: an entry point, an axis, a roll and a curvature of the
bending section at the start, for an anatomy.

The search, in three rounds:
1. Geometry (no simulation). The tip face at heights above the glottis along the
   centerline (every millimetre of the clinical envelope `above_mm`), moved off the
   centerline within the section (0 and 2 mm, six directions); its direction along the
   centerline there or tilted from it up to `max_tilt_deg` (eight directions per tilt);
   the bending section straight or curved (20 and 40 1/m, eight directions), so the
   scope can follow a curved airway as a flexible scope does (sim.planning.clearance
   turns the tip into the base, the entry point, the axis and the roll). Kept where the
   scope, from its base to its tip face, clears the tissue surface by `margin_mm`
   beyond its radius, the instrument's 3 mm out of the channel too (1.8 mm from the
   axis), where the entry point lies within the tissue's bounds (the loader's rule),
   and where the glottis (a point in the air of its section) lies in the camera's
   85 deg cone within 50 mm, unoccluded
   (sim.scene.rays.visible_from). Distances: a grid's lower bound first, then exact.
2. Cheap estimates: the steerable fiber's paper-protocol coverage (sim.coverage, the
   same run as `coverage`, with `estimate_configs` x `estimate_rays`) of the clearest
   straight start and the clearest start every 5 mm of height; then the best
   `finalists` again with four times the configurations, twice the rays and another
   seed. A start that the protocol refuses (its hulls or the lab's surface points in
   the tissue), or around which its RRT accepts
   fewer than 2 % of 2,500 candidates (a start too tight to grow from), is dropped.
3. Full runs (10,000 x 1,000, in parallel) of two contenders: the best of the
   finalists, and the anatomy's existing pose where it keeps every rule above (clean
   by the margin, the glottis in view, inside the envelope), else the second-best
   finalist. The larger full-run area wins: the cheap estimates rank poses with a
   bias (a pose high in the airway sees much early and little late), so the last word
   is the run `coverage` makes, and `place` never replaces a given pose with one its
   own full run finds worse. Then the winner's deepest contact with the tissue hulls
   (sim.scene.configuration.SceneConfigurator.penetration).

Where none of the shortlist leaves the sampler room, the next clearest poses (one
per millimetre of height) are tried, up to ROOM_RETRIES. Where no start at all sees the
glottis's interior point (it can hide behind the false folds of an excised larynx),
round 1 is run again with the glottis partly in view: its interior point or any of
GLOTTIS_POINTS points spread round its section, GLOTTIS_FRACTION of the way to the edge.

The envelope's angle holds for both the scope's axis (the entry axis) and its tip's
view, from the centerline at the tip. Same
anatomy and parameters, same pose and numbers (seeded runs).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import time

import numpy as np

from larynx_sim.models.anatomy.airway_axis import AirwayAxis, section_points
from larynx_sim.models.anatomy.loader import ENTRY_MARGIN
from larynx_sim.models.anatomy.surface_distance import SurfaceDistance
from larynx_sim.models.anatomy.surfaces import Anatomy
from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics, base_pose
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.run_limits import check_workers
from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
from larynx_sim.sim.planning.clearance import DistanceGrid, StartBodies, bodies_from_tips, select
from larynx_sim.sim.scene.builder import SceneDescription
from larynx_sim.sim.scene.rays import EmbreeRayEngine, visible_from

INSTRUMENT_OUT = 3.5e-3  # [m] of instrument ahead of the tip face at the start (3 mm, and a margin)
INSTRUMENT_RADIUS = 1.8e-3  # [m] from the scope axis: channel 1.25 mm off axis, instrument 0.55 mm
OFFSETS_MM, OFFSET_DIRECTIONS = (0.0, 2.0), 6
TILT_DIRECTIONS = 8
BEND_CURVATURES, BEND_DIRECTIONS = (20.0, 40.0), 8  # [1/m]: radii of 50 and 25 mm (the scope's tightest)
TILTS_DEG = (10.0, 20.0, 30.0, 45.0, 60.0)
GRID_STEP_MM = 5.0
EXACT_PER_ROUND = 300  # poses of a round measured exactly (the grid's most promising)
EXACT_ANYWAY = 20
REFINE_ROUNDS, REFINE_SAMPLES, ELITE = 3, 3000, 30
LOST_VIEW = 2.0e-3  # [m] off the score of a pose whose camera does not see the glottis
PROBE_CONFIGS, PROBE_ATTEMPTS = 50, 2_500  # the RRT must accept 2 % of its candidates around a start
FINALIST_FACTOR = 4  # the finalists' estimates: this many times the configurations, twice the rays
CONTENDERS = 2  # poses given the full run (in parallel: the wall time of one on two workers)
ROOM_RETRIES = 8  # further poses tried where none of the shortlist leaves the sampler room
GLOTTIS_POINTS, GLOTTIS_FRACTION = 12, 0.7  # the glottis partly in view: where no start sees its interior point


@dataclass(frozen=True)
class PlacementParams:
    """The search's limits and effort: clearance beyond the scope's radius [mm], the
    tip's height above the glottis along the centerline [mm], the largest angle of
    the axis from the centerline [deg], the cheap estimate's size and seed (the
    finalists' estimates: FINALIST_FACTOR times the configurations, twice the rays, the
    next seed), finalists, the confirming run's size, workers."""

    margin_mm: float = 0.5
    above_mm: tuple[float, float] = (10.0, 40.0)
    max_tilt_deg: float = 30.0
    estimate_configs: int = 1_000
    estimate_rays: int = 100
    finalists: int = 3
    confirm_configs: int = 10_000
    confirm_rays: int = 1_000
    seed: int = 0
    workers: int = 2

    def __post_init__(self) -> None:
        lo, hi = self.above_mm
        if not (math.isfinite(self.margin_mm) and 0.0 <= self.margin_mm <= 5.0):
            raise ParameterError(f"--margin-mm {self.margin_mm!r} is not allowed: must be in [0, 5] mm")
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi <= 100.0):
            raise ParameterError(f"--above-glottis-mm {lo:g},{hi:g} is not allowed: need 0 <= MIN <= MAX <= 100 mm")
        if not (math.isfinite(self.max_tilt_deg) and 0.0 <= self.max_tilt_deg <= 60.0):
            raise ParameterError(f"--max-tilt-deg {self.max_tilt_deg!r} is not allowed: must be in [0, 60] deg")
        check_workers(self.workers)  # one per core at most: each holds a scene of 0.3-0.6 GB
        CoverageParams(configs=self.estimate_configs, rays=self.estimate_rays, seed=self.seed)  # checks them
        try:  # the finalists' estimates, checked now rather than minutes into the search
            CoverageParams(configs=FINALIST_FACTOR * self.estimate_configs, rays=2 * self.estimate_rays,
                           seed=self.seed + 1)
        except ParameterError:
            raise ParameterError(f"--estimate-configs {self.estimate_configs} with --seed {self.seed} is not "
                                 f"allowed: the finalists run {FINALIST_FACTOR} times the configurations and "
                                 "twice the rays on the next seed, past the coverage run's limits") from None
        CoverageParams(configs=self.confirm_configs, rays=self.confirm_rays, seed=self.seed)


@dataclass(frozen=True)
class Pose:
    """An endoscope start: entry point [m], unit axis into the airway, roll [rad],
    curvature of the bending section [1/m]; the tip face's height above the glottis
    [m], the tip's angle from the centerline [rad], the clearance beyond the scope's
    radius [m] and the glottis's angle from the camera axis [rad]."""

    entry: np.ndarray
    axis: np.ndarray
    roll: float
    curvature: float
    height: float
    tilt: float
    clearance: float
    glottis_angle: float

    @property
    def toward(self) -> np.ndarray:
        """A point 10 mm ahead on the axis [m] (anatomy.toml's tip_base)."""
        return self.entry + 10e-3 * self.axis

    @property
    def start(self) -> tuple[float, ...]:
        """The start configuration q [SI]: the curvature and the roll, all else zero."""
        return (float(self.curvature), float(self.roll), 0.0, 0.0, 0.0, 0.0)


@dataclass
class Estimate:
    """A pose's cheap (or confirming) steerable paper coverage [cm2], or why it failed."""

    pose: Pose
    configs: int
    seed: int
    area_cm2: float | None
    error: str | None = None


@dataclass
class PlacementResult:
    """The chosen pose, its full run [cm2] and start contact [m]; every estimate and
    full run, and the full runs alone; the existing pose as assessed (None: it broke `existing_note`'s rule) and
    whether it won; what of the glottis had to be in view; clean poses and poses tried; timings [s]."""

    pose: Pose
    confirmed_cm2: float
    penetration: float
    estimates: list[Estimate] = field(default_factory=list)
    feasible: int = 0
    candidates: int = 0
    timings: dict = field(default_factory=dict)
    confirmed: list[Estimate] = field(default_factory=list)
    existing: Pose | None = None
    existing_note: str = ""
    kept_existing: bool = False
    glottis_view: str = "its interior point"


def _perpendicular(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.eye(3)[int(np.argmin(np.abs(v)))]
    a = np.cross(v, helper)
    a /= np.linalg.norm(a)
    return a, np.cross(v, a)


class PoseGeometry:
    """The geometric tests of round 1 on one anatomy."""

    def __init__(self, anatomy: Anatomy, axis: AirwayAxis, design: EndoscopeDesign = EndoscopeDesign()):
        self.anatomy, self.axis, self.design = anatomy, axis, design
        self.distance = SurfaceDistance(anatomy.tissue)
        self.grid = DistanceGrid(anatomy.tissue)
        self.rays = EmbreeRayEngine(anatomy.tissue)
        self._ahead = np.arange(0.5e-3, INSTRUMENT_OUT + 1e-9, 0.5e-3)
        self.targets = self.axis.glottis_point[None]  # the glottis's points, any of which in view will do

    def _points(self, bodies: StartBodies) -> tuple[np.ndarray, np.ndarray]:
        """Backbone points (n, S, 3) and the instrument's ahead of the tip (n, A, 3)."""
        tip = bodies.tip
        ahead = tip[:, None, :3, 3] + self._ahead[None, :, None] * tip[:, None, :3, 2]
        return bodies.backbone, ahead

    def clearances(self, bodies: StartBodies, exact: bool, cap: float) -> np.ndarray:
        """(n,) clearance beyond the scope's (and instrument's) radius [m]: a lower bound
        from the grid, or exact up to `cap`."""
        body, ahead = self._points(bodies)
        d_body, d_ahead = self.grid.lower_bound(body.reshape(-1, 3)), self.grid.lower_bound(ahead.reshape(-1, 3))
        if exact:  # only where the grid's bound leaves the answer open
            for d, points, radius in ((d_body, body, self.design.radius), (d_ahead, ahead, INSTRUMENT_RADIUS)):
                near = np.flatnonzero(d < cap + radius)
                d[near] = self.distance.distances(points.reshape(-1, 3)[near], cap + radius)
        d_body = d_body.reshape(len(body), -1) - self.design.radius
        d_ahead = d_ahead.reshape(len(body), -1) - INSTRUMENT_RADIUS
        return np.minimum(np.minimum(d_body.min(axis=1), d_ahead.min(axis=1)), cap)

    def views(self, bodies: StartBodies) -> tuple[np.ndarray, np.ndarray]:
        """(n,) whether each start's camera sees the glottis (cone, range, no wall
        between: the target is in the air, so this also keeps the camera in the airway)
        and the glottis's angle from its axis [rad]. The camera sits on the tip face's
        -y side (models.endoscope.endoscope_spec)."""
        tip = bodies.tip
        offset = np.asarray(self.design.camera_position_on_tip_face, dtype=float)
        position = tip[:, :3, 3] + np.einsum("nij,j->ni", tip[:, :3, :3], offset)
        view = tip[:, :3, 2]
        target = self.axis.glottis_point
        v = target - position
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", v, view) / np.maximum(np.linalg.norm(v, axis=1), 1e-12),
                                  -1.0, 1.0))
        seen = np.zeros(len(tip), dtype=bool)
        for point in self.targets:
            seen |= visible_from(self.rays, position, np.repeat(point[None], len(tip), 0), np.full(len(tip), -1), view,
                                 self.design.camera_fov, 0.0, self.design.camera_far)
        return seen, angle

    def accept_partial_glottis(self) -> None:
        """From now on the glottis is in view where the camera sees its interior point or
        any of GLOTTIS_POINTS points spread round its section, GLOTTIS_FRACTION of the way
        to the section's edge (models.anatomy.airway_axis.section_points)."""
        g = self.axis.glottis
        ring = section_points(self.anatomy.tissue, self.axis.glottis_point, self.axis.tangents[g], GLOTTIS_POINTS,
                              GLOTTIS_FRACTION)
        self.targets = np.concatenate([self.axis.glottis_point[None], ring])

    def existing_pose(self, entry: np.ndarray, direction: np.ndarray, q: np.ndarray,
                      params: PlacementParams) -> tuple[Pose | None, str]:
        """The anatomy's own start (entry point [m], unit axis, q [SI]) as a Pose with the
        search's instrument start (q's instrument part zero, its advance folded into the
        entry point: the same scope), or None and the rule it breaks."""
        q = np.asarray(q, dtype=float).reshape(-1)
        direction = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        entry = np.asarray(entry, dtype=float) + float(q[2]) * direction
        start = np.array([[q[0], q[1], 0.0, 0.0, 0.0, 0.0]])
        kinematics = EndoscopeKinematics(base_pose(entry, entry + direction, self.design), self.design)
        tip = kinematics.tip(start)
        backbone = kinematics.backbone(start, 1.0e-3).centres[0][::-1]  # tip face back to the base
        bodies = StartBodies(entry=entry[None], axis=direction[None], roll=start[:, 1], curvature=start[:, 0], tip=tip,
                             backbone=backbone[None])
        margin = params.margin_mm * 1e-3
        clearance = float(self.clearances(bodies, exact=True, cap=margin + 1e-3)[0])
        seen, angle = self.views(bodies)
        height, up = self.axis.height_above_glottis(tip[:, :3, 3])
        tilt = max(math.acos(float(np.clip(-direction @ up[0], -1.0, 1.0))),
                   math.acos(float(np.clip(-tip[0, :3, 2] @ up[0], -1.0, 1.0))))
        lo, hi = self.anatomy.tissue.bounds
        h, (a, b) = float(height[0]) * 1e3, params.above_mm
        broken = [why for bad, why in (
            (not seen[0], "its camera does not see the glottis"),
            (not a - 1e-6 <= h <= b + 1e-6, f"its tip is {h:.1f} mm above the glottis (envelope {a:g}-{b:g} mm)"),
            (tilt > math.radians(params.max_tilt_deg) + 1e-9,
             f"it is {math.degrees(tilt):.0f} deg from the centerline (envelope {params.max_tilt_deg:g})"),
            (np.any(entry < lo - ENTRY_MARGIN) or np.any(entry > hi + ENTRY_MARGIN),
             "its entry point is off the tissue"),
            (clearance < margin, f"it clears the tissue by {clearance * 1e3:.2f} mm (margin {params.margin_mm:g} mm)"))
            if bad]
        if broken:
            return None, "; ".join(broken)
        return Pose(entry=entry, axis=direction, roll=float(q[1]), curvature=float(q[0]), height=float(height[0]),
                    tilt=tilt, clearance=clearance, glottis_angle=float(angle[0])), "a contender"

    def _stations(self, params: PlacementParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Heights every millimetre of the envelope, the centerline's points there, its
        direction and two unit normals."""
        lo, hi = params.above_mm
        heights = np.arange(lo, hi + 1e-9, 1.0) * 1e-3
        centres, ups = zip(*(self.axis.station_at(float(h)) for h in heights))
        normals = [_perpendicular(u) for u in ups]
        return heights, np.array(centres), np.array(ups), np.array([n[0] for n in normals]), \
            np.array([n[1] for n in normals])

    def _bodies(self, x: np.ndarray, stations) -> StartBodies:
        """The starts of parameter rows x = (station, tip offset a, b [m], tilt a, b
        [tan], bend a, b [1/m]) (module doc)."""
        _, centres, ups, e1, e2 = stations
        i = x[:, 0].astype(int)
        tips = centres[i] + x[:, 1:2] * e1[i] + x[:, 2:3] * e2[i]
        dirs = -ups[i] + x[:, 3:4] * e1[i] + x[:, 4:5] * e2[i]
        kappa = np.hypot(x[:, 5], x[:, 6])
        toward = np.where((kappa > 1e-9)[:, None], x[:, 5:6] * e1[i] + x[:, 6:7] * e2[i], e1[i])
        return bodies_from_tips(tips, dirs, toward, kappa, self.design)

    def _grid(self, stations, params: PlacementParams) -> np.ndarray:
        """Parameter rows of round 1's grid: every GRID_STEP_MM of height, the tip on the
        centerline or off it, straight or tilted, the bending section straight or curved."""
        heights = stations[0]
        rows = np.flatnonzero(np.isclose(np.mod(heights * 1e3 - heights[0] * 1e3 + 1e-6, GRID_STEP_MM), 0.0,
                                         atol=1e-3))
        offsets = [(0.0, 0.0)] + [(r * 1e-3 * math.cos(p), r * 1e-3 * math.sin(p)) for r in OFFSETS_MM[1:]
                                  for p in 2 * np.pi * np.arange(OFFSET_DIRECTIONS) / OFFSET_DIRECTIONS]
        tilts = [(0.0, 0.0)] + [(math.tan(t) * math.cos(p), math.tan(t) * math.sin(p))
                                for t in np.radians(TILTS_DEG) if t <= math.radians(params.max_tilt_deg) + 1e-9
                                for p in 2 * np.pi * np.arange(TILT_DIRECTIONS) / TILT_DIRECTIONS]
        bends = [(0.0, 0.0)] + [(k * math.cos(p), k * math.sin(p)) for k in BEND_CURVATURES
                                for p in 2 * np.pi * np.arange(BEND_DIRECTIONS) / BEND_DIRECTIONS]
        grid = np.array([(r, *o, *t, *b) for r in rows for o in offsets for t in tilts for b in bends], dtype=float)
        return grid

    def _clip(self, x: np.ndarray, stations, params: PlacementParams) -> np.ndarray:
        x = x.copy()
        x[:, 0] = np.clip(np.rint(x[:, 0]), 0, len(stations[0]) - 1)
        tilt = np.hypot(x[:, 3], x[:, 4])
        limit = math.tan(math.radians(params.max_tilt_deg))
        x[:, 3:5] *= np.where(tilt > limit, limit / np.maximum(tilt, 1e-12), 1.0)[:, None]
        kappa = np.hypot(x[:, 5], x[:, 6])
        most = self.design.max_curvature
        x[:, 5:7] *= np.where(kappa > most, most / np.maximum(kappa, 1e-12), 1.0)[:, None]
        return x

    def _assess(self, x: np.ndarray, stations, params: PlacementParams):
        """Scores of the rows (clearance [m]: exact where measured, else the grid's bound;
        less LOST_VIEW where the start breaks a rule other than the margin), the passing
        poses, and the best clearance of any start and of a start within the rules."""
        margin = params.margin_mm * 1e-3
        cap = margin + 1e-3
        bodies = self._bodies(x, stations)
        bound = self.clearances(bodies, exact=False, cap=cap)
        # the rules but the margin, for every row (one ray each): the camera sees the glottis; the loader's rule,
        # the entry point within the tissue's bounds and ENTRY_MARGIN (a curved scope's base axis can put it far
        # out); the envelope's angle for the scope's axis (the entry axis) as for its tip's view
        seen, angle = self.views(bodies)
        lo, hi = self.anatomy.tissue.bounds
        i = x[:, 0].astype(int)
        base_tilt = np.arccos(np.clip(-np.einsum("ij,ij->i", bodies.axis, stations[2][i]), -1.0, 1.0))
        ok = seen & np.all((bodies.entry >= lo - ENTRY_MARGIN) & (bodies.entry <= hi + ENTRY_MARGIN), axis=1) & \
            (base_tilt <= math.radians(params.max_tilt_deg) + 1e-9)
        score = bound - np.where(ok, 0.0, LOST_VIEW)
        # the grid's bound errs low by up to twice its slack: of the starts within the rules, those that may pass
        order = np.argsort(-np.where(ok, bound, -np.inf), kind="stable")[:EXACT_PER_ROUND]
        keep = ok[order] & (bound[order] >= margin - 2.0 * self.grid.slack)
        keep[:EXACT_ANYWAY] |= ok[order[:EXACT_ANYWAY]]  # the clearest few exactly, for the message if none passes
        order = order[keep]
        passed, best_ok = [], float(bound[ok].max(initial=-np.inf))
        if len(order):
            clear = self.clearances(select(bodies, order), exact=True, cap=cap)
            score[order] = clear
            best_ok = max(best_ok, float(clear.max()))
            for j, row in zip(np.flatnonzero(clear >= margin), order[clear >= margin]):
                passed.append(Pose(entry=bodies.entry[row], axis=bodies.axis[row], roll=float(bodies.roll[row]),
                                   curvature=float(bodies.curvature[row]), height=float(stations[0][i[row]]),
                                   tilt=max(float(base_tilt[row]), math.atan(math.hypot(x[row, 3], x[row, 4]))),
                                   clearance=float(clear[j]), glottis_angle=float(angle[row])))
        return score, passed, (float(bound.max(initial=-np.inf)), best_ok)

    def candidates(self, params: PlacementParams, seed: int = 0) -> tuple[list[Pose], tuple[float, float], int]:
        """The poses that pass (module doc): round 1's grid, then REFINE_ROUNDS rounds of
        samples around the best so far (the cross-entropy method), each shrinking; the best
        clearance [m] of any pose measured and of one that sees the glottis (for the
        message when none passes); how many were tried."""
        rng = np.random.default_rng(seed)
        stations = self._stations(params)
        x = self._grid(stations, params)
        score, passed, best = self._assess(x, stations, params)  # best: (any start, a start that sees)
        tried, pool_x, pool_s = len(x), x, score
        sigma = np.array([2.0, 1.0e-3, 1.0e-3, 0.08, 0.08, 8.0, 8.0])
        for _ in range(REFINE_ROUNDS):
            elite = pool_x[np.argsort(-pool_s, kind="stable")[:ELITE]]
            x = np.repeat(elite, REFINE_SAMPLES // len(elite), axis=0)
            x = self._clip(x + rng.normal(size=x.shape) * sigma, stations, params)
            score, found, top = self._assess(x, stations, params)
            passed += found
            best, tried = (max(best[0], top[0]), max(best[1], top[1])), tried + len(x)
            pool_x, pool_s = np.concatenate([pool_x, x]), np.concatenate([pool_s, score])
            sigma = sigma * 0.6
        return passed, best, tried


def shortlist(poses: list[Pose], bucket: float = 5e-3) -> list[Pose]:
    """Per `bucket` [m] of height: the clearest straight start (its bending section
    straight, so advancing runs down its axis), and the clearest of all where that is
    another."""
    out = []
    for key in sorted({int(p.height // bucket) for p in poses}):
        here = [p for p in poses if int(p.height // bucket) == key]
        picks = [max(here, key=lambda p: (p.clearance, -p.tilt))]
        straight = [p for p in here if abs(p.curvature) < 1e-9]
        if straight:
            picks.insert(0, max(straight, key=lambda p: (p.clearance, -p.tilt)))
        out += [p for i, p in enumerate(picks) if all(p is not q for q in picks[:i])]
    return out


def pose_job(anatomy_spec: str, pose: Pose, configs: int, rays: int, seed: int) -> CoverageJob:
    """The steerable paper-protocol coverage job of `anatomy_spec` (a folder) at `pose`."""
    description = SceneDescription(anatomy=anatomy_spec, instrument="steerable",
                                   entry_mm=tuple(float(x) for x in pose.entry * 1e3),
                                   toward_mm=tuple(float(x) for x in pose.toward * 1e3),
                                   initial_configuration=pose.start)
    return CoverageJob(description, CoverageParams(protocol="paper", configs=configs, rays=rays, seed=seed))


def sampler_room(job: CoverageJob) -> str | None:
    """Why the protocol's RRT cannot grow from the job's start (refused, or fewer than
    PROBE_CONFIGS accepted in PROBE_ATTEMPTS candidates), else None: a cheap look before
    a run that would try 100 candidates a configuration before it gives up."""
    from larynx_sim.sim.coverage.run import protocol_description
    from larynx_sim.sim.coverage.sampler import sample_configurations
    from larynx_sim.sim.scene.builder import build

    try:
        built = build(protocol_description(job.description, job.params.protocol))
        sample_configurations(built, PROBE_CONFIGS, seed=job.params.seed, protocol=job.params.protocol,
                              max_attempts=PROBE_ATTEMPTS)
    except LarynxSimError as exc:
        return " ".join(str(exc).split())
    return None


def covered_area_cm2(job: CoverageJob) -> tuple[float | None, str | None]:
    """Run `job` (in a worker): its paper coverage [cm2], or None and why the start was refused."""
    from larynx_sim.sim.coverage.run import run_coverage
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    refused = sampler_room(job)
    if refused is not None:
        return None, refused
    try:
        run = run_coverage(job)
    except LarynxSimError as exc:  # the start refused, or too few valid configurations around it
        return None, " ".join(str(exc).split())
    anatomy = load_scene_anatomy(job.description)
    return float(anatomy.scored.face_areas[run.covered].sum() * 1e4), None


def _estimate_all(anatomy_spec: str, poses: list[Pose], configs: int, rays: int, seed: int, workers: int,
                  progress=None) -> list[Estimate]:
    from larynx_sim.sim.coverage.batch import process_pool, stop_pool, warm_hull_cache

    if not poses:
        return []
    jobs = [pose_job(anatomy_spec, p, configs, rays, seed) for p in poses]
    warm_hull_cache(jobs[:1])
    if workers <= 1 or len(jobs) == 1:
        results = []
        for job in jobs:
            results.append(covered_area_cm2(job))
            if progress:
                progress(1)
    else:
        executor = process_pool(min(workers, len(jobs)))
        try:
            futures = [executor.submit(covered_area_cm2, job) for job in jobs]
            results = []
            for future in futures:
                results.append(future.result())
                if progress:
                    progress(1)
        except BaseException:
            stop_pool(executor)
            raise
        executor.shutdown()
    return [Estimate(pose=p, configs=configs, seed=seed, area_cm2=a, error=e) for p, (a, e) in zip(poses, results)]


def start_penetration(anatomy_spec: str, pose: Pose) -> float:
    """Deepest contact of the start's scope and instrument with the tissue hulls [m]
    (builder refuses a start deeper than HULL_TOLERANCE)."""
    from larynx_sim.sim.scene.builder import build

    built = build(pose_job(anatomy_spec, pose, 1, 1, 0).description)
    return built.configurator.penetration(built.new_data(), built.start_configuration)


def _room_retries(poses: list[Pose], tried: list[Pose]) -> list[Pose]:
    """Up to ROOM_RETRIES poses not yet tried: the clearest per millimetre of height,
    clearest first."""
    seen = {id(p) for p in tried}
    picks = []
    for p in sorted(poses, key=lambda p: (-p.clearance, p.tilt)):
        if id(p) not in seen and all(abs(p.height - q.height) >= 1e-3 - 1e-9 for q in picks):
            picks.append(p)
    return picks[:ROOM_RETRIES]


def _contenders(ranked: list[Estimate], existing: Pose | None) -> list[Pose]:
    """The poses that get the full run (CONTENDERS): the best estimate's, and the
    existing pose (without one, the second best estimate's)."""
    picks = [e.pose for e in ranked[:1]] + ([existing] if existing is not None else [])
    return picks + [e.pose for e in ranked[1:CONTENDERS - len(picks) + 1]]


def place_endoscope(anatomy_spec: str, anatomy: Anatomy, axis: AirwayAxis, params: PlacementParams = PlacementParams(),
                    design: EndoscopeDesign = EndoscopeDesign(), progress=None) -> PlacementResult:
    """The search (module doc) on the anatomy folder `anatomy_spec` (loaded: `anatomy`,
    its airway `axis`). ParameterError naming the tightest clearance where no pose is clean."""
    timings = {}
    start = time.perf_counter()
    geometry = PoseGeometry(anatomy, axis, design)
    poses, best, tried = geometry.candidates(params, params.seed)
    glottis_view = "its interior point"
    if not np.isfinite(best[1]):  # no start sees the glottis's interior point: accept the glottis partly in view
        geometry.accept_partial_glottis()
        poses, best, more = geometry.candidates(params, params.seed)
        tried += more
        glottis_view = f"partly: no start sees its interior point; it or any of {GLOTTIS_POINTS} points of its section"
    existing, existing_note = geometry.existing_pose(anatomy.entry_point, anatomy.entry_direction,
                                                     anatomy.start_configuration, params)
    timings["geometry_s"] = time.perf_counter() - start
    if not poses and existing is None:
        seeing = f"{best[1] * 1e3:.2f} mm" if np.isfinite(best[1]) else \
            f"none (no start sees it: its interior point nor any of {len(geometry.targets) - 1} points of its section)"
        raise ParameterError(
            f"anatomy {anatomy.name}: no endoscope pose is clean with the glottis in view: of {tried} poses "
            f"{params.above_mm[0]:g}-{params.above_mm[1]:g} mm above the glottis within {params.max_tilt_deg:g} deg "
            f"of the centerline, the tightest clearance found is {best[0] * 1e3:.2f} mm beyond the scope's radius, "
            f"{seeing} where the camera sees the glottis (--margin-mm {params.margin_mm:g} asks for "
            f"{params.margin_mm:g}); the anatomy's own pose: {existing_note}")
    start = time.perf_counter()
    first = shortlist(poses)
    estimates = _estimate_all(anatomy_spec, first, params.estimate_configs, params.estimate_rays, params.seed,
                              params.workers, progress)
    if sum(e.area_cm2 is not None for e in estimates) < params.finalists:  # too few leave the sampler room
        estimates += _estimate_all(anatomy_spec, _room_retries(poses, first), params.estimate_configs,
                                   params.estimate_rays, params.seed, params.workers, progress)
    ranked = sorted([e for e in estimates if e.area_cm2 is not None], key=lambda e: -e.area_cm2)
    finals = [e.pose for e in ranked[:params.finalists]]
    second = _estimate_all(anatomy_spec, finals, FINALIST_FACTOR * params.estimate_configs, 2 * params.estimate_rays,
                           params.seed + 1, params.workers, progress)
    estimates += second
    timings["estimates_s"] = time.perf_counter() - start
    order = sorted([e for e in second if e.area_cm2 is not None], key=lambda e: -e.area_cm2) or ranked
    if not order and existing is None:
        raise ParameterError(f"anatomy {anatomy.name}: none of the {len(estimates)} clean poses tried passed the "
                             f"coverage protocol's own start check (its tissue hulls and surface points) with room "
                             f"for its sampler to grow; the first: {estimates[0].error}; the anatomy's own pose: "
                             f"{existing_note}")
    start = time.perf_counter()
    contenders = _contenders(order, existing)
    confirms = _estimate_all(anatomy_spec, contenders, params.confirm_configs, params.confirm_rays, params.seed,
                             params.workers, progress)
    done = [c for c in confirms if c.area_cm2 is not None]
    for later in order:  # every contender refused by the full run: the next, one at a time
        if done:
            break
        if any(later.pose is c for c in contenders):
            continue
        confirm = _estimate_all(anatomy_spec, [later.pose], params.confirm_configs, params.confirm_rays,
                                params.seed, 1, progress)[0]
        confirms.append(confirm)
        done = [confirm] if confirm.area_cm2 is not None else []
    estimates += confirms
    if not done:
        raise ParameterError(f"anatomy {anatomy.name}: no pose tried passed the full run's start check: "
                             f"{confirms[-1].error}")
    choice = max(done, key=lambda e: e.area_cm2)  # the first of equals: the search's
    penetration = start_penetration(anatomy_spec, choice.pose)
    timings["confirm_s"] = time.perf_counter() - start
    if existing is not None and not any(c.pose is existing for c in done):
        existing_note = "a contender, refused by the full run's start check"
    return PlacementResult(pose=choice.pose, confirmed_cm2=choice.area_cm2, penetration=penetration,
                           estimates=estimates, feasible=len(poses), candidates=tried, timings=timings,
                           confirmed=confirms, existing=existing, existing_note=existing_note,
                           kept_existing=choice.pose is existing, glottis_view=glottis_view)
