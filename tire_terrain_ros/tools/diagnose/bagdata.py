"""Recorded runs for the diagnosis: the node's input topics and a measured wrench from an MCAP bag.

The bag is read without ROS (rosbag2 MCAP, CDR; :mod:`tire_terrain_ros.bag`). Inputs are interpolated to the
measured wrench's stamps and decimated to at most :data:`MAX_SERIES_RATE_HZ`;
without a height topic the height is integrated from the twist's vz, as the
node does. The run is cut into :data:`SERIES_BLOCKS` contiguous time blocks,
the held-out units of a time series.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from numpy.typing import NDArray

from ...bag import ReaderError, bag_topics, read_messages
from ..data.errors import DataError
from .samples import Measured, Series

Array = NDArray[np.float64]

#: Largest time-series sample rate kept after decimation [Hz].
MAX_SERIES_RATE_HZ = 100.0
#: Contiguous time blocks a time series is split into (held-out units).
SERIES_BLOCKS = 6
#: Name of the held-out unit of a time series.
SERIES_UNIT = "time block"


@dataclass(frozen=True)
class Topics:
    """Where the inputs of one wheel are in a bag (the node's parameter names and defaults)."""

    joint_states: str = "/joint_states"
    joint_name: str = "wheel_joint"
    twist: str = "wheel/hub_twist"
    height: str = ""
    height_source: str = "odometry"
    start_height_m: float = math.nan

    @classmethod
    def from_config(cls, flat: Mapping[str, object], wheel: str, radius_m: float) -> "Topics":
        """The node's topic parameters of ``wheel`` from a flat parameter mapping."""
        return cls(joint_states=str(flat.get("joint_states_topic", "/joint_states")),
                   joint_name=str(flat.get(f"{wheel}.joint_name", f"{wheel}_joint")),
                   twist=str(flat.get(f"{wheel}.twist_topic", f"{wheel}/hub_twist")),
                   height=str(flat.get(f"{wheel}.height_topic", "")),
                   height_source=str(flat.get(f"{wheel}.height_source", "odometry")),
                   start_height_m=float(flat.get(f"{wheel}.start_height_m", radius_m)))


def _resolve(topic: str, available: Mapping[str, str]) -> str:
    if topic in available:
        return topic
    alt = "/" + topic.lstrip("/")
    return alt if alt in available else topic


def _stamp_s(msg: object, log_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None and (header.stamp.sec or header.stamp.nanosec):
        return header.stamp.sec + 1e-9 * header.stamp.nanosec
    return 1e-9 * log_ns


def _finite_rows(values: Array, topic: str, source: str) -> None:
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
    if bad.size:
        raise DataError(f"NaN or infinite value in message {int(bad[0])} ({bad.size} such messages)",
                        path=source, column=topic)


def _series_of(bag: str, topic: str, kind: str, topics: Topics) -> tuple[Array, Array]:
    """(time_s, values) of one input topic; values per kind: wrench (fx, fz, ty), twist (vx, vz),
    joint (spin, rate), height (x, z)."""
    times, values = [], []
    try:
        for _, _, log_ns, msg in read_messages(bag, [topic]):
            if kind == "joint":
                names = list(msg.name)
                if topics.joint_name not in names:
                    continue
                i = names.index(topics.joint_name)
                if len(msg.velocity) <= i:
                    raise DataError(f"joint {topics.joint_name!r} has no velocity", path=bag, column=topic)
                row = (float(msg.position[i]), float(msg.velocity[i]))
            elif kind == "wrench":
                row = (msg.wrench.force.x, msg.wrench.force.z, msg.wrench.torque.y)
            elif kind == "twist":
                row = (msg.twist.linear.x, msg.twist.linear.z)
            else:
                pose = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
                row = (pose.position.x, pose.position.z)
            times.append(_stamp_s(msg, log_ns))
            values.append(row)
    except ReaderError as exc:
        raise DataError(str(exc), path=bag, column=topic) from None
    if len(times) < 2:
        what = f" naming joint {topics.joint_name!r}" if kind == "joint" else ""
        raise DataError(f"fewer than 2 messages{what}", path=bag, column=topic)
    t = np.asarray(times, dtype=float)
    v = np.asarray(values, dtype=float)
    _finite_rows(v, topic, bag)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def load_mcap(path: str | Path, radius_m: float, measured_topic: str, topics: Topics = Topics()) -> Measured:
    """A recorded run: the node's inputs and a measured WrenchStamped topic, decimated.

    Inputs are interpolated to the measured wrench's stamps, decimated to at most
    :data:`MAX_SERIES_RATE_HZ`. Without a height topic the height is integrated
    from the twist's vz starting at ``topics.start_height_m``, as the node does.

    Raises:
        DataError: missing, non-MCAP or truncated bag; a missing topic (the bag's
            topics listed); a wrong type on the measured topic; NaN values; too
            few samples.
    """
    bag = str(path)
    try:
        available = bag_topics(bag)
    except ReaderError as exc:
        raise DataError(str(exc), path=bag) from None
    wrench_types = sorted(t for t, ty in available.items() if ty.endswith("WrenchStamped"))
    if not measured_topic:
        raise DataError(f"name the measured wrench topic (--measured-topic); WrenchStamped topics: {wrench_types}",
                        path=bag, argument="measured_topic")
    need = {"measured": _resolve(measured_topic, available), "joint": _resolve(topics.joint_states, available),
            "twist": _resolve(topics.twist, available)}
    if topics.height:
        need["height"] = _resolve(topics.height, available)
    for role, topic in need.items():
        if topic not in available:
            raise DataError(f"{role} topic not in the bag; available: {sorted(available)}", path=bag, column=topic)
    if not available[need["measured"]].endswith("WrenchStamped"):
        raise DataError(f"is {available[need['measured']]}, not geometry_msgs/msg/WrenchStamped", path=bag,
                        column=need["measured"])
    tw, wrench = _series_of(bag, need["measured"], "wrench", topics)
    tj, joint = _series_of(bag, need["joint"], "joint", topics)
    tt, twist = _series_of(bag, need["twist"], "twist", topics)
    lo, hi = max(tj[0], tt[0]), min(tj[-1], tt[-1])
    if "height" in need:
        th, pos = _series_of(bag, need["height"], "height", topics)
        lo, hi = max(lo, th[0]), min(hi, th[-1])
    keep = (tw >= lo) & (tw <= hi)
    tw, wrench = tw[keep], wrench[keep]
    if tw.size >= 2:
        step = max(1, int(round((1.0 / MAX_SERIES_RATE_HZ) / max(float(np.median(np.diff(tw))), 1e-9))))
        tw, wrench = tw[::step], wrench[::step]
    if tw.size < 4 * SERIES_BLOCKS:
        raise DataError(f"{tw.size} measured samples overlap the inputs in time; at least {4 * SERIES_BLOCKS} "
                        "are needed", path=bag, column=need["measured"])
    spin = np.interp(tw, tj, np.unwrap(joint[:, 0]))
    rate = np.interp(tw, tj, joint[:, 1])
    vx, vz = (np.interp(tw, tt, twist[:, k]) for k in range(2))
    if "height" in need:
        x, height = (np.interp(tw, th, pos[:, k]) for k in range(2))
    else:
        start = topics.start_height_m if math.isfinite(topics.start_height_m) else radius_m
        dt = np.diff(tw, prepend=tw[0])
        x, height = np.cumsum(vx * dt), start + np.cumsum(vz * dt)
    t = tw - tw[0]
    series = Series(t, x, height, vx, vz, spin, rate)
    rim = radius_m * rate
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = np.where(np.abs(rim) > 1e-9, 1.0 - vx / rim, np.where(np.abs(vx) > 1e-9, -np.inf, np.nan))
    blocks = np.minimum((t / max(t[-1], 1e-9) * SERIES_BLOCKS).astype(int), SERIES_BLOCKS - 1)
    edges = np.linspace(0.0, t[-1], SERIES_BLOCKS + 1)
    block = np.array([f"t {edges[b]:.1f}-{edges[b + 1]:.1f} s" for b in blocks])
    values = {"tractive_force": wrench[:, 0], "load": wrench[:, 1], "torque": wrench[:, 2],
              "sinkage": radius_m - height}
    return Measured(name=bag, source=bag, kind="series", radius_m=float(radius_m), slip=slip,
                    spin_rate_rad_s=rate, speed_m_s=np.where(np.abs(rim) > 1e-9, np.abs(rim), np.abs(vx)),
                    values=values, within={}, labels={SERIES_UNIT: block}, run_order=t,
                    pass_index=np.ones(t.shape, dtype=np.int64), track=np.full(t.shape, "run"), series=series,
                    notes=(f"{t.size} samples at {1.0 / max(float(np.median(np.diff(t))), 1e-9):.0f} Hz over "
                           f"{t[-1]:.1f} s; measured wrench {need['measured']}",))
