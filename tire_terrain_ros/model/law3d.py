"""The contact law in three dimensions: a lateral spring along the axle and the friction disc.

Given the anchors' lateral position, a spoke of the linear law is resolved on the friction
disc |F_t| <= mu F_z of :mod:`.disc` (Coulomb's direction); one of the non-linear terrain
spring is resolved in the wheel plane first and its lateral spring keeps the friction left.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .disc import disc_return
from .resolved import Resolved

Array = NDArray[np.float64]


class LateralLaw(Protocol):
    """The coefficients of :class:`~.law.SpokeLaw` the lateral resolve reads."""

    s_lat: Array | float  # lateral series compliance s_w_lat + s_f_lat
    mu_cap: Array | float

    @property
    def isotropic(self) -> bool: ...


def resolve_disc(law: LateralLaw, held: Array, pen: Array, anchor: Array, anchor_y: Array, contact: NDArray[np.bool_],
                 mu: Array | float, k11: Array, k12: Array, k12_pen: Array, k22_pen: Array, s22: Array,
                 out: Array | None, out_fy: Array | None, held_energy: bool = True) -> Resolved:
    """The 3-D law: trial force with C held, stick inside the disc |F_t| <= mu F_z, else slide."""
    fx = k12_pen - k11 * held
    fz = k22_pen - k12 * held
    fy = anchor_y / law.s_lat
    if out is None:
        out = np.empty((4,) + np.shape(held))
    if out_fy is None:
        out_fy = np.empty(np.shape(held))
    if held_energy:
        np.multiply((fz * pen - fx * held + fy * anchor_y) * 0.5, contact, out=out[2, ...])
    fx, fy, fz, dcx, dcy, iterations = disc_return(fx, fy, fz, 1.0 / k11, law.s_lat, k12, mu, pen / s22,
                                                   contact, law.isotropic)
    np.multiply(fx, contact, out=out[0, ...])
    np.multiply(fz, contact, out=out[1, ...])
    np.multiply(fy, contact, out=out_fy)
    fx, fz, fy = out[0, ...], out[1, ...], out_fy
    new_x, new_y = anchor + dcx, anchor_y + dcy
    np.multiply(fz * pen - fx * (held - dcx) + fy * new_y, 0.5, out=out[3, ...])
    return Resolved(anchor=new_x, slip=dcx, fx=fx, fz=fz, e_held=out[2, ...], e_new=out[3, ...],
                    anchor_y=new_y, slip_y=dcy, fy=fy, iterations=iterations)


def lateral_within(law: LateralLaw, res: Resolved, anchor_y: Array, contact: NDArray[np.bool_], mu: Array | float,
                   out_fy: Array | None) -> Resolved:
    """The lateral spring on top of an in-plane resolve: it keeps at most sqrt((mu F_z)² - F_x²)."""
    trial = anchor_y / law.s_lat
    room = np.sqrt(np.maximum((np.minimum(mu, law.mu_cap) * res.fz) ** 2 - res.fx * res.fx, 0.0))
    fy = np.clip(trial, -room, room) * contact
    if out_fy is not None:
        out_fy[...] = fy
        fy = out_fy
    new_y = np.where(contact, fy * law.s_lat, anchor_y)
    half = 0.5 * law.s_lat
    res.e_held[...] = res.e_held + half * trial * trial * contact
    res.e_new[...] = res.e_new + half * fy * fy
    res.anchor_y, res.slip_y, res.fy = new_y, new_y - anchor_y, fy
    return res
