"""The area-weighted incidence estimators on synthetic data with a known answer, and
where they must refuse to answer."""

import numpy as np
import pytest

from larynx_sim.analysis.coverage_estimate import chao_variance, estimate
from larynx_sim.models.errors import ParameterError


def _iid(probabilities, areas, units, seed):
    """Incidence counts of iid sampling units: face f is found by a unit with prob p_f."""
    rng = np.random.default_rng(seed)
    return rng.binomial(units, probabilities)


def test_homogeneous_faces_give_the_total_area_and_the_curve_beyond():
    """4,000 faces, each found by a unit with probability 1/1000, seen in 600 units: 45 %
    witnessed; the asymptote is the whole area and the curve at 1,200 units the expected
    one, within the estimator's sampling error (a few %)."""
    faces, p, t = 4000, 1e-3, 600
    areas = np.random.default_rng(0).uniform(0.5e-3, 1.5e-3, faces)  # cm2
    total = areas.sum()
    est = estimate(areas, _iid(np.full(faces, p), areas, t, seed=1), t)
    assert est.witnessed == pytest.approx(total * (1 - (1 - p) ** t), rel=0.05)
    assert est.asymptote == pytest.approx(total, rel=0.06)
    assert est.interval[0] < total < est.interval[1]
    assert est.extrapolate(2 * t) == pytest.approx(total * (1 - (1 - p) ** (2 * t)), rel=0.04)
    assert est.extrapolate(t) == est.witnessed
    assert 0.0 < est.sample_coverage < 1.0


def test_the_interval_holds_the_truth_about_nine_times_in_ten():
    """Nominally 95 %; on homogeneous faces Chao's log-normal interval holds the truth
    in 89.5 % of these 200 samples (it is known to run a little short of nominal when
    half the faces are still unseen), and a wrong variance would miss by far more."""
    faces, p, t = 3000, 2e-3, 400
    areas = np.full(faces, 1e-3)
    intervals = [estimate(areas, _iid(np.full(faces, p), areas, t, seed=s), t).interval for s in range(200)]
    inside = sum(lo <= areas.sum() <= hi for lo, hi in intervals)
    assert 170 <= inside <= 199


def test_a_well_sampled_surface_is_nearly_complete():
    faces, t = 500, 2000
    est = estimate(np.full(faces, 1e-3), _iid(np.full(faces, 0.02), None, t, seed=2), t)
    assert est.witnessed == pytest.approx(0.5) and est.undetected == 0.0 and est.sample_coverage == 1.0
    assert est.asymptote == est.witnessed == est.extrapolate(10 * t)


def test_all_faces_seen_once_has_no_estimate():
    """Every face a singleton: nothing says how much is missing, so nothing is claimed."""
    est = estimate(np.full(50, 1e-3), np.ones(50, dtype=int), 100)
    assert est.q1 == pytest.approx(0.05) and est.q2 == 0.0
    assert not est.estimable and est.undetected is None and est.asymptote is None and est.interval is None
    assert est.extrapolate(1000) is None and est.sample_coverage == pytest.approx(0.0)
    assert est.as_dict()["asymptote_cm2"] is None


def test_area_weighting_counts_area_not_faces():
    areas = np.array([1.0, 1.0, 3.0, 0.5, 0.25])
    est = estimate(areas, np.array([1, 2, 1, 0, 2]), 10)
    assert (est.q1, est.q2, est.f1, est.f2) == (4.0, 1.25, 2, 2)
    assert est.witnessed == 5.25 and est.incidence == pytest.approx(1 + 2 + 3 + 0.5)
    assert est.undetected == pytest.approx(0.9 * 16 / 2.5)


def test_chao_variance_is_the_published_formula():
    # Chao (1987) with (T-1)/T = 1: var = f2 [ (f1/f2)^2 / 2 + (f1/f2)^3 + (f1/f2)^4 / 4 ]
    assert chao_variance(10, 5, 10**9) == pytest.approx(5 * (2 + 8 + 4), rel=1e-6)


@pytest.mark.parametrize("areas, counts, units, message", [
    ([1.0, 2.0], [1], 5, "one entry per face"),
    ([1.0], [-1], 5, "non-negative integers"),
    ([1.0], [1.5], 5, "non-negative integers"),
    ([np.nan], [1], 5, "finite"),
    ([1.0], [6], 5, "at most once a unit"),
    ([1.0], [1], 0, "units = 0"),
])
def test_bad_input_is_refused(areas, counts, units, message):
    with pytest.raises(ParameterError, match=message):
        estimate(np.array(areas), np.array(counts), units)


def _counts_with_singletons(n_faces, singles, witnessed):
    """Counts over `n_faces` unit-area faces with `singles` singletons and `witnessed` seen."""
    counts = np.zeros(n_faces, dtype=int)
    counts[:witnessed] = 3
    counts[:singles] = 1
    return counts


@pytest.mark.parametrize("alpha", [1.5, 1.2])
def test_the_discovery_rate_extrapolation_recovers_a_known_power_law(alpha):
    """Singleton areas made to follow r(n) = Q1(n) / n = c n^-alpha exactly: the fit finds
    alpha, integrates it forward and bounds the tail at A + r N / (alpha - 1)."""
    from larynx_sim.analysis.coverage_estimate import discovery_extrapolation

    top, c = 16_000, 3e4
    counts = {n: _counts_with_singletons(200_000, int(round(c * n ** -alpha * n)), 100_000)
              for n in (top // 8, top // 4, top // 2, top)}
    e = discovery_extrapolation(np.ones(200_000), counts)
    assert e.exponent == pytest.approx(alpha, abs=2e-3) and e.latest_exponent == pytest.approx(alpha, abs=2e-3)
    rate = c * top ** -alpha
    assert e.rate == pytest.approx(rate, rel=1e-3) and e.witnessed == 100_000
    k = 8
    assert e.at(k * top) == pytest.approx(100_000 + rate * top * (k ** (1 - alpha) - 1) / (1 - alpha), rel=1e-4)
    assert e.asymptote == pytest.approx(100_000 + rate * top / (alpha - 1), rel=1e-3)
    low, high = e.interval
    assert low <= e.asymptote <= high and e.undetected == pytest.approx(e.asymptote - 100_000)


def test_a_rate_that_decays_too_slowly_bounds_nothing():
    """alpha <= 1: the area the run will still find has no bound; nothing is claimed."""
    from larynx_sim.analysis.coverage_estimate import discovery_extrapolation

    counts = {n: _counts_with_singletons(50_000, n // 10, 20_000) for n in (1000, 2000, 4000, 8000)}  # r constant
    e = discovery_extrapolation(np.ones(50_000), counts)
    assert e.exponent == pytest.approx(0.0, abs=1e-9) and e.asymptote is None and e.interval is None
    assert e.at(16_000) == pytest.approx(20_000 + 0.1 * 8000)  # still extrapolates the curve itself
    assert e.as_dict()["asymptote_cm2"] is None
    none = discovery_extrapolation(np.ones(10), {5: np.zeros(10, int), 10: np.full(10, 2)})  # no singletons
    assert none is None
