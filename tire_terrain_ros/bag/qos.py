"""QoS profiles as rosbag2 stores them: ``offered_qos_profiles`` entries (metadata version 9).

The conversion reads the attributes of an ``rclpy.qos.QoSProfile`` (history, depth,
reliability, ...) without importing rclpy, so the bag package stays usable without it.
"""
from __future__ import annotations

import contextlib
from collections.abc import Mapping
from typing import Protocol

import yaml

from ..jsontypes import JSONObject

__all__ = ["QosProfile", "dump_qos", "load_qos", "qos_to_dict"]


class _Duration(Protocol):
    nanoseconds: int


class _Policy(Protocol):
    name: str


class QosProfile(Protocol):
    """The fields of an ``rclpy.qos.QoSProfile`` a bag records (named here, so this layer needs no rclpy)."""

    history: _Policy
    depth: int
    reliability: _Policy
    durability: _Policy
    deadline: _Duration
    lifespan: _Duration
    liveliness: _Policy
    liveliness_lease_duration: _Duration
    avoid_ros_namespace_conventions: bool


def _duration_dict(duration: _Duration) -> dict[str, int]:
    ns = int(duration.nanoseconds)
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def qos_to_dict(profile: QosProfile | Mapping[str, object]) -> JSONObject:
    """Convert an ``rclpy.qos.QoSProfile`` to rosbag2's version-9 ``offered_qos_profiles`` entry.

    A mapping is taken as already converted and returned as a plain dict.
    """
    if isinstance(profile, Mapping):
        return dict(profile)
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration_dict(profile.deadline),
        "lifespan": _duration_dict(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": _duration_dict(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def dump_qos(profiles: list[JSONObject]) -> str:
    """The YAML text of a channel's ``offered_qos_profiles`` metadata."""
    return yaml.safe_dump(profiles, sort_keys=False).strip() if profiles else "[]"


def load_qos(text: str) -> list[JSONObject]:
    """Profiles from a channel's ``offered_qos_profiles`` text; ``[]`` when absent or unreadable."""
    with contextlib.suppress(yaml.YAMLError):
        loaded = yaml.safe_load(text) if text else []
        if isinstance(loaded, list) and all(isinstance(p, dict) for p in loaded):
            return loaded
    return []
