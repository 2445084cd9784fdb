"""Steady-state analyses of the continuum spoke model (thesis section 3.2).

In steady rolling every spoke follows the same path through the patch, so the
steady state is one pass of a single spoke's history along phi, from entry at
+phi0 to exit at -phi0, computed with the distributed stiffnesses (per radian)
and integrated over the arc. All functions broadcast over operating points and
over parameter arrays, so a whole fit's worth of conditions (and perturbed
parameter sets for a Jacobian) is one call.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import ModuleType
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .effects import side_wedge_force
from .law import SpokeLaw
from .loading import (LoadDeflection, compiled_locked_pass, compiled_passes, critical_mu_of_angle, law_shapes,
                      load_deflection, load_deflection_all_stick, load_deflection_rigid_tyre, slip_band)
from .locked import locked_anchor, locked_penetration
from .params import TireParams
from .soil import wedge_direction, wedge_resistance

Array = NDArray[np.float64]

#: Vertical loading lives in :mod:`.loading`; its names stay importable from here.
__all__ = ["FIELDS", "LoadDeflection", "SteadyRolling", "as_params", "critical_mu_of_angle",
           "free_rolling_slip_estimate", "load_deflection", "load_deflection_all_stick", "load_deflection_rigid_tyre",
           "param_arrays", "slip_band", "steady_rolling", "steady_state"]

FIELDS = ("radius_m", "k_w_par", "k_w_perp", "k_f_par", "k_f_perp", "mu", "c1", "c2")


def param_arrays(params: TireParams | Mapping[str, ArrayLike]) -> dict[str, Array]:
    """Model parameters as float arrays (a TireParams, or a mapping of arrays)."""
    if isinstance(params, TireParams):
        return {k: np.asarray(float(getattr(params, k))) for k in FIELDS}
    out = {k: np.asarray(params[k], dtype=float) for k in FIELDS if k in params}
    out.setdefault("c1", np.asarray(0.0))
    out.setdefault("c2", np.asarray(0.0))
    missing = [k for k in FIELDS if k not in out]
    if missing:
        raise KeyError(f"parameter arrays lack {', '.join(missing)}")
    return out


@dataclass(frozen=True)
class SteadyRolling:
    """Steady rolling at (deflection, slip); every field broadcast to one shape.

    Signs: net pull > 0 pulls the wheel forward (+x); gross thrust > 0 when the
    axle drives (driving torque / R); side force > 0 to the left (+y), aligning
    moment about +z (negative, turning the heading toward the velocity, for a
    positive slip angle and a trail behind the centre). ``dissipation_w`` is the power the patch
    takes: friction, exit, damping, bulldozing and, with effects that deform the
    terrain for good (plastic set, slip excavation), ``terrain_power_w``. It equals
    ``input_power_w`` to the quadrature error of the pass, with every option.
    """

    deflection_m: Array
    slip: Array
    load_n: Array
    net_pull_n: Array
    gross_thrust_n: Array
    torque_y_nm: Array
    stick_share: Array
    dissipation_w: Array
    input_power_w: Array  # GT R omega - NP v_x - F_y v_y: what axle and drawbar feed into the patch
    spin_rate_rad_s: Array
    terrain_power_w: Array = dataclasses.field(default_factory=lambda: np.zeros(()))  # share of dissipation_w
    slip_angle_rad: Array = dataclasses.field(default_factory=lambda: np.zeros(()))  # alpha = atan2(-v_y, v_x)
    side_force_n: Array = dataclasses.field(default_factory=lambda: np.zeros(()))  # F_y, + left
    aligning_moment_nm: Array = dataclasses.field(default_factory=lambda: np.zeros(()))  # M_z about the centre
    overturning_moment_nm: Array = dataclasses.field(default_factory=lambda: np.zeros(()))  # M_x about the centre

    @property
    def gross_thrust_ratio(self) -> Array:
        """GTR = GT / W."""
        return self.gross_thrust_n / self.load_n

    @property
    def net_pull_ratio(self) -> Array:
        """NPR = NP / W."""
        return self.net_pull_n / self.load_n

    @property
    def side_force_ratio(self) -> Array:
        """F_y / W."""
        return self.side_force_n / self.load_n

    @property
    def pneumatic_trail_m(self) -> Array:
        """t = -M_z / F_y [m] (nan where F_y = 0): how far behind the centre the side force acts."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.side_force_n != 0.0, -self.aligning_moment_nm / self.side_force_n, np.nan)


def _law(params: TireParams | Mapping[str, ArrayLike]) -> SpokeLaw:
    if isinstance(params, TireParams):
        return SpokeLaw.build([params], 1.0)
    return SpokeLaw.from_arrays(params)


def steady_rolling(params: TireParams | Mapping[str, ArrayLike], deflection_m: ArrayLike, slip: ArrayLike,
                   spin_rate_rad_s: ArrayLike = 1.0, n_points: int = 401,
                   locked_travel_m: ArrayLike = np.inf, slip_angle_rad: ArrayLike = 0.0,
                   always_3d: bool = False) -> SteadyRolling:
    """Steady rolling at deflection delta [m], slip ratio s = 1 - U/(R omega) and slip angle alpha.

    U is the hub's speed along the heading (v_x); the slip angle is
    alpha = atan2(-v_y, v_x) (positive when the hub slides to its right, which
    gives a side force to the left, F_y > 0), so v_y = -U tan(alpha) and
    |alpha| < pi/2 for a rolling wheel. ``slip = -inf`` is the locked wheel
    (omega = 0) dragged along (cos alpha, -sin alpha), any |alpha| <= pi/2; then
    ``spin_rate_rad_s`` is read as its ground speed / R. Every spoke of a locked
    wheel slides against the drag, and its tip's path over the soil is the wheel's travel since
    it locked, ``locked_travel_m`` (inf: dragged for good), which sets the
    slip-sinkage effects under it: the saturating excavation reaches its depth D,
    the unbounded slip sinkage digs the wheel out of contact. Damping, bulldozing
    power and slip-rate friction depend on the spin rate; the base model does not.
    For any hub velocity (a wheel dragged sideways, v_x = 0) see :func:`steady_state`.

    Args:
        params: a parameter set, or a mapping of parameter arrays (broadcast;
            keys as TireParams fields, effects as ``effects.<name>``).
        deflection_m: deflection delta = R - eta below the undisturbed surface, 0 < delta < R.
        slip: slip ratio(s), broadcast against the deflection.
        spin_rate_rad_s: omega [rad/s].
        n_points: grid points along the contact arc (error ~ 1/n² in the plane, ~ 1/n
            with a slip angle, where the slip direction turns along the patch).
        locked_travel_m: travel of the locked rows since they locked [m].
        slip_angle_rad: alpha [rad], broadcast; 0 is the planar model exactly.
        always_3d: resolve on the friction disc even at alpha = 0 (a check: the
            same result as the planar pass to rounding).
    """
    slip = np.asarray(slip, dtype=float)
    alpha = np.asarray(slip_angle_rad, dtype=float)
    if np.any(np.isnan(slip)) or np.any(slip == np.inf):
        raise ValueError(f"slip must be a number or -inf (locked): got {np.unique(slip)[:5]}")
    if np.any(~(np.abs(alpha) <= 0.5 * np.pi)):
        raise ValueError(f"slip_angle_rad must be in [-pi/2, pi/2]: got {np.unique(alpha)[:5]}")
    locked = np.isneginf(slip)
    if np.any(~locked & (np.abs(alpha) >= 0.5 * np.pi)):
        raise ValueError("a rolling wheel needs |slip_angle_rad| < pi/2 (v_x > 0); use steady_state for a "
                         "wheel dragged sideways")
    travel = np.where(locked, 0.0, 1.0 - np.where(locked, 0.0, slip))  # U / (R omega)
    lateral = np.where(locked, -np.sin(alpha), -travel * np.tan(np.where(locked, 0.0, alpha)))
    return _steady_pass(params, deflection_m, np.where(locked, np.cos(alpha), travel), lateral, locked, slip,
                        spin_rate_rad_s, n_points, alpha, locked_travel_m, always_3d)


def steady_state(params: TireParams | Mapping[str, ArrayLike], deflection_m: ArrayLike, spin_rate_rad_s: ArrayLike,
                 vx_m_s: ArrayLike, vy_m_s: ArrayLike = 0.0, n_points: int = 401,
                 locked_travel_m: ArrayLike = np.inf) -> SteadyRolling:
    """Steady state at any hub velocity (v_x, v_y) [m/s] and spin rate omega >= 0 [rad/s].

    omega = 0 is the locked wheel dragged at (v_x, v_y) (which must not be zero);
    v_x = 0 with omega > 0 is a wheel spinning while dragged sideways, as in a
    test bed at 90 deg. ``slip`` of the result is 1 - v_x/(R omega) (-inf locked).
    """
    omega = np.asarray(spin_rate_rad_s, dtype=float)
    vx, vy = np.asarray(vx_m_s, dtype=float), np.asarray(vy_m_s, dtype=float)
    if np.any(~(omega >= 0.0)) or np.any(~np.isfinite(omega)):
        raise ValueError(f"spin_rate_rad_s must be finite and >= 0: got {np.unique(omega)[:5]}")
    if np.any(~np.isfinite(vx)) or np.any(~np.isfinite(vy)):
        raise ValueError("vx_m_s and vy_m_s must be finite")
    radius = np.asarray(_law(params).radius)
    locked = omega == 0.0
    speed = np.hypot(vx, vy)
    if np.any(locked & (speed == 0.0)):
        raise ValueError("a locked wheel (spin_rate_rad_s = 0) needs a non-zero hub velocity")
    rim = np.where(locked, 1.0, radius * omega)
    ground = np.where(locked, speed, 1.0)
    travel = np.where(locked, vx / ground, vx / rim)
    lateral = np.where(locked, vy / ground, vy / rim)
    slip = np.where(locked, -np.inf, 1.0 - travel)
    rate = np.where(locked, speed / radius, omega)
    return _steady_pass(params, deflection_m, travel, lateral, locked, slip, rate, n_points, np.arctan2(-vy, vx),
                        locked_travel_m)


def _steady_pass(params: TireParams | Mapping[str, ArrayLike], deflection_m: ArrayLike, travel: ArrayLike,
                 travel_y: ArrayLike, locked: ArrayLike, slip: ArrayLike, spin_rate_rad_s: ArrayLike, n_points: int,
                 alpha: ArrayLike, locked_travel_m: ArrayLike = np.inf, always_3d: bool = False) -> SteadyRolling:
    """One pass of a spoke through the patch.

    Rolling: the anchor moves by -(travel, travel_y) R dphi per dphi, with
    travel = v_x / (R omega), travel_y = v_y / (R omega). Locked: (travel,
    travel_y) is the unit drag direction and every spoke slides in steady state
    against it; ``spin_rate_rad_s`` is then the ground speed / R. Without lateral
    travel the pass is the planar one, unless ``always_3d``.
    """
    law = _law(params)
    delta = np.asarray(deflection_m, dtype=float)
    slip = np.asarray(slip, dtype=float)
    omega = np.asarray(spin_rate_rad_s, dtype=float)
    locked_travel = np.asarray(locked_travel_m, dtype=float)
    shape = np.broadcast_shapes(delta.shape, slip.shape, omega.shape, locked_travel.shape, np.shape(travel),
                                np.shape(travel_y), np.shape(alpha), *law_shapes(law))
    radius = np.broadcast_to(law.radius, shape)
    delta, slip, omega, travel, travel_y, locked, alpha = (np.broadcast_to(np.asarray(a), shape) for a in (
        delta, slip, omega, travel, travel_y, locked, alpha))
    if np.any(~(delta > 0.0)) or np.any(delta >= radius):
        raise ValueError(f"deflection_m must be in (0, R): got {np.unique(delta)[:5]}")
    if np.any(~(locked_travel >= 0.0)):
        raise ValueError(f"locked_travel_m must be >= 0 (inf allowed): got {np.unique(locked_travel)[:5]}")
    lateral = always_3d or bool(np.any(travel_y != 0.0))
    n = int(n_points)
    if n < 2:  # both ends of the arc are grid points (NumPy's pass and the kernels alike)
        raise ValueError(f"n_points must be an integer >= 2: got {n_points!r}")
    compiled = compiled_passes(lateral)
    dragging = compiled_locked_pass() if compiled is not None else None
    rolling = ~locked
    if compiled is None or dragging is None:
        sums = _numpy_sums(law, shape, delta, travel, travel_y, omega, locked, locked_travel, n, lateral)
    elif not locked.any():
        sums = _compiled_sums(compiled, law, shape, delta, travel, travel_y, omega, n, lateral)
    elif not rolling.any():
        sums = _locked_sums(dragging, law, shape, delta, travel, travel_y, omega, locked_travel, n, lateral)
    else:  # a mixed batch: the rolling rows through the rolling pass, the locked ones through the locked pass
        rows = (int(rolling.sum()),), (int(locked.sum()),)
        rolled = _compiled_sums(compiled, law.take(rolling, shape), rows[0], delta[rolling], travel[rolling],
                                travel_y[rolling], omega[rolling], n, lateral)
        dragged = _locked_sums(dragging, law.take(locked, shape), rows[1], delta[locked], travel[locked],
                               travel_y[locked], omega[locked], np.broadcast_to(locked_travel, shape)[locked], n,
                               lateral)
        sums = {}
        for name in SUMS:
            sums[name] = np.empty(shape)
            sums[name][rolling], sums[name][locked] = rolled[name], dragged[name]
    return _closed(law, shape, radius, delta, slip, omega, travel, travel_y, locked, alpha, **sums)


#: The integrals of one pass that :func:`_closed` closes, by name.
SUMS = ("load", "pull", "torque", "loss", "terrain", "stick", "contact_steps", "damping_power", "sinkage", "side",
        "tau_x", "tau_z")


def _compiled_sums(compiled: ModuleType, law: SpokeLaw, shape: tuple[int, ...], delta: Array, travel: Array,
                   travel_y: Array, omega: Array, n: int, lateral: bool) -> dict[str, Array]:
    """The rolling pass's integrals, compiled (the same operations as :func:`_numpy_sums`, point by point)."""
    if lateral:
        sums = compiled.steady_sums_3d(law, shape, delta, travel, travel_y, omega, n)
    else:
        sums = compiled.steady_sums(law, shape, delta, travel, omega, n)
        sums = {**sums, "side": np.zeros(shape), "tau_x": np.zeros(shape), "tau_z": np.zeros(shape)}
    return {name: sums[name] for name in SUMS}


def _locked_sums(compiled: ModuleType, law: SpokeLaw, shape: tuple[int, ...], delta: Array, drag_x: Array,
                 drag_y: Array, omega: Array, locked_travel: Array, n: int, lateral: bool) -> dict[str, Array]:
    """The locked pass's integrals, compiled (the locked rows of :func:`_numpy_sums`, point by point)."""
    sums = compiled.locked_sums(law, shape, delta, drag_x, drag_y, omega, np.broadcast_to(locked_travel, shape), n,
                                lateral)
    return {name: sums[name] for name in SUMS}


def _numpy_sums(law: SpokeLaw, shape: tuple[int, ...], delta: Array, travel: Array, travel_y: Array, omega: Array,
                locked: Array, locked_travel: Array, n: int, lateral: bool) -> dict[str, Array]:
    """The pass's integrals in NumPy, rolling and locked rows alike (the readable reference)."""
    radius = np.broadcast_to(law.radius, shape)
    eta = radius - delta
    phi0 = np.arccos(eta / radius)
    dphi = 2.0 * phi0 / (n - 1)
    weights = np.full(n, 1.0)
    weights[[0, -1]] = 0.5
    anchor = radius * np.sin(phi0)  # C = P at entry, relative to the hub
    anchor_y = np.zeros(shape)
    inside = np.ones(shape, dtype=bool)
    pen_max = np.zeros(shape)
    slip_travel = np.zeros(shape)
    shear_travel = np.zeros(shape)
    prev_sin = np.sin(phi0)
    load, pull, torque, loss, terrain, stick, contact_steps = (np.zeros(shape) for _ in range(7))
    side, tau_x, tau_z = (np.zeros(shape) for _ in range(3))
    fx_prev, fz_prev, depth_prev = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    fy_prev = np.zeros(shape)
    damping_power = np.zeros(shape)
    sinkage = np.zeros(shape)  # deepest terrain point under the wheel: for the soil wedge
    history = law.history or law.shear
    for j in range(n):
        phi = phi0 * (1.0 - 2.0 * j / (n - 1))
        cos_phi, sin_phi = np.cos(phi), np.sin(phi)
        geo = np.zeros(shape) if j == n - 1 else np.maximum(radius * cos_phi - eta, 0.0)
        if j > 0:
            anchor = anchor - radius * travel * dphi
            if lateral:
                anchor_y = anchor_y - radius * travel_y * dphi
        pen = geo
        if law.history:
            pen = np.maximum(law.effective_penetration(geo, pen_max, slip_travel, cos_phi), 0.0)
            if locked.any():
                pen = np.where(locked, locked_penetration(law, geo, locked_travel), pen)
        if j > 0 and law.history:
            # a rolling spoke dug or rutted out of contact touches again where the surface under it rises
            # above its tip (C = P there); a locked wheel's spokes are each their own: in contact where pen > 0
            onset = (pen > 0.0) & ~inside & ~locked
            if onset.any():
                anchor = np.where(onset, radius * sin_phi, anchor)
                if lateral:
                    anchor_y = np.where(onset, 0.0, anchor_y)
                shear_travel = np.where(onset, 0.0, shear_travel)
            inside = np.where(locked, pen > 0.0, inside | onset)
        if history:
            along = radius * travel * dphi + radius * (sin_phi - prev_sin)
            tip_path = (np.hypot(along, radius * travel_y * dphi) if lateral else np.abs(along)) * inside
            shear_travel = shear_travel + tip_path
        # the tip's speed over the ground along x (a locked wheel's: the hub's, R omega d_x) and in the plane
        tip_speed = radius * omega * np.where(locked, travel, travel - cos_phi)
        sliding_speed = np.hypot(tip_speed, radius * omega * travel_y) if lateral else tip_speed
        shear_j = None
        if law.shear:  # a locked spoke's tip path is endless; the soil under it has seen the patch's front
            shear_j = law.soil_shear(np.where(locked, np.inf, shear_travel), phi, eta, travel,
                                     np.where(locked, 0.0, 1.0), travel_y if lateral else 0.0)
        mu = law.friction(shear_j, sliding_speed if law.rate else None)
        if locked.any():  # locked: every spoke held in full slide against the drag direction
            drag_x, drag_y = locked_anchor(law, cos_phi, sin_phi, pen, mu, travel, travel_y)
            anchor = np.where(locked, drag_x, anchor)
            if lateral:
                anchor_y = np.where(locked, drag_y, anchor_y)
        res = law.resolve(cos_phi, sin_phi, pen, anchor, inside, mu, anchor_y=anchor_y if lateral else None)
        stuck = locked & np.isinf(anchor) if locked.any() else None  # unbounded stick: a straight drag's
        if lateral and stuck is not None and stuck.any():  # planar limits; the disc's move would be inf - inf
            held = law.resolve(cos_phi, sin_phi, pen, anchor, inside, mu)
            res = dataclasses.replace(res, **{name: np.where(stuck, getattr(held, name), getattr(res, name))
                                              for name in ("anchor", "slip", "fx", "fz")},
                                      **{name: np.where(stuck, 0.0, getattr(res, name))
                                         for name in ("anchor_y", "slip_y", "fy")})
        slip_y = res.slip_y if lateral else 0.0
        if j > 0:
            stepping = inside & ~locked
            contact_steps += stepping
            still = np.abs(res.slip) <= 1e-12 * radius
            if lateral:
                still = still & (np.abs(slip_y) <= 1e-12 * radius)
            stick += stepping & still
        # friction work along the path, trapezoid in the slip move (2nd order in the grid;
        # the return map's own catch-up loss, e_held - e_new, is only 1st order)
        with np.errstate(invalid="ignore"):  # a held spoke of an unbounded stick: inf force x 0 slip (not booked)
            work = -0.5 * (fx_prev + res.fx) * res.slip
        if lateral:
            work = work - 0.5 * (fy_prev + res.fy) * slip_y
            fy_prev = res.fy.copy()
        loss += np.where(locked, 0.0, work)
        leaving = inside & (pen <= 0.0) & (j > 0)
        loss += np.where(locked | ~leaving, 0.0, res.e_new)  # what stays stored at exit is lost
        fx_prev = res.fx.copy()
        fx, fz = res.fx, res.fz  # at the exit point: the force just before contact ends (left limit)
        anchor = res.anchor
        anchor_z = -eta
        if law.history:  # the anchor lies `depth` below the surface; the terrain takes F_z d(depth)
            depth = geo - pen
            with np.errstate(invalid="ignore"):  # an unbounded stick's inf force x 0 (not booked: locked)
                terrain += np.where(locked, 0.0, 0.5 * (fz_prev + fz) * (depth - depth_prev))
            fz_prev, depth_prev = fz.copy(), depth
            anchor_z = pen - radius * cos_phi
        tau = law.torque(fx, fz, anchor, anchor_z, res.z)
        if lateral:
            anchor_y = res.anchor_y
            with np.errstate(invalid="ignore"):
                tx, tz = law.torque_xz(fx, res.fy, fz, anchor, anchor_y, anchor_z, res.z)
            if stuck is not None and stuck.any():  # no lateral force nor stretch along an unbounded stick: 0
                tx, tz = np.where(stuck, 0.0, tx), np.where(stuck, 0.0, tz)
        if law.wedge:
            if res.z is None:  # rigid terrain is not compressed, also under an unbounded stick's inf load
                with np.errstate(invalid="ignore"):
                    compression = np.where(np.asarray(law.sf_perp) > 0.0, law.sf_perp * res.fz, 0.0)
            else:
                compression = res.z
            sinkage = np.maximum(sinkage, np.where(inside, geo - pen + compression, 0.0))
        if law.damped:
            vpx = tip_speed  # damping acts in the wheel plane
            vpz = -radius * omega * np.where(locked, 0.0, sin_phi)
            fdx, fdz = -law.c1 * vpx * inside, -law.c2 * vpz * inside
            fx, fz = fx + fdx, fz + fdz
            tau = tau - radius * (cos_phi * fdx + sin_phi * fdz)  # (P - B) x F_d, P - B = R (sin, -cos)
            damping_power += weights[j] * dphi * -(fdx * vpx + fdz * vpz)
        if history:
            pen_max = np.maximum(pen_max, geo)
            slip_travel = slip_travel + tip_path  # the tip's path over the soil digs (Janosi's j)
            prev_sin = sin_phi
        inside = inside & ~leaving
        w_j = weights[j] * dphi
        load += w_j * fz
        pull += w_j * fx
        torque += w_j * tau
        if lateral:
            side += w_j * res.fy
            tau_x += w_j * tx
            tau_z += w_j * tz
    return {"load": load, "pull": pull, "torque": torque, "loss": loss, "terrain": terrain, "stick": stick,
            "contact_steps": contact_steps, "damping_power": damping_power, "sinkage": sinkage, "side": side,
            "tau_x": tau_x, "tau_z": tau_z}


def _closed(law: SpokeLaw, shape: tuple[int, ...], radius: Array, delta: Array, slip: Array, omega: Array,
            travel: Array, travel_y: Array, locked: Array, alpha: Array, load: Array, pull: Array, torque: Array,
            loss: Array, terrain: Array, stick: Array, contact_steps: Array, damping_power: Array, sinkage: Array,
            side: Array, tau_x: Array, tau_z: Array) -> SteadyRolling:
    """The pass's integrals closed into a :class:`SteadyRolling`: the soil resistances on the hub, powers."""
    speed = radius * omega * travel  # v_x [m/s] (locked: ground speed x drag direction)
    speed_y = radius * omega * travel_y
    push = np.broadcast_to(law.bulldozing_n_m2, shape) * delta * delta * np.sign(speed)
    if law.wedge:
        push = push + wedge_resistance(sinkage, radius, law.mu_soil, law.soil_wedge_weight_n_m3,
                                       law.soil_wedge_cohesion_n_m2) * wedge_direction(speed)
    pull = pull - push  # bulldozing and the soil wedge: motion resistances on the hub, against the travel
    wedge = side_wedge_force(law.side_wedge_n_m3, radius, delta, speed, speed_y)
    side = side + wedge  # the side wall's soil wedge, on the hub
    gross = -torque / radius
    spin = np.where(locked, 0.0, omega)
    # per pass the patch loses `loss` per radian of spokes; spokes pass at omega rad/s
    terrain_power = terrain * omega
    dissipation = np.where(locked, -(pull * speed + side * speed_y),
                           (loss + terrain) * omega + damping_power + push * speed - wedge * speed_y)
    share = np.where(contact_steps > 0, stick / np.maximum(contact_steps, 1.0), 0.0)
    with np.errstate(invalid="ignore"):  # a locked axle does no work, also against an unbounded torque (0 x inf)
        axle = np.where(locked, 0.0, gross * radius * spin)
    return SteadyRolling(deflection_m=np.asarray(delta), slip=np.asarray(slip), load_n=load, net_pull_n=pull,
                         gross_thrust_n=gross, torque_y_nm=torque, stick_share=share,
                         dissipation_w=dissipation, input_power_w=axle - pull * speed - side * speed_y,
                         spin_rate_rad_s=np.asarray(omega), terrain_power_w=np.where(locked, 0.0, terrain_power),
                         slip_angle_rad=np.asarray(alpha), side_force_n=side, aligning_moment_nm=tau_z,
                         overturning_moment_nm=tau_x)


def free_rolling_slip_estimate(radius_m: float, deflection_m: ArrayLike) -> Array:
    """s_f ≈ 1 - sin(phi0)/phi0 ≈ delta/(3R): the small positive slip of free rolling."""
    phi0 = np.arccos(1.0 - np.asarray(deflection_m, dtype=float) / radius_m)
    return 1.0 - np.sin(phi0) / phi0


def as_params(values: TireParams | Mapping[str, object]) -> TireParams:
    """Accept a TireParams or a mapping for it."""
    return values if isinstance(values, TireParams) else TireParams.from_mapping(values)
