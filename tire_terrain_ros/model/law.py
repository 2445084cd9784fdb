"""The per-spoke contact law, shared by the time-stepped wheel and the steady pass.

One call resolves a batch of spokes (any array shape): series stiffness from
compliances, the friction return map that places the terrain anchor C, the
force on the wheel, the terrain spring's normal compression and the stored
energy. Given the anchors' lateral position too, the spoke is resolved in three
dimensions: a lateral spring along the axle in series, and the friction disc
|F_t| <= mu F_z of :mod:`.disc`; with no lateral deflection that is the planar
law, to rounding. The optional effects of :mod:`.effects` change the penetration the
springs see (plastic set, slip excavation), the terrain's normal spring
(pressure–sinkage exponent) and the friction limit (shear build-up, slip-rate
dependence); with all of them off the law is exactly MODEL.md's.

Non-linear terrain spring (``sinkage_exponent`` n != 1). The normal terrain
spring carries f(z) = k_f⊥ (z / z_ref)^(n-1) z at compression z (z_ref = R/10),
so a rigid wheel's spoke load goes as pi^n (Bekker). It sits in series with the
linear tyre spring, and the massless junction T balances both, so the law is
conservative by construction: given the force F, the stretch is explicit,
P - C = -(S_w F + (s_f∥ F_x, z(F_z))), and the stored energy is
V = ½ Fᵀ S_w F + ½ s_f∥ F_x² + F_z z / (n + 1). With P - C's normal part fixed by
the penetration, the held state and both friction edges (F_x = ∓mu F_z) reduce
to one monotone equation a F_z + z(F_z) = y each, solved by Newton's method to
rounding. Its friction edges stay monotone in the anchor (one interval, as for
the linear law with a, b > 0) while the tyre alone keeps a, b > 0 on rigid
terrain (eq. 3.26): mu <= mu_cap = sqrt(((k_w∥ + k_w⊥) / |k_w∥ - k_w⊥|)² - 1),
which :class:`~.params.TireParams` checks; a larger limit (a rate gain, unchecked
parameter arrays) is held at mu_cap. In three dimensions the non-linear law is
resolved in the wheel plane first, with the full mu, and the lateral spring keeps
at most the friction left, sqrt((mu F_z)² - F_x²): dissipative, but not along
Coulomb's direction (the linear law's disc map is).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .effects import Effects
from .law3d import lateral_within, resolve_disc
from .params import TireParams, tyre_mu_cap
from .resolved import Resolved
from .soil import excavation_depth, grouser_friction, soil_shear_path
from .spring import nonlinear_bounds, resolve_nonlinear, terrain_solve

Array = NDArray[np.float64]

def _column(values: list[float], shared: bool) -> Array | float:
    # one shared set: plain floats, which numpy combines fastest
    return float(values[0]) if shared else np.asarray(values, dtype=float)[:, None]


@dataclass
class SpokeLaw:
    """Coefficients of the contact law for a set of wheels (floats or (N, 1) arrays).

    ``scale`` turns distributed stiffness into per-spoke stiffness: M / 2 pi for
    M discrete spokes (compliance x M/2pi), 1 for the continuum.
    """

    radius: Array | float
    mu: Array | float  # friction coefficient of the contact, grousers' share included
    a1: Array | float  # s11 = a1 + d cos², s22 = a2 - d cos², s12 = d cos sin
    a2: Array | float
    d: Array | float
    sf_par: Array | float
    sf_perp: Array | float
    sw_par: Array | float
    sw_perp: Array | float
    couple: Array | float  # s_f∥ - s_f⊥, the eq. 3.6 couple coefficient of the linear law
    c1: Array | float
    c2: Array | float
    damped: bool
    s_lat: Array | float  # lateral series compliance s_w_lat + s_f_lat
    sf_lat: Array | float  # terrain lateral compliance (places T for the x and z torques)
    # effects
    sinkage_exponent: Array | float = 1.0
    terrain_coeff: Array | float = 0.0  # z = terrain_coeff F^(1/n) of the non-linear normal spring
    mu_cap: Array | float = math.inf
    plastic_ratio: Array | float = 0.0
    slip_sinkage: Array | float = 0.0
    shear_length_m: Array | float = 0.0
    rate_friction: Array | float = 0.0
    rate_friction_ref_m_s: Array | float = 0.01
    bulldozing_n_m2: Array | float = 0.0
    excavation_depth_m: Array | float = 0.0
    excavation_scale_m: Array | float = 0.05
    soil_wedge_weight_n_m3: Array | float = 0.0
    soil_wedge_cohesion_n_m2: Array | float = 0.0
    grouser_height_m: Array | float = 0.0
    grouser_count: Array | float = 0.0
    mu_soil: Array | float = 0.0  # tan phi of the soil for the wedge: the friction coefficient without grousers
    side_wedge_n_m3: Array | float = 0.0
    nonlinear: bool = False  # sinkage exponent != 1 on compliant terrain
    history: bool = False  # plastic set or slip excavation: the surface under a spoke moves
    shear: bool = False
    rate: bool = False
    wedge: bool = False

    def __post_init__(self) -> None:
        self._lateral_terms: tuple[Array | float, Array | float, bool, bool, bool] | None = None
        # soil resistances on the hub: bulldozing ahead, the side wall's wedge
        self.bulldozes = bool(np.any(np.asarray(self.bulldozing_n_m2) != 0.0))
        self.side_pushes = bool(np.any(np.asarray(self.side_wedge_n_m3) != 0.0))
        self.pushes = self.bulldozes or self.side_pushes

    @property
    def lateral_terms(self) -> tuple[Array | float, Array | float, bool, bool, bool]:
        """(couple_x, couple_z, with couple_x, with couple_z, isotropic), made on first use.

        The couples of the x and z torques; isotropic: 1/K11 = s_lat on every spoke (K12 = 0 and
        no turning anisotropy), where the disc's return map is the closed-form radial return.
        """
        if self._lateral_terms is None:
            cx = np.asarray(self.sf_perp) - self.sf_lat
            cz = np.asarray(self.sf_lat) - self.sf_par
            iso = bool(np.all(np.asarray(self.d) == 0.0)
                       and np.allclose(np.asarray(self.sf_par) + self.sw_par, self.s_lat, rtol=1e-13, atol=0.0))
            self._lateral_terms = (cx, cz, bool(np.any(cx != 0.0)), bool(np.any(cz != 0.0)), iso)
        return self._lateral_terms

    @property
    def isotropic(self) -> bool:
        return self.lateral_terms[4]

    @classmethod
    def build(cls, params: Sequence[TireParams], scale: Sequence[float] | float = 1.0) -> "SpokeLaw":
        """Coefficients for ``params`` (one per wheel), compliances times ``scale``."""
        plist = list(params)
        scales = [float(scale)] * len(plist) if np.isscalar(scale) else [float(s) for s in scale]  # type: ignore[arg-type]
        shared = all(p == plist[0] for p in plist) and len(set(scales)) == 1
        cols: dict[str, Array | float] = {
            k: _column([getattr(p, k) for p in plist], shared) for k in ("radius_m", "mu")}
        cols.update({k: _column([getattr(p, k) / s for p, s in zip(plist, scales)], shared)  # per spoke: c 2pi/M
                     for k in ("c1", "c2")})
        cols.update({k: _column([s / getattr(p, k) for p, s in zip(plist, scales)], shared)
                     for k in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp")})
        cols["k_w_lat"] = _column([s / p.tyre_lateral_stiffness for p, s in zip(plist, scales)], shared)
        cols["k_f_lat"] = _column([s / p.terrain_lateral_stiffness for p, s in zip(plist, scales)], shared)
        cols.update({k: _column([getattr(p.effects, k) for p in plist], shared) for k in _LAW_EFFECTS})
        return cls._assemble(cols)

    @classmethod
    def from_arrays(cls, values: "Mapping[str, ArrayLike]") -> "SpokeLaw":
        """Continuum coefficients from parameter arrays (keys as TireParams fields;
        effects as ``effects.<name>`` or bare names), broadcast against each other.
        ``k_w_lat`` / ``k_f_lat`` default to ``k_w_par`` / ``k_f_par`` (entry by entry
        where given as NaN)."""
        v = {k.split(".", 1)[-1] if k.startswith("effects.") else k: np.asarray(a, dtype=float)
             for k, a in values.items()}
        missing = [k for k in ("radius_m", "k_w_par", "k_w_perp", "k_f_par", "k_f_perp", "mu") if k not in v]
        if missing:
            raise KeyError(f"parameter arrays lack {', '.join(missing)}")
        cols: dict[str, Array | float] = {k: v[k] for k in ("radius_m", "mu")}
        cols.update({k: v.get(k, np.asarray(0.0)) for k in ("c1", "c2")})
        for lateral, tangential in (("k_w_lat", "k_w_par"), ("k_f_lat", "k_f_par")):
            v[lateral] = np.where(np.isnan(v[lateral]), v[tangential], v[lateral]) if lateral in v else v[tangential]
        with np.errstate(divide="ignore"):
            cols.update({k: 1.0 / v[k] for k in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp", "k_w_lat",
                                                 "k_f_lat")})
        base = Effects()
        cols.update({k: v.get(k, np.asarray(getattr(base, k), dtype=float)) for k in _LAW_EFFECTS})
        return cls._assemble(cols)

    @classmethod
    def _assemble(cls, c: Mapping[str, Array | float]) -> "SpokeLaw":
        """Derived coefficients from per-spoke columns (compliances under the stiffness names)."""
        sw_par, sw_perp, sf_par, sf_perp = c["k_w_par"], c["k_w_perp"], c["k_f_par"], c["k_f_perp"]
        n = c["sinkage_exponent"]
        nonlinear = bool(np.any((np.asarray(n) != 1.0) & (np.asarray(sf_perp) > 0.0)))
        coeff: Array | float = 0.0
        cap: Array | float = math.inf
        if nonlinear:
            ref = 0.1 * np.asarray(c["radius_m"])
            coeff = ref ** (1.0 - 1.0 / np.asarray(n)) * np.asarray(sf_perp) ** (1.0 / np.asarray(n))
            cap = np.where(np.asarray(n) != 1.0, tyre_mu_cap(sw_par, sw_perp), np.inf)  # linear wheels: no cap
            if np.ndim(cap) == 0:
                coeff, cap = float(coeff), float(cap)
        arr = {k: np.asarray(c[k]) for k in ("plastic_ratio", "slip_sinkage", "shear_length_m", "rate_friction",
                                             "excavation_depth_m", "soil_wedge_weight_n_m3",
                                             "soil_wedge_cohesion_n_m2", "grouser_height_m")}
        c1, c2 = c["c1"], c["c2"]
        mu = c["mu"]
        if np.any(arr["grouser_height_m"] > 0.0):
            mu = mu + grouser_friction(mu, c["grouser_height_m"], c["grouser_count"], c["radius_m"])
            mu = float(mu) if np.ndim(mu) == 0 else mu
        return cls(radius=c["radius_m"], mu=mu, mu_soil=c["mu"], a1=sf_par + sw_perp, a2=sf_perp + sw_par,
                   d=sw_par - sw_perp,
                   sf_par=sf_par, sf_perp=sf_perp, sw_par=sw_par, sw_perp=sw_perp, couple=sf_par - sf_perp,
                   c1=c1, c2=c2, damped=bool(np.any(np.asarray(c1) > 0) or np.any(np.asarray(c2) > 0)),
                   s_lat=c["k_w_lat"] + c["k_f_lat"], sf_lat=c["k_f_lat"],
                   terrain_coeff=coeff, mu_cap=cap, nonlinear=nonlinear,
                   history=bool(np.any(arr["plastic_ratio"] > 0) or np.any(arr["slip_sinkage"] > 0)
                                or np.any(arr["excavation_depth_m"] > 0)),
                   shear=bool(np.any(arr["shear_length_m"] > 0)), rate=bool(np.any(arr["rate_friction"] > 0)),
                   wedge=bool(np.any(arr["soil_wedge_weight_n_m3"] > 0) or np.any(arr["soil_wedge_cohesion_n_m2"] > 0)),
                   **{k: c[k] for k in _LAW_EFFECTS})

    @property
    def has_effects(self) -> bool:
        return self.nonlinear or self.history or self.shear or self.rate or self.wedge

    def take(self, mask: NDArray[np.bool_], shape: tuple[int, ...]) -> "SpokeLaw":
        """The coefficients of the spokes ``mask`` selects from arrays of ``shape``, as flat arrays."""
        picked = {f.name: np.broadcast_to(getattr(self, f.name), shape)[mask] for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray) and np.ndim(getattr(self, f.name))}
        return replace(self, **picked)  # __post_init__ recomputes the derived coefficients

    # -- the law ------------------------------------------------------------------
    def effective_penetration(self, pen: Array, pen_max: Array, slip_travel: Array, cos_phi: Array) -> Array:
        """Penetration the springs see: plastic set on unloading, minus slip excavation.

        Loading follows the geometric penetration; unloading from pen_max leaves a rut of
        rho times the terrain's share of the deepest penetration (:meth:`rut_penetration`);
        slip digs the terrain by slip_sinkage x the tip's path j over the soil and by the
        saturating excavation D (1 - exp(-j/L)) (:mod:`.soil`).
        The difference to ``pen`` is the depth of the anchor C below the undisturbed
        surface; the terrain takes F_z times its increase as work.
        """
        return self.rut_penetration(pen, pen_max, cos_phi) - self.dug(slip_travel)

    def rut_share(self, cos_phi: Array) -> Array:
        """q = s_f⊥ / s22(phi): the terrain's share of a spoke's vertical compliance (1 on a rigid tyre, 0 on
        rigid terrain), the share of its penetration that compresses the terrain while F_x = 0."""
        s22 = self.a2 - self.d * (cos_phi * cos_phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.asarray(self.sf_perp) > 0.0, self.sf_perp / s22, 0.0)

    def rut_penetration(self, pen: Array, pen_max: Array, cos_phi: Array) -> Array:
        """Penetration over the plastic rut: (pen - rho q pen_max) / (1 - rho q) on unloading.

        Only the terrain takes a permanent set, rho times its compression q pen_max; the tyre recovers.
        With the terrain's unloading line of slope k_f⊥ / (1 - rho) in series with the tyre, the spoke's
        force on unloading is (pen - rho q pen_max) / (s_w + (1 - rho) s_f⊥), which is this penetration
        over the series compliance (exact while F_x = 0; a rigid tyre, q = 1, has rho's line itself).
        """
        rho = self.plastic_ratio * self.rut_share(cos_phi)
        return np.where(pen < pen_max, (pen - rho * pen_max) / (1.0 - rho), pen)

    def dug(self, slip_travel: Array) -> Array | float:
        """Soil dug from under a spoke by its tip's path over the soil [m] (0 without slip-sinkage effects)."""
        depth: Array | float = 0.0
        if np.any(np.asarray(self.slip_sinkage) > 0.0):
            with np.errstate(invalid="ignore"):  # 0 x inf for a locked wheel's endless travel
                depth = np.where(np.asarray(self.slip_sinkage) > 0.0, self.slip_sinkage * slip_travel, 0.0)
        if np.any(np.asarray(self.excavation_depth_m) > 0.0):
            depth = depth + excavation_depth(slip_travel, self.excavation_depth_m, self.excavation_scale_m)
        return depth

    def soil_shear(self, shear_travel: Array, phi: Array, height_m: Array | float, vx: Array | float,
                   rim: Array | float, vy: Array | float = 0.0) -> Array:
        """Shear displacement j that builds the friction up: the tip's path since contact onset, at most the
        soil element's under it (:func:`.soil.soil_shear_path`; hub speed ``vx``, ``vy`` and rim speed
        ``rim`` = R omega in any common unit)."""
        return np.minimum(shear_travel, soil_shear_path(self.radius, phi, height_m, vx, rim, vy))

    def friction(self, shear_travel: Array | None, tip_speed_m_s: Array | None) -> Array | float:
        """Friction limit: Janosi–Hanamoto build-up with the shear displacement j (:meth:`soil_shear`), slip-rate gain."""
        mu = self.mu
        if self.shear and shear_travel is not None:
            length = np.where(np.asarray(self.shear_length_m) > 0.0, self.shear_length_m, 1.0)
            build = np.where(np.asarray(self.shear_length_m) > 0.0, -np.expm1(-shear_travel / length), 1.0)
            mu = mu * build
        if self.rate and tip_speed_m_s is not None:
            mu = mu * (1.0 + self.rate_friction * np.log1p(np.abs(tip_speed_m_s) / self.rate_friction_ref_m_s))
        return mu

    def stiffness(self, cos_phi: Array, sin_phi: Array) -> tuple[Array, Array, Array, Array]:
        """K(phi) of the linear law: (K11, K12, K22, s22), the series stiffness inverted from the summed
        compliance s11 = a1 + d cos², s22 = a2 - d cos², s12 = d cos sin (the compiled ``kernel.law.stiffness``)."""
        dcc = self.d * (cos_phi * cos_phi)
        s11 = self.a1 + dcc
        s22 = self.a2 - dcc
        s12 = self.d * (cos_phi * sin_phi)
        inv = 1.0 / (s11 * s22 - s12 * s12)
        return s22 * inv, s12 * -inv, s11 * inv, s22

    def resolve(self, cos_phi: Array, sin_phi: Array, pen: Array, anchor: Array, contact: NDArray[np.bool_],
                mu: Array | float | None = None, out: Array | None = None, anchor_y: Array | None = None,
                out_fy: Array | None = None, held_energy: bool = True) -> Resolved:
        """Place C by the return map and return forces and energies of the spokes.

        Args:
            cos_phi, sin_phi: spoke angle from the downward vertical.
            pen: penetration the springs see [m] (> 0 in contact).
            anchor: C's x relative to the hub, held from the last instant [m].
            contact: which spokes touch; the others get zero force and energy.
            mu: friction limit per spoke (default the law's mu).
            out: optional (4, ...) buffer that receives fx, fz, e_held, e_new,
                so that a caller can sum them in one reduction.
            anchor_y: C's y relative to the hub [m]: resolve in three dimensions
                (the friction disc of :mod:`.disc`); None = the planar law.
            out_fy: optional buffer for the lateral force (with ``anchor_y``).
            held_energy: compute e_held (with ``anchor_y``; the time-stepped wheel books
                friction by its own trapezoid and passes False).
        """
        mu = self.mu if mu is None else mu
        if self.nonlinear:
            res = resolve_nonlinear(self, cos_phi, sin_phi, pen, anchor, contact, mu, out)
            return res if anchor_y is None else lateral_within(self, res, anchor_y, contact, mu, out_fy)
        k11, k12, k22, s22 = self.stiffness(cos_phi, sin_phi)
        k12_pen = k12 * pen
        k22_pen = k22 * pen
        tip_x = self.radius * sin_phi
        held = tip_x - anchor
        if anchor_y is not None:
            return resolve_disc(self, held, pen, anchor, anchor_y, contact, mu, k11, k12, k12_pen, k22_pen, s22,
                                out, out_fy, held_energy)
        e_held = ((k22_pen - k12 * held) * pen - (k12_pen - k11 * held) * held) * 0.5
        mu_k12 = mu * k12
        slope_f = k11 + mu_k12
        slope_b = k11 - mu_k12
        mu_k22_pen = mu * k22_pen
        bounded = (slope_f * slope_b).min() > 0.0
        if bounded:  # a, b > 0 (their sum is 2 K11 > 0)
            lo = tip_x - (mu_k22_pen + k12_pen) / slope_f
            hi = tip_x + (mu_k22_pen - k12_pen) / slope_b
        else:  # a or b <= 0: that side of the feasible set is open (MODEL.md)
            ok_f = slope_f > 0.0
            ok_b = slope_b > 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                lo = np.where(ok_f, tip_x - (mu_k22_pen + k12_pen) / slope_f, -np.inf)
                hi = np.where(ok_b, tip_x + (mu_k22_pen - k12_pen) / slope_b, np.inf)
        moved = np.minimum(np.maximum(anchor, lo), hi)
        dx = tip_x - moved
        if out is None:
            out = np.empty((4,) + np.shape(dx))
        fx, fz, e_hold, e_new = out[0, ...], out[1, ...], out[2, ...], out[3, ...]
        np.multiply(k12_pen - k11 * dx, contact, out=fx)
        np.multiply(k22_pen - k12 * dx, contact, out=fz)
        np.multiply(e_held, contact, out=e_hold)
        np.multiply(fz * pen - fx * dx, 0.5, out=e_new)
        if bounded:
            slip = moved - anchor
        else:  # a locked spoke's unbounded stick holds its anchor at -inf: it does not slip
            with np.errstate(invalid="ignore"):
                slip = np.where(moved == anchor, 0.0, moved - anchor)
        return Resolved(anchor=np.where(contact, moved, anchor), slip=slip, fx=fx, fz=fz,
                        e_held=e_hold, e_new=e_new)

    def terrain_solve(self, rhs: Array, slope: Array) -> tuple[Array, Array]:
        """F >= 0 and z = terrain_coeff F^(1/n) with slope F + z = rhs (:func:`.spring.terrain_solve`)."""
        return terrain_solve(self, rhs, slope)

    def compression(self, res: Resolved) -> Array:
        """Normal compression z of the terrain spring under the resolved force [m]."""
        return res.z if res.z is not None else self.sf_perp * res.fz

    def bounds(self, cos_phi: Array, sin_phi: Array, pen: Array, mu: Array | float) -> tuple[Array, Array]:
        """Feasible interval [lo, hi] of the anchor x at penetration ``pen`` (±inf on an open side)."""
        if self.nonlinear:
            return nonlinear_bounds(self, cos_phi, sin_phi, pen, mu)
        k11, k12, k22, _ = self.stiffness(cos_phi, sin_phi)
        slope_f, slope_b = k11 + mu * k12, k11 - mu * k12
        tip_x = self.radius * sin_phi
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(slope_f > 0.0, tip_x - (mu * k22 + k12) * pen / slope_f, -np.inf)
            hi = np.where(slope_b > 0.0, tip_x + (mu * k22 - k12) * pen / slope_b, np.inf)
        return lo, hi

    def torque(self, fx: Array, fz: Array, anchor: Array, anchor_z: Array | float, z: Array | None = None
               ) -> Array:
        """tau_y = (T - B) x F with T = C - (s_f∥ F_x, z) and C = (anchor, anchor_z) relative to the hub.

        ``z`` is the normal compression of the terrain spring (s_f⊥ F_z when None:
        the eq. 3.6 couple of the linear law). ``anchor_z`` = -eta on the undisturbed
        surface, lower where a rut or excavation lies under the spoke.

        An infinite anchor is a locked spoke's unbounded stick (:mod:`.locked`): with a stretch
        dx -> inf the force is -(K11, K12) dx and the torque K12 (couple K11 - 1) dx², whose
        bracket is negative (K11 <= k_f∥), so the torque is -sign(F_x) inf, the limit that
        the terms above, inf - inf, cannot give.
        """
        if z is None:
            if not np.isinf(anchor).any():
                return self.couple * fx * fz - anchor * fz + anchor_z * fx
            with np.errstate(invalid="ignore"):
                tau = self.couple * fx * fz - anchor * fz + anchor_z * fx
            return np.where(np.isinf(anchor), np.copysign(np.inf, -fx), tau)
        return (anchor_z - z) * fx - (anchor - self.sf_par * fx) * fz

    def torque_xz(self, fx: Array, fy: Array, fz: Array, anchor: Array, anchor_y: Array, anchor_z: Array | float,
                  z: Array | None = None) -> tuple[Array, Array]:
        """(tau_x, tau_z) of (T - B) x F, T = C - (s_f∥ F_x, s_f_lat F_y, z), C = (anchor, anchor_y, anchor_z).

        tau_x = (c_y - s_f_lat F_y) F_z - (anchor_z - z) F_y (overturning moment),
        tau_z = c_x F_y - c_y F_x + (s_f_lat - s_f∥) F_x F_y (aligning moment); z = s_f⊥ F_z
        for the linear law (then tau_x = c_y F_z - anchor_z F_y + (s_f⊥ - s_f_lat) F_y F_z).
        """
        couple_x, couple_z, with_x, with_z, _ = self.lateral_terms
        if z is None:
            tau_x = anchor_y * fz + fy * (couple_x * fz - anchor_z) if with_x else anchor_y * fz - anchor_z * fy
        else:
            tau_x = (anchor_y - self.sf_lat * fy) * fz - (anchor_z - z) * fy
        tau_z = anchor * fy - anchor_y * fx
        if with_z:
            tau_z = tau_z + couple_z * fx * fy
        return tau_x, tau_z


#: Effect fields the law carries as columns.
_LAW_EFFECTS = ("sinkage_exponent", "plastic_ratio", "slip_sinkage", "shear_length_m", "rate_friction",
                "rate_friction_ref_m_s", "bulldozing_n_m2", "excavation_depth_m", "excavation_scale_m",
                "soil_wedge_weight_n_m3", "soil_wedge_cohesion_n_m2", "grouser_height_m", "grouser_count",
                "side_wedge_n_m3")


def spoke_scale(spokes: int) -> float:
    """Compliance factor of one of M discrete spokes: M / 2 pi."""
    return spokes / (2.0 * math.pi)
