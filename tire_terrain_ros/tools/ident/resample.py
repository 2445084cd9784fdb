"""Resampling statistics over held-out units: bootstrap intervals, paired and permutation tests, Holm.

Held-out residuals of rows in one unit (a test day, a trial, a time block) are
not independent, so every interval and test here resamples units, not rows:

- :func:`bootstrap_index`: units drawn with replacement, for percentile intervals;
- :func:`paired_t_pvalue`: the one-sided paired t test of "model B is no better
  than model A" on per-unit differences (it has power with few units, where the
  randomisation test cannot go below 1 / 2^units);
- :func:`sign_flip_pvalue`: the paired randomisation test of the same hypothesis
  (exact by enumeration up to 16 units), which asks that most units agree;
- :func:`permutation_pvalue`: structure of a residual against a factor (the
  share of its variance that the factor's bins explain, eta squared), with rows,
  or contiguous blocks of a time series, permuted;
- :func:`holm`: Holm's step-down correction for a family of tests (controls the
  family-wise error rate without assuming independence).
"""
from __future__ import annotations

import itertools
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

Array = NDArray[np.float64]

#: Up to this many units the sign-flip test enumerates all 2^n sign patterns.
EXACT_UNITS = 16


def unit_index(labels: ArrayLike) -> tuple[NDArray[np.int64], list[str]]:
    """Integer unit per row (order of first appearance) and the unit names."""
    names = list(dict.fromkeys(str(v) for v in np.asarray(labels)))
    lookup = {n: i for i, n in enumerate(names)}
    return np.array([lookup[str(v)] for v in np.asarray(labels)], dtype=np.int64), names


def unit_sums(values: ArrayLike, units: NDArray[np.int64], n_units: int | None = None) -> Array:
    """Sum of ``values`` per unit (nan values count as 0)."""
    v = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)
    return np.bincount(units, weights=v, minlength=n_units or (int(units.max()) + 1 if units.size else 0))


def bootstrap_index(n_units: int, draws: int, seed: int) -> NDArray[np.int64]:
    """(draws, n_units) units drawn with replacement."""
    return np.random.default_rng(seed).integers(0, n_units, size=(draws, n_units))


def percentile_interval(samples: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """Central percentile interval of bootstrap samples (nan samples ignored)."""
    s = np.asarray(samples, dtype=float)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return math.nan, math.nan
    a = 0.5 * (1.0 - level)
    lo, hi = np.quantile(s, [a, 1.0 - a])
    return float(lo), float(hi)


def sign_flip_pvalue(diff: ArrayLike, draws: int = 20000, seed: int = 0) -> float:
    """One-sided p-value of mean(diff) > 0 under random signs (paired randomisation test).

    ``diff`` holds one value per unit, e.g. the baseline's held-out squared error minus
    a candidate's. Exact for up to :data:`EXACT_UNITS` units, else Monte Carlo with the
    observed pattern counted (p >= 1 / (draws + 1)).
    """
    d = np.asarray(diff, dtype=float)
    d = d[np.isfinite(d) & (d != 0.0)]
    if d.size == 0:
        return 1.0
    observed = float(d.sum())
    tol = 1e-12 * float(np.abs(d).sum())
    if d.size <= EXACT_UNITS:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=d.size)))
        return float(np.mean(signs @ d >= observed - tol))
    rng = np.random.default_rng(seed)
    signs = rng.choice((1.0, -1.0), size=(draws, d.size))
    return float((1 + np.sum(signs @ d >= observed - tol)) / (draws + 1))


def paired_t_pvalue(diff: ArrayLike) -> float:
    """One-sided p-value of mean(diff) > 0 from Student's t over the units (1 where undefined)."""
    d = np.asarray(diff, dtype=float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return 1.0
    sd = float(np.std(d, ddof=1))
    mean = float(np.mean(d))
    if sd <= 1e-15 * max(abs(mean), 1e-300):
        return 0.0 if mean > 0 else 1.0
    return float(stats.t.sf(mean / (sd / math.sqrt(d.size)), d.size - 1))


def two_sided_t_pvalue(values: ArrayLike) -> float:
    """Two-sided p-value of mean(values) != 0 from Student's t (1 where undefined)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return 1.0
    return float(min(1.0, 2.0 * min(paired_t_pvalue(v), paired_t_pvalue(-v))))


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm-adjusted p-values (same order as given); reject where adjusted p <= alpha."""
    p = np.asarray(pvalues, dtype=float)
    m = p.size
    if m == 0:
        return []
    order = np.argsort(p, kind="stable")
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def eta_squared(residual: Array, labels: NDArray[np.int64], n_labels: int) -> Array:
    """Share of the residual's variance explained by its label means; ``residual`` may be (draws, n)."""
    r = np.atleast_2d(residual)
    n = r.shape[1]
    onehot = np.zeros((n, n_labels))
    onehot[np.arange(n), labels] = 1.0
    counts = onehot.sum(axis=0)
    sums = r @ onehot
    total = r.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        between = np.sum(np.where(counts > 0, sums ** 2 / np.maximum(counts, 1.0), 0.0), axis=1) - total ** 2 / n
        ss = np.sum(r ** 2, axis=1) - total ** 2 / n
        out = np.where(ss > 0, between / ss, 0.0)
    return out if np.ndim(residual) > 1 else out[:1]


def block_permutations(n: int, draws: int, seed: int, blocks: int | None = None,
                       strata: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """(draws, n) row orders: rows permuted (within ``strata`` if given), or ``blocks`` contiguous blocks
    permuted as wholes."""
    rng = np.random.default_rng(seed)
    if strata is not None:  # sorting by (stratum, random key) permutes within each stratum
        keys = rng.random((draws, n)) + np.asarray(strata, dtype=float)[None, :] * 2.0
        within = np.argsort(keys, axis=1)
        slots = np.argsort(np.asarray(strata), kind="stable")
        out = np.empty_like(within)
        out[:, slots] = within
        return out
    if blocks is None or blocks >= n:
        return np.argsort(rng.random((draws, n)), axis=1)
    edges = np.linspace(0, n, blocks + 1).astype(int)
    pieces = [np.arange(edges[b], edges[b + 1]) for b in range(blocks)]
    order = np.argsort(rng.random((draws, blocks)), axis=1)
    return np.array([np.concatenate([pieces[b] for b in row]) for row in order])


def permutation_pvalue(residual: ArrayLike, labels: NDArray[np.int64], draws: int = 4999, seed: int = 0,
                       blocks: int | None = None, strata: NDArray[np.int64] | None = None) -> tuple[float, float]:
    """(eta squared, p-value) of the residual's structure over ``labels`` against permuted rows (or blocks,
    or rows within ``strata``: then only what the labels add beyond the strata counts)."""
    r = np.asarray(residual, dtype=float)
    n_labels = int(labels.max()) + 1 if labels.size else 0
    if r.size < 3 or n_labels < 2:
        return 0.0, 1.0
    observed = float(eta_squared(r, labels, n_labels)[0])
    perm = block_permutations(r.size, draws, seed, blocks, strata)
    null = eta_squared(r[perm], labels, n_labels)
    return observed, float((1 + np.sum(null >= observed - 1e-12)) / (draws + 1))
