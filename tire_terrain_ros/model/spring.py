"""The non-linear normal terrain spring of the contact law (``sinkage_exponent`` n != 1).

The spring carries f(z) = k_f⊥ (z / z_ref)^(n-1) z at compression z (z_ref = R/10), in
series with the linear tyre spring; given the force the stretch is explicit, so the held
state and both friction edges reduce to one monotone scalar equation each, solved here by
Newton's method to rounding (derivation in :mod:`.law`). Vectorised over any array shape.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .resolved import Resolved

Array = NDArray[np.float64]

#: Newton iterations of the non-linear terrain spring stop at this relative step.
_NEWTON_RTOL = 1e-15
_NEWTON_MAX = 60


class SpringLaw(Protocol):
    """The coefficients of :class:`~.law.SpokeLaw` the non-linear spring reads (per spoke, compliances)."""

    radius: Array | float
    a1: Array | float  # s11 = a1 + d cos²
    d: Array | float
    sw_par: Array | float
    mu_cap: Array | float
    sinkage_exponent: Array | float
    terrain_coeff: Array | float  # z = terrain_coeff F^(1/n)


def resolve_nonlinear(law: SpringLaw, cos_phi: Array, sin_phi: Array, pen: Array, anchor: Array,
                      contact: NDArray[np.bool_], mu: Array | float, out: Array | None) -> Resolved:
    """The return map with the non-linear normal terrain spring (module docstring)."""
    mu = np.minimum(mu, law.mu_cap)
    dcc = law.d * (cos_phi * cos_phi)
    s11 = law.a1 + dcc  # S_w + s_f∥ in x
    t22 = law.sw_par - dcc  # the tyre's share of the normal compliance
    s12 = law.d * (cos_phi * sin_phi)
    tip_x = law.radius * sin_phi
    held = tip_x - anchor
    depth = np.maximum(pen, 0.0)
    y_held = pen + s12 * held / s11
    shape = np.broadcast_shapes(np.shape(held), np.shape(t22), np.shape(mu))
    slopes = np.stack([np.broadcast_to(a, shape) for a in (t22 - mu * s12, t22 + mu * s12,
                                                            t22 - s12 * s12 / s11)])
    rhs = np.stack([np.broadcast_to(a, shape) for a in (depth, depth, np.abs(y_held))])
    load, comp = terrain_solve(law, rhs, np.maximum(slopes, 0.0))
    sign = np.sign(y_held)  # a held state may pull: the spring's odd extension, projected away below
    fz_held, z_held = sign * load[2], sign * comp[2]
    fx_held = -(held + s12 * fz_held) / s11
    lo = tip_x - (mu * s11 - s12) * load[0]  # beta+ = 0: F = (-mu, 1) F_z
    hi = tip_x + (mu * s11 + s12) * load[1]  # beta- = 0: F = (mu, 1) F_z
    fwd, bwd = anchor < lo, anchor > hi
    moved = np.minimum(np.maximum(anchor, lo), hi)
    fz = np.where(fwd, load[0], np.where(bwd, load[1], fz_held))
    fx = np.where(fwd, -mu * load[0], np.where(bwd, mu * load[1], fx_held))
    z = np.where(fwd, comp[0], np.where(bwd, comp[1], z_held)) * contact
    if out is None:
        out = np.empty((4,) + shape)
    np.multiply(fx, contact, out=out[0])
    np.multiply(fz, contact, out=out[1])
    np.multiply(spring_energy(law, fx_held, fz_held, z_held, s11, s12, t22), contact, out=out[2])
    out[3] = spring_energy(law, out[0], out[1], z, s11, s12, t22)
    return Resolved(anchor=np.where(contact, moved, anchor), slip=moved - anchor, fx=out[0], fz=out[1],
                    e_held=out[2], e_new=out[3], z=z)


def nonlinear_bounds(law: SpringLaw, cos_phi: Array, sin_phi: Array, pen: Array,
                     mu: Array | float) -> tuple[Array, Array]:
    """Feasible interval [lo, hi] of the anchor x at penetration ``pen``: both friction edges, F_x = ∓mu F_z."""
    mu = np.minimum(mu, law.mu_cap)
    dcc = law.d * (cos_phi * cos_phi)
    s11, t22, s12 = law.a1 + dcc, law.sw_par - dcc, law.d * (cos_phi * sin_phi)
    depth = np.maximum(pen, 0.0)
    shape = np.broadcast_shapes(np.shape(depth), np.shape(t22), np.shape(mu))
    slopes = np.stack([np.broadcast_to(a, shape) for a in (t22 - mu * s12, t22 + mu * s12)])
    load, _ = terrain_solve(law, np.stack([np.broadcast_to(depth, shape)] * 2), np.maximum(slopes, 0.0))
    tip_x = law.radius * sin_phi
    return tip_x - (mu * s11 - s12) * load[0], tip_x + (mu * s11 + s12) * load[1]


def spring_energy(law: SpringLaw, fx: Array, fz: Array, z: Array, s11: Array, s12: Array, t22: Array) -> Array:
    """V = ½ (s11 F_x² + 2 s12 F_x F_z + t22 F_z²) + F_z z / (n + 1): tyre, terrain tangential, terrain normal."""
    return 0.5 * (s11 * fx * fx + 2.0 * s12 * fx * fz + t22 * fz * fz) + fz * z / (
        np.asarray(law.sinkage_exponent) + 1.0)


def terrain_solve(law: SpringLaw, rhs: Array, slope: Array) -> tuple[Array, Array]:
    """F >= 0 and z = terrain_coeff F^(1/n) with slope F + z = rhs (rhs, slope >= 0).

    In x with F = x^q, z = c x^r (q = n, r = 1 for n >= 1; q = 1, r = 1/n below),
    slope x^q + c x^r - rhs is convex and increasing, so Newton's method from the
    smaller of the two one-term roots descends monotonically onto the root.
    """
    n = np.asarray(law.sinkage_exponent, dtype=float)
    c = law.terrain_coeff
    if n.ndim == 0:
        q, r = (float(n), 1.0) if n >= 1.0 else (1.0, 1.0 / float(n))
    else:
        q, r = np.where(n >= 1.0, n, 1.0), np.where(n >= 1.0, 1.0, 1.0 / n)
    unit_r = n.ndim == 0 and n >= 1.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = np.minimum((rhs / slope) ** (1.0 / q), (rhs / c) ** (1.0 / r))  # each term alone: above the root
        x[~(rhs > 0.0)] = 0.0
        grad = np.empty_like(x)
        for _ in range(_NEWTON_MAX):
            xq1 = x ** (q - 1.0)
            xr1 = 1.0 if unit_r else x ** (r - 1.0)
            np.multiply(q * slope, xq1, out=grad)
            grad += r * c * xr1
            step = np.divide(slope * xq1 * x + c * xr1 * x - rhs, grad, out=np.zeros_like(x), where=grad > 0.0)
            x -= step
            np.maximum(x, 0.0, out=x)
            if not (np.abs(step) > _NEWTON_RTOL * x).any():
                break
    return x ** q, c * x ** r
