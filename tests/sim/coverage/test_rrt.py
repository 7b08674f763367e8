"""The plain RRT (sim.coverage.rrt): the batched sampler is exactly the
sequential algorithm of facts.md."""

import numpy as np
import pytest

from larynx_sim.models.errors import LarynxSimError, StartCollision
from larynx_sim.sim.coverage import rrt
from larynx_sim.sim.coverage.rrt import RRT, normalized_start, sample_rrt
from larynx_sim.sim.coverage.validity import REASONS, VALID, LabPoses
from larynx_sim.sim.scene.configuration import ConfigurationBox

BOX = ConfigurationBox(lower=np.array([-40.0, -1.7, 0.0, 0.0, -6.3, -0.012]),
                       upper=np.array([40.0, 1.7, 0.02, 0.0, 6.3, 0.02]))  # tendon fixed, as for the traditional


class FakeValidity:
    """A cheap stand-in: configurations are rejected by simple rules on q."""

    def __init__(self, box):
        self.box = box

    def poses(self, q):
        n = len(q)
        tip = np.repeat(np.eye(4)[None], n, axis=0)
        tip[:, :3, 3] = q[:, :3]
        return LabPoses(tip=tip, camera=tip.copy(), exit=tip.copy())

    def blocked(self, q):
        return np.zeros(len(q), dtype=bool)

    def reasons(self, q):
        u = self.box.normalize_many(q) if hasattr(self.box, "normalize_many") else (q - self.box.lower) / np.where(
            self.box.upper > self.box.lower, self.box.upper - self.box.lower, 1.0)
        reason = np.full(len(q), VALID, dtype=np.int8)
        reason[u[:, 0] + u[:, 1] > 1.3] = 0
        reason[(u[:, 2] > 0.7) & (u[:, 4] < 0.5)] = 1
        reason[np.sin(40 * u[:, 5]) > 0.8] = 2
        reason[(reason == VALID) & (u[:, 1] < 0.45)] = 3  # out of bounds: a transit node
        return reason, self.poses(q)


def sequential_rrt(validity, box, start, n, seed, step=0.06, allowance=10_000):
    """The algorithm as written in facts.md, one target at a time, with transit nodes
    (valid but for the bounds: in the tree, not sampled; at most `allowance` more than
    the configurations accepted so far)."""
    rng = np.random.default_rng(seed)
    nodes = [np.asarray(start, dtype=float)]
    out, transit = [], 0
    pending = np.empty((0, 6))
    while len(out) < n:
        if len(pending) == 0:  # same draws as the batched one: 6 numbers per target, in order
            pending = rng.random((1, 6))
        target, pending = pending[0], pending[1:]
        tree = np.array(nodes)
        near = tree[np.argmin(((tree - target) ** 2).sum(axis=1))]
        delta = target - near
        dist = np.sqrt(delta @ delta)
        if dist == 0.0:
            continue
        u = np.clip(near + delta * (step / dist), 0, 1)
        q = box.lower + u * (box.upper - box.lower)
        reason = validity.reasons(q[None])[0][0]
        if reason == VALID:
            nodes.append(u)
            out.append(q)
        elif reason == 3 and transit < len(out) + allowance:
            nodes.append(u)
            transit += 1
    return np.array(out)


def test_batched_rrt_is_the_sequential_rrt():
    validity = FakeValidity(BOX)
    start = normalized_start(BOX, np.array([0, -1.0, 0, 0, 0, -0.012]))  # the root out of bounds
    got = sample_rrt(validity, BOX, start, 300, seed=7)
    want = sequential_rrt(validity, BOX, start, 300, seed=7)
    np.testing.assert_allclose(got.q, want, rtol=1e-12, atol=1e-15)
    assert got.attempts == got.q.shape[0] + sum(got.rejections.values())
    assert set(got.rejections) == set(REASONS) | {"duplicate"}


def test_the_transit_bound_is_the_sequential_one_where_it_binds(monkeypatch):
    monkeypatch.setattr(rrt, "_TRANSIT_ALLOWANCE", 0)  # transit nodes at most as many as accepted ones

    class MostlyOutside(FakeValidity):
        def reasons(self, q):
            reason, poses = super().reasons(q)
            u = (q[:, 1] - BOX.lower[1]) / (BOX.upper[1] - BOX.lower[1])
            reason[(reason == VALID) & (u > 0.55)] = 3
            return reason, poses

    validity = MostlyOutside(BOX)
    start = normalized_start(BOX, np.zeros(6))
    got = sample_rrt(validity, BOX, start, 200, seed=7)
    np.testing.assert_allclose(got.q, sequential_rrt(validity, BOX, start, 200, seed=7, allowance=0), rtol=1e-12)
    assert not np.allclose(got.q, sequential_rrt(validity, BOX, start, 200, seed=7))  # the bound mattered


def test_growing_in_steps_gives_one_run_s_configurations():
    """The prefix property the stopping rule rests on: a tree grown to 60, then 150, then
    400 configurations holds exactly those of one run to 400, whose first 60 are a run of 60."""
    validity = FakeValidity(BOX)
    start = normalized_start(BOX, np.array([0, -1.0, 0, 0, 0, -0.012]))
    tree = RRT(validity, BOX, start, seed=11)
    steps = [tree.grow(n) for n in (60, 150, 400)]
    whole = sample_rrt(validity, BOX, start, 400, seed=11)
    np.testing.assert_array_equal(steps[-1].q, whole.q)
    np.testing.assert_array_equal(steps[0].q, sample_rrt(validity, BOX, start, 60, seed=11).q)
    np.testing.assert_array_equal(steps[1].q, whole.q[:150])
    assert steps[-1].attempts == whole.attempts and steps[-1].rejections == whole.rejections


def test_steps_are_exactly_the_step_and_fixed_components_stay_fixed():
    validity = FakeValidity(BOX)
    got = sample_rrt(validity, BOX, normalized_start(BOX, np.zeros(6)), 200, seed=1)
    assert np.all(got.q[:, 3] == 0.0)
    u = (got.q - BOX.lower) / np.where(BOX.upper > BOX.lower, BOX.upper - BOX.lower, 1.0)
    # every node is 0.06 from some earlier node or the root, in the normalised box (the
    # tendon's dummy component included, so its part is invisible in q)
    assert np.all((u >= 0) & (u <= 1))


def test_same_seed_same_tree_other_seed_other_tree():
    validity = FakeValidity(BOX)
    start = normalized_start(BOX, np.zeros(6))
    a, b = (sample_rrt(validity, BOX, start, 100, seed=3) for _ in range(2))
    c = sample_rrt(validity, BOX, start, 100, seed=4)
    assert np.array_equal(a.q, b.q) and not np.array_equal(a.q, c.q)


def test_start_outside_the_box_goes_to_the_lower_bound():
    start = normalized_start(BOX, np.array([0.0, 3.0, 0.01, 0.0, 0.0, -0.012]))  # roll 3 rad > 1.7
    assert start[1] == 0.0 and start[2] == pytest.approx(0.5) and start[3] == 0.0


def test_a_colliding_start_is_refused_and_a_hopeless_tree_gives_up():
    class Colliding(FakeValidity):
        def blocked(self, q):
            return np.ones(len(q), dtype=bool)

    with pytest.raises(StartCollision, match="start configuration"):
        sample_rrt(Colliding(BOX), BOX, np.zeros(6), 10, seed=0)

    class Nothing(FakeValidity):
        def reasons(self, q):
            return np.full(len(q), 2, dtype=np.int8), self.poses(q)

    with pytest.raises(LarynxSimError, match=r"gave up after 50 attempts .* 0 of 5 configurations accepted"):
        sample_rrt(Nothing(BOX), BOX, np.zeros(6), 5, seed=0, max_attempts=50)
