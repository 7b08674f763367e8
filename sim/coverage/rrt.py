"""The plain RRT of the lab framework (facts.md), evaluated in batches; both protocols
sample with it (their validity tests differ: sim.coverage.validity).

The tree grows in the normalised box [0, 1]^6 over all six components (a fixed one,
like the traditional fiber's tendon, is a dummy that still counts in distances and
steps, as in the lab's code). Each iteration draws a uniform target, takes the tree
node nearest to it (Euclidean), steps exactly `step` toward it (clipped to the box),
and keeps the new node if `Validity` accepts it, until `n_configs` nodes.

One addition to the lab's algorithm: a node valid in every way but that its tip lies
outside the tissue's bounds joins the tree as a transit node (at most 10,000 more of
them than accepted configurations: a bound that does not depend on how far the tree
will grow, so that the prefix property holds) without being a sample. The lab's start
poses for three of the shared scans (larynx3_c1, larynx5_c2, larynx6a) put the start's
tip 0.4-2.5 mm above the mesh,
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

import dataclasses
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

    def __init__(self, nodes: np.ndarray, sq_norms: np.ndarray, previous: NearestNode | None = None):
        self.nodes, self.sq_norms = nodes, sq_norms
        self.tree, self.size = (previous.tree, previous.size) if previous is not None else (None, 0)

    def block(self, points: np.ndarray, accepted: int) -> tuple[np.ndarray, np.ndarray]:
        """Squared distances and indices of the nodes nearest to `points` among the
        first `accepted`."""
        if accepted - self.size > 64 + self.size // 16:
            # unbalanced and not compacted: built 3x and queried 1.5x faster in 6-D (measured)
            self.tree, self.size = cKDTree(self.nodes[:accepted], leafsize=32, balanced_tree=False,
                                           compact_nodes=False), accepted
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


_TRANSIT_ALLOWANCE = 10_000  # transit nodes beyond the accepted count the tree may hold


@dataclass(frozen=True)
class _Tested:
    """What the first pending targets were found to have when last asked: the nearest
    node and its squared distance in the tree of `tree` nodes, and the candidate's reason
    code, tip and camera poses."""

    near: np.ndarray
    known_sq: np.ndarray
    tree: np.ndarray
    reasons: np.ndarray
    tips: np.ndarray
    cameras: np.ndarray


class RRT:
    """The plain RRT, grown in steps: `grow(n)` until `n` configurations are accepted,
    keeping the tree, the random stream and the targets drawn but not yet decided, so
    that growing to n1 and then to n2 gives exactly the configurations of one run to n2
    (and a run to n1 is the first n1 of them: the prefix property).

    validity: the protocol's test; box: the configuration box; start: the normalised
    start (the root: it must not collide, and is not itself recorded); step: the RRT's
    step in the normalised box; progress(accepted) after each accepted configuration."""

    def __init__(self, validity: Validity, box: ConfigurationBox, start: np.ndarray, seed: int, step: float = 0.06,
                 progress: Callable[[int], None] | None = None):
        if not (np.isfinite(step) and step > 0.0):
            raise ParameterError(f"step = {step!r} is not allowed: must be finite and > 0 (normalised box)")
        self.validity, self.box, self.step, self.progress = validity, box, float(step), progress
        self._lower, self._span = box.lower, box.upper - box.lower
        u0 = np.clip(np.asarray(start, dtype=float), 0.0, 1.0)
        q0 = self._denormalize(u0)[None]
        if validity.blocked(q0)[0]:
            raise StartCollision(f"the start configuration puts the robot into the tissue: q = {format_q(q0[0])}")
        self.rejections = dict.fromkeys(REASONS + ("duplicate",), 0)
        self._reserve(1024)
        self.nodes[0], self.sq_norms[0] = u0, u0 @ u0
        self.tree = 1  # nodes in the tree: the root, the samples and the transit nodes
        self.accepted, self.attempts, self.transit = 0, 0, 0
        self._rng = np.random.default_rng(seed)
        self._pending = np.empty((0, 6))  # targets drawn but not yet decided, in draw order
        self._rate = 0.1  # running acceptance rate, sizes the blocks
        self._tested: _Tested | None = None  # of the first pending targets, as last asked

    def _denormalize(self, u: np.ndarray) -> np.ndarray:
        return self._lower + u * self._span

    def _reserve(self, accepted: int) -> None:
        """Room for `accepted` configurations and the tree around them."""
        have = len(self.q) if hasattr(self, "q") else 0
        if accepted <= have:
            return
        size = max(accepted, 2 * have)
        nodes = 2 * size + _TRANSIT_ALLOWANCE + 1
        grown = {"q": (size, 6), "tips": (size, 4, 4), "cameras": (size, 4, 4), "nodes": (nodes, 6),
                 "sq_norms": (nodes,)}
        for name, shape in grown.items():
            array = np.empty(shape)
            if have:
                old = getattr(self, name)
                array[:len(old)] = old
            setattr(self, name, array)
        self._nearest = NearestNode(self.nodes, self.sq_norms, getattr(self, "_nearest", None))

    def _grow_tree(self, u: np.ndarray) -> None:
        self.nodes[self.tree], self.sq_norms[self.tree] = u, u @ u
        self.tree += 1

    def _candidates(self, targets: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        delta = targets - self.nodes[near]
        dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        safe = np.where(dist > 0.0, dist, 1.0)
        return np.clip(self.nodes[near] + delta * (self.step / safe)[:, None], 0.0, 1.0), dist

    def grow(self, n_configs: int, max_attempts: int | None = None) -> SampledConfigurations:
        """Grow until `n_configs` configurations are accepted in all (a LarynxSimError
        after `max_attempts` candidates in all, default 100 n_configs) and return them."""
        self.extend(n_configs, max_attempts)
        return self.samples(n_configs)

    def extend(self, n_configs: int, max_attempts: int | None = None) -> None:
        """`grow` without returning: the configurations are `q`, `tips` and `cameras`
        up to `accepted`."""
        n_configs = int(n_configs)
        if n_configs < 1:
            raise ParameterError(f"n_configs = {n_configs} is not allowed: must be >= 1")
        max_attempts = 100 * n_configs if max_attempts is None else int(max_attempts)
        self._reserve(n_configs)
        while self.accepted < n_configs:
            if self.attempts >= max_attempts:
                counts = ", ".join(f"{k} {v}" for k, v in self.rejections.items())
                raise LarynxSimError(f"RRT sampling gave up after {self.attempts} attempts (max_attempts = "
                                     f"{max_attempts}): {self.accepted} of {n_configs} configurations accepted; "
                                     f"rejections: {counts}")
            self._block(n_configs, max_attempts)

    def samples(self, n: int | None = None) -> SampledConfigurations:
        """The first `n` accepted configurations (default all), as copies."""
        n = self.accepted if n is None else n
        return SampledConfigurations(q=self.q[:n].copy(), tip_poses=self.tips[:n].copy(),
                                     camera_poses=self.cameras[:n].copy(), attempts=self.attempts,
                                     rejections=dict(self.rejections))

    def _allowed_transit(self, valid: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The transit candidates (block positions, sorted) that join the tree in order: one
        joins while the transit nodes before it are fewer than _TRANSIT_ALLOWANCE more
        than the configurations accepted before it."""
        accepted_before = self.accepted + np.searchsorted(valid, candidates)
        if len(candidates) == 0 or self.transit + len(candidates) <= accepted_before[0] + _TRANSIT_ALLOWANCE:
            return candidates  # the bound cannot bind in this block
        allowed, transit = [], self.transit
        for k, before in zip(candidates, accepted_before):
            if transit < before + _TRANSIT_ALLOWANCE:
                allowed.append(k)
                transit += 1
        return np.array(allowed, dtype=candidates.dtype)

    def _nearest_nodes(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squared distance to, and index of, each target's nearest tree node. Targets put
        back at a conflict come first and know theirs as of when they were asked: only the
        nodes that joined since can be nearer."""
        tested = self._tested
        m = 0 if tested is None else min(len(tested.near), len(targets))
        known_sq, near = np.empty(len(targets)), np.empty(len(targets), dtype=np.int64)
        if m < len(targets):
            known_sq[m:], near[m:] = self._nearest.block(targets[m:], self.tree)
        if m:
            known_sq[:m], near[:m] = tested.known_sq[:m], tested.near[:m]
            since = int(tested.tree[:m].min())
            if since < self.tree:
                new = self.nodes[since:self.tree]
                d = np.einsum("mkj,mkj->mk", targets[:m, None, :] - new[None], targets[:m, None, :] - new[None])
                d[np.arange(since, self.tree)[None, :] < tested.tree[:m, None]] = np.inf  # already known
                best = np.argmin(d, axis=1)
                best_sq = d[np.arange(m), best]
                nearer = best_sq < known_sq[:m]
                known_sq[:m] = np.where(nearer, best_sq, known_sq[:m])
                near[:m] = np.where(nearer, since + best, near[:m])
        return known_sq, near

    def _validity(self, u: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reason codes, tip and camera poses of the block's candidates `u` grown from the
        nodes `near`. Targets put back at a conflict come first in the block; where their
        nearest node is still the one they had, so is their candidate, and their earlier
        answer stands (the validity test depends on the candidate alone)."""
        tested = self._tested
        again = np.zeros(len(u), dtype=bool)
        if tested is not None:
            m = min(len(tested.near), len(u))
            again[:m] = near[:m] == tested.near[:m]
        todo = np.flatnonzero(~again)
        reasons = np.empty(len(u), dtype=np.int8)
        tips, cameras = np.empty((len(u), 4, 4)), np.empty((len(u), 4, 4))
        if len(todo):
            fresh, poses = self.validity.reasons(self._denormalize(u[todo]))
            reasons[todo], tips[todo], cameras[todo] = fresh, poses.tip, poses.camera
        reuse = np.flatnonzero(again)
        if len(reuse):
            reasons[reuse], tips[reuse] = tested.reasons[reuse], tested.tips[reuse]
            cameras[reuse] = tested.cameras[reuse]
        return reasons, tips, cameras

    def _keep_tested(self, stop: int, near: np.ndarray, known_sq: np.ndarray, reasons: np.ndarray,
                     tips: np.ndarray, cameras: np.ndarray) -> None:
        """Remember what the targets put back (`stop` onward) were found to have, in pending
        order, ahead of what is still held for the targets after this block (called before
        the block's nodes join: their nearest nodes are those of the tree as it is)."""
        mine = _Tested(near[stop:], known_sq[stop:], np.full(len(near) - stop, self.tree), reasons[stop:],
                       tips[stop:], cameras[stop:])
        old = self._tested
        if old is not None and len(old.near) > len(near):
            mine = _Tested(*(np.concatenate([a, b[len(near):]]) for a, b in zip(dataclasses.astuple(mine),
                                                                              dataclasses.astuple(old))))
        self._tested = mine

    def _block(self, n_configs: int, max_attempts: int) -> None:
        """Decide one block of targets against the tree as it was when the block began."""
        # About one target per block sees a node accepted earlier in the same block.
        size = int(np.clip(np.sqrt(2.0 * self.tree / max(self._rate, 1e-3)), _MIN_BLOCK, _MAX_BLOCK))
        size = min(size, max_attempts - self.attempts)
        if len(self._pending) < size:
            self._pending = np.concatenate([self._pending, self._rng.random((size - len(self._pending), 6))])
        targets, self._pending = self._pending[:size], self._pending[size:]
        known_sq, near = self._nearest_nodes(targets)
        u, dist = self._candidates(targets, near)
        reasons, tips, cameras = self._validity(u, near)
        moved = dist > 0.0
        valid = np.flatnonzero((reasons == VALID) & moved)
        transit = self._allowed_transit(valid, np.flatnonzero((reasons == _OUT_OF_BOUNDS) & moved))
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
        room = n_configs - self.accepted
        keep = valid[valid < stop][:room]
        if len(keep) == room:
            stop = int(keep[-1]) + 1
        transit = transit[transit < stop]
        if stop < size:
            self._pending = np.concatenate([targets[stop:], self._pending])
        self._keep_tested(stop, near, known_sq, reasons, tips, cameras)
        decided = reasons[:stop]
        for code, name in enumerate(REASONS):
            self.rejections[name] += int(np.count_nonzero(decided == code))
        self.rejections["duplicate"] += int(np.count_nonzero((dist[:stop] == 0.0) & (decided == VALID)))
        kept = set(keep.tolist())
        for k in np.sort(np.concatenate([keep, transit])):
            self._grow_tree(u[k])
            if k in kept:
                i = self.accepted
                self.q[i], self.tips[i], self.cameras[i] = self._denormalize(u[k]), tips[k], cameras[k]
                self.accepted += 1
                if self.progress is not None:
                    self.progress(self.accepted)
            else:
                self.transit += 1
        self.attempts += stop
        self._rate = 0.9 * self._rate + 0.1 * len(keep) / max(stop, 1)


def sample_rrt(validity: Validity, box: ConfigurationBox, start: np.ndarray, n_configs: int, seed: int,
               step: float = 0.06, max_attempts: int | None = None,
               progress: Callable[[int], None] | None = None) -> SampledConfigurations:
    """Plain RRT from the normalised `start` until `n_configs` configurations are
    accepted (RRT: one growth). max_attempts: candidates tried before giving up with a
    LarynxSimError (default 100 n_configs)."""
    n_configs = int(n_configs)
    if n_configs < 1:
        raise ParameterError(f"n_configs = {n_configs} is not allowed: must be >= 1")
    return RRT(validity, box, start, seed, step, progress).grow(n_configs, max_attempts)
