"""The driver of the node benchmark: the wheel state over DDS, and every wrench back.

Three wheels roll at slip 0.1; the fourth is the latency probe: it stands still and its
hub height steps through :data:`PROBE_LEVELS` deflections, one per input, so the load of
a wrench tells which input (modulo the cycle) its step used.
"""
from __future__ import annotations

import math
import os
import struct
import time
from dataclasses import dataclass, field

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ...jsontypes import JSONMapping, JSONObject
from ...model import TireParams
from ...model.config import load_tire_params

WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
SPOKES = 360
RATE_HZ = 1000.0
INPUT_RATE_HZ = 200.0
DEFLECTION_RATIO = 0.05
#: Deflections the probe cycles through, relative to DEFLECTION_RATIO x R (loads ~15% apart).
PROBE_LEVELS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7)
WARMUP_S = 3.0
_NS = 1_000_000_000


def bench_params(config_path: str, lockstep: bool = False, cpu_wake_latency_us: int = -1
                 ) -> tuple[JSONObject, TireParams]:
    """Node parameters of the benchmark (the config's first tyre, 360 spokes, on 4 wheels, ``lockstep`` and
    ``cpu_wake_latency_us`` as given) and that tyre."""
    tire = load_tire_params(config_path)
    # the variant holds its rigid stiffnesses at inf: leave those out of the file
    mapping = {k: v for k, v in tire.to_mapping().items() if not (isinstance(v, float) and math.isinf(v))}
    mapping["spokes"] = SPOKES
    params: JSONObject = {"rate_hz": RATE_HZ, "publish_divisor": 1, "wheels": list(WHEELS), "record": False,
                              "lockstep": lockstep, "cpu_wake_latency_us": cpu_wake_latency_us,
                          "input_timeout_s": 0.1, "tire": _nested(mapping)}
    for w in WHEELS:
        params[w] = {"joint_name": f"{w}_joint", "height_topic": f"{w}/hub_pose", "height_source": "pose"}
    return {"/**": {"ros__parameters": params}}, tire


def _nested(flat: JSONMapping) -> JSONObject:
    out: JSONObject = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def _wrench_fields(data: bytes) -> tuple[int, float]:
    """(stamp_ns, force_z_n) straight from the CDR bytes of a ``WrenchStamped`` (little endian)."""
    sec, nanosec = struct.unpack_from("<iI", data, 4)
    (length,) = struct.unpack_from("<I", data, 12)
    pos = 4 + (16 + length - 4 + 7) // 8 * 8
    return sec * _NS + nanosec, struct.unpack_from("<d", data, pos + 16)[0]


def proc_sample(pid: int) -> tuple[float, float, float, float]:
    """(wall time s, CPU time s, resident memory MB) of a process, from /proc, and the host's 1 min load."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    with open(f"/proc/{pid}/status") as f:
        rss_kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    return time.monotonic(), cpu, rss_kb / 1024.0, os.getloadavg()[0]


@dataclass
class Received:
    """Wrenches of one wheel: stamps, arrival times (host clock) and loads."""

    stamps: list[int] = field(default_factory=list)
    arrivals: list[int] = field(default_factory=list)
    loads: list[float] = field(default_factory=list)

    def add(self, data: bytes) -> None:
        arrival = time.time_ns()
        stamp, load = _wrench_fields(data)
        self.stamps.append(stamp)
        self.arrivals.append(arrival)
        self.loads.append(load)


class Driver:
    """Publishes the wheel state on a timer and collects the wrenches (raw, to keep up with 4 kHz)."""

    def __init__(self, node: Node, tire: TireParams) -> None:
        self.node, self.tire = node, tire
        self.radius_m = tire.radius_m
        self.deflections_m = tuple(f * DEFLECTION_RATIO * tire.radius_m for f in PROBE_LEVELS)
        self.speed_m_s = 2.0 * self.radius_m
        self.rate_rad_s = self.speed_m_s / (self.radius_m * 0.9)  # slip 0.1
        qos = QoSProfile(depth=10)
        self.msg_types = (JointState, TwistStamped, PoseStamped)
        self.joint_pub = node.create_publisher(JointState, "/joint_states", qos)
        self.twist_pubs = [node.create_publisher(TwistStamped, f"/{w}/hub_twist", qos) for w in WHEELS]
        self.pose_pubs = [node.create_publisher(PoseStamped, f"/{w}/hub_pose", qos) for w in WHEELS]
        self.received = {w: Received() for w in WHEELS}
        for w in WHEELS:
            node.create_subscription(WrenchStamped, f"/{w}/contact_wrench", self.received[w].add,
                                     QoSProfile(depth=1000), raw=True)
        self.t0 = time.monotonic()
        self.probe: list[tuple[int, int]] = []  # (publish time ns, probe level)
        self.probe_stamps: list[int] = []  # header stamp [ns] of each probe input
        self.recording = False
        self.timer = node.create_timer(1.0 / INPUT_RATE_HZ, self.publish)

    def publish(self) -> None:
        joint_type, twist_type, pose_type = self.msg_types
        t = time.monotonic() - self.t0
        now = time.time_ns()
        stamp = self.node.get_clock().now().to_msg()
        rolling = [True, True, True, False]
        joint = joint_type(name=[f"{w}_joint" for w in WHEELS],
                           position=[self.rate_rad_s * t if r else 0.0 for r in rolling],
                           velocity=[self.rate_rad_s if r else 0.0 for r in rolling])
        joint.header.stamp = stamp
        self.joint_pub.publish(joint)
        level = len(self.probe) % len(PROBE_LEVELS)
        for i, (twist_pub, pose_pub) in enumerate(zip(self.twist_pubs, self.pose_pubs)):
            twist = twist_type()
            twist.header.stamp = stamp
            twist.twist.linear.x = self.speed_m_s if rolling[i] else 0.0
            twist_pub.publish(twist)
            pose = pose_type()
            pose.header.stamp = stamp
            pose.pose.position.x = self.speed_m_s * t if rolling[i] else 0.0
            pose.pose.position.z = self.radius_m - self.deflections_m[level if i == 3 else 0]
            if i == 3:
                now = time.time_ns()
            pose_pub.publish(pose)
        self.probe.append((now, level))
        self.probe_stamps.append(stamp.sec * _NS + stamp.nanosec)

    def ready(self) -> bool:
        pubs = [self.joint_pub, *self.twist_pubs, *self.pose_pubs]
        return all(p.get_subscription_count() for p in pubs) and all(r.stamps for r in self.received.values())
