"""The summary of a rover run: what the user needs to judge it, per wheel, next to the model's word.

The model's word comes from the steady analyses of the same tyre (never from the run):
the static sinkage from ``load_deflection`` at the wheel's measured static load, the net
pull from ``steady_rolling`` at the wheel's measured slip and deflection, and the slip at
which ``steady_rolling`` gives the measured net pull; on a slope, Coulomb's hold or slide
with the wheels braked (tan(slope) against mu) and the sliding deceleration; in a turn,
the side force and aligning moment of ``steady_rolling`` at each wheel's measured slip,
slip angle and deflection, and the steady turn the vehicle's equilibrium with those
steady tyre forces gives at the measured wheel speeds (:func:`steady_turn`).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.optimize import brentq, fsolve

from ...jsontypes import JSONObject
from ...model import TireParams, load_deflection, steady_rolling
from .scenarios import Scenario
from .trace import Trace
from .vehicle import GRAVITY_M_S2, VehicleParams

#: The steady turn's equilibrium holds to this share of the weight (forces) and weight x wheelbase (yaw moment).
TURN_TOLERANCE = 1e-9
#: A rover that moves less than this share of the braking speed has stopped.
STOPPED_SHARE = 0.01


def _window(trace: Trace, span: tuple[float, float]) -> np.ndarray:
    t = trace.t_s
    chosen = (t >= span[0]) & (t <= span[1])
    if not chosen.any():
        raise ValueError(f"no steps between {span[0]:g} s and {span[1]:g} s in a run of {t[-1] if t.size else 0:g} s")
    return chosen


def _per_wheel(names: Sequence[str], values: Sequence[float] | np.ndarray) -> dict[str, float]:
    return {name: float(v) for name, v in zip(names, values)}


def sinkage_of_load(tire: TireParams, load_n: float) -> float:
    """The deflection at which ``load_deflection`` carries ``load_n`` [m]."""
    top = 0.6 * tire.radius_m
    if load_n <= 0.0:
        return 0.0
    if float(load_deflection(tire, top).load_n) < load_n:
        return math.nan
    return float(brentq(lambda d: float(load_deflection(tire, d).load_n) - load_n, 1e-9 * top, top, xtol=1e-13,
                        rtol=1e-12))


def _slip_of_pull(tire: TireParams, deflection_m: float, pull_n: float) -> float:
    """The slip at which ``steady_rolling`` gives ``pull_n`` at this deflection (drive side), or NaN."""
    lo, hi = -0.5, 0.95
    f = lambda s: float(steady_rolling(tire, deflection_m, s).net_pull_n) - pull_n  # noqa: E731
    if f(lo) * f(hi) > 0.0:
        return math.nan
    return float(brentq(f, lo, hi, xtol=1e-10))


def _rel(measured: float, model: float) -> float:
    return abs(measured - model) / abs(model) if model else math.inf


def timing(trace: Trace) -> JSONObject:
    """Steps, real-time factor and the per-step costs of the lock-step loop."""
    meta = trace.meta
    wait_ms = 1e3 * trace.wait_s[1:]
    bridge_us = 1e6 * trace.bridge_s[1:]
    out: JSONObject = {
        "mode": meta.get("mode"), "steps": int(max(trace.rows - 1, 0)), "sim_time_s": float(trace.t_s[-1]),
        "wall_time_s": meta.get("wall_time_s"), "real_time_factor": meta.get("real_time_factor"),
        "resent_clock_ticks": meta.get("resent_clock_ticks", 0), "overruns": meta.get("overruns", 0),
        "slipped_s": meta.get("slipped_s", 0.0), "loop_cpu_s": meta.get("loop_cpu_s"),
        "loop_wall_clock_s": meta.get("loop_wall_clock_s"),
        "refused_commands": meta.get("refused_commands", 0), "ignored_wrenches": meta.get("ignored_wrenches", 0),
    }
    if wait_ms.size:
        key = "lockstep_wait" if meta.get("mode") == "lockstep" else "idle"
        out.update({f"{key}_p50_ms": float(np.percentile(wait_ms, 50)),
                    f"{key}_p99_ms": float(np.percentile(wait_ms, 99)), f"{key}_max_ms": float(wait_ms.max()),
                    "bridge_step_p50_us": float(np.percentile(bridge_us, 50)),
                    "bridge_step_p99_us": float(np.percentile(bridge_us, 99))})
    return out


def static(trace: Trace, tires: Sequence[TireParams], names: Sequence[str], span: tuple[float, float]) -> dict:
    """Static load and sinkage per wheel over ``span``, with the model's sinkage at that load."""
    w = _window(trace, span)
    loads = trace.wrench[w][:, :, 2].mean(axis=0)
    sinkage = np.array([t.radius_m for t in tires]) - trace.height_m[w].mean(axis=0)
    model = np.array([sinkage_of_load(t, float(load)) for t, load in zip(tires, loads)])
    return {"static_load_n": _per_wheel(names, loads), "static_sinkage_m": _per_wheel(names, sinkage),
            "model_static_sinkage_m": _per_wheel(names, model),
            "static_sinkage_rel_error": _per_wheel(names, [_rel(a, b) for a, b in zip(sinkage, model)])}


def drive(trace: Trace, tires: Sequence[TireParams], names: Sequence[str], span: tuple[float, float]) -> dict:
    """Steady slip, net pull, load and deflection per wheel over ``span``, and the model's at them."""
    w = _window(trace, span)
    radius = np.array([t.radius_m for t in tires])
    speed = trace.hub_velocity_m_s[w][:, :, 0].mean(axis=0)
    rate = trace.spin_rate_rad_s[w].mean(axis=0)
    slip = 1.0 - speed / (radius * rate)
    pull = trace.wrench[w][:, :, 0].mean(axis=0)
    load = trace.wrench[w][:, :, 2].mean(axis=0)
    deflection = radius - trace.height_m[w].mean(axis=0)
    model_pull = np.array([float(steady_rolling(t, d, s).net_pull_n) for t, d, s in zip(tires, deflection, slip)])
    model_load = np.array([float(steady_rolling(t, d, s).load_n) for t, d, s in zip(tires, deflection, slip)])
    model_slip = np.array([_slip_of_pull(t, d, p) for t, d, p in zip(tires, deflection, pull)])
    return {"drive_speed_m_s": float(trace.body_velocity_m_s[w][:, 0].mean()),
            "drawbar_n": float(trace.drawbar_n[w].mean()),
            "drive_slip": _per_wheel(names, slip), "model_slip": _per_wheel(names, model_slip),
            "drive_net_pull_n": _per_wheel(names, pull), "model_net_pull_n": _per_wheel(names, model_pull),
            "drive_load_n": _per_wheel(names, load), "model_load_n": _per_wheel(names, model_load),
            "drive_deflection_m": _per_wheel(names, deflection),
            "net_pull_rel_error": _per_wheel(names, [_rel(a, b) for a, b in zip(pull, model_pull)]),
            "slip_rel_error": _per_wheel(names, [_rel(a, b) for a, b in zip(slip, model_slip)])}


def brake(trace: Trace, tires: Sequence[TireParams], scenario: Scenario) -> dict:
    """Speed at the brake command, when and where the rover stopped, and Coulomb's shortest stop."""
    t, v, x = trace.t_s, trace.body_velocity_m_s[:, 0], trace.body_position_m[:, 0]
    start = scenario.duration_s - scenario.brake_s
    at = int(np.searchsorted(t, start))
    v0 = float(v[at])
    slow = np.nonzero(v[at:] <= STOPPED_SHARE * abs(v0))[0]  # first time it has (all but) stopped
    stop = at + int(slow[0]) if slow.size else t.size
    stopped = bool(slow.size and v0 > 0.0)
    mu = min(tire.mu for tire in tires)
    tail = t >= t[-1] - 0.5
    return {"brake_speed_m_s": v0, "stopped": stopped,
            "stop_time_s": float(t[stop] - t[at]) if stopped else None,
            "stop_distance_m": float(x[stop] - x[at]) if stopped else None,
            "travel_after_stop_m": float(x[-1] - x[stop]) if stopped else None,
            "final_speed_m_s": float(np.abs(v[tail]).max()),
            "coulomb_stop_distance_m": v0 ** 2 / (2.0 * mu * GRAVITY_M_S2) if mu > 0 else math.inf}


def slope(trace: Trace, tires: Sequence[TireParams], scenario: Scenario) -> dict:
    """Hold or slide on the slope with the wheels braked, against Coulomb's word."""
    mu = min(tire.mu for tire in tires)
    angle = scenario.slope_rad
    w = _window(trace, scenario.window_s)
    t, v, x = trace.t_s[w], trace.body_velocity_m_s[w][:, 0], trace.body_position_m[w][:, 0]
    accel = float(np.polyfit(t, v, 1)[0]) if t.size > 2 else math.nan
    travel = float(x[-1] - x[0])
    slides = abs(travel) > 1e-4 * max(float(t[-1] - t[0]), 1e-9) and abs(v[-1]) > 1e-3
    model_accel = GRAVITY_M_S2 * (mu * math.cos(angle) - math.sin(angle)) if math.tan(abs(angle)) > mu else 0.0
    return {"slope_deg": math.degrees(angle), "tan_slope": math.tan(angle), "mu": mu,
            "expected": "slide" if math.tan(abs(angle)) > mu else "hold", "observed": "slide" if slides else "hold",
            "window_travel_m": travel, "window_accel_m_s2": accel, "model_accel_m_s2": model_accel,
            "final_speed_m_s": float(v[-1])}


def wheel_positions(vehicle: VehicleParams) -> np.ndarray:
    """(4, 2) hub positions (forward, left) from the centre of mass, in CORNERS order [m]."""
    x_cog = vehicle.cog_forward_m * vehicle.body_mass_kg / vehicle.mass_kg  # the wheels sit symmetric
    half_l, half_b = 0.5 * vehicle.wheelbase_m, 0.5 * vehicle.track_m
    return np.array([[half_l, half_b], [half_l, -half_b], [-half_l, half_b], [-half_l, -half_b]]) - [x_cog, 0.0]


def _tyre_forces(tires: Sequence[TireParams], deflection: np.ndarray, slip: np.ndarray,
                 alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F_x, F_y, M_z) of ``steady_rolling`` per wheel at its deflection, slip and slip angle."""
    if all(t == tires[0] for t in tires):
        res = steady_rolling(tires[0], deflection, slip, slip_angle_rad=alpha)
        return np.asarray(res.net_pull_n), np.asarray(res.side_force_n), np.asarray(res.aligning_moment_nm)
    parts = [steady_rolling(t, d, s, slip_angle_rad=a) for t, d, s, a in zip(tires, deflection, slip, alpha)]
    return tuple(np.array([float(getattr(r, k)) for r in parts])  # type: ignore[return-value]
                 for k in ("net_pull_n", "side_force_n", "aligning_moment_nm"))


def steady_turn(tires: Sequence[TireParams], vehicle: VehicleParams, spin_rate_rad_s: np.ndarray,
                deflection_m: np.ndarray, guess: tuple[float, float, float]) -> JSONObject:
    """The steady turn at these wheel spin rates and deflections, from the model's steady tyre forces.

    Unknowns: forward and lateral speed of the centre of mass (U, V) and yaw rate r, body
    frame. Wheel i at (x_i, y_i) from the centre of mass moves at (U - r y_i, V + r x_i),
    which sets its slip s_i = 1 - v_x,i / (R omega_i) and slip angle alpha_i =
    atan2(-v_y,i, v_x,i); ``steady_rolling`` gives its (F_x, F_y, M_z). Equilibrium of the
    steady circular motion: sum F_x = -m V r, sum F_y = m U r, sum (x_i F_y,i - y_i F_x,i
    + M_z,i) = 0. Loads enter through the measured deflections (load transfer included);
    rolling resistance of the motors, pitch and roll are left out.
    """
    pos = wheel_positions(vehicle)
    radius = np.array([t.radius_m for t in tires])
    mass = vehicle.mass_kg

    def forces(z: np.ndarray) -> tuple[np.ndarray, ...]:
        u, v, r = z
        vx, vy = u - r * pos[:, 1], v + r * pos[:, 0]
        slip = 1.0 - vx / (radius * spin_rate_rad_s)
        alpha = np.arctan2(-vy, vx)
        return (*_tyre_forces(tires, deflection_m, slip, alpha), slip, alpha)

    def residual(z: np.ndarray) -> np.ndarray:
        fx, fy, mz, _, _ = forces(z)
        u, v, r = z
        scale = vehicle.weight_n
        return np.array([(fx.sum() + mass * v * r) / scale, (fy.sum() - mass * u * r) / scale,
                         (np.sum(pos[:, 0] * fy - pos[:, 1] * fx) + mz.sum()) / (scale * vehicle.wheelbase_m)])

    z, info, _, message = fsolve(residual, np.asarray(guess, dtype=float), full_output=True, xtol=1e-10)
    fx, fy, mz, slip, alpha = forces(z)
    u, v, r = (float(c) for c in z)
    worst = float(np.abs(residual(z)).max())  # fsolve's own flag also fails at a root it cannot improve on
    return {"converged": worst < TURN_TOLERANCE, "message": str(message).strip(), "residual": worst,
            "speed_m_s": u, "lateral_speed_m_s": v, "yaw_rate_rad_s": r, "side_slip_rad": math.atan2(v, u),
            "slip": slip, "slip_angle_rad": alpha, "net_pull_n": fx, "side_force_n": fy, "aligning_moment_nm": mz}


def turn(trace: Trace, tires: Sequence[TireParams], vehicle: VehicleParams, names: Sequence[str],
         span: tuple[float, float]) -> dict:
    """Yaw rate, side slip and per-wheel lateral forces over ``span``, against the model's steady turn.

    Measured: the body's yaw rate; the centre of mass's velocity from the hub velocities (a
    rigid body: U = mean(v_x,i + r y_i), V = mean(v_y,i - r x_i)) and its side slip
    beta = atan2(V, U); each wheel's slip, slip angle, F_y and M_z. Model: the side force
    and aligning moment of ``steady_rolling`` at each wheel's measured state, the steady
    turn (:func:`steady_turn`) at the measured spin rates, and the kinematic yaw rate of
    the wheel speeds, R (omega_right - omega_left) / track, which skid steering would give
    without any slip.
    """
    w = _window(trace, span)
    pos = wheel_positions(vehicle)
    radius = np.array([t.radius_m for t in tires])
    yaw = float(np.nanmean(trace.yaw_rate_rad_s[w]))
    hub = trace.hub_velocity_m_s[w].mean(axis=0)
    rate = trace.spin_rate_rad_s[w].mean(axis=0)
    u = float(np.mean(hub[:, 0] + yaw * pos[:, 1]))
    v = float(np.mean(hub[:, 1] - yaw * pos[:, 0]))
    slip = 1.0 - hub[:, 0] / (radius * rate)
    alpha = np.arctan2(-hub[:, 1], hub[:, 0])
    deflection = radius - trace.height_m[w].mean(axis=0)
    fy = trace.wrench[w][:, :, 1].mean(axis=0)
    mz = trace.wrench[w][:, :, 5].mean(axis=0)
    _, model_fy, model_mz = _tyre_forces(tires, deflection, slip, alpha)
    left, right = rate[[0, 2]].mean(), rate[[1, 3]].mean()
    kinematic = float(radius.mean() * (right - left) / vehicle.track_m)
    steady = steady_turn(tires, vehicle, rate, deflection, (u, v, yaw))
    yaw_t = trace.yaw_rate_rad_s[w]
    return {"turn_speed_m_s": u, "yaw_rate_rad_s": yaw, "yaw_rate_std_rad_s": float(np.nanstd(yaw_t)),
            "kinematic_yaw_rate_rad_s": kinematic, "model_yaw_rate_rad_s": steady["yaw_rate_rad_s"],
            "yaw_rate_rel_error": _rel(yaw, steady["yaw_rate_rad_s"]),
            "side_slip_deg": math.degrees(math.atan2(v, u)),
            "model_side_slip_deg": math.degrees(steady["side_slip_rad"]),
            "model_turn_speed_m_s": steady["speed_m_s"], "model_turn_converged": steady["converged"],
            "model_turn_residual": steady["residual"],
            "turn_radius_m": u / yaw if yaw else math.inf,
            "turn_slip": _per_wheel(names, slip), "turn_slip_angle_deg": _per_wheel(names, np.degrees(alpha)),
            "model_turn_slip_angle_deg": _per_wheel(names, np.degrees(steady["slip_angle_rad"])),
            "turn_deflection_m": _per_wheel(names, deflection),
            "side_force_n": _per_wheel(names, fy), "model_side_force_n": _per_wheel(names, model_fy),
            "side_force_rel_error": _per_wheel(names, [_rel(a, b) for a, b in zip(fy, model_fy)]),
            "aligning_moment_nm": _per_wheel(names, mz), "model_aligning_moment_nm": _per_wheel(names, model_mz)}


def summarize(trace: Trace, tires: Sequence[TireParams], vehicle: VehicleParams, scenario: Scenario,
              names: Sequence[str]) -> JSONObject:
    """The JSON summary of a run (see the module docstring)."""
    out: JSONObject = {"scenario": scenario.name, "wheels": list(names), **timing(trace),
                           "nominal_static_load_n": _per_wheel(names, vehicle.static_loads_n())}
    if trace.rows < 2:
        return out
    settled = (0.6 * scenario.settle_s, scenario.settle_s)
    span = scenario.window_s if scenario.name == "settle" else settled
    if trace.t_s[-1] >= span[1] and scenario.name != "slope":
        out.update(static(trace, tires, names, span))
    if scenario.name == "straight":
        out.update(drive(trace, tires, names, scenario.window_s))
    elif scenario.name == "brake":
        out.update(brake(trace, tires, scenario))
    elif scenario.name == "slope":
        out.update(slope(trace, tires, scenario))
    elif scenario.name == "turn":
        out.update(turn(trace, tires, vehicle, names, scenario.window_s))
    return out
