"""Slip sinkage digs by the path of a spoke's tip over the soil (Janosi's shear displacement)."""
import math

import numpy as np
import pytest

from tire_terrain_ros.model import TireParams, steady_rolling
from tire_terrain_ros.model.effects import Effects

R = 0.058
# rigid tyre, a friction limit no spoke reaches: every spoke sticks through the patch
STICKY = TireParams(radius_m=R, spokes=360, k_w_par=math.inf, k_w_perp=math.inf, k_f_par=250.0, k_f_perp=2700.0,
                    mu=50.0)


def tip_path(phi: np.ndarray, phi0: float, travel: float) -> np.ndarray:
    """j(phi) = R int_phi^phi0 |travel - cos psi| dpsi: the tip's path over the soil since entry (Wong-Reece)."""
    psi = np.linspace(phi0, -phi0, 20001)
    step = R * np.abs(travel - np.cos(0.5 * (psi[1:] + psi[:-1]))) * (psi[0] - psi[1])
    path = np.concatenate([[0.0], np.cumsum(step)])
    return np.interp(-phi, -psi, path)


@pytest.mark.parametrize("slip", [-2.3, -0.25, 0.23, 0.9])
def test_a_sticking_spoke_digs_by_its_tips_path(slip):
    """With every spoke in stick the anchor never slides, yet the rim moves over the soil: the unbounded slip
    sinkage c j lowers the surface under each spoke by c times its tip's path, so a rigid wheel carries
    int k_f_perp max(R cos phi - eta - c j(phi), 0) dphi (its normal force is k_f_perp times the penetration)."""
    c, delta = 0.05, 0.012
    p = STICKY.replace(effects=Effects(slip_sinkage=c))
    r = steady_rolling(p, delta, slip, 1.0, n_points=4001)
    assert float(r.stick_share) > 0.99  # (the last points, where the dig lifts the spoke off, end its contact)
    eta = R - delta
    phi0 = math.acos(eta / R)
    phi = np.linspace(phi0, -phi0, 20001)
    pen = np.maximum(R * np.cos(phi) - eta - c * tip_path(phi, phi0, 1.0 - slip), 0.0)
    expected = float(np.sum(0.5 * (pen[1:] + pen[:-1])) * (phi[0] - phi[1])) * STICKY.k_f_perp
    undug = float(steady_rolling(STICKY, delta, slip, 1.0, n_points=4001).load_n)
    assert expected < 0.97 * undug  # the dig matters at this slip
    assert float(r.load_n) == pytest.approx(expected, rel=2e-3)


def test_the_dig_grows_with_the_slip_both_ways():
    """Under an imposed load the excavated wheel sinks deeper the more it slips, driven or braked."""
    p = STICKY.replace(mu=2.0, effects=Effects(excavation_depth_m=0.03, excavation_scale_m=0.1))
    grid = np.linspace(0.004, 0.05, 461)

    def sinkage(slip: float) -> float:
        loads = steady_rolling(p, grid, slip, 1.0, n_points=201).load_n
        return float(np.interp(20.0, loads, grid))

    braking = [sinkage(s) for s in (0.0, -0.25, -1.0, -2.3)]
    driving = [sinkage(s) for s in (0.0, 0.23, 0.5, 0.9)]
    assert np.all(np.diff(braking) > 0.0) and np.all(np.diff(driving) > 0.0)
