"""``tire-terrain bench --lateral``: the 3-D step against the planar step, same N and M.

Two wheel sets roll at the same deflection, slip ratio and spin rate, one
straight ahead (zero lateral velocity: the planar step) and one at a slip angle
(every spoke in contact resolved on the friction disc). Their steps are timed
in alternating blocks and the best block of each is kept, so a busy machine
slows both alike. Both run on the NumPy step (``tire-terrain bench`` sets the
compiled 3-D step against the compiled planar step); the load average is
printed with the table. Each block is timed
on the wall clock and in the process's CPU time (which leaves out the time the
process waits for a core on a loaded machine). The steady pass's time per
operating point, planar and at slip angles, compiled and NumPy, follows the
table (:mod:`.bench_steady`).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from ..model.params import TireParams
from ..model.wheel import SpokeWheels
from .bench_steady import format_figures, steady_figures
from .bench_timing import Case, rolling_kinematics, time_block

STEP_RATE_HZ = 1000.0
#: The target: the 3-D step within this factor of the planar step.
TARGET_RATIO = 1.5


#: The operating point (the 3-D step's slip angle included): the benchmarks' one case.
LateralCase = Case


def kinematics(params: TireParams, n_wheels: int, steps: int, case: Case, slip_angle_rad: float,
               dt: float) -> np.ndarray:
    """(steps, 8, N) end-of-step kinematics (rows as ``KINEMATIC_FIELDS``), wheels phase-shifted."""
    return rolling_kinematics(params, n_wheels, steps, case, dt, slip_angle_rad, lateral_rows=True)


def compare(params: TireParams, n_wheels: int, case: LateralCase = LateralCase(), warmup: int = 800,
            block: int = 200, rounds: int = 5, backend: str = "numpy") -> dict[str, float]:
    """Best-block µs per step of the planar and the 3-D wheel sets, their ratio and the disc's iterations."""
    dt = 1.0 / STEP_RATE_HZ
    total = warmup + block * rounds
    runs = {}
    for name, alpha in (("planar", 0.0), ("lateral", math.radians(case.slip_angle_deg))):
        kin = kinematics(params, n_wheels, total, case, alpha, dt)
        wheels = SpokeWheels(params, n_wheels, backend=backend)
        wheels.reset(0.0, params.radius_m - case.deflection_m, kin[0, 4] - case.spin_rate_rad_s * dt)
        for k in range(warmup):
            wheels.step(dt, *kin[k])
        runs[name] = (wheels, kin)
    best = {name: math.inf for name in runs}
    cpu = {name: math.inf for name in runs}
    iterations = 0
    for r in range(rounds):
        start = warmup + r * block
        for name, (wheels, kin) in runs.items():
            wall, used = time_block(wheels, kin, start, block, dt)
            best[name], cpu[name] = min(best[name], wall), min(cpu[name], used)
            if name == "lateral":
                iterations = max(iterations, wheels.disc_iterations_last)
    lateral = runs["lateral"][0]
    return {"wheels": n_wheels, "spokes": params.spokes, "planar_us": best["planar"] * 1e6,
            "lateral_us": best["lateral"] * 1e6, "ratio": best["lateral"] / best["planar"],
            "planar_cpu_us": cpu["planar"] * 1e6, "lateral_cpu_us": cpu["lateral"] * 1e6,
            "cpu_ratio": cpu["lateral"] / cpu["planar"],
            "newton_iterations": iterations, "side_force_n": float(lateral.force_y_n[0]),
            "load_n": float(lateral.force_z_n[0])}


def run(params: TireParams, wheels: tuple[int, ...] = (1, 4, 16), spokes: tuple[int, ...] = (90, 360, 1440),
        case: LateralCase = LateralCase()) -> list[dict[str, float]]:
    """The table: one row per (N, M)."""
    return [compare(params.replace(spokes=m), n, case) for m in spokes for n in wheels]


def format_table(rows: list[dict[str, float]], case: LateralCase, load: tuple[float, float]) -> str:
    head = (f"{'wheels':>6} {'spokes':>6} {'planar us':>10} {'3-D us':>8} {'ratio':>6} {'CPU planar':>11} "
            f"{'CPU 3-D':>8} {'ratio':>6} {'Newton':>7} {'Fy/W':>6}")
    lines = [f"3-D step vs planar step: delta = {case.deflection_m} m, s = {case.slip}, "
             f"omega = {case.spin_rate_rad_s} rad/s, alpha = {case.slip_angle_deg} deg (target ratio <= "
             f"{TARGET_RATIO}); load average {load[0]:.2f} at start, {load[1]:.2f} at end", head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['wheels']:>6d} {r['spokes']:>6d} {r['planar_us']:>10.1f} {r['lateral_us']:>8.1f} "
                     f"{r['ratio']:>6.2f} {r['planar_cpu_us']:>11.1f} {r['lateral_cpu_us']:>8.1f} {r['cpu_ratio']:>6.2f} "
                     f"{r['newton_iterations']:>7d} {r['side_force_n'] / r['load_n']:>6.3f}")
    return "\n".join(lines)


def main(params: TireParams, as_json: bool = False, case: LateralCase = LateralCase(), **kwargs: object) -> int:
    load0 = os.getloadavg()[0]
    rows = run(params, case=case, **kwargs)  # type: ignore[arg-type]
    steady = steady_figures(params)
    load1 = os.getloadavg()[0]
    if as_json:
        print(json.dumps({"case": case.__dict__, "load_average": [load0, load1], "rows": rows,
                          "steady_pass": steady}, indent=2))
    else:
        print(format_table(rows, case, (load0, load1)))
        print(format_figures(steady))
    return 0
