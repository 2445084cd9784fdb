"""A rigid wheel on soil: normal and shear stress distributions around the rim (Bekker, Wong and Reece).

This is the truth of the blind suite's steady datasets, written from the
terramechanics literature and sharing no code or formula with the spoke model's
effects or with the diagnosis. A rigid wheel of radius R and width b runs at
sinkage h (the rim's lowest point below the undisturbed surface), carriage speed
V and rim speed R omega. Angles theta are measured on the rim from the downward
vertical, positive forward (+x); the rim touches the soil for -theta_f <= theta
<= theta_f, cos theta_f = 1 - h/R. The stresses on the wheel are integrated as in
Wong and Reece (1967), J. Terramechanics 4(1) and 4(2):

    Fx = b R int (tau cos theta - sigma sin theta) dtheta      (drawbar pull, + forward)
    Fz = b R int (sigma cos theta + tau sin theta) dtheta      (load carried, + up)
    Ty = -b R^2 int tau dtheta                                (terrain torque on the wheel about +y)

Normal stress (radial): sigma = k_n z_ref (z / z_ref)^n on the soil's depth
z(theta) = R cos theta - R + h below the surface (Bekker 1956, n = 1 a linear
Winkler soil). Unloading behind the deepest point follows the loading curve
(elastic soil) or, with a rebound ratio lambda < 1, a line of slope
sigma'(z_max) / lambda (Wong 2008, *Theory of Ground Vehicles*, ch. 2.5,
repetitive loading). Shear stress (tangential) is elastic-plastic along each
soil element's history: d tau = k_t dj, |tau| <= c + mu sigma (Mohr-Coulomb).
The shear displacement j follows a soil element that stays at its place along
the track and is pressed straight down by the rim (Winkler soil: it moves down
at V tan theta, so that it keeps touching the rim), while the rim passes over
it in the time R (sin theta_f - sin theta) / V. The rim then slides over it at
the tangential slip velocity v_j = R omega - V / cos theta, and

    j(theta) = R ((R omega / V) (sin theta_f - sin theta) - (theta_f - theta)),

which is finite for a locked wheel (omega = 0: j = -R (theta_f - theta)) as long
as V > 0, and negative at zero slip (free rolling needs a small positive slip).

Options, each off at its default (they are the suite's withheld mechanisms):
``n`` (Bekker exponent); ``rebound`` (lambda); ``shear_build_m`` (friction
mobilised hyperbolically with the element's slip path J = int |v_j| dt, Kondner
1963: c + mu sigma J / (J + K_h)); ``rate_c``, ``rate_p`` (friction
mu (1 + c (|v_j| / v_ref)^p)); ``weak_c``, ``weak_v_m_s`` (friction that falls
with the slip velocity, mu (1 - c (1 - exp(-|v_j| / v_w))), the rate weakening of
sheared granular layers); ``visc_pa``, ``visc_q`` (a viscous shear stress
eta (|v_j| / v_ref)^q that does not scale with the normal stress); ``dig_m``,
``dig_path_m`` (soil carried away by the slipping rim: the surface under the
element drops by d (1 - exp(-J / L)), a saturating excavation); ``wedge_lin_n_m2``,
``wedge_quad_n_m3``, ``wedge_lift`` (passive soil wedge ahead of the rim,
b (a1 h + a2 h^2) against the travel, tilted up by the wall friction, Bekker 1960
bulldozing with cohesion); ``peak_a0``, ``peak_a1`` (the stress peak moves to
theta_m = (a0 + a1 i) theta_f with slip index i and the rear stresses map onto the
front profile, Wong and Reece's two-region distribution); ``rate_eps`` (bearing
stiffness (V / v_ref)^eps: loading-rate hardening); ``cohesion_pa`` (apparent
cohesion of moist sand, also stiffening the bearing: k_n (1 + c / c_k)).

Every field of :class:`Soil` broadcasts with the operating points, so many
parameter sets and rows are one call; :func:`solve_sinkage` finds the sinkage
that carries an imposed load (a test bed hangs a weight on the wheel and
measures how deep it goes).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
#: A soil or wheel value: one number, or an array broadcasting with the operating points.
SoilValue = Union[float, Array]

#: Reference depth of the normal modulus [m] and reference speed of the rate laws [m/s].
Z_REF_M = 0.01
V_REF_M_S = 0.01
#: Cohesion that doubles the bearing modulus [Pa].
COHESION_STIFFENING_PA = 2000.0
#: Rim points of the stress integration.
THETA_POINTS = 81


@dataclass(frozen=True)
class Soil:
    """Wheel and soil; every field is a float or an array broadcasting with the operating points."""

    radius_m: SoilValue = 0.058
    width_m: SoilValue = 0.05
    k_n: SoilValue = 2.0e6            # normal modulus [Pa/m] (at Z_REF_M for n != 1)
    k_t: SoilValue = 2.0e6            # shear modulus of the elastic range [Pa/m]
    mu: SoilValue = 0.6               # tan(friction angle)
    n: SoilValue = 1.0
    rebound: SoilValue = 1.0
    shear_build_m: SoilValue = 0.0
    rate_c: SoilValue = 0.0
    rate_p: SoilValue = 0.5
    weak_c: SoilValue = 0.0
    weak_v_m_s: SoilValue = 0.01
    visc_pa: SoilValue = 0.0
    visc_q: SoilValue = 1.0
    dig_m: SoilValue = 0.0
    dig_path_m: SoilValue = 0.01
    wedge_lin_n_m2: SoilValue = 0.0
    wedge_quad_n_m3: SoilValue = 0.0
    wedge_lift: SoilValue = 0.0
    peak_a0: SoilValue = 0.0
    peak_a1: SoilValue = 0.0
    rate_eps: SoilValue = 0.0
    cohesion_pa: SoilValue = 0.0

    def replace(self, **changes: SoilValue) -> "Soil":
        return dataclasses.replace(self, **changes)

    def fields(self) -> dict[str, Array]:
        return {f.name: np.asarray(getattr(self, f.name), dtype=float) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class Contact:
    """Forces of the soil on the wheel at the given sinkage (broadcast shape of the inputs)."""

    sinkage_m: Array
    fx_n: Array
    fz_n: Array
    ty_nm: Array
    entry_rad: Array


def slip_index(carriage_m_s: ArrayLike, rim_m_s: ArrayLike) -> Array:
    """Slip index i = (R omega - V) / max(R omega, V): -1 locked, 0 free, -> 1 spinning (the CMU convention)."""
    v, w = np.asarray(carriage_m_s, dtype=float), np.asarray(rim_m_s, dtype=float)
    return (w - v) / np.maximum(np.maximum(w, v), 1e-12)


def _normal(p: dict[str, Array], z: Array) -> Array:
    """Loading-curve normal stress sigma(z) [Pa] for z >= 0."""
    zz = np.maximum(z, 0.0)
    return p["k_eff"] * Z_REF_M * (zz / Z_REF_M) ** p["n"]


def contact(soil: Soil, sinkage_m: ArrayLike, carriage_m_s: ArrayLike, rim_m_s: ArrayLike,
            points: int = THETA_POINTS) -> Contact:
    """Forces at a given sinkage, carriage speed V > 0 and rim speed R omega >= 0."""
    p = soil.fields()
    h, v, w = (np.asarray(a, dtype=float) for a in (sinkage_m, carriage_m_s, rim_m_s))
    shape = np.broadcast_shapes(h.shape, v.shape, w.shape, *(a.shape for a in p.values()))
    p = {k: np.broadcast_to(a, shape) for k, a in p.items()}
    h, v, w = (np.broadcast_to(a, shape) for a in (h, v, w))
    r = p["radius_m"]
    h = np.clip(h, 1e-7 * r, 0.999 * r)
    v = np.maximum(v, 1e-9)
    p["k_eff"] = p["k_n"] * (v / V_REF_M_S) ** p["rate_eps"] * (1.0 + p["cohesion_pa"] / COHESION_STIFFENING_PA)
    tf = np.arccos(1.0 - h / r)
    u = np.linspace(0.0, 1.0, points).reshape((points,) + (1,) * len(shape))
    theta = tf * (1.0 - 2.0 * u)                                   # (K, *shape), front to rear
    dtheta = 2.0 * tf / (points - 1)
    cos, sin = np.cos(theta), np.sin(theta)
    # shear displacement and slip path of the soil element now under theta
    j = r * ((w / v) * (np.sin(tf) - sin) - (tf - theta))
    vj = w - v / np.maximum(cos, 0.05)
    rate = np.abs(w * cos / v - 1.0) * r                          # |dj/dtheta|: the slip path J grows by it
    path = np.concatenate([np.zeros((1,) + shape), np.cumsum(0.5 * (rate[1:] + rate[:-1]), axis=0) * dtheta])
    # depth of soil under the rim, with excavation and the stress peak's shift
    depth = r * cos - r + h
    dig = p["dig_m"] * (1.0 - np.exp(-path / np.maximum(p["dig_path_m"], 1e-12)))
    z = depth - dig
    a = p["peak_a0"] + p["peak_a1"] * slip_index(v, w)
    tm = np.clip(a, -0.9, 0.9) * tf
    if np.any(tm != 0.0):
        rear = theta < tm
        mapped = tf - (theta + tf) / np.maximum(tm + tf, 1e-12) * (tf - tm)   # rear angle -> equivalent front angle
        idx = np.clip((tf - mapped) / np.maximum(dtheta, 1e-15), 0, points - 1)
        lo = np.floor(idx).astype(np.int64)
        frac = idx - lo
        hi = np.minimum(lo + 1, points - 1)
        z_front = np.take_along_axis(z, lo, 0) * (1 - frac) + np.take_along_axis(z, hi, 0) * frac
        z = np.where(rear, z_front, z)
    zmax = np.maximum.accumulate(np.maximum(z, 0.0), axis=0)
    sig_load = _normal(p, z)
    sig_max = _normal(p, zmax)
    slope = p["n"] * sig_max / np.maximum(zmax, 1e-12)
    unload = np.maximum(sig_max - slope / np.maximum(p["rebound"], 1e-6) * (zmax - z), 0.0)
    sigma = np.where((p["rebound"] >= 1.0) | (z >= zmax), sig_load, np.where(z > 0.0, unload, 0.0))
    touching = sigma > 0.0
    # shear strength and the element's elastic-plastic shear history
    mu = p["mu"] * (1.0 + p["rate_c"] * (np.abs(vj) / V_REF_M_S) ** p["rate_p"]) * (
        1.0 - p["weak_c"] * (1.0 - np.exp(-np.abs(vj) / np.maximum(p["weak_v_m_s"], 1e-12))))
    mobilised = np.where(p["shear_build_m"] > 0.0, path / (path + np.maximum(p["shear_build_m"], 1e-12)), 1.0)
    limit = np.where(touching, (p["cohesion_pa"] + mu * sigma) * mobilised, 0.0)
    tau = np.empty_like(sigma)
    t = np.zeros(shape)
    for k in range(points):
        step = j[k] - j[k - 1] if k else j[0]
        t = np.clip(t + p["k_t"] * step, -limit[k], limit[k])
        tau[k] = t
    tau = tau + np.where(touching, np.sign(vj) * p["visc_pa"] * (np.abs(vj) / V_REF_M_S) ** p["visc_q"], 0.0)
    wts = np.full((points,) + (1,) * len(shape), 1.0) * dtheta
    wts[0] *= 0.5
    wts[-1] *= 0.5
    br = p["width_m"] * r
    fx = br * np.sum(wts * (tau * cos - sigma * sin), axis=0)
    fz = br * np.sum(wts * (sigma * cos + tau * sin), axis=0)
    ty = -br * r * np.sum(wts * tau, axis=0)
    wedge = p["width_m"] * (p["wedge_lin_n_m2"] * h + p["wedge_quad_n_m3"] * h * h)
    return Contact(h, fx - wedge, fz + wedge * p["wedge_lift"], ty, tf)


def solve_sinkage(soil: Soil, load_n: ArrayLike, carriage_m_s: ArrayLike, rim_m_s: ArrayLike,
                  points: int = THETA_POINTS, tol_n: float = 1e-6, max_iter: int = 60) -> Contact:
    """The sinkage at which the wheel carries ``load_n`` (bracketed Illinois iteration), and its forces.

    Rows whose load the soil cannot carry before the rim's axle reaches the surface
    come back at the deepest sinkage tried (0.999 R), with their smaller load.
    """
    r = np.asarray(soil.radius_m, dtype=float)
    target = np.asarray(load_n, dtype=float)
    shape = np.broadcast_shapes(target.shape, np.shape(carriage_m_s), np.shape(rim_m_s),
                                *(a.shape for a in soil.fields().values()))
    target = np.broadcast_to(target, shape)
    lo = np.broadcast_to(1e-6 * r, shape).astype(float)
    hi = np.broadcast_to(0.999 * r, shape).astype(float)
    f_lo = contact(soil, lo, carriage_m_s, rim_m_s, points).fz_n - target
    f_hi = contact(soil, hi, carriage_m_s, rim_m_s, points).fz_n - target
    side = np.zeros(shape)
    h = hi.copy()
    for _ in range(max_iter):
        h = np.where(f_hi > f_lo, (lo * f_hi - hi * f_lo) / np.where(f_hi != f_lo, f_hi - f_lo, 1.0), 0.5 * (lo + hi))
        h = np.where((h <= lo) | (h >= hi) | ~np.isfinite(h), 0.5 * (lo + hi), h)
        f = contact(soil, h, carriage_m_s, rim_m_s, points).fz_n - target
        if np.all(np.abs(f) <= tol_n * np.maximum(np.abs(target), 1.0)):
            break
        up = f < 0.0
        lo, f_lo = np.where(up, h, lo), np.where(up, f, f_lo)
        hi, f_hi = np.where(up, hi, h), np.where(up, f_hi, f)
        # Illinois: halve the stale end's value when the same side moves twice
        f_hi = np.where(up & (side > 0), 0.5 * f_hi, f_hi)
        f_lo = np.where(~up & (side < 0), 0.5 * f_lo, f_lo)
        side = np.where(up, 1.0, -1.0)
    h = np.where(f_hi < 0.0, hi, h)
    return contact(soil, h, carriage_m_s, rim_m_s, points)
