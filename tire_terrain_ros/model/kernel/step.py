"""The time-stepped wheel step as one compiled kernel (Numba).

:func:`step_wheels` is :meth:`SpokeWheels.step <..wheel.SpokeWheels.step>`
written spoke by spoke in scalar form: the contact window, onset and exit
interpolation, the return map (planar, or the friction disc of :mod:`.disc` in
3-D; linear and the non-linear terrain spring), forces, torques, the energy
ledger, damping and every effect of :mod:`..effects`. It follows the NumPy
reference (``window.ContactWindow``) operation for operation, so both agree to
rounding (test/model/test_kernel.py checks 1e-12, phase for phase). Wheels are
independent: the outer loop runs over wheels, the substeps within, the window's
spokes innermost, on a per-wheel scratch of the window's width; nothing is
allocated.

The spoke angles come from a table of cos and sin of each spoke's base angle
2 pi i / M, turned by the spin (two products per spoke instead of two
transcendental calls): the same angle as the reference's cos(2 pi i / M - spin)
to rounding of the difference, ~1e-16 rad times |spin| / 2 pi.

Layout (built by :mod:`.wheel_step`): ``coef`` (N, NCOEF) per-wheel law
coefficients in the order of :data:`~.law.COEFFICIENTS`; ``flags`` the law's
batch-level switches in the order of :data:`~.law.FLAGS` (as the reference
tests them on the whole batch); ``state`` (NSTATE, N, M) the per-spoke state in
:data:`~.law.STATE` order; ``ledger`` (15, N) the wheel's outputs and energies
in ``layout.LEDGER`` order.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .disc import resolve_disc, resolve_lateral_nonlinear
from .law import (_OPTS, ANCHOR, ANCHOR_Y, BULL, BULL_P, BULLDOZE, C1, C2, COUPLE, DAMP, DAMP_P, DEPTH, ENERGY, EXIT,
                  FX, FY, FZ, MU, MU_SOIL, PEN, PEN_MAX, R, S_CONTACT, S_COS, S_FY, S_LAT, S_PEN, S_SIN, SF_LAT,
                  SF_PAR, SF_PERP, SHEAR_TRAVEL, SIDE_W, SLIP, SLIP_TRAVEL, SPRING_FX, SPRING_FZ, STORED, TERRAIN, TX,
                  TY, TZ, WEDGE_C, WEDGE_REST_SPEED_M_S, WEDGE_W, WORK_IN, _sign, effective_penetration, friction,
                  resolve, side_wedge, soil_shear, wedge_resistance)


@njit(**_OPTS)
def step_wheels(coef, flags, opts, start, new, n_sub, half, lateral, phase, state, ledger, trig, scratch, idx_out,
                win_out, result):
    """Advance all wheels by one step of ``n_sub`` substeps (3-D with ``lateral``).

    ``start``/``new``: (8, N) kinematics; ``trig`` (2, M) cos and sin of the spokes' base angles; state
    arrays updated in place; ``idx_out`` (N, >= W) receives the window's spoke indices and ``win_out``
    (7, N, >= W) its total x, z force (damping included), spring x, z force, terrain compression, anchor
    height and lateral force; ``scratch`` (NSCRATCH, >= W); ``result[4]`` gets the disc's Newton iterations.
    Returns (any spoke in contact, any spoke deflected laterally).
    """
    nonlinear, terrain, shear, rate = flags[0] != 0, flags[2] != 0, flags[3] != 0, flags[4] != 0
    damped, bulldozes, wedge, side_pushes = flags[5] != 0, flags[6] != 0, flags[7] != 0, flags[8] != 0
    isotropic = flags[9] != 0
    history = flags[1] != 0 or shear
    dt, tol = opts[0], opts[1]
    m = trig.shape[1]
    n_wheels = start.shape[1]
    all_spokes = 2 * half + 1 >= m
    width = m if all_spokes else 2 * half + 1
    per_rad = m / (2.0 * math.pi)
    anchor_x, spoke_energy, pen_max_a = state[ANCHOR], state[ENERGY], state[PEN_MAX]
    slip_travel_a, shear_travel_a = state[SLIP_TRAVEL], state[SHEAR_TRAVEL]
    spring_fx_a, spring_fz_a, depth_a, pen_a = state[SPRING_FX], state[SPRING_FZ], state[DEPTH], state[PEN]
    anchor_y_a = state[ANCHOR_Y]
    any_contact = False
    any_lateral = False
    iterations = 0
    for i in range(n_wheels):
        cf = coef[i]
        radius = cf[R]
        s_lat = cf[S_LAT]
        couple_x, couple_z = cf[SF_PERP] - cf[SF_LAT], cf[SF_LAT] - cf[SF_PAR]
        # the window: a band of spokes around the bottom, or every spoke
        centre = int(np.rint((start[4, i] + new[4, i]) * (0.5 * per_rad)))
        c_spin, s_spin = math.cos(start[4, i]), math.sin(start[4, i])
        for j in range(width):
            s = j if all_spokes else (centre - half + j) % m
            idx_out[i, j] = s
            # the previous substep's geometry at the start of the step: phi = base - spin
            cp = trig[0, s] * c_spin + trig[1, s] * s_spin
            sp = trig[1, s] * c_spin - trig[0, s] * s_spin
            scratch[S_COS, j] = cp
            scratch[S_SIN, j] = sp
            geo = radius * cp - start[1, i]
            scratch[S_PEN, j] = pen_a[i, s] if history and pen_max_a[i, s] > 0.0 else geo
            scratch[S_CONTACT, j] = 1.0 if phase[i, s] != 0 else 0.0
            if lateral:  # the lateral spring is linear: F_y = c_y / s_lat
                scratch[S_FY, j] = anchor_y_a[i, s] / s_lat
        dx_hub = (new[0, i] - start[0, i]) / n_sub
        dy_hub = (new[6, i] - start[6, i]) / n_sub
        sub_dt = dt / n_sub
        for k in range(1, n_sub + 1):
            last = k == n_sub
            if last:
                height, vx, vz, spin, omega, vy = new[1, i], new[2, i], new[3, i], new[4, i], new[5, i], new[7, i]
            else:
                height = start[1, i] + k * ((new[1, i] - start[1, i]) / n_sub)
                vx = start[2, i] + k * ((new[2, i] - start[2, i]) / n_sub)
                vz = start[3, i] + k * ((new[3, i] - start[3, i]) / n_sub)
                spin = start[4, i] + k * ((new[4, i] - start[4, i]) / n_sub)
                omega = start[5, i] + k * ((new[5, i] - start[5, i]) / n_sub)
                vy = start[7, i] + k * ((new[7, i] - start[7, i]) / n_sub)
            c_spin, s_spin = math.cos(spin), math.sin(spin)
            sum_fx = sum_fz = sum_ty = sum_slip = sum_new = sum_kept = 0.0
            sum_fy = sum_tx = sum_tz = 0.0
            terrain_work = 0.0
            damping_power = 0.0
            sinkage = 0.0
            for j in range(width):
                s = idx_out[i, j]
                cos_phi = trig[0, s] * c_spin + trig[1, s] * s_spin
                sin_phi = trig[1, s] * c_spin - trig[0, s] * s_spin
                prev_cos, prev_sin, prev_pen = scratch[S_COS, j], scratch[S_SIN, j], scratch[S_PEN, j]
                was = scratch[S_CONTACT, j] != 0.0
                geo = radius * cos_phi - height
                pen = geo
                if history and pen_max_a[i, s] > 0.0:
                    pen = effective_penetration(cf, geo, pen_max_a[i, s], slip_travel_a[i, s], cos_phi)
                contact = pen > 0.0
                if not (contact or was):  # free and staying free: nothing to book
                    scratch[S_COS, j], scratch[S_SIN, j], scratch[S_PEN, j] = cos_phi, sin_phi, pen
                    if history:
                        if geo <= 0.0:
                            pen_max_a[i, s] = 0.0
                            slip_travel_a[i, s] = 0.0
                        shear_travel_a[i, s] = 0.0
                        if last:
                            pen_a[i, s] = pen
                    if terrain:
                        depth = geo - pen
                        terrain_work += spring_fz_a[i, s] * (depth - depth_a[i, s])
                        spring_fz_a[i, s] = 0.0
                        depth_a[i, s] = depth
                    if last:
                        phase[i, s] = 0
                        win_out[0, i, j] = win_out[1, i, j] = win_out[2, i, j] = win_out[3, i, j] = 0.0
                        win_out[4, i, j] = 0.0
                        win_out[5, i, j] = pen - radius * cos_phi if terrain else -height
                    anchor_x[i, s] = anchor_x[i, s] - dx_hub  # as the reference: C is carried along, unused
                    if lateral:
                        anchor_y_a[i, s] = 0.0 if last else anchor_y_a[i, s] - dy_hub
                        scratch[S_FY, j] = 0.0
                        if last:
                            win_out[6, i, j] = 0.0
                    spring_fx_a[i, s] = 0.0
                    spoke_energy[i, s] = 0.0
                    continue
                anchor = anchor_x[i, s] - dx_hub
                anchor_y = anchor_y_a[i, s] - dy_hub if lateral else 0.0
                share = 1.0
                if contact and not was:  # onset: C = P where the tip crossed the surface
                    before = min(prev_pen, 0.0)
                    f = before / (before - pen)
                    sin_at = prev_sin + f * (sin_phi - prev_sin)
                    anchor = radius * sin_at - (1.0 - f) * dx_hub
                    if lateral:
                        anchor_y = -(1.0 - f) * dy_hub
                    if history:
                        shear_travel_a[i, s] = 0.0
                    share = 1.0 - f
                speed = vx - radius * omega * cos_phi if rate else 0.0
                if lateral and rate:
                    speed = math.sqrt(speed * speed + vy * vy)  # the tip's sliding speed over the ground
                travel = 0.0
                if history:
                    tip_move = dx_hub + radius * (sin_phi - prev_sin)
                    travel = math.sqrt(tip_move * tip_move + dy_hub * dy_hub) if lateral else abs(tip_move)
                    shear_travel_a[i, s] = shear_travel_a[i, s] + travel * (1.0 if contact else 0.0)
                    shear_j = shear_travel_a[i, s]
                    if shear:  # at most the path of the soil under the tip since the patch's front passed it
                        shear_j = soil_shear(radius, shear_j, math.atan2(sin_phi, cos_phi), height, vx,
                                             radius * omega, vy if lateral else 0.0)
                    mu = friction(cf, shear, rate, shear_j, speed)
                elif rate:
                    mu = friction(cf, False, rate, 0.0, speed)
                else:
                    mu = cf[MU]
                energy_prev = spoke_energy[i, s]
                if was and not contact:  # leaving: elastic work to the crossing, slip onto the bounds there
                    before = max(prev_pen, 0.0)
                    g = before / (before - pen) if before > 0.0 else 0.0
                    c = prev_cos + g * (cos_phi - prev_cos)
                    sn = prev_sin + g * (sin_phi - prev_sin)
                    norm = math.hypot(c, sn)
                    c, sn = c / norm, sn / norm
                    anchor_at = anchor + (1.0 - g) * dx_hub
                    at = resolve(cf, nonlinear, c, sn, 0.0, anchor_at, True, mu)
                    e_cross, e_left = at[4], at[5]
                    if lateral:  # the lateral spring keeps at most the friction left at zero penetration
                        y_at = anchor_y + (1.0 - g) * dy_hub
                        e_cross = e_cross + (0.5 / s_lat) * y_at * y_at
                        room = math.sqrt(max((mu * max(at[3], 0.0)) ** 2 - at[2] ** 2, 0.0))
                        fy_left = min(max(y_at / s_lat, -room), room)
                        e_left = e_left + 0.5 * s_lat * fy_left * fy_left
                    ledger[WORK_IN, i] += e_cross - energy_prev
                    ledger[SLIP, i] += e_cross - e_left
                    ledger[EXIT, i] += e_left
                    share = g
                on = 1.0 if contact else 0.0
                fy = slip_y = new_y = 0.0
                if not lateral:
                    res = resolve(cf, nonlinear, cos_phi, sin_phi, pen, anchor, contact, mu)
                    new_anchor, slip, fx, fz, e_new, z = res[0], res[1], res[2], res[3], res[5], res[6]
                    moved = slip * on
                    trap = (spring_fx_a[i, s] + fx) * moved
                    loss = trap * -0.5
                    if trap > 0.0:
                        loss = -fx * moved
                else:
                    if nonlinear:
                        rl = resolve_lateral_nonlinear(cf, s_lat, cos_phi, sin_phi, pen, anchor, anchor_y, contact,
                                                       mu)
                        z = rl[8]
                        moved = rl[2] * on
                    else:
                        rl = resolve_disc(cf, s_lat, isotropic, cos_phi, sin_phi, pen, anchor, anchor_y, contact,
                                          mu)
                        z = 0.0
                        moved = rl[2]  # the linear disc moves no spoke out of contact
                        if rl[8] > iterations:
                            iterations = rl[8]
                    new_anchor, new_y, slip, slip_y, fx, fy, fz, e_new = (rl[0], rl[1], rl[2], rl[3], rl[4], rl[5],
                                                                         rl[6], rl[7])
                    trap = (spring_fx_a[i, s] + fx) * moved + (scratch[S_FY, j] + fy) * slip_y
                    loss = trap * -0.5
                    if trap > 0.0:
                        loss = -fx * moved - fy * slip_y
                kept = energy_prev * (1.0 if (was and contact) else 0.0)
                anchor_z = -height
                if terrain:
                    depth = geo - pen
                    deeper = (depth - depth_a[i, s]) * share
                    terrain_work += (spring_fz_a[i, s] + fz) * deeper
                    spring_fz_a[i, s] = fz
                    depth_a[i, s] = depth
                    anchor_z = pen - radius * cos_phi
                if history:
                    if geo > 0.0:
                        if contact:
                            pen_max_a[i, s] = max(pen_max_a[i, s], geo)
                        slip_travel_a[i, s] = slip_travel_a[i, s] + travel * on  # the tip's path over the soil
                    else:
                        pen_max_a[i, s] = 0.0
                        slip_travel_a[i, s] = 0.0
                    shear_travel_a[i, s] = shear_travel_a[i, s] * on
                    if last:
                        pen_a[i, s] = pen
                if last:
                    code = 1 + (1 if slip > tol else 0) + 2 * (1 if slip < -tol else 0)
                    if lateral and abs(slip) <= tol and abs(slip_y) > tol:
                        code += 3  # sliding along the axle only
                    phase[i, s] = code if contact else 0
                anchor_x[i, s] = new_anchor
                spoke_energy[i, s] = e_new
                if lateral:
                    scratch[S_FY, j] = fy
                    # free spokes carry no lateral deflection, so a later planar step finds them at y = 0
                    anchor_y_a[i, s] = new_y * on if last else new_y
                    if last and new_y * on != 0.0:
                        any_lateral = True
                spring_fx_a[i, s] = fx
                scratch[S_COS, j], scratch[S_SIN, j], scratch[S_PEN, j] = cos_phi, sin_phi, pen
                scratch[S_CONTACT, j] = on
                # force and torque about the centre: (T - B) x F, damping at the tip P
                if nonlinear:
                    torque = (anchor_z - z) * fx - (new_anchor - cf[SF_PAR] * fx) * fz
                else:
                    torque = cf[COUPLE] * fx * fz - new_anchor * fz + anchor_z * fx
                if lateral:
                    if nonlinear:
                        sum_tx += (new_y - cf[SF_LAT] * fy) * fz - (anchor_z - z) * fy
                    else:
                        sum_tx += new_y * fz + fy * (couple_x * fz - anchor_z)
                    sum_tz += new_anchor * fy - new_y * fx + couple_z * fx * fy
                    sum_fy += fy
                total_fx, total_fz = fx, fz
                if damped:
                    vpx = vx - radius * omega * cos_phi
                    vpz = vz - radius * omega * sin_phi
                    fdx, fdz = -cf[C1] * vpx * on, -cf[C2] * vpz * on
                    total_fx += fdx
                    total_fz += fdz
                    torque -= radius * (cos_phi * fdx + sin_phi * fdz)
                    damping_power += -(fdx * vpx + fdz * vpz)
                if wedge and contact:
                    sink = -anchor_z - height + (z if nonlinear else cf[SF_PERP] * fz)
                    if sink > sinkage:
                        sinkage = sink
                sum_fx += total_fx
                sum_fz += total_fz
                sum_ty += torque
                sum_slip += loss
                sum_new += e_new
                sum_kept += kept
                if last:
                    win_out[0, i, j] = total_fx
                    win_out[1, i, j] = total_fz
                    win_out[2, i, j] = fx
                    win_out[3, i, j] = fz
                    win_out[4, i, j] = z
                    win_out[5, i, j] = anchor_z
                    win_out[6, i, j] = fy
                    any_contact = any_contact or contact
            if terrain:
                work = 0.5 * terrain_work
                ledger[TERRAIN, i] += work
                ledger[WORK_IN, i] += work
            if damped:
                energy = 0.5 * (ledger[DAMP_P, i] + damping_power) * sub_dt
                ledger[DAMP, i] += energy
                ledger[WORK_IN, i] += energy
                ledger[DAMP_P, i] = damping_power
            ledger[FX, i] = sum_fx
            ledger[FZ, i] = sum_fz
            ledger[TY, i] = sum_ty
            if lateral:
                ledger[FY, i], ledger[TX, i], ledger[TZ, i] = sum_fy, sum_tx, sum_tz
            ledger[WORK_IN, i] += sum_new - sum_kept + sum_slip
            ledger[SLIP, i] += sum_slip
            ledger[STORED, i] = sum_new
            if wedge or bulldozes or side_pushes:
                power = 0.0
                if wedge or bulldozes:
                    push = 0.0
                    if bulldozes:
                        depth = max(radius - height, 0.0)
                        push -= cf[BULLDOZE] * depth * depth * _sign(vx)
                    if wedge:
                        push -= wedge_resistance(sinkage, radius, cf[MU_SOIL], cf[WEDGE_W], cf[WEDGE_C]) * (
                            vx / max(abs(vx), WEDGE_REST_SPEED_M_S))
                    ledger[FX, i] += push
                    power -= push * vx
                if side_pushes:
                    wedge_y = side_wedge(cf[SIDE_W], radius, radius - height, vx, vy)
                    ledger[FY, i] = (ledger[FY, i] if lateral else 0.0) + wedge_y  # planar: the wedge's alone
                    power -= wedge_y * vy
                energy = 0.5 * (ledger[BULL_P, i] + power) * sub_dt
                ledger[BULL, i] += energy
                ledger[WORK_IN, i] += energy
                ledger[BULL_P, i] = power
    result[4] = iterations
    return any_contact, any_lateral
