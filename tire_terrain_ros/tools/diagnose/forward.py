"""Forward models of the diagnosis: weighted residuals of many parameter sets at once.

Parameter names: model fields (``k_f_perp``, ``mu``, ``c1``, ...), effects
(``effects.<name>``, and ``bulldozing``, a share of the median load at the
median deflection), measurement terms (``obs.offset_<quantity>``,
``obs.gain_<quantity>``, ``obs.lag_s``) and nuisances (``sinkage_zero``, one
per held-out unit ``sinkage_zero[<unit>]``).

- :class:`SteadyModel`, **load frame**: W(delta, s, omega) = measured load
  (minus a load offset) is solved for every row's deflection (the inner state);
  predicted are sinkage = delta + rut + zero, tractive force and torque.
- :class:`SteadyModel`, **sinkage frame**: deflection = measured sinkage - zero
  - rut; predicted are load, tractive force and torque.
- :class:`SeriesModel`: the measured hub kinematics replayed through
  :class:`~tire_terrain_ros.model.SpokeWheels`, one wheel per parameter set.

Data at a slip angle (:attr:`Measured.yawed`) add the side force to the
predicted quantities of the steady model, and the lateral stiffnesses
``k_w_lat``, ``k_f_lat`` to its parameters; planar data are diagnosed as before.

Residuals are (model - measured) / noise, the noise per quantity from repeats
(:mod:`..ident.noise`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import SpokeWheels, Substepping, TireParams
from ...model.effects import Effects, Observation
from ..ident.frames import deflection_bounds, solve_deflection, unique_steady_forces
from ..ident.noise import Spread, condition_labels, noise_level
from ..ident.solver import BatchProblem
from ..ident.units import Labels
from .samples import Measured

Array = NDArray[np.float64]

STIFFNESSES = ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")
MODEL_FIELDS = STIFFNESSES + ("mu", "c1", "c2")
EFFECT_NAMES = tuple(f"effects.{n}" for n in Effects.__dataclass_fields__)
#: Spoke count and substep of the time-series replay (coarse: it runs inside a fit). Against 360 spokes
#: and the default substeps its forces differ by about 0.15 noise sigma on generated runs.
REPLAY_SPOKES = 90
REPLAY_SUBSTEP = Substepping(max_angle_rad=2.0 * math.pi / REPLAY_SPOKES, max_travel_fraction=0.05)
#: Contact-arc grid of the steady pass inside fits: relative force error ~6e-4 (1/n^2), below any
#: measured noise.
STEADY_POINTS = 41
#: Smallest noise assumed, as a share of the 95th percentile of |value| of the quantity.
NOISE_FLOOR_SHARE = 0.01
#: Predicted quantities per frame.
PREDICTED = {"load": ("tractive_force", "sinkage", "torque"), "sinkage": ("tractive_force", "load", "torque")}
#: Predicted on top of the frame's where the data carry a slip angle and a measured side force.
LATERAL_PREDICTED = ("side_force",)
#: Slip angles within this of each other are one commanded condition [deg] (CMU: steps of 15, +-0.6 measured).
SLIP_ANGLE_RESOLUTION_DEG = 5.0
#: Lateral stiffnesses, parameters of the model on data at a slip angle.
LATERAL_STIFFNESSES = ("k_w_lat", "k_f_lat")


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
        fz = np.abs(data.values["load"][np.isfinite(data.values["load"])])
        z = data.values.get("sinkage", np.full(len(data), np.nan))
        defl = z[np.isfinite(z) & (z > 0)]
        delta = float(np.median(defl)) if defl.size else 0.1 * data.radius_m
        delta = min(max(delta, 0.01 * data.radius_m), 0.8 * data.radius_m)
        speed = data.speed_m_s[np.isfinite(data.speed_m_s) & (data.speed_m_s > 0)]
        dt = float(np.median(np.diff(data.series.time_s))) if data.series is not None else 0.0
        return cls(data.radius_m, float(np.median(fz[fz > 0])) if np.any(fz > 0) else 1.0, delta,
                   float(np.median(speed)) if speed.size else data.radius_m, dt,
                   math.acos(1.0 - delta / data.radius_m))


def _floor(values: Array) -> float:
    finite = np.abs(values[np.isfinite(values)])
    scale = float(np.percentile(finite, 95)) if finite.size else 1.0
    return max(NOISE_FLOOR_SHARE * scale, 1e-9)


def _second_difference_noise(values: Array) -> float:
    """Noise of a sampled signal: MAD of its second differences (robust to smooth content)."""
    d2 = np.diff(values, 2)
    return 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0) if d2.size else 0.0


def noise_levels(data: Measured, frame: str = "load") -> dict[str, Spread]:
    """Noise per measured quantity: pooled spread of repeats (steady; a repeat shares slip, speed and, in the
    sinkage frame, the imposed sinkage; in the load frame values are taken about a line in log load),
    second differences (series). At a slip angle a repeat also shares the slip angle (to
    :data:`SLIP_ANGLE_RESOLUTION_DEG`)."""
    out = {}
    if data.kind == "series":
        for q, v in data.values.items():
            if q != "sinkage" and data.measured(q):
                out[q] = Spread(max(_second_difference_noise(v), 0.5 * _floor(v)), 0, "second differences")
        return out
    cond = condition_labels(data.slip_index, data.speed_m_s, data.values["sinkage"] if frame == "sinkage" else None)
    if data.yawed:
        angle = np.round(np.degrees(np.asarray(data.slip_angle_rad, dtype=float))
                         / SLIP_ANGLE_RESOLUTION_DEG).astype(np.int64)
        pairs = list(zip(cond.tolist(), angle.tolist()))
        lookup = {p: i for i, p in enumerate(dict.fromkeys(pairs))}
        cond = np.array([lookup[p] for p in pairs], dtype=np.int64)
    covariate = np.log(data.values["load"]) if frame == "load" else None
    for q, v in data.values.items():
        if data.measured(q):
            out[q] = noise_level(v, cond, data.within.get(q), _floor(v), covariate=covariate if q != "load" else None)
    return out


class ForwardModel(BatchProblem):
    """Residual layout and shared parameter handling of the diagnosis' forward models."""

    frame = "sinkage"
    #: The held-out sinkage of each unit has its own zero removed (one degree of freedom per unit).
    profiled_zero = False

    def __init__(self, data: Measured, base: TireParams, noise: Mapping[str, Spread], units: Labels) -> None:
        self.data, self.base, self.noise = data, base, dict(noise)
        self.scales = Scales.of(data)
        self.units = np.asarray(units, dtype=str)
        self.unit_names = list(dict.fromkeys(self.units.tolist()))
        self.unit_index = np.array([self.unit_names.index(u) for u in self.units], dtype=np.int64)
        valid = self._valid_rows()
        self.lateral = data.yawed and data.kind == "steady"
        predicted = PREDICTED[self.frame] + (LATERAL_PREDICTED if self.lateral else ())
        self.components = [q for q in predicted if data.measured(q) and q in self.noise]
        self._masks = {q: np.isfinite(data.values[q]) & valid for q in self.components}
        self.res_component = np.concatenate([np.full(int(m.sum()), q) for q, m in self._masks.items()])
        self.res_row = np.concatenate([np.flatnonzero(m) for m in self._masks.values()]).astype(np.int64)
        self.res_unit = self.unit_index[self.res_row]
        self.sigma = {q: self.noise[q].sd for q in self.components}
        self.n_res = int(self.res_row.size)
        self.res_state = np.zeros(self.n_res, dtype=np.int64) - 1
        self.use_units(rows=False)

    def use_units(self, rows: bool) -> None:
        """Statistical unit of the tests and intervals: the held-out unit, or (``rows``) single rows."""
        self.stat_rows = bool(rows)
        self.stat_unit = self.res_row.copy() if rows else self.res_unit.copy()
        self.n_stat = len(self.data) if rows else len(self.unit_names)

    def _valid_rows(self) -> NDArray[np.bool_]:
        return np.ones(len(self.data), dtype=bool)

    def defaults(self) -> dict[str, float]:
        """Every parameter at its base or null value."""
        b = self.base
        out = {k: float(getattr(b, k)) for k in MODEL_FIELDS}
        out.update({f"effects.{k}": float(v) for k, v in b.effects.to_mapping().items()})
        out.update({"bulldozing": 0.0, "obs.lag_s": 0.0, "sinkage_zero": 0.0})
        if self.lateral:
            out.update({"k_w_lat": float(b.tyre_lateral_stiffness), "k_f_lat": float(b.terrain_lateral_stiffness)})
        for q in ("tractive_force", "load", "sinkage", "torque") + (LATERAL_PREDICTED if self.lateral else ()):
            out[f"obs.offset_{q}"] = 0.0
            out[f"obs.gain_{q}"] = 1.0
        out.update({f"sinkage_zero[{u}]": 0.0 for u in self.unit_names})
        return out

    def stack(self, pred: Mapping[str, Array]) -> Array:
        """(sets, n_res) weighted residuals from predictions per quantity, (sets, N)."""
        d = self.data
        return np.concatenate([(pred[q][:, m] - d.values[q][m]) / self.sigma[q] for q, m in self._masks.items()],
                              axis=1)

    def by_component(self, r: Array, weighted: bool = False) -> dict[str, Array]:
        """Residual vector -> quantity -> per-row array in SI (or / noise), nan where not predicted."""
        n = len(self.data)
        out = {}
        for q in self.components:
            a = np.full(n, np.nan)
            sel = self.res_component == q
            a[self.res_row[sel]] = r[sel] * (1.0 if weighted else self.sigma[q])
            out[q] = a
        return out

    def observe(self, pred: dict[str, Array], values: Mapping[str, Array]) -> dict[str, Array]:
        """Sensor gain and offset of the predicted channels (the load frame's load offset acts on its input)."""
        for q in list(pred):
            if q == "sinkage" or (q == "load" and self.frame == "load"):
                continue
            pred[q] = pred[q] * values[f"obs.gain_{q}"][:, None] + values[f"obs.offset_{q}"][:, None]
        return pred

    def effect_arrays(self, values: Mapping[str, Array]) -> dict[str, Array]:
        """Effects as (sets, 1) arrays, the bulldozing share turned into c_b [N/m^2]."""
        s = self.scales
        col = {k: np.asarray(values[k], dtype=float)[:, None] for k in EFFECT_NAMES}
        col["effects.bulldozing_n_m2"] = (col["effects.bulldozing_n_m2"]
                                          + np.asarray(values["bulldozing"])[:, None] * s.load_n / s.deflection_m ** 2)
        return col


class SteadyModel(ForwardModel):
    """Steady rolling at the measured slip and spin rate, in the load or the sinkage frame."""

    def __init__(self, data: Measured, base: TireParams, noise: Mapping[str, Spread], units: Labels,
                 frame: str, n_points: int = STEADY_POINTS) -> None:
        if frame not in PREDICTED:
            raise ValueError(f"frame must be 'load' or 'sinkage' (got {frame!r})")
        self.frame = frame
        super().__init__(data, base, noise, units)
        self.n_points = n_points
        self._prev = self._previous_pass()
        self.d_min, self.d_max = deflection_bounds(data.radius_m)
        if frame == "load":
            self.n_state = len(data)
            self.res_state = self.res_row.copy()
        #: (1, N) slip angle of the rows, or None: the planar pass.
        self.alpha = np.asarray(data.slip_angle_rad, dtype=float)[None, :] if self.lateral else None

    def _previous_pass(self) -> NDArray[np.int64]:
        """Row of the same track one pass earlier, or -1."""
        d = self.data
        where = {(str(t), int(p)): i for i, (t, p) in enumerate(zip(d.track, d.pass_index))}
        return np.array([where.get((str(t), int(p) - 1), -1) for t, p in zip(d.track, d.pass_index)],
                        dtype=np.int64)

    def zero(self, values: Mapping[str, Array]) -> Array:
        """(sets, N) sinkage zero: the global one plus the row's unit's own."""
        per_unit = np.stack([values[f"sinkage_zero[{u}]"] for u in self.unit_names], axis=1)
        return np.asarray(values["sinkage_zero"])[:, None] + per_unit[:, self.unit_index]

    def ruts(self, values: Mapping[str, Array], zero: Array) -> Array:
        """(sets, N) rut depth left by earlier passes: rho x the measured sinkage of each earlier pass."""
        d = self.data
        sets = zero.shape[0]
        rut = np.zeros((sets, len(d)))
        if not d.has_passes:
            return rut
        rho = np.asarray(values["effects.plastic_ratio"])[:, None]
        depth = d.values["sinkage"][None, :] - zero
        for p in sorted(set(int(x) for x in d.pass_index if x > 1)):
            rows = np.flatnonzero((d.pass_index == p) & (self._prev >= 0))
            prev = self._prev[rows]
            rut[:, rows] = rut[:, prev] + rho * np.maximum(depth[:, prev] - rut[:, prev], 0.0)
        return rut

    def model_arrays(self, values: Mapping[str, Array]) -> dict[str, Array | float]:
        fields = MODEL_FIELDS + (LATERAL_STIFFNESSES if self.lateral else ())
        col = {k: np.asarray(values[k], dtype=float)[:, None] for k in fields}
        return {"radius_m": self.data.radius_m, **col, **self.effect_arrays(values)}

    def target_load(self, values: Mapping[str, Array]) -> Array:
        """(sets, N) load the model must carry: measured minus the load sensor's offset."""
        return self.data.values["load"][None, :] - np.asarray(values["obs.offset_load"])[:, None]

    def _predict(self, values: Mapping[str, Array], deflection: Array, forces: Mapping[str, Array],
                 zero: Array, rut: Array) -> dict[str, Array]:
        pred = {"tractive_force": forces["fx"], "torque": forces["ty"]}
        if "fy" in forces:
            pred["side_force"] = forces["fy"]
        if self.frame == "load":
            pred["sinkage"] = deflection + rut + zero
        else:
            pred["load"] = forces["load"]
        return self.observe({q: pred[q] for q in self.components}, values)

    def sinkage_deflection(self, values: Mapping[str, Array]) -> tuple[Array, Array, Array]:
        """Sinkage frame: (deflection, zero, rut), the deflection relative to the surface the wheel runs on."""
        zero = self.zero(values)
        rut = self.ruts(values, zero)
        defl = self.data.values["sinkage"][None, :] - zero - rut
        return np.clip(defl, self.d_min, self.d_max), zero, rut

    def evaluate(self, values: Mapping[str, Array], state: Array | None = None, slope: Array | None = None
                 ) -> tuple[Array, Array | None]:
        d = self.data
        model = self.model_arrays(values)
        if self.frame == "sinkage":
            defl, zero, rut = self.sinkage_deflection(values)
            forces = unique_steady_forces(model, defl, d.slip[None, :], d.spin_rate_rad_s[None, :], self.n_points,
                                          self.alpha)
            return self.stack(self._predict(values, defl, forces, zero, rut)), None
        zero = self.zero(values)
        rut = self.ruts(values, zero)
        loglog = None if state is None or slope is None else state * slope  # d log W / d log delta
        defl, forces, _ = solve_deflection(model, self.target_load(values), d.slip[None, :],
                                           d.spin_rate_rad_s[None, :], self.n_points, start=state, slope=loglog,
                                           slip_angle_rad=self.alpha)
        return self.stack(self._predict(values, defl, forces, zero, rut)), defl

    def at_state(self, values: Mapping[str, Array], state: Array) -> tuple[Array, Array]:
        d = self.data
        zero = self.zero(values)
        rut = self.ruts(values, zero)
        forces = unique_steady_forces(self.model_arrays(values), state, d.slip[None, :], d.spin_rate_rad_s[None, :],
                                      self.n_points, self.alpha)
        eq = np.log(np.maximum(forces["load"], 1e-300)) - np.log(np.maximum(self.target_load(values), 1e-12))
        return self.stack(self._predict(values, state, forces, zero, rut)), eq

    def deflections(self, values: Mapping[str, Array], state: Array | None = None) -> Array:
        """(sets, N) model deflection: solved (load frame) or from the measured sinkage."""
        if self.frame == "sinkage":
            return self.sinkage_deflection(values)[0]
        d = self.data
        return solve_deflection(self.model_arrays(values), self.target_load(values), d.slip[None, :],
                                d.spin_rate_rad_s[None, :], self.n_points, start=state, slip_angle_rad=self.alpha)[0]


class SeriesModel(ForwardModel):
    """Replay of the measured hub kinematics through SpokeWheels, one wheel per parameter set."""

    group_by_signature = False

    def __init__(self, data: Measured, base: TireParams, noise: Mapping[str, Spread], units: Labels,
                 spokes: int = REPLAY_SPOKES, substepping: Substepping = REPLAY_SUBSTEP) -> None:
        if data.series is None:
            raise ValueError("SeriesModel needs time-series data")
        super().__init__(data, base, noise, units)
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
        fields = {k: float(values[k][i]) for k in MODEL_FIELDS}
        return self.base.replace(spokes=self.spokes, effects=Effects(**eff), **fields)

    def simulate(self, params: Sequence[TireParams]) -> dict[str, Array]:
        """Forces of every parameter set at the sample times, (sets, N) per quantity."""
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
        return {"tractive_force": out[0], "load": out[1], "torque": out[2]}

    def evaluate(self, values: Mapping[str, Array], state: Array | None = None, slope: Array | None = None
                 ) -> tuple[Array, Array | None]:
        sets = len(values["mu"])
        raw = self.simulate([self.tire_params(values, i) for i in range(sets)])
        lag = np.asarray(values["obs.lag_s"], dtype=float)
        t = self.data.series.time_s
        names = ("tractive_force", "load", "torque")
        for i in np.flatnonzero(lag > 0.0):
            stacked = Observation(lag_s=float(lag[i])).apply(np.stack([raw[q][i] for q in names]), t)
            for j, q in enumerate(names):
                raw[q][i] = stacked[j]
        pred = {q: raw[q] for q in self.components}
        for q in pred:
            pred[q] = pred[q] * values[f"obs.gain_{q}"][:, None] + values[f"obs.offset_{q}"][:, None]
        return self.stack(pred), None


def forward_model(data: Measured, base: TireParams, noise: Mapping[str, Spread], units: Labels,
                  frame: str) -> ForwardModel:
    """The steady (in ``frame``) or time-series forward model for the data."""
    if data.kind == "series":
        return SeriesModel(data, base, noise, units)
    return SteadyModel(data, base, noise, units, frame)
