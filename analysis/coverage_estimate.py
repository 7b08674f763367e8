"""Coverage as an estimate with its uncertainty, from a run's per-face incidence counts.

A run's configurations are its sampling units (T of them). Face f, of area a_f, was
reached (and counted, under the run's protocol) by Y_f of them. The witnessed area is
the area of the faces with Y_f > 0: a lower bound on what the instrument can reach,
since every face in it has a configuration that lases it. How much is still missing is
told by the rare faces, as in species inventories: with Q_k the area of the faces seen
in exactly k units (Q1 singletons, Q2 doubletons), the incidence forms of the
Good-Turing and Chao estimators, weighted by face area, give

- sample coverage  C = 1 - (Q1 / U) (T - 1) Q1 / ((T - 1) Q1 + 2 Q2),  U = sum a_f Y_f
  (Chao & Jost 2012, eq. 4b, incidence form): the share of the run's incidence that
  falls on faces already found; 1 - C is the chance that one more configuration's
  incidence lands on new tissue;
- area not yet found  Q0 = ((T - 1) / T) Q1^2 / (2 Q2)  (Chao 1987, Biometrics 43:783;
  the incidence "Chao2" bound), the asymptote A_obs + Q0;
- extrapolation to T + t units  A(T + t) = A_obs + Q0 [1 - (1 - Q1 / (T Q0 + Q1))^t]
  (Chao & Jost 2012; Chao et al. 2014, Ecological Monographs 84:45, eq. 9);
- a 95 % interval for the asymptote: the log-normal interval of Chao (1987), its
  variance from the counts of singleton and doubleton faces (f1, f2) and scaled by
  their mean area.

Chao & Jost, "Coverage-based rarefaction and extrapolation: standardizing samples by
completeness rather than size", Ecology 93:2533-2547 (2012). Chao, "Estimating the
population size for capture-recapture data with unequal catchability", Biometrics
43:783-791 (1987).

These assume independent, identically distributed sampling units. A run's RRT
configurations are not: the tree grows from the start and enters regions of the
configuration space in turn, so tissue that only a distant region can lase is found
late. Measured on 80,000-configuration runs (larynx2_c2, phantom-1, both fibers, paper
protocol), the estimate at 10,000 predicts the area at 80,000 15-21 % too low: it sees
the region explored so far and not the regions still to come. Batching consecutive
configurations into units changes nothing (they are not serially correlated; the
sampling distribution drifts). What does hold is Good-Turing's instantaneous
statement: the area of the singletons per configuration, Q1(n) / n, is the area the
next configuration finds, within about 10 % of the discovery rate the run then shows
over its next doubling, at every count measured. `discovery_extrapolation` therefore
keeps that rate and lets the data say how it decays: the rates at n/8, n/4, n/2 and n
(the same run's prefixes) fit a power law r(n) ~ n^-alpha, which is integrated forward
(see its docstring). `larynx-sim bench --only convergence` measures both against runs
8 times longer.

Areas are in cm2 at this module's edges, as in the coverage JSON; the counts are plain
integers. No simulator here: the caller passes the counts.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from larynx_sim.models.errors import ParameterError

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


@dataclass(frozen=True)
class CoverageEstimate:
    """One run's estimate, areas [cm2]: `units` T sampling units; `witnessed` A_obs;
    `q1`, `q2` the singleton and doubleton areas; `f1`, `f2` their face counts;
    `incidence` U (cm2 x units); `sample_coverage` C; `undetected` Q0 and `asymptote`
    A_obs + Q0 with its 95 % `interval` (all None where there are singletons but no
    doubletons: then nothing says how much is missing, and nothing is claimed; no
    singletons: nothing missing, Q0 = 0)."""

    units: int
    witnessed: float
    q1: float
    q2: float
    f1: int
    f2: int
    incidence: float
    sample_coverage: float
    undetected: float | None
    asymptote: float | None
    interval: tuple[float, float] | None

    @property
    def estimable(self) -> bool:
        return self.undetected is not None

    def extrapolate(self, units: float) -> float | None:
        """The expected witnessed area [cm2] at `units` sampling units (>= T; None where
        not estimable). At units = T it is the witnessed area."""
        extra = float(units) - self.units
        if extra < 0:
            raise ParameterError(f"extrapolation to {units:g} units is not allowed: at least the run's {self.units}")
        if not self.estimable:
            return None
        if self.undetected == 0.0 or extra == 0.0:
            return self.witnessed
        rate = self.q1 / (self.units * self.undetected + self.q1)
        return self.witnessed + self.undetected * (1.0 - (1.0 - rate) ** extra)

    def as_dict(self) -> dict:
        """The JSON form (cm2, rounded to 1e-6)."""
        r = (lambda v: None if v is None else round(float(v), 6))  # noqa: E731
        return {"units": self.units, "witnessed_cm2": r(self.witnessed), "singletons_cm2": r(self.q1),
                "doubletons_cm2": r(self.q2), "singleton_faces": self.f1, "doubleton_faces": self.f2,
                "sample_coverage": r(self.sample_coverage), "undetected_cm2": r(self.undetected),
                "asymptote_cm2": r(self.asymptote),
                "asymptote_interval_cm2": None if self.interval is None else [r(v) for v in self.interval]}


def _check(areas: np.ndarray, counts: np.ndarray, units: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(areas, dtype=np.float64).reshape(-1)
    y = np.asarray(counts).reshape(-1)
    if a.shape != y.shape:
        raise ParameterError(f"areas {a.shape} and counts {y.shape} must have one entry per face each")
    if not np.issubdtype(y.dtype, np.integer) or (y.size and y.min() < 0):
        raise ParameterError("incidence counts must be non-negative integers")
    if not (np.all(np.isfinite(a)) and np.all(a >= 0.0)):
        raise ParameterError("face areas must be finite and >= 0")
    if isinstance(units, bool) or not isinstance(units, (int, np.integer)) or units < 1:
        raise ParameterError(f"units = {units!r} is not allowed: must be an integer >= 1")
    if y.size and y.max() > units:
        raise ParameterError(f"a face counted {int(y.max())} times in {units} units: at most once a unit")
    return a, y.astype(np.int64)


def chao_variance(f1: float, f2: float, units: int) -> float:
    """Var of the undetected count f0 (Chao 1987, incidence form, f2 > 0), in faces^2."""
    k = (units - 1) / units
    r = f1 / f2
    return f2 * (0.5 * k * r ** 2 + k ** 2 * r ** 3 + 0.25 * k ** 2 * r ** 4)


def estimate(areas_cm2: np.ndarray, counts: np.ndarray, units: int) -> CoverageEstimate:
    """The area-weighted incidence estimate of the module docstring: face areas [cm2]
    (F,), incidence counts (F,) (each in [0, units]), `units` T sampling units."""
    a, y = _check(areas_cm2, counts, units)
    witnessed = float(a[y > 0].sum())
    single, double = y == 1, y == 2
    q1, q2 = float(a[single].sum()), float(a[double].sum())
    f1, f2 = int(single.sum()), int(double.sum())
    incidence = float(a @ y)
    t = units
    if incidence == 0.0:
        coverage = 0.0
    elif q2 > 0.0:
        coverage = 1.0 - (q1 / incidence) * ((t - 1) * q1 / ((t - 1) * q1 + 2.0 * q2))
    else:  # Chao & Jost 2012 with f2 = 0: the (f1 - 1) form has no area analogue; all singletons say 0
        coverage = 1.0 - q1 / incidence
    if q1 > 0.0 and q2 <= 0.0:
        return CoverageEstimate(t, witnessed, q1, q2, f1, f2, incidence, coverage, None, None, None)
    undetected = (t - 1) / t * q1 * q1 / (2.0 * q2) if q1 > 0.0 else 0.0
    interval = None
    if undetected > 0.0:
        mean_area = q1 / f1
        variance = chao_variance(f1, f2, t) * mean_area ** 2
        spread = math.exp(Z95 * math.sqrt(math.log(1.0 + variance / undetected ** 2)))
        interval = (witnessed + undetected / spread, witnessed + undetected * spread)
    else:
        interval = (witnessed, witnessed)
    return CoverageEstimate(t, witnessed, q1, q2, f1, f2, incidence, coverage, undetected, witnessed + undetected,
                            interval)


@dataclass(frozen=True)
class DiscoveryExtrapolation:
    """The RRT run's discovery rate and where it leads, areas [cm2]: `units` N
    configurations, `witnessed` A(N); `prefixes` the counts n <= N with their
    Good-Turing `rates` Q1(n) / n [cm2 per configuration]; `exponent` alpha of the
    power law fitted to them all (log-log least squares), `latest_exponent` that of
    [N/2, N] alone, and `exponent_range`, the least and greatest alpha of the fits on
    the windows [N/8, N], [N/4, N] and [N/2, N].

    A(kN) = A(N) + r(N) N (k^(1 - alpha) - 1) / (1 - alpha) with the whole fit's
    alpha: measured against runs 8 times longer it predicts their area within -5 to
    -0.5 % (docs/guides/convergence.md). The asymptote A(N) + r(N) N / (alpha - 1) exists
    where alpha > 1 and takes the latest alpha: the decay steepens as a run grows (its
    alpha rises from about 1 at 10,000 configurations to 1.4-1.8 at 80,000), so the
    longest window's alpha, right for the next few doublings, is too shallow for the
    tail. Its interval spans the asymptotes of `exponent_range` (no upper end where the
    range reaches alpha <= 1: the run is still finding tissue too fast to bound)."""

    units: int
    witnessed: float
    prefixes: tuple[int, ...]
    rates: tuple[float, ...]
    exponent: float
    latest_exponent: float
    exponent_range: tuple[float, float]

    @property
    def rate(self) -> float:
        """r(N) [cm2 per configuration]."""
        return self.rates[-1]

    def at(self, units: float, exponent: float | None = None) -> float:
        """The predicted witnessed area [cm2] at `units` >= N configurations."""
        k = float(units) / self.units
        if k < 1.0:
            raise ParameterError(f"extrapolation to {units:g} units is not allowed: at least the run's {self.units}")
        a = self.exponent if exponent is None else exponent
        grow = math.log(k) if abs(1.0 - a) < 1e-9 else (k ** (1.0 - a) - 1.0) / (1.0 - a)
        return self.witnessed + self.rate * self.units * grow

    def _asymptote(self, exponent: float) -> float | None:
        return self.witnessed + self.rate * self.units / (exponent - 1.0) if exponent > 1.0 else None

    @property
    def asymptote(self) -> float | None:
        return self._asymptote(self.latest_exponent)

    @property
    def interval(self) -> tuple[float, float | None] | None:
        """(low, high) of the asymptote; high None where the range reaches alpha <= 1."""
        low_a, high_a = self.exponent_range
        low = self._asymptote(high_a)
        return None if low is None else (low, self._asymptote(low_a))

    @property
    def undetected(self) -> float | None:
        """The area not yet found: asymptote - witnessed (None where unbounded)."""
        return None if self.asymptote is None else self.asymptote - self.witnessed

    def as_dict(self) -> dict:
        r = (lambda v: None if v is None else round(float(v), 6))  # noqa: E731
        interval = self.interval
        return {"discovery_rate_cm2_per_config": r(self.rate), "decay_exponent": r(self.exponent),
                "latest_decay_exponent": r(self.latest_exponent),
                "decay_exponent_range": [r(v) for v in self.exponent_range],
                **{f"at_{k}x_cm2": r(self.at(k * self.units)) for k in (2, 4, 8)},
                "asymptote_cm2": r(self.asymptote), "undetected_cm2": r(self.undetected),
                "asymptote_interval_cm2": None if interval is None else [r(v) for v in interval]}


def _slope(units: list[int], rates: list[float]) -> float:
    return -float(np.polyfit(np.log(units), np.log(rates), 1)[0])


def discovery_extrapolation(areas_cm2: np.ndarray, counts_at: dict[int, np.ndarray]) -> DiscoveryExtrapolation | None:
    """The discovery-rate extrapolation of the module docstring from the incidence counts
    (F,) of the same run at several counts (`counts_at`: n -> counts over its first n
    configurations; the largest is the run). None where fewer than two counts have
    singletons (nothing to fit)."""
    units = sorted(counts_at)
    a = np.asarray(areas_cm2, dtype=np.float64)
    rates = []
    for n in units:
        _check(a, counts_at[n], n)
        rates.append(float(a[np.asarray(counts_at[n]) == 1].sum()) / n)
    top = units[-1]
    keep = [i for i, n in enumerate(units) if n >= top // 8 and rates[i] > 0.0]
    units, rates = [units[i] for i in keep], [rates[i] for i in keep]
    if len(units) < 2 or units[-1] != top:
        return None
    windows = [_slope(units[i:], rates[i:]) for i in range(len(units) - 1)]
    witnessed = float(a[np.asarray(counts_at[top]) > 0].sum())
    return DiscoveryExtrapolation(top, witnessed, tuple(units), tuple(rates), windows[0], windows[-1],
                                  (min(windows), max(windows)))


def estimate_record(areas_cm2: np.ndarray, counts_at: dict[int, np.ndarray]) -> dict:
    """The `estimate` entry of a run record: the incidence estimate of the run (the
    largest count of `counts_at`) under `iid`, and the discovery-rate extrapolation
    from its prefixes under `extrapolation` (None where it cannot be fitted)."""
    top = max(counts_at)
    iid = estimate(areas_cm2, counts_at[top], top)
    record = iid.as_dict()
    head = {k: record.pop(k) for k in ("units", "witnessed_cm2", "singletons_cm2", "doubletons_cm2",
                                       "singleton_faces", "doubleton_faces", "sample_coverage")}
    at_8x = iid.extrapolate(8 * top)
    record["at_8x_cm2"] = None if at_8x is None else round(at_8x, 6)
    extrapolation = discovery_extrapolation(areas_cm2, counts_at)
    return {**head, "iid": record, "extrapolation": None if extrapolation is None else extrapolation.as_dict()}
