"""The steady pass of a locked wheel dragged straight ahead, vectorised over the contact arc.

A locked wheel's spokes do not share a history: each slides in full against the
drag, at the forward-slip bound of its own penetration, and the dig under it
follows its own slip travel since the wheel locked. So the pass along the arc,
which :func:`..model.steady_rolling` runs point by point (a Python loop of NumPy
calls whose cost does not depend on how many rows it holds), is one set of array
operations over (rows, arc points). The operations and their order are those of
the point-by-point pass, so the forces are the same to rounding; a test holds
the two together for every effect. Only the planar drag (slip angle 0) is here:
with a slip angle the wheel goes through ``steady_rolling``. Where the compiled
locked pass runs (Numba, :func:`~...model.loading.compiled_locked_pass`), the
steady pass's own locked rows are faster still, and :func:`locked_forces` returns
theirs.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...model.law import SpokeLaw
from ...model.loading import compiled_locked_pass
from ...model.locked import locked_anchor, locked_penetration
from ...model.soil import wedge_direction, wedge_resistance
from ...model.steady import steady_rolling

Array = NDArray[np.float64]


def locked_forces(model: Mapping[str, ArrayLike], deflection_m: ArrayLike, spin_rate_rad_s: ArrayLike,
                  n_points: int, locked_travel_m: ArrayLike = np.inf) -> dict[str, Array]:
    """Load, net pull, torque and gross thrust [N, N, N m, N] of a locked wheel dragged straight ahead.

    ``spin_rate_rad_s`` is read as ground speed / R (the locked wheel's convention of the steady pass);
    ``locked_travel_m`` is its travel since it locked (inf: dragged for good). Arrays broadcast as the
    model arrays and the deflection (rows on the last axis). With the compiled locked pass, its forces
    (the same to 1e-12 of the load); else these arrays.
    """
    if compiled_locked_pass() is not None:
        r = steady_rolling(model, deflection_m, -np.inf, spin_rate_rad_s, n_points=n_points,
                           locked_travel_m=locked_travel_m)
        return {"load": r.load_n, "fx": r.net_pull_n, "ty": r.torque_y_nm, "gross_thrust": r.gross_thrust_n}
    delta = np.asarray(deflection_m, dtype=float)
    omega = np.asarray(spin_rate_rad_s, dtype=float)
    travel_m = np.asarray(locked_travel_m, dtype=float)
    values = {k: np.asarray(v, dtype=float) for k, v in model.items()}
    shape = np.broadcast_shapes(delta.shape, omega.shape, travel_m.shape, *(v.shape for v in values.values()))
    law = SpokeLaw.from_arrays({k: v[..., None] if v.ndim else v for k, v in values.items()})  # arc on a new axis
    radius = np.broadcast_to(values["radius_m"], shape)[..., None]
    delta = np.broadcast_to(delta, shape)[..., None]
    omega = np.broadcast_to(omega, shape)[..., None]
    travel_m = np.broadcast_to(travel_m, shape)[..., None]
    if np.any(~(delta > 0.0)) or np.any(delta >= radius):
        raise ValueError(f"deflection_m must be in (0, R): got {np.unique(delta)[:5]}")
    if np.any(~(travel_m >= 0.0)):
        raise ValueError(f"locked_travel_m must be >= 0 (inf allowed): got {np.unique(travel_m)[:5]}")
    n = int(n_points)
    eta = radius - delta
    phi0 = np.arccos(eta / radius)
    dphi = 2.0 * phi0 / (n - 1)
    j = np.arange(n)
    weights = np.full(n, 1.0)
    weights[[0, -1]] = 0.5
    phi = phi0 * (1.0 - 2.0 * j / (n - 1))
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    geo = np.maximum(radius * cos_phi - eta, 0.0)
    geo[..., -1] = 0.0
    tip_speed = radius * omega  # every spoke slides at the ground speed
    pen = geo
    if law.history:
        pen = locked_penetration(law, geo, travel_m)
        inside = pen > 0.0
        inside[..., 0] = True
    else:  # in contact from entry until the first point (after entry) without penetration
        entry = np.ones(pen.shape[:-1] + (1,), dtype=bool)
        held = np.logical_and.accumulate(np.concatenate([entry, pen[..., 1:-1] > 0.0], axis=-1), axis=-1)
        inside = np.concatenate([entry, held], axis=-1)
    # the soil under a locked spoke has been slid over since the patch's front edge passed it
    shear_j = law.soil_shear(np.inf, phi, eta, 1.0, 0.0) if law.shear else None
    mu = law.friction(shear_j, tip_speed if law.rate else None)
    anchor, _ = locked_anchor(law, cos_phi, sin_phi, pen, mu, 1.0, 0.0)
    with np.errstate(invalid="ignore"):  # an unbounded stick's slip, -inf - -inf, is not used
        res = law.resolve(cos_phi, sin_phi, pen, anchor, inside, mu)
    fx, fz = res.fx, res.fz
    anchor_z = pen - radius * cos_phi if law.history else -eta
    tau = law.torque(fx, fz, res.anchor, anchor_z, res.z)
    sinkage = np.zeros(shape)
    if law.wedge:
        sinkage = np.max(np.where(inside, geo - pen + law.compression(res), 0.0), axis=-1)
        sinkage = np.maximum(sinkage, 0.0)
    if law.damped:
        fdx = -law.c1 * tip_speed * inside
        fx = fx + fdx
        tau = tau - radius * (cos_phi * fdx)
    w = weights * dphi
    load, pull, torque = (np.sum(w * np.broadcast_to(a, w.shape), axis=-1) for a in (fz, fx, tau))
    radius, delta, omega = radius[..., 0], delta[..., 0], omega[..., 0]
    speed = radius * omega
    bulldozing = np.broadcast_to(np.asarray(law.bulldozing_n_m2), shape + (1,))[..., 0]
    push = bulldozing * delta * delta * np.sign(speed)
    if law.wedge:
        scalar = lambda a: np.broadcast_to(np.asarray(a), shape + (1,))[..., 0]  # noqa: E731
        push = push + wedge_resistance(sinkage, radius, scalar(law.mu_soil), scalar(law.soil_wedge_weight_n_m3),
                                       scalar(law.soil_wedge_cohesion_n_m2)) * wedge_direction(speed)
    pull = pull - push
    return {"load": load, "fx": pull, "ty": torque, "gross_thrust": -torque / radius}

