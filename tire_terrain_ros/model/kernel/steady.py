"""The steady pass of a rolling wheel in the plane as one compiled kernel (Numba).

:func:`steady_pass` is the planar, rolling branch of ``steady._steady_pass``
point by point: one spoke's history through the patch on the grid of
``n_points`` angles, the return map (linear and the non-linear terrain spring),
the effects that act per spoke (rut, slip sinkage, excavation, shear build-up,
rate friction, grousers through mu), damping, the soil wedge's sinkage, and the
integrals of force, torque and the losses. The operating points (and parameter
sets, one row of ``coef`` each) are independent; the outer loop runs over them.
The final forms (bulldozing, the wedges, powers) stay in NumPy in the caller.

:func:`pressing_pass` is ``loading.load_deflection`` point by point: the wheel
lowered without rotation, each spoke projected from its onset point onto the
friction bounds at its final penetration.
"""
from __future__ import annotations

import math

from numba import njit

from .law import (_OPTS, C1, C2, COUPLE, MU, R, SF_PAR, SF_PERP, SHEAR_L, RATE_C, RATE_REF, effective_penetration,
                  resolve, soil_shear)

#: Rows of :func:`pressing_pass`'s output, per deflection.
PRESSING_OUTPUTS = ("load", "pull", "slip_share")
#: Rows of the kernel's output, per operating point.
OUTPUTS = ("load", "pull", "torque", "loss", "terrain", "stick", "contact_steps", "damping_power", "sinkage")


@njit(**_OPTS)
def steady_pass(coef, flags, delta, travel, omega, n_points, out):
    """Fill ``out`` (len(OUTPUTS), P) for P operating points (1-D ``delta``, ``travel`` = v_x / (R omega),
    ``omega``; ``coef`` (P, NCOEF); ``flags`` as the wheel kernel's)."""
    nonlinear, law_history, shear, rate = flags[0] != 0, flags[1] != 0, flags[3] != 0, flags[4] != 0
    damped, wedge = flags[5] != 0, flags[7] != 0
    history = law_history or shear
    n = n_points
    for p in range(delta.size):
        cf = coef[p]
        radius = cf[R]
        eta = radius - delta[p]
        phi0 = math.acos(eta / radius)
        dphi = 2.0 * phi0 / (n - 1)
        anchor = radius * math.sin(phi0)
        inside = True
        pen_max = slip_travel = shear_travel = 0.0
        prev_sin = math.sin(phi0)
        load = pull = torque = loss = terrain = stick = contact_steps = 0.0
        fx_prev = fz_prev = depth_prev = damping_power = sinkage = 0.0
        move = radius * travel[p] * dphi
        rim = radius * omega[p]
        for j in range(n):
            phi = phi0 * (1.0 - 2.0 * j / (n - 1))
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            geo = 0.0 if j == n - 1 else max(radius * cos_phi - eta, 0.0)
            if j > 0:
                anchor = anchor - move
            pen = geo
            if law_history:
                pen = max(effective_penetration(cf, geo, pen_max, slip_travel, cos_phi), 0.0)
                if j > 0 and pen > 0.0 and not inside:  # dug or rutted out of contact, touching again
                    anchor = radius * sin_phi
                    shear_travel = 0.0
                    inside = True
            if history:
                along = move + radius * (sin_phi - prev_sin)
                shear_travel = shear_travel + abs(along) * (1.0 if inside else 0.0)
            tip_speed = rim * (travel[p] - cos_phi)
            mu = cf[MU]
            if shear:
                length = cf[SHEAR_L]
                shear_j = soil_shear(radius, shear_travel, phi, eta, travel[p], 1.0, 0.0)
                mu = mu * (-math.expm1(-shear_j / length) if length > 0.0 else 1.0)
            if rate:
                mu = mu * (1.0 + cf[RATE_C] * math.log1p(abs(tip_speed) / cf[RATE_REF]))
            res = resolve(cf, nonlinear, cos_phi, sin_phi, pen, anchor, inside, mu)
            new_anchor, slip, fx, fz, e_new, z = res[0], res[1], res[2], res[3], res[5], res[6]
            if j > 0 and inside:
                contact_steps += 1.0
                if abs(slip) <= 1e-12 * radius:
                    stick += 1.0
            loss += -0.5 * (fx_prev + fx) * slip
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
            if nonlinear:
                tau = (anchor_z - z) * fx - (anchor - cf[SF_PAR] * fx) * fz
            else:
                tau = cf[COUPLE] * fx * fz - anchor * fz + anchor_z * fx
            if wedge and inside:
                sink = geo - pen + (z if nonlinear else cf[SF_PERP] * fz)
                if sink > sinkage:
                    sinkage = sink
            w_j = (0.5 if j == 0 or j == n - 1 else 1.0) * dphi
            if damped:
                on = 1.0 if inside else 0.0
                vpx = tip_speed
                vpz = -rim * sin_phi
                fdx, fdz = -cf[C1] * vpx * on, -cf[C2] * vpz * on
                fx, fz = fx + fdx, fz + fdz
                tau = tau - radius * (cos_phi * fdx + sin_phi * fdz)
                damping_power += w_j * -(fdx * vpx + fdz * vpz)
            if history:
                pen_max = max(pen_max, geo)
                slip_travel = slip_travel + abs(along) * (1.0 if inside else 0.0)  # the tip's path over the soil
                prev_sin = sin_phi
            if leaving:
                inside = False
            load += w_j * fz
            pull += w_j * fx
            torque += w_j * tau
        out[0, p], out[1, p], out[2, p], out[3, p], out[4, p] = load, pull, torque, loss, terrain
        out[5, p], out[6, p], out[7, p], out[8, p] = stick, contact_steps, damping_power, sinkage


@njit(**_OPTS)
def pressing_pass(coef, flags, delta, n_points, out):
    """Fill ``out`` (len(PRESSING_OUTPUTS), P) for P deflections ``delta`` (1-D; ``coef`` (P, NCOEF), ``flags``
    as the wheel kernel's): the load and horizontal force of the lowered wheel on the trapezoidal grid of
    ``n_points`` angles over the patch, and the share of the grid's spokes in slip."""
    nonlinear = flags[0] != 0
    n = n_points
    step = 2.0 / (n - 1)
    for p in range(delta.size):
        cf = coef[p]
        radius = cf[R]
        eta = radius - delta[p]
        phi0 = math.acos(eta / radius)
        load = pull = 0.0
        slipping = 0
        for j in range(n):
            u = 1.0 if j == n - 1 else -1.0 + j * step
            phi = phi0 * u
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            pen = max(radius * cos_phi - eta, 0.0)
            res = resolve(cf, nonlinear, cos_phi, sin_phi, pen, radius * sin_phi, pen > 0.0, cf[MU])
            w = 0.5 if j == 0 or j == n - 1 else 1.0
            load += w * res[3]
            pull += w * res[2]
            if abs(res[1]) > 1e-12 * radius:
                slipping += 1
        arc = 2.0 * phi0
        out[0, p] = arc * load / (n - 1)
        out[1, p] = arc * pull / (n - 1)
        out[2, p] = slipping / n
