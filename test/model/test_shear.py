"""Janosi-Hanamoto shear build-up: which shear displacement j mobilises the friction (Wong's two forms).

A rigid tyre on a terrain whose tangential spring is much stiffer than its normal one holds every spoke in
contact at its friction limit, so the net pull is a quadrature of mu (1 - exp(-j/K)) times the spoke load
k_f⊥ (R cos phi - eta), with j in closed form: the rim point's horizontal path since entry for a driven
wheel, the path of the soil under it since the patch's front edge passed (Wong's skid form) for a braked
or locked one, j = R (sin phi0 - sin phi) for a locked wheel (Janosi's j = x of a skidding track).
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from tire_terrain_ros.model import INF, SpokeWheels, TireParams, steady_rolling
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.soil import soil_shear_path
from tire_terrain_ros.model.steady import param_arrays
from tire_terrain_ros.tools.ident.locked import locked_forces

from .helpers import lower

R = 0.058
K_N = 4.4e3  # N/m per rad, the rover's sand
K_SHEAR = 0.02  # shear length [m]: about a third of the patch
MU = 0.6
DELTA = 0.008


def wheel(k_f_par: float = 1e3 * K_N, spokes: int = 360) -> TireParams:
    return TireParams(radius_m=R, spokes=spokes, k_w_par=INF, k_w_perp=INF, k_f_par=k_f_par, k_f_perp=K_N, mu=MU,
                      effects=Effects(shear_length_m=K_SHEAR))


def pull_by_quadrature(path) -> tuple[float, float]:
    """(load, |net pull|) of spokes at the friction limit mu (1 - exp(-j/K)), j = path(phi)."""
    eta = R - DELTA
    phi0 = math.acos(eta / R)
    load = quad(lambda p: K_N * (R * math.cos(p) - eta), -phi0, phi0)[0]
    pull = quad(lambda p: MU * -math.expm1(-path(p, phi0) / K_SHEAR) * K_N * (R * math.cos(p) - eta), -phi0, phi0,
                limit=200)[0]
    return load, pull


def element_path(slip: float):
    """The soil's horizontal path under the rim of a braked wheel, R int cos psi (1 - cos psi / (1 - s)) dpsi."""
    return lambda p, phi0: R * quad(lambda q: math.cos(q) * (1.0 - math.cos(q) / (1.0 - slip)), p, phi0)[0]


def rim_path(slip: float):
    """A driven rim point's horizontal path over the ground since entry, R int (cos psi - (1 - s)) dpsi."""
    return lambda p, phi0: R * quad(lambda q: math.cos(q) - (1.0 - slip), p, phi0)[0]


def test_the_soil_path_is_the_integral_of_the_slip_over_the_element_and_inf_without_travel():
    phi0 = math.acos(1.0 - DELTA / R)
    for vx, rim in ((1.0, 0.0), (1.0, 0.6), (1.0, 1.0), (1.0, 2.5), (-1.0, -2.5), (-1.0, 0.0)):
        k = rim / vx
        for phi in (0.9 * phi0, 0.2 * phi0, -0.7 * phi0):
            a = math.copysign(1.0, vx) * phi
            roots = [r for r in ([math.acos(1.0 / k), -math.acos(1.0 / k)] if k > 1.0 else []) if a < r < phi0]
            ref = R * quad(lambda q: math.cos(q) * abs(1.0 - k * math.cos(q)), a, phi0, points=roots or None)[0]
            assert soil_shear_path(R, phi, R - DELTA, vx, rim) == pytest.approx(ref, rel=1e-12, abs=1e-15)
    across = soil_shear_path(R, 0.0, R - DELTA, 1.0, 0.0, 0.5)
    assert across == pytest.approx(R * math.sin(phi0) * math.hypot(1.0, 0.5), rel=1e-12)
    assert soil_shear_path(R, 0.0, R - DELTA, 0.0, 1.0) == math.inf  # spinning in place: the rim's path alone


def test_a_locked_wheels_friction_builds_up_over_the_soil_behind_the_patch_front():
    """Locked and dragged: j = R (sin phi0 - sin phi), not the tip's endless path (full mu: 40 % more pull here)."""
    load, pull = pull_by_quadrature(lambda p, phi0: R * (math.sin(phi0) - math.sin(p)))
    assert pull < 0.85 * MU * load  # the build-up matters at this shear length
    steady = steady_rolling(wheel(), DELTA, -np.inf, 1.0, n_points=801)
    assert float(steady.load_n) == pytest.approx(load, rel=1e-5)
    assert float(steady.net_pull_n) == pytest.approx(-pull, rel=1e-5)
    fast = locked_forces(param_arrays(wheel()) | {"effects.shear_length_m": K_SHEAR}, DELTA, 1.0, 801)
    assert float(fast["fx"]) == pytest.approx(-pull, rel=1e-5)
    # the time-stepped wheel, lowered and dragged locked over several patch lengths
    w = SpokeWheels(wheel(k_f_par=50.0 * K_N, spokes=720), 1)
    lower(w, DELTA)
    x, speed, dt = 0.0, 0.01, 0.005
    for _ in range(2000):
        x += speed * dt
        w.step(dt, x, R - DELTA, speed, 0.0, 0.0, 0.0)
    assert float(w.force_z_n[0]) == pytest.approx(load, rel=0.01)
    assert float(w.force_x_n[0]) == pytest.approx(-pull, rel=0.02)


@pytest.mark.parametrize("slip", [-0.3, -1.0])
def test_a_braked_wheels_friction_builds_up_over_the_soils_path_wongs_skid_form(slip):
    load, pull = pull_by_quadrature(element_path(slip))
    steady = steady_rolling(wheel(), DELTA, slip, 1.0, n_points=801)
    assert float(steady.load_n) == pytest.approx(load, rel=1e-5)
    assert float(steady.net_pull_n) == pytest.approx(-pull, rel=1e-3)


@pytest.mark.parametrize("slip", [0.3, 0.7])
def test_a_driven_wheels_friction_builds_up_over_the_rim_points_path_wongs_driving_form(slip):
    # every tip moves back over the ground (1 - s < cos phi0), so every spoke pulls forward at its limit
    load, pull = pull_by_quadrature(rim_path(slip))
    steady = steady_rolling(wheel(), DELTA, slip, 1.0, n_points=3201)  # the path is summed: error ~ 1/n
    assert float(steady.net_pull_n) == pytest.approx(pull, rel=2e-3)
