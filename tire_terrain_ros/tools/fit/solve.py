"""Solve a fit problem: bounded multi-start least squares, intervals, validation.

The optimum is the best of several trust-region (scipy ``least_squares``,
'trf') runs from a Latin-hypercube spread of starts. Uncertainty is the
linearised covariance (J^T J)^-1 s^2 at the optimum with s^2 = RSS/(m - n),
computed through an SVD so that directions the data do not determine (for
ratios, the common scale of the stiffnesses) are reported as such instead of
as numbers. Validation refits on part of the data and predicts the rest.
"""
from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats
from scipy.stats import qmc

from ...model import TireParams
from .problem import (MAX_DEFLECTION_R, MAX_NUISANCE_DEFLECTION_R, MIN_DEFLECTION_R, QUANTITIES, TRACTOR_LOAM,
                      FitData, FitError, FitProblem, base_params, evaluate, load_fit_data, row_deflections)

Array = NDArray[np.float64]

#: Singular values below this fraction of the largest mark directions the data do not determine.
NULL_RTOL = 1e-6
#: StartRun.status of a start skipped because the model is not finite there.
NOT_FINITE = -10
#: Relative change of an identified value, or fraction of its 95 % half-width, tolerated on a finer grid.
GRID_RTOL = 0.01
GRID_HALF_WIDTH_FRACTION = 0.1


@dataclass(frozen=True)
class Estimate:
    """A fitted unknown with its 95 % interval.

    Attributes:
        name, kind, unit: as in :class:`FreeParameter` ('ratio', 'compliance' for derived quantities).
        value: best estimate [unit].
        lower95, upper95: 95 % interval (multiplicative for stiffnesses, clipped to the
            bounds); 0/inf (or +-inf) if unidentified.
        identified: False when the value lies along a direction the data do not determine.
        at_bound: the optimum sits on a bound, so the interval is not meaningful.
    """

    name: str
    kind: str
    unit: str
    value: float
    lower95: float
    upper95: float
    identified: bool = True
    at_bound: bool = False

    @property
    def well_determined(self) -> bool:
        """Identified, not at a bound, and the interval spans less than a factor 10 (or +-100 %)."""
        if not self.identified or self.at_bound:
            return False
        if self.kind in ("stiffness", "ratio"):
            return self.upper95 / self.lower95 < 10.0
        return (self.upper95 - self.lower95) < 2.0 * abs(self.value) or self.kind in ("offset", "deflection")


@dataclass(frozen=True)
class GroupRms:
    """Residual RMS of one quantity in one data group (training rows of the fit)."""

    group: str
    quantity: str
    unit: str
    n: int
    rms: float
    rms_normalized: float


@dataclass(frozen=True)
class StartRun:
    """One start of the multi-start search."""

    cost: float
    nfev: int
    status: int
    reached_best: bool


@dataclass(frozen=True)
class GridCheck:
    """Refit on a finer contact-arc grid, compared with the fit."""

    n_points: int
    n_points_check: int
    max_rel_change: float
    max_change_half_widths: float
    passed: bool


@dataclass(frozen=True)
class Validation:
    """Prediction of rows the fit did not see.

    Attributes:
        kind: 'holdout' or 'kfold'.
        spec: the hold-out spec, or 'K folds by <unit>'.
        n_test: rows predicted.
        quantities: quantity -> {n, unit, rms, baseline_rms, rms_normalized, baseline_normalized,
            not_finite (predictions outside the model's domain, left out of the RMS)}.
        rms_normalized: RMS of (prediction - measured)/spread over all predicted values.
        baseline_normalized: the same for the trivial prediction 'training mean of the quantity'.
        prediction: quantity -> predicted value per data row (nan where not predicted).
        test_mask: rows predicted (held out in some fit).
        fold_values: fitted model values of each fold's fit.
        notes: how unseen groups' nuisances were predicted.
    """

    kind: str
    spec: str
    n_test: int
    quantities: Mapping[str, Mapping[str, float]]
    rms_normalized: float
    baseline_normalized: float
    prediction: Mapping[str, Array]
    test_mask: NDArray[np.bool_]
    fold_values: tuple[Mapping[str, float], ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def beats_baseline(self) -> bool:
        """The model predicts the held-out values better than the training mean does."""
        return self.rms_normalized < self.baseline_normalized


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


# ----------------------------------------------------------------------------- solving


def solve(problem: FitProblem, starts: int = 8, seed: int = 0, max_nfev: int = 200) -> tuple[Array, list[StartRun]]:
    """Best of ``starts`` bounded least-squares runs; the first starts at the initial values.

    Random starts are a Latin hypercube over each unknown's start box (log space for
    stiffnesses); sinkage offsets always start at 0, the assumed zero. Starts where
    the model is not finite are skipped (status :data:`NOT_FINITE`).

    Raises:
        FitError: the model is not finite at any start.
    """
    lower, upper = problem.bounds()
    x0 = problem.x_initial()
    box_lo = np.array([float(p.to_x(p.start_lower)) for p in problem.params])
    box_hi = np.array([float(p.to_x(p.start_upper)) for p in problem.params])
    points = [x0]
    if starts > 1:
        unit = qmc.LatinHypercube(d=len(x0), seed=seed).random(starts - 1)
        for u in unit:
            x = box_lo + u * (box_hi - box_lo)
            x = np.where([p.kind == "offset" for p in problem.params], x0, x)
            points.append(np.clip(x, lower, upper))
    runs, info = [], []
    for x in points:
        if not np.all(np.isfinite(problem.residuals(x))):
            info.append(StartRun(math.inf, 0, NOT_FINITE, False))  # outside the model's domain
            continue
        res = optimize.least_squares(problem.residuals, x, jac=problem.jacobian, bounds=(lower, upper),
                                     x_scale=problem.x_scale(), method="trf", max_nfev=max_nfev)
        runs.append(res)
        info.append(StartRun(float(res.cost), int(res.nfev), int(res.status), False))
    if not runs:
        raise FitError(f"the model gives non-finite forces at all {len(points)} starts (e.g. a locked wheel with "
                       "k_w_perp >> k_w_par, where friction cannot bound the drag); change the base values")
    best = min(runs, key=lambda r: r.cost)
    tol = 1e-6 * best.cost + 1e-12
    info = [StartRun(i.cost, i.nfev, i.status, bool(i.cost <= best.cost + tol)) for i in info]
    return np.asarray(best.x, dtype=float), info


@dataclass(frozen=True)
class _Stats:
    cov: Array
    half: Array
    identified: NDArray[np.bool_]
    correlation: Array
    null_vectors: Array
    s2: float
    dof: int
    t95: float
    shown: list[tuple[str, Array]]


SCALE_REASON = "the common scale of the stiffnesses: the data are ratios to the load"
EXCHANGE_REASON = ("isotropic compliance moves between tyre and terrain springs without changing any force: "
                   "forces depend on s_f_par + s_w, s_f_perp + s_w and s_w_par - s_w_perp only "
                   "(s = 1/k, s_w = (s_w_par + s_w_perp)/2)")
FLAT_REASON = "the residuals do not change along it (below 1e-6 of the best-determined direction)"


def _structural(problem: FitProblem, x: Array) -> list[tuple[str, Array, Array]]:
    """Exact invariances of the model: (reason, finite step x' from x, tangent at x)."""
    out = []
    logs = np.array([p.log for p in problem.params], dtype=float)
    if logs.any():
        out.append((SCALE_REASON, x + 0.1 * logs, logs))
    idx = {p.name: j for j, p in enumerate(problem.params)}
    if all(n in idx for n in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")):
        comp = {n: math.exp(-x[idx[n]]) for n in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")}
        eps = 0.05 * min(comp["k_f_par"], comp["k_f_perp"])
        step, tangent = x.copy(), np.zeros(len(x))
        for n, sign in (("k_w_par", 1.0), ("k_w_perp", 1.0), ("k_f_par", -1.0), ("k_f_perp", -1.0)):
            step[idx[n]] = -math.log(comp[n] + sign * eps)
            tangent[idx[n]] = -sign / comp[n]  # d log k = -ds / s
        out.append((EXCHANGE_REASON, step, tangent))
    return out


def _null_directions(problem: FitProblem, x: Array, js: Array) -> tuple[Array, list[tuple[str, Array]]]:
    """Directions (scaled coordinates) the data do not determine.

    Candidates are the model's exact invariances (common stiffness scale; the
    tyre-terrain compliance exchange when all four stiffnesses are free), tested
    with a finite step, because the forward-difference Jacobian carries noise from
    stick-slip kinks on the grid; then SVD directions below :data:`NULL_RTOL`.

    Returns:
        An orthonormal basis (one direction per row) and (reason, direction) pairs to show.
    """
    _, sv, vt = np.linalg.svd(js, full_matrices=False)
    top = sv[0] if sv.size and sv[0] > 0 else 1.0
    scale = problem.x_scale()
    basis: list[Array] = []
    shown: list[tuple[str, Array]] = []

    def add(v: Array, reason: str, tol: float) -> None:
        w = v.copy()
        for b in basis:
            w = w - (b @ w) * b
        if np.linalg.norm(w) > tol:  # not (a noisy copy of) a direction already found
            basis.append(w / np.linalg.norm(w))
            shown.append((reason, np.where(np.abs(v) < 1e-3, 0.0, v)))

    r0 = problem.residuals(x)
    for reason, step, tangent in _structural(problem, x):
        r1 = problem._stack(problem.predict(step[None, :]))[0]
        if np.linalg.norm(r1 - r0) < NULL_RTOL * top * np.linalg.norm((step - x) / scale):
            u = tangent / scale
            add(u / np.linalg.norm(u), reason, 1e-6)
    for v, s in zip(vt, sv):
        if s < NULL_RTOL * top:
            add(np.where(np.abs(v) < 1e-3, 0.0, v), FLAT_REASON, 0.1)
    if not basis:
        return np.zeros((0, len(x))), shown
    return np.array(basis), shown


def _statistics(problem: FitProblem, x: Array) -> _Stats:
    r = problem.residuals(x)
    J = problem.jacobian(x)
    m, n = J.shape
    dof = m - n
    s2 = float(r @ r) / dof
    scale = problem.x_scale()
    js = J * scale
    null, shown = _null_directions(problem, x, js)
    # basis of the determined subspace, and the covariance within it
    if null.shape[0]:
        u, _, _ = np.linalg.svd(np.eye(n) - null.T @ null)
        basis = u[:, : n - null.shape[0]]
    else:
        basis = np.eye(n)
    jq = js @ basis
    cov_q = np.linalg.pinv(jq.T @ jq, rcond=1e-15) * s2
    cov_s = basis @ cov_q @ basis.T
    null[np.abs(null) < 1e-9] = 0.0
    identified = ~np.any(np.abs(null) > 1e-6, axis=0)
    big = s2 / max(float(np.linalg.norm(js, 2)) * NULL_RTOL, 1e-300) ** 2
    cov_reg = cov_s + null.T @ null * big
    sd = np.sqrt(np.maximum(np.diag(cov_reg), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_reg / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = 0.0
    np.fill_diagonal(corr, 1.0)
    cov = cov_s * np.outer(scale, scale)
    t95 = float(stats.t.ppf(0.975, dof))
    half = t95 * np.sqrt(np.maximum(np.diag(cov), 0.0))
    half[~identified] = np.inf
    null_x = null * scale[None, :] if null.size else null
    return _Stats(cov, half, identified, np.clip(corr, -1.0, 1.0), null_x, s2, dof, t95, shown)


def _fix_scale(problem: FitProblem, x: Array, st: _Stats) -> tuple[Array, str | None]:
    """Place an undetermined common stiffness scale at the starting values' geometric mean.

    Along that direction the residuals are exactly constant, so the choice is a
    convention, stated in the report, not a result.
    """
    if not any(reason == SCALE_REASON for reason, _ in st.shown):
        return x, None
    logs = np.array([p.log for p in problem.params])
    x = x.copy()
    x[logs] += float(np.mean(problem.x_initial()[logs]) - np.mean(x[logs]))
    names = ", ".join(p.name for p in problem.params if p.log)
    return x, (f"the data fix only ratios of {names}; their common scale is set so that their geometric "
               "mean equals the starting values' (base config); fit load data to determine it")


def _estimates(problem: FitProblem, x: Array, st: _Stats) -> list[Estimate]:
    lower, upper = problem.bounds()
    out = []
    for j, p in enumerate(problem.params):
        tol = 1e-6 * p.scale
        at_bound = bool(x[j] - lower[j] < tol or upper[j] - x[j] < tol)
        with np.errstate(over="ignore"):  # linearised interval, clipped to the bounds
            lo = float(p.to_value(max(x[j] - st.half[j], lower[j])))
            hi = float(p.to_value(min(x[j] + st.half[j], upper[j])))
        if not st.identified[j]:
            lo, hi = (0.0, math.inf) if p.log else (-math.inf, math.inf)
        out.append(Estimate(p.name, p.kind, p.unit, float(p.to_value(x[j])), lo, hi, bool(st.identified[j]),
                            at_bound))
    return out


def _derived_candidates(problem: FitProblem, scale_free: bool) -> list[tuple[str, str, str, Any]]:
    """(name, kind, unit, f(x)) of combinations that may be determined when parameters are not.

    Dimensionless forms of the series stiffnesses only when the scale is undetermined.
    """
    idx = {p.name: j for j, p in enumerate(problem.params)}
    logs = [p.name for p in problem.params if p.log]
    out: list[tuple[str, str, str, Any]] = []
    for a in range(len(logs)):
        for b in range(a + 1, len(logs)):
            ja, jb = idx[logs[a]], idx[logs[b]]
            out.append((f"{logs[a]}/{logs[b]}", "ratio", "1", lambda x, ja=ja, jb=jb: math.exp(x[ja] - x[jb])))
    if all(n in idx for n in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")):
        def comp(x: Array, n: str) -> float:
            return math.exp(-x[idx[n]])

        def s_w(x: Array) -> float:
            return 0.5 * (comp(x, "k_w_par") + comp(x, "k_w_perp"))

        def k_par(x: Array) -> float:
            return 1.0 / (comp(x, "k_f_par") + s_w(x))

        def k_perp(x: Array) -> float:
            return 1.0 / (comp(x, "k_f_perp") + s_w(x))

        def aniso(x: Array) -> float:
            return comp(x, "k_w_par") - comp(x, "k_w_perp")

        if scale_free:
            out += [("k_par_series/k_perp_series", "ratio", "1", lambda x: k_par(x) / k_perp(x)),
                    ("(s_w_par-s_w_perp)*k_perp_series", "ratio-signed", "1", lambda x: aniso(x) * k_perp(x))]
        else:
            out += [("k_par_series", "stiffness", "N/m per rad", k_par),
                    ("k_perp_series", "stiffness", "N/m per rad", k_perp),
                    ("s_w_par-s_w_perp", "compliance", "m rad/N", aniso)]
    return out


def _derived(problem: FitProblem, x: Array, st: _Stats) -> list[Estimate]:
    """Combinations the data still determine when some parameters are not (delta method)."""
    if not st.null_vectors.size:
        return []
    out = []
    scale_free = any(reason == SCALE_REASON for reason, _ in st.shown)
    for name, kind, unit, f in _derived_candidates(problem, scale_free):
        value = f(x)
        g = np.zeros(len(x))
        for j in range(len(x)):
            h = 1e-6 * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            g[j] = (f(xp) - f(xm)) / (2.0 * h)
        if np.linalg.norm(g) == 0.0 or np.max(np.abs(st.null_vectors @ g)) > 1e-4 * np.linalg.norm(g):
            continue
        sd = math.sqrt(max(float(g @ st.cov @ g), 0.0))
        if kind in ("ratio", "stiffness"):
            rel = sd / value
            out.append(Estimate(name, "ratio" if kind == "ratio" else "stiffness", unit, value,
                                value * math.exp(-st.t95 * rel), value * math.exp(st.t95 * rel)))
        else:
            out.append(Estimate(name, kind, unit, value, value - st.t95 * sd, value + st.t95 * sd))
    return out


def _describe_null(problem: FitProblem, st: _Stats) -> list[str]:
    out = []
    for reason, v in st.shown:
        terms = [f"{v[j]:+.2f} {'log ' if p.log else ''}{p.name}" for j, p in enumerate(problem.params)
                 if abs(v[j]) >= 0.005]
        out.append(f"not determined by the data: {' '.join(terms)} ({reason})")
    return out


def _group_rms(problem: FitProblem, x: Array) -> list[GroupRms]:
    data = problem.data
    pred = problem.predict(x[None, :])
    out = []
    for q, obs in data.observed.items():
        for g in data.groups:
            sel = (data.group == g) & np.isfinite(obs)
            if sel.any():
                e = pred[q][0, sel] - obs[sel]
                out.append(GroupRms(g, q, QUANTITIES[q], int(sel.sum()), float(np.sqrt(np.mean(e ** 2))),
                                    float(np.sqrt(np.mean((e / data.sigma[q][sel]) ** 2)))))
    return out


def _grid_check(problem: FitProblem, x: Array, st: _Stats) -> GridCheck:
    fine = problem.with_grid(2 * problem.n_points - 1, 2 * problem.press_points - 1)
    lower, upper = problem.bounds()
    res = optimize.least_squares(fine.residuals, x, jac=fine.jacobian, bounds=(lower, upper),
                                 x_scale=problem.x_scale(), method="trf", max_nfev=100)
    ident = st.identified & np.isfinite(st.half)
    dx = np.abs(res.x - x)
    values = np.array([float(p.to_value(v)) for p, v in zip(problem.params, x)])
    fine_values = np.array([float(p.to_value(v)) for p, v in zip(problem.params, res.x)])
    rel = np.abs(fine_values - values) / np.maximum(np.abs(values), [p.scale for p in problem.params])
    rel = np.where([p.nuisance for p in problem.params], 0.0, rel)
    with np.errstate(divide="ignore", invalid="ignore"):
        halves = np.where(ident & (st.half > 0), dx / st.half, 0.0)
    max_rel = float(np.max(rel[ident], initial=0.0))
    max_half = float(np.max(halves, initial=0.0))
    return GridCheck(problem.n_points, fine.n_points, max_rel, max_half,
                     bool(max_rel <= GRID_RTOL or max_half <= GRID_HALF_WIDTH_FRACTION))


# ----------------------------------------------------------------------------- validation


def holdout_mask(data: FitData, spec: str) -> NDArray[np.bool_]:
    """Rows selected by a hold-out spec (the rows to predict).

    Spec: criteria joined by ';', each one of ``slip:V,V,...`` (the data's slip
    convention, matched within 0.01) or ``slip:LO..HI``, ``group:G,G``, ``bn:V,V``,
    ``deflection:LO..HI`` [m].

    Raises:
        FitError: malformed spec, or a spec selecting no row or every row.
    """
    mask = np.zeros(len(data), dtype=bool)
    for part in (p.strip() for p in spec.split(";") if p.strip()):
        key, _, arg = part.partition(":")
        key = key.strip().lower()
        if key == "group":
            names = [g.strip() for g in arg.split(",") if g.strip()]
            unknown = [g for g in names if g not in data.groups]
            if unknown:
                raise FitError(f"hold-out group(s) {', '.join(unknown)} not in the data ({', '.join(data.groups)})")
            mask |= np.isin(data.group, names)
        elif key in ("slip", "bn", "deflection"):
            column = {"slip": data.slip_data, "bn": data.covariate, "deflection": data.deflection_m}[key]
            mask |= _match(column, arg, part, 0.01 if key == "slip" else 1e-9)
        else:
            raise FitError(f"hold-out spec {part!r}: use slip:, group:, bn: or deflection:")
    if not mask.any():
        raise FitError(f"hold-out spec {spec!r} selects no row")
    if mask.all():
        raise FitError(f"hold-out spec {spec!r} selects every row; nothing is left to fit")
    return mask


def _match(column: Array, arg: str, part: str, tol: float) -> NDArray[np.bool_]:
    rng = re.fullmatch(r"\s*(-?[0-9.eE+-]+)\s*\.\.\s*(-?[0-9.eE+-]+)\s*", arg)
    try:
        if rng:
            lo, hi = float(rng.group(1)), float(rng.group(2))
            return (column >= lo) & (column <= hi)
        values = [float(v) for v in arg.split(",") if v.strip()]
    except ValueError:
        raise FitError(f"hold-out spec {part!r}: expected numbers or LO..HI") from None
    if not values:
        raise FitError(f"hold-out spec {part!r}: no value given")
    return np.any([np.abs(column - v) <= tol * max(1.0, abs(v)) for v in values], axis=0)


def kfold_masks(data: FitData, k: int, by: str = "auto") -> tuple[str, list[NDArray[np.bool_]]]:
    """Test masks of k folds over conditions, dealt round-robin in sorted order.

    ``by``: 'slip' (slip levels of steady rows; press rows always train), 'group',
    'row', or 'auto' (slip when there are at least k slip levels, else row).

    Raises:
        FitError: k < 2 or fewer conditions than folds.
    """
    if k < 2:
        raise FitError(f"--kfold must be >= 2 (got {k})")
    steady = data.kind == "steady"
    levels = np.unique(np.round(data.slip_data[steady], 2)) if steady.any() else np.array([])
    if by == "auto":
        by = "slip" if levels.size >= k else "row"
    if by == "slip":
        keys = np.where(steady, np.round(data.slip_data, 2), np.nan)
        conditions = list(levels)
    elif by == "group":
        keys = data.group
        conditions = data.groups
    elif by == "row":
        keys = np.arange(len(data))
        conditions = list(keys)
    else:
        raise FitError(f"fold-by {by!r}: use slip, group, row or auto")
    if len(conditions) < k:
        raise FitError(f"{len(conditions)} {by} conditions for {k} folds")
    folds = [np.isin(keys, conditions[i::k]) for i in range(k)]
    return by, folds


def _nuisance_for(data: FitData, train: FitProblem, x: Array) -> tuple[dict[str, float], list[str]]:
    """Nuisance values for every group of ``data``: fitted, or predicted for unseen groups.

    Unseen 'deflection' groups are interpolated (linearly in log covariate, linear
    extrapolation) from the fitted ones; unseen 'offset' groups take the mean fitted offset.
    """
    fitted = train.nuisance_values(x)
    out, notes = {}, []
    for g in data.groups:
        kind = data.nuisance.get(g, "none")
        if kind == "none":
            continue
        if g in fitted:
            out[g] = fitted[g]
            continue
        known = [h for h, v in fitted.items() if train.data.nuisance.get(h) == kind]
        if kind == "deflection" and data.covariate_name and known:
            cov = {h: float(train.data.covariate[train.data.group == h][0]) for h in known}
            target = float(data.covariate[data.group == g][0])
            out[g] = _interp_log(target, [cov[h] for h in known], [fitted[h] for h in known])
            lo, hi = (f * train.base.radius_m for f in (MIN_DEFLECTION_R, MAX_NUISANCE_DEFLECTION_R))
            out[g] = min(max(out[g], lo), hi)
            notes.append(f"deflection of unseen {g} interpolated in log {data.covariate_name}: {out[g]:.4g} m")
        elif known:
            out[g] = float(np.mean([fitted[h] for h in known]))
            notes.append(f"{kind} of unseen group {g}: mean of the fitted ones, {out[g]:.4g} m")
        else:
            out[g] = 0.0 if kind == "offset" else 0.05 * train.base.radius_m
            notes.append(f"{kind} of unseen group {g}: no fitted value to borrow, {out[g]:.4g} m")
    return out, notes


def _interp_log(target: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    order = np.argsort(xs)
    lx, y = np.log(np.asarray(xs)[order]), np.asarray(ys)[order]
    t = math.log(target)
    if lx.size == 1:
        return float(y[0])
    if t <= lx[0]:
        return float(y[0] + (t - lx[0]) * (y[1] - y[0]) / (lx[1] - lx[0]))
    if t >= lx[-1]:
        return float(y[-1] + (t - lx[-1]) * (y[-1] - y[-2]) / (lx[-1] - lx[-2]))
    return float(np.interp(t, lx, y))


def predict(train: FitProblem, x: Array, data: FitData) -> tuple[dict[str, Array], list[str]]:
    """Model values for the rows of ``data`` with the parameters fitted in ``train``."""
    nuisance, notes = _nuisance_for(data, train, x)
    model, _ = train.model_arrays(x[None, :])
    deflection = row_deflections(data, nuisance)
    lo, hi = (f * train.base.radius_m for f in (MIN_DEFLECTION_R, MAX_DEFLECTION_R))
    outside = int(np.sum((deflection < lo) | (deflection > hi)))
    if outside:
        notes.append(f"{outside} predicted rows had a deflection outside the fit's range "
                     f"{lo:.3g}..{hi:.3g} m and were clipped to it")
    pred = evaluate(data, model, np.clip(deflection, lo, hi), train.n_points, train.press_points)
    return {q: v[0] for q, v in pred.items()}, notes


def _score(data: FitData, train_mask: NDArray[np.bool_], test_mask: NDArray[np.bool_],
           prediction: Mapping[str, Array]) -> tuple[dict[str, dict[str, float]], float, float]:
    quantities: dict[str, dict[str, float]] = {}
    model_sq, base_sq, count = 0.0, 0.0, 0
    for q, obs in data.observed.items():
        wanted = test_mask & np.isfinite(obs)
        test = wanted & np.isfinite(prediction[q])
        train = train_mask & np.isfinite(obs)
        if not test.any() or not train.any():
            continue
        mean = float(np.mean(obs[train]))
        e, b, s = prediction[q][test] - obs[test], mean - obs[test], data.sigma[q][test]
        quantities[q] = {"n": int(test.sum()), "unit": QUANTITIES[q], "rms": float(np.sqrt(np.mean(e ** 2))),
                         "baseline_rms": float(np.sqrt(np.mean(b ** 2))),
                         "rms_normalized": float(np.sqrt(np.mean((e / s) ** 2))),
                         "baseline_normalized": float(np.sqrt(np.mean((b / s) ** 2))),
                         "not_finite": int(wanted.sum() - test.sum())}
        model_sq += float(np.sum((e / s) ** 2))
        base_sq += float(np.sum((b / s) ** 2))
        count += int(test.sum())
    if count == 0:
        return quantities, math.nan, math.nan
    return quantities, math.sqrt(model_sq / count), math.sqrt(base_sq / count)


# ----------------------------------------------------------------------------- entry point


def _problem(data: FitData, variant: str, free: Sequence[str] | None, base: TireParams, n_points: int) -> FitProblem:
    problem = FitProblem(data, variant, free, base, n_points=n_points)
    problem.scale_initial()
    return problem


def fit(data: Any, variant: str, free: Sequence[str] | str | None = None, *, holdout: str | None = None,
        kfold: int | None = None, fold_by: str = "auto", starts: int = 8, base: Mapping[str, Any] | None = None,
        n_points: int = 151, check_grid: bool = True, seed: int = 0) -> FitResult:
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

    Raises:
        DataError: unusable data, or too few values for the unknowns.
        FitError: bad variant, free parameter, hold-out or fold spec.
    """
    t0 = time.perf_counter()
    rows = load_fit_data(data)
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
    train = _problem(rows.subset(train_mask), variant, free, tire, n_points)
    x, runs = solve(train, starts, seed)
    st = _statistics(train, x)
    x, scale_note = _fix_scale(train, x, st)
    estimates = _estimates(train, x, st)
    result = FitResult(
        data=rows, variant=variant, free=train.free, problem=train, x=x, params=train.tire_params(x),
        estimates=[e for e, p in zip(estimates, train.params) if not p.nuisance],
        nuisance=[e for e, p in zip(estimates, train.params) if p.nuisance], derived=_derived(train, x, st),
        names=train.names, correlation=st.correlation, cost=float(0.5 * np.sum(train.residuals(x) ** 2)),
        s2=st.s2, n_values=train.data.n_values, dof=st.dof, rms=_group_rms(train, x), starts=runs,
        grid=_grid_check(train, x, st) if check_grid else None, unidentified=_describe_null(train, st),
        train_mask=train_mask, date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        notes=list(rows.notes) + ([scale_note] if scale_note else []))
    if test_mask is not None:
        pred, notes = predict(train, x, rows.subset(test_mask))
        result.validation = _validation("holdout", holdout or "", rows, train_mask, test_mask, pred, (), notes)
    else:
        folds = 3 if kfold is None else int(kfold)
        if folds:
            try:
                by, masks = kfold_masks(rows, folds, fold_by)
            except FitError:
                if kfold is not None:
                    raise
                masks = []
            if masks:
                result.validation = _kfold(rows, masks, by, variant, train.free, tire, n_points, starts, seed)
    result.elapsed_s = time.perf_counter() - t0
    return result


def _validation(kind: str, spec: str, rows: FitData, train_mask: NDArray[np.bool_], test_mask: NDArray[np.bool_],
                pred_test: Mapping[str, Array], fold_values: tuple[Mapping[str, float], ...],
                notes: Sequence[str]) -> Validation:
    prediction = {q: np.full(len(rows), np.nan) for q in rows.observed}
    for q, v in pred_test.items():
        prediction[q][test_mask] = v
    quantities, model, base = _score(rows, train_mask, test_mask, prediction)
    return Validation(kind, spec, int(test_mask.sum()), quantities, model, base, prediction, test_mask,
                      fold_values, tuple(dict.fromkeys(notes)))


def _kfold(rows: FitData, masks: list[NDArray[np.bool_]], by: str, variant: str, free: Sequence[str],
           tire: TireParams, n_points: int, starts: int, seed: int) -> Validation:
    prediction = {q: np.full(len(rows), np.nan) for q in rows.observed}
    test_any = np.zeros(len(rows), dtype=bool)
    model_sq, base_sq, count = 0.0, 0.0, 0
    per_q: dict[str, dict[str, float]] = {}
    fold_values, notes = [], []
    for mask in masks:
        if not mask.any() or mask.all():
            continue
        train = _problem(rows.subset(~mask), variant, free, tire, n_points)
        x, _ = solve(train, starts, seed)
        fold_values.append({n: v for n, v in train.values(x).items() if n in train.free})
        pred, fold_notes = predict(train, x, rows.subset(mask))
        notes.extend(fold_notes)
        for q, v in pred.items():
            prediction[q][mask] = v
        quantities, _, _ = _score(rows, ~mask, mask, {q: prediction[q] for q in prediction})
        for q, s in quantities.items():
            acc = per_q.setdefault(q, {"n": 0, "unit": s["unit"], "se": 0.0, "sb": 0.0, "sen": 0.0, "sbn": 0.0,
                                       "not_finite": 0})
            acc["n"] += s["n"]
            acc["not_finite"] += s["not_finite"]
            for key, src in (("se", "rms"), ("sb", "baseline_rms"), ("sen", "rms_normalized"),
                             ("sbn", "baseline_normalized")):
                acc[key] += s[src] ** 2 * s["n"]
            model_sq += s["rms_normalized"] ** 2 * s["n"]
            base_sq += s["baseline_normalized"] ** 2 * s["n"]
            count += s["n"]
        test_any |= mask
    quantities = {q: {"n": a["n"], "unit": a["unit"], "rms": math.sqrt(a["se"] / a["n"]),
                      "baseline_rms": math.sqrt(a["sb"] / a["n"]), "rms_normalized": math.sqrt(a["sen"] / a["n"]),
                      "baseline_normalized": math.sqrt(a["sbn"] / a["n"]), "not_finite": a["not_finite"]}
                  for q, a in per_q.items()}
    return Validation("kfold", f"{len(masks)} folds by {by}", int(test_any.sum()), quantities,
                      math.sqrt(model_sq / count) if count else math.nan,
                      math.sqrt(base_sq / count) if count else math.nan, prediction, test_any, tuple(fold_values),
                      tuple(dict.fromkeys(notes)))
