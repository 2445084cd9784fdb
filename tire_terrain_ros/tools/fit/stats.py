"""Statistics of a fit at its optimum: intervals, undetermined directions, derived quantities, grid check.

Uncertainty is the linearised covariance (J^T J)^-1 s^2 at the optimum with
s^2 = RSS/(m - n), computed through an SVD so that directions the data do not
determine (for ratios, the common scale of the stiffnesses; with all four
stiffnesses free, the exchange of isotropic compliance between tyre and
terrain) are reported as such instead of as numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from ..ident.params import Param
from ..ident.solver import solve_batch
from .data import QUANTITIES
from .multistart import FIT_ITERATIONS, FIT_RTOL
from .problem import FitProblem

Array = NDArray[np.float64]

#: Singular values below this fraction of the largest mark directions the data do not determine.
NULL_RTOL = 1e-6
#: Relative change of an identified value, or fraction of its 95 % half-width, tolerated on a finer grid.
GRID_RTOL = 0.01
GRID_HALF_WIDTH_FRACTION = 0.1


def estimate_kind(p: Param) -> str:
    """'stiffness', 'mu', 'offset' or 'deflection' (the unknown's role in the reports)."""
    if p.nuisance:
        return p.name.split("[", 1)[0]
    return "stiffness" if p.log else p.name


@dataclass(frozen=True)
class Estimate:
    """A fitted unknown with its 95 % interval.

    Attributes:
        name, kind, unit: kind from :func:`estimate_kind`, or 'ratio', 'compliance' for derived quantities.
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
class GridCheck:
    """Refit on a finer contact-arc grid, compared with the fit."""

    n_points: int
    n_points_check: int
    max_rel_change: float
    max_change_half_widths: float
    passed: bool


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


def structural(problem: FitProblem, x: Array) -> list[tuple[str, Array, Array]]:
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


def null_directions(problem: FitProblem, x: Array, js: Array) -> tuple[Array, list[tuple[str, Array]]]:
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
    scale = np.ones(len(x))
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
    for reason, step, tangent in structural(problem, x):
        r1 = problem.stack(problem.predict(step[None, :]))[0]
        if np.linalg.norm(r1 - r0) < NULL_RTOL * top * np.linalg.norm((step - x) / scale):
            u = tangent / scale
            add(u / np.linalg.norm(u), reason, 1e-6)
    for v, s in zip(vt, sv):
        if s < NULL_RTOL * top:
            add(np.where(np.abs(v) < 1e-3, 0.0, v), FLAT_REASON, 0.1)
    if not basis:
        return np.zeros((0, len(x))), shown
    return np.array(basis), shown


def statistics(problem: FitProblem, x: Array) -> _Stats:
    r = problem.residuals(x)
    J = problem.jacobian(x)
    m, n = J.shape
    dof = m - n
    s2 = float(r @ r) / dof
    scale = np.ones(n)  # solver coordinates are scaled already
    js = J * scale
    null, shown = null_directions(problem, x, js)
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


def fix_scale(problem: FitProblem, x: Array, st: _Stats) -> tuple[Array, str | None]:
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


def estimates_at(problem: FitProblem, x: Array, st: _Stats) -> list[Estimate]:
    lower, upper = problem.bounds()
    out = []
    for j, p in enumerate(problem.params):
        tol = 1e-6
        at_bound = bool(x[j] - lower[j] < tol or upper[j] - x[j] < tol)
        with np.errstate(over="ignore"):  # linearised interval, clipped to the bounds
            lo = float(p.to_value(max(x[j] - st.half[j], lower[j])))
            hi = float(p.to_value(min(x[j] + st.half[j], upper[j])))
        if not st.identified[j]:
            lo, hi = (0.0, math.inf) if p.log else (-math.inf, math.inf)
        out.append(Estimate(p.name, estimate_kind(p), p.unit, float(p.to_value(x[j])), lo, hi, bool(st.identified[j]),
                            at_bound))
    return out


def derived_candidates(problem: FitProblem, scale_free: bool) -> list[tuple[str, str, str, Callable[[Array], float]]]:
    """(name, kind, unit, f(x)) of combinations that may be determined when parameters are not.

    Dimensionless forms of the series stiffnesses only when the scale is undetermined.
    """
    idx = {p.name: j for j, p in enumerate(problem.params)}
    logs = [p.name for p in problem.params if p.log]
    out: list[tuple[str, str, str, Callable[[Array], float]]] = []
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


def derived(problem: FitProblem, x: Array, st: _Stats) -> list[Estimate]:
    """Combinations the data still determine when some parameters are not (delta method)."""
    if not st.null_vectors.size:
        return []
    out = []
    scale_free = any(reason == SCALE_REASON for reason, _ in st.shown)
    for name, kind, unit, f in derived_candidates(problem, scale_free):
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


def describe_null(problem: FitProblem, st: _Stats) -> list[str]:
    out = []
    for reason, v in st.shown:
        terms = [f"{v[j]:+.2f} {'log ' if p.log else ''}{p.name}" for j, p in enumerate(problem.params)
                 if abs(v[j]) >= 0.005]
        out.append(f"not determined by the data: {' '.join(terms)} ({reason})")
    return out


def group_rms(problem: FitProblem, x: Array) -> list[GroupRms]:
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


def grid_check(problem: FitProblem, x: Array, st: _Stats) -> GridCheck:
    fine = problem.with_grid(2 * problem.n_points - 1, 2 * problem.press_points - 1)
    res = solve_batch(fine, [fine.task(x)], max_iter=FIT_ITERATIONS, rtol=FIT_RTOL)[0]
    ident = st.identified & np.isfinite(st.half)
    dx = np.abs(res.x - x)
    values = np.array([float(p.to_value(v)) for p, v in zip(problem.params, x)])
    fine_values = np.array([float(p.to_value(v)) for p, v in zip(problem.params, res.x)])
    floor = [1e-12 if p.log else p.scale for p in problem.params]
    rel = np.abs(fine_values - values) / np.maximum(np.abs(values), floor)
    rel = np.where([p.nuisance for p in problem.params], 0.0, rel)
    with np.errstate(divide="ignore", invalid="ignore"):
        halves = np.where(ident & (st.half > 0), dx / st.half, 0.0)
    max_rel = float(np.max(rel[ident], initial=0.0))
    max_half = float(np.max(halves, initial=0.0))
    return GridCheck(problem.n_points, fine.n_points, max_rel, max_half,
                     bool(max_rel <= GRID_RTOL or max_half <= GRID_HALF_WIDTH_FRACTION))


