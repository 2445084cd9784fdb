"""The locked wheel in steady state: every spoke in full slide against the drag (thesis section 3.2).

A locked wheel (omega = 0) dragged along a unit direction holds each spoke in contact at
its friction bound against the drag, so a spoke's state follows from its angle and its
penetration alone; the slip-sinkage effects under it follow the wheel's travel since it
locked, the path its spokes' tips have made over the soil. Used by the steady pass (:mod:`.steady`) for the locked rows and by the identification's
vectorised locked pass.

A spoke whose sliding slope along the drag is not positive, K11 + mu d_x K12 <= 0 (MODEL.md's
a <= 0 for a forward drag, eq. 3.26: a tyre much softer circumferentially than radially, or
spokes beyond 45 deg of a tyre softer radially), has no forward-slip bound: dragging its anchor
back raises its normal force faster than its tangential one, so it sticks, and its stretch grows
with the travel. Dragged for good, its stretch and its force are unbounded: the anchor is at
-inf, the load +inf, the net pull -inf, and the torque +inf (:meth:`.law.SpokeLaw.torque`), the
limits of a wheel dragged ever further (a test holds the time-stepped wheel to them). Out of
contact it holds no stretch (C = P). An oblique drag's spoke slides along x at the friction
mu |d_x|, so it has the same gap where K11 + mu d_x K12 <= 0 and the same limits, which makes the
result continuous in the drag angle at d_y -> 0; in 3-D its stretch can also grow along the
friction disc's edge where a full slide exists (:func:`oblique_lock`), and the time-stepped wheel
does grow there. Such a spoke's lateral force and overturning and aligning moments are given their
straight-drag values, 0: its lateral stretch grows with the travel too, so dragged for good the
side force is -sign(d_y) inf for any d_y != 0 (a limit that does not commute with d_y -> 0), which
the pass does not take; the side force it reports is that of the spokes that slide.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .law import SpokeLaw

Array = NDArray[np.float64]

def locked_penetration(law: SpokeLaw, geo: Array, travel_m: Array) -> Array:
    """Penetration a locked wheel's spoke sees after ``travel_m`` of forward travel since it locked.

    It does not unload (no rut), and its tip has moved over the soil by the whole travel,
    which is the path the slip-sinkage effects dig by (Janosi's shear displacement j, as
    for a rolling spoke): j = T, whether the spoke slides or sticks.
    """
    return np.maximum(geo - law.dug(np.broadcast_to(travel_m, np.shape(geo))), 0.0)



def locked_anchor(law: SpokeLaw, cos_phi: Array, sin_phi: Array, pen: Array, mu: Array | float, drag_x: Array,
                   drag_y: Array) -> tuple[Array, Array]:
    """Anchor (x, y) of a spoke in full slide against the unit drag direction: F_t = -mu F_z (drag_x, drag_y).

    From F_x = K12 pi - K11 dx = -mu d_x (K22 pi - K12 dx): dx = pi (K12 + mu d_x K22) / (K11 + mu d_x K12),
    the planar forward-slip bound for d = (1, 0) and the backward one for d = (-1, 0) (-inf, +inf where that
    bound does not exist and the spoke is in contact: its stick stretch is unbounded); then
    F_y = -mu F_z d_y = c_y / s_lat. With the
    non-linear terrain spring (resolved in the plane first, :mod:`.law`), the planar bound at the
    friction mu |d_x| and the lateral force the disc leaves.
    """
    straight = np.broadcast_to(np.asarray(drag_y) == 0.0, np.broadcast_shapes(np.shape(pen), np.shape(drag_y)))
    if straight.all():
        return _straight_anchor(law, cos_phi, sin_phi, pen, mu, drag_x)
    anchor, lateral = _oblique_anchor(law, cos_phi, sin_phi, pen, mu, drag_x, drag_y)
    if not straight.any():
        return anchor, lateral
    # row by row: a straight row's value is the one it has in a batch of straight rows
    bound, _ = _straight_anchor(law, cos_phi, sin_phi, pen, mu, drag_x)
    return np.where(straight, bound, anchor), np.where(straight, 0.0, lateral)


def _straight_anchor(law: SpokeLaw, cos_phi: Array, sin_phi: Array, pen: Array, mu: Array | float,
                     drag_x: Array | float) -> tuple[Array, Array]:
    """The planar slip bound against the drag's part along x at friction ``mu``: forward for d_x >= 0, backward
    for d_x < 0 (a straight drag's at the full mu, an oblique one's at mu |d_x|)."""
    lo, hi = law.bounds(cos_phi, sin_phi, pen, mu)
    bound = np.where(np.asarray(drag_x) >= 0.0, lo, hi)
    if not law.nonlinear:  # a spoke without that slip bound: unbounded stick in contact, none outside
        bound = np.where(np.isinf(bound) & ~(pen > 0.0), law.radius * sin_phi, bound)
    return bound, np.zeros(np.shape(bound))


def _oblique_anchor(law: SpokeLaw, cos_phi: Array, sin_phi: Array, pen: Array, mu: Array | float, drag_x: Array,
                    drag_y: Array) -> tuple[Array, Array]:
    """The anchor and the lateral offset for a drag with a lateral part (d_y != 0).

    F_x = -mu d_x F_z is the planar edge at the friction mu |d_x| (the linear law's
    dx = pi (K12 + mu d_x K22) / (K11 + mu d_x K12) is ``law.bounds`` at mu |d_x|, to the bit), so a spoke
    whose slope K11 + mu d_x K12 is not positive has no full slide (there F_z = pi det K / slope <= 0) and
    sticks without bound, as on the straight drag: its anchor is at -+inf, and its lateral offset is
    left at 0 (the pass gives it the planar limits, :mod:`.locked`). So does a linear spoke whose stretch can
    grow along the friction cone's edge (:func:`oblique_lock`), which has a finite full slide that the drag
    does not reach.
    """
    share = mu * np.abs(drag_x)
    anchor, _ = _straight_anchor(law, cos_phi, sin_phi, pen, share, drag_x)
    if law.nonlinear:
        normal = law.resolve(cos_phi, sin_phi, pen, anchor, np.ones(np.shape(anchor), dtype=bool), share).fz
    else:
        k11, k12, k22, _ = law.stiffness(cos_phi, sin_phi)
        ahead = np.asarray(drag_x) >= 0.0
        anchor = np.where(oblique_lock(k11, k12, mu, drag_x, drag_y, law.s_lat) & (pen > 0.0),
                          np.where(ahead, -np.inf, np.inf), anchor)
        stuck = np.isinf(anchor)
        normal = np.where(stuck, 0.0, k22 * pen - k12 * (law.radius * sin_phi - np.where(stuck, 0.0, anchor)))
    return anchor, -mu * normal * drag_y * law.s_lat


def oblique_lock(k11: Array, k12: Array, mu: Array | float, drag_x: Array, drag_y: Array,
                 s_lat: Array | float) -> NDArray[np.bool_]:
    """Whether a linear spoke dragged along (d_x, d_y) sticks without bound in 3-D, slope or not.

    Its stretch e can grow as t w with the force -(K11 w_x, w_y / s_lat, K12 w_x) on the disc's edge when
    -mu sign(d_x) K12 > K11, at w_y / w_x = r = s_lat sqrt(mu² K12² - K11²); the hub's drag v d minus the
    anchor's slip, lambda times the force's tangential part, is that growth where
    |d_y / d_x| (1 + lambda K11) / (1 + lambda / s_lat) = r for some lambda >= 0 (lambda = 0: pure stick),
    i.e. where r |d_x| >= |d_y| min(1, K11 s_lat). That holds wherever K11 + mu d_x K12 <= 0, and on more
    spokes: MODEL.md's self-locking tyre at delta = 0.1 R dragged 0.62 rad off straight has a full slide
    at mu |d_x| on every spoke, yet the time-stepped wheel's load grows with the travel (tested).
    """
    sign = np.where(np.asarray(drag_x) >= 0.0, 1.0, -1.0)
    edge = mu * mu * k12 * k12 - k11 * k11
    with np.errstate(invalid="ignore"):
        ratio = s_lat * np.sqrt(np.maximum(edge, 0.0))
    return (-mu * sign * k12 > k11) & (ratio * np.abs(drag_x) >= np.abs(drag_y) * np.minimum(1.0, k11 * s_lat))
