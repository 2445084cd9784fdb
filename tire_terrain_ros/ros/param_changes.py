"""Checking a parameter change of the running node as a whole, before anything applies.

A change applies or is refused with a reason that names the parameter and the value,
whatever its type or value: unset values, other values of parameters fixed while the
node runs, values :func:`~.node_params.read_config` refuses, and another spoke count
of a running wheel are refused; any other failure is turned into a refusal too.
"""
from __future__ import annotations

from typing import Mapping

from rclpy.parameter import Parameter

from ..errors import TireTerrainError
from .node_params import NodeConfig, read_config, spec_of
from .param_specs import FIXED

__all__ = ["checked_change"]


def _named(name: str, value: object) -> str:
    shown = value if not isinstance(value, str) or len(value) <= 80 else value[:80] + "..."
    return f"parameter '{name}' = {shown!r}"


def checked_change(params: list[Parameter], declared: set[str], current: Mapping[str, object],
                   cfg: NodeConfig) -> NodeConfig | str:
    """The configuration after ``params`` (the node's own among them), or the reason it is refused.

    Args:
        params: the parameters of one change.
        declared: the node's own parameter names (others, such as ``use_sim_time``, pass).
        current: the node's parameter values now.
        cfg: the running configuration.
    """
    try:
        return _checked(params, declared, current, cfg)
    except Exception as exc:  # noqa: BLE001 - a change is refused, it never ends the node
        given = ", ".join(_named(p.name, p.value) for p in params)
        return f"{given}: refused ({type(exc).__name__}: {exc})"


def _checked(params: list[Parameter], declared: set[str], current: Mapping[str, object],
             cfg: NodeConfig) -> NodeConfig | str:
    mine = [p for p in params if p.name in declared]
    wheels = [w.name for w in cfg.wheels]
    for p in mine:
        if p.type_ == Parameter.Type.NOT_SET:
            return f"{_named(p.name, p.value)}: cannot be unset; give a value ('' unsets a per-wheel tyre override)"
        spec = spec_of(p.name, wheels, cfg.hub_frame_suffix)
        if spec is not None and spec.fixed and p.value != current[p.name]:
            return f"{_named(p.name, p.value)}: {FIXED} (now {current[p.name]!r})"
    if not mine:
        return cfg
    candidate = dict(current)
    candidate.update({p.name: p.value for p in mine})
    try:
        new = read_config(candidate)
    except TireTerrainError as exc:
        # the check may name the value as converted, or another field it is checked with: lead with the change
        reason = str(exc)[:1000]
        unnamed = [_named(p.name, p.value) for p in mine if _named(p.name, p.value) not in reason]
        return f"{', '.join(unnamed)}: {reason}" if unnamed else reason
    for old_wheel, new_wheel in zip(cfg.wheels, new.wheels):
        if new_wheel.tire.spokes != old_wheel.tire.spokes:
            name = next((p.name for p in mine if p.name.endswith(".spokes")), "tire.spokes")
            return (f"{_named(name, candidate.get(name))}: the spoke count of running wheel {old_wheel.name} "
                    f"({old_wheel.tire.spokes}) cannot change; restart the node with the new value")
    return new
