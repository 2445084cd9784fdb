"""Steady test-bed tables and recorded runs with a known cause, for the diagnosis tests.

A CMU-like design: a small rigid wheel in sand, the load imposed (varying 18-26 N
between trials, as on the CMU bed), seven slip levels, four repeats each spread
over test days, run in a shuffled order. The truth is the base spoke model in the
load frame, optionally with a model effect (an in-library cause) and with causes
no candidate has: a drift of the tractive-force sensor with run order, or a
sensor zero that differs per test day. Noise: 0.3 N on the tractive force, 0.5 mm
on the sinkage. The recorded run (:func:`series_run`) is a wheel rolling over a
wavy surface, written as the node's input topics and a measured wrench.
"""
from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from tire_terrain_ros.model import SpokeWheels, TireParams
from tire_terrain_ros.model.effects import Effects, Observation
from tire_terrain_ros.model.steady import param_arrays
from tire_terrain_ros.bag import BagWriter
from tire_terrain_ros.tools.diagnose.measured import steady_rows
from tire_terrain_ros.tools.ident.frames import solve_deflection, thesis_slip

RADIUS = 0.058
TRUTH = TireParams(radius_m=RADIUS, spokes=360, k_w_par=math.inf, k_w_perp=math.inf, k_f_par=900.0,
                   k_f_perp=3000.0, mu=0.5)
SLIP_INDEX = (-0.7, -0.5, -0.2, 0.0, 0.2, 0.5, 0.75)
REPEATS = 4
DAYS = tuple(f"2021-03-{d:02d}" for d in (1, 2, 3, 4, 5, 8, 9, 10))
NOISE_FX_N = 0.3
NOISE_SINKAGE_M = 5e-4
COLUMNS = ("test_date", "trial_num", "trial_id", "trial_index", "slip_ratio", "rim_speed_m_s", "carriage_speed_m_s",
           "load_N", "tractive_force_N", "sinkage_m")
CONFIG = """/**:
  ros__parameters:
    wheels: [wheel]
    tire:
      variant: rigid-on-compliant
      radius_m: 0.058
      spokes: 360
      k_f_par: 1200.0
      k_f_perp: 2500.0
      mu: 0.6
"""


def steady_table(path: Path, seed: int, effects: Effects | None = None, drift_n_per_trial: float = 0.0,
                 day_offsets_n: float = 0.0, day_sinkage_zero_m: float = 0.0, fx_offset_n: float = 0.0) -> Path:
    """Write a steady CSV in the CMU columns; returns its path.

    Args:
        path: CSV to write.
        seed: seed of loads, order and noise.
        effects: a model effect in the truth (in-library cause).
        drift_n_per_trial: tractive-force sensor drift per trial of the run order [N] (no candidate has it).
        day_offsets_n: spread of a per-test-day tractive-force zero [N] (no candidate has it).
        day_sinkage_zero_m: spread of a per-test-day sinkage zero [m] (the sand levelled anew each day).
        fx_offset_n: a constant zero error of the tractive-force sensor [N] (the offset candidate's cause).
    """
    rng = np.random.default_rng(seed)
    slips = np.repeat(SLIP_INDEX, REPEATS)
    n = slips.size
    carriage = 0.01
    rim = np.where(slips >= 0, carriage / (1.0 - slips), carriage * (1.0 + slips))
    order = rng.permutation(n)
    days = np.array(DAYS)[np.minimum(order * len(DAYS) // n, len(DAYS) - 1)]
    load = rng.uniform(18.0, 26.0, n)
    truth = TRUTH if effects is None else TRUTH.replace(effects=effects)
    model = {**param_arrays(truth), **{f"effects.{k}": v for k, v in truth.effects.to_mapping().items()}}
    delta, forces, _ = solve_deflection(model, load, thesis_slip(slips), rim / RADIUS, 401)
    delta = delta.ravel()
    fx = forces["fx"].ravel() + rng.normal(0.0, NOISE_FX_N, n) + drift_n_per_trial * order + fx_offset_n
    if day_offsets_n:
        zero = {d: rng.normal(0.0, day_offsets_n) for d in DAYS}
        fx = fx + np.array([zero[d] for d in days])
    sinkage = delta + rng.normal(0.0, NOISE_SINKAGE_M, n)
    if day_sinkage_zero_m:
        level = {d: rng.normal(0.0, day_sinkage_zero_m) for d in DAYS}
        sinkage = sinkage + np.array([level[d] for d in days])
    trial_num = np.zeros(n, dtype=int)
    for d in DAYS:
        sel = np.flatnonzero(days == d)
        trial_num[sel[np.argsort(order[sel])]] = np.arange(1, sel.size + 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for k in np.argsort(order):
            w.writerow([days[k], trial_num[k], f"{days[k]}/{trial_num[k]}", order[k] + 1, f"{slips[k]:.4f}",
                        f"{rim[k]:.6f}", f"{carriage:.6f}", f"{load[k]:.5f}", f"{fx[k]:.5f}", f"{sinkage[k]:.7f}"])
    return path


def config(path: Path) -> Path:
    """The base config the diagnosis starts from (stiffnesses and mu off the truth)."""
    path.write_text(CONFIG)
    return path


SERIES_CONFIG = """/**:
  ros__parameters:
    wheels: [wheel]
    tire:
      variant: rigid-on-compliant
      radius_m: 0.3
      spokes: 360
      k_f_par: 4.0e4
      k_f_perp: 9.0e4
      mu: 0.6
    wheel:
      joint_name: wheel_joint
      twist_topic: /wheel/hub_twist
      height_topic: /wheel/hub_odom
      height_source: odometry
"""
SERIES_TRUTH = TireParams(radius_m=0.3, spokes=360, k_w_par=math.inf, k_w_perp=math.inf, k_f_par=5.0e4,
                          k_f_perp=1.2e5, mu=0.7)
WRENCH = "/wheel/measured_wrench"


def series_run(folder: Path, seed: int, lag_s: float = 0.0, duration_s: float = 6.0, rate_hz: float = 50.0
               ) -> tuple[Path, Path]:
    """Write an MCAP bag of a wheel rolling over a wavy surface (the node's inputs and a measured wrench)
    and its config; the measured wrench is the model's, optionally through a first-order lag, plus 1 %
    noise. Returns (bag, config)."""
    rng = np.random.default_rng(seed)
    p = SERIES_TRUTH
    r = p.radius_m
    dt = 0.002
    t = np.arange(0.0, duration_s + 1e-12, dt)
    u = r * 2.5 * (1.0 + 0.25 * np.sin(2 * np.pi * t / duration_s))
    slip = 0.1 + 0.25 * np.sin(2 * np.pi * t / (0.7 * duration_s))
    omega = u / (r * (1.0 - slip))
    env = np.clip(t / 1.0, 0, 1) ** 2 * np.clip((duration_s - t) / 0.8, 0, 1) ** 2
    depth = -0.05 * r + env * (0.08 * r * (1.0 + 0.2 * np.sin(2 * np.pi * 1.5 * t)) + 0.05 * r)
    height = r - depth
    vz = np.gradient(height, t)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * dt)])
    spin = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * dt)])
    wheels = SpokeWheels([p])
    forces = np.zeros((3, t.size))
    wheels.reset(x[0], height[0], spin[0], u[0], vz[0], omega[0])
    for j in range(1, t.size):
        wheels.step(dt, x[j], height[j], u[j], vz[j], spin[j], omega[j])
        forces[:, j] = wheels.force_x_n[0], wheels.force_z_n[0], wheels.torque_y_nm[0]
    if lag_s > 0:
        forces = Observation(lag_s=lag_s).apply(forces, t)
    load = float(np.median(forces[1][height < r]))
    noise = np.array([0.01 * load, 0.01 * load, 0.01 * load * r])
    folder.mkdir(parents=True, exist_ok=True)
    bag = folder / f"run{seed}"
    types = {"/joint_states": "sensor_msgs/msg/JointState", "/wheel/hub_twist": "geometry_msgs/msg/TwistStamped",
             "/wheel/hub_odom": "nav_msgs/msg/Odometry", WRENCH: "geometry_msgs/msg/WrenchStamped"}
    t0 = 1_700_000_000_000_000_000
    with BagWriter(bag, overwrite=True) as writer:
        for topic, type_name in types.items():
            writer.add_topic(topic, type_name)
        for i in range(0, t.size, max(1, int(round(1.0 / (rate_hz * dt))))):
            ns = t0 + int(round(t[i] * 1e9))
            stamp = Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
            js = JointState(name=["wheel_joint"], position=[float(spin[i])], velocity=[float(omega[i])])
            js.header.stamp = stamp
            writer.write("/joint_states", js, ns)
            tw = TwistStamped()
            tw.header.stamp = stamp
            tw.twist.linear.x, tw.twist.linear.z = float(u[i]), float(vz[i])
            writer.write("/wheel/hub_twist", tw, ns)
            od = Odometry()
            od.header.stamp = stamp
            od.pose.pose.position.x, od.pose.pose.position.z = float(x[i]), float(height[i])
            writer.write("/wheel/hub_odom", od, ns)
            wr = WrenchStamped()
            wr.header.stamp = stamp
            fx, fz, ty = forces[:, i] + rng.normal(0.0, noise)
            wr.wrench.force.x, wr.wrench.force.z, wr.wrench.torque.y = float(fx), float(fz), float(ty)
            writer.write(WRENCH, wr, ns)
    config = folder / f"run{seed}.yaml"
    config.write_text(SERIES_CONFIG)
    return bag, config


#: Side-force noise of :func:`yawed_rows` [N].
NOISE_FY_N = 0.3
YAWED_ANGLES_DEG = (15.0, 30.0, 45.0, 60.0)
YAWED_SLIP_INDEX = (-0.5, 0.0, 0.5)


def yawed_rows(seed: int, effects: Effects | None = None, repeats: int = 3):
    """Steady trials at slip angles 15-60 deg with their side force: the truth (base model, optionally with an
    effect) in the load frame at the heading speed U = V cos(alpha), with noise; a :class:`Measured`."""
    rng = np.random.default_rng(seed)
    grid = [(a, s) for a in YAWED_ANGLES_DEG for s in YAWED_SLIP_INDEX for _ in range(repeats)]
    angle = np.radians([a + rng.normal(0.0, 0.3) for a, _ in grid])
    index = np.array([s for _, s in grid])
    n = index.size
    slip = thesis_slip(index)
    rim = np.full(n, 0.01)
    order = rng.permutation(n)
    days = np.array(DAYS[:6])[np.minimum(order * 6 // n, 5)]
    load = rng.uniform(18.0, 26.0, n)
    truth = TRUTH if effects is None else TRUTH.replace(effects=effects)
    model = {**param_arrays(truth), **{f"effects.{k}": v for k, v in truth.effects.to_mapping().items()}}
    delta, forces, _ = solve_deflection(model, load, slip, rim / RADIUS, 401, slip_angle_rad=angle)
    fx = forces["fx"].ravel() + rng.normal(0.0, NOISE_FX_N, n)
    fy = forces["fy"].ravel() + rng.normal(0.0, NOISE_FY_N, n)
    sinkage = delta.ravel() + rng.normal(0.0, NOISE_SINKAGE_M, n)
    carriage = rim * (1.0 - slip) / np.cos(angle)  # U = V cos(alpha) = R omega (1 - s)
    labels = {"test_date": days, "trial_id": np.array([f"t{k}" for k in range(n)])}
    m = steady_rows(index, load, fx, sinkage, RADIUS, name="yawed", source="generated", labels=labels,
                    rim_speed_m_s=rim, carriage_speed_m_s=carriage, run_order=order.astype(float))
    return replace(m, slip=slip, values={**m.values, "side_force": fy}, slip_angle_rad=angle)
