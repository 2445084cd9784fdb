"""Where a residual lives: its squared error split by operating regime.

Factors: slip bins (of the bounded slip index i, see :func:`slip_index`),
deflection and load terciles, speed terciles, data groups, passes; for time series also contact transients (entry / steady contact /
exit / airborne), time windows, travelled distance and frequency bands (share
of the residual's power per band of its spectrum). For each region: its share
of the samples, its share of the squared error, and their ratio (enrichment);
the regions where the error concentrates are those with the largest excess
share.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numpy.typing import NDArray

from .measured import COMPONENTS, Measured

Array = NDArray[np.float64]

#: Bins of the slip index i = (rim - carriage) / max(rim, carriage) in [-1, 1) (-1 = locked).
SLIP_BINS = ((-1.0, -0.3, "strong braking -1 < i < -0.3"), (-0.3, -0.05, "braking -0.3 <= i < -0.05"),
             (-0.05, 0.05, "near free rolling |i| < 0.05"), (0.05, 0.3, "driving 0.05 <= i < 0.3"),
             (0.3, math.inf, "strong driving i >= 0.3"))
#: A region is named as a concentration when it holds at least this share of the squared error ...
MIN_SHARE = 0.15
#: ... and at least this many times its share of the samples.
MIN_ENRICHMENT = 1.3
TIME_WINDOWS = 8
FREQUENCY_BANDS = 5
#: Length of a contact transient in contact-patch transits.
TRANSIENT_PATCHES = 2.0


@dataclass(frozen=True)
class Region:
    """A set of samples sharing an operating regime."""

    factor: str
    label: str
    mask: NDArray[np.bool_]


@dataclass(frozen=True)
class Share:
    """A region's share of the samples and of the squared (weighted) residual.

    ``rms`` is in the component's unit (all components: weighted, dimensionless).
    """

    factor: str
    label: str
    component: str
    n: int
    sample_share: float
    error_share: float
    rms: float

    @property
    def enrichment(self) -> float:
        return self.error_share / self.sample_share if self.sample_share > 0 else math.inf

    @property
    def excess(self) -> float:
        return self.error_share - self.sample_share


@dataclass(frozen=True)
class Decomposition:
    """Shares of every region per component ('all' = weighted, every component), and the hot spots."""

    shares: tuple[Share, ...]
    hot: tuple[Share, ...]
    total_sse: float

    def of(self, factor: str, component: str = "all") -> list[Share]:
        return [s for s in self.shares if s.factor == factor and s.component == component]


def slip_index(slip: Array) -> Array:
    """Thesis slip s -> bounded index i = (rim - carriage)/max(rim, carriage): s if s >= 0, s/(1 - s) braking."""
    s = np.asarray(slip, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isneginf(s), -1.0, np.where(s >= 0, s, s / (1.0 - s)))


def _terciles(values: Array, name: str, unit: str, scale: float = 1.0, fmt: str = ".3g") -> list[Region]:
    ok = np.isfinite(values)
    if ok.sum() < 6 or np.ptp(values[ok]) <= 0:
        return []
    edges = np.quantile(values[ok], [0.0, 1 / 3, 2 / 3, 1.0])
    out = []
    for k, tag in enumerate(("low", "mid", "high")):
        lo, hi = edges[k], edges[k + 1]
        mask = ok & (values >= lo) & ((values <= hi) if k == 2 else (values < hi))
        out.append(Region(name, f"{tag} {name} {lo * scale:{fmt}}-{hi * scale:{fmt}} {unit}".rstrip(), mask))
    return out


def _transients(data: Measured) -> list[Region]:
    k = data.series
    contact = k.height_m < data.radius_m
    t = k.time_s
    start_of = np.full(t.shape, np.nan)
    end_of = np.full(t.shape, np.nan)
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
    span = TRANSIENT_PATCHES * np.maximum(np.median(patch[contact]) if contact.any() else 0.0, 0.05 * data.radius_m) \
        / np.median(speed)
    entry = contact & (t - start_of < span)
    exit_ = contact & (end_of - t < span) & ~entry
    return [Region("transient", "airborne (no contact)", ~contact), Region("transient", "contact entry", entry),
            Region("transient", "steady contact", contact & ~entry & ~exit_),
            Region("transient", "contact exit", exit_)]


def regions(data: Measured) -> list[Region]:
    """Every region of every factor the data can be split by."""
    out: list[Region] = []
    locked = np.isneginf(data.slip)
    index = slip_index(data.slip)
    if locked.any():
        out.append(Region("slip", "locked wheel", locked))
    for lo, hi, label in SLIP_BINS:
        out.append(Region("slip", label, ~locked & np.isfinite(index) & (index > lo if lo == -1.0 else index >= lo)
                          & (index < hi)))
    out += _terciles(data.deflection_m, "deflection", "mm", 1e3)
    out += _terciles(data.observed["fz"], "load", "N")
    speed = data.speed_m_s
    ok = np.isfinite(speed) & (speed > 0)
    if ok.any() and speed[ok].max() >= 1.5 * speed[ok].min():
        out += _terciles(speed, "speed", "m/s")
    if data.kind == "steady":
        out += [Region("group", str(g), data.group == g) for g in data.groups]
        if data.has_passes:
            out += [Region("pass", f"pass {p}", data.pass_index == p) for p in sorted(set(data.pass_index.tolist()))]
    else:
        out += _transients(data)
        t = data.series.time_s
        edges = np.linspace(t[0], t[-1], TIME_WINDOWS + 1)
        for k in range(TIME_WINDOWS):
            mask = (t >= edges[k]) & ((t <= edges[k + 1]) if k == TIME_WINDOWS - 1 else (t < edges[k + 1]))
            out.append(Region("time", f"t {edges[k]:.1f}-{edges[k + 1]:.1f} s", mask))
        x = data.series.x_m
        edges = np.linspace(x.min(), x.max(), TIME_WINDOWS + 1)
        for k in range(TIME_WINDOWS):
            mask = (x >= edges[k]) & ((x <= edges[k + 1]) if k == TIME_WINDOWS - 1 else (x < edges[k + 1]))
            out.append(Region("distance", f"x {edges[k]:.2f}-{edges[k + 1]:.2f} m", mask))
    return [r for r in out if r.mask.any()]


def _shares(regs: list[Region], sq: Mapping[str, Array], raw: Mapping[str, Array]) -> list[Share]:
    out = []
    comps = list(sq)
    total_all = sum(float(np.nansum(sq[c])) for c in comps)
    n_all = sum(int(np.isfinite(sq[c]).sum()) for c in comps)
    for r in regs:
        n_r = sum(int(np.isfinite(sq[c][r.mask]).sum()) for c in comps)
        e_r = sum(float(np.nansum(sq[c][r.mask])) for c in comps)
        if n_r:
            out.append(Share(r.factor, r.label, "all", n_r, n_r / n_all, e_r / total_all if total_all > 0 else 0.0,
                             math.sqrt(e_r / n_r)))
        for c in comps:
            ok = np.isfinite(sq[c]) & r.mask
            total = float(np.nansum(sq[c]))
            if ok.any():
                out.append(Share(r.factor, r.label, c, int(ok.sum()), ok.sum() / np.isfinite(sq[c]).sum(),
                                 float(sq[c][ok].sum()) / total if total > 0 else 0.0,
                                 float(np.sqrt(np.mean(raw[c][ok] ** 2)))))
    return out


def band_shares(time_s: Array, residual: Array, bands: int = FREQUENCY_BANDS) -> list[tuple[str, float, float]]:
    """(label, share of the residual power, share white noise would have) per frequency band.

    The residual is put on a uniform grid (linear interpolation); the lowest
    band starts at 0 Hz, so a constant or slow error shows there.
    """
    ok = np.isfinite(residual)
    t, y = time_s[ok], residual[ok]
    if t.size < 16:
        return []
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], dt)
    y = np.interp(grid, t, y)
    power = np.abs(np.fft.rfft(y)) ** 2
    power[1:] *= 2.0
    freq = np.fft.rfftfreq(grid.size, dt)
    nyquist = 0.5 / dt
    f1 = 4.0 / max(grid[-1] - grid[0], dt)
    edges = np.concatenate([[0.0], np.geomspace(f1, nyquist, bands)])
    edges[-1] = nyquist * (1 + 1e-9)
    total = float(power.sum())
    out = []
    for k in range(bands):
        sel = (freq >= edges[k]) & (freq < edges[k + 1])
        out.append((f"{edges[k]:.2g}-{min(edges[k + 1], nyquist):.2g} Hz", float(power[sel].sum()) / total
                    if total > 0 else 0.0, (min(edges[k + 1], nyquist) - edges[k]) / nyquist))
    return out


def decompose(data: Measured, weighted: Mapping[str, Array], raw: Mapping[str, Array] | None = None
              ) -> Decomposition:
    """Split the residual by regime.

    Args:
        data: the samples (regions come from them).
        weighted: component -> residual / sigma per row (nan where not measured).
        raw: component -> residual in its unit (default: ``weighted``).

    Returns:
        Shares of every region, and the hot spots: regions (component 'all')
        holding >= :data:`MIN_SHARE` of the squared error and >=
        :data:`MIN_ENRICHMENT` times their sample share, largest excess first.
    """
    raw = raw if raw is not None else weighted
    sq = {c: np.asarray(weighted[c], dtype=float) ** 2 for c in weighted if c in COMPONENTS}
    shares = _shares(regions(data), sq, {c: np.asarray(raw[c], dtype=float) for c in sq})
    if data.kind == "series":
        t = data.series.time_s
        for c in sq:
            for label, share, white in band_shares(t, np.asarray(weighted[c], dtype=float)):
                shares.append(Share("frequency", label, c, 0, white, share, math.nan))
        combined: dict[str, list[float]] = {}
        total = {c: float(np.nansum(sq[c])) for c in sq}
        grand = sum(total.values())
        for s in shares:
            if s.factor == "frequency":
                acc = combined.setdefault(s.label, [0.0, s.sample_share])
                acc[0] += s.error_share * total[s.component] / grand if grand > 0 else 0.0
        shares += [Share("frequency", label, "all", 0, white, share, math.nan)
                   for label, (share, white) in combined.items()]
    hot = sorted((s for s in shares if s.component == "all" and s.error_share >= MIN_SHARE
                  and s.enrichment >= MIN_ENRICHMENT and s.factor != "group"), key=lambda s: -s.excess)
    total_sse = sum(float(np.nansum(v)) for v in sq.values())
    return Decomposition(tuple(shares), tuple(hot), total_sse)
