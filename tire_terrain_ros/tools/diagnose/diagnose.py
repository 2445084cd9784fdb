"""The diagnosis: where the sim-to-real gap lies, which candidate effect explains it, what is left.

Pipeline:

1. Held-out units from the data (test day, else repeat, else trial, else rows;
   or ``group_column``), k folds over them; the measurement frame (load or
   sinkage, :func:`..ident.frames.choose_frame`, or given); the noise of every
   quantity from repeats.
2. Baseline: the base model's free parameters (and the sinkage zero) fitted from
   several starts on all data and on every fold's training units.
3. Every applicable candidate fitted with the base parameters on each fold and
   scored on the held-out units, per component (:mod:`.scoring`); pairs of the
   best three. Tests and intervals resample whole held-out units when the
   baseline's held-out residual differs between them beyond what the commanded
   conditions explain (permutation within conditions, p <= :data:`UNIT_EFFECT_P`),
   else single rows (more power, rows then being exchangeable). A candidate or pair is named only by the
   naming rule of :mod:`.scoring`; Holm's correction runs over all of them.
4. The held-out residual of the named explanation (or of the baseline) is tested
   for structure against every factor (:mod:`.structure`).
5. Verdict: *explained* (nothing significant is left; with nothing named, the
   base model suffices), *partly explained* (the named effect, plus where the
   rest lies, which no candidate fits), *not explained* (where the error lies;
   it matches no candidate).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import TireParams
from ..data.errors import DataError
from ..ident.frames import FRAMES, choose_frame
from ..ident.noise import Spread, condition_labels
from ..ident.resample import permutation_pvalue
from ..ident.solver import TaskResult
from ..ident.units import HeldoutUnits, choose_units, kfold
from .bagdata import SERIES_UNIT
from .candidates import SEPARATE, SINKAGE_ZERO, Candidate, cause, library, limited, zero_parameters
from .fitting import Runner
from .forward import ForwardModel, forward_model, noise_levels
from .progress import Progress
from .samples import QUANTITIES, Measured
from .scoring import ALPHA, Score, apply_holm, beyond, decide, on_bound, score, shadow, strength_on_bound
from .structure import Finding, Structure, structure

Array = NDArray[np.float64]

VERDICTS = ("explained", "partly explained", "not explained")
#: Above this p of a held-out-unit effect in the baseline's residual, tests resample rows instead of units.
UNIT_EFFECT_P = 0.05
#: Candidates combined in pairs.
PAIR_POOL = 3


@dataclass
class Diagnosis:
    """Everything the diagnosis found."""

    data: Measured
    base: TireParams
    model: ForwardModel
    frame: str
    frame_reason: str
    units: HeldoutUnits
    folds: list[list[str]]
    noise: dict[str, Spread]
    sinkage_zero: str
    baseline: Score
    ranking: list[Score]
    pairs: list[Score]
    explanation: Score | None
    named: tuple[str, ...]
    before: Structure
    after: Structure
    verdict: str
    summary: str
    elapsed_s: float
    notes: list[str] = field(default_factory=list)
    #: Explanations (candidate tuples, the best first) that pass the rule, stand for different causes and that
    #: the data do not separate; then ``named`` is empty and the verdict names them all.
    ambiguous: tuple[tuple[str, ...], ...] = ()

    @property
    def shrink(self) -> float:
        """Held-out squared-error shrink (noise-weighted, all components) of the named explanation, else 0."""
        return self.explanation.improvement if self.explanation is not None else 0.0

    @property
    def final(self) -> Score:
        """The named explanation, or the baseline."""
        return self.explanation if self.explanation is not None else self.baseline


def _units(data: Measured, group_column: str | None) -> HeldoutUnits:
    if data.kind == "series":
        labels = data.labels[SERIES_UNIT]
        return HeldoutUnits(SERIES_UNIT, labels, f"{len(set(labels.tolist()))} contiguous time blocks")
    return choose_units(data.labels, len(data), group_column, data.source)


def _frame(data: Measured, frame: str | None) -> tuple[str, str]:
    if data.kind == "series":
        return "sinkage", "time series: the hub kinematics (height) are imposed"
    if frame is not None:
        if frame not in FRAMES:
            raise DataError(f"use one of {', '.join(FRAMES)}", argument="frame", value=frame)
        return frame, f"{frame} frame (given)"
    return choose_frame(data.values["load"], data.values["sinkage"])


def _where(findings: Sequence[Finding], top: int = 3) -> str:
    return "; ".join(f"{QUANTITIES[f.component][0]}: {f.where} (Holm p = {f.p_holm:.2g})" for f in findings[:top])


def _verdict(named: tuple[str, ...], left: Structure, ranking: Sequence[Score], explanation: Score | None,
             ambiguous: Sequence[Sequence[str]] = ()) -> tuple[str, str]:
    significant = left.significant
    blocked = [s for s in ranking if s.applicable and s.significant and s.material and not s.nameable]
    if ambiguous:
        text = ambiguity_text(ambiguous)
        if not significant:
            return "explained", f"explained by {text}: nothing significant is left in the held-out residual"
        return "partly explained", (f"partly explained by {text}; what is left lies in {_where(significant)}; no "
                                    "candidate or pair fits it")
    if named and not significant:
        return "explained", f"explained by {' + '.join(named)}: nothing significant is left in the held-out residual"
    if named:
        return "partly explained", (f"partly explained by {' + '.join(named)}; what is left lies in "
                                    f"{_where(significant)}; no candidate or pair fits it")
    if not significant and not blocked:
        return "explained", ("explained by the base model: nothing significant is left in its held-out residual, "
                             "and no candidate is needed")
    trades = "; ".join(f"{s.name}: {s.trade()}, {s.why_not()}" for s in blocked[:3])
    where = _where(significant) if significant else "no single factor (candidates find a gain they cannot keep)"
    return "not explained", (f"not explained: the error lies in {where}; it matches no candidate"
                             + (f" ({trades})" if trades else ""))


def _unit_effect(model: ForwardModel, residual: Array, seed: int, components: Sequence[str] | None = None
                 ) -> float:
    """Smallest permutation p (uncorrected) of a held-out-unit effect in any component (of ``components``).

    Unit labels are permuted only among rows of the same commanded condition, so that units which ran
    different slips do not look different for that reason alone.
    """
    if len(model.unit_names) >= len(model.data):  # single rows already
        return 0.0
    data = model.data
    strata = condition_labels(data.slip_index, data.speed_m_s)
    p = 1.0
    for k, q in enumerate(model.components):
        if components is not None and q not in components:
            continue
        sel = model.res_component == q
        rows = model.res_row[sel]
        p = min(p, permutation_pvalue(residual[sel], model.res_unit[sel], 1999, seed + 13 * k,
                                      strata=strata[rows])[1])
    return p


def diagnose(data: Measured, base: TireParams, *, candidates: Sequence[str] | None = None, seed: int = 0,
             progress: bool | None = None, pairs: int = PAIR_POOL, frame: str | None = None,
             group_column: str | None = None, sinkage_zero: str = "global") -> Diagnosis:
    """Run the whole diagnosis on measured data against a base parameter set.

    Args:
        data: the measurements (:mod:`.measured`).
        base: starting parameters; its finite stiffnesses and mu are fitted, rigid ones stay rigid.
        candidates: names to test (default: all applicable).
        seed: seed of the random starts, folds, bootstrap and permutations.
        progress: show a progress bar on stderr (default: when stderr is a terminal).
        pairs: how many of the best single candidates are combined in pairs.
        frame: 'load' or 'sinkage' (default: chosen from how the data vary).
        group_column: label column whose values are the held-out units (default: test day, repeat, trial).
        sinkage_zero: 'measured', 'global' (one unknown zero, default), 'unit' (one per held-out unit; a
            held-out unit's own zero set from its own sinkage level in the load frame) or 'auto' ('unit' when
            the held-out units are test days, the frame is load and the base model's held-out sinkage level
            differs between days beyond the commanded conditions (p <= UNIT_EFFECT_P), as on a test bed whose
            surface is levelled anew each day; else 'global').

    Raises:
        DataError: fewer than 2 held-out units, a group column the data lack, a bad frame.
        ValueError: an unknown candidate name or sinkage-zero mode.
    """
    t0 = time.perf_counter()
    bar = Progress(progress)
    if sinkage_zero not in SINKAGE_ZERO:
        raise ValueError(f"sinkage zero must be one of {', '.join(SINKAGE_ZERO)} (got {sinkage_zero!r})")
    base = base.replace(radius_m=data.radius_m)
    units = _units(data, group_column)
    frame_used, frame_reason = _frame(data, frame)
    auto_zero = sinkage_zero == "auto"
    if auto_zero:
        sinkage_zero = "global"
    noise = noise_levels(data, frame_used)
    model = forward_model(data, base, noise, units.labels, frame_used)
    folds = kfold(units.units, seed, ordered=data.kind == "series")
    lib = library(data, model.frame, model.components, base.effects)
    known = {c.name for c in lib}
    if candidates is not None:
        unknown = [c for c in candidates if c not in known]
        if unknown:
            raise ValueError(f"unknown candidate(s) {unknown}; known: {sorted(known)}")
        lib = [c for c in lib if c.name in candidates]
    usable = [c for c in lib if c.applicable]
    runner = Runner(data, base, model, folds, sinkage_zero, seed, bar)
    base_fit = runner.baseline()
    day_zero = math.nan
    if (auto_zero and data.kind == "steady" and model.frame == "load" and units.name == "test_date"
            and "sinkage" in model.components):
        day_zero = _unit_effect(model, runner.heldout({"baseline": base_fit})["baseline"], seed, ("sinkage",))
        if day_zero <= UNIT_EFFECT_P:  # the sinkage level differs by day: each day has its own zero
            sinkage_zero = "unit"
            runner = Runner(data, base, model, folds, sinkage_zero, seed, bar)
            base_fit = runner.baseline()
    model.profiled_zero = runner.profiled
    fits = runner.fit([(c.name, [c]) for c in usable], {c.name: base_fit for c in usable}, "candidate fits")
    fits["baseline"] = base_fit
    held = runner.heldout(fits)
    r_base = held["baseline"]
    clustering = _unit_effect(model, r_base, seed)
    model.use_units(rows=data.kind == "steady" and clustering > UNIT_EFFECT_P)
    zero_all = zero_parameters(data, sinkage_zero, model.frame, model.units)
    baseline = score(Score("baseline", "base model, fitted", values=dict(base_fit["all"].values), heldout=r_base,
                           insample=base_fit["all"].residuals,
                           at_bound=on_bound(runner.base_params + zero_all, base_fit["all"].values)),
                     model, r_base, seed)
    scores = []
    for c in lib:
        s = Score(c.name, c.label, (c.name,), len(c.params), c.applicable, c.reason)
        if c.applicable:
            s.heldout, s.insample = held[c.name], fits[c.name]["all"].residuals
            s.values = dict(fits[c.name]["all"].values)
            s.at_bound = on_bound(c.params, s.values, dict(c.null))
            s.stand_in = strength_on_bound(limited(c.params), s.values, dict(c.null))
            score(s, model, r_base, seed)
        scores.append(s)
    ranking = sorted(scores, key=lambda s: (not s.applicable, -(s.improvement if s.applicable else -1e9)))
    pair_scores = _pairs(runner, model, usable, ranking, fits, r_base, seed, pairs)
    apply_holm(ranking + pair_scores)
    for s in ranking:
        decide(s)
    for s in pair_scores:
        decide(s, len(pair_scores))
    for s in ranking + pair_scores:  # singles first: a pair's test reads its members'
        shadow(s, ranking, pair_scores, cause)
    options = [s for s in ranking + pair_scores if s.nameable]
    explanation = max(options, key=lambda s: s.improvement) if options else None
    rivals = _rivals(model, explanation, options, r_base, seed) if explanation is not None else []
    ambiguous = tuple([explanation.candidates] + [s.candidates for s in rivals]) if rivals else ()
    named = explanation.candidates if explanation is not None and not rivals else ()
    n_params = len(runner.base_params) + len(zero_all) + (explanation.n_extra if explanation is not None else 0)
    before = structure(model, r_base, units.name, len(runner.base_params) + len(zero_all), seed)
    after = before if explanation is None else structure(model, explanation.heldout, units.name, n_params, seed)
    verdict, summary = _verdict(named, after, ranking, explanation, ambiguous)
    notes = list(data.notes) + [f"frame: {frame_reason}", f"held-out unit: {units.name} ({units.reason}); "
                                f"{len(folds)} folds: " + " | ".join(", ".join(f) for f in folds)]
    if math.isfinite(day_zero):
        notes.append(("the base model's held-out sinkage level differs between test days beyond the commanded "
                      f"conditions (permutation p = {day_zero:.2g}): one sinkage zero per test day"
                      if sinkage_zero == "unit" else
                      f"no test-day effect in the base model's held-out sinkage (permutation p = {day_zero:.2g}): "
                      "one sinkage zero for all days"))
    notes.append({"measured": "sinkage zero taken as measured",
                  "global": "sinkage zero: one unknown constant for all rows, fitted with the model",
                  "unit": ("sinkage zero: one per held-out unit, fitted on the training units; a held-out unit's "
                           + ("own zero is its sinkage level (its mean sinkage residual removed): the held-out "
                              "sinkage error is the error of the shape within each unit"
                              if runner.profiled else "zero takes their mean"))}[sinkage_zero]
                 if data.kind == "steady" else "")
    notes.append((f"tests and intervals resample single rows: the baseline's held-out residual shows no effect of "
                  f"the held-out unit (permutation p = {clustering:.2g})") if model.stat_rows else
                 (f"intervals resample whole held-out units ({units.name}, {model.n_stat})"
                  + (f": the baseline's held-out residual differs between them (permutation p = {clustering:.2g}); "
                     "gains are tested over them, more than half of them agreeing" if data.kind == "steady" else
                     "; gains are tested over them")))
    notes += [f"noise of {q}: {s.sd * QUANTITIES[q][2]:.3g} {QUANTITIES[q][1]} ({s.source}"
              + (f", {s.dof} dof)" if s.dof else ")") for q, s in noise.items() if q in model.components]
    bar("done", 1.0)
    return Diagnosis(data=data, base=base, model=model, frame=model.frame, frame_reason=frame_reason, units=units,
                     folds=folds, noise=noise, sinkage_zero=sinkage_zero, baseline=baseline, ranking=ranking,
                     pairs=pair_scores, explanation=explanation, named=named, before=before, after=after,
                     verdict=verdict, summary=summary, elapsed_s=time.perf_counter() - t0,
                     notes=[n for n in notes if n], ambiguous=ambiguous)


def _rivals(model: ForwardModel, explanation: Score, options: Sequence[Score], r_base: Array, seed: int
            ) -> list[Score]:
    """Other explanations that pass the rule, stand for other causes, and that the held-out data do not tell
    from ``explanation``: its gain over them is not beyond noise (p > ALPHA of :func:`.scoring.beyond`)."""
    seen = {frozenset(cause(c) for c in explanation.candidates)}
    out = []
    for s in sorted(options, key=lambda s: -s.improvement):  # of two forms of one cause, the better one
        causes = frozenset(cause(c) for c in s.candidates)
        if len(s.candidates) != len(explanation.candidates) or causes in seen:
            continue
        _, p = beyond(model, r_base, s.heldout, explanation.heldout, seed + 2)
        if p > ALPHA:
            out.append(s)
            seen.add(causes)
    return out


def ambiguity_text(sets: Sequence[Sequence[str]]) -> str:
    """'rate dependence: damping or rate_friction, the data do not separate them; add trials at other speeds'."""
    names = [" + ".join(c) for c in sets]
    singles = [c[0] for c in sets if len(c) == 1]
    what, how = SEPARATE.get(frozenset(singles), ("", "")) if len(singles) == 2 == len(sets) else ("", "")
    return ((f"{what}: " if what else "") + " or ".join(names) + ", the data do not separate them"
            + (f"; {how}" if how else ""))


def pair_pool(ranking: Sequence[Score], pool: int) -> list[Score]:
    """The ``pool`` best candidates that help at all (overall or in a component), the better form of each cause:
    two forms of one cause (bulldozing and the soil wedge) make no two-effect explanation."""
    top: list[Score] = []
    for s in ranking:
        helps = s.applicable and (s.improvement > 0 or any(c.better for c in s.changes.values()))
        if helps and len(top) < pool and all(cause(s.name) != cause(t.name) for t in top):
            top.append(s)
    return top


def _pairs(runner: Runner, model: ForwardModel, usable: list[Candidate], ranking: list[Score],
           fits: dict[str, dict[str, TaskResult]], r_base: Array, seed: int, pool: int) -> list[Score]:
    """Fit and score pairs of the :func:`pair_pool`."""
    if pool < 2:
        return []
    top = pair_pool(ranking, pool)
    by_name = {c.name: c for c in usable}
    combos = [(f"{a.name}+{b.name}", [by_name[a.name], by_name[b.name]]) for i, a in enumerate(top)
              for b in top[i + 1:]]
    if not combos:
        return []
    pair_fits = runner.fit(combos, {name: fits[cands[0].name] for name, cands in combos}, "pair fits")
    held = runner.heldout(pair_fits)
    singles = {s.name: s for s in ranking}
    out = []
    for name, cands in combos:
        s = Score(name, " + ".join(c.label for c in cands), tuple(c.name for c in cands),
                  sum(len(c.params) for c in cands), heldout=held[name], insample=pair_fits[name]["all"].residuals,
                  values=dict(pair_fits[name]["all"].values))
        nulls = {k: v for c in cands for k, v in c.null.items()}
        s.at_bound = on_bound([p for c in cands for p in c.params], s.values, nulls)
        s.stand_in = strength_on_bound(limited([p for c in cands for p in c.params]), s.values, nulls)
        score(s, model, r_base, seed)
        better = min((singles[c.name] for c in cands), key=lambda m: m.heldout_sse)
        s.beyond_best, s.p_beyond = beyond(model, r_base, better.heldout, s.heldout, seed + 1)
        out.append(s)
    return sorted(out, key=lambda s: -s.improvement)

