"""What the step benchmarks share: the steady-rolling operating point, its kinematics, and a timed block.

Each timed figure is the best of several blocks of steps, on the wall clock and
in the process's CPU time (which leaves out the time the process waits for a
core on a shared machine).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..model.params import TireParams
from ..model.wheel import SpokeWheels


@dataclass(frozen=True)
class Case:
    """One benchmark operating point: steady rolling at slip ratio s and deflection delta [m], spin rate
    omega [rad/s], and the slip angle alpha [deg] of the 3-D step."""

    deflection_m: float = 0.05
    slip: float = 0.1
    spin_rate_rad_s: float = 2.0
    slip_angle_deg: float = 5.0


def rolling_kinematics(params: TireParams, n_wheels: int, steps: int, case: Case, dt: float,
                       slip_angle_rad: float = 0.0, lateral_rows: bool = False) -> np.ndarray:
    """(steps, 6, N) end-of-step hub kinematics of steady rolling (rows as ``KINEMATIC_FIELDS``), wheels
    phase-shifted in spin; (steps, 8, N) with the lateral position and velocity appended, for a slip angle
    (alpha = atan2(-v_y, v_x)) or when ``lateral_rows``."""
    r = params.radius_m
    speed = r * case.spin_rate_rad_s * (1.0 - case.slip)
    t = dt * np.arange(1, steps + 1)[:, None]
    shift = np.arange(n_wheels)[None, :] * 0.37  # wheels at different spin angles
    ones = np.ones((steps, n_wheels))
    rows = [speed * t * ones, (r - case.deflection_m) * ones, speed * ones, 0.0 * ones,
            case.spin_rate_rad_s * t + shift, case.spin_rate_rad_s * ones]
    if slip_angle_rad or lateral_rows:
        vy = -speed * math.tan(slip_angle_rad)
        rows += [vy * t * ones, vy * ones]
    return np.stack(rows, axis=1)


def time_block(wheels: SpokeWheels, kin: np.ndarray, first: int, block: int, dt: float) -> tuple[float, float]:
    """Wall and CPU time of one step [s], averaged over the ``block`` steps of ``kin`` from ``first``."""
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(first, first + block):
        wheels.step(dt, *kin[k])
    return (time.perf_counter() - t0) / block, (time.process_time() - c0) / block
