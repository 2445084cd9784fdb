"""The spoke law and the step's plan in scalar form, compiled (Numba): the pieces of :mod:`.step`.

Scalar forms of ``SpokeLaw``'s planar return maps (linear and the non-linear
terrain spring), the effects of :mod:`..effects` and :mod:`..soil` that act per
spoke or on the hub, and :func:`plan_step`, the checks and substep plan of
``SpokeWheels.step``. Same formulas, in the same order, as the NumPy reference.

The spoke angles come from a table of cos and sin of each spoke's base angle
2 pi i / M, turned by the spin (two products per spoke instead of two
transcendental calls): the same angle as the reference's cos(2 pi i / M - spin)
to rounding of the difference, ~1e-16 rad times |spin| / 2 pi.

Layout (built by :mod:`.wheel_step`): ``coef`` (N, NCOEF) per-wheel law
coefficients in the order of :data:`COEFFICIENTS`; ``flags`` the law's
batch-level switches in the order of :data:`FLAGS` (as the reference tests them
on the whole batch); ``state`` (NSTATE, N, M) the per-spoke state in
:data:`STATE` order; ``ledger`` (15, N) the wheel's outputs and energies in
``layout.LEDGER`` order; ``opts`` and ``result`` as :data:`OPTS` and
:data:`RESULT`.
"""
from __future__ import annotations

import math

from numba import njit

from .layout import FREE, LEDGER, NOT_FINITE, SPOKE_STATE, STEPPED

#: Per-wheel coefficient columns of ``coef``.
COEFFICIENTS = ("radius", "mu", "a1", "a2", "d", "sf_par", "sf_perp", "sw_par", "couple", "c1", "c2",
                "sinkage_exponent", "terrain_coeff", "mu_cap", "plastic_ratio", "slip_sinkage", "shear_length_m",
                "rate_friction", "rate_friction_ref_m_s", "bulldozing_n_m2", "excavation_depth_m",
                "excavation_scale_m", "soil_wedge_weight_n_m3", "soil_wedge_cohesion_n_m2", "mu_soil",
                "side_wedge_n_m3", "s_lat", "sf_lat")
#: Batch-level switches of ``flags``.
FLAGS = ("nonlinear", "history", "terrain", "shear", "rate", "damped", "bulldozes", "wedge", "side_pushes",
         "isotropic")
#: Per-spoke state rows of ``state`` (the wheel's arrays are views of it).
STATE = SPOKE_STATE
#: Step options of ``opts``: dt [s], the phase codes' slip threshold [m], the substep limits (spin [rad], hub
#: travel [m], count), whether a spoke was in contact and whether one is deflected laterally (1.0 / 0.0).
OPTS = ("dt", "tol", "max_angle_rad", "max_travel_m", "max_substeps", "any_contact", "lateral")
#: ``result`` entries: the outcome code (STEPPED, FREE, NOT_FINITE), substeps, capped (0/1), whether the step
#: is 3-D (0/1), the disc's Newton iterations, and for NOT_FINITE the row and wheel of the bad value.
RESULT = ("code", "substeps", "capped", "lateral", "iterations", "bad_row", "bad_wheel")
(ANCHOR, ANCHOR_Y, ENERGY, PEN_MAX, SLIP_TRAVEL, SHEAR_TRAVEL, SPRING_FX, SPRING_FZ, DEPTH, PEN) = range(len(STATE))
NSTATE = len(STATE)

(R, MU, A1, A2, D, SF_PAR, SF_PERP, SW_PAR, COUPLE, C1, C2, N_EXP, T_COEFF, MU_CAP, RHO, SLIP_SINK, SHEAR_L,
 RATE_C, RATE_REF, BULLDOZE, EXC_D, EXC_L, WEDGE_W, WEDGE_C, MU_SOIL, SIDE_W, S_LAT, SF_LAT) = range(len(COEFFICIENTS))
NCOEF = len(COEFFICIENTS)

# ledger rows (layout.LEDGER)
(FX, FY, FZ, TX, TY, TZ, STORED, WORK_IN, SLIP, EXIT, DAMP, BULL, TERRAIN, DAMP_P, BULL_P) = range(len(LEDGER))
# scratch rows per window spoke
(S_COS, S_SIN, S_PEN, S_CONTACT, S_FY) = range(5)
NSCRATCH = 5

_NEWTON_RTOL = 1e-15
_NEWTON_MAX = 60
WEDGE_REST_SPEED_M_S = 1e-3

_OPTS = dict(cache=True, nogil=True, error_model="numpy", fastmath=False)


@njit(**_OPTS)
def terrain_solve(rhs, slope, n, c):
    """Scalar ``SpokeLaw.terrain_solve``: F >= 0, z = c F^(1/n) with slope F + z = rhs."""
    if n >= 1.0:
        q, r = n, 1.0
    else:
        q, r = 1.0, 1.0 / n
    unit_r = n >= 1.0
    a = (rhs / slope) ** (1.0 / q)
    b = (rhs / c) ** (1.0 / r)
    x = b if b < a or math.isnan(b) else a  # np.minimum: NaN propagates
    if math.isnan(a):
        x = a
    if not rhs > 0.0:
        x = 0.0
    for _ in range(_NEWTON_MAX):
        xq1 = x ** (q - 1.0)
        xr1 = 1.0 if unit_r else x ** (r - 1.0)
        grad = q * slope * xq1 + r * c * xr1
        step = (slope * xq1 * x + c * xr1 * x - rhs) / grad if grad > 0.0 else 0.0
        x -= step
        if x < 0.0:
            x = 0.0
        if not abs(step) > _NEWTON_RTOL * x:
            break
    return x ** q, c * x ** r


@njit(**_OPTS)
def _energy_nl(fx, fz, z, s11, s12, t22, n):
    return 0.5 * (s11 * fx * fx + 2.0 * s12 * fx * fz + t22 * fz * fz) + fz * z / (n + 1.0)


@njit(**_OPTS)
def stiffness(cf, cos_phi, sin_phi):
    """K(phi) of the linear law at a spoke angle: (K11, K12, K22, s22), the series stiffness inverted from
    the summed compliance s11 = a1 + d cos², s22 = a2 - d cos², s12 = d cos sin (as ``SpokeLaw.resolve``)."""
    d = cf[D]
    dcc = d * (cos_phi * cos_phi)
    s11 = cf[A1] + dcc
    s22 = cf[A2] - dcc
    s12 = d * (cos_phi * sin_phi)
    inv = 1.0 / (s11 * s22 - s12 * s12)
    return s22 * inv, s12 * -inv, s11 * inv, s22


@njit(**_OPTS)
def resolve_linear(cf, cos_phi, sin_phi, pen, anchor, contact, mu):
    """One spoke of ``SpokeLaw.resolve`` (linear law): (anchor, slip, fx, fz, e_held, e_new)."""
    k11, k12, k22, _ = stiffness(cf, cos_phi, sin_phi)
    k12_pen = k12 * pen
    k22_pen = k22 * pen
    tip_x = cf[R] * sin_phi
    held = tip_x - anchor
    e_held = ((k22_pen - k12 * held) * pen - (k12_pen - k11 * held) * held) * 0.5
    mu_k12 = mu * k12
    slope_f = k11 + mu_k12
    slope_b = k11 - mu_k12
    mu_k22_pen = mu * k22_pen
    lo = tip_x - (mu_k22_pen + k12_pen) / slope_f if slope_f > 0.0 else -math.inf
    hi = tip_x + (mu_k22_pen - k12_pen) / slope_b if slope_b > 0.0 else math.inf
    moved = min(max(anchor, lo), hi)
    dx = tip_x - moved
    on = 1.0 if contact else 0.0
    fx = (k12_pen - k11 * dx) * on
    fz = (k22_pen - k12 * dx) * on
    e_new = (fz * pen - fx * dx) * 0.5
    return (moved if contact else anchor), moved - anchor, fx, fz, e_held * on, e_new, 0.0


@njit(**_OPTS)
def resolve_nonlinear(cf, cos_phi, sin_phi, pen, anchor, contact, mu):
    """One spoke of ``spring.resolve_nonlinear``: (anchor, slip, fx, fz, e_held, e_new, z)."""
    mu = min(mu, cf[MU_CAP])
    d = cf[D]
    n = cf[N_EXP]
    c = cf[T_COEFF]
    dcc = d * (cos_phi * cos_phi)
    s11 = cf[A1] + dcc
    t22 = cf[SW_PAR] - dcc
    s12 = d * (cos_phi * sin_phi)
    tip_x = cf[R] * sin_phi
    held = tip_x - anchor
    depth = max(pen, 0.0)
    y_held = pen + s12 * held / s11
    load0, comp0 = terrain_solve(depth, max(t22 - mu * s12, 0.0), n, c)
    load1, comp1 = terrain_solve(depth, max(t22 + mu * s12, 0.0), n, c)
    load2, comp2 = terrain_solve(abs(y_held), max(t22 - s12 * s12 / s11, 0.0), n, c)
    sign = 1.0 if y_held > 0.0 else (-1.0 if y_held < 0.0 else 0.0)
    fz_held, z_held = sign * load2, sign * comp2
    fx_held = -(held + s12 * fz_held) / s11
    lo = tip_x - (mu * s11 - s12) * load0
    hi = tip_x + (mu * s11 + s12) * load1
    moved = min(max(anchor, lo), hi)
    if anchor < lo:
        fz, fx, z = load0, -mu * load0, comp0
    elif anchor > hi:
        fz, fx, z = load1, mu * load1, comp1
    else:
        fz, fx, z = fz_held, fx_held, z_held
    on = 1.0 if contact else 0.0
    z = z * on
    fx, fz = fx * on, fz * on
    e_held = _energy_nl(fx_held, fz_held, z_held, s11, s12, t22, n) * on
    e_new = _energy_nl(fx, fz, z, s11, s12, t22, n)
    return (moved if contact else anchor), moved - anchor, fx, fz, e_held, e_new, z


@njit(**_OPTS)
def resolve(cf, nonlinear, cos_phi, sin_phi, pen, anchor, contact, mu):
    if nonlinear:
        return resolve_nonlinear(cf, cos_phi, sin_phi, pen, anchor, contact, mu)
    return resolve_linear(cf, cos_phi, sin_phi, pen, anchor, contact, mu)


@njit(**_OPTS)
def effective_penetration(cf, geo, pen_max, slip_travel, cos_phi):
    """Scalar ``SpokeLaw.effective_penetration``: the plastic rut and the soil dug by slip."""
    rho = cf[RHO] * (cf[SF_PERP] / (cf[A2] - cf[D] * (cos_phi * cos_phi)) if cf[SF_PERP] > 0.0 else 0.0)
    rut = (geo - rho * pen_max) / (1.0 - rho) if geo < pen_max else geo
    dug = 0.0
    if cf[SLIP_SINK] > 0.0:
        dug = cf[SLIP_SINK] * slip_travel
    if cf[EXC_D] > 0.0:
        dug = dug + -cf[EXC_D] * math.expm1(-slip_travel / cf[EXC_L])
    return rut - dug


@njit(**_OPTS)
def _element_primitive(psi, k):
    sin = math.sin(psi)
    return sin - k * (psi + sin * math.cos(psi)) * 0.5


@njit(**_OPTS)
def soil_shear(radius, shear_travel, phi, height, vx, rim, vy):
    """Scalar ``SpokeLaw.soil_shear``: the tip's path, at most the soil element's (``soil.soil_shear_path``)."""
    if vx == 0.0:
        return shear_travel
    ahead = -1.0 if vx < 0.0 else 1.0
    speed = abs(vx)
    edge = math.acos(min(max(height / radius, -1.0), 1.0))
    lo = min(max(ahead * phi, -edge), edge)
    k = ahead * rim / speed
    root = math.acos(1.0 / k) if k > 1.0 else 0.0
    c1 = min(max(-root, lo), edge)
    c2 = min(max(root, lo), edge)
    g_lo = _element_primitive(lo, k)
    g1 = _element_primitive(c1, k)
    g2 = _element_primitive(c2, k)
    g_hi = _element_primitive(edge, k)
    along = radius * (abs(g1 - g_lo) + abs(g2 - g1) + abs(g_hi - g2))
    across = abs(vy) / speed * (radius * (math.sin(edge) - math.sin(lo)))
    return min(shear_travel, math.hypot(along, across))


@njit(**_OPTS)
def friction(cf, shear, rate, shear_travel, speed):
    """Scalar ``SpokeLaw.friction``: shear build-up and slip-rate gain."""
    mu = cf[MU]
    if shear:
        length = cf[SHEAR_L]
        if length > 0.0:
            mu = mu * -math.expm1(-shear_travel / length)
        else:
            mu = mu * 1.0
    if rate:
        mu = mu * (1.0 + cf[RATE_C] * math.log1p(abs(speed) / cf[RATE_REF]))
    return mu


@njit(**_OPTS)
def wedge_resistance(sinkage, radius, tan_phi, weight, cohesion):
    z = max(sinkage, 0.0)
    ratio = min(z / radius, 1.0)
    cos_a = 1.0 - ratio
    sin_a = math.sqrt(ratio * (2.0 - ratio))
    if not z > 0.0:
        return 0.0
    factor = 0.5 + 0.5 * tan_phi * cos_a / sin_a
    return factor * (cohesion * z + weight * z * z)


@njit(**_OPTS)
def side_wedge(coefficient, radius, sinkage, vx, vy):
    z = max(sinkage, 0.0)
    zz = min(z, radius)
    chord = 2.0 * math.sqrt(max(2.0 * radius * zz - zz * zz, 0.0))
    speed = math.hypot(vx, vy)
    direction = vy / speed if speed > 0.0 else 0.0
    return -0.5 * coefficient * z * z * chord * direction


@njit(**_OPTS)
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(**_OPTS)
def plan_step(coef, opts, trig, start, values, new, result):
    """Checks and substep plan of a step (``SpokeWheels.step``'s, in one call).

    Fills ``new`` (8, N) from ``values`` ((6 or 8, N) or (6 or 8, 1) in ``KINEMATIC_FIELDS`` order; six rows:
    no lateral motion) and ``result``; returns the window's half-width in spokes (-1 when nothing is to step).
    """
    n_wheels = new.shape[1]
    col = values.shape[1] > 1
    rows = values.shape[0]
    for i in range(n_wheels):
        for r in range(8):
            v = values[r, i if col else 0] if r < rows else 0.0
            if not math.isfinite(v):
                result[0], result[5], result[6] = NOT_FINITE, r, i
                return -1
            new[r, i] = v
    lowest = math.inf
    for i in range(n_wheels):
        ratio = min(start[1, i], new[1, i]) / coef[i, R]
        if ratio < lowest:
            lowest = ratio
    if lowest >= 1.0 and opts[5] == 0.0:
        result[0], result[1], result[2] = FREE, 0, 0
        return -1
    dspin = dx = dh = dy = 0.0
    for i in range(n_wheels):
        dx = max(dx, abs(new[0, i] - start[0, i]))
        dh = max(dh, abs(new[1, i] - start[1, i]))
        dy = max(dy, abs(new[6, i] - start[6, i]))
        dspin = max(dspin, abs(new[4, i] - start[4, i]))
    result[3] = 1 if (opts[6] != 0.0 or dy > 0.0) else 0
    wanted = max(dspin / opts[2], max(dx, dh, dy) / opts[3]) - 1e-9
    cap = opts[4]
    n_sub = cap if wanted > cap else max(1.0, math.ceil(wanted))
    result[0], result[1], result[2] = STEPPED, int(n_sub), 1 if wanted > n_sub else 0
    m = trig.shape[1]
    return int(math.ceil((math.acos(max(-1.0, min(1.0, lowest))) + dspin) * (m / (2.0 * math.pi)))) + 2
