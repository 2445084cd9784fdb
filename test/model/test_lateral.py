"""The spoke in three dimensions: planar special case, friction disc, signs, energy, closed forms."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tire_terrain_ros.model import INF, KinematicsError, Phase, SpokeWheels, TireParams
from tire_terrain_ros.model.steady import steady_rolling, steady_state
from tire_terrain_ros.tools.reference_loop import LoopWheels

from .helpers import lower, tractor

R = 0.5


def roll_3d(wheels: SpokeWheels, deflection_m: float, slip: float, alpha_rad: float, spin_rate: float,
            duration_s: float, dt: float, callback=None) -> None:
    """Steady rolling at slip ratio s (along the heading) and slip angle alpha: v_y = -v_x tan(alpha)."""
    r = wheels.params[0].radius_m
    vx = r * spin_rate * (1.0 - slip)
    vy = -vx * math.tan(alpha_rad)
    kin = wheels.kinematics
    x, y, spin = kin[0].copy(), kin[6].copy(), kin[4].copy()
    for _ in range(int(round(duration_s / dt))):
        x, y, spin = x + vx * dt, y + vy * dt, spin + spin_rate * dt
        before = wheels.snapshot() if callback else None
        wheels.step(dt, x, r - deflection_m, vx, 0.0, spin, spin_rate, y, vy)
        if callback:
            callback(before, wheels)


def mean_outputs(wheels: SpokeWheels, deflection_m, slip, alpha, spin_rate, duration_s, dt):
    acc = []
    roll_3d(wheels, deflection_m, slip, alpha, spin_rate, duration_s, dt, callback=lambda b, a: acc.append(
        [a.force_x_n[0], a.force_y_n[0], a.force_z_n[0], a.torque_x_nm[0], a.torque_y_nm[0], a.torque_z_nm[0]]))
    return np.mean(acc, axis=0)


# --------------------------------------------------------------------------- planar special case

def test_zero_lateral_velocity_equals_the_planar_reference_loop():
    """vy = 0, lateral stiffness not set: forces, torque, energies and phases of the independent planar
    per-spoke loop, to 1e-12; the lateral outputs stay exactly zero."""
    p = tractor(spokes=120)
    loop, wheels = LoopWheels(p, 2), SpokeWheels(p, 2)
    spin0 = [0.0, 0.3]
    loop.reset(0.0, R - 0.03, spin0)
    wheels.reset(0.0, R - 0.03, np.array(spin0))
    omega, vx, dt = 3.0, 1.2, 1e-3
    for k in range(1, 301):
        kin = [k * dt * vx, R - 0.03 + 0.002 * math.sin(0.05 * k), vx, 0.0, 0.0, omega]
        rows = [[kin[0], kin[1], vx, 0.0, spin0[w] + k * dt * omega, omega] for w in range(2)]
        loop.step(dt, rows)
        wheels.step(dt, kin[0], kin[1], vx, 0.0, np.array(spin0) + k * dt * omega, omega, 0.0, 0.0)
        scale = np.abs(wheels.force_z_n).max()
        np.testing.assert_allclose(wheels.force_x_n, loop.force_x_n, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(wheels.force_z_n, loop.force_z_n, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(wheels.torque_y_nm, loop.torque_y_nm, rtol=0, atol=1e-12 * scale * R)
        np.testing.assert_allclose(wheels.work_in_j, loop.work_in_j, rtol=1e-12, atol=1e-12 * scale * R)
        assert np.array_equal(wheels.phase, np.array(loop.phase))
        for out in (wheels.force_y_n, wheels.torque_x_nm, wheels.torque_z_nm, wheels.anchor_y_m):
            assert not out.any()


def _random_wheel(kwp, kwr, kfp, kfr, mu, rigid, lateral=None):
    return TireParams(radius_m=R, spokes=120, k_w_par=INF if rigid == "tyre" else kwp,
                      k_w_perp=INF if rigid == "tyre" else kwr, k_f_par=INF if rigid == "terrain" else kfp,
                      k_f_perp=INF if rigid == "terrain" else kfr, mu=mu,
                      k_w_lat=None if lateral is None or rigid == "tyre" else lateral[0],
                      k_f_lat=None if lateral is None or rigid == "terrain" else lateral[1])


stiff = st.floats(1e4, 1e7)


@settings(deadline=None, max_examples=15)
@given(kwp=stiff, kwr=stiff, kfp=stiff, kfr=stiff, mu=st.floats(0.05, 1.2), slip=st.floats(-0.6, 0.8),
       depth=st.floats(0.02, 0.12), rigid=st.sampled_from(["none", "tyre", "terrain"]),
       lateral=st.one_of(st.none(), st.tuples(stiff, stiff)))
def test_the_disc_path_without_lateral_motion_is_the_planar_step(kwp, kwr, kfp, kfr, mu, slip, depth, rigid,
                                                                 lateral):
    """The same wheel stepped through the 3-D law (always_3d) and the planar law: equal to 1e-12 of the
    load in every output, whatever the lateral stiffness; stiffness ratios within a pair up to 1:100."""
    if not (0.01 <= kwr / kwp <= 100 and 0.01 <= kfr / kfp <= 100):
        return
    p = _random_wheel(kwp, kwr, kfp, kfr, mu, rigid, lateral)
    planar, disc = SpokeWheels(p, 2), SpokeWheels(p, 2, always_3d=True)
    for w in (planar, disc):
        w.reset(0.0, R + 1e-3, np.array([0.0, 0.3]))
    omega, dt = 3.0, 1e-3
    vx = R * omega * (1.0 - slip)
    for k in range(1, 241):
        h = R - depth * R * min(1.0, k / 40.0)
        for w in (planar, disc):
            w.step(dt, vx * k * dt, h, vx, 0.0, np.array([0.0, 0.3]) + omega * k * dt, omega)
        scale = 1e-12 * np.abs(planar.force_z_n).max()
        for name in ("force_x_n", "force_z_n"):
            np.testing.assert_allclose(getattr(disc, name), getattr(planar, name), rtol=0, atol=scale)
        np.testing.assert_allclose(disc.torque_y_nm, planar.torque_y_nm, rtol=0, atol=scale * R)
        for name in ("work_in_j", "slip_dissipation_j", "exit_loss_j", "stored_energy_j"):
            np.testing.assert_allclose(getattr(disc, name), getattr(planar, name), rtol=1e-12,
                                       atol=scale * R * 1e-3)
        assert not disc.force_y_n.any() and not disc.torque_z_nm.any() and not disc.torque_x_nm.any()


@pytest.mark.parametrize("params", [tractor(), tractor(k_w_par=INF, k_w_perp=INF), tractor(k_f_par=INF, k_f_perp=INF),
                                    tractor(k_w_lat=7e4, k_f_lat=2e6)])
def test_steady_pass_at_zero_slip_angle_equals_the_planar_pass(params):
    slips = np.array([-np.inf, -0.5, -0.05, 0.0, 0.02, 0.1, 0.5, 0.9])
    planar = steady_rolling(params, 0.03, slips)
    disc = steady_rolling(params, 0.03, slips, always_3d=True)
    scale = 1e-12 * np.abs(planar.load_n).max()
    for name in ("load_n", "net_pull_n", "gross_thrust_n", "dissipation_w", "input_power_w"):
        np.testing.assert_allclose(getattr(disc, name), getattr(planar, name), rtol=0, atol=scale * 10)
    np.testing.assert_array_equal(disc.stick_share, planar.stick_share)
    assert not disc.side_force_n.any() and not disc.aligning_moment_nm.any()


# --------------------------------------------------------------------------- friction disc and signs

def check_disc(before, after: SpokeWheels) -> None:
    """|F_t| <= mu F_n for every spoke; slip codes match the anchor's move (x first, then y)."""
    f = after.spoke_force_n
    fy = after.spoke_force_y_n
    mu = np.array([p.mu for p in after.params])[:, None]
    ft = np.hypot(f[..., 0], fy)
    fn = f[..., 1]
    tol = 1e-9 * (np.abs(fn).max() + 1e-12)
    assert np.all(ft <= mu * fn + tol), (ft - mu * fn).max()
    if after.substeps_last != 1 or after.params[0].c1 or after.params[0].c2:
        return
    probe = SpokeWheels(after.params, after.n_wheels)
    probe.restore(before)
    both = (after.phase != Phase.FREE) & (probe.phase != Phase.FREE)
    kin0, kin1 = probe.kinematics, after.kinematics
    move_x = ((kin1[0][:, None] + after.anchor_x_m) - (kin0[0][:, None] + probe.anchor_x_m))[both]
    move_y = ((kin1[6][:, None] + after.anchor_y_m) - (kin0[6][:, None] + probe.anchor_y_m))[both]
    ph = after.phase[both]
    tol = 1e-9 * after.params[0].radius_m
    assert np.all(np.hypot(move_x, move_y)[ph == Phase.STICK] <= tol)
    assert np.all(move_x[ph == Phase.FORWARD_SLIP] > -tol)
    assert np.all(move_x[ph == Phase.BACKWARD_SLIP] < tol)
    lateral = ph == Phase.LATERAL_SLIP
    assert np.all(np.abs(move_x[lateral]) <= tol) and np.all(np.abs(move_y[lateral]) > 0)


def check_energy(before, after: SpokeWheels) -> None:
    d_work = after.work_in_j - before["work_in_j"]
    d_v = after.stored_energy_j - before["stored_energy_j"]
    d_slip = after.slip_dissipation_j - before["slip_dissipation_j"]
    d_exit = after.exit_loss_j - before["exit_loss_j"]
    scale = 1e-9 * (np.abs(after.work_in_j).max() + np.abs(after.stored_energy_j).max() + 1e-12)
    np.testing.assert_allclose(d_work, d_v + d_slip + d_exit, atol=scale)
    assert np.all(d_slip >= -scale) and np.all(d_exit >= -scale)


@settings(deadline=None, max_examples=20)
@given(kwp=stiff, kwr=stiff, kfp=stiff, kfr=stiff, mu=st.floats(0.05, 1.2), slip=st.floats(-0.6, 0.8),
       alpha=st.floats(-1.3, 1.3), depth=st.floats(0.02, 0.12), rigid=st.sampled_from(["none", "tyre", "terrain"]),
       lateral=st.one_of(st.none(), st.tuples(stiff, stiff)))
def test_disc_bound_slip_codes_and_energy_hold_every_step(kwp, kwr, kfp, kfr, mu, slip, alpha, depth, rigid,
                                                          lateral):
    p = _random_wheel(kwp, kwr, kfp, kfr, mu, rigid, lateral)
    w = SpokeWheels(p, 2)
    w.reset(0.0, R + 1e-3, np.array([0.0, 0.3]))
    for h in np.linspace(R + 1e-3, R - depth * R, 10):
        w.step(0.005, 0.0, h, 0.0, -0.2, np.array([0.0, 0.3]), 0.0)

    def both(before, after):
        check_disc(before, after)
        check_energy(before, after)

    roll_3d(w, depth * R, slip, alpha, 3.0, 0.3, 1e-3, callback=both)
    assert np.all(np.isfinite(w.force_y_n)) and np.all(w.force_z_n > 0)
    assert np.all(np.isfinite(w.torque_z_nm)) and np.all(np.isfinite(w.torque_x_nm))


def test_side_force_opposes_the_lateral_sliding_and_the_moment_aligns():
    """alpha > 0: the hub slides to its right (v_y < 0), the terrain pushes it left (F_y > 0); the side
    force acts behind the centre, so M_z < 0 turns the heading toward the velocity (ISO 8855 axes)."""
    w = SpokeWheels(tractor(), 1)
    lower(w, 0.03)
    out = mean_outputs(w, 0.03, 0.0, math.radians(3.0), 2.0, 0.6, 1e-3)
    assert out[1] > 0.05 * out[2]
    assert out[5] < 0.0
    assert out[3] > 0.0  # overturning: the side force acts at the ground, below the centre
    assert np.all(w.anchor_y_m[w.phase != Phase.FREE] >= -1e-12)  # anchors trail to the left of the tips


def test_side_force_is_odd_in_the_slip_angle():
    """F_y, M_z, M_x odd and F_x, F_z, M_y even in alpha: the time-stepped wheel at s = 0 exactly, the
    steady pass at several slips."""
    outs = []
    for alpha in (math.radians(4.0), -math.radians(4.0)):
        w = SpokeWheels(tractor(spokes=180), 1)
        lower(w, 0.03)
        outs.append(mean_outputs(w, 0.03, 0.0, alpha, 2.0, 0.4, 1e-3))
    plus, minus = outs
    scale = 1e-10 * abs(plus[2])
    np.testing.assert_allclose(plus[[1, 3, 5]], -minus[[1, 3, 5]], atol=scale)
    np.testing.assert_allclose(plus[[0, 2, 4]], minus[[0, 2, 4]], atol=scale)
    alphas = np.radians([0.5, 2.0, 10.0, 45.0, 80.0])
    for s in (0.0, -0.3, 0.2):
        a, b = (steady_rolling(tractor(), 0.03, s, slip_angle_rad=sign * alphas) for sign in (1, -1))
        np.testing.assert_allclose(a.side_force_n, -b.side_force_n, rtol=1e-12)
        np.testing.assert_allclose(a.aligning_moment_nm, -b.aligning_moment_nm, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(a.net_pull_n, b.net_pull_n, rtol=1e-12)
        assert np.all(a.side_force_n > 0)


def test_side_force_saturates_at_mu_w_toward_90_degrees():
    """Free rolling along the heading (s = 0), no soil effects: F_y / (mu W) rises to 1 as alpha -> 90 deg
    and never exceeds it; the locked wheel slides at mu W against the drag direction at every angle."""
    p = tractor()
    alphas = np.radians([1.0, 5.0, 20.0, 45.0, 70.0, 85.0, 89.0, 89.9])
    res = steady_rolling(p, 0.03, 0.0, slip_angle_rad=alphas)
    ratio = res.side_force_n / (p.mu * res.load_n)
    assert np.all(np.diff(ratio) > 0) and np.all(ratio <= 1.0 + 1e-12)
    assert ratio[-1] == pytest.approx(1.0, abs=2e-3)
    assert abs(res.net_pull_n[-1]) < 2e-3 * res.load_n[-1]
    locked = steady_rolling(p, 0.03, -np.inf, slip_angle_rad=np.radians([0.0, 30.0, 60.0, 90.0]))
    angle = np.radians([0.0, 30.0, 60.0, 90.0])
    np.testing.assert_allclose(locked.net_pull_n, -p.mu * locked.load_n * np.cos(angle), rtol=1e-9,
                               atol=1e-12 * locked.load_n.max())
    np.testing.assert_allclose(locked.side_force_n, p.mu * locked.load_n * np.sin(angle), rtol=1e-9)
    # a wheel dragged sideways while free to roll (test-bed 90 deg, no spin): the same
    side = steady_state(p, 0.03, 0.0, 0.0, -0.5)
    assert side.side_force_n == pytest.approx(p.mu * side.load_n, rel=1e-9)


def test_all_stick_cornering_closed_form():
    """mu large, rigid tyre on isotropic terrain: every spoke sticks (but at the exit point, where the disc
    shrinks to nothing), c_y grows linearly through the patch:
    F_y = 2 k_lat R phi0² (1 - s) tan(alpha) and M_z = -2 k R² (1 - s) tan(alpha) (sin phi0 - phi0 cos phi0),
    a pneumatic trail of R (sin phi0 - phi0 cos phi0) / phi0² (-> a/3 of the brush model). The grid's
    last interval, where the force drops to zero within far less than a grid step, costs ~1/(n-1) of F_y
    and, with its long lever at the rear of the patch, ~3/(n-1) of M_z."""
    p = tractor(k_w_par=INF, k_w_perp=INF, mu=1e4)
    delta, s = 0.03, 0.1
    alpha = np.radians([0.5, 2.0, 5.0])
    res = steady_rolling(p, delta, s, slip_angle_rad=alpha, n_points=801)
    phi0 = math.acos(1 - delta / R)
    k = p.k_f_par
    fy = 2 * k * R * phi0**2 * (1 - s) * np.tan(alpha)
    mz = -2 * k * R**2 * (1 - s) * np.tan(alpha) * (math.sin(phi0) - phi0 * math.cos(phi0))
    assert np.all(res.stick_share >= 1.0 - 1.5 / 800)
    np.testing.assert_allclose(res.side_force_n, fy, rtol=1.01 / 800)
    np.testing.assert_allclose(res.aligning_moment_nm, mz, rtol=3.2 / 800)
    fine = steady_rolling(p, delta, s, slip_angle_rad=alpha, n_points=6401)
    np.testing.assert_allclose(fine.side_force_n, fy, rtol=1.01 / 6400)  # first order in the grid
    np.testing.assert_allclose(fine.aligning_moment_nm, mz, rtol=3.2 / 6400)
    np.testing.assert_allclose(fine.pneumatic_trail_m, R * (math.sin(phi0) - phi0 * math.cos(phi0)) / phi0**2,
                               rtol=2.5 / 6400)
    # the compliant tyre in series: the lateral springs add as compliances and do not turn with the spoke
    q = tractor(mu=1e4, k_w_lat=1.5e5, k_f_lat=4e5)
    res = steady_rolling(q, delta, s, slip_angle_rad=alpha[:1], n_points=801)
    k_lat = 1 / (1 / 1.5e5 + 1 / 4e5)
    assert q.lateral_stiffness == pytest.approx(k_lat, rel=1e-15)
    assert res.side_force_n[0] == pytest.approx(2 * k_lat * R * phi0**2 * (1 - s) * math.tan(alpha[0]),
                                                rel=1.01 / 800)


def test_full_slide_force_is_antiparallel_to_the_sliding_velocity():
    """A locked wheel dragged at 35 deg: every spoke slides with the hub, and its tangential force points
    against the hub velocity; with isotropic stiffness (the property asked for), and also with a lateral
    stiffness 5x the tangential one, because the return map follows Coulomb's law, not a radial return."""
    angle = math.radians(35.0)
    for lateral in (None, 5.0):
        p = tractor(k_w_par=INF, k_w_perp=INF, spokes=180)
        if lateral:
            p = p.replace(k_f_lat=lateral * p.k_f_par)
        w = SpokeWheels(p, 1)
        lower(w, 0.03)
        v = 1.0 * np.array([math.cos(angle), -math.sin(angle)])
        x = y = 0.0
        for _ in range(1500):
            x, y = x + v[0] * 1e-3, y + v[1] * 1e-3
            w.step(1e-3, x, R - 0.03, v[0], 0.0, 0.0, 0.0, y, v[1])
        inside = w.phase[0] != Phase.FREE
        f = np.stack([w.spoke_force_n[0][inside, 0], w.spoke_force_y_n[0][inside]], axis=-1)
        cos = -(f @ v) / (np.linalg.norm(f, axis=1) * np.linalg.norm(v))
        assert np.all(w.phase[0][inside] == Phase.BACKWARD_SLIP) or np.all(w.phase[0][inside] == Phase.FORWARD_SLIP)
        assert np.all(cos > 1 - 1e-12), 1 - cos.min()
        total = np.array([w.force_x_n[0], w.force_y_n[0]])
        assert np.linalg.norm(total) == pytest.approx(p.mu * w.force_z_n[0], rel=1e-9)


def test_energy_from_forces_and_velocities_with_lateral_sliding():
    """The work the hub does on the contact, -∫(F_x v_x + F_y v_y + F_z v_z + M_y omega) dt from the outputs,
    equals the stored energy change plus the friction work -Σ F_t·ΔC (trapezoid in each spoke's force
    over its anchor's move), plus the energy lost at exit; the friction work is >= 0 for every spoke and
    step. Steady: GT R omega - NP v_x - F_y v_y (forces x velocities) equals the friction work per pass."""
    p = tractor(spokes=180)
    w = SpokeWheels(p, 1)
    lower(w, 0.03)
    dt, omega, vx = 2e-4, 2.0, 0.9
    vy = -vx * math.tan(math.radians(8.0))
    work = friction = 0.0
    v0, exit0, ledger0 = w.stored_energy_j[0], w.exit_loss_j[0], w.work_in_j[0]
    x = y = spin = 0.0
    prev = np.array([w.force_x_n[0], w.force_y_n[0], w.force_z_n[0], w.torque_y_nm[0]])
    for k in range(4000):
        t = (k + 1) * dt
        h_prev = R - 0.03 + 0.002 * math.sin(9 * (t - dt))
        height = R - 0.03 + 0.002 * math.sin(9 * t)
        x, y, spin = x + vx * dt, y + vy * dt, spin + omega * dt
        c0 = (w.kinematics[0, 0] + w.anchor_x_m[0], w.kinematics[6, 0] + w.anchor_y_m[0])
        f0 = (w.spoke_force_n[0][:, 0], w.spoke_force_y_n[0])
        was = w.phase[0] != Phase.FREE
        w.step(dt, x, height, vx, 0.018 * math.cos(9 * t), spin, omega, y, vy)
        cur = np.array([w.force_x_n[0], w.force_y_n[0], w.force_z_n[0], w.torque_y_nm[0]])
        work -= 0.5 * (prev + cur) @ np.array([vx * dt, vy * dt, height - h_prev, omega * dt])
        prev = cur
        still = was & (w.phase[0] != Phase.FREE)
        dcx = (w.kinematics[0, 0] + w.anchor_x_m[0] - c0[0])[still]
        dcy = (w.kinematics[6, 0] + w.anchor_y_m[0] - c0[1])[still]
        fx, fy = w.spoke_force_n[0][still, 0], w.spoke_force_y_n[0][still]
        assert np.all(-(fx * dcx + fy * dcy) >= -1e-12 * (np.abs(fx).max() + np.abs(fy).max()) * R)
        friction += -0.5 * ((f0[0][still] + fx) @ dcx + (f0[1][still] + fy) @ dcy)
    balance = (w.stored_energy_j[0] - v0) + friction + (w.exit_loss_j[0] - exit0)
    assert friction > 0.2 * work  # lateral sliding dissipates a good share of it
    assert work == pytest.approx(balance, rel=2e-3)
    assert work == pytest.approx(w.work_in_j[0] - ledger0, rel=2e-3)  # and the ledger agrees
    res = steady_rolling(p, 0.03, np.array([0.0, 0.1, -0.3]), spin_rate_rad_s=2.0,
                         slip_angle_rad=np.radians([3.0, 10.0, 40.0]), n_points=1601)
    vxs = R * 2.0 * (1 - res.slip)
    vys = -vxs * np.tan(res.slip_angle_rad)
    mechanical = res.gross_thrust_n * R * 2.0 - res.net_pull_n * vxs - res.side_force_n * vys
    np.testing.assert_allclose(mechanical, res.dissipation_w, rtol=2e-4)
    assert np.all(res.dissipation_w > 0)


def test_exit_loses_nothing_with_lateral_deflection_when_a_and_b_are_positive():
    """Remark 5 in 3-D: the disc shrinks to a point at the exit, every spoke slides back to C = P."""
    w = SpokeWheels(tractor(), 1)
    lower(w, 0.03)
    roll_3d(w, 0.03, 0.1, math.radians(6.0), 2.0, 0.8, 1e-3)
    assert w.exit_loss_j[0] == pytest.approx(0.0, abs=1e-12 * w.work_in_j[0])
    assert w.slip_dissipation_j[0] > 0


def test_rigid_lateral_limits_and_per_wheel_lateral_stiffness():
    for p in (tractor(k_w_lat=INF), tractor(k_f_lat=INF), tractor(k_w_par=INF, k_w_perp=INF)):
        w = SpokeWheels(p, 1)
        lower(w, 0.02)
        roll_3d(w, 0.02, 0.1, math.radians(5.0), 2.0, 0.3, 1e-3)
        assert np.isfinite(w.force_y_n[0]) and w.force_y_n[0] > 0 and np.isfinite(w.torque_z_nm[0])
    w = SpokeWheels([tractor(k_f_lat=1e5), tractor(k_f_lat=1e6)])
    lower(w, 0.02)
    roll_3d(w, 0.02, 0.0, math.radians(1.0), 2.0, 0.4, 1e-3)
    assert w.force_y_n[1] > 1.5 * w.force_y_n[0] > 0  # a stiffer terrain corners harder at a small angle


def test_bad_lateral_kinematics_raise_and_leave_the_state_unchanged():
    w = SpokeWheels(tractor(), 2)
    lower(w, 0.02)
    roll_3d(w, 0.02, 0.0, 0.1, 2.0, 0.05, 1e-3)
    snap = w.snapshot()
    kin = w.kinematics
    with pytest.raises(KinematicsError, match=r"y_m = nan for wheel 1"):
        w.step(1e-3, kin[0], kin[1], kin[2], kin[3], kin[4], kin[5], [0.0, np.nan], kin[7])
    with pytest.raises(KinematicsError, match="vy_m_s"):
        w.step(1e-3, kin[0], kin[1], kin[2], kin[3], kin[4], kin[5], kin[6], np.inf)
    for key, value in snap.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(getattr(w, key) if hasattr(w, key) else w.kinematics, value)
    assert w.force_y_n.any() and w.anchor_y_m.any()


def test_wheel_and_steady_pass_agree_with_slip_angle():
    """The time-stepped wheel (M = 360, 5 kHz) averaged over spoke passages vs the one-pass continuum."""
    p = tractor()
    for alpha in (math.radians(3.0), math.radians(25.0)):
        cont = steady_rolling(p, 0.03, 0.1, spin_rate_rad_s=2.0, slip_angle_rad=alpha, n_points=4001)
        w = SpokeWheels(p, 1)
        w.reset(0.0, R - 0.03, 0.0)
        roll_3d(w, 0.03, 0.1, alpha, 2.0, 0.5, 2e-4)
        got = mean_outputs(w, 0.03, 0.1, alpha, 2.0, 0.2, 2e-4)
        want = [cont.net_pull_n, cont.side_force_n, cont.load_n, cont.overturning_moment_nm, cont.torque_y_nm,
                cont.aligning_moment_nm]
        np.testing.assert_allclose(got[:3], want[:3], atol=3e-4 * cont.load_n)
        np.testing.assert_allclose(got[3:], want[3:], atol=3e-4 * cont.load_n * R)


def test_side_wall_wedge_follows_its_formula_and_its_work_is_booked():
    """effects.side_wedge_n_m3 = c: F_y gains -½ c z² 2 sqrt(2 R z - z²) v_y/|v| on the hub, in the steady pass
    and the time-stepped wheel alike (its work booked with the bulldozing loss); the power balance still
    closes; off, the model is unchanged."""
    c, delta, alpha = 5e5, 0.03, math.radians(20.0)
    base = tractor(k_w_par=INF, k_w_perp=INF)
    wedge = base.replace(effects={"side_wedge_n_m3": c})
    a, b = (steady_rolling(p, delta, 0.1, spin_rate_rad_s=2.0, slip_angle_rad=alpha) for p in (base, wedge))
    expected = 0.5 * c * delta**2 * 2 * math.sqrt(2 * R * delta - delta**2) * math.sin(alpha)
    assert b.side_force_n - a.side_force_n == pytest.approx(expected, rel=1e-12)
    assert b.net_pull_n == a.net_pull_n and b.load_n == a.load_n
    assert b.input_power_w == pytest.approx(b.dissipation_w, rel=1e-4)
    dragged = steady_state(wedge, delta, 0.0, 0.0, -0.4)  # sideways, no spin: the full wedge
    plain = steady_state(base, delta, 0.0, 0.0, -0.4)
    assert dragged.side_force_n - plain.side_force_n == pytest.approx(expected / math.sin(alpha), rel=1e-12)
    got = []
    for p in (base, wedge):
        w = SpokeWheels(p.replace(spokes=180), 1)
        w.reset(0.0, R - delta, 0.0)
        roll_3d(w, delta, 0.1, alpha, 2.0, 0.3, 1e-3)
        got.append((w.force_y_n[0], w.work_in_j[0], w.bulldozing_dissipation_j[0]))
    assert got[1][0] - got[0][0] == pytest.approx(expected, rel=1e-9)
    assert got[1][2] > 0 and got[0][2] == 0.0


def _lateral_kinematics(t: float, r: float) -> np.ndarray:
    """The energy tests' drop-and-roll (test_energy.kinematics) with a slip angle swinging within +-12 deg;
    the y row is left 0 (the caller integrates it from v_y)."""
    from .test_energy import kinematics

    q = kinematics(t, r)
    return np.concatenate([q, [0.0, -q[2] * math.tan(math.radians(12.0) * math.sin(3.0 * t))]])


def output_work_3d(p: TireParams, dt: float, duration_s: float = 0.5) -> tuple[float, SpokeWheels]:
    """-∫ F_x v_x + F_y v_y + F_z v_z + tau_y omega dt from the outputs (trapezoid over each step's increments)."""
    r = p.radius_m
    wheels = SpokeWheels(p, 1)
    q = _lateral_kinematics(0.0, r)
    wheels.reset(q[0], q[1], q[4], q[2], q[3], q[5], q[6], q[7])
    work, prev = 0.0, np.zeros(4)
    for k in range(1, int(round(duration_s / dt)) + 1):
        new = _lateral_kinematics(k * dt, r)
        new[6] = q[6] + 0.5 * (q[7] + new[7]) * dt  # y from vy, trapezoid
        wheels.step(dt, *new)
        cur = np.array([wheels.force_x_n[0], wheels.force_y_n[0], wheels.force_z_n[0], wheels.torque_y_nm[0]])
        work -= 0.5 * (prev + cur) @ (new[[0, 6, 1, 4]] - q[[0, 6, 1, 4]])
        prev, q = cur, new
    return work, wheels


@pytest.mark.parametrize("name", ["base", "damping", "sinkage exponent 1.5", "plastic", "slip sinkage",
                                  "shear build-up", "rate friction", "bulldozing", "excavation", "soil wedge",
                                  "grouser thrust", "side wedge", "all"])
def test_work_of_the_outputs_with_lateral_sliding_equals_stored_energy_plus_losses(name):
    """The energy check of test_energy.py with the hub sliding sideways at up to 12 deg, every option:
    the work of F_x, F_y, F_z and M_y over the hub's motion equals stored energy + the booked losses."""
    from .test_energy import LOSSES, OPTIONS

    options = dict(OPTIONS, **{"side wedge": OPTIONS["base"].replace(effects={"side_wedge_n_m3": 3e6})})
    work, w = output_work_3d(options[name], 2.5e-4)
    booked = float(w.stored_energy_j[0] + sum(getattr(w, b)[0] for b in LOSSES))
    assert work > 100.0 and np.abs(w.force_y_n).max() > 0
    assert booked == pytest.approx(work, rel=2e-5)
    assert w.slip_dissipation_j[0] > 0


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_side_wall_wedge_on_the_planar_path_is_not_summed_over_steps(backend):
    """A hub reported sliding sideways (v_y != 0) whose lateral position never changes stays on the planar
    path; the side wall's wedge is then the whole side force, the same every step, not a growing sum."""
    c, delta, vy, vx = 5e5, 0.03, -0.2, 0.4
    w = SpokeWheels(tractor(k_w_par=INF, k_w_perp=INF).replace(spokes=180, effects={"side_wedge_n_m3": c}), 1,
                    backend=backend)
    w.reset(0.0, R - delta, 0.0)
    expected = -0.5 * c * delta**2 * 2 * math.sqrt(2 * R * delta - delta**2) * vy / math.hypot(vx, vy)
    dt, forces = 1e-3, []
    for k in range(1, 6):  # y_m stays 0 while vy_m_s says it slides
        w.step(dt, vx * k * dt, R - delta, vx, 0.0, vx / R * k * dt, vx / R, y_m=0.0, vy_m_s=vy)
        forces.append(float(w.force_y_n[0]))
    np.testing.assert_allclose(forces, expected, rtol=1e-12)


def test_contact_spokes_are_the_full_arrays_at_the_spokes_in_contact():
    """One wheel's contact spokes, anchors and forces equal spoke_points/spoke_force_n/spoke_force_y_n there,
    for wheels in different states: planar, cornering, lifted clear, and one whose patch ends centred on
    spoke 0 (its contact window wraps past the last spoke)."""
    w = SpokeWheels(tractor(), 4)
    r = w.params[0].radius_m
    height = np.array([r - 0.03, r - 0.04, r + 0.05, r - 0.03])
    vx, omega, dt, steps = 1.5, 4.0, 1e-3, 300
    vy = np.array([0.0, -vx * math.tan(math.radians(6.0)), 0.0, 0.0])
    x, y = np.zeros(4), np.zeros(4)
    spin = np.array([0.0, 0.0, 0.0, -omega * dt * steps])
    w.reset(x_m=x, height_m=height, spin_rad=spin, vx_m_s=vx, vz_m_s=0.0, spin_rate_rad_s=omega, y_m=y, vy_m_s=vy)
    for _ in range(steps):
        x, y, spin = x + vx * dt, y + vy * dt, spin + omega * dt
        w.step(dt, x, height, vx, 0.0, spin, omega, y, vy)
    anchors = w.spoke_points(lateral=True)["anchor"]
    counts = []
    for row in range(4):
        inside, anchor, force = w.contact_spokes(row)
        expected = np.flatnonzero(w.phase[row] != Phase.FREE)
        np.testing.assert_array_equal(inside, expected)
        np.testing.assert_array_equal(anchor, anchors[row, expected])
        np.testing.assert_array_equal(force[:, [0, 2]], w.spoke_force_n[row, expected])
        np.testing.assert_array_equal(force[:, 1], w.spoke_force_y_n[row, expected])
        counts.append(inside.size)
    assert counts[0] > 0 and counts[1] > 0 and counts[2] == 0 and counts[3] > 0
    wrapped = w.contact_spokes(3)[0]
    assert wrapped[0] == 0 and wrapped[-1] == w.n_spokes - 1  # the patch straddles spoke 0
    assert np.abs(w.contact_spokes(1)[2][:, 1]).max() > 0.0  # the cornering wheel's spokes carry side force
