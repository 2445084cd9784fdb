"""The locked wheel's steady pass where a spoke has no forward-slip bound (MODEL.md's a <= 0)."""
import math
import warnings

import numpy as np
import pytest

from tire_terrain_ros.model import SpokeWheels, TireParams, steady_rolling
from tire_terrain_ros.model.steady import param_arrays
from tire_terrain_ros.tools.ident.locked import locked_forces

from .helpers import lower

R = 0.058
# MODEL.md's example of a < 0, scaled: k_w∥ = 1, k_w⊥ = 10, k_f = 100 (x 1e3 N/m per rad), mu = 0.8
SELF_LOCKING = TireParams(radius_m=R, spokes=360, k_w_par=1e3, k_w_perp=1e4, k_f_par=1e5, k_f_perp=1e5, mu=0.8)
# a set the compliant-on-compliant CMU fit tries: a<0 on the rear arc beyond about 45 deg
FIT_SET = {"radius_m": 0.058, "k_w_par": 1.692e7, "k_w_perp": 249.1, "k_f_par": 4.033, "k_f_perp": 2.038e5,
           "mu": 0.917}


def sliding_slope_a(phi: np.ndarray, p: TireParams) -> np.ndarray:
    """MODEL.md's a(phi) (eqs. 3.16-3.17): the forward-slip bound exists where a > 0."""
    kwp, kwn, kf = p.k_w_par, p.k_w_perp, p.k_f_perp
    return 2 * kwp * kwn + kf * (kwp + kwn) + kf * (kwp - kwn) * (np.cos(2 * phi) + p.mu * np.sin(2 * phi))


def test_a_locked_spoke_without_a_slip_bound_sticks_and_its_force_grows_with_the_travel():
    """Dragged at constant height, the time-stepped wheel's load, drag and torque grow with the travel
    without bound (the self-locking spokes' stretch is the travel); dragged for good, the steady locked
    pass gives the limits: load +inf, net pull -inf, torque +inf, gross thrust -inf, never NaN."""
    delta = 0.1 * R
    phi = np.linspace(-math.acos(1 - delta / R), math.acos(1 - delta / R), 41)
    assert np.any(sliding_slope_a(phi, SELF_LOCKING) < 0.0)  # front spokes beyond ~12.5 deg
    w = SpokeWheels(SELF_LOCKING, 1)
    lower(w, delta)
    x, speed, dt, seen = 0.0, 0.01, 0.01, {}
    for k in range(1, 1001):
        x += speed * dt
        w.step(dt, x, R - delta, speed, 0.0, 0.0, 0.0)
        if k in (250, 500, 750, 1000):
            seen[k] = (w.force_z_n[0], w.force_x_n[0], w.torque_y_nm[0])
    load, pull, torque = (np.array([seen[k][i] for k in sorted(seen)]) for i in range(3))
    grow = np.diff(load)
    assert np.all(grow > 0.0) and np.ptp(grow) < 0.1 * grow.mean()  # linear in the travel: unbounded
    assert np.all(np.diff(pull) < 0.0) and np.all(np.diff(torque) > 0.0) and torque[0] > 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        forces = locked_forces(param_arrays(SELF_LOCKING), delta, speed / R, 121)
    steady = steady_rolling(SELF_LOCKING, delta, -np.inf, speed / R, n_points=121)
    for got in ((forces["load"], forces["fx"], forces["ty"], forces["gross_thrust"]),
                (steady.load_n, steady.net_pull_n, steady.torque_y_nm, steady.gross_thrust_n)):
        assert [float(v) for v in got] == [math.inf, -math.inf, math.inf, -math.inf]
    # shallower, the arc lies where a > 0: every spoke slides, the forces are finite
    shallow = 0.02 * R
    phi = np.linspace(-math.acos(1 - shallow / R), math.acos(1 - shallow / R), 41)
    assert np.all(sliding_slope_a(phi, SELF_LOCKING) > 0.0)
    finite = locked_forces(param_arrays(SELF_LOCKING), shallow, speed / R, 121)
    assert all(np.isfinite(v) for v in finite.values()) and 0.0 < float(finite["load"])


@pytest.mark.parametrize("effects", [{}, {"effects.excavation_depth_m": 0.001}, {"effects.slip_sinkage": 0.05},
                                     {"effects.soil_wedge_weight_n_m3": 1.5e4}, {"c1": 0.5}])
def test_the_fits_self_locking_set_gives_the_limits_and_no_nan(effects):
    """The set on which the locked pass returned NaN torque and gross thrust in the CMU fit."""
    model = {**FIT_SET, **effects}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        deep = locked_forces(model, np.array([0.021, 0.015]), np.array([0.17, 0.17]), 61)
    if "effects.slip_sinkage" in effects:  # the unbounded slip sinkage digs every spoke of it out of contact
        assert float(deep["load"][0]) == float(deep["load"][1]) == 0.0
        return
    assert [float(deep[k][0]) for k in ("load", "fx", "ty", "gross_thrust")] == [math.inf, -math.inf, math.inf,
                                                                                  -math.inf]
    # at 0.015 m the arc (41 deg) stays below the self-locking spokes: finite, a drag and a brake torque
    assert all(np.isfinite(deep[k][1]) for k in deep)
    assert float(deep["fx"][1]) < 0.0 < float(deep["load"][1]) and float(deep["ty"][1]) > 0.0
    ref = steady_rolling(model, 0.015, -np.inf, 0.17, n_points=61)
    assert float(deep["ty"][1]) == pytest.approx(float(ref.torque_y_nm), rel=1e-12)
