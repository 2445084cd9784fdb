"""``summary.json`` and the console text of a diagnosis.

The summary is read by programs (the blind suite, CI); its stable keys are:

- ``verdict``: ``"explained"``, ``"partly explained"`` or ``"not explained"``;
  "explained" with an empty ``named`` means the fitted base model leaves nothing
  significant (no gap to explain);
- ``named``: the candidate names named (empty unless explained / partly explained);
- ``ambiguous``: explanations (lists of candidate names, the best first) that all pass the
  naming rule, stand for different causes and that the data do not separate; when it is
  not empty, ``named`` is empty and the verdict names them all ("damping or rate_friction");
- ``components``: per predicted component (``tractive_force``; ``sinkage`` in the
  load frame, ``load`` in the sinkage frame; ``torque`` when measured; ``side_force``
  at a slip angle with a measured side force)
  ``{"unit", "heldout_rms_before", "heldout_rms_after", "mean_load_n", "interval"}``:
  held-out RMS of the baseline and of the named explanation (the baseline when
  nothing is named) in ``unit`` (N, mm, N m), the mean measured load, and the
  95 % interval of ``heldout_rms_after`` (bootstrap over held-out units); also
  ``reference`` / ``reference_name`` (mean load, or mean measured sinkage for
  sinkage), ``pct_before`` / ``pct_after`` (RMS / reference), ``ratio`` and
  ``ratio_interval`` (after / before) and ``worse``. In the load frame the load is
  the imposed input, not a component;
- ``frame``: ``"load"`` or ``"sinkage"``;
- ``heldout_unit``: ``"test_date"``, ``"trial_num"``, ``"trial"``,
  ``"k-fold rows"``, ``"time block"`` or the name given with ``group_column``.

Further keys (``summary``, ``left``, ``ranking``, ``pairs``, ``noise``, ...) are
for people and may grow.
"""
from __future__ import annotations

import math
from typing import SupportsFloat, TypedDict

import numpy as np

from .diagnose import Diagnosis
from .samples import QUANTITIES
from .scoring import Change, Score
from .structure import Finding, Structure


class ComponentSummary(TypedDict):
    """One component's held-out RMS before and after, in ``unit`` (null where not finite)."""

    unit: str
    n: int
    heldout_rms_before: float | None
    heldout_rms_after: float | None
    mean_load_n: float | None
    interval: list[float | None]
    reference: float | None
    reference_name: str
    pct_before: float | None
    pct_after: float | None
    ratio: float | None
    ratio_interval: list[float | None]
    worse: bool


class ScoreSummary(TypedDict):
    """One candidate or pair: its held-out improvement, tests, fitted values and per-component change."""

    name: str
    label: str
    candidates: list[str]
    n_extra: int
    applicable: bool
    reason: str
    improvement: float | None
    ci95: list[float | None]
    p_value: float | None
    p_holm: float | None
    p_sign: float | None
    test: str
    units_better: int
    units_tested: int
    significant: bool
    passes_rule: bool
    why_not: str
    trade: str
    fitted: dict[str, float | None]
    at_bound: list[str]
    beyond_best: float | None
    p_beyond: float | None
    components: dict[str, ComponentSummary]


class BinSummary(TypedDict):
    """One bin of a factor: its residual mean and RMS and its share of the squared residual."""

    label: str
    n: int
    mean: float | None
    rms: float | None
    share: float | None


class FindingSummary(TypedDict):
    """One structure test (component x factor) with its Holm-corrected p and its bins."""

    component: str
    factor: str
    statistic: float | None
    p_value: float | None
    p_holm: float | None
    significant: bool
    where: str
    bins: list[BinSummary]


class StructureSummary(TypedDict):
    """The structure tests of one residual, the significant ones first, and the factors not in the data."""

    significant: list[FindingSummary]
    tests: list[FindingSummary]
    not_in_data: list[str]


class NoiseSummary(TypedDict):
    """Noise level of one quantity in its report unit, its degrees of freedom and where it came from."""

    sd: float | None
    unit: str
    dof: int
    source: str


class Summary(TypedDict):
    """``summary.json`` (module docstring)."""

    verdict: str
    named: list[str]
    ambiguous: list[list[str]]
    summary: str
    components: dict[str, ComponentSummary]
    frame: str
    frame_reason: str
    heldout_unit: str
    heldout_units: list[str]
    folds: list[list[str]]
    sinkage_zero: str
    data: str
    kind: str
    rows: int
    heldout_shrink: float | None
    noise: dict[str, NoiseSummary]
    baseline_params: dict[str, float | None]
    baseline_at_bound: list[str]
    left: StructureSummary
    baseline_structure: StructureSummary
    ranking: list[ScoreSummary]
    pairs: list[ScoreSummary]
    notes: list[str]
    elapsed_s: float
    figures: list[str]


def num(value: SupportsFloat) -> float | None:
    """JSON has no inf or nan: those become null."""
    v = float(value)
    return v if math.isfinite(v) else None


def change_dict(c: Change, mean_load: float) -> ComponentSummary:
    return {"unit": c.unit, "n": c.n, "heldout_rms_before": num(c.rms_before), "heldout_rms_after": num(c.rms_after),
            "mean_load_n": num(mean_load), "interval": [num(v) for v in c.interval_after],
            "reference": num(c.reference), "reference_name": c.reference_name, "pct_before": num(c.pct_before),
            "pct_after": num(c.pct_after), "ratio": num(c.ratio), "ratio_interval": [num(v) for v in c.ratio_interval],
            "worse": c.worse}


def score_dict(s: Score, mean_load: float) -> ScoreSummary:
    own = {k: num(v) for k, v in s.values.items() if not (k.startswith("sinkage_zero") or k in (
        "k_w_par", "k_w_perp", "k_f_par", "k_f_perp", "mu"))}
    return {"name": s.name, "label": s.label, "candidates": list(s.candidates), "n_extra": s.n_extra,
            "applicable": s.applicable, "reason": s.reason, "improvement": num(s.improvement),
            "ci95": [num(v) for v in s.ci95], "p_value": num(s.p_value), "p_holm": num(s.p_holm),
            "p_sign": num(s.p_sign), "test": s.test, "units_better": s.units_better,
            "units_tested": s.units_tested, "significant": s.significant, "passes_rule": s.nameable,
            "why_not": s.why_not(),
            "trade": s.trade() if s.changes else "", "fitted": own, "at_bound": list(s.at_bound),
            "beyond_best": num(s.beyond_best), "p_beyond": num(s.p_beyond),
            "components": {q: change_dict(c, mean_load) for q, c in s.changes.items()}}


def finding_dict(f: Finding) -> FindingSummary:
    return {"component": f.component, "factor": f.factor, "statistic": num(f.statistic), "p_value": num(f.p_value),
            "p_holm": num(f.p_holm), "significant": f.significant, "where": f.where,
            "bins": [{"label": b.label, "n": b.n, "mean": num(b.mean), "rms": num(b.rms), "share": num(b.share)}
                     for b in f.bins]}


def structure_dict(st: Structure) -> StructureSummary:
    return {"significant": [finding_dict(f) for f in st.significant],
            "tests": [finding_dict(f) for f in st.findings], "not_in_data": list(st.missing)}


def mean_load(d: Diagnosis) -> float:
    load = d.data.values["load"]
    return float(np.nanmean(load)) if np.isfinite(load).any() else math.nan


def summary_dict(d: Diagnosis, figures: list[str] | None = None) -> Summary:
    """JSON-ready summary (module docstring)."""
    w = mean_load(d)
    final = d.final
    return {
        "verdict": d.verdict, "named": list(d.named), "ambiguous": [list(c) for c in d.ambiguous],
        "summary": d.summary,
        "components": {q: change_dict(c, w) for q, c in final.changes.items()},
        "frame": d.frame, "frame_reason": d.frame_reason, "heldout_unit": d.units.name,
        "heldout_units": d.units.units, "folds": d.folds, "sinkage_zero": d.sinkage_zero,
        "data": d.data.name, "kind": d.data.kind, "rows": len(d.data),
        "heldout_shrink": num(d.shrink),
        "noise": {q: {"sd": num(s.sd * QUANTITIES[q][2]), "unit": QUANTITIES[q][1], "dof": s.dof, "source": s.source}
                  for q, s in d.noise.items()},
        "baseline_params": {k: num(v) for k, v in d.baseline.values.items()},
        "baseline_at_bound": list(d.baseline.at_bound),
        "left": structure_dict(d.after), "baseline_structure": structure_dict(d.before),
        "ranking": [score_dict(s, w) for s in d.ranking], "pairs": [score_dict(s, w) for s in d.pairs],
        "notes": d.notes, "elapsed_s": d.elapsed_s, "figures": figures or [],
    }


def _pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{100 * v:.1f} %"


def component_lines(d: Diagnosis) -> list[str]:
    """'tractive force: 5.05 -> 2.74 N (21.4 -> 11.6 % of mean load; 95 %: 2.1 .. 3.4)' per component."""
    out = []
    for q, c in d.final.changes.items():
        after = f"{c.rms_after:.3g}" if d.explanation is not None else "(nothing named)"
        out.append(f"{QUANTITIES[q][0]}: held-out RMS {c.rms_before:.3g} -> {after} {c.unit} "
                   f"({_pct(c.pct_before)} -> {_pct(c.pct_after)} of the {c.reference_name}; "
                   f"95 % interval after {c.interval_after[0]:.3g} .. {c.interval_after[1]:.3g} {c.unit})")
    return out


def standing(d: Diagnosis, s: Score, named: str, passes: str) -> str:
    """How a score stands in the verdict: named, not separated from another, passes, or why not."""
    if not s.nameable:
        return f"no: {s.why_not()}"
    if s.candidates in d.ambiguous:
        return "passes; the data do not separate it from " + " or ".join(
            " + ".join(c) for c in d.ambiguous if c != s.candidates)
    return named if s is d.explanation else passes


def format_text(d: Diagnosis) -> str:
    """A short console summary: verdict, per-component before/after, what is left, the ranking."""
    lines = [f"diagnosis of {d.data.name}: {d.verdict.upper()}", f"  {d.summary}",
             f"  frame: {d.frame} ({d.frame_reason}); held-out unit: {d.units.name}, {len(d.folds)} folds"]
    lines += [f"  {t}" for t in component_lines(d)]
    left = d.after.significant
    if left:
        lines.append("  left in the held-out residual (Holm-corrected):")
        lines += [f"    {QUANTITIES[f.component][0]}: {f.where} (p = {f.p_holm:.2g})" for f in left[:6]]
    lines.append("  candidates (held-out change per component, weighted improvement, Holm p, named):")
    for s in d.ranking + d.pairs:
        if s.applicable:
            state = standing(d, s, "NAMED", "passes, a better one is named")
            lines.append(f"    {s.name:<28} {s.trade():<40} {_pct(s.improvement):>9} p={s.p_holm:<7.2g} {state}")
        else:
            lines.append(f"    {s.name:<28} not tested: {s.reason}")
    if d.after.missing:
        lines.append("  factors not in the data: " + "; ".join(d.after.missing))
    lines.append(f"  ({d.elapsed_s:.1f} s)")
    return "\n".join(lines) + "\n"
