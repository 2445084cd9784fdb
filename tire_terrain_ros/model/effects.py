"""Optional physical effects beyond the base spoke model, each with few parameters.

They are the candidate explanations of a sim-to-real gap (``tire-terrain
diagnose``) and options of the model and the node (``tire.effects.<name>``).
All default to off, which is exactly the model of MODEL.md. Each keeps the
energy balance of the wheel and of the steady pass: its work is booked
(:class:`~.wheel.SpokeWheels`). :data:`CANDIDATES` groups the fields by effect;
:data:`FIELD_DOCS` describes each field and :data:`FIELD_LIMITS` gives its range.

- ``sinkage_exponent`` n: Bekker pressure–sinkage; the terrain's normal spring
  carries k_f⊥ (z / (R/10))^(n-1) z at compression z, in series with the tyre, so
  a rigid wheel's spoke load goes as pi^n (:mod:`.law`).
- ``plastic_ratio`` rho in [0, 1): terrain that does not recover; unloading from
  the deepest penetration leaves a permanent set of rho times the terrain's
  compression there (compaction, rut; a rigid tyre's pi_max, nothing on rigid ground):
  the terrain unloads along a line of slope k_f⊥ / (1 - rho) (:mod:`.law`).
- ``slip_sinkage``: terrain dug away per metre of the tip's path over the soil (slip-sinkage) [m/m].
- ``excavation_depth_m`` D, ``excavation_scale_m`` L: saturating slip sinkage
  (Lyasko 2010); the path j of a spoke's tip over the soil digs D (1 - exp(-j/L)) (:mod:`.soil`).
- ``bulldozing_n_m2``: soil pushed ahead of the wheel, a motion resistance
  c_b x deflection² on the hub against the direction of travel [N/m²].
- ``soil_wedge_weight_n_m3``, ``soil_wedge_cohesion_n_m2``: Bekker's soil-wedge
  (bulldozing) resistance on the actual sinkage, slip sinkage included (:mod:`.soil`).
- ``side_wedge_n_m3``: the side wall of a wheel sliding sideways pushes a soil
  wedge: passive earth pressure on the wall, ½ c z² per metre of its chord
  2 sqrt(2 R z - z²) below the surface, against the hub's lateral velocity,
  F_y = -½ c z² chord(z) v_y / |v| (z = R - eta, the sinkage); c = gamma K_p
  (unit weight x passive coefficient, ~4e4 N/m³ for dry sand at 30 deg) [N/m³].
  It acts on the hub, like the bulldozing resistance, and grows with sinkage
  and slip angle (:func:`side_wedge_force`).
- ``shear_length_m`` K: Janosi–Hanamoto; the friction limit builds up as
  mu (1 - exp(-j/K)) with the shear displacement j [m] (0 = Coulomb): the tip's path
  over the ground since contact onset (Wong's form for a driven wheel), at most the
  path of the soil under it since the patch's front edge passed over it (Wong's skid
  form: a braked wheel; a locked one has j = R (sin phi0 - sin phi)) (:mod:`.soil`).
- ``rate_friction``: slip-rate dependent friction, mu (1 + c ln(1 + |v|/v_ref))
  with the tip's sliding speed v over the ground; ``rate_friction_ref_m_s`` = v_ref.
- ``grouser_height_m`` h, ``grouser_count`` n: grousers bearing on the soil in the
  passive state (Rankine) add K_p h n / (2 pi R) to the friction coefficient (:mod:`.soil`).
- contact damping is the model's own c1, c2 (eq. 3.37).

Measurement effects (sensor lag, offset, gain) are not physics of the contact;
:class:`Observation` applies them to model outputs.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

#: Fields of each candidate effect; those in SHAPING only shape it, the others switch it on.
CANDIDATES: dict[str, tuple[str, ...]] = {
    "sinkage_exponent": ("sinkage_exponent",),
    "plastic": ("plastic_ratio",),
    "slip_sinkage": ("slip_sinkage",),
    "excavation": ("excavation_depth_m", "excavation_scale_m"),
    "bulldozing": ("bulldozing_n_m2",),
    "soil_wedge": ("soil_wedge_weight_n_m3", "soil_wedge_cohesion_n_m2"),
    "side_wedge": ("side_wedge_n_m3",),
    "shear": ("shear_length_m",),
    "rate_friction": ("rate_friction", "rate_friction_ref_m_s"),
    "grouser_thrust": ("grouser_height_m", "grouser_count"),
}
#: Fields that only shape an effect another field switches on.
SHAPING = ("excavation_scale_m", "rate_friction_ref_m_s", "grouser_count")
#: (low, high, low included, high included) of every field.
FIELD_LIMITS: dict[str, tuple[float, float, bool, bool]] = {
    "sinkage_exponent": (0.2, 3.0, True, True),
    "plastic_ratio": (0.0, 1.0, True, False),
    "slip_sinkage": (0.0, math.inf, True, False),
    "excavation_depth_m": (0.0, math.inf, True, False),
    "excavation_scale_m": (0.0, math.inf, False, False),
    "bulldozing_n_m2": (0.0, math.inf, True, False),
    "soil_wedge_weight_n_m3": (0.0, math.inf, True, False),
    "soil_wedge_cohesion_n_m2": (0.0, math.inf, True, False),
    "side_wedge_n_m3": (0.0, math.inf, True, False),
    "shear_length_m": (0.0, math.inf, True, False),
    "rate_friction": (0.0, math.inf, True, False),
    "rate_friction_ref_m_s": (0.0, math.inf, False, False),
    "grouser_height_m": (0.0, math.inf, True, False),
    "grouser_count": (0.0, 10000.0, True, True),
}
FIELD_DOCS: dict[str, str] = {
    "sinkage_exponent": "Bekker pressure-sinkage exponent n of the terrain's normal spring (1 = linear)",
    "plastic_ratio": "share of the terrain's deepest compression that stays as a rut on unloading, in [0, 1)",
    "slip_sinkage": "soil dug from under a spoke per metre of its tip's path over the soil [m/m], unbounded",
    "excavation_depth_m": "saturating slip sinkage: depth D a spoke's slip digs at most [m] (0 = off)",
    "excavation_scale_m": "tip path over the soil over which the excavation builds up, D (1 - exp(-j/L)) [m]",
    "bulldozing_n_m2": "motion resistance c_b x deflection² on the hub [N/m²]",
    "soil_wedge_weight_n_m3": "Bekker soil wedge: b gamma K_gamma, the weight term times width [N/m³]",
    "soil_wedge_cohesion_n_m2": "Bekker soil wedge: 2 b c K_c, the cohesion term times width [N/m²]",
    "side_wedge_n_m3": "side-wall soil wedge against lateral sliding: gamma K_p of the passive pressure [N/m³]",
    "shear_length_m": "Janosi-Hanamoto shear length K of the friction build-up mu (1 - exp(-j/K)) over the shear "
                      "displacement j of the soil [m] (0 = Coulomb)",
    "rate_friction": "slip-rate gain c of friction, mu (1 + c ln(1 + |v|/v_ref))",
    "rate_friction_ref_m_s": "reference sliding speed v_ref of the rate gain [m/s]",
    "grouser_height_m": "grouser (lug) height h [m] (0 = smooth wheel)",
    "grouser_count": "number of grousers around the rim",
}


@dataclass(frozen=True)
class Effects:
    """Switchable extensions of the contact law (all off by default; see the module docstring)."""

    sinkage_exponent: float = 1.0
    plastic_ratio: float = 0.0
    slip_sinkage: float = 0.0
    excavation_depth_m: float = 0.0
    excavation_scale_m: float = 0.05
    bulldozing_n_m2: float = 0.0
    soil_wedge_weight_n_m3: float = 0.0
    soil_wedge_cohesion_n_m2: float = 0.0
    side_wedge_n_m3: float = 0.0
    shear_length_m: float = 0.0
    rate_friction: float = 0.0
    rate_friction_ref_m_s: float = 0.01
    grouser_height_m: float = 0.0
    grouser_count: int = 0

    def __post_init__(self) -> None:
        for name, (lo, hi, lo_closed, hi_closed) in FIELD_LIMITS.items():
            raw = getattr(self, name)
            if isinstance(raw, bool):
                raise ParameterError(f"effects.{name}", raw, "must be a number")
            try:
                value = float(raw)
            except (TypeError, ValueError):
                raise ParameterError(f"effects.{name}", raw, "must be a number") from None
            ok = math.isfinite(value) and (value >= lo if lo_closed else value > lo) and (
                value <= hi if hi_closed else value < hi)
            if not ok:
                span = f"{'[' if lo_closed else '('}{lo:g}, {hi:g}{']' if hi_closed else ')'}"
                raise ParameterError(f"effects.{name}", raw, f"must be finite and in {span}")
            object.__setattr__(self, name, value)
        if not float(self.grouser_count).is_integer():
            raise ParameterError("effects.grouser_count", self.grouser_count, "must be a whole number")
        object.__setattr__(self, "grouser_count", int(self.grouser_count))
        if self.grouser_height_m > 0.0 and self.grouser_count < 1:
            raise ParameterError("effects.grouser_count", self.grouser_count,
                                 f"must be >= 1 with grouser_height_m = {self.grouser_height_m}")

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the fields that switch an effect on (not those that only shape one)."""
        base = Effects()
        return tuple(f.name for f in fields(self) if f.name not in SHAPING
                     and getattr(self, f.name) != getattr(base, f.name))

    @property
    def candidates(self) -> tuple[str, ...]:
        """Names of the effects (keys of :data:`CANDIDATES`) that are switched on."""
        on = set(self.active)
        return tuple(name for name, group in CANDIDATES.items() if on & set(group))

    def to_mapping(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> "Effects":
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise ParameterError(f"effects.{key}", values[key], f"unknown effect (known: {', '.join(sorted(known))})")
        return cls(**dict(values))


def side_wedge_force(coefficient_n_m3: ArrayLike, radius_m: ArrayLike, sinkage_m: ArrayLike, vx_m_s: ArrayLike,
                     vy_m_s: ArrayLike) -> NDArray[np.float64]:
    """F_y of the side-wall soil wedge [N]: -½ c z² chord(z) v_y / |v| (0 at rest or above the surface)."""
    z = np.maximum(np.asarray(sinkage_m, dtype=float), 0.0)
    r = np.asarray(radius_m, dtype=float)
    chord = 2.0 * np.sqrt(np.maximum(2.0 * r * np.minimum(z, r) - np.minimum(z, r) ** 2, 0.0))
    speed = np.hypot(vx_m_s, vy_m_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        direction = np.where(speed > 0.0, np.asarray(vy_m_s, dtype=float) / speed, 0.0)
    return -0.5 * np.asarray(coefficient_n_m3) * z * z * chord * direction


@dataclass(frozen=True)
class Observation:
    """Measurement model: what a force sensor reports of a true signal.

    reported = gain x (first-order lag of the true value, time constant lag_s) + offset.
    """

    lag_s: float = 0.0
    gain: float = 1.0
    offset: float = 0.0

    def apply(self, values: ArrayLike, time_s: ArrayLike | None = None) -> NDArray[np.float64]:
        """Apply lag (needs ``time_s``), gain and offset along the last axis."""
        y = np.array(values, dtype=float)
        if self.lag_s > 0.0:
            if time_s is None:
                raise ValueError("lag_s > 0 needs time_s")
            t = np.asarray(time_s, dtype=float)
            alpha = 1.0 - np.exp(-np.diff(t, prepend=t[0]) / self.lag_s)
            out = np.empty_like(y)
            state = y[..., 0].copy()
            for i in range(y.shape[-1]):
                state = state + alpha[i] * (y[..., i] - state)
                out[..., i] = state
            y = out
        return self.gain * y + self.offset
