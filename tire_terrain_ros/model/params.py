"""Spoke-model parameters in SI units, validated on construction.

Stiffnesses are distributed over the circumference, per radian of arc
[N/m per rad]; one of M spokes stands for 2*pi/M rad of it. Damping
coefficients (eq. 3.37) are distributed the same way [N s/m per rad].
``inf`` is a valid stiffness and gives the thesis' rigid limits exactly.

The lateral stiffnesses (along the axle, ROS +y) ``k_w_lat`` and ``k_f_lat``
default to ``None``: the tangential value of the same side (``k_w_par``,
``k_f_par``), i.e. a tread and a terrain that shear alike along and across
the wheel. A rigid side (a variant) is then rigid laterally too.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..jsontypes import JSONObject
from .effects import Effects
from .errors import ParameterError
from .soil import grouser_friction

INF = math.inf

#: Named thesis variants and the stiffnesses each holds rigid.
VARIANTS: dict[str, tuple[str, ...]] = {
    "rigid-on-compliant": ("k_w_par", "k_w_perp"),
    "compliant-on-rigid": ("k_f_par", "k_f_perp"),
    "compliant-on-compliant": (),
}

STIFFNESSES = ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")
#: Lateral stiffness -> the tangential stiffness it defaults to.
LATERAL_DEFAULTS = {"k_w_lat": "k_w_par", "k_f_lat": "k_f_par"}


@dataclass(frozen=True)
class TireParams:
    """Parameters of one wheel's spoke model.

    Attributes:
        radius_m: undeformed radius R [m].
        spokes: spoke count M (>= 3).
        k_w_par: tyre circumferential stiffness k_w∥ [N/m per rad].
        k_w_perp: tyre radial stiffness k_w⊥ [N/m per rad].
        k_f_par: terrain tangential stiffness k_f∥ [N/m per rad].
        k_f_perp: terrain normal stiffness k_f⊥ [N/m per rad].
        mu: Coulomb friction coefficient μ (>= 0), the radius of the friction
            disc |F_t| <= μ F_n over the tangential force (x, y).
        c1: tangential damping at the spoke tip [N s/m per rad].
        c2: normal damping at the spoke tip [N s/m per rad].
        effects: optional extensions of the contact law (:mod:`.effects`), off by default.
        k_w_lat: tyre lateral stiffness, along the axle [N/m per rad]; None = k_w_par.
        k_f_lat: terrain lateral stiffness, across the heading [N/m per rad]; None = k_f_par.
    """

    radius_m: float
    spokes: int
    k_w_par: float
    k_w_perp: float
    k_f_par: float
    k_f_perp: float
    mu: float
    c1: float = 0.0
    c2: float = 0.0
    effects: Effects = field(default_factory=Effects)
    k_w_lat: float | None = None
    k_f_lat: float | None = None

    def __post_init__(self) -> None:
        _check_positive_finite("radius_m", self.radius_m)
        if isinstance(self.spokes, bool) or not float(self.spokes).is_integer() or self.spokes < 3:
            raise ParameterError("spokes", self.spokes, "must be an integer >= 3")
        object.__setattr__(self, "spokes", int(self.spokes))
        for name in STIFFNESSES:
            value = _as_float(name, getattr(self, name))
            if math.isnan(value) or value <= 0.0:
                raise ParameterError(name, getattr(self, name), "stiffness must be > 0 (inf = rigid)")
            object.__setattr__(self, name, value)
        for tyre, terrain, direction in (("k_w_par", "k_f_par", "tangential"),
                                         ("k_w_perp", "k_f_perp", "normal")):
            if math.isinf(getattr(self, tyre)) and math.isinf(getattr(self, terrain)):
                raise ParameterError(
                    terrain, getattr(self, terrain),
                    f"{tyre} is also inf: rigid tyre on rigid terrain has no {direction} compliance")
        for name in LATERAL_DEFAULTS:
            raw = getattr(self, name)
            if raw is None:
                continue
            value = _as_float(name, raw)
            if math.isnan(value) or value <= 0.0:
                raise ParameterError(name, raw, "stiffness must be > 0 (inf = rigid, None = tangential value)")
            object.__setattr__(self, name, value)
        if math.isinf(self.tyre_lateral_stiffness) and math.isinf(self.terrain_lateral_stiffness):
            name = "k_f_lat" if self.k_f_lat is not None else "k_w_lat"  # one of them is set: the pairs are not
            raise ParameterError(name, getattr(self, name), "tyre and terrain are both rigid laterally: "
                                 "no lateral compliance")
        mu = _as_float("mu", self.mu)
        if not math.isfinite(mu) or mu < 0.0:
            raise ParameterError("mu", self.mu, "friction coefficient must be finite and >= 0")
        object.__setattr__(self, "mu", mu)
        for name in ("c1", "c2"):
            value = _as_float(name, getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ParameterError(name, getattr(self, name), "damping must be finite and >= 0")
            object.__setattr__(self, name, value)
        if isinstance(self.effects, Mapping):
            object.__setattr__(self, "effects", Effects.from_mapping(self.effects))
        elif not isinstance(self.effects, Effects):
            raise ParameterError("effects", self.effects, "must be an Effects or a mapping of effect values")
        n = self.effects.sinkage_exponent
        if n != 1.0 and math.isfinite(self.k_f_perp):
            cap = float(tyre_mu_cap(1.0 / self.k_w_par, 1.0 / self.k_w_perp))
            mu = self.mu
            if self.effects.grouser_height_m > 0.0:
                mu += float(grouser_friction(self.mu, self.effects.grouser_height_m, self.effects.grouser_count,
                                             self.radius_m))
            if mu > cap:
                raise ParameterError(
                    "effects.sinkage_exponent", n,
                    f"a non-linear terrain spring needs mu <= {cap:.4g} with this tyre (mu = {mu:.4g}, grousers "
                    "included): beyond, k_w_par/k_w_perp make a friction edge non-monotone (eq. 3.26 on rigid terrain)")

    @property
    def variant(self) -> str:
        """The thesis variant these stiffnesses describe."""
        if math.isinf(self.k_w_par) and math.isinf(self.k_w_perp):
            return "rigid-on-compliant"
        if math.isinf(self.k_f_par) and math.isinf(self.k_f_perp):
            return "compliant-on-rigid"
        return "compliant-on-compliant"

    @property
    def tyre_lateral_stiffness(self) -> float:
        """k_w_lat in effect [N/m per rad]: the set value, else k_w_par."""
        return self.k_w_par if self.k_w_lat is None else self.k_w_lat

    @property
    def terrain_lateral_stiffness(self) -> float:
        """k_f_lat in effect [N/m per rad]: the set value, else k_f_par."""
        return self.k_f_par if self.k_f_lat is None else self.k_f_lat

    @property
    def lateral_stiffness(self) -> float:
        """Series lateral stiffness of tyre and terrain, 1/(1/k_w_lat + 1/k_f_lat) [N/m per rad].

        Unlike the in-plane K_eff it does not turn with the spoke: the axle is
        normal to every spoke, so it is the same all along the contact patch.
        """
        return 1.0 / (1.0 / self.tyre_lateral_stiffness + 1.0 / self.terrain_lateral_stiffness)

    @property
    def spoke_arc_rad(self) -> float:
        """Arc one spoke stands for, 2*pi/M [rad]."""
        return 2.0 * math.pi / self.spokes

    def replace(self, **changes: object) -> "TireParams":
        """A validated copy with some fields changed."""
        return replace(self, **changes)

    def to_mapping(self) -> JSONObject:
        """Plain dict of the fields (with the variant), as a parameter file holds them."""
        out: JSONObject = {"variant": self.variant}
        out.update(asdict(self))
        if not self.effects.active:
            del out["effects"]
        for name in LATERAL_DEFAULTS:
            if out[name] is None:
                del out[name]
        return out

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> "TireParams":
        """Build from a mapping of field names, optionally with ``variant``.

        A variant forces its rigid stiffnesses to ``inf``; a finite value given for
        one of them is an error, not silently replaced.

        Raises:
            ParameterError: unknown or missing key, bad value, variant conflict.
        """
        known = {f.name for f in fields(cls)}
        data = dict(values)
        variant = data.pop("variant", None)
        effects = {k.split(".", 1)[1]: data.pop(k) for k in list(data) if k.startswith("effects.")}
        if effects:
            data["effects"] = {**dict(data.get("effects", {})), **effects}
        for key in data:
            if key not in known:
                raise ParameterError(key, data[key], f"unknown parameter (known: {', '.join(sorted(known))})")
        if variant is not None:
            if variant not in VARIANTS:
                raise ParameterError("variant", variant, f"must be one of {', '.join(VARIANTS)}")
            for name in VARIANTS[variant]:
                if name in data and math.isfinite(_as_float(name, data[name])):
                    raise ParameterError(name, data[name], f"must be inf (or omitted) for variant {variant}")
                data[name] = INF
            for lateral, tangential in LATERAL_DEFAULTS.items():  # a rigid side is rigid laterally too
                if tangential in VARIANTS[variant] and data.get(lateral) is not None \
                        and math.isfinite(_as_float(lateral, data[lateral])):
                    raise ParameterError(lateral, data[lateral], f"must be inf (or omitted) for variant {variant}")
        missing = [f.name for f in fields(cls)
                   if f.default is MISSING and f.default_factory is MISSING and f.name not in data]
        if missing:
            raise ParameterError(missing[0], None, "missing")
        return cls(**data)


def tyre_mu_cap(sw_par: ArrayLike, sw_perp: ArrayLike) -> NDArray[np.float64]:
    """Largest mu at which the tyre alone keeps a, b > 0 at every spoke angle (eq. 3.26, rigid terrain).

    In compliances: s_w∥ + s_w⊥ >= |s_w∥ - s_w⊥| sqrt(1 + mu²); inf for an isotropic or rigid tyre.
    """
    sw_par, sw_perp = np.asarray(sw_par, dtype=float), np.asarray(sw_perp, dtype=float)
    diff = np.abs(sw_par - sw_perp)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (sw_par + sw_perp) / diff
        return np.where(diff > 0.0, np.sqrt(np.maximum(ratio * ratio - 1.0, 0.0)), np.inf)


def _as_float(name: str, value: object) -> float:
    if isinstance(value, bool):
        raise ParameterError(name, value, "must be a number")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number") from None


def _check_positive_finite(name: str, value: object) -> None:
    v = _as_float(name, value)
    if not math.isfinite(v) or v <= 0.0:
        raise ParameterError(name, value, "must be finite and > 0")
