"""Vertical loading of the continuum spoke model without rotation (thesis section 3.2.1).

The wheel lowered onto the terrain: the load-deflection curve with stick and slip
resolved, its all-stick and rigid-tyre closed forms, and where along the patch a
vertically loaded spoke slips (the root manifold, eq. 3.45).
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from types import ModuleType
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contact import compliances, effective_stiffness
from .kernel import kernels, locked_steady, resolve_backend, steady_3d
from .kernel.layout import BACKEND_ENV
from .law import SpokeLaw
from .params import TireParams

Array = NDArray[np.float64]


def compiled_passes(lateral: bool = False) -> ModuleType | None:
    """The compiled kernels' module for the planar steady and the pressing passes (``steady_sums``,
    ``pressing_sums``), or with ``lateral`` for the 3-D steady pass (``steady_sums_3d``); None where NumPy
    runs (Numba missing or ``TIRE_TERRAIN_BACKEND=numpy``)."""
    if resolve_backend(os.environ.get(BACKEND_ENV, "auto")) != "numba":
        return None
    return steady_3d() if lateral else kernels()


def compiled_locked_pass() -> ModuleType | None:
    """The compiled locked-wheel steady pass's module (``locked_sums``, planar and 3-D); None where NumPy runs
    (Numba missing or ``TIRE_TERRAIN_BACKEND=numpy``), as :func:`compiled_passes`."""
    if resolve_backend(os.environ.get(BACKEND_ENV, "auto")) != "numba":
        return None
    return locked_steady()


def law_shapes(law: SpokeLaw) -> list[tuple[int, ...]]:
    """The shapes of a law's parameter arrays (they broadcast against the operating points)."""
    return [np.shape(getattr(law, f.name)) for f in dataclasses.fields(law)
            if isinstance(getattr(law, f.name), np.ndarray)]


@dataclass(frozen=True)
class LoadDeflection:
    """Quasi-static vertical loading without rotation, per deflection."""

    deflection_m: Array
    load_n: Array
    slip_share: Array  # share of the contact arc in slip
    net_pull_n: Array  # horizontal force: zero by symmetry, kept as a check


def load_deflection(params: TireParams | Mapping[str, ArrayLike], deflection_m: ArrayLike,
                    n_points: int = 801) -> LoadDeflection:
    """Normal load W(delta) of the continuum when lowered vertically, stick and slip resolved.

    By Lemma 1 and Corollary 2 a spoke's phase does not depend on the lowering
    speed or depth, so its final state is the projection of C = P (its onset
    point) onto the friction bounds at its final penetration. That holds for the
    non-linear terrain spring of the sinkage exponent too (its bounds move away from
    P monotonically with the depth), and the grousers' friction counts. Effects of
    unloading or slip (rut, digging) do not act in a first pressing.

    Runs through the compiled kernel where Numba is there (``TIRE_TERRAIN_BACKEND``, as
    the steady pass), else in NumPy: the same operations, point by point.
    """
    delta = np.asarray(deflection_m, dtype=float)
    compiled = compiled_passes()
    if compiled is not None:
        law = SpokeLaw.build([params], 1.0) if isinstance(params, TireParams) else SpokeLaw.from_arrays(params)
        shape = np.broadcast_shapes(delta.shape, *law_shapes(law))
        delta = np.broadcast_to(delta, shape)
        radius = np.broadcast_to(law.radius, shape)
        if np.any(~(delta > 0.0)) or np.any(delta >= radius):
            raise ValueError(f"deflection_m must be in (0, R): got {np.unique(delta)[:5]}")
        sums = compiled.pressing_sums(law, shape, delta, n_points)
        return LoadDeflection(deflection_m=np.asarray(delta), load_n=sums["load"], slip_share=sums["slip_share"],
                              net_pull_n=sums["pull"])
    if isinstance(params, TireParams):
        law = SpokeLaw.build([params], 1.0)
        shape = delta.shape
    else:
        values = {k: np.asarray(v, dtype=float) for k, v in params.items()}
        shape = np.broadcast_shapes(delta.shape, *(v.shape for v in values.values()))
        law = SpokeLaw.from_arrays({k: np.broadcast_to(v, shape)[..., None] for k, v in values.items()})
    radius = np.broadcast_to(np.asarray(law.radius)[..., 0] if np.ndim(law.radius) else law.radius, shape)
    delta = np.broadcast_to(delta, shape)
    if np.any(~(delta > 0.0)) or np.any(delta >= radius):
        raise ValueError(f"deflection_m must be in (0, R): got {np.unique(delta)[:5]}")
    eta = radius - delta
    phi0 = np.arccos(eta / radius)
    u = np.linspace(-1.0, 1.0, n_points)
    phi = phi0[..., None] * u
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    r = radius[..., None]
    pen = np.maximum(r * cos_phi - eta[..., None], 0.0)
    tip_x = r * sin_phi
    lo, hi = law.bounds(cos_phi, sin_phi, pen, law.mu)
    anchor = np.minimum(np.maximum(tip_x, lo), hi)
    slipping = np.abs(anchor - tip_x) > 1e-12 * r
    res = law.resolve(cos_phi, sin_phi, pen, anchor, pen > 0.0, law.mu)
    w = np.full(n_points, 1.0 / (n_points - 1))
    w[[0, -1]] *= 0.5
    arc = 2.0 * phi0
    return LoadDeflection(deflection_m=np.asarray(delta), load_n=arc * (res.fz @ w),
                          slip_share=slipping.mean(axis=-1), net_pull_n=arc * (res.fx @ w))


def load_deflection_all_stick(params: TireParams, deflection_m: ArrayLike, order: int = 96) -> Array:
    """W = ∫ K22(phi) (R cos phi - eta) dphi over the patch: the all-stick closed form.

    Evaluated with Gauss-Legendre quadrature of ``order`` nodes, exact to
    rounding for these smooth integrands.
    """
    delta = np.asarray(deflection_m, dtype=float)
    radius = params.radius_m
    phi0 = np.arccos((radius - delta) / radius)
    x, wts = np.polynomial.legendre.leggauss(order)
    phi = phi0[..., None] * x
    sw_par, sw_perp, sf_par, sf_perp = compliances(params)
    _, _, k22 = effective_stiffness(np.cos(phi), np.sin(phi), sw_par, sw_perp, sf_par, sf_perp)
    pen = radius * np.cos(phi) - (radius - delta)[..., None]
    return phi0 * ((k22 * pen) @ wts)


def load_deflection_rigid_tyre(k_f_perp: float, radius_m: float, deflection_m: ArrayLike) -> Array:
    """Eq. 3.53 integrated: W = 2 k_f⊥ R (sin phi0 - phi0 cos phi0) for k_w >> k_f."""
    delta = np.asarray(deflection_m, dtype=float)
    phi0 = np.arccos(1.0 - delta / radius_m)
    return 2.0 * k_f_perp * radius_m * (np.sin(phi0) - phi0 * np.cos(phi0))



def slip_band(params: TireParams, phi: ArrayLike) -> NDArray[np.bool_]:
    """Where a vertically loaded spoke slips: |K12(phi)| > mu K22(phi) (root manifold, eq. 3.45)."""
    phi = np.asarray(phi, dtype=float)
    sw_par, sw_perp, sf_par, sf_perp = compliances(params)
    _, k12, k22 = effective_stiffness(np.cos(phi), np.sin(phi), sw_par, sw_perp, sf_par, sf_perp)
    return np.abs(k12) > params.mu * k22


def critical_mu_of_angle(params: TireParams, phi: ArrayLike) -> Array:
    """mu at which a spoke at phi is on the stick/slip boundary in vertical loading: |K12|/K22."""
    phi = np.asarray(phi, dtype=float)
    sw_par, sw_perp, sf_par, sf_perp = compliances(params)
    _, k12, k22 = effective_stiffness(np.cos(phi), np.sin(phi), sw_par, sw_perp, sf_par, sf_perp)
    return np.abs(k12) / k22

