"""The steady pass of a rolling wheel at a slip angle as one compiled kernel (Numba).

:func:`steady_pass_3d` is the 3-D rolling branch of ``steady._steady_pass``
(a lateral travel, or ``always_3d``; no locked row) point by point: one spoke's
history through the patch on the grid of ``n_points`` angles, its anchor moved
along x and y by the hub's travel, resolved on the friction disc (the linear
law: :func:`.disc.resolve_disc`) or in the wheel plane with the lateral spring
in the friction left (the non-linear terrain spring:
:func:`.disc.resolve_lateral_nonlinear`), the effects that act per spoke (rut,
slip sinkage, excavation, shear build-up along the tip's path in the plane of
the terrain, rate friction at the tip's sliding speed, grousers through mu),
damping in the wheel plane, the soil wedge's sinkage, and the integrals of the
forces, the three torques and the losses. The scalar law is the time-stepped
wheel's (:mod:`.law`, :mod:`.disc`), so the lateral law is written once per
implementation. The operating points (and parameter sets, one row of ``coef``
each) are independent; the outer loop runs over them and nothing is allocated
inside it. The final forms (bulldozing, the wedges on the hub, powers) stay in
NumPy in the caller, as for the planar pass (:mod:`.steady`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ..law import SpokeLaw
from .disc import resolve_disc, resolve_lateral_nonlinear
from .law import (_OPTS, C1, C2, COUPLE, FLAGS, R, S_LAT, SF_LAT, SF_PAR, SF_PERP,
                  effective_penetration, friction, soil_shear)
from .steady import OUTPUTS as PLANAR_OUTPUTS
from .wheel_step import law_flags, point_coefficients, warm_coefficients

__all__ = ["OUTPUTS", "steady_pass_3d", "steady_sums_3d", "warm"]

#: Rows of the kernel's output, per operating point: the planar pass's, then the side force, the
#: overturning (x) and the aligning (z) moment about the centre, each integrated over the arc.
OUTPUTS = PLANAR_OUTPUTS + ("side", "tau_x", "tau_z")


@njit(**_OPTS)
def steady_pass_3d(coef, flags, delta, travel, travel_y, omega, n_points, out):
    """Fill ``out`` (len(OUTPUTS), P) for P operating points (1-D ``delta``, ``travel`` = v_x / (R omega),
    ``travel_y`` = v_y / (R omega), ``omega``; ``coef`` (P, NCOEF); ``flags`` as the wheel kernel's)."""
    nonlinear, law_history, shear, rate = flags[0] != 0, flags[1] != 0, flags[3] != 0, flags[4] != 0
    damped, wedge, isotropic = flags[5] != 0, flags[7] != 0, flags[9] != 0
    history = law_history or shear
    n = n_points
    for p in range(delta.size):
        cf = coef[p]
        radius = cf[R]
        s_lat = cf[S_LAT]
        couple_x, couple_z = cf[SF_PERP] - cf[SF_LAT], cf[SF_LAT] - cf[SF_PAR]
        eta = radius - delta[p]
        phi0 = math.acos(eta / radius)
        dphi = 2.0 * phi0 / (n - 1)
        anchor = radius * math.sin(phi0)
        anchor_y = 0.0
        inside = True
        pen_max = slip_travel = shear_travel = 0.0
        prev_sin = math.sin(phi0)
        load = pull = torque = loss = terrain = stick = contact_steps = 0.0
        side = tau_x = tau_z = 0.0
        fx_prev = fy_prev = fz_prev = depth_prev = damping_power = sinkage = 0.0
        move = radius * travel[p] * dphi
        move_y = radius * travel_y[p] * dphi
        rim = radius * omega[p]
        rim_y = rim * travel_y[p]
        tip_path = 0.0
        for j in range(n):
            phi = phi0 * (1.0 - 2.0 * j / (n - 1))
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            geo = 0.0 if j == n - 1 else max(radius * cos_phi - eta, 0.0)
            if j > 0:
                anchor = anchor - move
                anchor_y = anchor_y - move_y
            pen = geo
            if law_history:
                pen = max(effective_penetration(cf, geo, pen_max, slip_travel, cos_phi), 0.0)
                if j > 0 and pen > 0.0 and not inside:  # dug or rutted out of contact, touching again: C = P
                    anchor = radius * sin_phi
                    anchor_y = 0.0
                    shear_travel = 0.0
                    inside = True
            if history:  # the tip's path over the soil, in the terrain's plane
                along = move + radius * (sin_phi - prev_sin)
                tip_path = math.hypot(along, move_y) * (1.0 if inside else 0.0)
                shear_travel = shear_travel + tip_path
            tip_speed = rim * (travel[p] - cos_phi)
            sliding_speed = math.hypot(tip_speed, rim_y) if rate else 0.0  # the tip's speed over the ground
            shear_j = shear_travel
            if shear:  # at most the path of the soil under the tip since the patch's front passed it
                shear_j = soil_shear(radius, shear_travel, phi, eta, travel[p], 1.0, travel_y[p])
            mu = friction(cf, shear, rate, shear_j, sliding_speed)
            if nonlinear:
                rl = resolve_lateral_nonlinear(cf, s_lat, cos_phi, sin_phi, pen, anchor, anchor_y, inside, mu)
                z = rl[8]
            else:
                rl = resolve_disc(cf, s_lat, isotropic, cos_phi, sin_phi, pen, anchor, anchor_y, inside, mu)
                z = cf[SF_PERP] * rl[6]  # the linear terrain spring's compression, for the wedge
            new_anchor, new_y, slip, slip_y, fx, fy, fz, e_new = rl[0], rl[1], rl[2], rl[3], rl[4], rl[5], rl[6], \
                rl[7]
            if j > 0 and inside:
                contact_steps += 1.0
                if abs(slip) <= 1e-12 * radius and abs(slip_y) <= 1e-12 * radius:
                    stick += 1.0
            # friction work along the path, trapezoid in the slip move (as the NumPy pass)
            work = -0.5 * (fx_prev + fx) * slip
            work = work - 0.5 * (fy_prev + fy) * slip_y
            loss += work
            fy_prev = fy
            leaving = inside and pen <= 0.0 and j > 0
            if leaving:  # what stays stored at exit is lost
                loss += e_new
            fx_prev = fx
            anchor = new_anchor
            anchor_z = -eta
            if law_history:  # the anchor lies `depth` below the surface; the terrain takes F_z d(depth)
                depth = geo - pen
                terrain += 0.5 * (fz_prev + fz) * (depth - depth_prev)
                fz_prev, depth_prev = fz, depth
                anchor_z = pen - radius * cos_phi
            anchor_y = new_y
            # (T - B) x F, T = C - (s_f∥ F_x, s_f_lat F_y, z): the law's torque and torque_xz
            if nonlinear:
                tau = (anchor_z - z) * fx - (anchor - cf[SF_PAR] * fx) * fz
                tx = (anchor_y - cf[SF_LAT] * fy) * fz - (anchor_z - z) * fy
            else:
                tau = cf[COUPLE] * fx * fz - anchor * fz + anchor_z * fx
                tx = anchor_y * fz + fy * (couple_x * fz - anchor_z)
            tz = anchor * fy - anchor_y * fx + couple_z * fx * fy
            if wedge and inside:
                sink = geo - pen + z
                if sink > sinkage:
                    sinkage = sink
            w_j = (0.5 if j == 0 or j == n - 1 else 1.0) * dphi
            if damped:  # damping acts in the wheel plane
                on = 1.0 if inside else 0.0
                vpx = tip_speed
                vpz = -rim * sin_phi
                fdx, fdz = -cf[C1] * vpx * on, -cf[C2] * vpz * on
                fx, fz = fx + fdx, fz + fdz
                tau = tau - radius * (cos_phi * fdx + sin_phi * fdz)
                damping_power += w_j * -(fdx * vpx + fdz * vpz)
            if history:
                pen_max = max(pen_max, geo)
                slip_travel = slip_travel + tip_path  # the tip's path over the soil digs (Janosi's j)
                prev_sin = sin_phi
            if leaving:
                inside = False
            load += w_j * fz
            pull += w_j * fx
            torque += w_j * tau
            side += w_j * fy
            tau_x += w_j * tx
            tau_z += w_j * tz
        out[0, p], out[1, p], out[2, p], out[3, p], out[4, p] = load, pull, torque, loss, terrain
        out[5, p], out[6, p], out[7, p], out[8, p] = stick, contact_steps, damping_power, sinkage
        out[9, p], out[10, p], out[11, p] = side, tau_x, tau_z


def steady_sums_3d(law: SpokeLaw, shape: tuple[int, ...], delta: NDArray[np.float64], travel: NDArray[np.float64],
                   travel_y: NDArray[np.float64], omega: NDArray[np.float64], n_points: int
                   ) -> dict[str, NDArray[np.float64]]:
    """The compiled 3-D rolling pass at every operating point of ``shape`` (``law``'s arrays broadcast to it):
    the integrals the caller's closing forms need, by name (:data:`OUTPUTS`), each of ``shape``."""
    size = int(np.prod(shape))
    coef = point_coefficients(law, shape)
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).reshape(-1)
            for a in (delta, travel, travel_y, omega)]
    out = np.empty((len(OUTPUTS), size))
    steady_pass_3d(coef, law_flags(law), *flat, int(n_points), out)
    return {name: out[k].reshape(shape) for k, name in enumerate(OUTPUTS)}


def warm() -> None:
    """Compile (or load from the disk cache) the kernel with the types every call passes."""
    coef = warm_coefficients()
    one = np.array([0.1])
    steady_pass_3d(coef, np.zeros(len(FLAGS), dtype=np.int64), one, np.array([0.9]), one,
                   np.array([1.0]), 5, np.empty((len(OUTPUTS), 1)))

