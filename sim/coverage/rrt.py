"""The plain RRT of the lab framework (facts.md), evaluated in batches; both protocols
sample with it (their validity tests differ: sim.coverage.validity).

The tree grows in the normalised box [0, 1]^6 over all six components (a fixed one,
like the traditional fiber's tendon, is a dummy that still counts in distances and
steps, as in the lab's code). Each iteration draws a uniform target, takes the tree
node nearest to it (Euclidean), steps exactly `step` toward it (clipped to the box),
and keeps the new node if `Validity` accepts it, until `n_configs` nodes.

One addition to the lab's algorithm: a node valid in every way but that its tip lies
outside the tissue's bounds joins the tree as a transit node (at most `n_configs` of
them) without being a sample. The lab's start poses for three of the shared scans
(larynx3_c1, larynx5_c2, larynx6a) put the start's tip 0.4-2.5 mm above the mesh,
farther than one step can reach, so a tree of valid nodes alone never leaves the
root there; on larynx2_c2, whose start is inside, transit nodes change nothing.

Batches: a block of targets is answered at once against the tree as it was when the
block began, and their candidates are tested together. The block's outcome is kept up
to the first target to which a node accepted earlier in the same block is nearer;
that target and the ones after it go, in the same order, to the next block. The
result is exactly the sequential RRT for the same random stream, at the speed of
array code; the block size (about sqrt(2 nodes / acceptance rate)) keeps such
conflicts to about one per block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from larynx_sim.models.errors import LarynxSimError, ParameterError, StartCollision
from larynx_sim.sim.coverage.validity import REASONS, VALID, Validity
from larynx_sim.sim.scene.configuration import ConfigurationBox, format_q

_MIN_BLOCK, _MAX_BLOCK = 16, 2048
_OUT_OF_BOUNDS = REASONS.index("out_of_bounds")


class NearestNode:
    """Exact nearest tree node of a block of targets: a k-d tree over most of the nodes,
    rebuilt as the tree grows, and one matrix product over the newest."""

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


@dataclass(frozen=True)
class SampledConfigurations:
    """Accepted configurations in acceptance order (not the tree's root, the start): q (N, 6) SI,
    tip_poses and camera_poses (N, 4, 4) world [m]; attempts: candidate configurations
    tried (accepted + rejected); rejections: reason -> count."""

    q: np.ndarray
    tip_poses: np.ndarray
    camera_poses: np.ndarray
    attempts: int
    rejections: dict[str, int]

    @property
    def acceptance_rate(self) -> float:
        """Accepted / attempts."""
        return len(self.q) / self.attempts if self.attempts else 0.0



def normalized_start(box: ConfigurationBox, q: np.ndarray) -> np.ndarray:
    """The start in [0, 1]^6: a component outside [0, 1] (or undefined, a fixed one)
    is replaced by 0, the lower bound (facts.md)."""
    span = box.upper - box.lower
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (np.asarray(q, dtype=float) - box.lower) / span
    return np.where(np.isfinite(u) & (u >= 0.0) & (u <= 1.0), u, 0.0)


def sample_rrt(validity: Validity, box: ConfigurationBox, start: np.ndarray, n_configs: int, seed: int,
               step: float = 0.06, max_attempts: int | None = None,
               progress: Callable[[int], None] | None = None) -> SampledConfigurations:
    """Plain RRT from the normalised `start` (the root: it must not collide, and is not
    itself recorded) until `n_configs` configurations are accepted. max_attempts:
    candidates tried before giving up with a LarynxSimError (default 100 n_configs)."""
    n_configs = int(n_configs)
    if n_configs < 1:
        raise ParameterError(f"n_configs = {n_configs} is not allowed: must be >= 1")
    if not (np.isfinite(step) and step > 0.0):
        raise ParameterError(f"step = {step!r} is not allowed: must be finite and > 0 (normalised box)")
    max_attempts = 100 * n_configs if max_attempts is None else int(max_attempts)
    lower, span = box.lower, box.upper - box.lower

    def denormalize(u: np.ndarray) -> np.ndarray:
        return lower + u * span

    rejections = dict.fromkeys(REASONS + ("duplicate",), 0)
    # The tree: its root (the start), the samples and at most n_configs transit nodes.
    nodes = np.empty((2 * n_configs + 1, 6))
    sq_norms = np.empty(2 * n_configs + 1)
    q_out = np.empty((n_configs, 6))
    tips, cameras = np.empty((n_configs, 4, 4)), np.empty((n_configs, 4, 4))
    tree = 1  # nodes in the tree
    transit_left = n_configs

    def grow(u: np.ndarray) -> None:
        nonlocal tree
        nodes[tree], sq_norms[tree] = u, u @ u
        tree += 1

    def accept(i: int, u: np.ndarray, q: np.ndarray, tip: np.ndarray, camera: np.ndarray) -> None:
        grow(u)
        q_out[i], tips[i], cameras[i] = q, tip, camera
        if progress is not None:
            progress(i + 1)

    u0 = np.clip(np.asarray(start, dtype=float), 0.0, 1.0)
    q0 = denormalize(u0)[None]
    if validity.blocked(q0)[0]:
        raise StartCollision(f"the start configuration puts the robot into the tissue: q = {format_q(q0[0])}")
    nodes[0], sq_norms[0] = u0, u0 @ u0
    accepted, attempts = 0, 0  # configurations recorded (the root is not one), candidates tried
    rng = np.random.default_rng(seed)
    nearest_node = NearestNode(nodes, sq_norms)

    def candidates(targets: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        delta = targets - nodes[near]
        dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        safe = np.where(dist > 0.0, dist, 1.0)
        return np.clip(nodes[near] + delta * (step / safe)[:, None], 0.0, 1.0), dist

    pending = np.empty((0, 6))  # targets drawn but not yet decided, in draw order
    rate = 0.1  # running acceptance rate, sizes the blocks
    while accepted < n_configs:
        if attempts >= max_attempts:
            counts = ", ".join(f"{k} {v}" for k, v in rejections.items())
            raise LarynxSimError(f"RRT sampling gave up after {attempts} attempts (max_attempts = {max_attempts}): "
                                 f"{accepted} of {n_configs} configurations accepted; rejections: {counts}")
        # About one target per block sees a node accepted earlier in the same block.
        size = int(np.clip(np.sqrt(2.0 * tree / max(rate, 1e-3)), _MIN_BLOCK, _MAX_BLOCK))
        size = min(size, max_attempts - attempts)
        if len(pending) < size:
            pending = np.concatenate([pending, rng.random((size - len(pending), 6))])
        targets, pending = pending[:size], pending[size:]
        known_sq, near = nearest_node.block(targets, tree)
        u, dist = candidates(targets, near)
        reasons, poses = validity.reasons(denormalize(u))
        moved = dist > 0.0
        valid = np.flatnonzero((reasons == VALID) & moved)
        transit = np.flatnonzero((reasons == _OUT_OF_BOUNDS) & moved)[:transit_left]
        joining = np.sort(np.concatenate([valid, transit]))
        # The first target that a node joining the tree before it in this block is
        # nearer to: decided again in the next block, with every target after it.
        stop = size
        if len(joining):
            d = targets[None, :, :] - u[joining][:, None, :]
            nearer = (np.einsum("vkj,vkj->vk", d, d) < known_sq[None, :]) & (joining[:, None] < np.arange(size))
            conflict = np.flatnonzero(nearer.any(axis=0))
            if len(conflict):
                stop = int(conflict[0])
        room = n_configs - accepted
        keep = valid[valid < stop][:room]
        if len(keep) == room:
            stop = int(keep[-1]) + 1
        transit = transit[transit < stop]
        if stop < size:
            pending = np.concatenate([targets[stop:], pending])
        decided = reasons[:stop]
        for code, name in enumerate(REASONS):
            rejections[name] += int(np.count_nonzero(decided == code))
        rejections["duplicate"] += int(np.count_nonzero((dist[:stop] == 0.0) & (decided == VALID)))
        kept = set(keep.tolist())
        for k in np.sort(np.concatenate([keep, transit])):
            if k in kept:
                accept(accepted, u[k], denormalize(u[k]), poses.tip[k], poses.camera[k])
                accepted += 1
            else:
                grow(u[k])
                transit_left -= 1
        attempts += stop
        rate = 0.9 * rate + 0.1 * len(keep) / max(stop, 1)
    return SampledConfigurations(q=q_out, tip_poses=tips, camera_poses=cameras, attempts=attempts,
                                 rejections=rejections)
