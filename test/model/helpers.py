"""Shared builders for the model tests."""
from __future__ import annotations

import subprocess
import sys

import numpy as np

from tire_terrain_ros.model import SpokeWheels, TireParams

from ..conftest import REPO_ROOT


def run_without_numba(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where ``import numba`` raises ImportError (text output captured)."""
    return subprocess.run([sys.executable, "-c", "import sys\nsys.modules['numba'] = None\n" + code],
                          capture_output=True, text=True, cwd=REPO_ROOT, check=True,
                          env={"PYTHONPATH": str(REPO_ROOT), "PATH": "/usr/bin:/bin"})


def tractor(**changes: float) -> TireParams:
    """A compliant-on-compliant tractor-like tyre (k_w∥ < k_w⊥, k_f∥ < k_f⊥)."""
    base = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    return base.replace(**changes)


def negative_a() -> TireParams:
    """MODEL.md's example where a < 0 for phi between ~12.5 deg and the patch edge."""
    return TireParams(radius_m=1.0, spokes=720, k_w_par=1.0, k_w_perp=10.0, k_f_par=100.0, k_f_perp=100.0, mu=0.8)


def roll(wheels: SpokeWheels, deflection_m: float, slip: float, spin_rate: float, duration_s: float, dt: float,
         callback=None) -> None:
    """Drive steady rolling from the wheels' current kinematics for ``duration_s``."""
    r = wheels.params[0].radius_m
    speed = r * spin_rate * (1.0 - slip)
    kin = wheels.kinematics
    x, spin = kin[0].copy(), kin[4].copy()
    for _ in range(int(round(duration_s / dt))):
        x = x + speed * dt
        spin = spin + spin_rate * dt
        before = wheels.snapshot() if callback else None
        wheels.step(dt, x, r - deflection_m, speed, 0.0, spin, spin_rate)
        if callback:
            callback(before, wheels)


def lower(wheels: SpokeWheels, deflection_m: float, steps: int = 20) -> None:
    """Lower the wheels vertically without rotation from just above the surface."""
    r = wheels.params[0].radius_m
    for h in np.linspace(r + 1e-3, r - deflection_m, steps):
        wheels.step(0.01, 0.0, h, 0.0, -0.1, 0.0, 0.0)
