"""The steady pass's speed per operating point: compiled against NumPy, planar and at slip angles.

A fit or a diagnosis evaluates :func:`~..model.steady.steady_rolling` over a
table of operating points (and perturbed parameter sets for its Jacobian) in
one call; what it pays is the time per point. Both backends run the same call
(``TIRE_TERRAIN_BACKEND``, restored after), each the best of five calls on
the wall clock and in the process's CPU time, after one untimed call that
compiles the kernels or loads them from the disk cache. The planar table is
the 3-D one at zero slip angle (the planar pass); the 3-D table spans slip
angles 1–12 deg; the locked table is the 3-D one with the wheel locked (omega = 0), dragged at
the slip angles at the ground speeds of the table's slips. The CMU yawed table (162 trials
at 15-90 deg, 18 of them locked, at 4 % deflection) mixes locked and rolling rows: its
rolling rows run through the compiled rolling pass, its locked ones through the compiled
locked pass; its "locked" row times those 18 alone. Printed by ``tire-terrain bench`` and
``bench --lateral``.
"""
from __future__ import annotations

import math
import os
import time
from typing import Callable

import numpy as np

from ..model.kernel import available
from ..model.kernel.layout import BACKEND_ENV
from ..model.params import TireParams
from ..model.steady import SteadyRolling, steady_rolling, steady_state
from .data.errors import DataError
from .lateral.cmu import load_yawed_trials

#: The table: deflections [share of R] x slip ratios x slip angles [deg]: 4 x 6 x 5 = 120 points.
DEFLECTION_SHARES = (0.02, 0.04, 0.06, 0.1)
SLIPS = (-0.3, -0.1, 0.0, 0.05, 0.15, 0.4)
SLIP_ANGLES_DEG = (1.0, 3.0, 5.0, 8.0, 12.0)
SPIN_RATE_RAD_S = 2.0
#: Deflection of the CMU yawed table's rows [share of R].
YAWED_DEFLECTION_SHARE = 0.04


def _on_backend(backend: str, compute: Callable[[], SteadyRolling]) -> SteadyRolling:
    old = os.environ.get(BACKEND_ENV)
    os.environ[BACKEND_ENV] = backend
    try:
        return compute()
    finally:
        if old is None:
            os.environ.pop(BACKEND_ENV, None)
        else:
            os.environ[BACKEND_ENV] = old


def _best(backend: str, compute: Callable[[], SteadyRolling], repeats: int) -> tuple[float, float, SteadyRolling]:
    """Best wall and CPU time of ``compute()`` [s] on ``backend`` over ``repeats`` calls (one untimed first)."""
    result = _on_backend(backend, compute)
    wall = cpu = math.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        _on_backend(backend, compute)
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu, result


def steady_figures(params: TireParams, n_points: int = 401, repeats: int = 5) -> dict[str, float]:
    """µs per operating point of the planar and the 3-D steady pass, compiled and NumPy, their ratios, and the
    largest difference between the backends' side forces and aligning moments [share of the largest load
    (times R)]. Without Numba only the NumPy figures (the compiled ones are nan)."""
    delta = np.array(DEFLECTION_SHARES)[:, None] * params.radius_m
    slip = np.array(SLIPS)
    alpha = np.radians(np.array(SLIP_ANGLES_DEG))[:, None, None]
    count = delta.size * slip.size * alpha.size
    runs = {"planar": lambda: steady_rolling(params, delta[None], slip, SPIN_RATE_RAD_S, n_points,
                                             slip_angle_rad=np.zeros(alpha.shape)),
            "3d": lambda: steady_rolling(params, delta, slip, SPIN_RATE_RAD_S, n_points, slip_angle_rad=alpha),
            "locked": lambda: steady_rolling(params, delta, -np.inf, SPIN_RATE_RAD_S * (1.0 - slip), n_points,
                                             slip_angle_rad=alpha)}
    out: dict[str, float] = {"points": float(count), "n_points": float(n_points)}
    counts = {"planar": count, "3d": count, "locked": count}
    try:
        trials = load_yawed_trials()
    except DataError:
        trials = None
    if trials is not None:
        cmu = params.replace(radius_m=trials.radius_m)
        yawed_delta = np.full(trials.vx_m_s.shape, YAWED_DEFLECTION_SHARE * trials.radius_m)
        locked = trials.spin_rate_rad_s == 0.0
        for name, rows in (("yawed", np.ones(locked.shape, dtype=bool)), ("yawed_locked", locked)):
            runs[name] = (lambda rows=rows: steady_state(cmu, yawed_delta[rows], trials.spin_rate_rad_s[rows],
                                                         trials.vx_m_s[rows], trials.vy_m_s[rows], n_points))
            counts[name] = int(rows.sum())
        out["yawed_points"], out["yawed_locked_points"] = float(locked.size), float(locked.sum())
    for name, compute in runs.items():
        count = counts[name]
        wall, cpu, ref = _best("numpy", compute, repeats)
        out[f"{name}_numpy_us"], out[f"{name}_numpy_cpu_us"] = wall / count * 1e6, cpu / count * 1e6
        if available():
            wall_k, cpu_k, fast = _best("numba", compute, repeats)
            load = float(np.abs(ref.load_n).max())
            out[f"{name}_kernel_diff"] = max(
                float(np.abs(fast.side_force_n - ref.side_force_n).max()) / load,
                float(np.abs(fast.aligning_moment_nm - ref.aligning_moment_nm).max()) / (load * params.radius_m),
                float(np.abs(fast.net_pull_n - ref.net_pull_n).max()) / load,
                float(np.abs(fast.load_n - ref.load_n).max()) / load)
        else:
            wall_k = cpu_k = math.nan
            out[f"{name}_kernel_diff"] = math.nan
        out[f"{name}_kernel_us"], out[f"{name}_kernel_cpu_us"] = wall_k / count * 1e6, cpu_k / count * 1e6
        out[f"{name}_numpy_over_kernel"] = wall / wall_k
        out[f"{name}_numpy_over_kernel_cpu"] = cpu / cpu_k
    return out


def format_figures(f: dict[str, float]) -> str:
    """The figures as a small table, one row per pass."""
    head = (f"{'steady pass':>11} {'kernel us/pt':>12} {'(CPU)':>7} {'NumPy us/pt':>11} {'(CPU)':>7} "
            f"{'NumPy/k':>7} {'(CPU)':>7} {'diff':>8}")
    lines = [f"steady pass per operating point: {int(f['points'])} points (deflection x slip x slip angle "
             f"{SLIP_ANGLES_DEG[0]:g}-{SLIP_ANGLES_DEG[-1]:g} deg; planar: the same at 0 deg), {int(f['n_points'])} "
             f"grid points along the arc, omega = {SPIN_RATE_RAD_S} rad/s; best call, wall clock (CPU time); diff: "
             f"largest kernel - NumPy difference of load, pull, side force, aligning moment, of the largest load",
             head, "-" * len(head)]
    passes = [("planar", "planar"), ("3d", "3-D"), ("locked", "locked")]
    lines[0] += "; locked: the 3-D table with the wheel locked, dragged at the ground speeds of its slips"
    if "yawed_points" in f:
        passes += [("yawed", "CMU yawed"), ("yawed_locked", "its locked")]
        lines[0] += (f"; CMU yawed: the {int(f['yawed_points'])} trials at {YAWED_DEFLECTION_SHARE:.0%} deflection, "
                     f"{int(f['yawed_locked_points'])} of them locked (each kind through its compiled pass), and "
                     f"those locked rows alone")
    for name, label in passes:
        lines.append(f"{label:>11} {f[f'{name}_kernel_us']:>12.2f} {f[f'{name}_kernel_cpu_us']:>7.2f} "
                     f"{f[f'{name}_numpy_us']:>11.1f} {f[f'{name}_numpy_cpu_us']:>7.1f} "
                     f"{f[f'{name}_numpy_over_kernel']:>7.1f} {f[f'{name}_numpy_over_kernel_cpu']:>7.1f} "
                     f"{f[f'{name}_kernel_diff']:>8.1e}")
    return "\n".join(lines)
