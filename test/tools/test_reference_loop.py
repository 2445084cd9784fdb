"""The benchmark's per-spoke loop, written from MODEL.md, and the vectorised wheel are the same model."""
import numpy as np
import pytest

from tire_terrain_ros.model import INF, SpokeWheels, TireParams
from tire_terrain_ros.model import law as law_module
from tire_terrain_ros.tools.bench import Case, agreement
from tire_terrain_ros.tools.bench_timing import rolling_kinematics
from tire_terrain_ros.tools.reference_loop import LoopWheels


def run_both(p: TireParams, n: int, steps: int, case: Case) -> float:
    dt = 1e-3
    kin = rolling_kinematics(p, n, steps, case, dt)
    start = kin[0, 4] - case.spin_rate_rad_s * dt
    loop, vec = LoopWheels(p, n), SpokeWheels(p, n)
    loop.reset(0.0, p.radius_m + 0.002, list(start))
    vec.reset(0.0, p.radius_m + 0.002, start)
    worst = 0.0
    for k in range(steps):
        # drop onto the terrain during the first steps: onset interpolation on both sides
        kin_k = kin[k].copy()
        kin_k[1] = np.maximum(kin_k[1], p.radius_m + 0.002 - 0.001 * (k + 1))
        kin_k[3] = np.where(kin_k[1] > p.radius_m - case.deflection_m, -1.0, 0.0)
        loop.step(dt, [list(kin_k[:, w]) for w in range(n)])
        vec.step(dt, *kin_k)
        worst = max(worst, agreement(loop, vec))
    return worst


def test_loop_matches_vectorised_through_onset_rolling_and_exit():
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.4)
    assert run_both(p, 2, 400, Case(deflection_m=0.03, slip=0.2, spin_rate_rad_s=3.0)) < 1e-11


def test_loop_matches_with_damping():
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.4,
                   c1=300.0, c2=500.0)
    assert run_both(p, 2, 400, Case(deflection_m=0.03, slip=-0.2, spin_rate_rad_s=3.0)) < 1e-11


def test_loop_matches_in_the_rigid_limits():
    for p in (TireParams(0.3, 60, INF, INF, 1e5, 3e5, 0.6), TireParams(0.3, 60, 1e5, 3e5, INF, INF, 0.6)):
        assert run_both(p, 1, 300, Case(deflection_m=0.02, slip=-0.3, spin_rate_rad_s=2.0)) < 1e-11


def test_loop_matches_where_a_is_negative():
    """MODEL.md's example: only backward slip where a < 0, and exit may keep energy."""
    p = TireParams(radius_m=1.0, spokes=120, k_w_par=1.0, k_w_perp=10.0, k_f_par=100.0, k_f_perp=100.0, mu=0.8)
    assert run_both(p, 1, 300, Case(deflection_m=0.1, slip=0.1, spin_rate_rad_s=1.0)) < 1e-11


def test_a_torque_through_the_anchor_instead_of_the_junction_disagrees(monkeypatch):
    """The loop builds T itself: a wheel torque of the spoke forces through C, not T, is caught."""
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.4)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")  # the NumPy law is the one patched
    monkeypatch.setattr(law_module.SpokeLaw, "torque",
                        lambda self, fx, fz, anchor, anchor_z, z=None: -(anchor - self.sf_par * fx) * fz
                        + (anchor_z - self.sf_perp * fz) * fx + self.sf_perp * fz * fx - self.sf_par * fx * fz)
    assert run_both(p, 1, 100, Case(deflection_m=0.03, slip=0.2, spin_rate_rad_s=3.0)) > 1e-4


def test_the_loop_refuses_effects():
    with pytest.raises(ValueError, match="effects"):
        LoopWheels(TireParams(0.3, 60, 1e5, 3e5, 1e5, 3e5, 0.6, effects={"plastic_ratio": 0.2}), 1)
