"""Contact mechanics of one spoke, vectorised over any array shape.

A spoke tip P sits at angle phi from the downward vertical (positive toward +x)
and penetration pi = R cos(phi) - eta. The terrain spring is anchored at
C = (psi, 0); tyre and terrain springs meet at the massless point T. All
functions take compliances (1/stiffness, 0 for a rigid part) so that infinite
stiffnesses give the rigid limits exactly, with no NaN or overflow.

Coordinates here are relative to the hub: x forward, z up, hub at (0, eta).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import TireParams

Array = NDArray[np.float64]


def compliances(params: TireParams, scale: float = 1.0) -> tuple[float, float, float, float]:
    """(s_w∥, s_w⊥, s_f∥, s_f⊥) = scale / k, with 1/inf = 0 [m/N per (rad/scale)]."""
    return tuple(scale / getattr(params, k) for k in ("k_w_par", "k_w_perp", "k_f_par", "k_f_perp"))


def effective_stiffness(cos_phi: ArrayLike, sin_phi: ArrayLike, sw_par: ArrayLike, sw_perp: ArrayLike,
                        sf_par: ArrayLike, sf_perp: ArrayLike) -> tuple[Array, Array, Array]:
    """Series stiffness K_eff = (K_f⁻¹ + K_w⁻¹)⁻¹ as (K11, K12, K22).

    K_w = k_w∥ t1 t1ᵀ + k_w⊥ t2 t2ᵀ with t1 = (-cos, -sin), t2 = (sin, -cos);
    K_f = diag(k_f∥, k_f⊥). Inverting the summed compliance keeps rigid
    (zero-compliance) parts exact.
    """
    c = np.asarray(cos_phi, dtype=float)
    s = np.asarray(sin_phi, dtype=float)
    cc, ss, cs = c * c, s * s, c * s
    s11 = sf_par + sw_par * cc + sw_perp * ss
    s22 = sf_perp + sw_par * ss + sw_perp * cc
    s12 = (np.asarray(sw_par) - sw_perp) * cs
    det = s11 * s22 - s12 * s12
    return s22 / det, -s12 / det, s11 / det


def slip_bounds(k11: Array, k12: Array, k22: Array, mu: ArrayLike, tip_x: Array,
                penetration: Array) -> tuple[Array, Array]:
    """Feasible interval [lo, hi] of the anchor psi where beta+ >= 0 and beta- >= 0.

    beta± = mu N ± H are linear in psi with slopes K11 + mu K12 (∝ a) and
    -(K11 - mu K12) (∝ -b). For a, b > 0 the set is [root(beta+), root(beta-)];
    when a <= 0 only the upper bound remains, when b <= 0 only the lower one
    (a + b > 0, so never both). Unbounded sides are ±inf.
    """
    slope_fwd = k11 + mu * k12
    slope_bwd = k11 - mu * k12
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(slope_fwd > 0.0, tip_x - (mu * k22 + k12) * penetration / slope_fwd, -np.inf)
        hi = np.where(slope_bwd > 0.0, tip_x + (mu * k22 - k12) * penetration / slope_bwd, np.inf)
    return lo, hi


def spoke_force(k11: Array, k12: Array, k22: Array, dx: Array, dz: Array) -> tuple[Array, Array]:
    """Force of the terrain on the wheel, F = -K_eff (P - C), with P - C = (dx, dz)."""
    return -(k11 * dx + k12 * dz), -(k12 * dx + k22 * dz)


def stored_energy(k11: Array, k12: Array, k22: Array, dx: Array, dz: Array) -> Array:
    """V = ½ (P - C)ᵀ K_eff (P - C) [J]."""
    return 0.5 * (k11 * dx * dx + 2.0 * k12 * dx * dz + k22 * dz * dz)


def contact_torque(fx: Array, fz: Array, anchor_x: Array, eta: ArrayLike, sf_par: ArrayLike,
                   sf_perp: ArrayLike) -> Array:
    """Torque about +y of the spoke force acting through T (eq. 3.6 couple included).

    T = C - S_f F (the terrain spring's stretch), so with C = (psi, -eta)
    relative to the hub, tau_y = (T - B) × F = -eta Fx - psi Fz + (s_f∥ - s_f⊥) Fx Fz.
    """
    return -np.asarray(eta) * fx - anchor_x * fz + (np.asarray(sf_par) - sf_perp) * fx * fz


def critical_mu(params: TireParams) -> float:
    """Lemma 3: all spokes stick in vertical loading at every deflection iff mu >= mu*.

    Delta = (k_f∥ (k_w∥ + k_w⊥) + 2 k_w∥ k_w⊥) / (k_f∥ (k_w∥ - k_w⊥)), mu* = 1/sqrt(Delta² - 1);
    0 when k_w∥ = k_w⊥ (no coupling) or the tyre is rigid.
    """
    delta = lemma3_delta(params)
    return 0.0 if not np.isfinite(delta) else float(1.0 / np.sqrt(delta * delta - 1.0))


def lemma3_delta(params: TireParams) -> float:
    """Signed Delta of Lemma 3 (|Delta| > 1), written in compliances; ±inf when uncoupled."""
    sw_par, sw_perp, sf_par, _ = compliances(params)
    # Delta = (sf (sw∥ + sw⊥) ... ) rewritten: multiply numerator and denominator by sw∥ sw⊥ sf∥.
    num = (sw_par + sw_perp) + 2.0 * sf_par
    den = sw_perp - sw_par
    if den == 0.0:
        return float(np.inf)
    return float(num / den)


def worst_spoke_angle(params: TireParams) -> float:
    """|phi| at which vertical loading is closest to slip: cos 2 phi = 1/Delta [rad]."""
    delta = lemma3_delta(params)
    return 0.5 * float(np.arccos(1.0 / delta)) if np.isfinite(delta) else 0.0
