"""The steady pass of a locked wheel (omega = 0) as one compiled kernel (Numba).

:func:`locked_pass` is the locked branch of ``steady._steady_pass`` point by point,
planar and 3-D: every spoke held in full slide against the unit drag direction
(:mod:`..locked`'s anchor, the forward-slip bound of a straight drag or the
oblique one with the lateral force it leaves), resolved by the same return map
as the NumPy pass (the planar linear law, the non-linear terrain spring, the
friction disc in 3-D or the non-linear law's lateral spring), the dig under it
after the wheel's travel since it locked (plastic set does not act: a locked
spoke does not unload), the friction of soil slid over since the patch's front
passed it (shear build-up) at the ground speed (rate friction, grousers through
mu), damping in the wheel plane, the soil wedge's sinkage, and the integrals of
forces and the three torques. A locked spoke holds no friction work, exit loss
or terrain work in the pass (they are not the locked wheel's dissipation, which
the caller closes from the drag), so those sums are zero.

A spoke with no slip bound against the drag (MODEL.md's a <= 0 forward, b <= 0 backward on a
straight drag; K11 + mu d_x K12 <= 0 on an oblique one, the bound at the friction mu |d_x|,
or a stretch that can grow along the friction disc's edge, ``oblique_lock``) sticks without bound: its anchor is at -inf (+inf), so its own
scalar return map keeps the anchor there (the shared ``resolve_linear`` would give
a NaN slip, -inf - -inf, where the NumPy law gives 0), its torque is the limit -sign(F_x) inf of
``SpokeLaw.torque``, and its lateral force and overturning and aligning moments take
their straight-drag value 0 (:mod:`..locked` says why that is the d_y -> 0 value). The operating points (and
parameter sets, one row of ``coef`` each) are independent; the outer loop runs
over them and nothing is allocated inside it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..law import SpokeLaw
from .disc import resolve_disc, resolve_lateral_nonlinear
from .law import (_OPTS, A1, C1, C2, COUPLE, D, EXC_D, EXC_L, FLAGS, MU_CAP, N_EXP, R,
                  S_LAT, SF_LAT, SF_PAR, SF_PERP, SLIP_SINK, SW_PAR, T_COEFF, friction, resolve_nonlinear,
                  soil_shear, stiffness, terrain_solve)
from .steady3d import OUTPUTS
from .wheel_step import law_flags, point_coefficients, warm_coefficients

__all__ = ["OUTPUTS", "locked_pass", "locked_sums", "warm"]


@njit(**_OPTS)
def locked_dug(cf, travel_m):
    """Scalar ``SpokeLaw.dug``: soil dug from under a locked spoke after ``travel_m`` (inf: for good) [m]."""
    depth = 0.0
    if cf[SLIP_SINK] > 0.0:
        depth = cf[SLIP_SINK] * travel_m
    if cf[EXC_D] > 0.0:
        depth = depth + -cf[EXC_D] * math.expm1(-travel_m / cf[EXC_L])
    return depth


@njit(**_OPTS)
def nonlinear_bounds(cf, cos_phi, sin_phi, pen, mu):
    """Scalar ``spring.nonlinear_bounds``: (lo, hi), the friction edges F_x = -+mu F_z of the anchor."""
    mu = min(mu, cf[MU_CAP])
    d = cf[D]
    dcc = d * (cos_phi * cos_phi)
    s11, t22, s12 = cf[A1] + dcc, cf[SW_PAR] - dcc, d * (cos_phi * sin_phi)
    depth = max(pen, 0.0)
    load0 = terrain_solve(depth, max(t22 - mu * s12, 0.0), cf[N_EXP], cf[T_COEFF])[0]
    load1 = terrain_solve(depth, max(t22 + mu * s12, 0.0), cf[N_EXP], cf[T_COEFF])[0]
    tip_x = cf[R] * sin_phi
    return tip_x - (mu * s11 - s12) * load0, tip_x + (mu * s11 + s12) * load1


@njit(**_OPTS)
def linear_bound(cf, cos_phi, sin_phi, pen, mu, forward):
    """Scalar ``locked._straight_anchor`` of the linear law: the planar slip bound at friction ``mu``, forward or
    backward; -inf (+inf) where it does not exist and the spoke is in contact, the tip outside."""
    tip_x = cf[R] * sin_phi
    k11, k12, k22, _ = stiffness(cf, cos_phi, sin_phi)
    if forward:
        slope_f = k11 + mu * k12
        if slope_f > 0.0:
            return tip_x - (mu * k22 + k12) * pen / slope_f
        return -math.inf if pen > 0.0 else tip_x  # no bound: unbounded stick in contact, none outside
    slope_b = k11 - mu * k12
    if slope_b > 0.0:
        return tip_x + (mu * k22 - k12) * pen / slope_b
    return math.inf if pen > 0.0 else tip_x


@njit(**_OPTS)
def oblique_lock(k11, k12, mu, drag_x, drag_y, s_lat):
    """Scalar ``locked.oblique_lock``: the linear spoke's stretch can grow without bound along the disc's edge."""
    sign = 1.0 if drag_x >= 0.0 else -1.0
    if not -mu * sign * k12 > k11:
        return False
    ratio = s_lat * math.sqrt(max(mu * mu * k12 * k12 - k11 * k11, 0.0))
    return ratio * abs(drag_x) >= abs(drag_y) * min(1.0, k11 * s_lat)


@njit(**_OPTS)
def locked_anchor(cf, nonlinear, cos_phi, sin_phi, pen, mu, drag_x, drag_y):
    """Scalar ``locked.locked_anchor``: the anchor (x, y) of a spoke in full slide against the drag.

    An oblique drag's anchor is the planar bound at the friction mu |d_x|, unbounded where that bound does
    not exist (its lateral offset then 0, as on the straight drag)."""
    forward = drag_x >= 0.0
    if drag_y == 0.0:  # straight: the planar slip bound against the drag, forward or backward
        if nonlinear:
            lo, hi = nonlinear_bounds(cf, cos_phi, sin_phi, pen, mu)
            return (lo if forward else hi), 0.0
        return linear_bound(cf, cos_phi, sin_phi, pen, mu, forward), 0.0
    share = mu * abs(drag_x)
    if nonlinear:  # the planar bound at the friction mu |d_x|, the lateral force the disc leaves
        lo, hi = nonlinear_bounds(cf, cos_phi, sin_phi, pen, share)
        anchor = lo if forward else hi
        normal = resolve_nonlinear(cf, cos_phi, sin_phi, pen, anchor, True, share)[3]
        return anchor, -mu * normal * drag_y * cf[S_LAT]
    anchor = linear_bound(cf, cos_phi, sin_phi, pen, share, forward)
    if math.isinf(anchor):
        return anchor, 0.0
    k11, k12, k22, _ = stiffness(cf, cos_phi, sin_phi)
    if pen > 0.0 and oblique_lock(k11, k12, mu, drag_x, drag_y, cf[S_LAT]):
        return (-math.inf if forward else math.inf), 0.0
    normal = k22 * pen - k12 * (cf[R] * sin_phi - anchor)
    return anchor, -mu * normal * drag_y * cf[S_LAT]


@njit(**_OPTS)
def resolve_held(cf, cos_phi, sin_phi, pen, anchor, contact, mu):
    """The planar linear return map of ``SpokeLaw.resolve`` for a locked spoke: (anchor, fx, fz).

    An anchor at -inf (unbounded stick) stays there, with the force -(K11, K12) inf of its endless stretch.
    """
    k11, k12, k22, _ = stiffness(cf, cos_phi, sin_phi)
    k12_pen = k12 * pen
    k22_pen = k22 * pen
    tip_x = cf[R] * sin_phi
    slope_f = k11 + mu * k12
    slope_b = k11 - mu * k12
    mu_k22_pen = mu * k22_pen
    lo = tip_x - (mu_k22_pen + k12_pen) / slope_f if slope_f > 0.0 else -math.inf
    hi = tip_x + (mu_k22_pen - k12_pen) / slope_b if slope_b > 0.0 else math.inf
    moved = min(max(anchor, lo), hi)
    dx = tip_x - moved
    if not contact:
        return anchor, 0.0 * (k12_pen - k11 * dx), 0.0 * (k22_pen - k12 * dx)
    return moved, k12_pen - k11 * dx, k22_pen - k12 * dx


@njit(**_OPTS)
def locked_pass(coef, flags, delta, drag_x, drag_y, omega, locked_travel, n_points, lateral, out):
    """Fill ``out`` (len(OUTPUTS), P) for P locked operating points: 1-D ``delta``, the unit drag direction
    (``drag_x``, ``drag_y``), ``omega`` = ground speed / R, ``locked_travel`` [m] (inf: dragged for good);
    ``coef`` (P, NCOEF); ``flags`` as the wheel kernel's;
    ``lateral``: resolve in 3-D (the batch's switch, as the NumPy pass's)."""
    nonlinear, law_history, shear, rate = flags[0] != 0, flags[1] != 0, flags[3] != 0, flags[4] != 0
    damped, wedge, isotropic = flags[5] != 0, flags[7] != 0, flags[9] != 0
    n = n_points
    for p in range(delta.size):
        cf = coef[p]
        radius = cf[R]
        s_lat = cf[S_LAT]
        couple_x, couple_z = cf[SF_PERP] - cf[SF_LAT], cf[SF_LAT] - cf[SF_PAR]
        eta = radius - delta[p]
        phi0 = math.acos(eta / radius)
        dphi = 2.0 * phi0 / (n - 1)
        dx_p, dy_p = drag_x[p], drag_y[p]
        dug = locked_dug(cf, locked_travel[p]) if law_history else 0.0
        rim = radius * omega[p]  # the ground speed
        speed = rim * dx_p  # every spoke's tip slides with the hub: along x, and in the plane
        sliding = math.hypot(speed, rim * dy_p) if lateral else speed
        inside = True
        load = pull = torque = damping_power = sinkage = side = tau_x = tau_z = 0.0
        for j in range(n):
            phi = phi0 * (1.0 - 2.0 * j / (n - 1))
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            geo = 0.0 if j == n - 1 else max(radius * cos_phi - eta, 0.0)
            pen = geo
            if law_history:  # no rut: a locked spoke does not unload; each is in contact where pen > 0
                pen = max(geo - dug, 0.0)
                if j > 0:
                    inside = pen > 0.0
            shear_j = math.inf  # the soil under a locked spoke: slid over since the patch's front passed it
            if shear:
                shear_j = soil_shear(radius, math.inf, phi, eta, dx_p, 0.0, dy_p if lateral else 0.0)
            mu = friction(cf, shear, rate, shear_j, sliding)
            anchor, anchor_y = locked_anchor(cf, nonlinear, cos_phi, sin_phi, pen, mu, dx_p, dy_p)
            # an unbounded stick of the linear law (straight or oblique) takes the planar limits: the disc's
            # move would be inf - inf
            if lateral and not (math.isinf(anchor) and not nonlinear):
                if nonlinear:
                    rl = resolve_lateral_nonlinear(cf, s_lat, cos_phi, sin_phi, pen, anchor, anchor_y, inside, mu)
                    z = rl[8]
                else:
                    rl = resolve_disc(cf, s_lat, isotropic, cos_phi, sin_phi, pen, anchor, anchor_y, inside, mu)
                    z = cf[SF_PERP] * rl[6] if cf[SF_PERP] > 0.0 else 0.0  # rigid terrain: none, also at inf
                anchor, anchor_y, fx, fy, fz = rl[0], rl[1], rl[4], rl[5], rl[6]
            else:
                fy = 0.0
                if nonlinear:
                    res = resolve_nonlinear(cf, cos_phi, sin_phi, pen, anchor, inside, mu)
                    anchor, fx, fz, z = res[0], res[2], res[3], res[6]
                else:
                    anchor, fx, fz = resolve_held(cf, cos_phi, sin_phi, pen, anchor, inside, mu)
                    z = cf[SF_PERP] * fz if cf[SF_PERP] > 0.0 else 0.0
            leaving = inside and pen <= 0.0 and j > 0
            anchor_z = pen - radius * cos_phi if law_history else -eta
            stuck = math.isinf(anchor)  # unbounded stick (its lateral force 0): the limits
            if nonlinear:
                tau = (anchor_z - z) * fx - (anchor - cf[SF_PAR] * fx) * fz
                tx = (anchor_y - cf[SF_LAT] * fy) * fz - (anchor_z - z) * fy
            elif stuck:
                tau = math.copysign(math.inf, -fx)
                tx = 0.0
            else:
                tau = cf[COUPLE] * fx * fz - anchor * fz + anchor_z * fx
                tx = anchor_y * fz + fy * (couple_x * fz - anchor_z)
            tz = 0.0 if stuck else anchor * fy - anchor_y * fx + couple_z * fx * fy
            if wedge and not math.isnan(sinkage):  # np.maximum: a NaN sinkage stays NaN
                sink = geo - pen + z if inside else 0.0
                if not sink <= sinkage:
                    sinkage = sink
            w_j = (0.5 if j == 0 or j == n - 1 else 1.0) * dphi
            if damped:  # in the wheel plane: the tip slides with the hub along x, no normal speed
                on = 1.0 if inside else 0.0
                vpx = speed
                vpz = -radius * omega[p] * 0.0
                fdx, fdz = -cf[C1] * vpx * on, -cf[C2] * vpz * on
                fx, fz = fx + fdx, fz + fdz
                tau = tau - radius * (cos_phi * fdx + sin_phi * fdz)
                damping_power += w_j * -(fdx * vpx + fdz * vpz)
            if leaving:
                inside = False
            load += w_j * fz
            pull += w_j * fx
            torque += w_j * tau
            if lateral:
                side += w_j * fy
                tau_x += w_j * tx
                tau_z += w_j * tz
        out[0, p], out[1, p], out[2, p], out[3, p], out[4, p] = load, pull, torque, 0.0, 0.0
        out[5, p], out[6, p], out[7, p], out[8, p] = 0.0, 0.0, damping_power, sinkage
        out[9, p], out[10, p], out[11, p] = side, tau_x, tau_z


def locked_sums(law: SpokeLaw, shape: tuple[int, ...], delta: NDArray[np.float64], drag_x: NDArray[np.float64],
                drag_y: NDArray[np.float64], omega: NDArray[np.float64], locked_travel: NDArray[np.float64],
                n_points: int, lateral: bool) -> dict[str, NDArray[np.float64]]:
    """The compiled locked pass at every operating point of ``shape`` (``law``'s arrays broadcast to it): the
    integrals the caller's closing forms need, by name (:data:`OUTPUTS`), each of ``shape``."""
    size = int(np.prod(shape))
    coef = point_coefficients(law, shape)
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).reshape(-1)
            for a in (delta, drag_x, drag_y, omega, locked_travel)]
    out = np.empty((len(OUTPUTS), size))
    locked_pass(coef, law_flags(law), *flat, int(n_points), bool(lateral), out)
    return {name: out[k].reshape(shape) for k, name in enumerate(OUTPUTS)}


def warm() -> None:
    """Compile (or load from the disk cache) the kernel with the types every call passes."""
    coef = warm_coefficients()
    one = np.array([0.1])
    for lateral in (False, True):
        locked_pass(coef, np.zeros(len(FLAGS), dtype=np.int64), one, np.array([1.0]), np.zeros(1),
                    np.array([1.0]), np.array([np.inf]), 5, lateral, np.empty((len(OUTPUTS), 1)))
