"""The locked wheel's steady pass where a spoke has no forward-slip bound (MODEL.md's a <= 0)."""
import math
import warnings

import numpy as np
import pytest

from tire_terrain_ros.model import SpokeWheels, TireParams, steady_rolling, steady_state
from tire_terrain_ros.model.contact import effective_stiffness
from tire_terrain_ros.model.law import SpokeLaw
from tire_terrain_ros.model.locked import locked_anchor, oblique_lock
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


def sliding_slope_at(phi: np.ndarray, p: TireParams, drag_x: float) -> np.ndarray:
    """a(phi) of an oblique drag: the forward bound at the friction mu |d_x| (F_x = -mu d_x F_z)."""
    return sliding_slope_a(phi, p.replace(mu=p.mu * abs(drag_x)))


def test_the_oblique_anchor_is_the_closed_form_and_unbounded_where_its_slope_is_not_positive():
    """F_x = -mu d_x F_z solved for the stretch: dx = pi (K12 + mu d_x K22) / (K11 + mu d_x K12) (K from
    contact.effective_stiffness) where the slope is positive and the stretch cannot grow along the disc's
    edge, -sign(d_x) inf elsewhere in contact, the tip (no stretch) outside; the lateral offset
    -mu F_z d_y s_lat, 0 on an unbounded stick."""
    law = SpokeLaw.build([SELF_LOCKING])
    phi = np.linspace(-0.5, 0.5, 201)[:, None]
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    pen = np.maximum(R * cos_phi - 0.9 * R, 0.0)
    angle = np.array([0.05, -0.3, 0.7, math.pi - 0.1, -2.9])
    drag_x, drag_y = np.cos(angle), -np.sin(angle)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        anchor, lateral = locked_anchor(law, cos_phi, sin_phi, pen, law.mu, drag_x, drag_y)
    k11, k12, k22 = effective_stiffness(cos_phi, sin_phi, law.sw_par, law.sw_perp, law.sf_par, law.sf_perp)
    slope = k11 + law.mu * drag_x * k12
    bounded = (slope > 0.0) & ~oblique_lock(k11, k12, law.mu, drag_x, drag_y, law.s_lat)
    stuck = ~bounded & (pen > 0.0)
    assert stuck.any() and bounded.any() and np.any(~bounded & (pen == 0.0))
    dx = pen * (k12 + law.mu * drag_x * k22) / np.where(bounded, slope, 1.0)
    np.testing.assert_allclose(anchor[bounded], (R * sin_phi - dx)[np.broadcast_to(bounded, dx.shape)],
                               rtol=1e-11, atol=1e-16)  # rounding of the slope near its zero crossing
    np.testing.assert_array_equal(anchor[stuck], np.broadcast_to(-np.sign(drag_x) * np.inf, stuck.shape)[stuck])
    outside = ~bounded & (pen == 0.0)
    np.testing.assert_array_equal(anchor[outside], np.broadcast_to(R * sin_phi, outside.shape)[outside])
    normal = k22 * pen - k12 * dx
    np.testing.assert_allclose(lateral[bounded], (-law.mu * normal * drag_y * law.s_lat)[bounded],
                               rtol=1e-11, atol=1e-18)
    assert np.all(lateral[stuck] == 0.0)


def test_an_oblique_drag_tends_to_the_straight_one_where_a_spoke_has_no_slip_bound():
    """Dragged a hair off straight (either side, ahead and back), the self-locking tyre gives the straight
    drag's limits: load +inf, net pull and gross thrust -+inf, torque +-inf (a finite 578.6 N load before);
    the side force, from the spokes that slide, vanishes with d_y; no RuntimeWarning."""
    delta, speed = 0.1 * R, 0.17 * R
    fields = ("load_n", "net_pull_n", "torque_y_nm", "gross_thrust_n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for ahead in (1.0, -1.0):
            straight = steady_state(SELF_LOCKING, delta, 0.0, ahead * speed, 0.0, n_points=121)
            want = [float(getattr(straight, f)) for f in fields]
            assert want == [math.inf, -ahead * math.inf, ahead * math.inf, -ahead * math.inf]
            for vy in (1e-9, -1e-9, 1e-6 * speed):
                near = steady_state(SELF_LOCKING, delta, 0.0, ahead * speed, vy, n_points=121)
                assert [float(getattr(near, f)) for f in fields] == want
                side = float(near.side_force_n)
                assert np.sign(side) == -np.sign(vy) and abs(side) < 1e-3 * abs(vy) / 1e-9
    # unbounded where MODEL.md's a(phi) at mu |d_x| is negative somewhere on the arc (and a little beyond)
    phi0 = math.acos(1.0 - delta / R)
    phi = np.linspace(-phi0, phi0, 401)
    for angle, unbounded in ((0.3, True), (-0.2, True), (0.6, True), (-0.8, False), (1.2, False)):
        r = steady_rolling(SELF_LOCKING, delta, -np.inf, speed / R, n_points=121, slip_angle_rad=angle)
        no_slide = bool(np.any(sliding_slope_at(phi, SELF_LOCKING, math.cos(angle)) < 0.0))
        assert no_slide == (abs(angle) < 0.5) and math.isinf(float(r.load_n)) == unbounded
        assert unbounded or 0.0 < float(r.load_n) < math.inf


ORDINARY = TireParams(radius_m=0.3, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)


@pytest.mark.parametrize("p, delta_share", [(SELF_LOCKING, 0.02), (ORDINARY, 0.02), (ORDINARY, 0.1)])
def test_an_oblique_drag_tends_to_the_straight_one_on_a_tyre_with_a_slip_bound(p, delta_share):
    """Where every spoke has its bound (the self-locking tyre shallow, an ordinary tyre), load, net pull and
    torque tend to the straight drag's as d_y -> 0, the gap shrinking with the drag angle (as 1 - cos)."""
    delta, speed = delta_share * p.radius_m, 0.1
    straight = steady_state(p, delta, 0.0, speed, 0.0, n_points=121)
    want = np.array([float(straight.load_n), float(straight.net_pull_n), float(straight.torque_y_nm)])
    assert np.all(np.isfinite(want)) and want[0] > 0.0
    gaps = []
    for angle in (1e-2, 1e-4, 1e-9):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r = steady_state(p, delta, 0.0, speed * math.cos(angle), -speed * math.sin(angle), n_points=121)
        got = np.array([float(r.load_n), float(r.net_pull_n), float(r.torque_y_nm)])
        gaps.append(np.abs(got - want) / np.abs(want))
    assert np.all(gaps[0] < 1e-3) and np.all(gaps[1] <= 1e-6) and np.all(gaps[2] <= 1e-12)


@pytest.mark.parametrize("angle", [0.3, 0.62, 0.9, 1.2])
def test_an_oblique_drag_is_unbounded_where_the_time_stepped_wheel_grows_without_bound(angle):
    """MODEL.md's self-locking tyre dragged obliquely at constant height: at 0.62 rad every spoke has a full
    slide at mu |d_x| (a > 0 on the arc), yet the time-stepped wheel's load, drag and side force grow
    linearly with the travel (stretch along the friction disc's edge), and the pass gives +inf; at 0.9 and
    1.2 rad the wheel settles on the pass's finite load."""
    delta, speed, dt = 0.1 * R, 0.05, 0.01
    phi0 = math.acos(1.0 - delta / R)
    phi = np.linspace(-phi0, phi0, 401)
    assert np.any(sliding_slope_at(phi, SELF_LOCKING, math.cos(angle)) < 0.0) == (angle == 0.3)
    vx, vy = speed * math.cos(angle), -speed * math.sin(angle)
    w = SpokeWheels(SELF_LOCKING, 1)
    lower(w, delta)
    x = y = 0.0
    seen = []
    for k in range(1, 8001):
        x, y = x + vx * dt, y + vy * dt
        w.step(dt, x, R - delta, vx, 0.0, 0.0, 0.0, y_m=y, vy_m_s=vy)
        if k % 2000 == 0:  # 1, 2, 3, 4 m of travel
            seen.append((w.force_z_n[0], w.force_x_n[0], w.force_y_n[0]))
    load, pull, side = (np.array([s[i] for s in seen]) for i in range(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        steady = steady_state(SELF_LOCKING, delta, 0.0, vx, vy, n_points=121)
    if angle < 0.8:
        assert np.all(np.diff(load) > 50.0) and np.all(np.diff(pull) < -40.0) and np.all(np.diff(side) > 20.0)
        assert float(steady.load_n) == math.inf and float(steady.net_pull_n) == -math.inf
    else:
        assert np.ptp(load) < 1e-6 * load[-1]
        assert load[-1] == pytest.approx(float(steady.load_n), rel=1e-3)
        assert side[-1] == pytest.approx(float(steady.side_force_n), rel=1e-3)


def test_the_oblique_lock_holds_wherever_the_slope_at_mu_dx_is_not_positive():
    """oblique_lock includes every spoke without a full slide at mu |d_x| (K11 + mu d_x K12 <= 0), and is the
    straight drag's a <= 0 (b <= 0 backward) as d_y -> 0."""
    law = SpokeLaw.build([SELF_LOCKING])
    phi = np.linspace(-1.2, 1.2, 241)[:, None]
    k11, k12, _, _ = law.stiffness(np.cos(phi), np.sin(phi))
    angle = np.linspace(-math.pi, math.pi, 181)
    drag_x, drag_y = np.cos(angle), -np.sin(angle)
    lock = oblique_lock(k11, k12, law.mu, drag_x, drag_y, law.s_lat)
    slope = k11 + law.mu * drag_x * k12
    assert np.all(lock[slope <= 0.0]) and np.any(lock & (slope > 0.0)) and np.any(~lock)
    for ahead in (1.0, -1.0):
        near = oblique_lock(k11, k12, law.mu, np.array(ahead), np.array(1e-12), law.s_lat)
        np.testing.assert_array_equal(near, k11 + ahead * law.mu * k12 < 0.0)
