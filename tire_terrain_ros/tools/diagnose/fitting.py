"""Fitting stages of the diagnosis: the baseline and every candidate on all data and on each fold.

Every model (the base model, a candidate, a pair) is fitted on the training
units of each fold and predicts the fold's held-out units, so each row's
held-out residual comes from a fit that never saw its unit. The baseline is
fitted from several starts on every split (never warm-started from the fit to
all data, which has seen the held-out units); a candidate starts from the same
split's baseline with the effect off, plus its own starts. All tasks of a stage
advance together (:func:`..ident.solver.solve_batch`).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from ...model import TireParams
from ..ident.params import Param, x_of
from ..ident.solver import Task, TaskResult, best_by, evaluate, solve_batch
from .candidates import Candidate, base_parameters, zero_parameters
from .forward import ForwardModel, SteadyModel
from .samples import Measured

Array = NDArray[np.float64]

BASE_STARTS = 4
BASE_ITERATIONS = 40
CANDIDATE_ITERATIONS = 30


class Runner:
    """Builds and solves the tasks of one diagnosis (all folds of many models together)."""

    def __init__(self, data: Measured, base: TireParams, model: ForwardModel, folds: list[list[str]],
                 zero_mode: str, seed: int, progress: Callable[[str, float], None]) -> None:
        self.data, self.base, self.model, self.folds, self.seed = data, base, model, folds, seed
        self.zero_mode = zero_mode
        self.progress = progress
        self.base_params = base_parameters(base, lateral="side_force" in model.components)
        units = model.units
        self.splits: list[tuple[str, NDArray[np.bool_], list[str]]] = [("all", np.ones(len(data), dtype=bool), [])]
        for f, test in enumerate(folds):
            self.splits.append((f"fold{f}", ~np.isin(units, test), list(test)))

    # -- tasks
    def nuisances(self, train: NDArray[np.bool_]) -> list[Param]:
        """Sinkage-zero nuisances of the training units of a split."""
        keep = [u for u in self.model.unit_names if np.any(train & (self.model.units == u))]
        frame = self.model.frame
        return zero_parameters(self.data, self.zero_mode, frame, self.model.units, keep)

    def task(self, key: tuple[str, str, int], params: list[Param], x0: Array, train: NDArray[np.bool_], signature: str,
             fixed: dict[str, float] | None = None) -> Task:
        names = [p.name for p in params]
        block = np.array([i for i, n in enumerate(names) if n.startswith("sinkage_zero[")], dtype=np.int64)
        owner = None
        if block.size:
            index = {self.model.unit_names.index(names[i][13:-1]): i for i in block}
            owner = np.array([index.get(int(u), -1) for u in self.model.res_unit], dtype=np.int64)
        return Task(key, params, np.asarray(x0, dtype=float), dict(fixed or {}), train[self.model.res_row],
                    signature, block, owner)

    def starts(self) -> list[Array]:
        """Base-parameter starts: the config, the config rescaled to the data, and Latin-hypercube ones."""
        x0 = x_of(self.base_params)
        starts = [x0]
        factor = self._stiffness_factor()
        if factor is not None:
            starts.append(np.array([x + math.log(factor) if p.log else x for p, x in zip(self.base_params, x0)]))
        ref = starts[-1]
        unit = qmc.LatinHypercube(d=len(self.base_params), seed=self.seed).random(max(BASE_STARTS - len(starts), 0))
        for u in unit:  # stiffnesses within a factor 4 of the reference, mu over 0.15-1.05
            starts.append(np.array([r + (2.0 * ui - 1.0) * math.log(4.0) if p.log else float(p.to_x(0.15 + 0.9 * ui))
                                    for p, r, ui in zip(self.base_params, ref, u)]))
        return starts[:BASE_STARTS]

    def _stiffness_factor(self) -> float | None:
        """Common stiffness factor that makes the config match the data's median load (or sinkage)."""
        model = self.model
        values = {k: np.array([v]) for k, v in model.defaults().items()}
        r, _ = model.evaluate(values)
        pred = model.by_component(r[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            if "load" in pred:  # predicted load = measured + residual; load is linear in the stiffness scale
                obs = self.data.values["load"]
                ratio = obs / (obs + pred["load"])
            elif "sinkage" in pred:  # delta ~ k^(-2/3) at a given load
                obs = self.data.values["sinkage"]
                ratio = ((obs + pred["sinkage"]) / obs) ** 1.5
            else:
                return None
        ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
        factor = float(np.median(ratio)) if ratio.size else math.nan
        return factor if math.isfinite(factor) and factor > 0 and abs(math.log(factor)) > 1e-3 else None

    # -- stages
    def baseline(self) -> dict[str, TaskResult]:
        tasks = []
        for split, train, _ in self.splits:
            offs = self.nuisances(train)
            for s, x0 in enumerate(self.starts()):
                x = np.concatenate([x0, x_of(offs)])
                tasks.append(self.task(("baseline", split, s), self.base_params + offs, x, train, ""))
        results = solve_batch(self.model, tasks, max_iter=BASE_ITERATIONS,
                              progress=lambda f: self.progress("baseline fits", f))
        return {k: v for k, v in best_by(results, lambda r: r.task.key[1]).items()}  # type: ignore[misc]

    def fit(self, combos: Sequence[tuple[str, list[Candidate]]], warm: dict[str, dict[str, TaskResult]],
            stage: str) -> dict[str, dict[str, TaskResult]]:
        """Fit each combination of candidates on every split, warm-started from ``warm[name][split]``."""
        tasks = []
        for name, cands in combos:
            extra = [p for c in cands for p in c.params]
            starts = cands[0].starts if len(cands) == 1 else [{}]
            for split, train, _ in self.splits:
                params = self.base_params + extra + self.nuisances(train)
                for k, own in enumerate(starts):
                    start = {**warm[name][split].values, **own}
                    tasks.append(self.task((name, split, k), params, x_of(params, start), train, name))
        results = solve_batch(self.model, tasks, max_iter=CANDIDATE_ITERATIONS,
                              progress=lambda f: self.progress(stage, f))
        best = best_by(results, lambda r: r.task.key[:2])
        nulls = {name: {k: v for c in cands for k, v in c.null.items()} for name, cands in combos}
        out: dict[str, dict[str, TaskResult]] = {}
        for (name, split), res in best.items():  # type: ignore[misc]
            ref = warm[name][split]
            if res.cost > ref.cost:  # a nested model never needs to fit worse: fall back to its start model
                values = {**nulls[name], **ref.values}
                res = TaskResult(res.task, x_of(res.task.params, values), values, ref.cost, res.iterations,
                                 ref.residuals, ref.state)
            out.setdefault(name, {})[split] = res
        return out

    def heldout(self, fits: dict[str, dict[str, TaskResult]]) -> dict[str, Array]:
        """Held-out residual vector of each model: every row predicted by the fold that did not see its unit.

        With a sinkage zero per unit, a held-out unit's own zero is unknown to the fold. In the load frame it
        is that unit's sinkage level, set from its own sinkage rows (their mean residual removed, then the
        rows evaluated again, so that ruts follow the zero): a constant per unit, which no model's shape can
        use, and the unknown surface level of a test day on a test bed. In the sinkage frame, where the zero
        moves the deflection itself, it takes the mean of the training units' fitted zeros.
        """
        model = self.model
        out = {name: np.zeros(model.n_res) for name in fits}
        per_unit = self.zero_mode == "unit" and isinstance(model, SteadyModel)
        items, where = [], []
        for name, per_split in fits.items():
            for f, test in enumerate(self.folds):
                res = per_split[f"fold{f}"]
                m = np.isin(model.units, test)[model.res_row]
                if per_unit:
                    zeros = [v for k, v in res.values.items() if k.startswith("sinkage_zero[")]
                    fill = float(np.mean(zeros)) if zeros else 0.0
                    values = {**res.values, **{f"sinkage_zero[{u}]": fill for u in test}}
                    items.append((Task(res.task.key, [], np.zeros(0), values, res.task.mask, res.task.signature),
                                  np.zeros(0), res.state))
                    where.append((name, m, list(test)))
                else:
                    out[name][m] = res.residuals[m]
        if not items:
            return out
        R, _ = evaluate(model, items)
        if self.profiled:
            again = []
            sink = model.res_component == "sinkage"
            for (task, x, state), r, (_, m, test) in zip(items, R, where):
                values = dict(task.fixed)
                for u in test:
                    sel = m & sink & (model.res_unit == model.unit_names.index(u))
                    if sel.any():  # residual = (predicted - measured) / sigma; the zero adds to the prediction
                        values[f"sinkage_zero[{u}]"] -= float(np.mean(r[sel])) * model.sigma["sinkage"]
                again.append((Task(task.key, [], x, values, task.mask, task.signature), x, state))
            R, _ = evaluate(model, again)
        for r, (name, m, _) in zip(R, where):
            out[name][m] = r[m]
        return out

    @property
    def profiled(self) -> bool:
        """A held-out unit's sinkage zero is set from its own sinkage rows (see :meth:`heldout`)."""
        return bool(self.zero_mode == "unit" and isinstance(self.model, SteadyModel) and self.model.frame == "load"
                    and "sinkage" in self.model.components)
