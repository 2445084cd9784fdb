"""Held-out scores per component, and the rule that names a candidate.

For every model the held-out residuals are compared with the baseline's, per
component (tractive force, load or sinkage, torque) in its own unit and as a
share of the mean load (forces) or of the mean measured sinkage, with 95 %
intervals from a bootstrap over held-out units. A candidate is **named** only if

1. it removes at least :data:`MIN_IMPROVEMENT` of the baseline's held-out
   squared error (noise-weighted, all components),
2. that gain is beyond noise, Holm-corrected over every candidate and pair
   tested (p <= :data:`ALPHA`), with most held-out units agreeing:

   - where the statistical unit is the row (the baseline's held-out residual shows
     no effect of the held-out unit), the paired sign-flip randomisation test of the
     per-row differences of squared error;
   - where it is a held-out unit (the baseline's held-out residual differs between
     them, as with a sinkage and force zero per test day), the one-sided t test of
     the per-unit log ratio of squared error (baseline over candidate, scale-free,
     so a unit with a large error does not dominate). The trials of a day are not
     independent draws: beside the day's level they share the error of the fold
     fit that predicts them (a shape over slip), so the day is the unit of the
     test. Most units must agree: in a steady table (4-6 test days, where the
     sign-flip p over days cannot go below 1/16 with 4 of them, nor below 0.05
     with 5 unless every day agrees) the candidate lowers the held-out squared
     error in more than half of the days (3 of 4, 3 of 5, 4 of 6); in a time
     series (contiguous blocks) the blocks' sign-flip p <= :data:`ALPHA`,
     uncorrected,
3. it worsens no component beyond its interval: for no component does the 95 %
   interval of (held-out RMS after / before) lie above 1 (by more than
   :data:`WORSE_MARGIN`, so that a consistent but immaterial change does not count),
4. it is no stand-in: none of its strengths (the parameters that switch it off)
   ends on its far bound in the fit to all data. Those bounds are the edge of what
   the effect can plausibly be (a load offset of half the load, a permanent set of
   90 % of the penetration, ...); a fit that pushes a strength there wants more of
   the effect than it can give, so it absorbs a cause it does not model (a level
   per test day, a drifting zero, a coupled channel). Only strengths whose bounds
   are physical limits count (:data:`.candidates.PHYSICAL_LIMITS`),
5. it does not take the part of the error that a better stand-in absorbs: where a
   stand-in explains more and the pair of the two was fitted, the candidate must
   add at least :data:`MIN_IMPROVEMENT` of the baseline's error beyond the
   stand-in, beyond noise (p <= :data:`ALPHA`). Otherwise setting the stand-in
   aside would only hand its gap to the next candidate down.

Otherwise the report says what it trades ("sinkage -40 %, tractive force
+190 %: not named").
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..ident.params import Param
from ..ident.resample import (bootstrap_index, holm, paired_t_pvalue, percentile_interval,
                              sign_flip_pvalue, unit_sums)
from .forward import ForwardModel
from .samples import QUANTITIES

Array = NDArray[np.float64]

MIN_IMPROVEMENT = 0.10
ALPHA = 0.05
#: A component is worse when the interval of its RMS ratio lies above 1 + this.
WORSE_MARGIN = 0.01
BOOTSTRAP = 2000


@dataclass(frozen=True)
class Change:
    """Held-out RMS of one component before and after a model, in the component's report unit.

    ``reference`` is the mean measured load [N] for forces and torques (torque: N m / R), the mean
    measured sinkage [mm] for sinkage; ``pct_*`` are RMS / reference.
    """

    quantity: str
    unit: str
    n: int
    rms_before: float
    rms_after: float
    interval_after: tuple[float, float]
    ratio: float
    ratio_interval: tuple[float, float]
    reference: float
    reference_name: str

    @property
    def worse(self) -> bool:
        """The 95 % interval of after / before lies above 1 + WORSE_MARGIN."""
        return bool(self.ratio_interval[0] > 1.0 + WORSE_MARGIN)

    @property
    def better(self) -> bool:
        """The 95 % interval of after / before lies below 1."""
        return bool(self.ratio_interval[1] < 1.0)

    @property
    def pct_before(self) -> float:
        return self.rms_before / self.reference if self.reference > 0 else math.nan

    @property
    def pct_after(self) -> float:
        return self.rms_after / self.reference if self.reference > 0 else math.nan


@dataclass
class Score:
    """Held-out performance of the baseline, a candidate or a pair.

    Attributes:
        name: 'baseline', a candidate name, or 'a+b' for a pair.
        label: description.
        candidates: the candidate names it combines.
        n_extra: parameters beyond the baseline.
        applicable, reason: whether it was fitted.
        values: fitted values on all data.
        heldout: held-out weighted residual vector.
        insample: residual vector of the fit to all data.
        heldout_sse: sum of squared weighted held-out residuals.
        improvement: 1 - heldout_sse / the baseline's.
        ci95: bootstrap 95 % interval of the improvement (held-out units resampled).
        p_value: one-sided p of "no better than the baseline" (module docstring); p_holm after Holm's
            correction; p_sign the sign-flip randomisation p of the per-unit differences (consistency).
        test: which test gave p_value: 'rows' (sign-flip over rows), 'days' (log ratios over the held-out
            units of a steady table, most of them agreeing) or 'blocks' (log ratios over the time blocks of
            a series, their sign-flip p agreeing); units_better / units_tested: held-out units whose squared
            error it lowers.
        changes: per component, held-out RMS before (baseline) and after.
        at_bound: its parameters that end on a bound in the fit to all data (weaker evidence).
        stand_in: its strengths that end on their far bound in the fit to all data (rule 4: not named).
        shadowed_by: the better stand-in whose part of the error it takes (rule 5: not named).
        beyond_best: for a pair, the share of the baseline's squared error it removes beyond its better
            member; p_beyond the sign-flip p of that gain.
        nameable: it meets the naming rule.
    """

    name: str
    label: str
    candidates: tuple[str, ...] = ()
    n_extra: int = 0
    applicable: bool = True
    reason: str = ""
    values: dict[str, float] = field(default_factory=dict)
    heldout: Array | None = None
    insample: Array | None = None
    heldout_sse: float = math.nan
    improvement: float = math.nan
    ci95: tuple[float, float] = (math.nan, math.nan)
    p_value: float = math.nan
    p_holm: float = math.nan
    p_sign: float = math.nan
    test: str = ""
    units_better: int = 0
    units_tested: int = 0
    changes: dict[str, Change] = field(default_factory=dict)
    at_bound: list[str] = field(default_factory=list)
    stand_in: list[str] = field(default_factory=list)
    shadowed_by: str = ""
    beyond_best: float = math.nan
    p_beyond: float = math.nan
    nameable: bool = False

    @property
    def agreeing(self) -> bool:
        """Most held-out units agree: more than half improve (a steady table's days), else sign-flip p <= ALPHA."""
        if self.test == "days":
            return bool(2 * self.units_better > self.units_tested)
        return bool(self.p_sign <= ALPHA)

    @property
    def significant(self) -> bool:
        """Beyond noise after Holm's correction, with most held-out units agreeing."""
        return bool(self.p_holm <= ALPHA and self.agreeing)

    @property
    def material(self) -> bool:
        return bool(self.improvement >= MIN_IMPROVEMENT)

    @property
    def worsened(self) -> list[str]:
        """Components it makes worse beyond their intervals."""
        return [q for q, c in self.changes.items() if c.worse]

    def trade(self) -> str:
        """'sinkage -40 %, tractive force +190 %' (held-out RMS change per component)."""
        return ", ".join(f"{QUANTITIES[q][0].split(' (')[0]} {100 * (c.ratio - 1):+.0f} %"
                         for q, c in self.changes.items())

    def why_not(self) -> str:
        """Why it is not named ('' when it is)."""
        if not self.applicable:
            return f"not tested: {self.reason}"
        reasons = []
        if self.worsened:
            reasons.append(f"worsens {', '.join(self.worsened)}")
        if not self.material:
            reasons.append(f"removes {100 * self.improvement:.0f} % < {100 * MIN_IMPROVEMENT:.0f} % of the error")
        if self.stand_in:
            reasons.append(f"a stand-in: {', '.join(self.stand_in)} on "
                           f"{'its bound' if len(self.stand_in) == 1 else 'their bounds'} (the data want more of the "
                           "effect than it can give)")
        if self.shadowed_by:
            reasons.append(f"takes the part of the error the stand-in {self.shadowed_by} absorbs")
        if not self.significant:
            agree = (f"{self.units_better} of {self.units_tested} units better" if self.test == "days" else
                     f"units agreeing: sign-flip p = {self.p_sign:.2g}")
            reasons.append(f"not beyond noise (Holm p = {self.p_holm:.2g}, {agree})")
        if len(self.candidates) > 1 and math.isfinite(self.beyond_best) and not self.nameable and not reasons:
            reasons.append("no better than its better member")
        return "; ".join(reasons)


def references(model: ForwardModel) -> dict[str, tuple[float, str]]:
    """Per component the reference of its percentages: mean load, or mean measured sinkage."""
    d = model.data
    load = d.values["load"]
    mean_load = float(np.nanmean(load)) if np.isfinite(load).any() else math.nan
    out = {}
    for q in model.components:
        if q == "sinkage":
            out[q] = (float(np.nanmean(d.values["sinkage"])) * QUANTITIES[q][2], "mean measured sinkage")
        elif q == "torque":
            out[q] = (mean_load * d.radius_m, "mean load x R")
        else:
            out[q] = (mean_load, "mean load")
    return out


def gain_kind(model: ForwardModel) -> str:
    """'rows', 'days' (the held-out units of a steady table) or 'blocks' (the time blocks of a series)."""
    if model.stat_rows:
        return "rows"
    return "days" if model.data.kind == "steady" else "blocks"


@dataclass(frozen=True)
class Gain:
    """The test of "``r_after`` is no better than ``r_before``" (module docstring, rule 2)."""

    test: str
    p_value: float
    p_sign: float
    units_better: int = 0
    units_tested: int = 0

    @property
    def agreeing(self) -> bool:
        if self.test == "days":
            return bool(2 * self.units_better > self.units_tested)
        return bool(self.p_sign <= ALPHA)


def gain_test(model: ForwardModel, r_before: Array, r_after: Array, seed: int) -> Gain:
    """Rule 2's test of ``r_after`` against ``r_before`` for the model's statistical unit."""
    units, n_units = model.stat_unit, model.n_stat
    a, b = unit_sums(r_before ** 2, units, n_units), unit_sums(r_after ** 2, units, n_units)
    flips = sign_flip_pvalue(a - b, seed=seed)
    kind = gain_kind(model)
    if kind == "rows":
        return Gain(kind, flips, flips)
    seen = np.bincount(model.res_unit, minlength=n_units) > 0
    better, tested = int(np.sum((a > b) & seen)), int(seen.sum())
    return Gain(kind, log_ratio_pvalue(a, b), flips, better, tested)


def compare(model: ForwardModel, r_before: Array, r_after: Array, seed: int, draws: int = BOOTSTRAP
            ) -> tuple[float, tuple[float, float], Gain, dict[str, Change]]:
    """Improvement of ``r_after`` over ``r_before`` (weighted held-out residual vectors).

    Returns:
        (improvement, its 95 % interval, the test of "no better" (:func:`gain_test`), per-component changes).
    """
    units = model.stat_unit
    n_units = model.n_stat
    a, b = unit_sums(r_before ** 2, units, n_units), unit_sums(r_after ** 2, units, n_units)
    idx = bootstrap_index(n_units, draws, seed)
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = 1.0 - b[idx].sum(axis=1) / np.maximum(a[idx].sum(axis=1), 1e-300)
    improvement = 1.0 - float(b.sum()) / max(float(a.sum()), 1e-300)
    p = gain_test(model, r_before, r_after, seed)
    refs = references(model)
    changes = {}
    for q in model.components:
        sel = model.res_component == q
        f = model.sigma[q] * QUANTITIES[q][2]
        sq_b = unit_sums(np.where(sel, (r_before * f) ** 2, 0.0), units, n_units)
        sq_a = unit_sums(np.where(sel, (r_after * f) ** 2, 0.0), units, n_units)
        cnt = unit_sums(sel.astype(float), units, n_units)
        n = float(cnt.sum())
        with np.errstate(invalid="ignore", divide="ignore"):
            rb = np.sqrt(sq_b[idx].sum(axis=1) / cnt[idx].sum(axis=1))
            ra = np.sqrt(sq_a[idx].sum(axis=1) / cnt[idx].sum(axis=1))
            ratio_b = ra / rb
        before, after = math.sqrt(sq_b.sum() / n), math.sqrt(sq_a.sum() / n)
        changes[q] = Change(q, QUANTITIES[q][1], int(n), before, after, percentile_interval(ra), after / before
                            if before > 0 else math.nan, percentile_interval(ratio_b), *refs[q])
    return improvement, percentile_interval(boot), p, changes


def score(s: Score, model: ForwardModel, r_base: Array, seed: int) -> Score:
    """Fill the held-out statistics of ``s`` (its ``heldout`` set) against the baseline's residuals."""
    r = s.heldout
    s.heldout_sse = float(np.sum(r ** 2))
    s.improvement, s.ci95, g, s.changes = compare(model, r_base, r, seed)
    s.p_value, s.p_sign, s.test, s.units_better, s.units_tested = (g.p_value, g.p_sign, g.test, g.units_better,
                                                                    g.units_tested)
    return s


def beyond(model: ForwardModel, r_base: Array, r_ref: Array, r_new: Array, seed: int) -> tuple[float, float]:
    """Share of the baseline's squared error that ``r_new`` removes beyond ``r_ref``, and its p: rule 2's test
    of ``r_new`` against ``r_ref`` (over a steady table's days 1 unless most of them agree; over a series'
    blocks the larger of the t and sign-flip p)."""
    a, b, c = (float(np.sum(r ** 2)) for r in (r_base, r_ref, r_new))
    g = gain_test(model, r_ref, r_new, seed)
    if g.test == "blocks":
        p = max(g.p_value, g.p_sign)
    elif g.test == "days":
        p = g.p_value if g.agreeing else 1.0
    else:
        p = g.p_value
    return (b - c) / max(a, 1e-300), p


def log_ratio_pvalue(before: Array, after: Array) -> float:
    """One-sided t p of mean log(before / after) > 0 over units with a positive squared error in both."""
    ok = (before > 0) & (after > 0)
    return paired_t_pvalue(np.log(before[ok] / after[ok]))


def apply_holm(scores: Sequence[Score]) -> None:
    """Holm-adjust the p-values of every tested score (one family: all candidates and pairs)."""
    tested = [s for s in scores if s.applicable and math.isfinite(s.p_value)]
    for s, p in zip(tested, holm([s.p_value for s in tested])):
        s.p_holm = p


def decide(s: Score, n_pairs: int = 1) -> bool:
    """The naming rule (module docstring); a pair must also beat its better member materially and beyond
    noise (t and sign-flip p <= ALPHA / number of pairs)."""
    ok = s.applicable and s.material and s.significant and not s.worsened and not s.stand_in
    if ok and len(s.candidates) > 1:
        ok = bool(s.beyond_best >= MIN_IMPROVEMENT and s.p_beyond <= ALPHA / max(n_pairs, 1))
    s.nameable = bool(ok)
    return s.nameable


def shadow(s: Score, singles: Sequence[Score], pairs: Sequence[Score], cause: Callable[[str], str] = str) -> bool:
    """Rule 5: un-name ``s`` when a better stand-in absorbs the part of the error it takes; True if it did.

    A single is shadowed when the pair of it (or another form of its cause, by ``cause``) with the stand-in
    adds less than MIN_IMPROVEMENT beyond the stand-in, or not beyond noise; a pair when one of its members is
    shadowed and the pair does not beat that stand-in by MIN_IMPROVEMENT. Call it on the singles first.
    """
    if not s.nameable:
        return False
    if len(s.candidates) > 1:
        by_name = {m.name: m for m in singles}
        for member in s.candidates:
            other = by_name[member].shadowed_by if member in by_name else ""
            stand_in = next((m for m in singles if m.name == other), None)
            if stand_in is not None and s.improvement - stand_in.improvement < MIN_IMPROVEMENT:
                s.nameable, s.shadowed_by = False, other
                return True
        return False
    for other in singles:
        if other is s or not other.applicable or not other.stand_in or not other.improvement > s.improvement:
            continue
        want = {cause(s.name), cause(other.name)}
        pair = next((p for p in pairs if {cause(c) for c in p.candidates} == want and other.name in p.candidates),
                    None)
        if pair is None or not math.isfinite(pair.beyond_best):
            continue
        if pair.beyond_best < MIN_IMPROVEMENT or pair.p_beyond > ALPHA:
            s.nameable, s.shadowed_by = False, other.name
            return True
    return False


def strength_on_bound(params: Sequence[Param], values: dict[str, float], nulls: dict[str, float]) -> list[str]:
    """Strengths (parameters with an off value in ``nulls``) that end on a bound other than their off value."""
    out = []
    for p in params:
        v = values.get(p.name)
        if v is None or p.name not in nulls:
            continue
        side = p.on_bound(v)
        if side is not None and nulls[p.name] != (p.lower if side == "lower" else p.upper):
            out.append(p.name)
    return out


def on_bound(params: Sequence[Param], values: dict[str, float], nulls: dict[str, float] | None = None) -> list[str]:
    """Parameters on a bound; a lower bound that is the effect's off value does not count."""
    nulls = nulls or {}
    out = []
    for p in params:
        v = values.get(p.name)
        if v is None:
            continue
        side = p.on_bound(v)
        if side == "upper" or (side == "lower" and nulls.get(p.name) != p.lower):
            out.append(p.name)
    return out
