"""Results over seeds: the mean with a 95 % t-interval, and paired differences between
two designs run on the same seeds (common random numbers), resolved or not.

Independent seeds give independent runs, so the mean area over n seeds has a Student
t-interval with n - 1 degrees of freedom. Two designs run on the same seeds and
anatomies are compared pair by pair: the same seed drives the same random stream, so
the two runs' noise is partly shared and cancels in their difference, which is what
makes a small gain measurable. A difference is resolved when its 95 % interval
excludes 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math

import numpy as np
from scipy import stats

from larynx_sim.models.errors import ParameterError


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float] | None:
    """(low, high) of the mean of `values` (None for fewer than two)."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return None
    half = float(stats.t.ppf(0.5 + level / 2.0, len(x) - 1)) * float(x.std(ddof=1)) / math.sqrt(len(x))
    return float(x.mean()) - half, float(x.mean()) + half


def mean_std_interval(values: Sequence[float]) -> dict:
    """{"mean", "std" (sample, 0 for one), "ci95": [low, high] or None, "n"}, rounded to 1e-6."""
    x = np.asarray(values, dtype=float)
    interval = t_interval(x)
    return {"mean": round(float(x.mean()), 6), "std": round(float(x.std(ddof=1)) if len(x) > 1 else 0.0, 6),
            "ci95": None if interval is None else [round(v, 6) for v in interval], "n": int(len(x))}


def paired_difference(candidate: Mapping, reference: Mapping) -> dict:
    """candidate - reference over the keys both have (a seed, or an (anatomy, fiber,
    seed)): {"mean", "std", "ci95", "n", "resolved"}; resolved: the interval excludes 0
    (False with fewer than two pairs: one pair cannot tell noise from a gain)."""
    keys = sorted(set(candidate) & set(reference), key=str)
    if not keys:
        raise ParameterError("no common seeds to pair: the designs must run on the same seeds and anatomies")
    record = mean_std_interval([candidate[k] - reference[k] for k in keys])
    ci = record["ci95"]
    record["resolved"] = ci is not None and (ci[0] > 0.0 or ci[1] < 0.0)
    return record


def verdict(difference: dict, unit: str = "cm2") -> str:
    """One line on a paired difference: resolved better, resolved worse, or not resolved."""
    ci = difference["ci95"]
    where = "" if ci is None else f" (95 % interval {ci[0]:+.3f} to {ci[1]:+.3f} {unit}, {difference['n']} pairs)"
    if not difference["resolved"]:
        return f"not resolved: {difference['mean']:+.3f} {unit}{where} is within the noise"
    word = "better" if difference["mean"] > 0 else "worse"
    return f"resolved: {word} by {abs(difference['mean']):.3f} {unit}{where}"
