"""The fit problem: fit rows -> weighted residuals of the spoke model, many parameter sets per call.

A :class:`FitProblem` says which model parameters are free, their coordinates
(stiffnesses as logarithms) and bounds, and the per-group nuisance kinematics
(sinkage offsets, unknown deflections). It is a
:class:`..ident.solver.BatchProblem`: the shared solver fits its starts in
lockstep, and load-frame rows carry their solved deflection as the inner state
(implicit differentiation gives the Jacobian in one call).
"""
from __future__ import annotations

import copy
import math
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...model import VARIANTS, TireParams, load_deflection
from ..data.errors import DataError
from ..ident.frames import solve_deflection, steady_forces
from ..ident.params import Param, bounds_of, values_of, x_of
from ..ident.solver import BatchProblem, Task, evaluate, jacobians
from .data import (MAX_DEFLECTION_R, MAX_NUISANCE_DEFLECTION_R, MAX_OFFSET_M, MIN_DEFLECTION_R, MODEL_NAMES,
                   STIFFNESSES, FitData, FitError)

Array = NDArray[np.float64]

_PARTNER = {"k_w_par": "k_f_par", "k_f_par": "k_w_par", "k_w_perp": "k_f_perp", "k_f_perp": "k_w_perp"}
#: Forward-difference step of the fit's Jacobian, in solver coordinates.
FIT_FD_STEP = 1e-5


def base_params(variant: str, base: Mapping[str, object], radius_m: float | None = None) -> TireParams:
    """Starting parameter set of ``variant``: rigid side inf, compliant side from ``base``.

    A compliant stiffness missing (or inf) in ``base`` starts at its tyre/terrain
    counterpart (k_w_par <-> k_f_par, k_w_perp <-> k_f_perp).

    Raises:
        FitError: unknown variant, or no finite stiffness to start from.
    """
    if variant not in VARIANTS:
        raise FitError(f"unknown variant {variant!r}; use one of {', '.join(VARIANTS)}")
    values = {k: v for k, v in base.items() if k != "variant"}
    if radius_m is not None:
        values["radius_m"] = radius_m
    for name in STIFFNESSES:
        if name in VARIANTS[variant]:
            values[name] = math.inf
            continue
        own, other = float(values.get(name, math.inf)), float(values.get(_PARTNER[name], math.inf))
        if math.isfinite(own):
            continue
        if not math.isfinite(other):
            raise FitError(f"base config gives no finite {name} or {_PARTNER[name]} to start {name} from")
        values[name] = other
    values.setdefault("spokes", 360)
    try:
        return TireParams.from_mapping(values)
    except ValueError as exc:
        raise FitError(f"base parameters: {exc}") from None


def check_free(variant: str, free: Sequence[str] | None) -> tuple[str, ...]:
    """Validated free model parameters (default: all the variant leaves compliant, and mu).

    Raises:
        FitError: unknown name, duplicate, or a stiffness the variant holds rigid.
    """
    if variant not in VARIANTS:
        raise FitError(f"unknown variant {variant!r}; use one of {', '.join(VARIANTS)}")
    allowed = tuple(n for n in MODEL_NAMES if n not in VARIANTS[variant])
    if free is None:
        return allowed
    names = tuple(n.strip() for n in free if n.strip())
    if not names:
        raise FitError("no free parameter given")
    for n in names:
        if n not in MODEL_NAMES:
            raise FitError(f"unknown free parameter {n!r}; fittable: {', '.join(MODEL_NAMES)}")
        if n not in allowed:
            raise FitError(f"{n} is rigid (inf) in variant {variant}; free some of {', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise FitError(f"free parameters repeated: {', '.join(names)}")
    return names


def _stiffness(name: str, value: float) -> Param:
    return Param(name, value, value * 1e-4, value * 1e4, log=True, kind="model", unit="N/m per rad",
                 box=(value / 10.0, value * 10.0))


class FitProblem(BatchProblem):
    """Weighted residuals r = (model - measured) / spread of the free parameters.

    The unknowns are the free model parameters followed by one nuisance per data
    group whose kinematics are unknown ('offset[<g>]' sinkage zero, 'deflection[<g>]').
    """

    fd_step = FIT_FD_STEP

    def __init__(self, data: FitData, variant: str, free: Sequence[str] | None, base: TireParams,
                 n_points: int = 151, press_points: int = 201, check: bool = True) -> None:
        """Set up the unknowns, their bounds and the residual layout (``check``: that they can be fitted).

        Raises:
            FitError: bad variant or free parameters.
            DataError: fewer measured values than unknowns + 1 (counts named), or
                sinkages that no offset within the bounds makes 0 < delta < R.
        """
        self.data = data
        self.variant = variant
        self.free = check_free(variant, free)
        self.base = base
        self.n_points = int(n_points)
        self.press_points = int(press_points)
        self.params: list[Param] = self._model_parameters() + self._nuisance_parameters()
        n_free, m = len(self.params), data.n_values
        if check and m <= n_free:
            n_model = len(self.free)
            raise DataError(
                f"{m} measured values ({len(data)} rows x {', '.join(data.observed)}) for {n_free} free parameters "
                f"({n_model} model + {n_free - n_model} nuisance); at least {n_free + 1} values are needed",
                argument="data", value=data.name)
        if check:
            self._check_deflections()
        self._masks = {q: np.isfinite(v) for q, v in data.observed.items()}
        self.res_row = np.concatenate([np.flatnonzero(m) for m in self._masks.values()]).astype(np.int64)
        self.n_res = int(self.res_row.size)
        self.steady = data.kind == "steady"
        self.load_rows = np.flatnonzero(self.steady & (data.frame == "load"))
        self.n_state = int(self.load_rows.size)
        state_of_row = np.full(len(data), -1, dtype=np.int64)
        state_of_row[self.load_rows] = np.arange(self.n_state)
        self.res_state = state_of_row[self.res_row]
        group_index = {g: i for i, g in enumerate(data.groups)}
        self.row_group = np.array([group_index[str(g)] for g in data.group], dtype=np.int64)
        self._cache: tuple[bytes, Array, Array | None] | None = None

    def _check_deflections(self) -> None:
        """Sinkage-frame and press rows with a measured deflection and no nuisance must have 0 < delta < R."""
        radius = self.base.radius_m
        fixed = np.array([self.data.nuisance.get(str(g), "none") == "none" for g in self.data.group])
        fixed &= self.data.frame != "load"
        depth = self.data.deflection_m[fixed]
        bad = np.flatnonzero(~((depth > 0.0) & (depth < radius)))
        if bad.size:
            raise DataError(f"{bad.size} rows outside 0 < deflection < R = {radius:g} m (units? wrong radius_m in "
                            "the base config?)", path=self.data.source, column="deflection_m",
                            value=float(depth[bad[0]]))

    # -- unknowns
    def _model_parameters(self) -> list[Param]:
        out = []
        for name in self.free:
            if name == "mu":
                v = min(max(float(self.base.mu), 0.05), 3.0)
                out.append(Param("mu", v, 1e-3, 5.0, scale=0.1, kind="model", unit="1", box=(0.1, 1.5)))
            else:
                out.append(_stiffness(name, float(getattr(self.base, name))))
        return out

    def _nuisance_parameters(self) -> list[Param]:
        radius = self.base.radius_m
        out = []
        for g in self.data.groups:
            kind = self.data.nuisance.get(g, "none")
            if kind == "offset":
                rows = self.data.group == g
                depth = self.data.deflection_m[rows]
                if np.all(self.data.frame[rows] == "load"):
                    lo, hi = -MAX_OFFSET_M, MAX_OFFSET_M
                else:
                    lo = max(-MAX_OFFSET_M, float(depth.max()) - MAX_DEFLECTION_R * radius)
                    hi = min(MAX_OFFSET_M, float(depth.min()) - MIN_DEFLECTION_R * radius)
                if lo >= hi:
                    raise DataError(f"sinkages {depth.min():.4g}..{depth.max():.4g} m of group {g!r} do not fit "
                                    f"0 < delta < R = {radius:g} m with an offset within +-{MAX_OFFSET_M} m "
                                    "(units, or wrong wheel radius?)", path=self.data.source, column="sinkage_m")
                out.append(Param(f"offset[{g}]", min(max(0.0, lo), hi), lo, hi, scale=1e-3, kind="nuisance",
                                 group=g, unit="m"))
            elif kind == "deflection":
                lo, hi = MIN_DEFLECTION_R * radius, MAX_NUISANCE_DEFLECTION_R * radius
                out.append(Param(f"deflection[{g}]", 0.05 * radius, lo, hi, scale=0.01 * radius, kind="nuisance",
                                 group=g, unit="m", box=(0.02 * radius, 0.2 * radius)))
        return out

    @property
    def names(self) -> list[str]:
        """Names of the unknowns, in x order."""
        return [p.name for p in self.params]

    def x_initial(self) -> Array:
        """Starting point in solver coordinates."""
        return x_of(self.params)

    def bounds(self) -> tuple[Array, Array]:
        """Lower and upper bounds in solver coordinates."""
        return bounds_of(self.params)

    def values(self, x: ArrayLike) -> dict[str, float]:
        """Physical value of every unknown."""
        return values_of(self.params, x)

    def tire_params(self, x: ArrayLike) -> TireParams:
        """The base parameters with the fitted model values."""
        v = self.values(x)
        return self.base.replace(**{n: v[n] for n in self.free})

    def nuisance_values(self, x: ArrayLike) -> dict[str, float]:
        """Group -> fitted nuisance value."""
        return {p.group: float(p.to_value(v)) for p, v in zip(self.params, np.asarray(x, dtype=float))
                if p.nuisance and p.group is not None}

    def scale_initial(self) -> None:
        """Rescale the starting stiffnesses so the model matches the median measured load (or sinkage).

        Forces scale exactly with a common factor on all compliant stiffnesses (a load-frame
        deflection as factor^(-2/3)), so this is done only when every compliant stiffness is free.
        """
        compliant = [n for n in STIFFNESSES if n not in VARIANTS[self.variant]]
        if not set(compliant) <= set(self.free):
            return
        pred = {q: v[0] for q, v in self.predict(self.x_initial()[None, :]).items()}
        ratios = [self.data.observed[q] / pred[q] for q in ("load", "press_load") if q in pred]
        if "sinkage" in pred:
            ratios.append((pred["sinkage"] / self.data.observed["sinkage"]) ** 1.5)
        if not ratios:
            return
        ratio = np.concatenate(ratios)
        ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
        if ratio.size == 0:
            return
        factor = float(np.median(ratio))
        self.params = [_stiffness(p.name, p.start * factor) if p.log and p.kind == "model" else p
                       for p in self.params]
        self._cache = None

    def with_grid(self, n_points: int, press_points: int | None = None) -> "FitProblem":
        """The same problem (unknowns, bounds) on another contact-arc grid."""
        other = copy.copy(self)
        other.n_points = int(n_points)
        other.press_points = int(press_points if press_points is not None else self.press_points)
        other._cache = None
        return other

    # -- batched evaluation (BatchProblem)
    def defaults(self) -> dict[str, float]:
        out = {k: float(getattr(self.base, k)) for k in MODEL_NAMES}
        out.update({p.name: p.start for p in self.params if p.nuisance})
        for g in self.data.groups:
            kind = self.data.nuisance.get(g, "none")
            if kind == "offset":
                out.setdefault(f"offset[{g}]", 0.0)
            elif kind == "deflection":
                out.setdefault(f"deflection[{g}]", 0.05 * self.base.radius_m)
        return out

    def model_arrays(self, values: Mapping[str, Array]) -> dict[str, float | Array]:
        """Parameter arrays, shape (P, 1), for the steady pass and the load-deflection curve."""
        out: dict[str, float | Array] = {"radius_m": float(self.base.radius_m)}
        out.update({k: np.asarray(values[k], dtype=float)[:, None] for k in MODEL_NAMES})
        return out

    def _groups(self, values: Mapping[str, Array], prefix: str) -> Array:
        sets = len(values["mu"])
        out = np.zeros((sets, len(self.data.groups)))
        for i, g in enumerate(self.data.groups):
            key = f"{prefix}[{g}]"
            if key in values:
                out[:, i] = values[key]
        return out

    def deflections(self, values: Mapping[str, Array], state: Array | None) -> tuple[Array, Array]:
        """(P, N) model deflection per row and (P, N) sinkage offset per row."""
        data = self.data
        sets = len(values["mu"])
        offsets = self._groups(values, "offset")[:, self.row_group]
        given = self._groups(values, "deflection")[:, self.row_group]
        kinds = np.array([data.nuisance.get(str(g), "none") for g in data.group])
        defl = np.broadcast_to(data.deflection_m, (sets, len(data))).copy()
        offsets = np.where(kinds == "offset", offsets, 0.0)
        defl = np.where(kinds == "deflection", given, defl - offsets)
        if self.n_state and state is not None:
            defl[:, self.load_rows] = state
        return defl, offsets

    def _solve(self, values: Mapping[str, Array], state: Array | None, slope: Array | None = None) -> Array:
        data = self.data
        rows = self.load_rows
        loglog = None if state is None or slope is None else state * slope  # d log W / d log delta
        return solve_deflection(self.model_arrays(values), data.load_n[rows][None, :], data.slip[rows][None, :],
                                np.ones((1, rows.size)), self.n_points, start=state, slope=loglog)[0]

    def predict_at(self, values: Mapping[str, Array], state: Array | None) -> tuple[dict[str, Array], Array | None]:
        """Model values of every observed quantity, (P, N) (nan elsewhere), at a load-frame state;
        and the load mismatch log(W / measured) of the load-frame rows."""
        data = self.data
        model = self.model_arrays(values)
        defl, offsets = self.deflections(values, state)
        sets = defl.shape[0]
        out = {q: np.full((sets, len(data)), np.nan) for q in data.observed}
        eq = None
        lo, hi = MIN_DEFLECTION_R * self.base.radius_m, MAX_DEFLECTION_R * self.base.radius_m
        if self.steady.any():
            s = self.steady
            f = steady_forces(model, np.clip(defl[:, s], lo, hi), data.slip[s][None, :], np.ones((1, int(s.sum()))),
                              self.n_points)
            with np.errstate(divide="ignore", invalid="ignore"):
                vals = {"load": f["load"], "net_pull": f["fx"], "gross_thrust": f["gross_thrust"],
                        "gtr": f["gross_thrust"] / f["load"], "npr": f["fx"] / f["load"]}
            for q in out:
                if q in vals:
                    out[q][:, s] = vals[q]
            if self.n_state:
                load = np.full((sets, len(data)), np.nan)
                load[:, s] = f["load"]
                eq = np.log(np.maximum(load[:, self.load_rows], 1e-300)) - np.log(data.load_n[self.load_rows])
                if "sinkage" in out:
                    out["sinkage"][:, self.load_rows] = defl[:, self.load_rows] + offsets[:, self.load_rows]
            for q in ("load",):  # a load-frame row's load is its input, not a prediction
                if q in out and self.n_state:
                    out[q][:, self.load_rows] = np.nan
        press = data.kind == "press"
        if press.any() and "press_load" in out:
            out["press_load"][:, press] = load_deflection(model, np.clip(defl[:, press], lo, hi),
                                                          n_points=self.press_points).load_n
        return out, eq

    def stack(self, pred: Mapping[str, Array]) -> Array:
        """(P, n_res) weighted residuals from predictions per quantity."""
        parts = [(pred[q][:, m] - self.data.observed[q][m]) / self.data.sigma[q][m] for q, m in self._masks.items()]
        return np.concatenate(parts, axis=1)

    def evaluate(self, values: Mapping[str, Array], state: Array | None = None, slope: Array | None = None
                 ) -> tuple[Array, Array | None]:
        solved = self._solve(values, state, slope) if self.n_state else None
        with np.errstate(all="ignore"):
            pred, _ = self.predict_at(values, solved)
            return self.stack(pred), solved

    def at_state(self, values: Mapping[str, Array], state: Array) -> tuple[Array, Array]:
        with np.errstate(all="ignore"):
            pred, eq = self.predict_at(values, state)
            return self.stack(pred), eq if eq is not None else np.zeros((len(values["mu"]), 0))

    # -- single parameter vectors
    def task(self, x0: ArrayLike, key: tuple = ("fit",)) -> Task:
        return Task(key, list(self.params), np.asarray(x0, dtype=float), {}, np.ones(self.n_res, dtype=bool))

    def residuals(self, x: ArrayLike) -> Array:
        """Weighted residuals at x (the load-frame deflections solved)."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        R, states = evaluate(self, [(self.task(x), x, None)])
        self._cache = (key, R[0], states[0])
        return R[0]

    def state(self, x: ArrayLike) -> Array | None:
        """The solved load-frame deflections at x."""
        self.residuals(x)
        return None if self._cache is None else self._cache[2]

    def jacobian(self, x: ArrayLike) -> Array:
        """d r / d x (forward differences; implicit differentiation through the load-frame solve)."""
        x = np.asarray(x, dtype=float)
        r0 = self.residuals(x)
        J = jacobians(self, [(self.task(x), x, self.state(x))], [r0])[0]
        return np.where(np.isfinite(J), J, 0.0)

    def predict(self, X: Array) -> dict[str, Array]:
        """Model values per quantity, shape (P, N), for parameter sets X (P, n)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        values = {k: np.full(X.shape[0], v) for k, v in self.defaults().items()}
        for j, p in enumerate(self.params):
            values[p.name] = p.to_value(X[:, j])
        solved = self._solve(values, None) if self.n_state else None
        with np.errstate(all="ignore"):
            return self.predict_at(values, solved)[0]

    def row_deflections(self, x: ArrayLike) -> Array:
        """(N,) model deflection of every row at x: from the data and nuisances, solved in the load frame."""
        arrays = {k: np.array([v]) for k, v in self.defaults().items()}
        arrays.update({k: np.array([v]) for k, v in self.values(x).items()})
        state = self.state(x)
        return self.deflections(arrays, None if state is None else state[None, :])[0][0]

    def predict_values(self, values: Mapping[str, float]) -> dict[str, Array]:
        """Model values per quantity, shape (N,), at one set of named values (defaults elsewhere)."""
        arrays = {k: np.array([float(values.get(k, v))]) for k, v in self.defaults().items()}
        arrays.update({k: np.array([float(v)]) for k, v in values.items()})
        solved = self._solve(arrays, None) if self.n_state else None
        with np.errstate(all="ignore"):
            return {q: v[0] for q, v in self.predict_at(arrays, solved)[0].items()}
