"""Vehicle parameters of the four-wheel rover: mass, geometry, wheels, suspension, motors, hitch.

They live in the vehicle's ROS 2 parameter file next to the tyre, in the bridge node's
own section, so the tyre node never sees them::

    mujoco_rover:
      ros__parameters:
        vehicle:
          mass_kg: 8.6
          wheelbase_m: 0.30
          ...

The body is a uniform box (``body_size_m``) whose centre of mass is ``cog_height_m``
above the ground and ``cog_forward_m`` ahead of the midpoint between the axles. Each
wheel hangs from it on a vertical spring-damper (``suspension_*``) and spins about a
hinge; its motor gives at most ``motor_torque_nm`` either way, for driving and braking.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Mapping

from ...model import ParameterError
from ...model.config import read_params_file

GRAVITY_M_S2 = 9.81
#: Name of the bridge node, and of its section in a parameter file.
BRIDGE_NODE = "mujoco_rover"
VEHICLE_PREFIX = "vehicle."
#: The rover's wheels in the order the bridge uses them: front left, front right, rear left, rear right.
CORNERS = ("front_left", "front_right", "rear_left", "rear_right")

_DOC = {
    "mass_kg": "whole vehicle, wheels included [kg]",
    "wheelbase_m": "front to rear axle [m]",
    "track_m": "left to right wheel centre [m]",
    "wheel_radius_m": "undeformed wheel radius [m]; must equal the tyre's tire.radius_m",
    "wheel_width_m": "wheel width [m] (drawing only)",
    "wheel_mass_kg": "each wheel with its hub, moving on the suspension [kg]",
    "wheel_inertia_kg_m2": "each wheel about its axle [kg m^2]",
    "cog_height_m": "body centre of mass above the ground, wheels undeformed [m]",
    "cog_forward_m": "body centre of mass ahead of the midpoint between the axles [m]",
    "body_length_m": "body box length, for its inertia [m]",
    "body_width_m": "body box width, for its inertia [m]",
    "body_height_m": "body box height, for its inertia [m]",
    "suspension_stiffness_n_m": "vertical spring of each wheel [N/m], preloaded to the static load",
    "suspension_damping_n_s_m": "vertical damper of each wheel [N s/m]",
    "suspension_travel_m": "travel either way from the static position [m]",
    "motor_torque_nm": "largest drive and brake torque of each wheel's motor [N m]",
    "motor_bandwidth_hz": "bandwidth of each wheel-speed loop, the wheel carrying a quarter of the vehicle [Hz]",
    "hitch_height_m": "drawbar hitch above the ground [m]",
    "hitch_behind_rear_m": "drawbar hitch behind the rear axle [m]",
}


@dataclass(frozen=True)
class VehicleParams:
    """A four-wheel vehicle for the MuJoCo bridge; SI units, validated on construction.

    Raises:
        ParameterError: naming ``vehicle.<field>`` and the value.
    """

    mass_kg: float
    wheelbase_m: float
    track_m: float
    wheel_radius_m: float
    wheel_width_m: float
    wheel_mass_kg: float
    wheel_inertia_kg_m2: float
    cog_height_m: float
    body_length_m: float
    body_width_m: float
    body_height_m: float
    suspension_stiffness_n_m: float
    suspension_damping_n_s_m: float
    suspension_travel_m: float
    motor_torque_nm: float
    motor_bandwidth_hz: float
    hitch_height_m: float
    hitch_behind_rear_m: float
    cog_forward_m: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"{VEHICLE_PREFIX}{f.name}", value, "must be a finite number")
            object.__setattr__(self, f.name, float(value))
            if f.name not in ("cog_forward_m", "hitch_height_m", "hitch_behind_rear_m") and value <= 0.0:
                raise ParameterError(f"{VEHICLE_PREFIX}{f.name}", value, "must be > 0")
        for name in ("hitch_height_m", "hitch_behind_rear_m"):
            if getattr(self, name) < 0.0:
                raise ParameterError(f"{VEHICLE_PREFIX}{name}", getattr(self, name), "must be >= 0")
        if abs(self.cog_forward_m) >= 0.5 * self.wheelbase_m:
            raise ParameterError(f"{VEHICLE_PREFIX}cog_forward_m", self.cog_forward_m,
                                 f"must lie between the axles (|value| < wheelbase/2 = {0.5 * self.wheelbase_m:g})")
        if 4.0 * self.wheel_mass_kg >= self.mass_kg:
            raise ParameterError(f"{VEHICLE_PREFIX}wheel_mass_kg", self.wheel_mass_kg,
                                 f"four wheels must weigh less than the vehicle ({self.mass_kg:g} kg)")
        if self.track_m <= self.wheel_width_m:
            raise ParameterError(f"{VEHICLE_PREFIX}track_m", self.track_m,
                                 f"must exceed the wheel width ({self.wheel_width_m:g} m)")
        if self.suspension_travel_m >= self.wheel_radius_m:
            raise ParameterError(f"{VEHICLE_PREFIX}suspension_travel_m", self.suspension_travel_m,
                                 f"must be less than the wheel radius ({self.wheel_radius_m:g} m)")

    @property
    def body_mass_kg(self) -> float:
        """The sprung mass: everything but the four wheels [kg]."""
        return self.mass_kg - 4.0 * self.wheel_mass_kg

    @property
    def weight_n(self) -> float:
        """Weight of the whole vehicle [N]."""
        return self.mass_kg * GRAVITY_M_S2

    def static_loads_n(self) -> tuple[float, float, float, float]:
        """Static wheel loads on level ground in :data:`CORNERS` order [N]: the body's
        weight split by its centre of mass between the axles, plus each wheel's own."""
        front_share = 0.5 + self.cog_forward_m / self.wheelbase_m
        body = self.body_mass_kg * GRAVITY_M_S2
        wheel = self.wheel_mass_kg * GRAVITY_M_S2
        front, rear = 0.5 * body * front_share + wheel, 0.5 * body * (1.0 - front_share) + wheel
        return front, front, rear, rear

    def to_mapping(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> "VehicleParams":
        """Build from field names (without ``vehicle.``).

        Raises:
            ParameterError: an unknown or missing field, or a bad value.
        """
        known = {f.name for f in fields(cls)}
        for key, value in values.items():
            if key not in known:
                raise ParameterError(f"{VEHICLE_PREFIX}{key}", value,
                                     f"unknown vehicle parameter (known: {', '.join(sorted(known))})")
        required = [f.name for f in fields(cls) if f.name != "cog_forward_m"]
        missing = [name for name in required if name not in values]
        if missing:
            raise ParameterError(f"{VEHICLE_PREFIX}{missing[0]}", None, "missing")
        return cls(**dict(values))


def vehicle_doc(name: str) -> str:
    """Description of one vehicle field, for the bridge's parameter descriptors."""
    return _DOC[name]


def vehicle_values(flat: Mapping[str, object]) -> dict[str, object]:
    """The ``vehicle.*`` entries of a flat parameter mapping, unprefixed (unset ones left out)."""
    return {k[len(VEHICLE_PREFIX):]: v for k, v in flat.items() if k.startswith(VEHICLE_PREFIX) and v is not None}


def load_vehicle(path: str | Path) -> VehicleParams:
    """The vehicle of a parameter file (its ``mujoco_rover`` section, over ``/**``).

    Raises:
        ConfigError: the file cannot be read.
        ParameterError: the file has no vehicle, or a bad value.
    """
    values = vehicle_values(read_params_file(path, BRIDGE_NODE))
    if not values:
        raise ParameterError("vehicle", None, f"{path} has no '{BRIDGE_NODE}: ros__parameters: vehicle:' section")
    return VehicleParams.from_mapping(values)


def check_wheel_radius(vehicle: VehicleParams, tire_radius_m: float, wheel: str) -> None:
    """The vehicle's wheels and the tyre model must have one radius.

    Raises:
        ParameterError: naming ``vehicle.wheel_radius_m`` and the tyre's value.
    """
    if abs(vehicle.wheel_radius_m - tire_radius_m) > 1e-9 * tire_radius_m:
        raise ParameterError(f"{VEHICLE_PREFIX}wheel_radius_m", vehicle.wheel_radius_m,
                             f"differs from wheel {wheel}'s tire.radius_m = {tire_radius_m:g}")
