"""Candidate explanations of a sim-to-real gap, the base model's free parameters, and the nuisances.

Each :class:`Candidate` is one effect the base model lacks, with its few
parameters (start value, bounds, the value at which it is off). Physical
effects are the model's own options (:mod:`tire_terrain_ros.model.effects`,
damping c1/c2), so a named candidate is exactly what the node runs with
``tire.effects.<name>``: contact damping, the pressure-sinkage exponent,
plastic terrain, slip-sinkage (unbounded) and excavation (saturating, finite
for a locked wheel), bulldozing (c_b delta^2) and the soil wedge (Bekker, on
the actual sinkage, also for a locked wheel), at a slip angle the side-wall wedge (passive soil
pressure on the side wall, growing with sinkage and slip angle), shear build-up, slip-rate
friction and, for a wheel with grousers, grouser thrust. Measurement effects
(offset, gain, lag) act on the model's output (and, in the load frame, the load
offset on its input).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import INF, TireParams
from ...model.effects import Effects
from ..ident.params import Param
from ..ident.units import Labels
from .forward import STIFFNESSES, Scales
from .samples import Measured

#: How the sinkage zero is handled: taken as measured, one unknown for all rows, or one per held-out unit
#: ('auto': per unit where the held-out units are test days whose sinkage level differs, in the load frame).
SINKAGE_ZERO = ("measured", "global", "unit", "auto")
#: Largest sinkage zero fitted, as a share of the radius.
MAX_ZERO_R = 0.25
#: Candidates that are two forms of one physical cause (soil pushed ahead of the rim; terrain dug by slip).
#: Between them the better form is named; candidates of different causes that the data cannot separate are
#: reported as an ambiguity instead (:func:`..diagnose.diagnose`).
CAUSE = {"bulldozing": "soil wedge", "soil_wedge": "soil wedge", "slip_sinkage": "slip sinkage",
         "excavation": "slip sinkage"}
#: For causes the data often cannot separate: what they share, and which trials would tell them apart.
SEPARATE = {
    frozenset(("damping", "rate_friction")): (
        "rate dependence", "add trials at other speeds: contact damping grows linearly with the speed, slip-rate "
        "friction with its logarithm and in proportion to the load"),
    frozenset(("bulldozing", "offset")): (
        "a constant resistance", "add trials at other loads: bulldozing grows with the sinkage, a sensor offset "
        "does not"),
    frozenset(("soil_wedge", "offset")): (
        "a constant resistance", "add trials at other loads: the soil wedge grows with the sinkage, a sensor "
        "offset does not"),
}


#: Largest gain c of the slip-rate friction mu (1 + c ln(1 + v/v_ref)), a physical limit. Measured rate effects
#: in soil shear and soil-metal sliding are small per e-fold of speed: the friction angle of sand and clay does
#: not depend on the rate over 0.0015-5 m/s sliding speed, only the cohesion grows, with log rate (Stafford and
#: Tanner 1983, Soil & Tillage Res. 3, 245-260 and 321-330); undrained clay strength gains 5-20 % per decade of
#: strain rate (Graham, Crooks and Bell 1983, Geotechnique 33, 327-340; Kulhawy and Mayne 1990, EPRI EL-6800);
#: residual strength in ring shear rises at first at fast rates, then may fall below the slow value (Tika and
#: Vaughan 1996, Geotechnique 46, 197-233); rate-and-state friction of granular gouge has a - b ~ 0.01 per
#: e-fold (Marone 1998, Annu. Rev. Earth Planet. Sci. 26, 643-696). In this form that is c = 0.01-0.09 (c ln 10
#: per decade). The limit, 1.0 (friction up by 2.3 mu per decade of slip speed), lies an order of magnitude above
#: the largest of them, so that any rate strengthening a soil can show stays nameable (the blind suite's
#: power-law rate_strength, c <= 0.6 at p 0.25-0.6, needs c ~ 0.1-0.5 here, about 1 only at p 0.6 and c 0.6); a
#: fit that wants more is a stand-in for a cause of another shape (slower shear mobilisation at low slip, a
#: velocity-proportional resistance), whose size says nothing of a rate effect.
RATE_FRICTION_MAX = 1.0
#: Range of a tangential channel's gain relative to the load channel, a physical limit. A strain-gauge load cell
#: or a six-axis force-torque sensor in calibration is within 1-2 % of full scale in every channel, so the
#: ratio of two channels' gains is within a few per cent of 1; 0.8-1.25 allows ten times that. A larger ratio is
#: no sensor's drift but a wrong unit, lever arm or mounting, which a check with a known weight finds; a fit
#: that wants it is a stand-in for a cause of another shape (a stress distribution that changes with slip, a
#: coupled channel), not a gain.
GAIN_RANGE = (0.8, 1.25)

#: Strengths whose bounds are physical limits rather than search ranges: a working sensor's zero error is
#: under half the load and its gain within :data:`GAIN_RANGE`, a permanent set is less than the penetration,
#: the slip-rate friction's gain is at most :data:`RATE_FRICTION_MAX`. A fit that ends on one of them is a
#: stand-in (:mod:`.scoring`, rule 4). The bounds of the other soil effects only bound the search: a form that fits
#: its cause badly may need a large size, which says nothing of the cause.
PHYSICAL_LIMITS = ("obs.offset_", "obs.gain_", "effects.plastic_ratio", "effects.rate_friction")


def limited(params: Sequence[Param]) -> list[Param]:
    """The parameters among ``params`` whose bounds are physical limits (:data:`PHYSICAL_LIMITS`: an entry ending
    in '_' names a family of per-channel parameters, any other one parameter, not its shape parameters)."""
    return [p for p in params if any(p.name.startswith(k) if k.endswith("_") else p.name == k
                                     for k in PHYSICAL_LIMITS)]


def cause(candidate: str) -> str:
    """The physical cause a candidate stands for (its own name unless :data:`CAUSE` groups it)."""
    return CAUSE.get(candidate, candidate)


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


def _p(name: str, start: float, lower: float, upper: float, scale: float = 1.0, log: bool = False,
       kind: str = "effect", unit: str = "") -> Param:
    return Param(name, start, lower, upper, scale=scale, log=log, kind=kind, unit=unit)


def library(data: Measured, frame: str, components: Sequence[str], base_effects: Effects | None = None
            ) -> list[Candidate]:
    """The candidate effects with starts and bounds scaled to the data; each says if the data can show it.

    Args:
        data: the measurements.
        frame: 'load' or 'sinkage' (series: 'sinkage').
        components: the predicted quantities (offset and gain act on these).
        base_effects: the config's effects (the grouser count and height of the wheel).
    """
    s = Scales.of(data)
    r, w, v = s.radius_m, s.load_n, s.speed_m_s
    c_ref = w / (v * 2.0 * s.half_contact_rad)  # damping whose force at speed v over the patch is the load
    series = data.kind == "series"
    speeds = data.speed_m_s[np.isfinite(data.speed_m_s) & (data.speed_m_s > 0)]
    spread = float(speeds.max() / speeds.min()) if speeds.size else 1.0
    tangential = [q for q in components if q in ("tractive_force", "torque", "side_force")]
    lateral = "side_force" in components
    offsets = [q for q in components if q != "sinkage"] + (["load"] if frame == "load" else [])

    def offset_param(q: str) -> Param:
        span = 0.5 * w * (r if q == "torque" else 1.0)
        return _p(f"obs.offset_{q}", 0.0, -span, span, 0.01 * span / 0.5, kind="measurement",
                  unit="N m" if q == "torque" else "N")

    speed_ok = series or spread >= 1.5
    d = s.deflection_m
    wedge_z2 = 0.1 * w / (d * d)  # a soil wedge resisting with a tenth of the load at the median sinkage ...
    wedge_z = 0.1 * w / d  # ... from its weight term, or from its cohesion term
    side_z3 = 0.2 * w / (d * d * 2.0 * math.sqrt(max(2.0 * r * d - d * d, 1e-12)))  # a side wedge of 1/10 of the load
    grousers = int(base_effects.grouser_count) if base_effects is not None else 0
    lug = float(base_effects.grouser_height_m) if base_effects is not None else 0.0
    return [
        Candidate("damping", "contact damping c1, c2 (eq. 3.37)", "physical",
                  (_p("c1", 0.02 * c_ref, 0.0, 30.0 * c_ref, 0.1 * c_ref, unit="N s/m per rad"),
                   _p("c2", 0.02 * c_ref, 0.0, 30.0 * c_ref, 0.1 * c_ref, unit="N s/m per rad")),
                  {"c1": 0.0, "c2": 0.0}, speed_ok,
                  "" if speed_ok else "a single speed: damping cannot be told from the base model's slip dependence"),
        Candidate("sinkage_exponent", "Bekker-type pressure-sinkage exponent n", "physical",
                  (_p("effects.sinkage_exponent", 1.0, 0.3, 3.0, 0.1, unit="1"),), {"effects.sinkage_exponent": 1.0}),
        Candidate("plastic", "plastic terrain deformation (permanent set" + (", multi-pass rut)" if data.has_passes
                                                                             else ")"), "physical",
                  (_p("effects.plastic_ratio", 0.05, 0.0, 0.9, 0.05, unit="1"),), {"effects.plastic_ratio": 0.0}),
        Candidate("slip_sinkage", "slip-sinkage (terrain dug by slip, without limit)", "physical",
                  (_p("effects.slip_sinkage", 0.02, 0.0, 3.0, 0.05, unit="m/m"),), {"effects.slip_sinkage": 0.0},
                  extra_starts=({"effects.slip_sinkage": 2e-3}, {"effects.slip_sinkage": 1e-4})),
        Candidate("excavation", "saturating slip sinkage D (1 - exp(-j/L)) of the path j of a spoke's tip "
                  "over the soil (Lyasko 2010)", "physical",
                  (_p("effects.excavation_depth_m", 0.3 * d, 0.0, 3.0 * d, 0.05 * d, unit="m"),
                   _p("effects.excavation_scale_m", 0.2 * r, 1e-3 * r, 20.0 * r, log=True, unit="m")),
                  {"effects.excavation_depth_m": 0.0},
                  extra_starts=({"effects.excavation_depth_m": d, "effects.excavation_scale_m": 0.01 * r},)),
        Candidate("soil_wedge", "Bekker soil-wedge (bulldozing) resistance on the actual sinkage, also for a locked "
                  "wheel", "physical",
                  (_p("effects.soil_wedge_weight_n_m3", 0.3 * wedge_z2, 0.0, 30.0 * wedge_z2, 0.05 * wedge_z2,
                      unit="N/m^3"),
                   _p("effects.soil_wedge_cohesion_n_m2", 0.3 * wedge_z, 0.0, 30.0 * wedge_z, 0.05 * wedge_z,
                      unit="N/m^2")),
                  {"effects.soil_wedge_weight_n_m3": 0.0, "effects.soil_wedge_cohesion_n_m2": 0.0}),
        Candidate("side_wedge", "side-wall soil wedge against lateral sliding, ½ c z² chord(z) sin(slip direction) "
                  "(passive pressure on the wheel's side)", "physical",
                  (_p("effects.side_wedge_n_m3", 0.3 * side_z3, 0.0, 300.0 * side_z3, 0.05 * side_z3, unit="N/m^3"),),
                  {"effects.side_wedge_n_m3": 0.0}, lateral,
                  "" if lateral else "no side force measured at a slip angle"),
        Candidate("grouser_thrust", f"grouser (lug) thrust of the wheel's {grousers} grousers, Rankine passive state",
                  "physical",
                  (_p("effects.grouser_height_m", lug if lug > 0 else 0.05 * r, 0.0, 0.3 * r, 0.01 * r, unit="m"),),
                  {"effects.grouser_height_m": 0.0}, grousers >= 1,
                  "" if grousers >= 1 else "the wheel has no grousers (tire.effects.grouser_count = 0 in the config)"),
        Candidate("bulldozing", "bulldozing resistance c_b delta^2 (fitted as c_b delta_med^2 / load_med)",
                  "physical", (_p("bulldozing", 0.02, 0.0, 3.0, 0.05, unit="1"),), {"bulldozing": 0.0}),
        Candidate("shear", "Janosi-Hanamoto shear build-up (shear length K)", "physical",
                  (_p("effects.shear_length_m", 0.2 * r * math.sin(s.half_contact_rad), 0.0, 2.0 * r, 0.05 * r,
                      unit="m"),), {"effects.shear_length_m": 0.0}),
        Candidate("rate_friction", "slip-rate dependent friction mu (1 + c ln(1 + v/v_ref))", "physical",
                  (_p("effects.rate_friction", 0.05, 0.0, RATE_FRICTION_MAX, 0.05, unit="1"),
                   _p("effects.rate_friction_ref_m_s", 0.1 * v, 1e-3 * v, 10.0 * v, log=True, unit="m/s")),
                  {"effects.rate_friction": 0.0}),
        Candidate("offset", "sensor offset per channel" + (" (the load offset on the imposed load)"
                                                           if frame == "load" else ""), "measurement",
                  tuple(offset_param(q) for q in offsets), {f"obs.offset_{q}": 0.0 for q in offsets}),
        Candidate("gain", "sensor gain of the tangential channels relative to the load", "measurement",
                  tuple(_p(f"obs.gain_{q}", 1.0, *GAIN_RANGE, 0.02, kind="measurement", unit="1") for q in tangential),
                  {f"obs.gain_{q}": 1.0 for q in tangential}, bool(tangential),
                  "" if tangential else "no tangential channel is measured"),
        Candidate("lag", "sensor lag (first-order, time constant lag_s)", "measurement",
                  (_p("obs.lag_s", max(s.dt_s, 1e-4), 0.0, max(50.0 * s.dt_s, 1e-3), max(s.dt_s, 1e-4),
                      kind="measurement", unit="s"),),
                  {"obs.lag_s": 0.0}, series, "" if series else "steady data hold no dynamics"),
    ]


def base_parameters(base: TireParams, lateral: bool = False) -> list[Param]:
    """Free parameters of the base model: its compliant stiffnesses (log) and mu; with ``lateral`` (a measured
    side force) also the terrain lateral stiffness k_f_lat where the terrain is compliant across the heading."""
    out = [Param(k, float(getattr(base, k)), float(getattr(base, k)) * 1e-3, float(getattr(base, k)) * 1e3, log=True,
                 unit="N/m per rad") for k in STIFFNESSES if math.isfinite(getattr(base, k))]
    k_lat = float(base.terrain_lateral_stiffness)
    if lateral and math.isfinite(k_lat):
        out.append(Param("k_f_lat", k_lat, k_lat * 1e-3, k_lat * 1e3, log=True, unit="N/m per rad"))
    out.append(Param("mu", min(max(base.mu, 0.05), 2.5), 0.02, 3.0, 0.05, unit="1"))
    return out


def _zero_bounds(data: Measured, rows: NDArray[np.bool_], frame: str) -> tuple[float, float]:
    r = data.radius_m
    lo, hi = -MAX_ZERO_R * r, MAX_ZERO_R * r
    if frame == "sinkage":  # keep 0 < delta = sinkage - zero < R possible for every row
        z = data.values["sinkage"][rows]
        lo, hi = max(lo, float(z.max()) - 0.95 * r), min(hi, float(z.min()) - 0.005 * r)
        if lo >= hi:
            lo, hi = float(z.max()) - 0.95 * r, float(z.min()) - 0.005 * r
    return lo, hi


def zero_parameters(data: Measured, mode: str, frame: str, units: Labels, keep: Sequence[str] | None = None
                    ) -> list[Param]:
    """Sinkage-zero nuisances: none, one for all rows, or one per held-out unit (of the units in ``keep``)."""
    if data.kind == "series" or mode == "measured":
        return []
    if mode not in SINKAGE_ZERO or mode == "auto":
        raise ValueError(f"sinkage zero must be one of {', '.join(SINKAGE_ZERO)} (got {mode!r})")
    scale = 0.01 * data.radius_m
    if mode == "global":
        lo, hi = _zero_bounds(data, np.ones(len(data), dtype=bool), frame)
        return [Param("sinkage_zero", min(max(0.0, lo), hi), lo, hi, scale=scale, kind="nuisance", unit="m")]
    out = []
    for u in (keep if keep is not None else list(dict.fromkeys(units.tolist()))):
        lo, hi = _zero_bounds(data, units == u, frame)
        out.append(Param(f"sinkage_zero[{u}]", min(max(0.0, lo), hi), lo, hi, scale=scale, kind="nuisance",
                         group=str(u), unit="m"))
    return out


def rigid_sides(base: TireParams) -> tuple[str, ...]:
    """Stiffnesses the base holds rigid (inf)."""
    return tuple(k for k in STIFFNESSES if getattr(base, k) == INF)
