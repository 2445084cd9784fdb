"""Fit the spoke model to data: the entry point :func:`fit` and its result.

The optimum is the best of several bounded Levenberg–Marquardt runs from a
Latin hypercube of starts (:mod:`.multistart`, on the shared core of
:mod:`..ident`); intervals and undetermined directions come from
:mod:`.stats`; the held-out error from :mod:`.validate`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import TireParams
from .data import TRACTOR_LOAM, FitData, FitError
from .sources import DataSpec, load_fit_data
from ..batch import BatchRun, Engine, Unit, run_units
from .multistart import StartRun, best_start, make_problem, solve, solve_start, start_points
from .problem import FitProblem, base_params
from .stats import (Estimate, GridCheck, GroupRms, derived, describe_null, estimates_at, fix_scale, grid_check,
                    group_rms, statistics)
from .validate import (Validation, fold_fit, kfold_validation, make_validation, holdout_mask, kfold_masks,
                       predict)

Array = NDArray[np.float64]


@dataclass
class FitResult:
    """Everything a fit produced; ``params`` is the fitted parameter set.

    ``estimates`` hold the free model parameters, ``nuisance`` the per-group
    kinematic unknowns, ``derived`` the combinations (stiffness ratios, series
    stiffnesses) still determined when some parameters are not. ``train_mask`` marks the rows the reported fit used.
    """

    data: FitData
    variant: str
    free: tuple[str, ...]
    problem: FitProblem
    x: Array
    params: TireParams
    estimates: list[Estimate]
    nuisance: list[Estimate]
    derived: list[Estimate]
    names: list[str]
    correlation: Array
    cost: float
    s2: float
    n_values: int
    dof: int
    rms: list[GroupRms]
    starts: list[StartRun]
    grid: GridCheck | None
    unidentified: list[str]
    train_mask: NDArray[np.bool_]
    validation: Validation | None = None
    elapsed_s: float = 0.0
    date: str = ""
    notes: list[str] = field(default_factory=list)
    batch: BatchRun | None = None

    def estimate(self, name: str) -> Estimate:
        """The estimate of a model parameter, nuisance or ratio by name."""
        for e in self.estimates + self.nuisance + self.derived:
            if e.name == name:
                return e
        raise KeyError(name)

    @property
    def value(self) -> dict[str, float]:
        """Fitted model parameter values by name."""
        return {e.name: e.value for e in self.estimates}


def fit(data: DataSpec | Sequence[DataSpec], variant: str, free: Sequence[str] | str | None = None, *,
        holdout: str | None = None, kfold: int | None = None, fold_by: str = "auto", starts: int = 8,
        base: Mapping[str, object] | None = None, n_points: int = 151, check_grid: bool = True, seed: int = 0,
        frame: str = "auto", group_column: str | None = None, engine: Engine | None = None, progress: bool | None = None) -> FitResult:
    """Fit the spoke model in one thesis variant to data, with validation.

    Without ``holdout`` the reported fit uses all rows and ``kfold`` folds (default 3
    over slip levels, 0 for none) estimate its prediction error; with ``holdout`` the
    reported fit uses the other rows only and predicts the held-out ones.

    Args:
        data: a spec for :func:`load_fit_data` ('cmu', 'brixius:bias', a CSV path, ...),
            a table, or a :class:`FitData`.
        variant: rigid-on-compliant, compliant-on-rigid or compliant-on-compliant.
        free: model parameters to fit (names or 'a,b,c'); default all of the variant.
        holdout: rows to hold out (see :func:`holdout_mask`).
        kfold: number of folds for cross-validation when no hold-out is given.
        fold_by: 'slip', 'group', 'row' or 'auto'.
        starts: multi-start count.
        base: starting/fixed parameter values (tire.* of a params file); default per data
            source (config/rover_sand.yaml for CMU, config/tractor_rear_loam.yaml otherwise).
        n_points: contact-arc grid of the steady model during the fit.
        check_grid: refit on a grid of 2 n_points - 1 and report the change.
        seed: seed of the random starts.
        frame: frame of steady rows with load and sinkage ('auto', 'load', 'sinkage'; see :mod:`.data`).
        group_column: column of a steady CSV that holds the groups.
        engine: run every start of the reported fit and every fold as tasks of :mod:`..batch` (serial in
            this process for ``Engine(0)``, else on Dask; the same result either way); None: the starts in
            lockstep in this process.
        progress: a bar over those tasks (None: on a terminal only).

    Raises:
        DataError: unusable data, or too few values for the unknowns.
        FitError: bad variant, free parameter, hold-out or fold spec.
    """
    t0 = time.perf_counter()
    rows = load_fit_data(data, frame=frame, group_column=group_column)
    if isinstance(free, str):
        free = [f for f in free.split(",") if f.strip()]
    base_map = dict(base) if base is not None else dict(rows.base or TRACTOR_LOAM)
    if rows.radius_m is not None and "radius_m" in (base or {}) and not math.isclose(
            float(base_map["radius_m"]), rows.radius_m, rel_tol=1e-6):
        raise FitError(f"base config radius_m = {base_map['radius_m']} m, but the data belong to a wheel of "
                       f"R = {rows.radius_m} m")
    tire = base_params(variant, base_map, rows.radius_m)
    effects = getattr(tire, "effects", None)
    if effects is not None and effects.active:
        raise FitError(f"the base config switches on model effects ({', '.join(effects.active)}); this fit "
                       "identifies the base spoke model of MODEL.md, so remove them from the base config")
    train_mask = np.ones(len(rows), dtype=bool)
    test_mask = None
    if holdout:
        test_mask = holdout_mask(rows, holdout)
        train_mask = ~test_mask
    train = make_problem(rows.subset(train_mask), variant, free, tire, n_points)
    by, masks = "", []
    if test_mask is None:
        folds = 3 if kfold is None else int(kfold)
        if folds:
            try:
                by, masks = kfold_masks(rows, folds, fold_by)
            except FitError:
                if kfold is not None:
                    raise
    batch, fold_x = None, None
    if engine is None:
        x, runs = solve(train, starts, seed)
    else:
        x, runs, fold_x, batch = _dispatch(train, rows, masks, variant, tire, n_points, starts, seed, engine, progress)
    st = statistics(train, x)
    x, scale_note = fix_scale(train, x, st)
    estimates = estimates_at(train, x, st)
    result = FitResult(
        data=rows, variant=variant, free=train.free, problem=train, x=x, params=train.tire_params(x),
        estimates=[e for e, p in zip(estimates, train.params) if not p.nuisance],
        nuisance=[e for e, p in zip(estimates, train.params) if p.nuisance], derived=derived(train, x, st),
        names=train.names, correlation=st.correlation, cost=float(0.5 * np.sum(train.residuals(x) ** 2)),
        s2=st.s2, n_values=train.data.n_values, dof=st.dof, rms=group_rms(train, x), starts=runs,
        grid=grid_check(train, x, st) if check_grid else None, unidentified=describe_null(train, st),
        train_mask=train_mask, date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        notes=list(rows.notes) + ([scale_note] if scale_note else []))
    if test_mask is not None:
        pred, notes = predict(train, x, rows.subset(test_mask))
        result.validation = make_validation("holdout", holdout or "", rows, train_mask, test_mask, pred, (), notes)
    elif masks:
        result.validation = kfold_validation(rows, masks, by, variant, train.free, tire, n_points, starts, seed,
                                             fold_x)
    result.batch = batch
    result.elapsed_s = time.perf_counter() - t0
    return result


def _dispatch(train: FitProblem, rows: FitData, masks: list[NDArray[np.bool_]], variant: str, tire: TireParams,
              n_points: int, starts: int, seed: int, engine: Engine, progress: bool | None
              ) -> tuple[Array, list[StartRun], list[Array | None], BatchRun]:
    """The reported fit's starts (one task each) and the folds' fits (one task each) as one batch.

    Raises:
        FitError: a task failed (its error named).
    """
    points = start_points(train, starts, seed)
    units = [Unit(f"start {k}", solve_start, (train, p, k)) for k, p in enumerate(points)]
    folds = [j for j, m in enumerate(masks) if m.any() and not m.all()]
    units += [Unit(f"fold {j + 1}", fold_fit, (rows.subset(~masks[j]), variant, train.free, tire, n_points, starts,
                                              seed)) for j in folds]
    run = run_units(units, engine, "fit", progress)
    if run.failed:
        raise FitError("fit tasks failed: " + "; ".join(f"{o.name}: {o.error}" for o in run.failed))
    values = run.values()
    x, runs = best_start(values[:len(points)])
    fold_x: list[Array | None] = [None] * len(masks)
    for j, v in zip(folds, values[len(points):]):
        fold_x[j] = v
    return x, runs, fold_x, run
