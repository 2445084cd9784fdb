"""Scoring a blind answer against its label, and the suite's rates.

Rules (the right candidates of each mechanism come from :data:`.truth.catalogue.MECHANISMS`):

- *none* (no mechanism): right when nothing is named;
- *library* (one or two mechanisms a candidate stands for): right when every
  mechanism is named by one of its right candidates and nothing else is named
  (a two-effect truth needs both);
- *outside* (only causes outside the library): right when nothing is named and
  the verdict is "not explained";
- *mixed* (one cause in the library, one outside): right when the library
  cause is named, nothing else is, and the verdict is "partly explained".

A diagnosis that crashed is wrong, in every rate. False naming: anything named
on a *none* case; a candidate named that stands for none of the truth's
mechanisms on an *outside* or *mixed* case.

An *ambiguity* (explanations the data do not separate, reported as "damping or
rate_friction" with nothing named) is never right by the rules above: the strict
attribution is unchanged. Every candidate in it counts as put forward, so it is
false naming where it holds a candidate that stands for none of the truth's
mechanisms, and an outside or none case with one is wrong. Beside the strict
attribution, a second figure counts a library case as *right or ambiguous*
when it is right, or when every mechanism's right candidate is in an ambiguity of
at most 2 explanations and nothing else is named.
"""
from __future__ import annotations

import math
from typing import Sequence, TypedDict

import numpy as np

from .adapter import Answer, ComponentSummary
from .truth.catalogue import in_library, outside, right_candidates

CATEGORIES = ("none", "library", "outside", "mixed")

#: A rate: (share, count of cases that hold, count of cases); share nan when there is no case.
Rate = tuple[float, int, int]


class CaseScore(TypedDict):
    """One answer scored against its truth (module docstring); shrink: 1 - after/before per component."""

    category: str
    right: bool
    false_naming: bool
    wrongly_named: list[str]
    missed: list[str]
    named_right: bool
    right_or_ambiguous: bool
    crashed: bool
    verdict: str | None
    shrink: dict[str, float]


class CaseRow(CaseScore):
    """One case of the suite: its truth from the label, the answer's parts the report shows, and its score."""

    case: str
    kind: str
    mechanisms: list[str]
    named: list[str]
    ambiguous: list[list[str]]
    verdict_text: str
    elapsed_s: float
    components: dict[str, ComponentSummary]
    impact: dict[str, float]
    right_improvement: dict[str, float]
    top: str


class Rates(TypedDict):
    """The suite's rates (module docstring), the crashed cases, the count per category, the median shrinks."""

    attribution: Rate
    attribution_or_ambiguous: Rate
    false_naming_none: Rate
    false_naming_outside: Rate
    right_outside: Rate
    right_mixed: Rate
    named_right_mixed: Rate
    right_ranked_first: Rate
    crashed: list[str]
    counts: dict[str, int]
    median_shrink_library: dict[str, float]
    median_shrink_outside: dict[str, float]
    median_shrink_mixed: dict[str, float]
    median_shrink_none: dict[str, float]


def category(mechanisms: Sequence[str]) -> str:
    """'none', 'library', 'outside' or 'mixed'."""
    lib, out = in_library(mechanisms), outside(mechanisms)
    if not mechanisms:
        return "none"
    return "mixed" if lib and out else ("library" if lib else "outside")


def score_case(mechanisms: Sequence[str], answer: Answer) -> CaseScore:
    """Right or wrong, false naming, what was missed, and the held-out shrink per component."""
    cat = category(mechanisms)
    crashed = "error" in answer
    named = set() if crashed else set(answer["named"])
    sets = [] if crashed else [list(c) for c in answer.get("ambiguous", [])]
    offered = named | {c for alt in sets for c in alt}  # everything put forward as a cause
    lib = in_library(mechanisms)
    allowed = {c for m in lib for c in right_candidates(m)}
    wrong = sorted(offered - allowed)
    missed = [m for m in lib if not named & set(right_candidates(m))]
    verdict = None if crashed else answer["verdict"]
    if crashed:
        right = False
    elif cat == "none":
        right = not offered
    elif cat == "library":
        right = not missed and not wrong
    elif cat == "outside":
        right = not offered and verdict == "not explained"
    else:
        right = not missed and not wrong and verdict == "partly explained"
    in_sets = not crashed and 0 < len(sets) <= 2 and not (named - allowed) and all(
        offered & set(right_candidates(m)) for m in lib)
    false_naming = crashed or (bool(offered) if cat == "none" else bool(wrong) if cat in ("outside", "mixed")
                               else False)
    shrink = {}
    for comp, v in ({} if crashed else answer["components"]).items():
        before, after = v.get("heldout_rms_before"), v.get("heldout_rms_after")
        shrink[comp] = (1.0 - after / before) if before and after is not None and before > 0 else math.nan
    return {"category": cat, "right": bool(right), "false_naming": bool(false_naming), "wrongly_named": wrong,
            "missed": missed, "named_right": not crashed and not missed and not wrong,
            "right_or_ambiguous": bool(right or (cat == "library" and in_sets)), "crashed": crashed,
            "verdict": verdict, "shrink": shrink}


def _rate(flags: list[bool]) -> Rate:
    return (float(np.mean(flags)) if flags else math.nan, int(sum(flags)), len(flags))


def _median_shrink(rows: list[CaseRow]) -> dict[str, float]:
    """Median held-out RMS shrink of ``rows`` per component (nan where no row has a finite one)."""
    comps = sorted({k for r in rows for k in r["shrink"]})
    return {k: float(np.nanmedian(vals)) if np.isfinite(vals).any() else math.nan
            for k in comps for vals in [np.array([r["shrink"].get(k, math.nan) for r in rows], dtype=float)]}


def rates(rows: list[CaseRow]) -> Rates:
    """Attribution on library causes, false naming on none and outside causes, verdicts, shrink per component."""
    by = {c: [r for r in rows if r["category"] == c] for c in CATEGORIES}
    out_rows = by["outside"] + by["mixed"]
    return {
        "attribution": _rate([r["right"] for r in by["library"]]),
        "attribution_or_ambiguous": _rate([r.get("right_or_ambiguous", r["right"]) for r in by["library"]]),
        "false_naming_none": _rate([r["false_naming"] for r in by["none"]]),
        "false_naming_outside": _rate([r["false_naming"] for r in out_rows]),
        "right_outside": _rate([r["right"] for r in by["outside"]]),
        "right_mixed": _rate([r["right"] for r in by["mixed"]]),
        "named_right_mixed": _rate([r["named_right"] for r in by["mixed"]]),
        "right_ranked_first": _rate([bool(r.get("top")) and r["top"] in right_candidates(r["mechanisms"][0])
                                     for r in by["library"] if len(r["mechanisms"]) == 1 and not r["crashed"]]),
        "crashed": [r["case"] for r in rows if r["crashed"]],
        "counts": {c: len(v) for c, v in by.items()},
        "median_shrink_library": _median_shrink(by["library"]),
        "median_shrink_outside": _median_shrink(by["outside"]),
        "median_shrink_mixed": _median_shrink(by["mixed"]),
        "median_shrink_none": _median_shrink(by["none"]),
    }


def answered(r: CaseRow) -> str:
    """What a case's diagnosis put forward: 'a+b', 'a|b' for an ambiguity, or 'none'."""
    sets = r["ambiguous"] if "ambiguous" in r else []
    if sets:
        return "|".join("+".join(sorted(c)) for c in sets)
    return "+".join(sorted(r["named"])) or "none"


def confusion(rows: list[CaseRow]) -> str:
    """Text table: each truth (rows) against what was named (columns), counts."""
    def key(names: Sequence[str]) -> str:
        return "+".join(sorted(names)) or "none"
    truths = sorted({key(r["mechanisms"]) for r in rows})
    cols = sorted({("CRASH" if r["crashed"] else answered(r)) for r in rows})
    width = max(len(t) for t in truths) + 2
    head = "truth \\ named".ljust(width) + "".join(c[:24].rjust(25) for c in cols)
    lines = [head, "-" * len(head)]
    for t in truths:
        counts = [sum(1 for r in rows if key(r["mechanisms"]) == t and
                      ("CRASH" if r["crashed"] else answered(r)) == c) for c in cols]
        lines.append(t.ljust(width) + "".join((str(n) if n else ".").rjust(25) for n in counts))
    return "\n".join(lines)
