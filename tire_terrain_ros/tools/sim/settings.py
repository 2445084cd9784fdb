"""The MuJoCo bridge's parameters: its own settings, the vehicle, and the tyre node's reading of the rest.

The bridge reads the same parameter files as the tyre node and interprets the node's
parameters with the node's own reader (:func:`node_config_of`), so both agree on every
wheel, joint, frame and topic by construction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from ...model import INF, VARIANTS, ParameterError
from ...model.config import TIRE_PREFIX
from ...ros.node_params import NodeConfig, read_config, tire_defaults
from .scenarios import SCENARIOS, Scenario, build
from .vehicle import CORNERS, VehicleParams, check_wheel_radius, vehicle_values

_NS = 1_000_000_000
MODES = ("lockstep", "free")

#: The bridge's own parameters: default and description (vehicle.* and the node's come from the files).
SETTINGS: dict[str, tuple[str | float | int, str]] = {
    "mode": ("lockstep", "lockstep (the node on use_sim_time, driven by /clock) or free (real time)"),
    "scenario": ("external", f"one of {', '.join(SCENARIOS)}"),
    "duration_s": (0.0, "length of the run [s]; 0 = the scenario's default (external: until stopped)"),
    "speed_m_s": (0.2, "forward speed of straight, brake and turn [m/s]"),
    "yaw_rate_rad_s": (0.2, "turn: yaw rate whose skid-steer wheel speeds are commanded (left > 0) [rad/s]"),
    "drawbar_ratio": (0.1, "drawbar pull of straight as a share of the vehicle's weight"),
    "slope_deg": (15.0, "slope of the slope scenario, rising ahead of the rover [deg]"),
    "max_speed_m_s": (5.0, "largest forward speed /cmd_vel may ask for [m/s]"),
    "run_dir": ("", "folder for trace.npz, summary.json and the plots; '' = write nothing"),
    "start_timeout_s": (30.0, "wait this long for the node's topics and first wrench [s]"),
    "step_timeout_s": (5.0, "lock-step: give up when a step's wrenches take longer [s]"),
    "state_divisor": (5, "free: publish the hub state every this many physics steps"),
    "terrain_frame": ("terrain", "frame of the hub positions (the terrain surface, z along its normal)"),
}


@dataclass(frozen=True)
class Settings:
    mode: str
    scenario: Scenario
    max_speed_m_s: float
    run_dir: str
    start_timeout_s: float
    step_timeout_s: float
    state_divisor: int
    terrain_frame: str


def node_config_of(flat: Mapping[str, object]) -> NodeConfig:
    """The tyre node's reading of these parameters (its declared defaults filled in)."""
    values: dict[str, object] = {f"{TIRE_PREFIX}{k}": v for k, v in tire_defaults().items()}
    for key in VARIANTS.get(flat.get(f"{TIRE_PREFIX}variant", ""), ()):
        values[f"{TIRE_PREFIX}{key}"] = INF
    values.update(flat)
    return read_config(values)


def _number(flat: Mapping[str, object], name: str, low: float = 0.0, integer: bool = False) -> float:
    value = flat.get(name, SETTINGS[name][0])
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not math.isfinite(value) or value < low:
        raise ParameterError(name, value, f"must be {'an integer' if integer else 'a finite number'} >= {low:g}")
    return value


def read_settings(flat: Mapping[str, object]) -> tuple[Settings, NodeConfig, VehicleParams]:
    """Validate the bridge's parameters.

    Raises:
        ParameterError: naming the parameter and its value.
    """
    cfg = node_config_of(flat)
    if len(cfg.wheels) != len(CORNERS):
        raise ParameterError("wheels", [w.name for w in cfg.wheels],
                             f"the rover has {len(CORNERS)} wheels: {', '.join(CORNERS)} (in that order)")
    if cfg.publish_divisor != 1:
        raise ParameterError("publish_divisor", cfg.publish_divisor, "the rover needs a wrench every step: set 1")
    period = _NS / cfg.rate_hz
    if abs(period - round(period)) > 1e-6:
        raise ParameterError("rate_hz", cfg.rate_hz, "lock-step needs a step of whole nanoseconds (e.g. 1000, 500)")
    for wheel in cfg.wheels:
        if not wheel.height_topic or wheel.height_source != "odometry":
            raise ParameterError(f"{wheel.name}.height_topic", wheel.height_topic,
                                 "the rover publishes each hub's height as nav_msgs/Odometry: set the topic and "
                                 "height_source odometry (config/rover_wheels.yaml does)")
    vehicle = VehicleParams.from_mapping(vehicle_values(flat))
    for wheel in cfg.wheels:
        check_wheel_radius(vehicle, wheel.tire.radius_m, wheel.name)
    mode = flat.get("mode", SETTINGS["mode"][0])
    if mode not in MODES:
        raise ParameterError("mode", mode, f"must be one of {', '.join(MODES)}")
    name = flat.get("scenario", SETTINGS["scenario"][0])
    scenario = build(name, _number(flat, "duration_s"), _number(flat, "speed_m_s"), _number(flat, "drawbar_ratio"),
                     flat.get("slope_deg", SETTINGS["slope_deg"][0]), vehicle.weight_n,
                     flat.get("yaw_rate_rad_s", SETTINGS["yaw_rate_rad_s"][0]))
    run_dir = flat.get("run_dir", "")
    frame = flat.get("terrain_frame", SETTINGS["terrain_frame"][0])
    if not isinstance(run_dir, str) or not isinstance(frame, str) or not frame:
        raise ParameterError("run_dir" if not isinstance(run_dir, str) else "terrain_frame",
                             run_dir if not isinstance(run_dir, str) else frame, "must be a string (frame: non-empty)")
    return Settings(mode=mode, scenario=scenario, max_speed_m_s=float(_number(flat, "max_speed_m_s")),
                    run_dir=run_dir, start_timeout_s=float(_number(flat, "start_timeout_s")),
                    step_timeout_s=float(_number(flat, "step_timeout_s")),
                    state_divisor=int(_number(flat, "state_divisor", 1, integer=True)), terrain_frame=frame), \
        cfg, vehicle


