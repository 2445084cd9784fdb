"""Glue between :class:`~..wheel.SpokeWheels` and the compiled step.

:class:`CompiledStep` packs a wheel set's law into the kernel's coefficient table
once per parameter change and runs a step in two compiled calls (the checks and
substep plan, then the step) on the wheels' own state blocks. Every array handed
to the kernels is C-contiguous with a fixed dtype, so the kernels compiled (or
loaded) by :func:`warm` are the ones every step uses: nothing compiles inside a step.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from ..law import SpokeLaw
from ..wheel import SpokeWheels

from .layout import FREE, LEDGER, NOT_FINITE, SPOKE_STATE
from .law import COEFFICIENTS, FLAGS, NCOEF, NSCRATCH, OPTS, RESULT, plan_step
from .steady import OUTPUTS as STEADY_OUTPUTS
from .steady import PRESSING_OUTPUTS, pressing_pass, steady_pass
from .step import step_wheels

__all__ = ["NUMBA_VERSION", "CompiledStep", "pressing_sums", "steady_sums", "warm"]

NUMBA_VERSION: str = numba.__version__

Array = NDArray[np.float64]
#: The window's arrays handed to the wheels after a step: indices, (fx, fz, fy), (spring fx, fz, z, anchor z).
WindowViews = tuple[NDArray[np.intp], tuple[Array, Array, Array | None], tuple[Array, Array, Array | None, Array]]


def coefficient_table(law: SpokeLaw, n_wheels: int) -> np.ndarray:
    """(N, NCOEF) per-wheel coefficients of a ``SpokeLaw`` (floats or (N, 1) columns)."""
    table = np.empty((n_wheels, NCOEF))
    for k, name in enumerate(COEFFICIENTS):
        table[:, k] = np.broadcast_to(np.asarray(getattr(law, name), dtype=float).reshape(-1), (n_wheels,))
    return table


def point_coefficients(law: SpokeLaw, shape: tuple[int, ...]) -> np.ndarray:
    """(P, NCOEF) coefficients of a ``SpokeLaw`` at each of the P operating points of ``shape`` (its arrays
    broadcast to it): the steady passes' layout."""
    coef = np.empty((int(np.prod(shape)), NCOEF))
    for k, name in enumerate(COEFFICIENTS):
        coef[:, k] = np.broadcast_to(np.asarray(getattr(law, name), dtype=float), shape).reshape(-1)
    return coef


def warm_coefficients() -> np.ndarray:
    """(1, NCOEF) coefficients of a plain wheel, for compiling the kernels: every divisor and scale set to 1."""
    coef = np.zeros((1, NCOEF))
    for name in ("radius", "a1", "a2", "sw_par", "mu_cap", "sinkage_exponent", "rate_friction_ref_m_s",
                 "excavation_scale_m", "s_lat"):
        coef[0, COEFFICIENTS.index(name)] = 1.0
    return coef


def law_flags(law: SpokeLaw) -> np.ndarray:
    """The law's batch-level switches, in :data:`~.planar.FLAGS` order (int64, 0/1)."""
    values = {"nonlinear": law.nonlinear, "history": law.history, "terrain": law.history, "shear": law.shear,
              "rate": law.rate, "damped": law.damped, "bulldozes": law.bulldozes, "wedge": law.wedge,
              "side_pushes": law.side_pushes, "isotropic": law.isotropic}
    return np.array([bool(values[name]) for name in FLAGS], dtype=np.int64)


def trig_table(spokes: int) -> np.ndarray:
    """(2, M) cos and sin of the spokes' base angles 2 pi i / M."""
    base = np.arange(spokes) * (2.0 * math.pi / spokes)
    return np.ascontiguousarray(np.stack([np.cos(base), np.sin(base)]))


class CompiledStep:
    """The compiled step of one :class:`~..wheel.SpokeWheels` (its law packed once)."""

    def __init__(self, n_wheels: int, spokes: int) -> None:
        self._law: SpokeLaw | None = None
        self._coef = np.empty((n_wheels, NCOEF))
        self._flags = np.zeros(len(FLAGS), dtype=np.int64)
        self._trig = trig_table(spokes)  # replaced by the wheels' own table on the first step
        self._opts = np.zeros(len(OPTS))
        self._result = np.zeros(len(RESULT), dtype=np.int64)
        self._scratch = np.empty((NSCRATCH, spokes))
        self._idx = np.zeros((n_wheels, spokes), dtype=np.intp)
        self._win = np.zeros((7, n_wheels, spokes))
        self._views: dict[tuple[int, bool, bool], WindowViews] = {}

    def __call__(self, wheels: SpokeWheels, values: np.ndarray, dt: float, cap: int) -> int:
        """One step of ``wheels`` to the kinematics ``values`` ((6 or 8, N) or (6 or 8, 1), rows as
        ``KINEMATIC_FIELDS``; six rows: no lateral motion).

        Returns the outcome: STEPPED or FREE (done), NOT_FINITE (nothing changed: the caller's
        NumPy path raises the error).
        """
        law = wheels.law
        if law is not self._law:  # new parameters: repack
            self._trig = wheels._base_trig  # the reference's table: the same spoke angles, to the bit
            self._coef = coefficient_table(law, wheels.n_wheels)
            self._flags = law_flags(law)
            self._law = law
        opts, result = self._opts, self._result
        sub = wheels.substepping
        opts[0] = dt
        opts[1] = 1e-12 * wheels._radius_max
        opts[2] = sub.max_angle_rad
        opts[3] = sub.max_travel_fraction * wheels._radius_min
        opts[4] = cap
        opts[5] = 1.0 if wheels._any_contact else 0.0
        opts[6] = 1.0 if (wheels._lateral or wheels.always_3d) else 0.0
        start = wheels._kin
        new = np.empty_like(start)
        half = plan_step(self._coef, opts, self._trig, start, values, new, result)
        code = int(result[0])
        if code == NOT_FINITE:
            return code
        wheels.time_s += dt
        wheels.disc_iterations_last = 0
        if code == FREE:
            wheels._kin = new
            wheels.substeps_last = 0
            wheels.substeps_capped = False
            wheels.damping_power_w[:] = 0.0
            wheels.bulldozing_power_w[:] = 0.0
            return code
        n_sub = int(result[1])
        lateral = bool(result[3])
        wheels.substeps_last = n_sub
        wheels.substeps_capped = bool(result[2])
        contact, deflected = step_wheels(self._coef, self._flags, opts, start, new, n_sub, half, lateral,
                                         wheels.phase, wheels._state, wheels._ledger, self._trig, self._scratch,
                                         self._idx, self._win, result)
        m = wheels.n_spokes
        width = m if 2 * half + 1 >= m else 2 * half + 1
        key = (width, law.nonlinear, lateral)
        views = self._views.get(key)
        if views is None:  # the window's arrays as views of the buffers (snapshots copy them)
            w = self._win[:, :, :width]
            views = self._views[key] = (self._idx[:, :width], (w[0], w[1], w[6] if lateral else None),
                                        (w[2], w[3], w[4] if law.nonlinear else None, w[5]))
        wheels._win_idx, wheels._win_force, wheels._win_spring = views
        wheels._any_contact = bool(contact)
        if lateral:
            wheels._lateral = bool(deflected)
            wheels.disc_iterations_last = int(result[4])
        wheels._kin = new
        return code


def steady_sums(law: SpokeLaw, shape: tuple[int, ...], delta: np.ndarray, travel: np.ndarray, omega: np.ndarray,
                n_points: int) -> dict[str, np.ndarray]:
    """The compiled planar rolling pass at every operating point of ``shape``: the integrals the
    caller's closing forms need, by name (:data:`~.steady.OUTPUTS`), each of ``shape``."""
    size = int(np.prod(shape))
    coef = point_coefficients(law, shape)
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).reshape(-1) for a in (delta, travel, omega)]
    out = np.empty((len(STEADY_OUTPUTS), size))
    steady_pass(coef, law_flags(law), *flat, int(n_points), out)
    return {name: out[k].reshape(shape) for k, name in enumerate(STEADY_OUTPUTS)}


def pressing_sums(law: SpokeLaw, shape: tuple[int, ...], delta: np.ndarray, n_points: int) -> dict[str, np.ndarray]:
    """The compiled vertical loading at every deflection of ``shape`` (``law``'s arrays broadcast to it):
    load, horizontal force and slip share by name (:data:`~.steady.PRESSING_OUTPUTS`), each of ``shape``."""
    size = int(np.prod(shape))
    coef = point_coefficients(law, shape)
    out = np.empty((len(PRESSING_OUTPUTS), size))
    pressing_pass(coef, law_flags(law), np.ascontiguousarray(np.broadcast_to(delta, shape), dtype=float).reshape(-1),
                  int(n_points), out)
    return {name: out[k].reshape(shape) for k, name in enumerate(PRESSING_OUTPUTS)}


def warm() -> None:
    """Compile (or load from the cache) the kernels with the types every step passes."""
    n, m = 1, 12
    coef = warm_coefficients()
    opts = np.array([1e-3, 1e-12, 0.004, 0.004, 10.0, 1.0, 0.0])
    start = np.zeros((8, n))
    start[1] = 0.9
    trig = trig_table(m)
    new = np.empty_like(start)
    result = np.zeros(len(RESULT), dtype=np.int64)
    for values in (start[:6].copy(), start[:6, :1].copy(), start.copy(), start[:, :1].copy()):
        half = plan_step(coef, opts, trig, start, values, new, result)
    steady_pass(coef, np.zeros(len(FLAGS), dtype=np.int64), np.array([0.1]), np.array([0.9]), np.array([1.0]), 5,
                np.empty((len(STEADY_OUTPUTS), 1)))
    pressing_pass(coef, np.zeros(len(FLAGS), dtype=np.int64), np.array([0.1]), 5, np.empty((len(PRESSING_OUTPUTS), 1)))
    for lateral in (False, True):
        step_wheels(coef, np.zeros(len(FLAGS), dtype=np.int64), opts, start, new, 1, max(half, 1), lateral,
                    np.zeros((n, m), dtype=np.uint8), np.zeros((len(SPOKE_STATE), n, m)), np.zeros((len(LEDGER), n)),
                    trig, np.empty((NSCRATCH, m)), np.zeros((n, m), dtype=np.intp), np.zeros((7, n, m)), result)
