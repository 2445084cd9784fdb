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
from .params import TireParams
from .soil import wedge_direction, wedge_resistance
from .steady_pass import numpy_sums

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
        sums = numpy_sums(law, shape, delta, travel, travel_y, omega, locked, locked_travel, n, lateral)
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
    """The rolling pass's integrals, compiled (the operations of :func:`.steady_pass.numpy_sums`, point by point)."""
    if lateral:
        sums = compiled.steady_sums_3d(law, shape, delta, travel, travel_y, omega, n)
    else:
        sums = compiled.steady_sums(law, shape, delta, travel, omega, n)
        sums = {**sums, "side": np.zeros(shape), "tau_x": np.zeros(shape), "tau_z": np.zeros(shape)}
    return {name: sums[name] for name in SUMS}


def _locked_sums(compiled: ModuleType, law: SpokeLaw, shape: tuple[int, ...], delta: Array, drag_x: Array,
                 drag_y: Array, omega: Array, locked_travel: Array, n: int, lateral: bool) -> dict[str, Array]:
    """The locked pass's integrals, compiled (the locked rows of :func:`.steady_pass.numpy_sums`, point by point)."""
    sums = compiled.locked_sums(law, shape, delta, drag_x, drag_y, omega, np.broadcast_to(locked_travel, shape), n,
                                lateral)
    return {name: sums[name] for name in SUMS}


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
