"""Contact mechanics: K_eff closed form, rigid limits, the a/b sign cases of the return map."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import INF, effective_stiffness
from tire_terrain_ros.model.contact import slip_bounds

PHI = np.linspace(-1.4, 1.4, 29)


def closed_form(kwp, kwr, kfp, kfr, phi):
    """MODEL.md's D / K11 / K12 / K22, written out independently."""
    c, s = np.cos(phi), np.sin(phi)
    d = kfr * kfp + kfr * (kwp * c**2 + kwr * s**2) + kfp * (kwp * s**2 + kwr * c**2) + kwp * kwr
    k11 = kfp * (kfr * (kwp * c**2 + kwr * s**2) + kwp * kwr) / d
    k12 = kfr * kfp * (kwp - kwr) * np.sin(2 * phi) / (2 * d)
    k22 = kfr * (kfp * (kwp * s**2 + kwr * c**2) + kwp * kwr) / d
    return k11, k12, k22


def keff(kwp, kwr, kfp, kfr, phi=PHI):
    return effective_stiffness(np.cos(phi), np.sin(phi), 1 / kwp, 1 / kwr, 1 / kfp, 1 / kfr)


stiffness = st.floats(1e2, 1e8)


@settings(deadline=None)
@given(stiffness, stiffness, stiffness, stiffness)
def test_series_stiffness_matches_the_closed_form(kwp, kwr, kfp, kfr):
    for got, want in zip(keff(kwp, kwr, kfp, kfr), closed_form(kwp, kwr, kfp, kfr, PHI)):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * max(kwp, kwr, kfp, kfr))


def test_rigid_tyre_gives_terrain_stiffness_exactly():
    k11, k12, k22 = keff(INF, INF, 3e5, 7e5)
    # exact up to the rounding of 1/(1/k): one unit in the last place
    np.testing.assert_allclose(k11, 3e5, rtol=4e-16)
    assert np.all(k12 == 0.0)
    np.testing.assert_allclose(k22, 7e5, rtol=4e-16)
    assert np.all(np.isfinite(k11 + k12 + k22))


def test_rigid_terrain_gives_rotated_tyre_stiffness_exactly():
    kwp, kwr = 2e5, 5e5
    k11, k12, k22 = keff(kwp, kwr, INF, INF)
    c, s = np.cos(PHI), np.sin(PHI)
    # K_w = k_w∥ t1 t1ᵀ + k_w⊥ t2 t2ᵀ with t1 = (-c, -s), t2 = (s, -c)
    np.testing.assert_allclose(k11, kwp * c**2 + kwr * s**2, rtol=1e-14)
    np.testing.assert_allclose(k12, (kwp - kwr) * c * s, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(k22, kwp * s**2 + kwr * c**2, rtol=1e-14)


@pytest.mark.parametrize("big", [1e9, 1e12])
def test_large_finite_stiffness_converges_to_the_rigid_limit(big):
    for got, rigid in zip(keff(big, big, 3e5, 7e5), keff(INF, INF, 3e5, 7e5)):
        np.testing.assert_allclose(got, rigid, rtol=10 * 7e5 / big, atol=1e-3)


def _ab(kwp, kwr, kfr, mu, phi):
    """MODEL.md eqs. 3.16-3.17."""
    common = 2 * kwp * kwr + kfr * (kwp + kwr)
    a = common + kfr * (kwp - kwr) * (np.cos(2 * phi) + mu * np.sin(2 * phi))
    b = common + kfr * (kwp - kwr) * (np.cos(2 * phi) - mu * np.sin(2 * phi))
    return a, b


def test_slopes_of_beta_have_the_signs_of_a_and_b():
    kwp, kwr, kfp, kfr, mu = 1.0, 10.0, 100.0, 100.0, 0.8
    k11, k12, _ = keff(kwp, kwr, kfp, kfr)
    a, b = _ab(kwp, kwr, kfr, mu, PHI)
    assert np.all(np.sign(k11 + mu * k12) == np.sign(a))
    assert np.all(np.sign(k11 - mu * k12) == np.sign(b))


def test_negative_a_example_of_model_md():
    """a < 0 from about 12.5 deg to the patch edge at delta = 0.1 R; the set is then a half-line."""
    kwp, kwr, kfp, kfr, mu = 1.0, 10.0, 100.0, 100.0, 0.8
    phi0 = math.acos(0.9)
    phi = np.linspace(0.0, phi0, 2001)
    a, b = _ab(kwp, kwr, kfr, mu, phi)
    first = phi[np.argmax(a < 0)]
    assert math.degrees(first) == pytest.approx(12.5, abs=0.5)
    assert np.all(a[phi > first + 1e-3] < 0) and np.all(b > 0)
    k11, k12, k22 = keff(kwp, kwr, kfp, kfr, phi)
    pen = np.cos(phi) - 0.9
    lo, hi = slip_bounds(k11, k12, k22, mu, np.sin(phi), pen)
    neg = a < 0
    assert np.all(np.isneginf(lo[neg])) and np.all(np.isfinite(hi[neg]))
    assert np.all(lo[~neg] <= hi[~neg] + 1e-12)
    # the half-line is psi <= root(beta- = 0): a clamp to [root(beta+), root(beta-)] would be empty or wrong
    root_plus = np.sin(phi) - (mu * k22 + k12) * pen / (k11 + mu * k12)
    assert np.all(root_plus[neg & (pen > 0)] > hi[neg & (pen > 0)])


def test_negative_a_needs_sqrt_one_plus_mu_squared_condition():
    """eq. 3.26: a or b can be negative only when rho < sqrt(1 + mu²)."""
    kwp, kwr, kfr, mu = 1.0, 10.0, 100.0, 0.8
    rho = (kfr * (kwp + kwr) + 2 * kwp * kwr) / (kfr * abs(kwp - kwr))
    assert rho < math.sqrt(1 + mu**2)
    kwp2 = 8.0  # close stiffnesses: rho large, a and b positive everywhere
    rho2 = (kfr * (kwp2 + kwr) + 2 * kwp2 * kwr) / (kfr * abs(kwp2 - kwr))
    a, b = _ab(kwp2, kwr, kfr, mu, np.linspace(-1.5, 1.5, 301))
    assert rho2 > math.sqrt(1 + mu**2) and np.all(a > 0) and np.all(b > 0)
