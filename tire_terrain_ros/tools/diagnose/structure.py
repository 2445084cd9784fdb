"""What is left: structure in a held-out residual, tested against every factor, corrected for multiple tests.

For each predicted component and each factor the data can be split by, the
statistic is the share of the residual's variance that the factor's bins
explain (eta squared), and its p-value comes from permuting the rows (for a
time series, contiguous blocks, so that slow noise is not mistaken for
structure). Factors: slip, load, sinkage, speed, test day, run order (trial
index or time), the held-out unit (never a component's own measured value,
whose noise the residual carries with the opposite sign); for time series also the contact transient
and frequency bands (band shares of the residual's power against a white
residual). Two more tests per component: a bias (mean residual, t test over the
held-out units' means) and, where repeats give the noise, the level (held-out mean
square against the repeats' variance, F test, inflated by the fit's own
parameter count). Holm's correction runs over the whole family, so "nothing
significant is left" holds at the family-wise level ALPHA.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from ..ident.noise import SLIP_RESOLUTION, SPEED_RESOLUTION
from ..ident.resample import holm, permutation_pvalue, two_sided_t_pvalue, unit_sums
from .forward import SLIP_ANGLE_RESOLUTION_DEG, ForwardModel
from ..ident.units import Labels
from .samples import QUANTITIES, Measured

Array = NDArray[np.float64]

ALPHA = 0.05
PERMUTATIONS = 4999
#: Contiguous blocks a time series is permuted in.
SERIES_BLOCKS = 48
FREQUENCY_BANDS = 5
#: Contact transient length in contact-patch transits.
TRANSIENT_PATCHES = 2.0


@dataclass(frozen=True)
class Factor:
    """A way to split the rows: a bin index per row (-1: not in any bin) and the bins' names."""

    name: str
    bins: NDArray[np.int64]
    names: tuple[str, ...]


@dataclass(frozen=True)
class Bin:
    """One bin of a factor: rows, mean residual and RMS in the component's unit, share of its squared error."""

    label: str
    n: int
    mean: float
    rms: float
    share: float


@dataclass
class Finding:
    """One test: a component's residual against a factor (or its bias, or its level)."""

    component: str
    factor: str
    statistic: float
    p_value: float
    bins: list[Bin] = field(default_factory=list)
    p_holm: float = math.nan
    detail: str = ""

    @property
    def significant(self) -> bool:
        return bool(self.p_holm <= ALPHA)

    @property
    def where(self) -> str:
        """The bin with the largest mean residual, in words."""
        if self.detail:
            return self.detail
        if not self.bins:
            return ""
        top = max(self.bins, key=lambda b: abs(b.mean))
        unit = QUANTITIES[self.component][1]
        return (f"{self.factor} {top.label}: mean residual {top.mean:+.3g} {unit} over {top.n} rows "
                f"({100 * top.share:.0f} % of the squared error)")


@dataclass
class Structure:
    """All findings on one residual, and the factors the data could not provide."""

    findings: list[Finding]
    missing: list[str]

    @property
    def significant(self) -> list[Finding]:
        return sorted((f for f in self.findings if f.significant), key=lambda f: f.p_holm)

    def of(self, component: str, factor: str) -> Finding | None:
        return next((f for f in self.findings if f.component == component and f.factor == factor), None)


def _levels_or_bins(values: Array, name: str, unit: str, scale: float = 1.0, max_bins: int = 5,
                    levels_label: str | None = None) -> Factor | None:
    ok = np.isfinite(values)
    n = int(ok.sum())
    if n < 6 or np.ptp(values[ok]) <= 0:
        return None
    distinct = np.unique(np.round(values[ok], 6))
    bins = np.full(values.shape, -1, dtype=np.int64)
    if distinct.size <= n / 2.0:  # few levels (commanded conditions): one bin each
        key = np.round(values, 6)
        for k, v in enumerate(distinct):
            bins[ok & (key == v)] = k
        return Factor(name, bins, tuple(f"{levels_label + ' ' if levels_label else ''}{v * scale:.3g}{unit}"
                                        for v in distinct))
    count = int(min(max_bins, max(3, n // 5)))
    edges = np.quantile(values[ok], np.linspace(0.0, 1.0, count + 1))
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, count - 1)
    bins[ok] = idx[ok]
    return Factor(name, bins, tuple(f"{edges[k] * scale:.3g}-{edges[k + 1] * scale:.3g}{unit}" for k in range(count)))


def _categories(labels: Labels, name: str) -> Factor | None:
    names = list(dict.fromkeys(str(v) for v in labels))
    if len(names) < 2:
        return None
    lookup = {v: i for i, v in enumerate(names)}
    return Factor(name, np.array([lookup[str(v)] for v in labels], dtype=np.int64), tuple(names))


def _transients(data: Measured) -> Factor:
    k = data.series
    contact = k.height_m < data.radius_m
    t = k.time_s
    start_of, end_of = np.full(t.shape, np.nan), np.full(t.shape, np.nan)
    i = 0
    while i < len(t):
        if not contact[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(t) and contact[j + 1]:
            j += 1
        start_of[i:j + 1], end_of[i:j + 1] = t[i], t[j]
        i = j + 1
    depth = np.clip(data.radius_m - k.height_m, 0.0, data.radius_m)
    patch = 2.0 * np.sqrt(np.maximum(2.0 * data.radius_m * depth - depth ** 2, 0.0))
    speed = np.maximum(np.abs(k.vx_m_s), 1e-3 * data.radius_m)
    span = TRANSIENT_PATCHES * max(float(np.median(patch[contact])) if contact.any() else 0.0,
                                   0.05 * data.radius_m) / float(np.median(speed))
    entry = contact & (t - start_of < span)
    exit_ = contact & (end_of - t < span) & ~entry
    bins = np.where(~contact, 0, np.where(entry, 1, np.where(exit_, 3, 2))).astype(np.int64)
    return Factor("transient", bins, ("airborne", "contact entry", "steady contact", "contact exit"))


def factors(data: Measured, unit_name: str, units: Labels) -> tuple[list[Factor], list[str]]:
    """Every factor the data can be split by, and the required ones they lack (with why)."""
    out: list[Factor | None] = [
        _levels_or_bins(np.round(data.slip_index / SLIP_RESOLUTION) * SLIP_RESOLUTION, "slip", "",
                        levels_label="i ="),
        _levels_or_bins(data.values["load"], "load", " N"),
        _levels_or_bins(data.values["sinkage"], "sinkage", " mm", 1e3),
    ]
    if data.yawed:
        step = SLIP_ANGLE_RESOLUTION_DEG
        out.append(_levels_or_bins(np.round(np.degrees(data.slip_angle_rad) / step) * step, "slip angle", " deg"))
    missing = []
    speed = data.speed_m_s
    ok = np.isfinite(speed) & (speed > 0)
    if ok.any() and speed[ok].max() >= 1.5 * speed[ok].min():
        with np.errstate(divide="ignore", invalid="ignore"):  # commanded speeds to 5 %
            rounded = np.where(ok, np.exp(np.round(np.log(np.where(ok, speed, 1.0)) / SPEED_RESOLUTION)
                                          * SPEED_RESOLUTION), np.nan)
        out.append(_levels_or_bins(rounded, "speed", " m/s"))
    if data.kind == "series":
        out.append(_levels_or_bins(data.series.time_s, "run order (time)", " s", max_bins=8))
        out.append(_transients(data))
        missing.append("test day: a single run has one")
    else:
        day = next((data.labels[c] for c in ("test_date", "group") if c in data.labels), None)
        day_factor = _categories(day, "test day") if day is not None else None
        if day_factor is None:
            missing.append("test day: the data carry no test_date column with 2 or more days")
        out.append(day_factor)
        order = _levels_or_bins(data.run_order, "run order", "", max_bins=5)
        if order is None:
            missing.append("run order: fewer than 6 rows")
        out.append(order)
        if unit_name not in ("test_date", "k-fold rows"):
            out.append(_categories(units, f"held-out unit ({unit_name})"))
    return [f for f in out if f is not None], missing


def _bins(factor: Factor, r: Array) -> list[Bin]:
    total = float(np.sum(r ** 2))
    out = []
    for k, label in enumerate(factor.names):
        sel = factor.bins == k
        if sel.any():
            out.append(Bin(label, int(sel.sum()), float(r[sel].mean()), float(np.sqrt(np.mean(r[sel] ** 2))),
                           float(np.sum(r[sel] ** 2)) / total if total > 0 else 0.0))
    return out


def band_shares(time_s: Array, residual: Array, bands: int = FREQUENCY_BANDS) -> tuple[list[str], Array]:
    """Band labels and the share of the residual's power per band ((draws, bands) for a (draws, n) residual).

    The residual is put on a uniform grid; the lowest band starts at 0 Hz, so a constant or slow error
    shows there.
    """
    dt = float(np.median(np.diff(time_s)))
    grid = np.arange(time_s[0], time_s[-1], dt)
    hi = np.clip(np.searchsorted(time_s, grid, side="right"), 1, time_s.size - 1)
    lo = hi - 1
    w = np.clip((grid - time_s[lo]) / np.maximum(time_s[hi] - time_s[lo], 1e-300), 0.0, 1.0)
    y = np.atleast_2d(residual)
    y = y[:, lo] * (1.0 - w) + y[:, hi] * w  # linear interpolation of every row at once
    power = np.abs(np.fft.rfft(y, axis=1)) ** 2
    power[:, 1:] *= 2.0
    freq = np.fft.rfftfreq(grid.size, dt)
    nyquist = 0.5 / dt
    f1 = 4.0 / max(grid[-1] - grid[0], dt)
    edges = np.concatenate([[0.0], np.geomspace(f1, nyquist, bands)])
    edges[-1] = nyquist * (1 + 1e-9)
    total = np.maximum(power.sum(axis=1), 1e-300)
    shares = np.stack([power[:, (freq >= edges[k]) & (freq < edges[k + 1])].sum(axis=1) / total
                       for k in range(bands)], axis=1)
    labels = [f"{edges[k]:.2g}-{min(edges[k + 1], nyquist):.2g} Hz" for k in range(bands)]
    return labels, shares


def structure(model: ForwardModel, residual: Array, unit_name: str, n_params: int, seed: int = 0,
              draws: int = PERMUTATIONS) -> Structure:
    """Test a held-out (weighted) residual vector for structure, per component, against every factor.

    Args:
        model: the forward model (layout, noise, data).
        residual: weighted held-out residual vector.
        unit_name: name of the held-out unit.
        n_params: parameters fitted (for the level test's inflation).
        seed: seed of the permutations.
        draws: permutations per test.
    """
    data = model.data
    facs, missing = factors(data, unit_name, model.units)
    series = data.kind == "series"
    blocks = SERIES_BLOCKS if series else None
    findings: list[Finding] = []
    per = model.by_component(residual)
    n_train = max(1.0, model.n_res * (1.0 - 1.0 / max(len(model.unit_names), 2)))
    for i, q in enumerate(model.components):
        f = QUANTITIES[q][2]
        r_all = per[q] * f
        rows = np.flatnonzero(np.isfinite(r_all))
        r = r_all[rows]
        for j, fac in enumerate(facs):
            if fac.name == q:  # a residual against its own measured value shows the noise (regression to the mean)
                continue
            bins = fac.bins[rows]
            keep = bins >= 0
            if keep.sum() < 6 or len(set(bins[keep].tolist())) < 2:
                continue
            stat, p = permutation_pvalue(r[keep], bins[keep], draws, seed + 101 * i + j, blocks)
            sub = Factor(fac.name, bins[keep], fac.names)
            findings.append(Finding(q, fac.name, stat, p, _bins(sub, r[keep])))
        units = rows if model.stat_rows else model.unit_index[rows]
        counts = np.bincount(units, minlength=model.n_stat)
        means = unit_sums(r, units, model.n_stat)[counts > 0] / counts[counts > 0]
        p_bias = two_sided_t_pvalue(means)
        findings.append(Finding(q, "bias", float(r.mean()), p_bias,
                                detail=f"bias: mean residual {r.mean():+.3g} {QUANTITIES[q][1]}"))
        spread = model.noise[q]
        if spread.source.startswith("repeats") and spread.dof >= 3:
            inflation = 1.0 + n_params / n_train
            if q == "sinkage" and model.profiled_zero:  # each unit's own zero took one degree of freedom
                inflation *= max(r.size - len(set(model.unit_index[rows].tolist())), 1) / r.size
            ratio = float(np.mean((r / (spread.sd * f)) ** 2)) / inflation
            p_level = float(stats.f.sf(ratio, r.size, spread.dof))
            findings.append(Finding(q, "level", ratio, p_level, detail=(
                f"level: held-out RMS {math.sqrt(np.mean(r ** 2)):.3g} {QUANTITIES[q][1]} against repeat noise "
                f"{spread.sd * f:.3g} {QUANTITIES[q][1]} ({spread.dof} dof)")))
        if series and r.size >= 32:
            t = data.series.time_s[rows]
            labels, shares = band_shares(t, r)
            perm = np.argsort(np.random.default_rng(seed + 7 * i).random((min(draws, 999), r.size)), axis=1)
            _, null = band_shares(t, r[perm])
            for b, label in enumerate(labels):
                p = float((1 + np.sum(null[:, b] >= shares[0, b] - 1e-12)) / (null.shape[0] + 1))
                findings.append(Finding(q, "frequency", float(shares[0, b]), p, detail=(
                    f"frequency {label}: {100 * shares[0, b]:.0f} % of the residual power "
                    f"(white: {100 * float(np.median(null[:, b])):.0f} %)")))
    for fnd, p in zip(findings, holm([f.p_value for f in findings])):
        fnd.p_holm = p
    return Structure(findings, missing)
