"""RRT sampling of valid configurations (coverage protocol, facts.md).

The strict protocol's sampler. The tree grows in the normalised configuration box
[0, 1]^6 (`ConfigurationBox`; fixed components, such as the traditional fiber's
tendon, stay 0) from the scene's start configuration, its root (which must touch no
tissue, and is not itself recorded). Each iteration draws a uniform point, steps at
most `step` from the nearest tree node toward it and queries the configurator; a
valid configuration joins the tree and is recorded.

Valid (`TipValidity`), checked in this order, the first failure naming the rejection:
1. "collision": neither the instrument nor the endoscope touches a tissue hull
   (`ConfigurationQuery.collides`);
2. "out_of_view": the fiber tip lies inside the camera's circular view cone
   (half-angle fov / 2 around the camera pose's z) and near <= distance <= far;
3. "out_of_bounds": the tip lies inside the tissue's axis-aligned bounds;
4. "hidden": the occlusion ray from the camera to the tip hits no tissue surface
   before the tip (ray engine on `anatomy.tissue`).
A step of zero length (the drawn point is a tree node) counts as "duplicate". A
configuration rejected only for its tip's bounds joins the tree as a transit node
without being recorded (at most n_configs of them; sim.lab_sampler says why).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from models.endoscope_spec import EndoscopeDesign
from models.errors import LarynxSimError, ParameterError
from sim.configuration import ConfigurationQuery
from sim.rays import EmbreeRayEngine, RayEngine, make_ray_engine

REJECTION_REASONS = ("collision", "out_of_view", "out_of_bounds", "hidden", "duplicate")
_BLOCK = 512  # random points drawn per call of the generator (and per batched k-d tree query)
_ZERO_STEP = 1.0e-12  # normalised distance below which a step is a duplicate
_DOMAIN_RATE = 0.1  # growth / shrink factor of a boundary node's domain (Jaillet et al. 2005)
_DRAWS_PER_ATTEMPT = 200  # draws outside every domain allowed per allowed attempt


class _NearestNode:
    """Exact nearest tree node. A block of draws is answered at once against every node
    accepted so far (a k-d tree over most of them, one matrix product over the rest);
    each draw then only checks the nodes accepted since its block began."""

    def __init__(self, nodes: np.ndarray, sq_norms: np.ndarray):
        self.nodes, self.sq_norms = nodes, sq_norms
        self.tree, self.size = None, 0

    def block(self, points: np.ndarray, accepted: int) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and indices of the nodes nearest to `points` among the
        first `accepted`."""
        if accepted - self.size > 64 + self.size // 16:
            self.tree, self.size = cKDTree(self.nodes[:accepted]), accepted
        best_sq, best = np.full(len(points), np.inf), np.zeros(len(points), dtype=int)
        if self.tree is not None:
            dist, best = self.tree.query(points)
            best_sq = dist * dist
        if accepted > self.size:
            rest = slice(self.size, accepted)
            sq = self.sq_norms[rest][None, :] - 2.0 * (points @ self.nodes[rest].T)
            i = np.argmin(sq, axis=1)
            sq = sq[np.arange(len(points)), i] + np.einsum("ij,ij->i", points, points)
            nearer = sq < best_sq
            best_sq, best = np.where(nearer, sq, best_sq), np.where(nearer, self.size + i, best)
        return best_sq, best

    def __call__(self, point: np.ndarray, accepted: int, known: tuple[float, int, int] = (np.inf, 0, 0)) -> int:
        """Index of the node nearest to `point` among the first `accepted`, given
        `known` = (squared distance, index) of the nearest among the first `count`."""
        best_sq, best, start = known
        if accepted > start:
            sq = self.sq_norms[start:accepted] - 2.0 * (self.nodes[start:accepted] @ point)
            i = int(np.argmin(sq))
            if sq[i] + point @ point < best_sq:
                best = start + i
        return int(best)


@dataclass(frozen=True)
class SampledConfigurations:
    """Accepted configurations in acceptance order (not the tree's root, the start): q (N, 6) SI,
    tip_poses and camera_poses (N, 4, 4) world [m]; attempts: candidate configurations
    tried (accepted + rejected); rejections: reason -> count (`REJECTION_REASONS`)."""

    q: np.ndarray
    tip_poses: np.ndarray
    camera_poses: np.ndarray
    attempts: int
    rejections: dict[str, int]

    @property
    def acceptance_rate(self) -> float:
        """Accepted / attempts."""
        return len(self.q) / self.attempts if self.attempts else 0.0


class TipValidity:
    """Whether a queried configuration is acceptable (module docstring).

    tissue: the full tissue surface [m] (its bounds and occlusion rays); engine: a ray
    engine on it (built here once if None); eps [m]: a tissue hit closer than eps
    before the tip does not hide it.
    """

    def __init__(self, tissue, endoscope: EndoscopeDesign = EndoscopeDesign(),
                 engine: RayEngine | None = None, eps: float = 1.0e-6):
        self.engine = engine if engine is not None else make_ray_engine(tissue)
        self.bounds = np.asarray(tissue.bounds, dtype=float)
        self.cos_half_fov = float(np.cos(0.5 * endoscope.camera_fov))
        self.near, self.far, self.eps = float(endoscope.camera_near), float(endoscope.camera_far), float(eps)

    @classmethod
    def for_scene(cls, built) -> "TipValidity":
        """The validity test of a `BuiltScene` (its tissue and endoscope)."""
        return cls(built.anatomy.tissue, built.description.endoscope)

    def reason(self, query: ConfigurationQuery) -> str | None:
        """None if valid, else the first failed check's rejection reason."""
        if query.collides:
            return "collision"
        camera, view = query.camera_pose[:3, 3], query.camera_pose[:3, 2]
        tip = query.tip_pose[:3, 3]
        v = tip - camera
        dist = float(np.sqrt(v @ v))
        if not (self.near <= dist <= self.far) or v @ view < self.cos_half_fov * dist * np.sqrt(view @ view):
            return "out_of_view"
        if np.any(tip < self.bounds[0]) or np.any(tip > self.bounds[1]):
            return "out_of_bounds"
        if isinstance(self.engine, EmbreeRayEngine):  # Embree's own frame: no float64 re-intersection
            first = self.engine.first_faces_local(self.engine.to_local(camera[None]), (v * 1e3)[None],
                                                  np.array([1.0 - self.eps / dist]))
            return "hidden" if first[0] >= 0 else None
        hits = self.engine.first_hits(camera, (v / dist)[None], dist - self.eps)
        return "hidden" if hits.face[0] >= 0 else None

    def __call__(self, query: ConfigurationQuery) -> bool:
        return self.reason(query) is None


def sample_configurations(built, n_configs: int, seed: int, step: float = 0.06,
                          max_attempts: int | None = None,
                          progress: Callable[[int], None] | None = None,
                          validity: TipValidity | None = None, domain: float = 2.0,
                          local: float = 0.1) -> SampledConfigurations:
    """RRT from `built.start_configuration` (the root, which must touch no tissue)
    until `n_configs` configurations are accepted.

    step: largest step in the normalised box (Euclidean over the free components);
    max_attempts: candidate configurations tried before giving up (default
    50 n_configs), then a LarynxSimError with the counts; progress(n_accepted) is
    called after each acceptance; same seed -> identical result.
    """
    n_configs = int(n_configs)
    if n_configs < 1:
        raise ParameterError(f"n_configs = {n_configs} is not allowed: must be >= 1")
    if not (np.isfinite(step) and step > 0.0):
        raise ParameterError(f"step = {step!r} is not allowed: must be finite and > 0 (normalised box)")
    max_attempts = 50 * n_configs if max_attempts is None else int(max_attempts)
    if max_attempts < 1:
        raise ParameterError(f"max_attempts = {max_attempts} is not allowed: must be >= 1")
    configurator, box = built.configurator, built.configurator.box
    validity = validity if validity is not None else TipValidity.for_scene(built)
    data = built.new_data()
    free = np.flatnonzero(box.upper > box.lower)
    k = len(free)
    rejections = dict.fromkeys(REJECTION_REASONS, 0)

    q_out = np.empty((n_configs, 6))
    tips, cameras = np.empty((n_configs, 4, 4)), np.empty((n_configs, 4, 4))
    # Free components of the tree's nodes, normalised: the root, the samples and at most
    # n_configs transit nodes (valid but for the tip's bounds: see sim.lab_sampler).
    nodes = np.empty((2 * n_configs + 1, k))
    sq_norms = np.empty(2 * n_configs + 1)  # |node|^2, for nearest = argmin |n|^2 - 2 n.u
    tree, recorded, transit_left = 0, 0, n_configs

    def accept(q: np.ndarray, u_free: np.ndarray, query: ConfigurationQuery | None) -> None:
        nonlocal tree, recorded
        nodes[tree], sq_norms[tree] = u_free, u_free @ u_free
        tree += 1
        if query is not None:
            q_out[recorded], tips[recorded], cameras[recorded] = q, query.tip_pose, query.camera_pose
            recorded += 1
            if progress is not None:
                progress(recorded)

    start = box.check(built.start_configuration).copy()
    query = configurator.query(data, start)
    if query.collides:
        raise LarynxSimError(f"the start configuration touches the tissue: q = {np.array2string(start, precision=4)} "
                             "(SI)")
    accept(start, box.normalize(start)[free], None)
    attempts = 0

    rng = np.random.default_rng(seed)
    lower, span = box.lower, box.upper - box.lower
    u_full = np.zeros(6)
    radius = np.full(2 * n_configs + 1, np.inf)  # dynamic domain of each node (normalised)
    boundary, smallest = domain * step, step
    outside, max_draws = 0, _DRAWS_PER_ATTEMPT * max_attempts
    nearest_node = _NearestNode(nodes, sq_norms)
    d = _BLOCK
    while recorded < n_configs and attempts < max_attempts and outside < max_draws:
        if d == _BLOCK:
            draws, is_local, picks, d = rng.random((_BLOCK, k)), rng.random(_BLOCK) < local, rng.random(_BLOCK), 0
            offsets = rng.normal(0.0, step, (_BLOCK, k))
            known_sq, known_index = nearest_node.block(draws, tree)
            known_count = tree
            known_radius = radius[known_index]
            outside_known = (known_sq > known_radius * known_radius) & ~is_local
        if outside_known[d] and tree == known_count and radius[known_index[d]] == known_radius[d]:
            d += 1  # outside its nearest node's domain, as found for the whole block
            outside += 1
            continue
        if is_local[d]:  # near a node drawn uniformly from the tree
            target = np.clip(nodes[int(picks[d] * tree)] + offsets[d], 0.0, 1.0)
            nearest = nearest_node(target, tree)
        else:
            target = draws[d]
            nearest = nearest_node(target, tree, (known_sq[d], known_index[d], known_count))
        d += 1
        base = nodes[nearest]
        delta = target - base
        dist = float(np.sqrt(delta @ delta))
        if dist > radius[nearest] and not is_local[d - 1]:
            outside += 1
            continue
        attempts += 1
        if dist < _ZERO_STEP:
            rejections["duplicate"] += 1
            continue
        u_free = target if dist <= step else base + delta * (step / dist)
        u_full[free] = u_free
        q = np.clip(lower + u_full * span, box.lower, box.upper)
        query = configurator.query(data, q)
        why = validity.reason(query)
        if why is not None:
            rejections[why] += 1
            if why == "out_of_bounds" and transit_left > 0:
                transit_left -= 1
                accept(q, u_free, None)
                continue
            r = radius[nearest]
            radius[nearest] = boundary if np.isinf(r) else max(smallest, r * (1.0 - _DOMAIN_RATE))
            continue
        if np.isfinite(radius[nearest]):
            radius[nearest] *= 1.0 + _DOMAIN_RATE
        accept(q, u_free, query)

    if recorded < n_configs:
        counts = ", ".join(f"{name} {count}" for name, count in rejections.items())
        raise LarynxSimError(f"RRT sampling gave up after {attempts} attempts (max_attempts = {max_attempts}): "
                             f"{recorded} of {n_configs} configurations accepted; rejections: {counts}")
    return SampledConfigurations(q=q_out, tip_poses=tips, camera_poses=cameras, attempts=attempts,
                                 rejections=rejections)
