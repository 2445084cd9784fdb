"""Measurement frames of steady rolling, and the slip conventions of measured data.

A test bed or a vehicle imposes the load and measures the sinkage; a rig that
sets the axle height imposes the sinkage and measures the load. The model is
written in deflection, so the two frames are:

- **sinkage frame**: deflection = measured sinkage (minus a zero offset); the
  model predicts load and tractive force;
- **load frame**: given load, slip and speed, solve W(delta, s) = load for the
  deflection; the model predicts sinkage (= delta plus the zero offset) and
  tractive force.

Predicting the load from the sinkage is ill-conditioned when the load barely
varies (W grows as delta^1.5 for a rigid wheel, so a few per cent of sinkage
error is several per cent of load), which is how a load-controlled test bed's
data look; :func:`choose_frame` picks the frame from how the data vary.

Slip conventions: the thesis' s = 1 - U/(R omega) (-inf for a locked wheel) and
the bounded index i = (rim - carriage)/max(rim, carriage) that test beds report
(CMU ``slip_ratio``; -1 locked).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...model import steady_rolling
from .locked import locked_forces

Array = NDArray[np.float64]

FRAMES = ("load", "sinkage")
#: Exponent of W ~ delta^n for a rigid wheel on a linear terrain at small deflection (eq. 3.53).
LOAD_EXPONENT = 1.5
#: Deflection range of the model [share of the radius].
MIN_DEFLECTION_R = 1e-4
MAX_DEFLECTION_R = 0.97
#: Largest number of secant steps of the deflection solve, and its tolerance in log load.
SOLVE_STEPS = 12
SOLVE_TOL = 1e-6


def thesis_slip(slip_index_values: ArrayLike) -> Array:
    """Bounded slip index i = (rim - carriage)/max(rim, carriage) -> thesis s = 1 - U/(R omega).

    Driving slips are the same; braking s = i / (1 + i); i = -1 (locked) -> -inf.
    """
    s = np.asarray(slip_index_values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        braking = np.where(s <= -1.0, -np.inf, s / (1.0 + s))
    return np.where(s >= 0.0, s, braking)


def slip_index(slip: ArrayLike) -> Array:
    """Thesis s -> bounded index i: s if s >= 0, s/(1 - s) when braking, -1 locked."""
    s = np.asarray(slip, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isneginf(s), -1.0, np.where(s >= 0, s, s / (1.0 - s)))


def choose_frame(load_n: ArrayLike, sinkage_m: ArrayLike) -> tuple[str, str]:
    """'load' or 'sinkage', and why, from how the two vary.

    The model ties them as W ~ delta^1.5 (a rigid wheel, small deflection), so where
    the load is the input the load's relative spread is at most 1.5 times the
    sinkage's (slip and effects add sinkage); where the sinkage is the input the load
    varies more than that (slip and effects add load). The load frame is chosen unless
    the load varies more than 1.5 times the sinkage; test beds and vehicles impose the
    load. Spreads are standard deviations of the logarithms.
    """
    load = np.asarray(load_n, dtype=float)
    sink = np.asarray(sinkage_m, dtype=float)
    ok_w, ok_z = np.isfinite(load) & (load > 0), np.isfinite(sink) & (sink > 0)
    if ok_z.sum() < 2:
        return "load", "no positive sinkage to impose: load frame"
    sd_w = float(np.std(np.log(load[ok_w]))) if ok_w.sum() >= 2 else 0.0
    sd_z = float(np.std(np.log(sink[ok_z])))
    frame = "load" if sd_w <= LOAD_EXPONENT * sd_z else "sinkage"
    why = ("the load varies no more than the sinkage explains, so the load is taken as imposed" if frame == "load"
           else "the load varies more than the sinkage explains, so the sinkage is taken as imposed")
    return frame, (f"relative spread of the load {100 * sd_w:.0f} %, of the sinkage {100 * sd_z:.0f} % "
                   f"(x {LOAD_EXPONENT:g} = {100 * LOAD_EXPONENT * sd_z:.0f} %): {why}")


def steady_forces(model: Mapping[str, ArrayLike], deflection_m: Array, slip: Array, spin_rate_rad_s: Array,
                  n_points: int, slip_angle_rad: ArrayLike | None = None) -> dict[str, Array]:
    """Steady-rolling load, net pull, torque and gross thrust at given deflections.

    A locked wheel (slip -inf, spin rate read as U/R) takes the steady pass's locked branch, dragged for
    good, sinkage effects included. With ``slip_angle_rad`` (alpha, broadcast) the side force ``fy`` (+ left)
    is returned too; None is the planar pass.
    """
    if slip_angle_rad is None:
        split = _split_locked(model, deflection_m, slip, spin_rate_rad_s, n_points)
        if split is not None:
            return split
        r = steady_rolling(model, deflection_m, slip, spin_rate_rad_s, n_points=n_points)
        return {"load": r.load_n, "fx": r.net_pull_n, "ty": r.torque_y_nm, "gross_thrust": r.gross_thrust_n}
    r = steady_rolling(model, deflection_m, slip, spin_rate_rad_s, n_points=n_points, slip_angle_rad=slip_angle_rad)
    return {"load": r.load_n, "fx": r.net_pull_n, "ty": r.torque_y_nm, "gross_thrust": r.gross_thrust_n,
            "fy": np.broadcast_to(r.side_force_n, np.shape(r.load_n))}


def _split_locked(model: Mapping[str, ArrayLike], deflection_m: Array, slip: Array, spin_rate_rad_s: Array,
                  n_points: int) -> dict[str, Array] | None:
    """The planar pass of a table with locked rows: rolling rows and locked rows apart; None without locked rows.

    The steady pass takes its compiled branch only when no row of the batch is locked, and its locked
    branch is a loop along the arc whose cost does not depend on the rows; so the rolling rows go
    through the compiled pass and the locked ones (dragged for good) through :func:`.locked.locked_forces`,
    one set of array operations, and the results are put back in place (the same numbers, to rounding).
    """
    slip_a = np.asarray(slip, dtype=float)
    locked_rows = np.isneginf(slip_a)
    if slip_a.ndim == 0 or not locked_rows.any():
        return None
    shape = np.broadcast_shapes(np.shape(deflection_m), slip_a.shape, np.shape(spin_rate_rad_s),
                                *(np.shape(v) for v in model.values()))
    locked_cols = np.broadcast_to(locked_rows, shape).reshape(-1, shape[-1])
    if not np.all(locked_cols == locked_cols[:1]):
        return None  # locked rows differ between parameter sets: one pass
    cols = locked_cols[0]
    out = {k: np.empty(shape) for k in ("load", "fx", "ty", "gross_thrust")}
    for part in (~cols, cols):
        if not part.any():
            continue

        def take(a: ArrayLike, part: NDArray[np.bool_] = part) -> Array:
            a = np.asarray(a, dtype=float)
            return a if a.ndim == 0 or a.shape[-1] == 1 else np.broadcast_to(a, shape[:-a.ndim] + a.shape)[..., part]
        sub = {k: take(v) for k, v in model.items()}
        if part is cols:
            forces = locked_forces(sub, take(deflection_m), take(spin_rate_rad_s), n_points)
        else:
            r = steady_rolling(sub, take(deflection_m), take(slip_a), take(spin_rate_rad_s), n_points=n_points)
            forces = {"load": r.load_n, "fx": r.net_pull_n, "ty": r.torque_y_nm, "gross_thrust": r.gross_thrust_n}
        for k, v in forces.items():
            out[k][..., part] = np.broadcast_to(v, shape[:-1] + (int(part.sum()),))
    return out


def unique_steady_forces(model: Mapping[str, ArrayLike], deflection_m: Array, slip: Array, spin_rate_rad_s: Array,
                         n_points: int, slip_angle_rad: ArrayLike | None = None) -> dict[str, Array]:
    """:func:`steady_forces` of (sets, N) deflections, each distinct parameter set and deflection row once.

    A Jacobian's perturbations of quantities that act after the steady pass (a sensor offset, the sinkage
    zero) repeat the unperturbed set; they are evaluated once and copied.
    """
    delta = np.asarray(deflection_m, dtype=float)
    sets = delta.shape[0]
    columns = [delta]
    for v in model.values():
        a = np.asarray(v, dtype=float)
        if a.ndim >= 1 and a.shape[0] == sets and sets > 1:
            columns.append(a.reshape(sets, -1))
    keys = np.concatenate(columns, axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    if first.size == sets:
        return steady_forces(model, delta, slip, spin_rate_rad_s, n_points, slip_angle_rad)
    sub = {k: (np.asarray(v)[first] if np.ndim(v) >= 1 and np.shape(v)[0] == sets else v) for k, v in model.items()}
    pick = lambda a: np.asarray(a)[first] if np.ndim(a) >= 1 and np.shape(a)[0] == sets else a  # noqa: E731
    forces = steady_forces(sub, delta[first], pick(slip), pick(spin_rate_rad_s), n_points,
                           None if slip_angle_rad is None else pick(slip_angle_rad))
    return {k: np.asarray(v)[np.ravel(inverse)] for k, v in forces.items()}


def deflection_guess(model: Mapping[str, ArrayLike], load_n: Array) -> Array:
    """Deflection of a rigid wheel on a linear terrain carrying ``load_n`` (eq. 3.53, small deflection).

    W = 2 k R (sin phi0 - phi0 cos phi0) ~ (2/3) k R (2 delta / R)^1.5 with k the series normal stiffness.
    """
    radius = np.asarray(model["radius_m"], dtype=float)
    with np.errstate(divide="ignore"):
        compliance = 1.0 / np.asarray(model["k_f_perp"], dtype=float) + 1.0 / np.asarray(model["k_w_perp"], dtype=float)
    k = 1.0 / np.maximum(compliance, 1e-300)
    delta = 0.5 * radius * (1.5 * np.maximum(load_n, 1e-12) / (k * radius)) ** (2.0 / 3.0)
    return np.clip(delta, MIN_DEFLECTION_R * radius, 0.5 * radius)


def _take(model: Mapping[str, ArrayLike], sets: NDArray[np.int64], n_sets: int) -> dict[str, ArrayLike]:
    """The parameter sets ``sets`` of model arrays whose first axis (if any) runs over the sets."""
    out: dict[str, ArrayLike] = {}
    for k, v in model.items():
        a = np.asarray(v)
        out[k] = a[sets] if a.ndim >= 1 and a.shape[0] == n_sets and n_sets > 1 else v
    return out


def solve_deflection(model: Mapping[str, ArrayLike], load_n: Array, slip: Array, spin_rate_rad_s: Array,
                     n_points: int, start: Array | None = None, slope: Array | None = None,
                     slip_angle_rad: ArrayLike | None = None) -> tuple[Array, dict[str, Array], Array]:
    """Deflection at which the model carries ``load_n``: W(delta, s, omega) = load (load frame).

    A safeguarded secant in log delta - log W (W grows about as delta^1.5), kept inside
    the bracket the evaluations establish, from ``start`` (nan entries: the rigid-wheel
    guess). Broadcast over parameter sets (first axis, as the model arrays) and data rows
    (last axis); each step re-evaluates only the sets that have not converged.

    Returns:
        (deflection, forces at it, log(W / load) left), each of shape (sets, N). A load
        the model cannot carry within the deflection range leaves the deflection at the
        range's end with the mismatch.
    """
    radius = np.asarray(model["radius_m"], dtype=float)
    target = np.log(np.maximum(np.asarray(load_n, dtype=float), 1e-12))
    guess = deflection_guess(model, np.asarray(load_n, dtype=float))
    shape = np.broadcast_shapes(np.shape(guess), np.shape(target), np.shape(slip),
                                *(np.shape(v) for v in model.values()))
    if len(shape) < 2:
        shape = (1,) * (2 - len(shape)) + shape
    n_sets = shape[0]
    guess = np.broadcast_to(guess, shape)
    if start is not None:
        start = np.broadcast_to(np.asarray(start, dtype=float), shape)
        guess = np.where(np.isfinite(start) & (start > 0), start, guess)
    target = np.broadcast_to(target, shape)
    u_lo = np.broadcast_to(np.log(MIN_DEFLECTION_R * radius), shape).copy()
    u_hi = np.broadcast_to(np.log(MAX_DEFLECTION_R * radius), shape).copy()
    u = np.clip(np.log(guess), u_lo, u_hi)
    forces = {k: np.array(v, dtype=float) for k, v in
              steady_forces(model, np.exp(u), slip, spin_rate_rad_s, n_points, slip_angle_rad).items()}
    forces = {k: np.broadcast_to(v, shape).copy() for k, v in forces.items()}
    v = np.log(np.maximum(forces["load"], 1e-300)) - target
    u_prev, v_prev = u.copy(), v.copy()
    first = np.full(shape, LOAD_EXPONENT)
    if slope is not None:
        given = np.broadcast_to(np.asarray(slope, dtype=float), shape)
        first = np.where(np.isfinite(given) & (given > 0.2) & (given < 10.0), given, first)
    end_hi, end_lo = u_hi.copy(), u_lo.copy()
    hi_tried, lo_tried = u >= end_hi, u <= end_lo
    slip_b = np.broadcast_to(slip, shape)
    omega_b = np.broadcast_to(spin_rate_rad_s, shape)
    alpha_b = None if slip_angle_rad is None else np.broadcast_to(slip_angle_rad, shape)
    for _ in range(SOLVE_STEPS):
        u_lo = np.where(v < 0, np.maximum(u_lo, u), u_lo)
        u_hi = np.where(v >= 0, np.minimum(u_hi, u), u_hi)
        settled = ((np.abs(v) < SOLVE_TOL) | (u_hi - u_lo < 1e-12) | ((u >= end_hi) & (v < 0))
                   | ((u <= end_lo) & (v > 0)))
        open_sets = np.flatnonzero(~np.all(settled, axis=1))
        if open_sets.size == 0:
            break
        du = u - u_prev
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = np.where(np.abs(du) > 1e-13, (v - v_prev) / np.where(np.abs(du) > 1e-13, du, 1.0), first)
        secant = np.where(np.isfinite(secant) & (secant > 0.2), np.minimum(secant, 10.0), first)
        u_new = u - v / secant
        # outside the bracket: try the range's end once (a load it cannot carry ends there), else bisect
        u_new = np.where((u_new >= u_hi) & ~hi_tried, u_hi, np.where((u_new <= u_lo) & ~lo_tried, u_lo, u_new))
        outside = ~((u_new > u_lo) & (u_new < u_hi)) & ~((u_new == u_hi) & ~hi_tried) & ~((u_new == u_lo) & ~lo_tried)
        u_new = np.where(outside, 0.5 * (u_lo + u_hi), u_new)
        u_new = np.where(settled, u, u_new)
        u_prev, v_prev = u.copy(), v.copy()
        u[open_sets] = u_new[open_sets]
        sub = _take(model, open_sets, n_sets)
        new = steady_forces(sub, np.exp(u[open_sets]), slip_b[open_sets], omega_b[open_sets], n_points,
                            None if alpha_b is None else alpha_b[open_sets])
        for k in forces:
            forces[k][open_sets] = new[k]
        v[open_sets] = np.log(np.maximum(forces["load"][open_sets], 1e-300)) - target[open_sets]
        hi_tried |= u >= end_hi
        lo_tried |= u <= end_lo
    return np.exp(u), forces, v


def deflection_bounds(radius_m: float) -> tuple[float, float]:
    """The model's deflection range [m]."""
    return MIN_DEFLECTION_R * radius_m, MAX_DEFLECTION_R * radius_m


def relative_spread(values: ArrayLike) -> float:
    """Standard deviation of log(values) over the positive finite entries (nan if fewer than 2)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    return float(np.std(np.log(v))) if v.size >= 2 else math.nan
