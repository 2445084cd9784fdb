"""Time-series datasets (rosbag2 MCAP) with withheld mechanisms: the base spoke wheel, a rig and its sensor.

A rigid wheel rolls over compliant terrain for a few seconds with a varying
speed, slip and sinkage. The truth is the base time-stepped wheel
(:class:`~tire_terrain_ros.model.SpokeWheels`, 360 spokes, effects off, no
damping) driven by what the rig really does; the bag holds what the rig's
sensors report: the joint state, the hub twist and odometry, and a measured
``WrenchStamped``. Mechanisms (:data:`~.catalogue.MECHANISMS`):

- ``sensor_bias``: a zero error per channel that drifts by +-10 % over the run;
- ``sensor_dynamics``: a transport delay, then a critically damped second-order
  sensor (two equal real poles);
- ``load_crosstalk``: the load channel reads load + kappa x traction;
- ``runout``: an eccentric rim (eccentricity e, phase) lowers the contact by
  e cos(spin + phase), which the hub odometry never sees;
- ``soft_patch``: the terrain stiffness changes by a factor 1 + a exp(-((x - x0)/w)^2)
  over a stretch of the track.

Sizes are drawn as impacts beyond what a refit of the base takes up, like the
steady datasets (:mod:`.steady`).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, TypedDict

import numpy as np
from numpy.typing import NDArray

from ....model import INF, SpokeWheels, TireParams
from .catalogue import MECHANISMS, SERIES
from .steady import IMPACT_RANGE, Plain, TruthCase, impact

Array = NDArray[np.float64]

TRUTH_DT_S = 0.002
NOISE_SHARE = 0.01
WRENCH_TOPIC = "/wheel/measured_wrench"
TOPICS = {"/joint_states": "sensor_msgs/msg/JointState", "/wheel/hub_twist": "geometry_msgs/msg/TwistStamped",
          "/wheel/hub_odom": "nav_msgs/msg/Odometry", WRENCH_TOPIC: "geometry_msgs/msg/WrenchStamped"}
CALIBRATION_GRID = 10


@dataclass(frozen=True)
class Run:
    """What the rig does, on the truth's time grid (all (T,) arrays, SI)."""

    params: TireParams
    t: Array
    x: Array
    height: Array
    vx: Array
    vz: Array
    spin: Array
    omega: Array


def design(rng: np.random.Generator, duration_s: float) -> Run:
    """A random run: speed, slip and sinkage vary slowly; the wheel enters and leaves the terrain."""
    r = float(rng.uniform(0.1, 0.4))
    k = float(np.exp(rng.uniform(math.log(2e4), math.log(2e5)))) * r / 0.3
    params = TireParams(r, 360, INF, INF, k * float(rng.uniform(0.3, 1.2)), k, float(rng.uniform(0.4, 0.8)))
    t = np.arange(0.0, duration_s + 1e-12, TRUTH_DT_S)
    u = r * rng.uniform(1.5, 4.0) * (1.0 + 0.25 * np.sin(2 * np.pi * t / duration_s))
    ph = rng.uniform(0, 2 * np.pi, 2)
    slip = 0.08 + 0.3 * np.sin(2 * np.pi * t / (0.7 * duration_s) + ph[0]) + 0.1 * np.sin(2 * np.pi * t / 1.3 + ph[1])
    omega = u / (r * (1.0 - slip))
    d0, a, f = r * rng.uniform(0.05, 0.12), rng.uniform(0.15, 0.3), rng.uniform(0.8, 2.5)
    ramp_in, ramp_out = np.clip(t / 1.0, 0, 1), np.clip((duration_s - t) / 0.8, 0, 1)
    env = (3 * ramp_in ** 2 - 2 * ramp_in ** 3) * (3 * ramp_out ** 2 - 2 * ramp_out ** 3)
    depth = -0.05 * r + env * (d0 * (1.0 + a * np.sin(2 * np.pi * f * t)) + 0.05 * r)
    height = r - depth
    x = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(t))])
    spin = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])
    return Run(params, t, x, height, u, np.gradient(height, t), spin, omega)


def simulate(run: Run, params: list[TireParams] | None = None, height_shift: Array | None = None,
             stiffness_factor: Callable[[Array], Array] | None = None) -> dict[str, Array]:
    """Forces (wheels, T) of the base wheel, one wheel per parameter set.

    ``height_shift`` (wheels, T) moves each wheel's true hub height (runout);
    ``stiffness_factor`` maps the track position x (T,) to a factor per wheel (wheels,)
    on both terrain stiffnesses (soft patch).
    """
    params = list(params or [run.params])
    if any(p.effects.active or p.c1 or p.c2 for p in params):
        raise ValueError("the series truth runs the base wheel only (no effects, no damping)")
    n_w, n = len(params), len(run.t)
    shift = np.zeros((n_w, n)) if height_shift is None else np.broadcast_to(height_shift, (n_w, n))
    dshift = np.gradient(shift, run.t, axis=1)
    wheels = SpokeWheels(params)
    out = np.zeros((3, n_w, n))
    wheels.reset(run.x[0], run.height[0] + shift[:, 0], run.spin[0], run.vx[0], run.vz[0] + dshift[:, 0],
                 run.omega[0])
    for j in range(1, n):
        if stiffness_factor is not None:
            f = stiffness_factor(run.x[j])
            wheels.set_params([p.replace(k_f_par=p.k_f_par * fi, k_f_perp=p.k_f_perp * fi) for p, fi in zip(params, f)])
        wheels.step(float(run.t[j] - run.t[j - 1]), np.full(n_w, run.x[j]), run.height[j] + shift[:, j],
                    np.full(n_w, run.vx[j]), run.vz[j] + dshift[:, j], np.full(n_w, run.spin[j]),
                    np.full(n_w, run.omega[j]))
        out[0, :, j], out[1, :, j], out[2, :, j] = wheels.force_x_n, wheels.force_z_n, wheels.torque_y_nm
    return {"fx": out[0], "fz": out[1], "ty": out[2]}


def delay_second_order(t: Array, values: Array, delay_s: float, tau_s: float) -> Array:
    """A pure delay, then two equal first-order poles of time constant ``tau_s`` (exact per step), along axis -1."""
    v = np.atleast_2d(values)
    y = np.stack([np.interp(t - delay_s, t, row) for row in v])
    alpha = 1.0 - np.exp(-np.diff(t, prepend=t[0]) / max(tau_s, 1e-9))
    for _ in range(2):
        out = np.empty_like(y)
        state = y[:, 0].copy()
        for i in range(t.size):
            state = state + alpha[i] * (y[:, i] - state)
            out[:, i] = state
        y = out
    return y.reshape(np.shape(values))


# ----------------------------------------------------------------------------- mechanisms


class SeriesShape(TypedDict, total=False):
    """What is drawn of a time-series mechanism besides its magnitude (the keys depend on the mechanism)."""

    phase: float        # runout: phase of the hub's height error on the spin angle [rad]
    sign: float         # soft patch (+1 stiffer, -1 softer) or load crosstalk: +1 or -1
    x0_m: float         # soft patch: centre along the track [m]
    width_m: float      # soft patch: width of its Gaussian profile [m]
    dir: list[float]    # sensor bias: unit direction (fx, fz, ty) of the zero error
    delay_share: float  # sensor dynamics: share of the lag that is a pure delay (the rest: two first-order poles)


def _physical(name: str, run: Run, shape: SeriesShape, m: Array) -> dict[str, Array]:
    """Forces (len(m), T) with a physical mechanism at magnitudes m."""
    p = [run.params] * m.size
    if name == "runout":
        return simulate(run, p, height_shift=-m[:, None] * np.cos(run.spin[None, :] + shape["phase"]))
    if name == "soft_patch":
        return simulate(run, p, stiffness_factor=lambda x: np.maximum(
            1.0 + shape["sign"] * m * math.exp(-((x - shape["x0_m"]) / shape["width_m"]) ** 2), 0.05))
    raise ValueError(name)


def _measure(name: str, run: Run, shape: SeriesShape, m: Array, f: dict[str, Array], load: float
             ) -> dict[str, Array]:
    """Sensor readings (len(m), T) of forces f (1 or len(m), T) with a sensor mechanism at magnitudes m."""
    mm = m[:, None]
    f = {c: np.broadcast_to(v, (m.size, run.t.size)) for c, v in f.items()}
    if name == "sensor_bias":   # m: the zero error's size as a share of the median load
        drift = load * (1.0 + 0.2 * (run.t / run.t[-1] - 0.5))
        d = shape["dir"]
        return {"fx": f["fx"] + mm * d[0] * drift, "fz": f["fz"] + mm * d[1] * drift,
                "ty": f["ty"] + mm * d[2] * run.params.radius_m * drift}
    if name == "load_crosstalk":
        return {**f, "fz": f["fz"] + shape["sign"] * mm * f["fx"]}
    if name == "sensor_dynamics":
        share = shape["delay_share"]
        return {c: np.stack([delay_second_order(run.t, f[c][i], share * mi, 0.5 * (1 - share) * mi)
                             for i, mi in enumerate(m)]) for c in f}
    raise ValueError(name)


PHYSICAL = ("runout", "soft_patch")
SENSOR = ("sensor_bias", "load_crosstalk", "sensor_dynamics")
RANGES = {"runout": (1e-4, 0.08), "soft_patch": (1e-3, 0.9), "sensor_bias": (1e-4, 0.5),
          "load_crosstalk": (1e-3, 0.35), "sensor_dynamics": (1e-3, 0.3)}
assert set(PHYSICAL + SENSOR) == {m for m, v in MECHANISMS.items() if SERIES in v.kinds}


def _shape(name: str, rng: np.random.Generator, run: Run) -> SeriesShape:
    if name == "runout":
        return {"phase": float(rng.uniform(0, 2 * np.pi))}
    if name == "soft_patch":
        span = float(run.x[-1] - run.x[0])
        return {"sign": 1.0 if rng.random() < 0.4 else -1.0, "x0_m": float(run.x[0] + span * rng.uniform(0.3, 0.7)),
                "width_m": span * float(rng.uniform(0.08, 0.2))}
    if name == "sensor_bias":
        v = rng.normal(size=3)
        return {"dir": (v / np.linalg.norm(v)).tolist()}
    if name == "load_crosstalk":
        return {"sign": 1.0 if rng.random() < 0.5 else -1.0}
    return {"delay_share": float(rng.uniform(0.3, 0.7))}


def _stack(f: dict[str, Array], idx: NDArray[np.intp], sig: dict[str, float]) -> Array:
    return np.concatenate([f[c][:, idx] / sig[c] for c in ("fx", "fz", "ty")], axis=-1)


def _calibrate(name: str, run: Run, shape: SeriesShape, clean: dict[str, Array], basis: Array,
               idx: NDArray[np.intp], sig: dict[str, float], load: float, target: float) -> tuple[float, float]:
    lo, hi = RANGES[name]
    grid = np.geomspace(lo, hi, CALIBRATION_GRID)
    forces = _physical(name, run, shape, grid) if name in PHYSICAL else _measure(name, run, shape, grid, clean, load)
    imp = impact(_stack(forces, idx, sig) - _stack(clean, idx, sig), basis)
    imp = np.where(np.isfinite(imp), imp, 0.0)
    above = np.flatnonzero(imp >= target)
    if not above.size:
        k = int(np.argmax(imp))
        return float(grid[k]), float(imp[k])
    k = int(above[0])
    if k == 0:
        return float(grid[0]), float(imp[0])
    t = (math.log(target) - math.log(max(imp[k - 1], 1e-12))) / (math.log(imp[k]) - math.log(max(imp[k - 1], 1e-12)))
    m = math.exp(math.log(grid[k - 1]) + min(max(t, 0.0), 1.0) * (math.log(grid[k]) - math.log(grid[k - 1])))
    return float(m), float(target)


def make_series_case(name: str, seed: int, mechanisms: tuple[str, ...], data_dir: Path, label_dir: Path,
                     duration_s: float = 8.0, rate_hz: float = 50.0, noisy: bool = True) -> TruthCase:
    """Write an MCAP bag (the node's inputs and a measured wrench) and a config; the label apart.

    ``noisy=False`` writes the exact wrench (sizes are still drawn against the noise).
    """
    unknown = [m for m in mechanisms if m not in RANGES]
    if unknown:
        raise ValueError(f"not a time-series truth mechanism: {unknown} (known: {sorted(RANGES)})")
    if sum(m in PHYSICAL for m in mechanisms) > 1:
        raise ValueError(f"at most one physical time-series mechanism per case (got {list(mechanisms)})")
    rng = np.random.default_rng(seed)
    run = design(rng, duration_s)
    p = run.params
    base = simulate(run, [p, p.replace(k_f_par=p.k_f_par * 1.1), p.replace(k_f_perp=p.k_f_perp * 1.05),
                          p.replace(mu=p.mu + 0.02)])
    clean = {c: v[:1] for c, v in base.items()}
    contact = run.height < p.radius_m
    load = float(np.median(clean["fz"][0][contact])) if contact.any() else 1.0
    sig = {"fx": NOISE_SHARE * load, "fz": NOISE_SHARE * load, "ty": NOISE_SHARE * load * p.radius_m}
    step = max(1, int(round(1.0 / (rate_hz * TRUTH_DT_S))))
    idx = np.arange(0, run.t.size, step)
    ref = _stack(clean, idx, sig)
    basis = np.stack([_stack({c: v[k:k + 1] for c, v in base.items()}, idx, sig)[0] - ref[0] for k in (1, 2, 3)],
                     axis=1)
    drawn: dict[str, dict[str, Plain]] = {}
    order = sorted(mechanisms, key=lambda m: (m not in PHYSICAL, m))
    truth = clean
    for mech in order:
        shape = _shape(mech, rng, run)
        target = float(rng.uniform(*IMPACT_RANGE))
        m, got = _calibrate(mech, run, shape, clean, basis, idx, sig, load, target)
        drawn[mech] = {"magnitude": m, "impact_target": target, "impact": got, **shape}
        if mech in PHYSICAL:   # the physics first, then what the sensor makes of it
            truth = _physical(mech, run, shape, np.array([m]))
        else:
            truth = _measure(mech, run, shape, np.array([m]), truth, load)
    measured = {c: v[0, idx] + (1.0 if noisy else 0.0) * rng.normal(0.0, sig[c], idx.size) for c, v in truth.items()}
    bag = data_dir / name
    data_dir.mkdir(parents=True, exist_ok=True)
    label_dir.mkdir(parents=True, exist_ok=True)
    _write_bag(bag, run, idx, measured, rng)
    config = data_dir / f"{name}.yaml"
    config.write_text(_config(run, rng))
    label = label_dir / f"{name}.json"
    label.write_text(json.dumps({"case": name, "kind": "series", "seed": seed, "mechanisms": list(mechanisms),
                                 "parameters": drawn, "truth_params": p.to_mapping(), "noise": sig,
                                 "duration_s": duration_s, "rate_hz": rate_hz, "noisy": noisy}, indent=1,
                                default=float))
    return TruthCase(name, "series", tuple(mechanisms), bag, config, label)


def _config(run: Run, rng: np.random.Generator) -> str:
    import yaml

    p = run.params
    tire = {"variant": "rigid-on-compliant", "radius_m": p.radius_m, "spokes": 360,
            "k_f_par": float(p.k_f_par * math.exp(rng.uniform(-0.7, 0.7))),
            "k_f_perp": float(p.k_f_perp * math.exp(rng.uniform(-0.7, 0.7))),
            "mu": float(min(max(p.mu * math.exp(rng.uniform(-0.4, 0.4)), 0.1), 1.5))}
    wheel = {"joint_name": "wheel_joint", "twist_topic": "/wheel/hub_twist", "height_topic": "/wheel/hub_odom",
             "height_source": "odometry"}
    doc = {"/**": {"ros__parameters": {"wheels": ["wheel"], "tire": tire, "wheel": wheel}}}
    return "# rig wheel; terrain values are a first guess\n" + yaml.safe_dump(doc, sort_keys=False)


def _write_bag(bag: Path, run: Run, idx: NDArray[np.intp], measured: dict[str, Array],
               rng: np.random.Generator) -> None:
    """The rig's topics at the sample times; 2 % of the inputs and 3 % of the wrenches missing."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from ....bag import BagWriter

    t0 = 1_700_000_000_000_000_000
    r = run.params.radius_m

    def stamp(ns: int) -> Time:
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    with BagWriter(bag, overwrite=True) as writer:
        for topic, type_name in TOPICS.items():
            writer.add_topic(topic, type_name)
        for k, i in enumerate(idx):
            ns = t0 + int(round(run.t[i] * 1e9))
            if rng.random() > 0.02:
                js = JointState(name=["wheel_joint"], position=[float(run.spin[i])], velocity=[float(run.omega[i])])
                js.header.stamp = stamp(ns)
                writer.write("/joint_states", js, ns)
                tw = TwistStamped()
                tw.header.stamp, tw.header.frame_id = stamp(ns), "wheel_hub"
                tw.twist.linear.x, tw.twist.linear.z = float(run.vx[i]), float(run.vz[i])
                writer.write("/wheel/hub_twist", tw, ns)
                od = Odometry()
                od.header.stamp, od.header.frame_id = stamp(ns), "terrain"
                od.pose.pose.position.x = float(run.x[i])
                od.pose.pose.position.z = float(run.height[i] + rng.normal(0.0, 1e-4 * r))
                writer.write("/wheel/hub_odom", od, ns)
            if rng.random() > 0.03:
                wr = WrenchStamped()
                wr.header.stamp, wr.header.frame_id = stamp(ns), "wheel_hub"
                wr.wrench.force.x = float(measured["fx"][k])
                wr.wrench.force.z = float(measured["fz"][k])
                wr.wrench.torque.y = float(measured["ty"][k])
                writer.write(WRENCH_TOPIC, wr, ns)
