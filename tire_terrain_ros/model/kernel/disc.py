"""The friction disc's return map for one spoke, compiled: scalar forms of :mod:`..disc` (norms as
sqrt(x² + y²), as there) and of the 3-D
branches of ``SpokeLaw.resolve`` (the linear law's disc, the non-linear law's lateral spring within the
friction left). Same formulas and solver as the reference; the reference stops its safeguarded solver
when every spoke of the batch has converged, this one per spoke (differences at rounding).
"""
from __future__ import annotations

import math

from numba import njit

from .law import _OPTS, MU_CAP, R, resolve_nonlinear, stiffness

NEWTON_STEPS = 2
STEP_TOLERANCE = 3e-5
MAX_ITERATIONS = 100
_TINY = 1e-300


@njit(**_OPTS)
def solve_u(fx, fy, fz, s_x, s_lat, mu, n_inf, coupling):
    """Root of g(u) in (0, 1) by Newton's method kept in a shrinking bracket (``disc.solve_u``)."""
    release = mu * n_inf
    u = release / (math.sqrt(fx * fx + fy * fy) - coupling)
    lo, hi = 0.0, 1.0
    ds = s_lat - s_x
    tol = 1e-13 * (abs(fx) + abs(fy) + mu * abs(fz) + release + abs(coupling))
    cross = fy * s_lat * s_x
    for it in range(MAX_ITERATIONS):
        den = s_x + u * ds
        h = u * s_lat / den
        gx, gy = fx * u, fy * h
        size = math.sqrt(gx * gx + gy * gy)
        g = size - release - coupling * u
        if abs(g) <= tol or hi - lo <= 4e-16:
            return u, it
        if g > 0.0:
            hi = u
        else:
            lo = u
        slope = (fx * gx + gy * cross / (den * den)) / size - coupling
        step = u - g / slope
        u = step if (step >= lo and step <= hi) else 0.5 * (lo + hi)
    return u, MAX_ITERATIONS


@njit(**_OPTS)
def disc_return(fx, fy, fz, s_x, s_lat, k12, mu, n_inf, contact, isotropic):
    """One spoke of ``disc.disc_return``: (fx, fy, fz, dc_x, dc_y, iterations)."""
    coupling = mu * k12 * s_x * fx
    release = mu * n_inf
    fx2 = fx * fx
    u = release / (math.sqrt(fx2 + fy * fy) - coupling)
    if not (u < 1.0 and u >= 0.0 and contact):
        return fx, fy, fz, 0.0, 0.0, 0
    if isotropic:  # the isotropic root is the scaling onto the edge
        fx_new, fy_new = u * fx, u * fy
        dcx = s_x * (fx_new - fx)
        return fx_new, fy_new, fz + k12 * dcx, dcx, s_lat * (fy_new - fy), 0
    ds = s_lat - s_x
    fys = fy * s_lat
    step = 0.0
    for _ in range(NEWTON_STEPS):
        uds = u * ds
        den = s_x + uds
        w = fys / den
        w2 = w * w
        hyp = math.sqrt(fx2 + w2)
        lean = hyp - coupling
        step = (u * lean - release) / (lean - uds * w2 / (den * hyp))
        u = u - step
    if math.isnan(u):  # np.fmax / np.fmin: a NaN becomes the bound
        u = _TINY
    u = min(max(u, _TINY), 1.0)
    iterations = NEWTON_STEPS
    if not (abs(step) <= STEP_TOLERANCE * u * (1.0 - u) + 1e-13):
        u, more = solve_u(fx, fy, fz, s_x, s_lat, mu, n_inf, coupling)
        iterations += more
    fyq = fys / (s_x + u * ds)
    r = release / (math.sqrt(fx2 + fyq * fyq) - coupling)
    fx_new, fy_new = r * fx, r * fyq
    dcx = s_x * (fx_new - fx)
    return fx_new, fy_new, fz + k12 * dcx, dcx, s_lat * (fy_new - fy), iterations


@njit(**_OPTS)
def resolve_disc(cf, s_lat, isotropic, cos_phi, sin_phi, pen, anchor, anchor_y, contact, mu):
    """One spoke of the linear law in 3-D (``law3d.resolve_disc``, no held energy):
    (anchor, anchor_y, slip, slip_y, fx, fy, fz, e_new, iterations)."""
    k11, k12, k22, s22 = stiffness(cf, cos_phi, sin_phi)
    k12_pen = k12 * pen
    k22_pen = k22 * pen
    held = cf[R] * sin_phi - anchor
    fx = k12_pen - k11 * held
    fz = k22_pen - k12 * held
    fy = anchor_y / s_lat
    fx, fy, fz, dcx, dcy, iterations = disc_return(fx, fy, fz, 1.0 / k11, s_lat, k12, mu, pen / s22, contact,
                                                   isotropic)
    on = 1.0 if contact else 0.0
    fx, fz, fy = fx * on, fz * on, fy * on
    new_x, new_y = anchor + dcx, anchor_y + dcy
    e_new = (fz * pen - fx * (held - dcx) + fy * new_y) * 0.5
    return new_x, new_y, dcx, dcy, fx, fy, fz, e_new, iterations


@njit(**_OPTS)
def resolve_lateral_nonlinear(cf, s_lat, cos_phi, sin_phi, pen, anchor, anchor_y, contact, mu):
    """The non-linear law in 3-D: in-plane resolve, then the lateral spring within the friction left
    (``law3d.lateral_within``): (anchor, anchor_y, slip, slip_y, fx, fy, fz, e_new, z)."""
    res = resolve_nonlinear(cf, cos_phi, sin_phi, pen, anchor, contact, mu)
    new_x, slip, fx, fz, e_new, z = res[0], res[1], res[2], res[3], res[5], res[6]
    trial = anchor_y / s_lat
    room = math.sqrt(max((min(mu, cf[MU_CAP]) * fz) ** 2 - fx * fx, 0.0))
    fy = min(max(trial, -room), room) * (1.0 if contact else 0.0)
    new_y = fy * s_lat if contact else anchor_y
    e_new = e_new + 0.5 * s_lat * fy * fy
    return new_x, new_y, slip, new_y - anchor_y, fx, fy, fz, e_new, z
