"""``tire-terrain bench``: speed of the spoke model step, compiled kernel against NumPy and a per-spoke loop.

Prints, in one run: microseconds per step for N wheels x M spokes in steady
rolling with the compiled kernel (:mod:`~..model.kernel`), the NumPy reference
and the plain Python loop of :mod:`.reference_loop` (checked to give the same
forces); their ratios; the 3-D step at a slip angle against the planar step,
each implementation against itself (issue 11's target: within 1.5x); the
kernels' compile time, cold (an empty cache folder) and from the disk cache,
each in a fresh process; and the steady pass's time per operating point,
planar and at slip angles, compiled and NumPy (:mod:`.bench_steady`).

The machine may be shared: each figure is the best of several blocks, on the wall
clock and in the process's CPU time (which leaves out waiting for a core); the
load average is printed at the start and the end.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..model.kernel import available
from ..model.params import TireParams
from ..model.wheel import SpokeWheels
from .bench_steady import format_figures, steady_figures
from .bench_timing import Case, rolling_kinematics, time_block
from .reference_loop import LoopWheels

STEP_RATE_HZ = 1000.0
#: Targets of the compiled step (benchmark figures, not tests).
TARGETS = {"4x360_us": 25.0, "4x360_vs_loop": 30.0, "16x1440_us": 200.0}


def _blocks(wheels: SpokeWheels, kin: np.ndarray, first: int, block: int, rounds: int, dt: float
            ) -> tuple[float, float]:
    """Best-block wall and CPU time of one step [s] over ``rounds`` blocks from step ``first``."""
    wall = cpu = math.inf
    for r in range(rounds):
        w, c = time_block(wheels, kin, first + r * block, block, dt)
        wall, cpu = min(wall, w), min(cpu, c)
    return wall, cpu


def time_steps(params: TireParams, n_wheels: int, case: Case, backend: str, slip_angle_deg: float = 0.0,
               warmup: int = 1000, block: int = 300, rounds: int = 4) -> tuple[float, float, SpokeWheels]:
    """Best-block wall and CPU time of one step [s] in steady rolling, after ``warmup`` steps into it.

    The warm-up runs on the compiled kernel where it can (planar), then the state moves to the wheels
    under test, so a slow backend is timed without a slow warm-up.
    """
    dt = 1.0 / STEP_RATE_HZ
    kin = rolling_kinematics(params, n_wheels, warmup + block * rounds, case, dt, math.radians(slip_angle_deg))
    start_spin = kin[0, 4] - case.spin_rate_rad_s * dt
    lead = SpokeWheels(params, n_wheels, backend="auto" if not slip_angle_deg else backend)
    lead.reset(0.0, params.radius_m - case.deflection_m, start_spin)
    for k in range(warmup):
        lead.step(dt, *kin[k])
    wheels = SpokeWheels(params, n_wheels, backend=backend)
    wheels.restore(lead.snapshot())
    wall, cpu = _blocks(wheels, kin, warmup, block, rounds, dt)
    return wall, cpu, wheels


def time_reference(params: TireParams, n_wheels: int, case: Case, steps: int = 5) -> tuple[float, float]:
    """Mean wall time of one loop step [s], and the largest force difference against
    the compiled model over the same steps from the same reset [relative]."""
    dt = 1.0 / STEP_RATE_HZ
    kin = rolling_kinematics(params, n_wheels, steps, case, dt)
    start_spin = kin[0, 4] - case.spin_rate_rad_s * dt
    loop = LoopWheels(params, n_wheels)
    vec = SpokeWheels(params, n_wheels)
    worst = 0.0
    elapsed = 0.0
    loop.reset(0.0, params.radius_m - case.deflection_m, list(start_spin))
    vec.reset(0.0, params.radius_m - case.deflection_m, start_spin)
    for k in range(steps):
        rows = [list(kin[k][:, w]) for w in range(n_wheels)]
        t0 = time.perf_counter()
        loop.step(dt, rows)
        elapsed += time.perf_counter() - t0
        vec.step(dt, *kin[k])
        worst = max(worst, agreement(loop, vec))
    return elapsed / steps, worst


ENERGIES = ("work_in_j", "stored_energy_j", "slip_dissipation_j", "exit_loss_j", "damping_dissipation_j")


def agreement(loop: LoopWheels, vec: SpokeWheels) -> float:
    """Largest relative difference of forces, torque and energies; inf if any phase differs."""
    if not np.array_equal(np.array(loop.phase), vec.phase):
        return float("inf")
    scale = max(1.0, float(np.max(np.abs(vec.force_z_n))))
    energy = max(1e-9, float(np.max(np.abs(vec.work_in_j))))
    return max(float(np.max(np.abs(np.array(loop.force_x_n) - vec.force_x_n))) / scale,
               float(np.max(np.abs(np.array(loop.force_z_n) - vec.force_z_n))) / scale,
               float(np.max(np.abs(np.array(loop.torque_y_nm) - vec.torque_y_nm))) / (scale * vec.params[0].radius_m),
               *(float(np.max(np.abs(np.array(getattr(loop, e)) - getattr(vec, e)))) / energy for e in ENERGIES))


_COMPILE_PROBE = ("import time; t = time.perf_counter(); "
                  "from tire_terrain_ros.model.kernel import compile_kernels; c = compile_kernels(); "
                  "print(c, time.perf_counter() - t)")


def compile_times() -> dict[str, float]:
    """Kernel compile time [s] in fresh processes: cold (an empty NUMBA_CACHE_DIR) and from that cache;
    each also with the import of Numba and the package (``*_with_import_s``)."""
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="tire-terrain-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for name in ("cold", "cached"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True,
                                 check=True)
            compile_s, total_s = (float(v) for v in res.stdout.split()[-2:])
            out[f"{name}_s"], out[f"{name}_with_import_s"] = compile_s, total_s
    return out


def run(params: TireParams, wheels: tuple[int, ...] = (1, 4, 16), spokes: tuple[int, ...] = (90, 360, 1440),
        case: Case = Case(), reference_steps: int = 5) -> list[dict[str, float]]:
    """The benchmark table: one row per (N, M)."""
    rows = []
    compiled = "numba" if available() else "numpy"
    for m in spokes:
        p = params.replace(spokes=m)
        for n in wheels:
            kernel_s, kernel_cpu, _ = time_steps(p, n, case, compiled)
            numpy_s, numpy_cpu, _ = time_steps(p, n, case, "numpy", rounds=3, block=150)
            lateral_s, lateral_cpu, _ = time_steps(p, n, case, compiled, case.slip_angle_deg)
            lateral_np_s, lateral_np_cpu, _ = time_steps(p, n, case, "numpy", case.slip_angle_deg, warmup=300,
                                                         rounds=3, block=150)
            ref_s, diff = time_reference(p, n, case, steps=reference_steps)
            rows.append({"wheels": n, "spokes": m, "kernel_us": kernel_s * 1e6, "kernel_cpu_us": kernel_cpu * 1e6,
                         "numpy_us": numpy_s * 1e6, "numpy_cpu_us": numpy_cpu * 1e6, "loop_us": ref_s * 1e6,
                         "numpy_over_kernel": numpy_s / kernel_s, "loop_over_kernel": ref_s / kernel_s,
                         "loop_over_numpy": ref_s / numpy_s, "lateral_us": lateral_s * 1e6,
                         "lateral_cpu_us": lateral_cpu * 1e6, "lateral_over_planar": lateral_s / kernel_s,
                         "lateral_over_planar_cpu": lateral_cpu / kernel_cpu,
                         "lateral_numpy_us": lateral_np_s * 1e6, "lateral_numpy_cpu_us": lateral_np_cpu * 1e6,
                         "lateral_over_planar_numpy": lateral_np_s / numpy_s,
                         "lateral_over_planar_numpy_cpu": lateral_np_cpu / numpy_cpu,
                         "real_time_factor_1khz": (1.0 / STEP_RATE_HZ) / kernel_s,
                         "max_rel_force_diff_vs_loop": diff})
    return rows


def format_table(rows: list[dict[str, float]], compile_s: dict[str, float] | None, load: tuple[float, float],
                 case: Case) -> str:
    head = (f"{'N':>3} {'M':>5} {'kernel us':>9} {'(CPU)':>7} {'NumPy us':>9} {'(CPU)':>7} {'loop us':>9} "
            f"{'NumPy/k':>7} {'loop/k':>7} {'loop/NumPy':>10} {'3-D k us':>8} {'(CPU)':>7} {'3-D/2-D':>7} "
            f"{'3-D NumPy':>9} {'3-D/2-D':>7} {'diff/loop':>9}")
    lines = [f"steady rolling: delta = {case.deflection_m} m, s = {case.slip}, omega = {case.spin_rate_rad_s} rad/s; "
             f"3-D at alpha = {case.slip_angle_deg} deg; best block, wall clock (CPU time), 3-D/2-D ratios in CPU "
             f"time; load average {load[0]:.2f} at start, {load[1]:.2f} at end", head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['wheels']:>3d} {r['spokes']:>5d} {r['kernel_us']:>9.1f} {r['kernel_cpu_us']:>7.1f} "
                     f"{r['numpy_us']:>9.1f} {r['numpy_cpu_us']:>7.1f} {r['loop_us']:>9.0f} "
                     f"{r['numpy_over_kernel']:>7.1f} {r['loop_over_kernel']:>7.0f} {r['loop_over_numpy']:>10.1f} "
                     f"{r['lateral_us']:>8.1f} {r['lateral_cpu_us']:>7.1f} {r['lateral_over_planar_cpu']:>7.2f} "
                     f"{r['lateral_numpy_us']:>9.1f} {r['lateral_over_planar_numpy_cpu']:>7.2f} "
                     f"{r['max_rel_force_diff_vs_loop']:>9.1e}")
    if compile_s is not None:
        lines.append(f"kernel compile: cold {compile_s['cold_s']:.2f} s, from the disk cache {compile_s['cached_s']:.2f} s "
                     f"(with importing Numba and the package: {compile_s['cold_with_import_s']:.2f} s, "
                     f"{compile_s['cached_with_import_s']:.2f} s)")
    by = {(r["wheels"], r["spokes"]): r for r in rows}
    if (4, 360) in by and (16, 1440) in by:
        a, b = by[(4, 360)], by[(16, 1440)]
        lines.append(f"targets: 4x360 {a['kernel_us']:.1f} us (CPU {a['kernel_cpu_us']:.1f}) <= "
                     f"{TARGETS['4x360_us']:g} us, {a['loop_over_kernel']:.0f}x the loop >= {TARGETS['4x360_vs_loop']:g}x; "
                     f"16x1440 {b['kernel_us']:.1f} us (CPU {b['kernel_cpu_us']:.1f}) <= {TARGETS['16x1440_us']:g} us; "
                     f"3-D/2-D {a['lateral_over_planar_cpu']:.2f} and {b['lateral_over_planar_cpu']:.2f} <= 1.5")
    return "\n".join(lines)


def main(params: TireParams, as_json: bool = False, compile_time: bool = True, **kwargs: object) -> int:
    load0 = os.getloadavg()[0]
    compile_s = compile_times() if compile_time and available() else None
    rows = run(params, **kwargs)  # type: ignore[arg-type]
    steady = steady_figures(params)
    load1 = os.getloadavg()[0]
    case = kwargs.get("case", Case())
    if as_json:
        print(json.dumps({"load_average": [load0, load1], "compile": compile_s, "rows": rows, "steady_pass": steady},
                         indent=2))
    else:
        print(format_table(rows, compile_s, (load0, load1), case))  # type: ignore[arg-type]
        print(format_figures(steady))
    return 0
