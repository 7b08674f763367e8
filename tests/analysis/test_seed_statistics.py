"""Means over seeds with t-intervals, and paired comparisons that say resolved or not."""

from types import SimpleNamespace

import numpy as np
import pytest

from larynx_sim.analysis.seed_statistics import mean_std_interval, paired_difference, t_interval, verdict
from larynx_sim.models.errors import ParameterError


def test_t_interval_is_students():
    # mean 2, s = 1, n = 3: t(0.975, 2) = 4.303, half-width 4.303 / sqrt(3)
    low, high = t_interval([1.0, 2.0, 3.0])
    assert (low + high) / 2 == pytest.approx(2.0) and (high - low) / 2 == pytest.approx(4.302653 / np.sqrt(3))
    assert t_interval([5.0]) is None and mean_std_interval([5.0]) == {"mean": 5.0, "std": 0.0, "ci95": None, "n": 1}


def _toy_study(seed=0, seeds=8):
    """Per seed, a shared noise term (the seed's random stream) plus each design's own
    small noise: "better" is the baseline + 0.3 cm2 by construction, "same" is not."""
    rng = np.random.default_rng(seed)
    shared = rng.normal(0.0, 1.0, seeds)  # seed to seed, far larger than the gain
    own = lambda: rng.normal(0.0, 0.05, seeds)  # noqa: E731
    base = {s: 10.0 + shared[s] + own()[s] for s in range(seeds)}
    return base, {s: base[s] + 0.3 + own()[s] for s in range(seeds)}, {s: base[s] + own()[s] for s in range(seeds)}


def test_pairing_resolves_a_real_gain_and_not_noise():
    base, better, same = _toy_study()
    assert paired_difference(better, base)["resolved"] and paired_difference(better, base)["mean"] > 0.2
    assert not paired_difference(same, base)["resolved"]
    unpaired = t_interval(list(better.values()))  # the spread over seeds hides the gain
    assert unpaired[0] < np.mean(list(base.values())) < unpaired[1]
    assert verdict(paired_difference(better, base)).startswith("resolved: better by 0.")
    assert verdict(paired_difference(same, base)).startswith("not resolved:")


def test_one_pair_is_never_resolved_and_no_common_seed_is_refused():
    assert not paired_difference({1: 5.0}, {1: 1.0})["resolved"]
    with pytest.raises(ParameterError, match="no common seeds"):
        paired_difference({1: 5.0}, {2: 1.0})


def test_a_sweep_compares_every_design_with_its_baseline_run_by_run():
    """The sweep's table columns on a toy study: one design better by construction,
    one the same, compared over the same (anatomy, seed) runs."""
    from larynx_sim.sim.studies.sweep import _per_design

    base, better, same = _toy_study(seed=3)
    jobs = [{"design": label, "fiber": "steerable", "anatomy": a, "seed": s, "area_cm2": values[s] + 0.5 * i}
            for label, values in (("prototype", base), ("wider", better), ("other", same))
            for i, a in enumerate(("phantom-1", "phantom-2")) for s in values]
    feasible = SimpleNamespace(as_record=lambda: {"tendon_force_n": 1.0})
    plan = SimpleNamespace(study=SimpleNamespace(fibers=("steerable",), baseline="prototype"),
                           feasibility={"prototype": feasible, "wider": feasible, "other": feasible})
    points = {p["design"]: p for p in _per_design(plan, jobs, "area_cm2")["steerable"]["points"]}
    assert "vs_baseline" not in points["prototype"]
    assert points["wider"]["vs_baseline"]["resolved"] and points["wider"]["vs_baseline"]["n"] == 16
    assert not points["other"]["vs_baseline"]["resolved"]
