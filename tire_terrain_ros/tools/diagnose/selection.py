"""Nested selection: the explanation is chosen inside each fold's training units, and the choice is tested once.

Scoring every candidate on the held-out units and correcting the naming test
for all of them (Holm over ~13) spends most of the power of 4-6 test days: a
candidate that lowers the held-out error on most days by 20-50 % still fails.
Here the candidates are not tested one by one. A *procedure* is:

    on the training units, choose the single candidate with the lowest
    inner cross-validated squared error (noise-weighted, all components), if
    it removes at least :data:`.scoring.MIN_IMPROVEMENT` of the base model's
    inner error and none of its strengths ends on its far bound in that
    training fit (no stand-in); else choose none (the base model).

Inner cross-validation of outer fold f: for every other fold g, the fit on all
folds but f and g predicts fold g. Outer fold f's held-out units are then
predicted by the choice made without them (its fit on all but fold f), so the
procedure's held-out residual has never seen the units it is scored on, and
its gain over the base model is **one** test (rule 2 of :mod:`.scoring`), no
correction over candidates. The candidate named is what the procedure
chooses on all data (the best outer cross-validated candidate that is no
stand-in), and only if the outer folds chose it, or another form of its cause,
in more than half of them: a candidate chosen in only some folds is a weaker
claim, and is reported as such, not named.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .scoring import ALPHA, MIN_IMPROVEMENT, Score

Array = NDArray[np.float64]

#: The label of "no candidate" in a fold's choice.
NONE = ""


@dataclass
class Selection:
    """The nested selection and its held-out test.

    Attributes:
        chosen: per outer fold, the candidate chosen on its training units (:data:`NONE`: the base model).
        inner_gain: per outer fold, the chosen one's share of the base model's inner squared error removed.
        selected: what the procedure chooses on all data (:data:`NONE`: nothing).
        score: the procedure's held-out statistics against the base model (every fold predicted by its choice).
        stable: outer folds whose choice is ``selected`` or another form of its cause.
    """

    chosen: list[str]
    inner_gain: list[float]
    selected: str
    score: Score
    stable: int

    @property
    def folds(self) -> int:
        return len(self.chosen)

    @property
    def majority(self) -> bool:
        """More than half of the outer folds chose the selected candidate (or its cause)."""
        return bool(self.selected != NONE and 2 * self.stable > self.folds)

    @property
    def passed(self) -> bool:
        """The procedure's held-out gain is material and beyond noise, most held-out units agreeing (ALPHA,
        uncorrected: it is the one test)."""
        s = self.score
        return bool(s.material and s.p_value <= ALPHA and s.agreeing)

    def gate(self) -> str:
        """Why the procedure does not support naming anything ('' when it does)."""
        s = self.score
        if not s.material:
            return (f"the nested selection removes {100 * s.improvement:.0f} % < {100 * MIN_IMPROVEMENT:.0f} % of "
                    "the held-out error")
        if not (s.p_value <= ALPHA and s.agreeing):
            agree = (f"{s.units_better} of {s.units_tested} units better" if s.test == "days" else
                     f"units agreeing: sign-flip p = {s.p_sign:.2g}")
            return f"the nested selection's gain is not beyond noise (p = {s.p_value:.2g}, {agree})"
        return ""

    def choices(self) -> str:
        """'soil_wedge, soil_wedge, none, soil_wedge' (the outer folds' choices)."""
        return ", ".join(c or "none" for c in self.chosen)


def inner_choice(inner: Mapping[str, Array], base: Array, eligible: Mapping[str, Sequence[bool]]
                 ) -> tuple[list[str], list[float]]:
    """Per outer fold the candidate with the largest inner gain (at least MIN_IMPROVEMENT, eligible), else none.

    Args:
        inner: per candidate, (K, n_res) inner held-out residuals (:meth:`.fitting.Runner.inner_heldout`).
        base: the base model's (K, n_res) inner held-out residuals.
        eligible: per candidate and outer fold, whether it may be chosen (no stand-in in that fold's fit).
    """
    base_sse = np.sum(base ** 2, axis=1)
    k = base.shape[0]
    chosen, gains = [NONE] * k, [0.0] * k
    for name, r in inner.items():
        with np.errstate(invalid="ignore", divide="ignore"):
            gain = 1.0 - np.sum(r ** 2, axis=1) / np.maximum(base_sse, 1e-300)
        for f in range(k):
            if eligible[name][f] and gain[f] >= MIN_IMPROVEMENT and gain[f] > gains[f]:
                chosen[f], gains[f] = name, float(gain[f])
    return chosen, gains


def overall_choice(singles: Sequence[Score]) -> str:
    """The procedure on all data: the best outer cross-validated candidate that removes at least MIN_IMPROVEMENT
    of the base model's held-out error and is no stand-in in the fit to all data."""
    ok = [s for s in singles if s.applicable and not s.stand_in and math.isfinite(s.improvement)
          and s.improvement >= MIN_IMPROVEMENT]
    return max(ok, key=lambda s: s.improvement).name if ok else NONE


def procedure_residual(chosen: Sequence[str], fold_rows: Sequence[NDArray[np.bool_]], held: Mapping[str, Array],
                       r_base: Array) -> Array:
    """Held-out residual of the procedure: each outer fold's rows predicted by the model chosen without them."""
    out = np.array(r_base, dtype=float, copy=True)
    for name, rows in zip(chosen, fold_rows):
        if name != NONE:
            out[rows] = held[name][rows]
    return out


def stability(chosen: Sequence[str], selected: str, cause: Callable[[str], str] = str) -> int:
    """Outer folds that chose ``selected`` or another form of its cause."""
    if selected == NONE:
        return 0
    return sum(1 for c in chosen if c != NONE and cause(c) == cause(selected))
