"""The benchmark's per-spoke loop and the vectorised wheel are the same model."""
import numpy as np

from tire_terrain_ros.model import INF, SpokeWheels, TireParams
from tire_terrain_ros.tools.bench import Case, _kinematics, agreement
from tire_terrain_ros.tools.reference_loop import LoopWheels


def run_both(p: TireParams, n: int, steps: int, case: Case) -> float:
    dt = 1e-3
    kin = _kinematics(p, n, steps, case, dt)
    start = kin[0, 4] - case.spin_rate_rad_s * dt
    loop, vec = LoopWheels(p, n), SpokeWheels(p, n)
    loop.reset(0.0, p.radius_m + 0.002, list(start))
    vec.reset(0.0, p.radius_m + 0.002, start)
    worst = 0.0
    for k in range(steps):
        # drop onto the terrain during the first steps: onset interpolation on both sides
        kin_k = kin[k].copy()
        kin_k[1] = np.maximum(kin_k[1], p.radius_m + 0.002 - 0.001 * (k + 1))
        loop.step(dt, [list(kin_k[:, w]) for w in range(n)])
        vec.step(dt, *kin_k)
        worst = max(worst, agreement(loop, vec))
    return worst


def test_loop_matches_vectorised_through_onset_rolling_and_exit():
    p = TireParams(radius_m=0.5, spokes=90, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.4)
    assert run_both(p, 2, 400, Case(deflection_m=0.03, slip=0.2, spin_rate_rad_s=3.0)) < 1e-11


def test_loop_matches_in_the_rigid_limits():
    for p in (TireParams(0.3, 60, INF, INF, 1e5, 3e5, 0.6), TireParams(0.3, 60, 1e5, 3e5, INF, INF, 0.6)):
        assert run_both(p, 1, 300, Case(deflection_m=0.02, slip=-0.3, spin_rate_rad_s=2.0)) < 1e-11
