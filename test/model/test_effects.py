"""Each effect against its own closed form or mechanism, and consistent with the spring it changes."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from tire_terrain_ros.model import (INF, ParameterError, Phase, SpokeWheels, TireParams, load_deflection,
                                    steady_rolling)
from tire_terrain_ros.model.effects import Effects

from .helpers import lower, roll, tractor


def spoke_stiffness(p: TireParams, name: str) -> float:
    return getattr(p, name) * 2.0 * math.pi / p.spokes


@pytest.mark.parametrize("n", [0.6, 1.5, 2.2])
def test_sinkage_exponent_gives_bekker_spoke_loads_and_their_energy(n):
    """Rigid wheel pressed in without slip: each spoke carries k (pi / z_ref)^(n-1) pi with z_ref = R/10,
    and stores its integral, k z_ref^(1-n) pi^(n+1) / (n + 1)."""
    p = tractor(k_w_par=INF, k_w_perp=INF, mu=5.0, spokes=720, effects=Effects(sinkage_exponent=n))
    w = SpokeWheels(p, 1)
    lower(w, 0.04)
    phi = w.spoke_angle_rad[0]
    pen = np.maximum(p.radius_m * np.cos(phi) - w.kinematics[1, 0], 0.0)
    k, ref = spoke_stiffness(p, "k_f_perp"), 0.1 * p.radius_m
    inside = w.phase[0] != Phase.FREE
    assert inside.sum() > 20 and np.all(w.phase[0][inside] == Phase.STICK)
    bekker = k * ref * (pen / ref) ** n
    np.testing.assert_allclose(w.spoke_force_n[0, :, 1], bekker, rtol=1e-12, atol=1e-12 * k * ref)
    np.testing.assert_allclose(w.spoke_force_n[0, :, 0], 0.0, atol=1e-9 * w.force_z_n[0])
    energy = k * ref ** (1.0 - n) * pen ** (n + 1.0) / (n + 1.0)
    assert w.stored_energy_j[0] == pytest.approx(energy.sum(), rel=1e-12)
    assert w.work_in_j[0] == pytest.approx(energy.sum(), rel=1e-9)  # pressing in without slip loses nothing


def test_nonlinear_terrain_spring_in_series_with_the_tyre():
    """Compliant tyre: T balances both springs, K_w (P - T) = -F, and the terrain spring carries
    f(z) = k_f⊥ (z / z_ref)^(n-1) z at its normal compression z, k_f∥ times its tangential stretch."""
    n = 1.6
    p = tractor(effects=Effects(sinkage_exponent=n))
    w = SpokeWheels(p, 1)
    lower(w, 0.03)
    roll(w, 0.03, 0.2, 2.0, 0.3, 1e-3)
    inside = w.phase[0] != Phase.FREE
    pts = w.spoke_points()
    f = w.spoke_force_n[0][inside]
    t, c, tip = pts["junction"][0][inside], pts["anchor"][0][inside], pts["tip"][0][inside]
    z = -(t - c)[:, 1]
    np.testing.assert_allclose(f[:, 1], spoke_stiffness(p, "k_f_perp") * (z / (0.1 * p.radius_m)) ** (n - 1) * z,
                               rtol=1e-9)
    np.testing.assert_allclose(-(t - c)[:, 0] * spoke_stiffness(p, "k_f_par"), f[:, 0], rtol=1e-9, atol=1e-9)
    phi = w.spoke_angle_rad[0][inside]
    t1 = np.stack([-np.cos(phi), -np.sin(phi)], -1)
    t2 = np.stack([np.sin(phi), -np.cos(phi)], -1)
    d = tip - t
    kwd = (spoke_stiffness(p, "k_w_par") * np.sum(t1 * d, -1)[:, None] * t1
           + spoke_stiffness(p, "k_w_perp") * np.sum(t2 * d, -1)[:, None] * t2)
    np.testing.assert_allclose(kwd, -f, rtol=1e-8, atol=1e-8)
    assert np.all(z > 0)


def test_nonlinear_spring_torque_is_minus_the_energy_gradient_in_spin():
    """The couple of the non-linear spring goes through T = C - (s_f∥ F_x, z): per stuck spoke,
    tau = -dV/dtheta with C held; the linear couple s_f⊥ F_z would miss it."""
    p = tractor(mu=2.5, effects=Effects(sinkage_exponent=1.7))  # k_w∥ != k_w⊥; mu below the cap 2.83
    w = SpokeWheels(p, 1)
    lower(w, 0.03)
    roll(w, 0.03, 0.0, 1.0, 0.05, 1e-3)
    snap = w.snapshot()
    kin = w.kinematics[:, 0]
    energy = []
    for sign in (1, -1):
        w.restore(snap)
        w.step(1e-3, kin[0], kin[1], 0.0, 0.0, kin[4] + sign * 1e-6, 0.0)
        energy.append(w.spoke_energy_j[0].copy())
    grad = (energy[0] - energy[1]) / 2e-6
    w.restore(snap)
    stuck = w.phase[0] == Phase.STICK
    f = w.spoke_force_n[0]
    pts = w.spoke_points()
    t = pts["junction"][0]
    torque = t[:, 1] * f[:, 0] - t[:, 0] * f[:, 1]  # (T - B) x F
    s_perp = p.spokes / (2 * np.pi) / p.k_f_perp
    linear = (-kin[1] - s_perp * f[:, 1]) * f[:, 0] - pts["anchor"][0][:, 0] * f[:, 1] + (
        p.spokes / (2 * np.pi) / p.k_f_par) * f[:, 0] * f[:, 1]
    assert stuck.sum() > 20
    np.testing.assert_allclose(torque[stuck], -grad[stuck], rtol=1e-5, atol=1e-6 * np.abs(grad).max())
    assert np.max(np.abs(linear[stuck] + grad[stuck])) > 1e-3 * np.abs(grad).max()
    assert w.torque_y_nm[0] == pytest.approx(np.nansum(torque), rel=1e-12)


def test_nonlinear_spring_needs_a_tyre_that_keeps_its_friction_edges_monotone():
    """(k_w∥ + k_w⊥)/|k_w∥ - k_w⊥| >= sqrt(1 + mu²) (eq. 3.26 on rigid terrain); else refused by name."""
    tyre = dict(radius_m=1.0, spokes=90, k_w_par=1.0, k_w_perp=10.0, k_f_par=100.0, k_f_perp=100.0)
    cap = math.sqrt((11.0 / 9.0) ** 2 - 1.0)
    with pytest.raises(ParameterError, match=r"effects.sinkage_exponent.*mu <= 0.7027"):
        TireParams(**tyre, mu=0.8, effects=Effects(sinkage_exponent=1.5))
    assert TireParams(**tyre, mu=0.99 * cap, effects=Effects(sinkage_exponent=1.5)).mu < cap
    TireParams(**tyre, mu=0.8)  # the linear law takes any mu
    TireParams(**{**tyre, "k_f_perp": INF, "k_f_par": INF}, mu=0.8, effects=Effects(sinkage_exponent=1.5))


def test_plastic_rut_lowers_the_anchor_behind_the_deepest_point():
    """Unloading from pen_max, a share rho of it stays: the anchor C sits rho (pen_max - pen)/(1 - rho)
    below the surface (a rigid wheel rolling on a level track, pen_max at the bottom)."""
    rho = 0.4
    p = tractor(k_w_par=INF, k_w_perp=INF, effects=Effects(plastic_ratio=rho))
    w = SpokeWheels(p, 1)
    lower(w, 0.03)
    roll(w, 0.03, 0.05, 2.0, 0.4, 1e-3)
    eta = w.kinematics[1, 0]
    phi = w.spoke_angle_rad[0]
    anchor = w.spoke_points()["anchor"][0]
    inside = w.phase[0] != Phase.FREE
    rear = inside & (phi < -0.02)
    front = inside & (phi > 0.02)
    pen = p.radius_m * np.cos(phi) - eta
    depth = rho * (w.pen_max_m[0] - pen) / (1.0 - rho)
    np.testing.assert_allclose(anchor[rear, 1], -eta - depth[rear], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(anchor[front, 1], -eta, rtol=1e-12)
    assert np.all(depth[rear] > 0) and rear.sum() > 3


def test_only_the_terrain_takes_a_permanent_set_a_tyre_on_rigid_ground_leaves_no_rut():
    """On rigid ground the plastic ratio changes nothing (it took 13-16 % of the load and 81-97 W before)."""
    tyre = tractor(k_f_par=INF, k_f_perp=INF)
    slips = np.array([-0.2, 0.0, 0.2])
    plain = steady_rolling(tyre, 0.03, slips)
    rutted = steady_rolling(tyre.replace(effects=Effects(plastic_ratio=0.5)), 0.03, slips)
    for name in ("load_n", "net_pull_n", "gross_thrust_n"):
        np.testing.assert_allclose(getattr(rutted, name), getattr(plain, name), rtol=1e-12)
    np.testing.assert_array_equal(rutted.terrain_power_w, 0.0)
    stepped = []
    for p in (tyre, tyre.replace(effects=Effects(plastic_ratio=0.5))):
        w = SpokeWheels(p, 1)
        lower(w, 0.03)
        roll(w, 0.03, 0.1, 2.0, 0.3, 1e-3)
        stepped.append((w.force_z_n[0], w.force_x_n[0], w.torque_y_nm[0], w.terrain_work_j[0]))
    np.testing.assert_allclose(stepped[1][:3], stepped[0][:3], rtol=1e-12)
    assert stepped[1][3] == 0.0


def test_the_rut_of_a_compliant_tyre_is_rho_times_the_terrains_compression():
    """Isotropic tyre (K12 = 0: F_z = pen / (s_w + s_f) on loading) rolling on plastic terrain: behind the
    deepest point the terrain unloads along k_f⊥ / (1 - rho) from its compression z_max = s_f pen_max /
    (s_w + s_f), in series with the tyre, F_z = (pen - rho z_max) / (s_w + (1 - rho) s_f); the load is the
    quadrature of the two branches."""
    rho, k_w, k_f, delta, r = 0.5, 3e5, 6e5, 0.03, 0.5
    tyre = tractor(k_w_par=k_w, k_w_perp=k_w, k_f_par=k_f, k_f_perp=k_f, mu=2.0,
                   effects=Effects(plastic_ratio=rho))
    s_w, s_f = 1.0 / k_w, 1.0 / k_f
    eta = r - delta
    phi0 = math.acos(eta / r)
    z_max = s_f * delta / (s_w + s_f)
    front = quad(lambda p: (r * math.cos(p) - eta) / (s_w + s_f), 0.0, phi0)[0]
    rear = quad(lambda p: max(r * math.cos(p) - eta - rho * z_max, 0.0) / (s_w + (1.0 - rho) * s_f), -phi0, 0.0,
                points=[-math.acos((eta + rho * z_max) / r)])[0]
    got = steady_rolling(tyre, delta, 0.05, n_points=4001)
    assert float(got.load_n) == pytest.approx(front + rear, rel=1e-5)
    assert float(got.terrain_power_w) > 0.0


def test_exit_uses_the_friction_limit_of_the_effects():
    """MODEL.md's a < 0 tyre at mu = 0.2 has a, b > 0 at exit: nothing stays stored. Slip-rate friction
    lifts the limit of the fast-sliding tips past the a < 0 threshold, so the exit keeps energy, which
    is lost; with the base limit there it would be booked as a slip at the crossing instead."""
    tyre = TireParams(radius_m=1.0, spokes=720, k_w_par=1.0, k_w_perp=10.0, k_f_par=100.0, k_f_perp=100.0, mu=0.2)
    out = {}
    for name, eff in (("base", Effects()), ("rate", Effects(rate_friction=1.0, rate_friction_ref_m_s=0.01))):
        w = SpokeWheels(tyre.replace(effects=eff), 1)
        lower(w, 0.1, steps=50)
        roll(w, 0.1, 0.5, 1.0, 2.0, 2e-3)
        out[name] = (w.exit_loss_j[0], w.slip_dissipation_j[0])
    assert out["base"][0] == 0.0
    assert out["rate"][0] > 0.5 * (out["rate"][0] + out["rate"][1])


ROVER = TireParams(radius_m=0.058, spokes=720, k_w_par=INF, k_w_perp=INF, k_f_par=3.7e3, k_f_perp=4.39e3, mu=0.55)
SLIPS = np.array([-np.inf, -0.5, -0.1, 0.05, 0.2, 0.6])


def steady_outputs(p: TireParams, **kwargs) -> np.ndarray:
    r = steady_rolling(p, 0.02, SLIPS, spin_rate_rad_s=0.17, **kwargs)
    return np.stack([r.load_n, r.net_pull_n, r.gross_thrust_n, r.dissipation_w, r.input_power_w, r.stick_share])


def wheel_outputs(p: TireParams) -> np.ndarray:
    w = SpokeWheels(p.replace(spokes=90), 1)
    lower(w, 0.01)
    roll(w, 0.01, 0.3, 1.0, 0.3, 2e-3)
    return np.concatenate([w.force_x_n, w.force_z_n, w.torque_y_nm, w.work_in_j, w.dissipated_j, w.anchor_x_m[0]])


@pytest.mark.parametrize("shaping", [dict(excavation_scale_m=0.3), dict(rate_friction_ref_m_s=2.0),
                                     dict(grouser_count=12), dict(soil_wedge_weight_n_m3=0.0)])
def test_an_effect_switched_off_is_exactly_the_base_model(shaping):
    """Fields that only shape an effect change nothing while it is off: bit for bit."""
    assert Effects(**shaping).active == ()
    np.testing.assert_array_equal(steady_outputs(ROVER.replace(effects=Effects(**shaping))), steady_outputs(ROVER))
    np.testing.assert_array_equal(wheel_outputs(ROVER.replace(effects=Effects(**shaping))), wheel_outputs(ROVER))


def load_controlled_sinkage(p: TireParams, load_n: float, travel_m: float) -> float:
    """Sinkage [m] at which a locked wheel dragged for ``travel_m`` carries ``load_n`` (the load-controlled frame)."""
    grid = np.linspace(0.002, 0.04, 381)
    loads = steady_rolling(p, grid, -np.inf, spin_rate_rad_s=0.17, locked_travel_m=travel_m).load_n
    assert np.all(np.diff(loads) >= 0.0) and loads[-1] > load_n
    return float(np.interp(load_n, loads, grid))


def test_locked_wheel_sinkage_stays_finite_and_approaches_the_saturation():
    """A rigid wheel dragged locked under 21 N (the CMU trials' mean load) sinks deeper as its spokes slide,
    and by at most D: the dug soil lowers the surface under every spoke by D (1 - exp(-j/L)), so at
    saturation it carries the load of the undug wheel D higher. The unbounded slip sinkage digs it out."""
    depth, scale = 0.008, 0.03
    p = ROVER.replace(effects=Effects(excavation_depth_m=depth, excavation_scale_m=scale))
    base = load_controlled_sinkage(ROVER, 21.0, 0.0)
    travel = [0.0, scale, 3 * scale, 10 * scale, 100 * scale, np.inf]
    sink = np.array([load_controlled_sinkage(p, 21.0, t) for t in travel])
    assert sink[0] == pytest.approx(base, rel=1e-6)  # no slide yet, no dig
    assert np.all(np.diff(sink[:-1]) > 0.0) and sink[-1] >= sink[-2] and np.all(sink < base + depth + 1e-4)
    assert sink[-1] == pytest.approx(base + depth, abs=2e-5)  # saturated: exactly D deeper (grid error)
    assert sink[-2] == pytest.approx(base + depth, abs=2e-5)
    assert base + 0.3 * depth < sink[2] < base + depth  # halfway there after a few slip scales
    # the unbounded slip-sinkage law: a dragged locked wheel carries less and less at any sinkage
    dug = ROVER.replace(effects=Effects(slip_sinkage=0.05))
    loads = [float(steady_rolling(dug, 0.03, -np.inf, 0.17, locked_travel_m=t).load_n) for t in (0.1, 0.5, np.inf)]
    assert loads[0] > loads[1] > loads[2] == 0.0


def test_time_stepped_locked_wheel_matches_the_steady_locked_branch():
    """Dragged at constant height, the wheel's load falls as its spokes dig, and settles where the steady pass's
    locked branch puts it after the same travel; the steady pass needs no large braking slip as a stand-in."""
    p = ROVER.replace(effects=Effects(excavation_depth_m=0.01, excavation_scale_m=0.02))
    w = SpokeWheels(p, 1)
    lower(w, 0.02, steps=40)
    r, speed, dt, x = p.radius_m, 0.01, 0.01, 0.0
    for k in range(1, 1001):
        x += speed * dt
        w.step(dt, x, r - 0.02, speed, 0.0, 0.0, 0.0)
        if k in (30, 100, 300, 1000):
            st = steady_rolling(p, 0.02, -np.inf, speed / r, locked_travel_m=x, n_points=1601)
            assert w.force_z_n[0] == pytest.approx(float(st.load_n), rel=5e-3)
            if k >= 300:  # after the spokes' stretch to the bound (~13 mm here), all of them slide
                assert w.force_x_n[0] == pytest.approx(float(st.net_pull_n), rel=5e-3)
    assert 0.3 < w.force_z_n[0] / float(steady_rolling(ROVER, 0.02, -np.inf, 0.17).load_n) < 0.4
    # the old stand-in, a braking slip of -1e4, is the wheel dragged for good; after 0.1 m it is 1.3 % off
    stand_in = float(steady_rolling(p, 0.02, -1e4, speed / r / (1 + 1e4), n_points=1601).load_n)
    now = float(steady_rolling(p, 0.02, -np.inf, speed / r, locked_travel_m=x, n_points=1601).load_n)
    assert stand_in == pytest.approx(float(steady_rolling(p, 0.02, -np.inf, speed / r, n_points=1601).load_n),
                                     rel=1e-4)
    assert abs(now - w.force_z_n[0]) < 0.05 * abs(stand_in - w.force_z_n[0])


def bekker_wedge(z: float, radius: float, phi: float, weight: float, cohesion: float) -> float:
    """R_b = b sin(alpha + phi) / (2 sin alpha cos phi) (2 z c K_c + gamma z² K_gamma), written out."""
    alpha = math.acos(1.0 - z / radius)
    return math.sin(alpha + phi) / (2.0 * math.sin(alpha) * math.cos(phi)) * (cohesion * z + weight * z * z)


def test_soil_wedge_resists_a_dragged_locked_wheel():
    """Bekker's wedge on the wheel's actual sinkage: against the travel, on the hub, no load change."""
    weight, cohesion = 3e5, 400.0
    wedge = ROVER.replace(effects=Effects(soil_wedge_weight_n_m3=weight, soil_wedge_cohesion_n_m2=cohesion))
    a, b = steady_rolling(wedge, 0.02, SLIPS, 0.17), steady_rolling(ROVER, 0.02, SLIPS, 0.17)
    resist = bekker_wedge(0.02, ROVER.radius_m, math.atan(ROVER.mu), weight, cohesion)
    np.testing.assert_allclose(a.net_pull_n - b.net_pull_n, -resist, rtol=1e-12)
    np.testing.assert_allclose(a.load_n, b.load_n, rtol=1e-12)
    assert float(a.net_pull_n[0]) < -ROVER.mu * float(a.load_n[0]) - 0.5 * resist  # beyond mu W: not friction
    # with excavation the actual sinkage is deeper at the same load: the wedge grows with it
    both = wedge.replace(effects=Effects(soil_wedge_weight_n_m3=weight, soil_wedge_cohesion_n_m2=cohesion,
                                         excavation_depth_m=0.006, excavation_scale_m=0.02))
    sink = load_controlled_sinkage(both, 21.0, np.inf)
    locked = steady_rolling(both, sink, -np.inf, 0.17)
    plain = steady_rolling(both.replace(effects=Effects(excavation_depth_m=0.006, excavation_scale_m=0.02)), sink,
                           -np.inf, 0.17)
    assert float(plain.net_pull_n - locked.net_pull_n) == pytest.approx(
        bekker_wedge(sink, ROVER.radius_m, math.atan(ROVER.mu), weight, cohesion), rel=1e-9)
    # the time-stepped wheel: the same resistance when dragged, none at rest
    w = SpokeWheels(wedge, 1)
    lower(w, 0.02, steps=40)
    at_rest = w.force_x_n[0]
    x = 0.0
    for _ in range(300):
        x += 1e-4
        w.step(0.01, x, ROVER.radius_m - 0.02, 0.01, 0.0, 0.0, 0.0)
    plain_w = SpokeWheels(ROVER, 1)
    lower(plain_w, 0.02, steps=40)
    x = 0.0
    for _ in range(300):
        x += 1e-4
        plain_w.step(0.01, x, ROVER.radius_m - 0.02, 0.01, 0.0, 0.0, 0.0)
    assert abs(at_rest) < 1e-9 * w.force_z_n[0]
    assert w.force_x_n[0] - plain_w.force_x_n[0] == pytest.approx(-resist, rel=2e-3)  # 720 spokes: the deepest one
    assert w.bulldozing_dissipation_j[0] > 0.0


def test_grouser_thrust_increases_traction_at_positive_slip():
    """Grousers bear on the soil (Rankine passive pressure): mu -> mu + K_p h n / (2 pi R), capped at sqrt(K_p)
    where the passive wedges of neighbouring grousers meet."""
    height, count = 0.004, 12
    grousers = ROVER.replace(effects=Effects(grouser_height_m=height, grouser_count=count))
    phi = math.atan(ROVER.mu)
    kp = math.tan(math.pi / 4 + phi / 2) ** 2
    kappa = kp * height * count / (2 * math.pi * ROVER.radius_m)
    a, b = steady_rolling(grousers, 0.02, SLIPS, 0.17), steady_rolling(ROVER, 0.02, SLIPS, 0.17)
    driving = SLIPS > 0.1
    assert np.all(a.net_pull_n[driving] > b.net_pull_n[driving] + 0.02 * kappa * b.load_n[driving])
    assert float(a.net_pull_n[-1] - b.net_pull_n[-1]) > 0.5 * kappa * float(b.load_n[-1])  # s = 0.6: most spokes slide
    assert np.all(a.gross_thrust_n[driving] > b.gross_thrust_n[driving])
    assert float(a.net_pull_n[0]) == pytest.approx(-(ROVER.mu + kappa) * float(a.load_n[0]), rel=1e-9)
    many = ROVER.replace(effects=Effects(grouser_height_m=height, grouser_count=400))
    locked = steady_rolling(many, 0.02, -np.inf, 0.17)
    assert float(locked.net_pull_n) == pytest.approx(-(ROVER.mu + math.sqrt(kp)) * float(locked.load_n), rel=1e-9)
    w, plain = SpokeWheels(grousers, 1), SpokeWheels(ROVER, 1)
    for wheels in (w, plain):
        lower(wheels, 0.02, steps=40)
        roll(wheels, 0.02, 0.5, 0.17, 3.0, 5e-3)
    assert w.force_x_n[0] > plain.force_x_n[0] + 0.1 * kappa * plain.force_z_n[0]


def test_new_effect_fields_are_validated_by_name():
    with pytest.raises(ParameterError, match=r"effects.grouser_count.*must be >= 1"):
        Effects(grouser_height_m=0.01)
    with pytest.raises(ParameterError, match=r"effects.grouser_count.*whole number"):
        Effects(grouser_height_m=0.01, grouser_count=2.5)
    with pytest.raises(ParameterError, match=r"effects.excavation_scale_m.*\(0, inf\)"):
        Effects(excavation_scale_m=0.0)
    with pytest.raises(ParameterError, match=r"effects.soil_wedge_weight_n_m3"):
        Effects(soil_wedge_weight_n_m3=-1.0)
    with pytest.raises(ParameterError, match=r"effects.excavation_depth_m.*must be a number"):
        Effects(excavation_depth_m="deep")
    e = Effects(excavation_depth_m=0.01, soil_wedge_cohesion_n_m2=100.0, grouser_height_m=0.01, grouser_count=8)
    assert e.candidates == ("excavation", "soil_wedge", "grouser_thrust")
    assert e.active == ("excavation_depth_m", "soil_wedge_cohesion_n_m2", "grouser_height_m")
    assert TireParams.from_mapping({**ROVER.to_mapping(), "effects.grouser_count": 8,
                                    "effects.grouser_height_m": 0.01}).effects.grouser_count == 8


def test_load_deflection_follows_the_nonlinear_terrain_spring():
    """Pressing a rigid wheel: W = ∫ k_f⊥ z_ref (pi / z_ref)^n dphi over the patch (Gauss-Legendre here),
    and the continuum pass and the wheel of many spokes agree with it."""
    n = 1.5
    p = tractor(k_w_par=INF, k_w_perp=INF, mu=5.0, effects=Effects(sinkage_exponent=n))
    deflections = np.array([0.01, 0.02, 0.04])
    phi0 = np.arccos(1.0 - deflections / p.radius_m)
    x, wts = np.polynomial.legendre.leggauss(200)
    phi = phi0[:, None] * x
    pen = p.radius_m * np.cos(phi) - (p.radius_m - deflections)[:, None]
    ref = 0.1 * p.radius_m
    closed = phi0 * ((p.k_f_perp * ref * (pen / ref) ** n) @ wts)
    np.testing.assert_allclose(load_deflection(p, deflections).load_n, closed, rtol=2e-5)
    arrays = {**{k: getattr(p, k) for k in ("radius_m", "k_w_par", "k_w_perp", "k_f_par", "k_f_perp", "mu")},
              "effects.sinkage_exponent": np.array([[1.0], [n]])}
    both = load_deflection(arrays, deflections).load_n
    np.testing.assert_allclose(both[1], closed, rtol=2e-5)
    np.testing.assert_allclose(both[0], load_deflection(p.replace(effects=Effects()), deflections).load_n, rtol=1e-14)
    w = SpokeWheels(p.replace(spokes=2880), 1)
    lower(w, 0.02)
    assert w.force_z_n[0] == pytest.approx(closed[1], rel=2e-3)
