"""The steady pass's integrals along one spoke's path through the patch, in NumPy.

This is the readable reference: the compiled passes (:mod:`.kernel.steady`,
:mod:`.kernel.steady3d`, :mod:`.kernel.locked`) follow it operation by
operation. One loop over the arc from entry (+phi0) to exit (-phi0) serves
rolling and locked rows, planar and 3-D, vectorised over operating points.
:mod:`.steady` closes the sums into forces, moments and powers.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from .law import SpokeLaw
from .locked import locked_anchor, locked_penetration

Array = NDArray[np.float64]


def numpy_sums(law: SpokeLaw, shape: tuple[int, ...], delta: Array, travel: Array, travel_y: Array, omega: Array,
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
