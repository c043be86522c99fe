"""Aggregate statistics over runs, as Agarwal et al. recommend ("Deep RL at the Edge of the
Statistical Precipice", NeurIPS 2021): interquartile mean and the probability of improvement with
stratified bootstrap intervals (scipy's bootstrap resamples each world's runs on their own), and
performance profiles. Scores are per-run success rates in %.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

# percentile intervals: BCa is undefined when every run of a cell scores the same (often 100 %)
BOOTSTRAP_RESAMPLES = 5000
CONFIDENCE = 0.95


def iqm(scores: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % of the runs (scipy's 25 % trimmed mean)."""
    return float(_iqm(np.asarray(scores, dtype=float)))


def _iqm(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """IQM over ``axis`` (the bootstrap's resamples stacked in front)."""
    return stats.trim_mean(scores, 0.25, axis=axis)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) + P(X = Y) / 2 for a run of X against a run of Y (the Mann-Whitney U over n * m)."""
    return float(_improvement(np.asarray(x, dtype=float), np.asarray(y, dtype=float)))


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over the last axis of each (the bootstrap's resamples stacked in front)."""
    a, b = x[..., :, None], y[..., None, :]
    return np.mean((a > b) + 0.5 * (a == b), axis=(-2, -1))


Interval = tuple[float, float, float]  # point, 95 % low, 95 % high


def _interval(samples: Sequence[Sequence[float]], statistic, seed: int) -> Interval | None:
    """None where a stratum holds one run (a sweep's report while it is still training): it cannot be
    resampled (scipy refuses), and an interval holding it fixed would claim more than one run shows."""
    if any(len(s) < 2 for s in samples):
        return None
    point = float(statistic(*samples))
    if all(len(set(s)) <= 1 for s in samples):  # nothing to resample: the interval is the point
        return point, point, point
    result = stats.bootstrap(
        [np.asarray(s, dtype=float) for s in samples],
        statistic,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,  # the statistic takes every resample at once (``axis``): one call, not one a resample
        rng=np.random.default_rng(seed),
    )
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def iqm_interval(strata: Sequence[Sequence[float]], seed: int = 0) -> Interval | None:
    """IQM of all runs pooled, with a 95 % interval resampling each stratum (world) separately."""
    return _interval(strata, lambda *s, axis=-1: _iqm(np.concatenate(s, axis), axis), seed)


def improvement_interval(
    xs: Sequence[Sequence[float]], ys: Sequence[Sequence[float]], seed: int = 0
) -> Interval | None:
    """P(X > Y) averaged over strata (worlds), with a 95 % stratified bootstrap interval."""
    count = len(xs)

    def average(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        samples = tuple(np.moveaxis(sample, axis, -1) for sample in samples)
        return np.mean([_improvement(samples[i], samples[count + i]) for i in range(count)], axis=0)

    return _interval([*xs, *ys], average, seed)


def performance_profile(scores: Sequence[float], thresholds: np.ndarray) -> np.ndarray:
    """The fraction of runs scoring at least each threshold."""
    values = np.asarray(scores, dtype=float)[:, None]
    return np.mean(values >= np.asarray(thresholds)[None, :], axis=0)


def interval_text(interval: Interval | None, digits: int = 1) -> str:
    """``point [low, high]`` for the tables, ``-`` where there is no interval."""
    if interval is None:
        return "-"
    point, low, high = interval
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def mean_ci(values: list[float]) -> tuple[float, float | None]:
    """Mean and the half-width of its 95 % Student-t confidence interval (None for a single value)."""
    n = len(values)
    mean = float(np.mean(values))
    if n < 2:
        return mean, None
    return mean, float(stats.t.ppf(0.975, n - 1)) * float(np.std(values, ddof=1)) / math.sqrt(n)


def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test (ties dropped): a binomial test of the wins at one half."""
    if wins + losses == 0:
        return 1.0
    return float(stats.binomtest(wins, wins + losses, 0.5).pvalue)


# every arrangement of up to 10 + 10 seeds (184,756): an exact p-value, ties (SR 100 %) included,
# where the default normal approximation is poor for a handful of seeds
EXACT_PERMUTATIONS = stats.PermutationMethod(n_resamples=200_000)
