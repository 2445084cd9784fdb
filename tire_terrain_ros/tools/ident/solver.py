"""Batched bounded Levenberg–Marquardt: many least-squares problems in lockstep.

A :class:`BatchProblem` turns parameter arrays (one value per parameter set)
into weighted residual vectors, many sets per call, so the fit's starts and the
diagnosis' candidates x folds x starts advance together: every iteration costs
one Jacobian call and one call for the trial steps, whatever the number of
problems.

Problems whose prediction needs an inner solve (the load-controlled frame solves
W(delta) = measured load for the deflection of every row) expose that state:
:meth:`BatchProblem.at_state` evaluates at a given state and returns the
residual of the inner equation, and the Jacobian is taken by implicit
differentiation at the solved state (one call, no inner solves), which is both
exact to first order and cheap.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Callable, Hashable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from .params import Param, bounds_of, values_of

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
#: Where an item's perturbations are among all of them: (first, count, perturbed columns, steps).
Layout = tuple[int, int, list[int], Array]
#: Per item with an inner state: (d state / dx, d equation / d state).
Inner = tuple[Array, Array]

#: Forward-difference step in solver coordinates.
FD_STEP = 1e-4
#: Relative forward-difference step of an inner state (the deflection).
STATE_STEP = 1e-6
#: Damping factors tried per iteration.
FACTORS = (0.1, 1.0, 10.0)


@dataclass
class Task:
    """One least-squares problem.

    Attributes:
        key: caller's label, e.g. (candidate, split, start).
        params: free parameters.
        x0: start in solver coordinates.
        fixed: values of names that are not free but differ from the problem's defaults.
        mask: residuals that count in this task's cost (its training rows).
        signature: tasks with equal signatures share switches and may be evaluated in one call.
        block: indices in ``params`` of per-group parameters that each move only their own
            residuals (``owner`` gives, per residual, the index of its block parameter or -1),
            so that one perturbed set gives all their derivatives.
    """

    key: tuple[Hashable, ...]
    params: list[Param]
    x0: Array
    fixed: dict[str, float]
    mask: Mask
    signature: str = ""
    block: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    owner: NDArray[np.int64] | None = None

    def bounds(self) -> tuple[Array, Array]:
        return bounds_of(self.params)

    def values(self, x: Array) -> dict[str, float]:
        out = dict(self.fixed)
        out.update(values_of(self.params, x))
        return out


#: An item to evaluate: the task, its coordinates and its inner state (None: none, or solve for it).
Item = tuple[Task, Array, Array | None]


@dataclass
class TaskResult:
    """Outcome of one task: coordinates, values, training cost, iterations, residuals and inner state."""

    task: Task
    x: Array
    values: dict[str, float]
    cost: float
    iterations: int
    residuals: Array
    state: Array | None = None


class BatchProblem(ABC):
    """Weighted residuals of many parameter sets at once.

    Subclasses set ``n_res`` and implement :meth:`defaults` and :meth:`evaluate`
    (and, with an inner state, ``n_state``, ``res_state`` and :meth:`at_state`).
    """

    n_res: int = 0
    #: Size of the inner state per set (0: none).
    n_state: int = 0
    #: Per residual, the index of the state entry it depends on, or -1.
    res_state: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
    #: Tasks with different signatures may not share a call.
    group_by_signature: bool = True
    fd_step: float = FD_STEP

    @abstractmethod
    def defaults(self) -> dict[str, float]:
        """Every parameter name the problem reads, at its base value."""

    @abstractmethod
    def evaluate(self, values: Mapping[str, Array], state: Array | None = None, slope: Array | None = None
                 ) -> tuple[Array, Array | None]:
        """(sets, n_res) residuals and the solved inner state (sets, n_state) or None.

        ``state`` holds warm starts for the inner solve (nan where none), ``slope`` the derivative of the
        inner equation along the state there (nan where unknown).
        """

    def at_state(self, values: Mapping[str, Array], state: Array) -> tuple[Array, Array]:
        """Residuals (sets, n_res) and inner-equation residuals (sets, n_state) at a given state.

        Raises:
            TypeError: the problem has no inner state.
        """
        raise TypeError(f"{type(self).__name__} has no inner state to evaluate at")


def _values(problem: BatchProblem, defaults: Mapping[str, float], items: Sequence[tuple[Task, Array]]
            ) -> dict[str, Array]:
    values = {k: np.full(len(items), v) for k, v in defaults.items()}
    for j, (task, x) in enumerate(items):
        for k, v in task.values(x).items():
            values[k][j] = v
    return values


def _groups(problem: BatchProblem, tasks: Sequence[Task]) -> list[list[int]]:
    batches: dict[str, list[int]] = defaultdict(list)
    for i, task in enumerate(tasks):
        batches[task.signature if problem.group_by_signature else ""].append(i)
    return list(batches.values())


def evaluate(problem: BatchProblem, items: Sequence[Item],
             defaults: Mapping[str, float] | None = None, slopes: Sequence[Array | None] | None = None
             ) -> tuple[Array, list[Array | None]]:
    """Residual vectors and inner states of (task, x, warm state) items, one call per signature.

    ``slopes``: per item, the inner equation's derivative along the state at the warm start (or None).
    """
    defaults = problem.defaults() if defaults is None else defaults
    out = np.empty((len(items), problem.n_res))
    states: list[Array | None] = [None] * len(items)
    for idx in _groups(problem, [t for t, _, _ in items]):
        values = _values(problem, defaults, [(items[i][0], items[i][1]) for i in idx])
        warm = slope = None
        if problem.n_state:
            warm = np.full((len(idx), problem.n_state), np.nan)
            slope = np.full((len(idx), problem.n_state), np.nan)
            for j, i in enumerate(idx):
                if items[i][2] is not None:
                    warm[j] = items[i][2]
                if slopes is not None and slopes[i] is not None:
                    slope[j] = slopes[i]
        r, s = problem.evaluate(values, warm, slope) if problem.n_state else problem.evaluate(values, warm)
        out[idx] = r
        if s is not None:
            for j, i in enumerate(idx):
                states[i] = s[j]
    return out, states


def _perturbations(task: Task, x: Array, step: float) -> tuple[list[Array], list[int], Array]:
    """Perturbed coordinates: one per non-block parameter, one for all block parameters together."""
    lo, hi = task.bounds()
    h = np.full(len(x), step)
    h = np.where(x + h > hi, -h, h)
    blocks = set(task.block.tolist())
    cols = [j for j in range(len(x)) if j not in blocks]
    points = []
    for j in cols:
        xp = x.copy()
        xp[j] += h[j]
        points.append(xp)
    if task.block.size:
        xp = x.copy()
        xp[task.block] += h[task.block]
        points.append(xp)
    return points, cols, h


def _assemble(task: Task, n_res: int, cols: list[int], h: Array, d: Array, x: Array) -> Array:
    """Jacobian from the differences ``d`` (perturbed minus base residuals, one row per perturbation)."""
    J = np.zeros((n_res, len(x)))
    for k, j in enumerate(cols):
        J[:, j] = d[k] / h[j]
    if task.block.size:
        own = task.owner if task.owner is not None else np.full(n_res, -1)
        has = own >= 0
        J[np.flatnonzero(has), own[has]] = d[len(cols)][has] / h[own[has]]
    return J


def jacobians(problem: BatchProblem, items: Sequence[Item], r0: Sequence[Array],
              defaults: Mapping[str, float] | None = None, inner: list[Inner] | None = None) -> list[Array]:
    """Forward-difference Jacobians of every item; implicit differentiation at the state where there is one.

    With an inner state, ``inner`` (if given) receives per item (d state / dx, d equation / d state), so that
    a caller can predict the state of a nearby point and start its solve there.
    """
    defaults = problem.defaults() if defaults is None else defaults
    layout: list[Layout] = []
    pert_items: list[Item] = []
    for task, x, state in items:
        points, cols, h = _perturbations(task, x, problem.fd_step)
        layout.append((len(pert_items), len(points), cols, h))
        pert_items += [(task, p, state) for p in points]
    if not problem.n_state:
        R, _ = evaluate(problem, pert_items, defaults)
        return [_assemble(t, problem.n_res, cols, h, R[s:s + n] - r0[i], x)
                for i, ((t, x, _), (s, n, cols, h)) in enumerate(zip(items, layout))]
    return _implicit_jacobians(problem, items, layout, pert_items, defaults, inner)


def _implicit_jacobians(problem: BatchProblem, items: Sequence[Item], layout: list[Layout],
                        pert_items: list[Item], defaults: Mapping[str, float], inner: list[Inner] | None
                        ) -> list[Array]:
    """d rho/dx - d rho/d state * (dE/dx) / (dE/d state), every partial at the solved state."""
    n = len(items)
    # evaluation sets: the items themselves, their state perturbed, and every parameter perturbation
    all_items = [(t, x, s) for t, x, s in items]
    all_items += [(t, x, s) for t, x, s in items]
    all_items += pert_items
    states = np.array([s for _, _, s in all_items], dtype=float)
    hs = STATE_STEP * np.maximum(np.abs(states[n:2 * n]), 1e-12)
    states[n:2 * n] += hs
    rho = np.empty((len(all_items), problem.n_res))
    eq = np.empty((len(all_items), problem.n_state))
    for idx in _groups(problem, [t for t, _, _ in all_items]):
        values = _values(problem, defaults, [(all_items[i][0], all_items[i][1]) for i in idx])
        rho[idx], eq[idx] = problem.at_state(values, states[idx])
    out = []
    res_state = problem.res_state
    has = res_state >= 0
    for i, ((task, x, _), (start, count, cols, h)) in enumerate(zip(items, layout)):
        d_rho_state = (rho[n + i] - rho[i])[has] / hs[i][res_state[has]]
        d_eq_state = (eq[n + i] - eq[i]) / hs[i]
        safe = np.where(np.abs(d_eq_state) > 1e-300, d_eq_state, np.inf)
        rows = slice(2 * n + start, 2 * n + start + count)
        d_rho = rho[rows] - rho[i]
        d_eq = eq[rows] - eq[i]
        d_total = d_rho.copy()
        d_total[:, has] -= d_rho_state[None, :] * (d_eq[:, res_state[has]] / safe[res_state[has]][None, :])
        out.append(_assemble(task, problem.n_res, cols, h, d_total, x))
        if inner is not None:
            d_state = np.zeros((problem.n_state, len(x)))
            for k, j in enumerate(cols):
                d_state[:, j] = -d_eq[k] / h[j] / safe
            inner.append((d_state, d_eq_state))
    return out


def _step(J: Array, r: Array, lam: float, x: Array, lo: Array, hi: Array) -> Array:
    """Bounded Levenberg–Marquardt step: coordinates pinned at a bound they push against are held."""
    A = J.T @ J
    g = J.T @ r
    diag = np.maximum(np.diag(A), 1e-12 * max(float(np.max(np.diag(A), initial=0.0)), 1e-300))
    free = np.ones(len(x), dtype=bool)
    delta = np.zeros(len(x))
    for _ in range(3):
        idx = np.flatnonzero(free)
        if idx.size == 0:
            break
        M = A[np.ix_(idx, idx)] + lam * np.diag(diag[idx])
        try:
            delta_free = -np.linalg.solve(M, g[idx])
        except np.linalg.LinAlgError:
            delta_free = -np.linalg.lstsq(M, g[idx], rcond=None)[0]
        delta = np.zeros(len(x))
        delta[idx] = delta_free
        pushing = ((x <= lo + 1e-12) & (delta < 0)) | ((x >= hi - 1e-12) & (delta > 0))
        if not (pushing & free).any():
            break
        free &= ~pushing
    return np.clip(x + delta, lo, hi)


def _cost(r: Array, mask: Mask) -> float:
    v = r[mask]
    return 0.5 * float(np.sum(v * v)) if np.all(np.isfinite(v)) else np.inf


def solve_batch(problem: BatchProblem, tasks: Sequence[Task], max_iter: int = 30, rtol: float = 1e-6,
                progress: Callable[[float], None] | None = None) -> list[TaskResult]:
    """Fit every task by bounded Levenberg–Marquardt, all in lockstep.

    Per iteration: one Jacobian call for the active tasks, then one call that tries
    :data:`FACTORS` damping values per task; the best trial is kept if it lowers the
    cost. A task stops when its relative gain drops below ``rtol`` or three trials in
    a row fail. Non-finite residuals count as an infinite cost (the step backs off).
    """
    defaults = problem.defaults()
    n = len(tasks)
    bounds = [t.bounds() for t in tasks]
    x = [np.clip(t.x0.astype(float), lo, hi) for t, (lo, hi) in zip(tasks, bounds)]
    r_all, states = evaluate(problem, [(t, xi, None) for t, xi in zip(tasks, x)], defaults)
    cost = np.array([_cost(r_all[i], t.mask) for i, t in enumerate(tasks)])
    lam = np.full(n, 1e-2)
    fails = np.zeros(n, dtype=int)
    done = np.array([len(t.x0) == 0 for t in tasks])
    iterations = np.zeros(n, dtype=int)
    for it in range(max_iter):
        active = np.flatnonzero(~done & np.isfinite(cost))
        if progress is not None:
            progress(it / max_iter)
        if active.size == 0:
            break
        items = [(tasks[i], x[i], states[i]) for i in active]
        inner: list[Inner] | None = [] if problem.n_state else None
        Js = jacobians(problem, items, [r_all[i] for i in active], defaults, inner)
        trials, slopes = [], []
        for k, (i, J) in enumerate(zip(active, Js)):
            t, (lo, hi) = tasks[i], bounds[i]
            Jm, rm = J[t.mask], r_all[i][t.mask]
            Jm = np.where(np.isfinite(Jm), Jm, 0.0)
            for f in FACTORS:
                step = _step(Jm, rm, lam[i] * f, x[i], lo, hi)
                warm, slope = states[i], None
                if inner is not None and states[i] is not None:  # first-order prediction of the trial's state
                    d_state, slope = inner[k]
                    guess = states[i] + np.where(np.isfinite(d_state), d_state, 0.0) @ (step - x[i])
                    warm = np.where(guess > 0, guess, states[i])
                trials.append((t, step, warm))
                slopes.append(slope)
        RT, ST = evaluate(problem, trials, defaults, slopes)
        m = len(FACTORS)
        for k, i in enumerate(active):
            t = tasks[i]
            costs = [_cost(RT[m * k + j], t.mask) for j in range(m)]
            best = int(np.argmin(costs))
            iterations[i] = it + 1
            if costs[best] < cost[i]:
                gain = (cost[i] - costs[best]) / max(cost[i], 1e-300)
                x[i], cost[i], r_all[i], states[i] = trials[m * k + best][1], costs[best], RT[m * k + best], \
                    ST[m * k + best]
                lam[i] = max(lam[i] * FACTORS[best] / 3.0, 1e-9)
                fails[i] = 0
                if gain < rtol:
                    done[i] = True
            else:
                lam[i] *= 100.0
                fails[i] += 1
                if fails[i] >= 3:
                    done[i] = True
    if progress is not None:
        progress(1.0)
    return [TaskResult(t, x[i], t.values(x[i]), float(cost[i]), int(iterations[i]), r_all[i].copy(),
                       None if states[i] is None else np.array(states[i]))
            for i, t in enumerate(tasks)]


def latin_starts(params: Sequence[Param], count: int, seed: int, first: Array | None = None) -> list[Array]:
    """``count`` start points: ``first`` (default the params' starts), then a Latin hypercube over their boxes."""
    x0 = np.array([float(p.to_x(p.start)) for p in params]) if first is None else np.asarray(first, dtype=float)
    out = [x0]
    if count > 1 and len(params):
        unit = qmc.LatinHypercube(d=len(params), seed=seed).random(count - 1)
        boxes = np.array([p.start_box_x() for p in params])
        for u in unit:
            out.append(boxes[:, 0] + u * (boxes[:, 1] - boxes[:, 0]))
    return out[:max(count, 1)]


def best_by(results: Sequence[TaskResult], key: Callable[[TaskResult], object]) -> dict[object, TaskResult]:
    """Lowest-cost result per ``key(result)`` (e.g. the best start of each split)."""
    best: dict[object, TaskResult] = {}
    for res in results:
        k = key(res)
        if k not in best or res.cost < best[k].cost:
            best[k] = res
    return best
