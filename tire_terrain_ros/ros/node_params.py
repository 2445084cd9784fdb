"""The node's parameters: declaration through rclpy's public API, and validation into a NodeConfig.

Names and defaults (``wheels`` lists the wheel names; per-wheel parameters are
prefixed with the wheel name)::

    wheels, rate_hz, publish_divisor, phase_divisor, diagnostics_rate_hz, markers, lockstep, cpu_wake_latency_us,
    input_timeout_s, max_hub_speed_m_s, max_spin_rate_rad_s, max_position_step_m,
    step_budget_share, hub_frame_suffix, record, record_path, joint_states_topic
    tire.<field>                  shared tyre parameters (TireParams fields, tire.effects.<name>)
    <wheel>.tire.<field>          per-wheel override of a shared tyre parameter ('' = unset)
    <wheel>.joint_name, frame_id, start_height_m, twist_topic, height_topic,
    <wheel>.height_source, wrench_topic, phase_topic, spoke_cloud_topic

Kinds, ranges and descriptions are :mod:`.param_specs`. The node is created with
``automatically_declare_parameters_from_overrides``, so every value given on the
command line, in a parameter file or by a launch file is a declared parameter when
:func:`declare` runs; it re-declares each of the node's own with its descriptor, and
names any other that looks like a tyre parameter as an error (a typo would otherwise
silently keep a default). :func:`read_config` validates a whole set of values at once;
the node runs it at start-up and on every change, and an invalid value is refused with
a reason that names the parameter and the value.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Mapping

from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from ..model import INF, VARIANTS, ParameterError, TireParams
from ..model.config import DEFAULT_WHEELS, TIRE_PREFIX, ConfigError, wheel_names
from .inputs import InputLimits
from .param_specs import (GLOBAL, UNSET, WHEELS_SPEC, ParamValue, Spec, check, normalized, tire_defaults, tire_specs,
                          wheel_specs)

__all__ = ["NodeConfig", "WheelConfig", "declare", "node_config", "read_config", "spec_of", "tire_defaults",
           "wheel_tire"]

_WHEEL_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: Parameters rclpy declares on every node.
RCLPY_OWN = ("use_sim_time", "start_type_description_service")


@dataclass(frozen=True)
class WheelConfig:
    """One wheel: its topics, frames and tyre parameters."""

    name: str
    joint_name: str
    frame_id: str
    start_height_m: float
    twist_topic: str
    height_topic: str
    height_source: str
    wrench_topic: str
    phase_topic: str
    spoke_cloud_topic: str
    tire: TireParams


@dataclass(frozen=True)
class NodeConfig:
    """All settings of the node, validated."""

    rate_hz: float
    publish_divisor: int
    phase_divisor: int
    diagnostics_rate_hz: float
    markers: bool
    lockstep: bool
    cpu_wake_latency_us: int
    input_timeout_s: float
    max_hub_speed_m_s: float
    max_spin_rate_rad_s: float
    max_position_step_m: float
    step_budget_share: float
    hub_frame_suffix: str
    record: bool
    record_path: str
    joint_states_topic: str
    wheels: tuple[WheelConfig, ...]

    @property
    def limits(self) -> InputLimits:
        return InputLimits(self.max_hub_speed_m_s, self.max_spin_rate_rad_s, self.max_position_step_m,
                           self.input_timeout_s)


def spec_of(name: str, wheels: list[str], hub_frame_suffix: str = "_hub") -> Spec | None:
    """The spec of parameter ``name`` among the node's for these wheels, or None if it is not one."""
    if name == "wheels":
        return WHEELS_SPEC
    if name in GLOBAL:
        return GLOBAL[name]
    tire = tire_specs()
    if name.startswith(TIRE_PREFIX):
        return tire.get(name[len(TIRE_PREFIX):])
    wheel, _, rest = name.partition(".")
    if wheel not in wheels:
        return None
    if rest.startswith(TIRE_PREFIX):
        key = rest[len(TIRE_PREFIX):]
        return tire[key].override(wheel, key) if key in tire else None
    return wheel_specs(wheel, hub_frame_suffix, 1.0).get(rest)


# -- declaration ------------------------------------------------------------------------


def declare(node: Node) -> list[str]:
    """Declare every parameter of the node with its descriptor, keeping the values given at start-up.

    Needs a node created with ``automatically_declare_parameters_from_overrides=True``.
    Shared stiffnesses that ``tire.variant`` holds rigid default to ``inf``; a per-wheel
    ``start_height_m`` defaults to the wheel's radius.

    Returns:
        The declared names, in declaration order.

    Raises:
        ParameterError: a value out of its range, an invalid ``wheels``, or an unknown
            tyre parameter; the message names the parameter and the value.
    """
    given = {name: node.get_parameter(name).value for name in node.list_parameters([], 0).names
             if name not in RCLPY_OWN}
    names: list[str] = []

    def declare_one(name: str, spec: Spec, default: ParamValue | None = None) -> object:
        value = normalized(spec, given.pop(name, spec.default if default is None else default))
        if node.has_parameter(name):
            node.undeclare_parameter(name)
        try:
            declared = node.declare_parameter(name, value, spec.descriptor(name), ignore_override=True).value
        except InvalidParameterValueException as exc:
            raise ParameterError(name, value, str(exc).split(": ", 1)[-1]) from None
        except InvalidParameterTypeException as exc:
            raise ParameterError(name, value, str(exc)) from None
        names.append(name)
        return declared

    wheels = _wheels(declare_one("wheels", WHEELS_SPEC))
    for name, spec in GLOBAL.items():
        declare_one(name, spec)
    suffix = str(node.get_parameter("hub_frame_suffix").value)
    tire = tire_specs()
    variant = declare_one(f"{TIRE_PREFIX}variant", tire["variant"])
    rigid = VARIANTS.get(variant, ()) if isinstance(variant, str) else ()
    for key, spec in tire.items():
        if key != "variant":
            declare_one(f"{TIRE_PREFIX}{key}", spec, INF if key in rigid else None)
    for wheel in wheels:
        for key, spec in tire.items():
            declare_one(f"{wheel}.{TIRE_PREFIX}{key}", spec.override(wheel, key))
        radius = node.get_parameter(f"{wheel}.{TIRE_PREFIX}radius_m").value
        if radius == UNSET:
            radius = node.get_parameter(f"{TIRE_PREFIX}radius_m").value
        start = float(radius) if isinstance(radius, (int, float)) and 0.0 < float(radius) < INF else 1.0
        for key, spec in wheel_specs(wheel, suffix, start).items():
            declare_one(f"{wheel}.{key}", spec)
    _check_undeclared(node, given, wheels, tire)
    return names


def _check_undeclared(node: Node, given: Mapping[str, object], wheels: list[str], tire: Mapping[str, Spec]) -> None:
    """An unknown tyre parameter is an error (a typo would silently keep a default); others are logged."""
    prefixes = (TIRE_PREFIX, *(f"{w}.{TIRE_PREFIX}" for w in wheels))
    for name in sorted(given):
        if name.startswith(prefixes):
            raise ParameterError(name, given[name], f"unknown tyre parameter (known: {', '.join(tire)})")
    if given:
        node.get_logger().warning(f"parameters not used by this node: {', '.join(sorted(given))}")


# -- reading ----------------------------------------------------------------------------


def read_config(values: Mapping[str, object]) -> NodeConfig:
    """Validate a flat ``name -> value`` mapping of the node's parameters.

    Raises:
        ParameterError: naming the first invalid parameter (full ROS name) and its value.
    """
    wheels = _wheels(values.get("wheels", list(DEFAULT_WHEELS)))
    glob = {name: check(name, spec, values.get(name, spec.default)) for name, spec in GLOBAL.items()}
    if not glob["joint_states_topic"]:
        raise ParameterError("joint_states_topic", "", "must be a non-empty string")
    wheel_configs = tuple(_wheel(values, w, glob["hub_frame_suffix"]) for w in wheels)
    joints = [w.joint_name for w in wheel_configs]
    for wheel in wheel_configs:
        if joints.count(wheel.joint_name) > 1:
            raise ParameterError(f"{wheel.name}.joint_name", wheel.joint_name, "is also another wheel's joint")
    return NodeConfig(**glob, wheels=wheel_configs)


def node_config(flat: Mapping[str, object]) -> NodeConfig:
    """The node's configuration from a flat parameter mapping (e.g. a parameter file), with the
    defaults the node declares: what the node would run with, for replays, rigs and tools.

    Raises:
        ParameterError: as :func:`read_config`.
    """
    values: dict[str, object] = {f"{TIRE_PREFIX}{k}": v for k, v in tire_defaults().items()}
    for key in VARIANTS.get(flat.get(f"{TIRE_PREFIX}variant", ""), ()):
        values[f"{TIRE_PREFIX}{key}"] = INF
    values.update(flat)
    return read_config(values)


def wheel_tire_values(values: Mapping[str, object], wheel: str) -> tuple[dict[str, object], set[str]]:
    """The checked tyre mapping of one wheel and the keys it overrides.

    Per-wheel values win over shared ones; a per-wheel ``variant`` holds its rigid
    stiffnesses at ``inf`` over the shared values (a per-wheel finite one is an error).
    Unset values (``''``, or ``None`` from older files) and an empty ``variant`` are left out.

    Raises:
        ParameterError: a value of the wrong kind or out of range, naming the full parameter.
    """
    specs = tire_specs()
    own_prefix = f"{wheel}.{TIRE_PREFIX}"
    shared: dict[str, object] = {}
    own: dict[str, object] = {}
    for name, value in values.items():
        if name.startswith(TIRE_PREFIX):
            key, into = name[len(TIRE_PREFIX):], shared
        elif name.startswith(own_prefix):
            key, into = name[len(own_prefix):], own
        else:
            continue
        if value is None or (value == UNSET and isinstance(value, str)):
            continue
        spec = specs.get(key)
        into[key] = value if spec is None else check(name, spec, value)
    for key in VARIANTS.get(own.get("variant"), ()):
        shared.pop(key, None)
    return {**shared, **own}, set(own)


def wheel_tire(values: Mapping[str, object], wheel: str) -> TireParams:
    """Validated tyre parameters of one wheel.

    Raises:
        ParameterError: naming ``<wheel>.tire.<field>`` if the wheel overrides it, else ``tire.<field>``.
    """
    mapping, own = wheel_tire_values(values, wheel)
    try:
        return TireParams.from_mapping(mapping)
    except ParameterError as exc:
        key = exc.name
        prefix = f"{wheel}.{TIRE_PREFIX}" if key in own else TIRE_PREFIX
        raise ParameterError(f"{prefix}{key}", exc.value, exc.reason) from None
    except (TypeError, ValueError, OverflowError) as exc:  # a model check that does not name its field
        raise ParameterError(f"{wheel}.{TIRE_PREFIX[:-1]}", mapping, f"refused by the model: {exc}") from None


def _wheel(values: Mapping[str, object], wheel: str, suffix: str) -> WheelConfig:
    tire = wheel_tire(values, wheel)
    specs = wheel_specs(wheel, suffix, tire.radius_m)
    got = {key: check(f"{wheel}.{key}", spec, values.get(f"{wheel}.{key}", spec.default))
           for key, spec in specs.items()}
    for key in ("joint_name", "frame_id", "twist_topic", "wrench_topic", "phase_topic"):
        if not got[key]:
            raise ParameterError(f"{wheel}.{key}", got[key], "must be a non-empty string")
    return WheelConfig(name=wheel, tire=tire, **got)


def _wheels(raw: object) -> list[str]:
    try:
        wheels = wheel_names({"wheels": list(raw) if isinstance(raw, (list, tuple)) else raw})
    except ConfigError:
        raise ParameterError("wheels", raw, "must be a non-empty list of unique names") from None
    for wheel in wheels:
        if not isinstance(wheel, str) or not _WHEEL_NAME.match(wheel) or wheel == TIRE_PREFIX.rstrip("."):
            raise ParameterError("wheels", raw, f"wheel name {wheel!r} must start with a letter, hold only "
                                                "letters, digits and '_', and not be 'tire'")
    if len(wheels) > 64:
        raise ParameterError("wheels", raw, "at most 64 wheels")
    return wheels
