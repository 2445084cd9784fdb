"""Candidate explanations of a sim-to-real gap, their forward models and a batched fit.

Each :class:`Candidate` is one unmodelled effect with its few parameters (start
value, bounds, the value at which it is off). Physical effects are the model's
own (:mod:`tire_terrain_ros.model.effects`, damping c1/c2), so the candidate
adds exactly what the node would run; measurement effects (lag, gain, offset)
act on the model's output through :class:`~tire_terrain_ros.model.effects.Observation`.

The forward models evaluate many parameter sets in one call: the steady pass
broadcasts parameter arrays against the operating points, the time-series
replay runs one :class:`~tire_terrain_ros.model.SpokeWheels` wheel per set.
:func:`solve_batch` runs a bounded Levenberg–Marquardt fit for many problems
(candidates x folds x starts) in lockstep, so that each iteration is two model
calls whatever the number of problems.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import INF, SpokeWheels, Substepping, TireParams, steady_rolling
from ...model.effects import Effects, Observation
from .measured import Measured

Array = NDArray[np.float64]

STIFFNESSES = ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")
EFFECT_NAMES = tuple(f"effects.{n}" for n in Effects.__dataclass_fields__)
#: Spoke count and substep of the time-series replay (coarse: it runs inside a fit). Against 360 spokes
#: and the default substeps its forces differ by about 0.15 noise sigma on the generated runs.
REPLAY_SPOKES = 90
REPLAY_SUBSTEP = Substepping(max_angle_rad=2.0 * math.pi / REPLAY_SPOKES, max_travel_fraction=0.05)
STEADY_POINTS = 121
#: A locked wheel is evaluated as this braking slip: the base model and every effect converge to the
#: locked values there, except slip-sinkage, which the steady pass's locked branch (slip = -inf) leaves out.
LOCKED_SLIP = -1e4


@dataclass(frozen=True)
class Param:
    """A fitted quantity: physical start value and bounds; log or linear coordinate.

    In the fitted coordinate a stiffness is its logarithm, anything else value / unit.
    """

    name: str
    start: float
    lower: float
    upper: float
    unit: float = 1.0
    log: bool = False

    def to_x(self, value: float) -> float:
        return math.log(value) if self.log else value / self.unit

    def to_value(self, x: Array | float) -> Array | float:
        return np.exp(x) if self.log else np.asarray(x) * self.unit


@dataclass(frozen=True)
class Candidate:
    """One effect the base model lacks.

    Attributes:
        name: short key ('damping', 'plastic', ...).
        label: what it is, for reports.
        kind: 'physical' or 'measurement'.
        params: its parameters (start, bounds).
        null: parameter values at which the effect is off.
        applicable: whether the data can show it; ``reason`` says why not.
        extra_starts: further start values, for effects whose fit depends on where it starts.
    """

    name: str
    label: str
    kind: str
    params: tuple[Param, ...]
    null: Mapping[str, float]
    applicable: bool = True
    reason: str = ""
    extra_starts: tuple[Mapping[str, float], ...] = ()

    @property
    def starts(self) -> list[dict[str, float]]:
        """Start values of its parameters: the params' own, then ``extra_starts``."""
        first = {p.name: p.start for p in self.params}
        return [first] + [{**first, **dict(s)} for s in self.extra_starts]


@dataclass(frozen=True)
class Scales:
    """Typical magnitudes of the data, to scale starts, steps and bounds."""

    radius_m: float
    load_n: float
    deflection_m: float
    speed_m_s: float
    dt_s: float
    half_contact_rad: float

    @classmethod
    def of(cls, data: Measured) -> "Scales":
        fz = np.abs(data.observed["fz"][np.isfinite(data.observed["fz"])])
        defl = data.deflection_m[np.isfinite(data.deflection_m) & (data.deflection_m > 0)]
        delta = float(np.median(defl)) if defl.size else 0.1 * data.radius_m
        delta = min(max(delta, 0.01 * data.radius_m), 0.8 * data.radius_m)
        speed = data.speed_m_s[np.isfinite(data.speed_m_s) & (data.speed_m_s > 0)]
        dt = float(np.median(np.diff(data.series.time_s))) if data.series is not None else 0.0
        return cls(data.radius_m, float(np.median(fz[fz > 0])) if np.any(fz > 0) else 1.0, delta,
                   float(np.median(speed)) if speed.size else data.radius_m, dt,
                   math.acos(1.0 - delta / data.radius_m))


# ----------------------------------------------------------------------------- the library


def library(data: Measured) -> list[Candidate]:
    """The candidate effects with starts and bounds scaled to the data; each says if the data can show it."""
    s = Scales.of(data)
    r, w, d, v = s.radius_m, s.load_n, s.deflection_m, s.speed_m_s
    c_ref = w / (v * 2.0 * s.half_contact_rad)  # damping whose force at speed v over the patch is the load
    series = data.kind == "series"
    speeds = data.speed_m_s[np.isfinite(data.speed_m_s) & (data.speed_m_s > 0)]
    spread = float(speeds.max() / speeds.min()) if speeds.size else 1.0
    has_tangential = any(c in data.components for c in ("fx", "ty"))
    comps = data.components
    out = [
        Candidate("damping", "contact damping c1, c2 (eq. 3.37)", "physical",
                  (Param("c1", 0.02 * c_ref, 0.0, 30.0 * c_ref, 0.1 * c_ref),
                   Param("c2", 0.02 * c_ref, 0.0, 30.0 * c_ref, 0.1 * c_ref)), {"c1": 0.0, "c2": 0.0},
                  series or spread >= 1.5, "" if series or spread >= 1.5 else
                  "a single speed: damping cannot be told from the base model's slip dependence"),
        Candidate("sinkage_exponent", "Bekker-type pressure-sinkage exponent n", "physical",
                  (Param("effects.sinkage_exponent", 1.0, 0.3, 3.0, 0.1),), {"effects.sinkage_exponent": 1.0}),
        Candidate("plastic", "plastic terrain deformation (permanent set" + (", multi-pass rut)" if data.has_passes
                                                                             else ")"), "physical",
                  (Param("effects.plastic_ratio", 0.05, 0.0, 0.9, 0.05),), {"effects.plastic_ratio": 0.0}),
        Candidate("slip_sinkage", "slip-sinkage (terrain dug by slip)", "physical",
                  (Param("effects.slip_sinkage", 0.02, 0.0, 3.0, 0.05),), {"effects.slip_sinkage": 0.0},
                  extra_starts=({"effects.slip_sinkage": 2e-3}, {"effects.slip_sinkage": 1e-4})),
        Candidate("bulldozing", "bulldozing resistance c_b delta^2 (fitted as c_b delta_med^2 / load_med)",
                  "physical",
                  (Param("bulldozing", 0.02, 0.0, 3.0, 0.05),), {"bulldozing": 0.0}),
        Candidate("shear", "Janosi-Hanamoto shear build-up (shear length K)", "physical",
                  (Param("effects.shear_length_m", 0.2 * r * math.sin(s.half_contact_rad), 0.0, 2.0 * r, 0.05 * r),),
                  {"effects.shear_length_m": 0.0}),
        Candidate("rate_friction", "slip-rate dependent friction mu (1 + c ln(1 + v/v_ref))", "physical",
                  (Param("effects.rate_friction", 0.05, 0.0, 3.0, 0.05),
                   Param("effects.rate_friction_ref_m_s", 0.1 * v, 1e-3 * v, 10.0 * v, log=True)),
                  {"effects.rate_friction": 0.0}),
        Candidate("offset", "sensor offset per component", "measurement",
                  tuple(Param(f"obs.offset_{c}", 0.0, -0.5 * w * (r if c == "ty" else 1.0),
                              0.5 * w * (r if c == "ty" else 1.0), 0.01 * w * (r if c == "ty" else 1.0))
                        for c in comps), {f"obs.offset_{c}": 0.0 for c in comps}),
        Candidate("gain", "sensor gain of the tangential channels relative to the load", "measurement",
                  tuple(Param(f"obs.gain_{c}", 1.0, 0.5, 2.0, 0.02) for c in comps if c != "fz"),
                  {f"obs.gain_{c}": 1.0 for c in comps if c != "fz"}, has_tangential,
                  "" if has_tangential else "only the load is measured; a common gain is a stiffness scale"),
        Candidate("lag", "sensor lag (first-order, time constant lag_s)", "measurement",
                  (Param("obs.lag_s", max(s.dt_s, 1e-4), 0.0, max(50.0 * s.dt_s, 1e-3), max(s.dt_s, 1e-4)),),
                  {"obs.lag_s": 0.0}, series, "" if series else "steady data hold no dynamics"),
    ]
    return out


def base_parameters(base: TireParams) -> list[Param]:
    """Free parameters of the base model: its compliant stiffnesses (log) and mu."""
    out = [Param(k, float(getattr(base, k)), float(getattr(base, k)) * 1e-3, float(getattr(base, k)) * 1e3, log=True)
           for k in STIFFNESSES if math.isfinite(getattr(base, k))]
    out.append(Param("mu", min(max(base.mu, 0.05), 2.5), 0.02, 3.0, 0.05))
    return out


# ----------------------------------------------------------------------------- forward models


class ForwardModel(ABC):
    """Weighted residuals of many parameter sets at once.

    ``values`` map parameter names (model fields, ``effects.*``, ``obs.*``,
    ``bulldozing``, ``offset[<group>]``) to arrays of one value per set.
    """

    batch_by_candidate = True

    def __init__(self, data: Measured, base: TireParams) -> None:
        self.data = data
        self.base = base
        self.scales = Scales.of(data)
        self.components = data.components
        valid = self._valid_rows()
        self._masks = {c: np.isfinite(data.observed[c]) & valid for c in self.components}
        self.res_component = np.concatenate([np.full(int(m.sum()), c) for c, m in self._masks.items()])
        self.res_row = np.concatenate([np.flatnonzero(m) for m in self._masks.values()])
        self.groups = data.groups
        index = {g: i for i, g in enumerate(self.groups)}
        self.row_group = np.array([index[str(g)] for g in data.group])
        self.res_group = self.row_group[self.res_row]

    def _valid_rows(self) -> NDArray[np.bool_]:
        return np.ones(len(self.data), dtype=bool)

    @property
    def n_res(self) -> int:
        return int(self.res_row.size)

    def defaults(self) -> dict[str, float]:
        """Every parameter at its base or null value."""
        b = self.base
        out = {k: float(getattr(b, k)) for k in STIFFNESSES + ("mu", "c1", "c2")}
        out.update({f"effects.{k}": float(v) for k, v in b.effects.to_mapping().items()})
        out.update({"bulldozing": 0.0, "obs.lag_s": 0.0})
        out.update({f"obs.offset_{c}": 0.0 for c in self.components})
        out.update({f"obs.gain_{c}": 1.0 for c in self.components})
        out.update({f"offset[{g}]": 0.0 for g in self.groups})
        return out

    @abstractmethod
    def predict(self, values: Mapping[str, Array]) -> dict[str, Array]:
        """Model values per component, (sets, N)."""

    def residuals(self, values: Mapping[str, Array]) -> Array:
        """(sets, n_res) weighted residuals (model - measured) / sigma."""
        pred = self.predict(values)
        parts = [(pred[c][:, m] - self.data.observed[c][m]) / self.data.sigma[c][m] for c, m in self._masks.items()]
        return np.concatenate(parts, axis=1)

    def observe(self, pred: dict[str, Array], values: Mapping[str, Array]) -> dict[str, Array]:
        """Apply the measurement candidates (gain, offset) to model outputs."""
        for c in self.components:
            pred[c] = pred[c] * values[f"obs.gain_{c}"][:, None] + values[f"obs.offset_{c}"][:, None]
        return pred


class SteadyModel(ForwardModel):
    """Steady rolling at the measured (slip, deflection - offset, spin rate), vectorised over sets."""

    def __init__(self, data: Measured, base: TireParams, n_points: int = STEADY_POINTS) -> None:
        super().__init__(data, base)
        self.n_points = n_points
        self._prev = self._previous_pass()
        self.slip, self.omega = locked_as_braking(data.slip, data.spin_rate_rad_s)

    def _previous_pass(self) -> NDArray[np.int64]:
        """Row of the same track one pass earlier, or -1."""
        d = self.data
        prev = np.full(len(d), -1, dtype=np.int64)
        where = {(str(t), int(p)): i for i, (t, p) in enumerate(zip(d.track, d.pass_index))}
        for i, (t, p) in enumerate(zip(d.track, d.pass_index)):
            prev[i] = where.get((str(t), int(p) - 1), -1)
        return prev

    def deflections(self, values: Mapping[str, Array]) -> Array:
        """(sets, N) deflection relative to the surface the wheel runs on: sinkage - group offset - rut."""
        d = self.data
        sets = len(next(iter(values.values())))
        offsets = np.stack([values[f"offset[{g}]"] for g in self.groups], axis=1) if d.offset_groups else \
            np.zeros((sets, len(self.groups)))
        defl = d.deflection_m[None, :] - offsets[:, self.row_group]
        if d.has_passes:
            rho = values["effects.plastic_ratio"][:, None]
            rut = np.zeros_like(defl)
            eff = defl.copy()
            for p in sorted(set(int(x) for x in d.pass_index if x > 1)):
                rows = np.flatnonzero((d.pass_index == p) & (self._prev >= 0))
                prev = self._prev[rows]
                rut[:, rows] = rut[:, prev] + rho * np.maximum(eff[:, prev], 0.0)
                eff[:, rows] = defl[:, rows] - rut[:, rows]
            defl = eff
        r = self.data.radius_m
        return np.clip(defl, 1e-4 * r, 0.97 * r)

    def predict(self, values: Mapping[str, Array]) -> dict[str, Array]:
        d, s = self.data, self.scales
        col = {k: np.asarray(values[k], dtype=float)[:, None] for k in STIFFNESSES + ("mu", "c1", "c2")
               + EFFECT_NAMES}
        model: dict[str, Array | float] = {"radius_m": d.radius_m, **col}
        model["effects.bulldozing_n_m2"] = (col["effects.bulldozing_n_m2"]
                                            + values["bulldozing"][:, None] * s.load_n / s.deflection_m ** 2)
        res = steady_rolling(model, self.deflections(values), self.slip[None, :], self.omega[None, :],
                             n_points=self.n_points)
        pred = {"fx": res.net_pull_n, "fz": res.load_n, "ty": res.torque_y_nm}
        return self.observe({c: pred[c] for c in self.components}, values)


def locked_as_braking(slip: Array, spin_rate_rad_s: Array) -> tuple[Array, Array]:
    """Locked rows (slip -inf, spin rate read as U/R) as slip LOCKED_SLIP at the same forward speed."""
    locked = np.isneginf(slip)
    return (np.where(locked, LOCKED_SLIP, slip),
            np.where(locked, spin_rate_rad_s / (1.0 - LOCKED_SLIP), spin_rate_rad_s))


class SeriesModel(ForwardModel):
    """Replay of the measured hub kinematics through SpokeWheels, one wheel per parameter set."""

    batch_by_candidate = False

    def __init__(self, data: Measured, base: TireParams, spokes: int = REPLAY_SPOKES,
                 substepping: Substepping = REPLAY_SUBSTEP) -> None:
        if data.series is None:
            raise ValueError("SeriesModel needs time-series data")
        super().__init__(data, base)
        self.spokes = spokes
        self.substepping = substepping

    def _valid_rows(self) -> NDArray[np.bool_]:
        valid = np.ones(len(self.data), dtype=bool)
        valid[0] = False  # the replay starts there: no force yet
        return valid

    def tire_params(self, values: Mapping[str, Array], i: int) -> TireParams:
        s = self.scales
        eff = {k.split(".", 1)[1]: float(values[k][i]) for k in EFFECT_NAMES}
        eff["bulldozing_n_m2"] += float(values["bulldozing"][i]) * s.load_n / s.deflection_m ** 2
        fields = {k: float(values[k][i]) for k in STIFFNESSES + ("mu", "c1", "c2")}
        return self.base.replace(spokes=self.spokes, effects=Effects(**eff), **fields)

    def simulate(self, params: Sequence[TireParams]) -> dict[str, Array]:
        """Forces of every parameter set at the sample times, (sets, N) per component."""
        k = self.data.series
        wheels = SpokeWheels(list(params), substepping=self.substepping)
        n = len(k.time_s)
        out = np.zeros((3, len(params), n))
        wheels.reset(k.x_m[0], k.height_m[0], k.spin_rad[0], k.vx_m_s[0], k.vz_m_s[0], k.spin_rate_rad_s[0])
        dts = np.diff(k.time_s)
        for j in range(1, n):
            if dts[j - 1] <= 0.0:
                out[:, :, j] = out[:, :, j - 1]
                continue
            wheels.step(float(dts[j - 1]), k.x_m[j], k.height_m[j], k.vx_m_s[j], k.vz_m_s[j], k.spin_rad[j],
                        k.spin_rate_rad_s[j])
            out[0, :, j], out[1, :, j], out[2, :, j] = wheels.force_x_n, wheels.force_z_n, wheels.torque_y_nm
        return {"fx": out[0], "fz": out[1], "ty": out[2]}

    def predict(self, values: Mapping[str, Array]) -> dict[str, Array]:
        sets = len(values["mu"])
        raw = self.simulate([self.tire_params(values, i) for i in range(sets)])
        lag = np.asarray(values["obs.lag_s"], dtype=float)
        t = self.data.series.time_s
        for i in np.flatnonzero(lag > 0.0):
            stacked = Observation(lag_s=float(lag[i])).apply(np.stack([raw[c][i] for c in ("fx", "fz", "ty")]), t)
            for j, c in enumerate(("fx", "fz", "ty")):
                raw[c][i] = stacked[j]
        return self.observe({c: raw[c] for c in self.components}, values)


def forward_model(data: Measured, base: TireParams) -> ForwardModel:
    """The steady or time-series forward model for the data."""
    return SeriesModel(data, base) if data.kind == "series" else SteadyModel(data, base)


# ----------------------------------------------------------------------------- batched fit


@dataclass
class FitTask:
    """One least-squares problem: free parameters, fixed values, the residuals it sees.

    ``block`` marks nuisance parameters that each move only their own group's
    residuals (``owner``: per residual, the index in ``params`` of its block
    parameter or -1), so one perturbed set gives all their derivatives.
    """

    key: tuple
    params: list[Param]
    x0: Array
    fixed: dict[str, float]
    mask: NDArray[np.bool_]
    signature: str = ""
    block: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    owner: NDArray[np.int64] | None = None

    def bounds(self) -> tuple[Array, Array]:
        return (np.array([p.to_x(p.lower) if not (p.log and p.lower <= 0) else -np.inf for p in self.params]),
                np.array([p.to_x(p.upper) for p in self.params]))

    def values(self, x: Array) -> dict[str, float]:
        out = dict(self.fixed)
        out.update({p.name: float(p.to_value(xi)) for p, xi in zip(self.params, x)})
        return out


@dataclass
class TaskResult:
    """Outcome of one task: fitted coordinates and values, training cost, iterations."""

    task: FitTask
    x: Array
    values: dict[str, float]
    cost: float
    iterations: int
    residuals: Array  # full residual vector at the optimum (all rows)


def _evaluate(model: ForwardModel, items: Sequence[tuple[FitTask, Array]], defaults: Mapping[str, float]) -> Array:
    """Residual vectors of (task, x) pairs, grouped so each model call shares its effect switches."""
    out = np.empty((len(items), model.n_res))
    batches: dict[str, list[int]] = defaultdict(list)
    for i, (task, _) in enumerate(items):
        batches[task.signature if model.batch_by_candidate else ""].append(i)
    for idx in batches.values():
        values = {k: np.full(len(idx), v) for k, v in defaults.items()}
        for j, i in enumerate(idx):
            task, x = items[i]
            for k, v in task.values(x).items():
                values[k][j] = v
        out[idx] = model.residuals(values)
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


def solve_batch(model: ForwardModel, tasks: Sequence[FitTask], max_iter: int = 30, rtol: float = 1e-6,
                progress: Callable[[float], None] | None = None) -> list[TaskResult]:
    """Fit every task by bounded Levenberg–Marquardt, all in lockstep (two model calls per iteration).

    Forward-difference Jacobians (one set per free parameter, one per nuisance
    block); three damping values are tried per step and the best is kept.
    """
    defaults = model.defaults()
    n = len(tasks)
    x = [t.x0.astype(float).copy() for t in tasks]
    bounds = [t.bounds() for t in tasks]
    x = [np.clip(xi, lo, hi) for xi, (lo, hi) in zip(x, bounds)]
    r_all = _evaluate(model, [(t, xi) for t, xi in zip(tasks, x)], defaults)
    cost = np.array([0.5 * float(np.sum(r_all[i][t.mask] ** 2)) for i, t in enumerate(tasks)])
    lam = np.full(n, 1e-2)
    fails = np.zeros(n, dtype=int)
    done = np.array([len(t.x0) == 0 for t in tasks])
    iterations = np.zeros(n, dtype=int)
    factors = (0.1, 1.0, 10.0)
    for it in range(max_iter):
        active = np.flatnonzero(~done)
        if progress is not None:
            progress(it / max_iter)
        if active.size == 0:
            break
        items, layout = [], []
        for i in active:
            t, lo, hi = tasks[i], *bounds[i]
            h = np.full(len(x[i]), 1e-4)
            h = np.where(x[i] + h > hi, -h, h)
            cols = [j for j in range(len(x[i])) if j not in set(t.block.tolist())]
            start = len(items)
            for j in cols:
                xp = x[i].copy()
                xp[j] += h[j]
                items.append((t, xp))
            if t.block.size:
                xp = x[i].copy()
                xp[t.block] += h[t.block]
                items.append((t, xp))
            layout.append((i, start, cols, h))
        R = _evaluate(model, items, defaults)
        trials, trial_layout = [], []
        for i, start, cols, h in layout:
            t = tasks[i]
            r0 = r_all[i]
            J = np.zeros((model.n_res, len(x[i])))
            for k, j in enumerate(cols):
                J[:, j] = (R[start + k] - r0) / h[j]
            if t.block.size:
                diff = (R[start + len(cols)] - r0)
                own = t.owner if t.owner is not None else np.full(model.n_res, -1)
                has = own >= 0
                J[np.flatnonzero(has), own[has]] = diff[has] / h[own[has]]
            Jm, rm = J[t.mask], r0[t.mask]
            lo, hi = bounds[i]
            for f in factors:
                trials.append((t, _step(Jm, rm, lam[i] * f, x[i], lo, hi)))
            trial_layout.append(i)
        RT = _evaluate(model, trials, defaults)
        for k, i in enumerate(trial_layout):
            t = tasks[i]
            costs = [0.5 * float(np.sum(RT[3 * k + m][t.mask] ** 2)) for m in range(3)]
            best = int(np.argmin(costs))
            iterations[i] = it + 1
            if costs[best] < cost[i]:
                gain = (cost[i] - costs[best]) / max(cost[i], 1e-300)
                x[i], cost[i], r_all[i] = trials[3 * k + best][1], costs[best], RT[3 * k + best]
                lam[i] = max(lam[i] * factors[best] / 3.0, 1e-9)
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
    return [TaskResult(t, x[i], t.values(x[i]), float(cost[i]), int(iterations[i]), r_all[i].copy())
            for i, t in enumerate(tasks)]


def rigid_sides(base: TireParams) -> tuple[str, ...]:
    """Stiffnesses the base holds rigid (inf)."""
    return tuple(k for k in STIFFNESSES if getattr(base, k) == INF)
