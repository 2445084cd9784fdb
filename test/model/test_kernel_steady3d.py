"""The compiled 3-D steady pass (slip angle) against the NumPy pass it follows, operation for operation."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import TireParams, steady_rolling
from tire_terrain_ros.model.effects import Effects
from tire_terrain_ros.model.kernel import available
from tire_terrain_ros.model.loading import compiled_passes

from .helpers import run_without_numba
from .test_kernel import EFFECT_VALUES, EFFECTS, STEADY_FIELDS, on_both_backends, tolerance, tyres

pytestmark = pytest.mark.skipif(not available(), reason="numba cannot be imported here")

#: The 3-D pass's own outputs, beside the planar ones.
LATERAL_FIELDS = ("side_force_n", "aligning_moment_nm", "overturning_moment_nm")
#: Slip angles at the limits of a rolling wheel (|alpha| < pi/2): tan(1.55) = 48.
NEAR_LIMIT = 1.55


def assert_steady_agree(ref, fast, radius: float, spin_rate: float, rel: float) -> None:
    """Every field to ``rel`` of its scale (forces: the largest load; moments: the load times R; powers:
    the largest dissipation or the load times the rim speed), the stick share exactly."""
    load = float(np.abs(ref.load_n).max())
    assert load > 0.0
    power = max(float(np.abs(ref.dissipation_w).max()), load * radius * spin_rate)
    for name in STEADY_FIELDS + LATERAL_FIELDS:
        scale = power if name.endswith("_w") else load * (radius if name.endswith("_nm") else 1.0)
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0.0, atol=rel * scale, err_msg=name)
    np.testing.assert_array_equal(fast.stick_share, ref.stick_share)


def test_the_3d_pass_runs_compiled(monkeypatch):
    """With Numba a lateral pass goes through the compiled kernel, one call for all points; NumPy's pass
    where TIRE_TERRAIN_BACKEND=numpy; a locked row goes through the locked pass, the rolling ones beside it
    through this one."""
    module = compiled_passes(lateral=True)
    assert module is not None
    calls = []
    kernel = module.steady_pass_3d

    def counted(*args):
        calls.append(args[2].size)
        return kernel(*args)

    monkeypatch.setattr(module, "steady_pass_3d", counted)
    p = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    r = steady_rolling(p, 0.03, np.array([-0.2, 0.1]), slip_angle_rad=np.array([[0.05], [0.2]]), n_points=101)
    assert calls == [4]
    assert np.all(r.side_force_n > 0.0)  # positive slip angle: the side force points left
    steady_rolling(p, 0.03, np.array([-np.inf, 0.1]), slip_angle_rad=0.1, n_points=101)  # a locked row
    assert calls == [4, 1]
    steady_rolling(p, 0.03, -np.inf, slip_angle_rad=0.1, n_points=101)  # locked alone: the locked pass
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    steady_rolling(p, 0.03, 0.1, slip_angle_rad=0.1, n_points=101)
    assert calls == [4, 1]
    assert compiled_passes(lateral=True) is None


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=st.data(), spin_rate=st.floats(0.2, 8.0),
       angles=st.lists(st.floats(-NEAR_LIMIT, NEAR_LIMIT), min_size=1, max_size=3))
def test_3d_steady_pass_through_the_kernel_agrees(data, spin_rate, angles):
    """One random parameter set (variant, lateral stiffnesses, damping, up to three effects) over deflections,
    slips from -0.8 to 0.9 and slip angles 0, +-1.55 rad and random ones, the disc forced at 0 too: every
    field to 1e-12 of its scale (1e-10 with expm1/log1p effects), stick shares exactly."""
    params = data.draw(tyres(360))
    delta = np.array([0.02, 0.06, 0.12])[:, None] * params.radius_m
    slip = np.array([-0.8, -0.2, 0.0, 0.05, 0.3, 0.9])
    alpha = np.array([0.0, NEAR_LIMIT, -NEAR_LIMIT] + angles)[:, None, None]
    ref, fast = on_both_backends(lambda: steady_rolling(params, delta, slip, spin_rate_rad_s=spin_rate,
                                                        n_points=201, slip_angle_rad=alpha, always_3d=True))
    assert fast.side_force_n.shape == (alpha.shape[0], 3, 6)
    assert_steady_agree(ref, fast, params.radius_m, spin_rate, tolerance([params]))


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_each_effect_agrees_in_3d(name):
    """Every effect on its own, on a tyre stiff laterally and an isotropic one, a braking, a small and a driving
    slip at a small and a large slip angle, so each code path (disc's Newton steps and safeguard, the isotropic closed form,
    the non-linear law's lateral spring) runs."""
    values = EFFECT_VALUES[name]
    tractor = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6,
                         c1=200.0, c2=400.0, k_w_lat=1e6, effects=Effects(**values))
    isotropic = TireParams(radius_m=0.3, spokes=360, k_w_par=3e5, k_w_perp=3e5, k_f_par=2e5, k_f_perp=4e5, mu=0.5,
                           effects=Effects(**values))
    for params in (tractor, isotropic):
        ref, fast = on_both_backends(lambda: steady_rolling(
            params, np.array([0.01, 0.04])[:, None] * params.radius_m / 0.5, np.array([-0.4, 0.02, 0.3]),
            spin_rate_rad_s=3.0, n_points=301, slip_angle_rad=np.array([0.03, 0.6])[:, None, None]))
        assert np.abs(ref.side_force_n).max() > 0.01 * np.abs(ref.load_n).max()  # the lateral law acted
        assert_steady_agree(ref, fast, params.radius_m, 3.0, tolerance([params]))


def test_3d_steady_pass_with_parameter_arrays_agrees(monkeypatch):
    """A fit's Jacobian call at slip angles: parameter arrays broadcast against the operating points, one call
    each way, the lateral stiffness among the arrays."""
    values = {"radius_m": 0.88, "k_w_par": np.array([5e5, 6e5, 7e5])[:, None, None], "k_w_perp": 1e6,
              "k_f_par": 8e5, "k_f_perp": 1.5e6, "mu": np.array([0.5, 0.65])[:, None, None, None],
              "k_w_lat": np.array([4e5, 9e5])[:, None, None, None, None], "effects.sinkage_exponent": 1.3,
              "c1": 100.0}
    delta, slip, alpha = np.array([[0.02], [0.05]]), np.array([-0.5, -0.1, 0.0, 0.1, 0.4]), 0.08
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numpy")
    ref = steady_rolling(values, delta, slip, spin_rate_rad_s=2.0, slip_angle_rad=alpha)
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", "numba")
    fast = steady_rolling(values, delta, slip, spin_rate_rad_s=2.0, slip_angle_rad=alpha)
    assert fast.side_force_n.shape == (2, 2, 3, 2, 5)
    assert_steady_agree(ref, fast, 0.88, 2.0, 1e-12)


def test_without_numba_the_3d_pass_runs_on_numpy():
    """Where Numba cannot be imported the lateral pass is NumPy's, to the bit."""
    code = (
        "import warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from tire_terrain_ros.model import TireParams, steady_rolling\n"
        "from tire_terrain_ros.model.loading import compiled_passes\n"
        "p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)\n"
        "r = steady_rolling(p, 0.03, 0.1, slip_angle_rad=0.1, n_points=101)\n"
        "print(compiled_passes(lateral=True), repr(float(r.side_force_n)), repr(float(r.aligning_moment_nm)))\n")
    out = run_without_numba(code)
    module, side, moment = out.stdout.split()
    p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    ref, _ = on_both_backends(lambda: steady_rolling(p, 0.03, 0.1, slip_angle_rad=0.1, n_points=101))
    assert module == "None"
    assert (float(side), float(moment)) == (float(ref.side_force_n), float(ref.aligning_moment_nm))


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_too_few_grid_points_are_refused_on_both_backends(monkeypatch, backend):
    """A grid of fewer than two points has no arc: the same clear error on both backends, planar and 3-D,
    instead of NumPy's ZeroDivisionError and the kernels' NaN."""
    monkeypatch.setenv("TIRE_TERRAIN_BACKEND", backend)
    p = TireParams(radius_m=0.5, spokes=36, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.6)
    for n_points in (1, 0, -3):
        for alpha in (0.0, 0.1):
            with pytest.raises(ValueError, match=rf"n_points must be an integer >= 2: got {n_points}"):
                steady_rolling(p, 0.03, 0.1, slip_angle_rad=alpha, n_points=n_points)
