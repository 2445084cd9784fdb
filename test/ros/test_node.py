"""The tyre-terrain node over real DDS: the node runs as a subprocess, the test talks to it as a client.

Each test has its own domain id (see conftest.py). Inputs come from a test-side
feeder that publishes the wheel state on a timer; every wait has a timeout.
"""
from __future__ import annotations

import copy
import math
import signal
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import UInt8MultiArray
from std_srvs.srv import SetBool
from visualization_msgs.msg import Marker, MarkerArray

from tire_terrain_ros.bag import bag_topics, read_messages
from tire_terrain_ros.model import TireParams, load_deflection, steady_rolling
from tire_terrain_ros.model.config import flatten
from tire_terrain_ros.ros.messages import PHASE_RGB, stamp_ns
from tire_terrain_ros.ros.step_loop import MAX_CATCH_UP
from tire_terrain_ros.ros.node_params import wheel_tire
from tire_terrain_ros.ros.spoke_cloud import read_cloud

from .conftest import REPO_ROOT, RosClient

NODE = "/tire_terrain_node"
DIAG_NODE = "tire_terrain_node: stepping"


def config(name: str, **changes: Any) -> dict[str, Any]:
    """The ros__parameters of a bundled config at 250 Hz, with nested ``changes`` merged in."""
    doc = yaml.safe_load((REPO_ROOT / "config" / name).read_text())
    params = copy.deepcopy(doc["/**"]["ros__parameters"])
    params["rate_hz"] = 250.0
    _merge(params, changes)
    return params


def _merge(into: dict[str, Any], changes: dict[str, Any]) -> None:
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


def rover(pose: bool = True, **changes: Any) -> dict[str, Any]:
    """The rover wheel in sand; with ``pose`` its height comes from ``wheel/hub_pose``."""
    params = config("rover_sand.yaml", **changes)
    if pose:
        _merge(params, {"wheel": {"height_topic": "wheel/hub_pose", "height_source": "pose"}})
    return params


def tire_of(params: dict[str, Any], wheel: str) -> TireParams:
    return wheel_tire(flatten(params), wheel)


class Feeder:
    """Publishes joint states, hub twists and hub poses of wheels on a timer of the client.

    Positions move with the set rates from when the feeder started: x = vx t, spin = rate t.
    """

    def __init__(self, ros: RosClient, wheels: dict[str, str], height_m: dict[str, float] | float,
                 pose: bool = True, period_s: float = 0.01, odometry: tuple[str, ...] = ()) -> None:
        self.ros = ros
        self.joints = wheels
        heights = height_m if isinstance(height_m, dict) else dict.fromkeys(wheels, height_m)
        self.state = {w: {"height": heights[w], "vx": 0.0, "vy": 0.0, "vz": 0.0, "rate": 0.0} for w in wheels}
        self.enabled = {"joint": True, "twist": True, "pose": pose}
        node = ros.node
        self.joint_pub = node.create_publisher(JointState, "/joint_states", 10)
        self.twist_pubs = {w: node.create_publisher(TwistStamped, f"/{w}/hub_twist", 10) for w in wheels}
        self.pose_pubs = {w: node.create_publisher(Odometry if w in odometry else PoseStamped, f"/{w}/hub_pose", 10)
                          for w in wheels}
        self.t0 = time.monotonic()
        self.timer = node.create_timer(period_s, self.publish)

    def set(self, wheel: str, **values: float) -> None:
        self.state[wheel].update(values)

    def publish(self) -> None:
        t = time.monotonic() - self.t0
        stamp = self.ros.node.get_clock().now().to_msg()
        if self.enabled["joint"]:
            msg = JointState(name=list(self.joints.values()),
                             position=[self.state[w]["rate"] * t for w in self.joints],
                             velocity=[self.state[w]["rate"] for w in self.joints])
            msg.header.stamp = stamp
            self.joint_pub.publish(msg)
        for wheel, s in self.state.items():
            if self.enabled["twist"]:
                twist = TwistStamped()
                twist.header.stamp = stamp
                twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = s["vx"], s["vy"], s["vz"]
                self.twist_pubs[wheel].publish(twist)
            if self.enabled["pose"]:
                pub = self.pose_pubs[wheel]
                msg = pub.msg_type()
                msg.header.stamp = stamp
                pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
                pose.position.x, pose.position.z = s["vx"] * t, s["height"]
                pub.publish(msg)


def statuses(diags: list[DiagnosticArray], name: str) -> list[DiagnosticStatus]:
    return [s for msg in diags for s in msg.status if s.name == name]


def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def find_status(diags: list[DiagnosticArray], name: str,
                predicate: Callable[[DiagnosticStatus, dict[str, str]], bool]
                ) -> tuple[DiagnosticStatus, dict[str, str]] | None:
    """The first received status named ``name`` that satisfies ``predicate``, if any."""
    for status in statuses(diags, name):
        kv = values(status)
        if predicate(status, kv):
            return status, kv
    return None


def status_where(ros: RosClient, diags: list[DiagnosticArray], name: str,
                 predicate: Callable[[DiagnosticStatus, dict[str, str]], bool], what: str,
                 timeout_s: float = 10.0) -> tuple[DiagnosticStatus, dict[str, str]]:
    """Spin until a status named ``name`` satisfies ``predicate``; return it."""
    return ros.spin_until(lambda: find_status(diags, name, predicate), what, timeout_s)


def settled(wrenches: list[WrenchStamped], n: int = 5) -> WrenchStamped | None:
    """The last wrench once the last ``n`` carry the same positive load."""
    if len(wrenches) < n:
        return None
    fz = [w.wrench.force.z for w in wrenches[-n:]]
    if min(fz) > 0.0 and max(fz) - min(fz) <= 1e-9 * max(fz):
        return wrenches[-1]
    return None


def _has_pose(status: DiagnosticStatus, kv: dict[str, str]) -> bool:
    """A wheel status once a pose has come in (before it, x is the held 0, not the feeder's)."""
    return kv.get("input_age_height_s", "never") != "never"


def set_parameters(ros: RosClient, **values: Any) -> list[Any]:
    request = SetParameters.Request(parameters=[Parameter(k.replace("__", "."), value=v).to_parameter_msg()
                                                for k, v in values.items()])
    return ros.call(SetParameters, f"{NODE}/set_parameters", request).results


def get_parameters(ros: RosClient, *names: str) -> list[Any]:
    return ros.call(GetParameters, f"{NODE}/get_parameters", GetParameters.Request(names=list(names))).values


# -- forces -------------------------------------------------------------------------------


def test_lowered_hub_carries_the_static_load(ros: RosClient, start_node: Any) -> None:
    params = rover(markers=True)
    tire = tire_of(params, "wheel")
    deflection_m = 0.01
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    phases = ros.collect(UInt8MultiArray, "/wheel/spoke_phases")
    markers = ros.collect(MarkerArray, f"{NODE}/spoke_markers")
    Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - deflection_m)
    start_node(params)

    last = ros.spin_until(lambda: settled(wrenches), "a steady load on the lowered wheel", 20.0)
    expected = float(load_deflection(tire, deflection_m).load_n)
    assert last.wrench.force.z == pytest.approx(expected, rel=0.02)
    assert abs(last.wrench.force.x) < 1e-6 * expected
    assert abs(last.wrench.torque.y) < 1e-6 * expected * tire.radius_m
    assert last.header.frame_id == "wheel_hub"

    seen = len(phases)  # phases go with every 10th wrench: take one from after the settled wrench
    codes = ros.spin_until(lambda: len(phases) > seen + 1 and phases[-1], "a phase message")
    dim = codes.layout.dim[0]
    assert (dim.label, dim.size, dim.stride) == ("spoke", tire.spokes, tire.spokes)
    data = np.frombuffer(bytes(codes.data), dtype=np.uint8)
    assert data.size == tire.spokes and set(data) <= {0, 1, 2, 3}
    contact = int(np.count_nonzero(data))
    half_arc = math.acos(1.0 - deflection_m / tire.radius_m)
    assert abs(contact - 2.0 * half_arc / (2.0 * math.pi / tire.spokes)) <= 3

    def loaded_marker() -> Marker | None:
        ms = [mk for arr in markers for mk in arr.markers]
        return next((mk for mk in reversed(ms) if any(c.g > 0.7 for c in mk.colors)), None)
    marker = ros.spin_until(loaded_marker, "a marker with sticking spokes")
    assert marker.type == Marker.LINE_LIST and marker.header.frame_id == "wheel_hub"
    assert len(marker.points) == len(marker.colors) == 2 * tire.spokes
    stick = PHASE_RGB[1]
    assert sum(1 for c in marker.colors[::2] if (c.r, c.g, c.b) == pytest.approx(stick)) == np.sum(data == 1)


def test_parameter_surface_is_declared_and_inf_is_a_stiffness(ros: RosClient, start_node: Any) -> None:
    params = rover(wheel={"tire": {"mu": 0.4}})
    start_node(params)
    names = ros.call(ListParameters, f"{NODE}/list_parameters", ListParameters.Request()).result.names
    expected = {"wheels", "rate_hz", "publish_divisor", "diagnostics_rate_hz", "markers", "input_timeout_s",
                "hub_frame_suffix", "record", "record_path", "joint_states_topic", "use_sim_time",
                "tire.variant", "tire.radius_m", "tire.spokes", "tire.k_w_par", "tire.k_w_perp", "tire.k_f_par",
                "tire.k_f_perp", "tire.mu", "tire.c1", "tire.c2", "wheel.tire.mu", "wheel.tire.radius_m",
                "wheel.joint_name", "wheel.frame_id", "wheel.start_height_m", "wheel.twist_topic",
                "wheel.height_topic", "wheel.height_source", "wheel.wrench_topic", "wheel.phase_topic"}
    assert expected <= set(names)
    k_w_par, mu, own_mu, own_c1, frame = get_parameters(ros, "tire.k_w_par", "tire.mu", "wheel.tire.mu",
                                                        "wheel.tire.c1", "wheel.frame_id")
    assert k_w_par.type == ParameterType.PARAMETER_DOUBLE and math.isinf(k_w_par.double_value)
    assert (mu.double_value, own_mu.double_value) == (params["tire"]["mu"], 0.4)
    assert (own_c1.type, own_c1.string_value) == (ParameterType.PARAMETER_STRING, "")  # unset: '', never null
    assert frame.string_value == "wheel_hub"


def test_rolling_at_positive_slip_pulls_forward(ros: RosClient, start_node: Any) -> None:
    params = rover(input_timeout_s=1.0)  # a late feeder on a loaded machine must not stop the wheel
    tire = tire_of(params, "wheel")
    deflection_m, slip, speed_m_s = 0.01, 0.2, 0.1
    rate = speed_m_s / (tire.radius_m * (1.0 - slip))
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    feeder = Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - deflection_m)
    feeder.set("wheel", vx=speed_m_s, rate=rate)
    start_node(params)

    patch_m = 2.0 * math.sqrt(tire.radius_m ** 2 - (tire.radius_m - deflection_m) ** 2)
    # x comes from the feeder's pose, which ran before the node started: three patches from the first status
    _, first = status_where(ros, diags, "tire_terrain_node: wheel", _has_pose, "a wheel status with a pose", 20.0)
    start_m = float(first["x_m"])
    status_where(ros, diags, "tire_terrain_node: wheel", lambda s, kv: float(kv["x_m"]) > start_m + 3.0 * patch_m,
                 "the wheel to roll three patch lengths", 20.0)
    recent = wrenches[-100:]  # 0.4 s, some 40 spokes through the patch: the mean of a discrete wheel
    pull = float(np.mean([w.wrench.force.x for w in recent]))
    torque = float(np.mean([w.wrench.torque.y for w in recent]))
    steady = steady_rolling(tire, deflection_m, slip)
    assert pull > 0.0
    assert pull == pytest.approx(float(steady.net_pull_n), rel=0.1)
    assert torque < 0.0  # the terrain resists the driven spin about +y


def test_a_hub_sliding_to_its_right_is_pushed_left_with_the_spoke_cloud_stamped_like_the_wrench(
        ros: RosClient, start_node: Any) -> None:
    """TwistStamped linear.y in, WrenchStamped force.y, torque.x, torque.z out, over DDS: at alpha =
    atan2(-vy, vx) > 0 the side force is to the left and the aligning moment negative, near the steady
    pass; flipping vy flips them. Each spoke cloud has the stamp of a wrench, and its spokes' forces
    sum to that wrench's force."""
    params = rover(input_timeout_s=1.0)
    tire = tire_of(params, "wheel")
    deflection_m, slip, speed_m_s, alpha = 0.01, 0.1, 0.1, math.radians(6.0)
    rate = speed_m_s / (tire.radius_m * (1.0 - slip))
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench", depth=5000)
    clouds = ros.collect(PointCloud2, "/wheel/spoke_cloud")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    feeder = Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - deflection_m)
    feeder.set("wheel", vx=speed_m_s, vy=-speed_m_s * math.tan(alpha), rate=rate)
    start_node(params)
    patch_m = 2.0 * math.sqrt(tire.radius_m ** 2 - (tire.radius_m - deflection_m) ** 2)
    steady = steady_rolling(tire, deflection_m, slip, slip_angle_rad=alpha)
    load = float(steady.load_n)

    def rolled(beyond_m: float) -> Callable[[DiagnosticStatus, dict[str, str]], bool]:
        return lambda status, kv: float(kv["x_m"]) > beyond_m

    _, kv = status_where(ros, diags, "tire_terrain_node: wheel", _has_pose, "a wheel status with a pose", 30.0)
    _, kv = status_where(ros, diags, "tire_terrain_node: wheel", rolled(float(kv["x_m"]) + 3.0 * patch_m),
                         "the wheel to roll three patch lengths", 30.0)
    recent = wrenches[-200:]
    fy = float(np.mean([w.wrench.force.y for w in recent]))
    mz = float(np.mean([w.wrench.torque.z for w in recent]))
    assert fy > 0.05 * load and mz < 0.0
    assert fy == pytest.approx(float(steady.side_force_n), rel=0.15)
    assert mz == pytest.approx(float(steady.aligning_moment_nm), rel=0.3)
    assert any(w.wrench.torque.x != 0.0 for w in recent)

    by_stamp = {stamp_ns(w.header.stamp): w for w in wrenches}
    # a reliable keep-last subscriber can lose a wrench on a loaded machine: most clouds find theirs
    rolling = [c for c in clouds if stamp_ns(c.header.stamp) >= stamp_ns(recent[0].header.stamp)]
    matched = [(c, by_stamp[stamp_ns(c.header.stamp)]) for c in rolling if stamp_ns(c.header.stamp) in by_stamp]
    assert len(matched) >= max(5, len(rolling) // 2), f"{len(rolling)} clouds, {len(matched)} stamped like a wrench"
    for cloud, wrench in matched:
        assert cloud.header.frame_id == wrench.header.frame_id == "wheel_hub"
        pts = read_cloud(cloud)
        assert pts.size > 5
        force = wrench.wrench.force
        for column, value in (("tangential_x", force.x), ("tangential_y", force.y), ("normal_force", force.z)):
            assert abs(float(pts[column].sum()) - value) <= 1e-9 * force.z, column

    feeder.set("wheel", vy=speed_m_s * math.tan(alpha))  # the hub slides to its left now
    kv = values(statuses(diags, "tire_terrain_node: wheel")[-1])
    status_where(ros, diags, "tire_terrain_node: wheel", rolled(float(kv["x_m"]) + 3.0 * patch_m),
                 "three more patch lengths", 30.0)
    recent = wrenches[-200:]
    assert float(np.mean([w.wrench.force.y for w in recent])) == pytest.approx(-fy, rel=0.15)
    assert float(np.mean([w.wrench.torque.z for w in recent])) == pytest.approx(-mz, rel=0.3)


def test_each_wheel_uses_its_own_parameters(ros: RosClient, start_node: Any) -> None:
    params = config("tractor_rear_loam.yaml", rate_hz=200.0,
                    rear_left={"height_topic": "rear_left/hub_pose", "height_source": "odometry"},
                    rear_right={"height_topic": "rear_right/hub_pose", "height_source": "pose",
                                "tire": {"k_f_perp": 3.0e6, "spokes": 180}})
    left, right = tire_of(params, "rear_left"), tire_of(params, "rear_right")
    assert (left.spokes, right.spokes) == (360, 180)
    deflection_m = 0.03
    got = {w: ros.collect(WrenchStamped, f"/{w}/contact_wrench") for w in ("rear_left", "rear_right")}
    Feeder(ros, {"rear_left": "rear_left_wheel_joint", "rear_right": "rear_right_wheel_joint"},
           left.radius_m - deflection_m, odometry=("rear_left",))
    start_node(params)

    for wheel, tire, frame in (("rear_left", left, "rear_left_hub"), ("rear_right", right, "rear_right_hub")):
        last = ros.spin_until(lambda: settled(got[wheel]), f"a steady load on {wheel}", 20.0)
        assert last.wrench.force.z == pytest.approx(float(load_deflection(tire, deflection_m).load_n), rel=0.02)
        assert last.header.frame_id == frame
    assert settled(got["rear_right"]).wrench.force.z > 1.2 * settled(got["rear_left"]).wrench.force.z


# -- time ---------------------------------------------------------------------------------


def test_sim_time_drives_the_steps_and_stamps(ros: RosClient, start_node: Any) -> None:
    rate_hz = 200.0
    period_ns = int(1e9 / rate_hz)
    clock_pub = ros.node.create_publisher(Clock, "/clock", 10)
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    Feeder(ros, {"wheel": "wheel_joint"}, 0.05)
    start_node(rover(use_sim_time=True, rate_hz=rate_hz))
    ros.spin_until(lambda: statuses(diags, DIAG_NODE), "diagnostics of the node")
    ros.spin_until(lambda: clock_pub.get_subscription_count() > 0, "the node's /clock subscription")

    def publish_clock(t_ns: int) -> None:
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock_pub.publish(clock)

    begin_ns = t_ns = 100 * 1_000_000_000
    end_ns = begin_ns + 600_000_000
    while t_ns < end_ns:
        t_ns += 2_000_000
        publish_clock(t_ns)
        ros.spin_for(0.002)
    for _ in range(5):  # /clock is best effort: make sure the last time arrives
        publish_clock(end_ns)
        ros.spin_for(0.05)

    def caught_up(status: DiagnosticStatus, kv: dict[str, str]) -> bool:
        if kv["schedule_start_ns"] == "none":
            return False
        start = int(kv["schedule_start_ns"])
        return int(kv["last_step_ns"]) == start + (end_ns - start) // period_ns * period_ns
    _, kv = status_where(ros, diags, DIAG_NODE, caught_up, "the node to step up to the last sim time")
    start_ns, last_ns = int(kv["schedule_start_ns"]), int(kv["last_step_ns"])
    assert begin_ns < start_ns < end_ns
    assert kv["clock"] == "sim"
    assert int(kv["steps"]) + int(kv["skipped_steps"]) == (end_ns - start_ns) // period_ns

    last = ros.spin_until(lambda: wrenches and stamp_ns(wrenches[-1].header.stamp) == last_ns and wrenches[-1],
                          "the wrench of the last step")
    stamps = np.array([stamp_ns(w.header.stamp) for w in wrenches])
    assert np.all(np.diff(stamps) > 0)
    assert np.all((stamps - start_ns) % period_ns == 0)
    assert stamps[0] > start_ns and stamps[-1] == last_ns
    assert last.wrench.force.z > 0.0  # the hub at 0.05 m is below the 0.058 m radius

    # a jump of 1 s holds 200 steps: MAX_CATCH_UP of them run, the rest are skipped and reported
    skipped_before = int(kv["skipped_steps"])
    jump_ns = end_ns + 1_000_000_000
    for _ in range(5):
        publish_clock(jump_ns)
        ros.spin_for(0.05)
    target = start_ns + (jump_ns - start_ns) // period_ns * period_ns
    _, kv = status_where(ros, diags, DIAG_NODE, lambda s, kv: kv["last_step_ns"] == str(target),
                         "the steps after the clock jump")
    # at most MAX_CATCH_UP run in one callback (fewer if they take longer than CATCH_UP_WALL_S)
    assert int(kv["skipped_steps"]) - skipped_before >= (jump_ns - end_ns) // period_ns - MAX_CATCH_UP
    assert int(kv["steps"]) + int(kv["skipped_steps"]) == (jump_ns - start_ns) // period_ns
    assert find_status(diags, DIAG_NODE, lambda s, kv: s.level == DiagnosticStatus.WARN and "skipped" in s.message)

    # the clock going back (a restarted simulation, a looped bag) restarts the schedule
    back_ns = 50 * 1_000_000_000
    for i in range(50):
        publish_clock(back_ns + i * 2_000_000)
        ros.spin_for(0.005)
    _, kv = status_where(ros, diags, DIAG_NODE, lambda s, kv: kv["clock_jumps_back"] == "1",
                         "the clock jump back in the diagnostics")
    assert back_ns <= int(kv["schedule_start_ns"]) < back_ns + 100_000_000


# -- parameters ---------------------------------------------------------------------------


def test_invalid_change_is_rejected_and_the_model_untouched(ros: RosClient, start_node: Any) -> None:
    params = rover()
    tire = tire_of(params, "wheel")
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - 0.01)
    start_node(params)
    before = ros.spin_until(lambda: settled(wrenches), "a steady load").wrench.force.z

    (result,) = set_parameters(ros, tire__mu=-1.0)
    assert not result.successful
    assert "tire.mu" in result.reason and "-1" in result.reason
    (result,) = set_parameters(ros, tire__spokes=180)
    assert not result.successful and "tire.spokes" in result.reason
    (result,) = set_parameters(ros, wheel__tire__k_f_perp=-5.0)
    assert not result.successful and "wheel.tire.k_f_perp" in result.reason
    (result,) = set_parameters(ros, rate_hz=100.0)
    assert not result.successful
    (mu,) = get_parameters(ros, "tire.mu")
    assert mu.double_value == tire.mu

    count = len(wrenches)
    ros.spin_until(lambda: len(wrenches) > count + 10, "more wrenches after the rejections")
    assert all(w.wrench.force.z == pytest.approx(before, rel=1e-9) for w in wrenches[count:])

    (result,) = set_parameters(ros, tire__k_f_perp=2.0 * tire.k_f_perp)
    assert result.successful, result.reason
    count = len(wrenches)
    ros.spin_until(lambda: len(wrenches) > count + 10 and settled(wrenches), "the stiffer terrain's load")
    assert wrenches[-1].wrench.force.z > 1.3 * before

    (result,) = set_parameters(ros, wheel__tire__mu=0.3)  # a per-wheel override, unset until now
    assert result.successful, result.reason
    unset = Parameter("wheel.tire.mu", Parameter.Type.NOT_SET, None).to_parameter_msg()
    (result,) = ros.call(SetParameters, f"{NODE}/set_parameters", SetParameters.Request(parameters=[unset])).results
    assert not result.successful and "wheel.tire.mu" in result.reason
    (own_mu,) = get_parameters(ros, "wheel.tire.mu")
    assert own_mu.double_value == 0.3


def test_invalid_parameter_file_stops_the_node_naming_it(start_node: Any) -> None:
    node = start_node(rover(wheel={"tire": {"mu": -1.0}}))
    assert node.wait_exit() == 2
    assert "wheel.tire.mu" in node.log()


# -- bad inputs ---------------------------------------------------------------------------


def _bad_input_setup(ros: RosClient, start_node: Any, **changes: Any
                     ) -> tuple[Feeder, list[WrenchStamped], list[DiagnosticArray]]:
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    feeder = Feeder(ros, {"wheel": "wheel_joint"}, 0.07, pose=False)
    start_node(rover(pose=False, **changes))
    return feeder, wrenches, diags


def _publish_until(ros: RosClient, publish: Callable[[], None], done: Callable[[], Any], what: str) -> Any:
    """Publish again and again (inputs are best effort) until ``done()``."""
    def attempt() -> Any:
        publish()
        ros.spin_for(0.02)
        return done()
    return ros.spin_until(attempt, what)


def _still_publishing(ros: RosClient, wrenches: list[WrenchStamped]) -> None:
    count = len(wrenches)
    ros.spin_until(lambda: len(wrenches) > count + 5, "wrenches after the bad input")
    assert all(math.isfinite(w.wrench.force.z) for w in wrenches[count:])


def _wheel(kv_key: str, predicate: Callable[[float], bool]) -> Callable[[DiagnosticStatus, dict[str, str]], bool]:
    return lambda s, kv: predicate(float(kv[kv_key]))


def test_non_finite_twist_is_dropped_and_the_held_input_kept(ros: RosClient, start_node: Any) -> None:
    feeder, wrenches, diags = _bad_input_setup(ros, start_node, input_timeout_s=5.0)
    feeder.set("wheel", vx=0.02)
    status_where(ros, diags, "tire_terrain_node: wheel", _wheel("vx_m_s", lambda v: v == 0.02), "vx held at 0.02")
    feeder.enabled["twist"] = False
    bad = TwistStamped()
    bad.twist.linear.x, bad.twist.linear.z = 5.0, math.nan
    pub = ros.node.create_publisher(TwistStamped, "/wheel/hub_twist", 10)

    def send() -> None:
        bad.header.stamp = ros.node.get_clock().now().to_msg()
        pub.publish(bad)
    status, kv = _publish_until(ros, send, lambda: find_status(
        diags, "tire_terrain_node: wheel", _wheel("dropped_non_finite", lambda n: n >= 1)),
        "the drop in the diagnostics")
    assert status.level == DiagnosticStatus.WARN and "dropped" in status.message
    assert float(kv["vx_m_s"]) == 0.02
    _, node_kv = status_where(ros, diags, DIAG_NODE, _wheel("dropped_non_finite", lambda n: n >= 1),
                              "the drop in the node totals")
    assert int(node_kv["model_errors"]) == 0
    _still_publishing(ros, wrenches)
    assert float(values(statuses(diags, "tire_terrain_node: wheel")[-1])["vx_m_s"]) == 0.02


def test_stamp_going_backwards_is_dropped(ros: RosClient, start_node: Any) -> None:
    feeder, wrenches, diags = _bad_input_setup(ros, start_node, input_timeout_s=5.0)
    feeder.set("wheel", vx=0.01)
    status_where(ros, diags, "tire_terrain_node: wheel", _wheel("vx_m_s", lambda v: v == 0.01), "vx held at 0.01")
    feeder.enabled["twist"] = False
    old = TwistStamped()
    old.header.stamp.sec = int(time.time()) - 60
    old.twist.linear.x = 0.5
    pub = ros.node.create_publisher(TwistStamped, "/wheel/hub_twist", 10)
    status, kv = _publish_until(ros, lambda: pub.publish(old), lambda: find_status(
        diags, "tire_terrain_node: wheel", _wheel("dropped_stamp_backwards", lambda n: n >= 1)),
        "the drop in the diagnostics")
    assert status.level == DiagnosticStatus.WARN
    assert float(kv["vx_m_s"]) == 0.01
    _still_publishing(ros, wrenches)


def test_joint_states_without_the_joint_are_counted(ros: RosClient, start_node: Any) -> None:
    _, wrenches, diags = _bad_input_setup(ros, start_node, input_timeout_s=5.0)
    pub = ros.node.create_publisher(JointState, "/joint_states", 10)
    other = JointState(name=["some_other_joint"], position=[0.0], velocity=[0.0])
    status, kv = _publish_until(ros, lambda: pub.publish(other), lambda: find_status(
        diags, DIAG_NODE, _wheel("dropped_unknown_joint", lambda n: n >= 1)), "the drop in the diagnostics")
    assert status.level == DiagnosticStatus.WARN and "dropped" in status.message
    broken = JointState(name=["wheel_joint", "x"], position=[0.0], velocity=[])
    status, kv = _publish_until(ros, lambda: pub.publish(broken), lambda: find_status(
        diags, DIAG_NODE, _wheel("dropped_malformed", lambda n: n >= 1)), "the drop in the diagnostics")
    assert int(kv["dropped_total"]) >= 2
    _still_publishing(ros, wrenches)


def test_stale_input_is_held_and_reported(ros: RosClient, start_node: Any) -> None:
    feeder, wrenches, diags = _bad_input_setup(ros, start_node, input_timeout_s=0.3)
    feeder.set("wheel", rate=0.5)
    status_where(ros, diags, "tire_terrain_node: wheel",
                 lambda s, kv: s.level == DiagnosticStatus.OK and float(kv["spin_rate_rad_s"]) == 0.5,
                 "fresh inputs")
    feeder.enabled["joint"] = False
    status, kv = status_where(ros, diags, "tire_terrain_node: wheel",
                              lambda s, kv: kv["input_age_joint_s"] != "never"
                              and float(kv["input_age_joint_s"]) > 0.35, "a stale joint input")  # steps after
    assert status.level == DiagnosticStatus.WARN and "stale joint" in status.message
    assert int(kv["stale_events"]) >= 1
    assert float(kv["spin_rate_rad_s"]) == 0.0  # a stale rate no longer turns the wheel
    held = float(kv["spin_rad"])
    count = len(statuses(diags, "tire_terrain_node: wheel"))
    ros.spin_until(lambda: len(statuses(diags, "tire_terrain_node: wheel")) > count + 2, "later reports")
    assert float(values(statuses(diags, "tire_terrain_node: wheel")[-1])["spin_rad"]) == held  # the angle holds
    node_status = next(s for msg in reversed(diags) for s in msg.status if s.name == DIAG_NODE)
    assert node_status.level == DiagnosticStatus.WARN
    _still_publishing(ros, wrenches)


# -- recording ----------------------------------------------------------------------------


def test_recording_holds_inputs_and_outputs(ros: RosClient, start_node: Any, tmp_path: Path) -> None:
    first = tmp_path / "first_bag"
    params = rover(record=True, record_path=str(first))
    tire = tire_of(params, "wheel")
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    feeder = Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - 0.01)
    node = start_node(params)
    ros.spin_until(lambda: settled(wrenches), "a steady load")
    feeder.enabled["twist"] = False
    pub = ros.node.create_publisher(TwistStamped, "/wheel/hub_twist", 10)
    bad = TwistStamped()
    bad.twist.linear.x = math.inf
    for _ in range(5):
        bad.header.stamp = ros.node.get_clock().now().to_msg()
        pub.publish(bad)
        ros.spin_for(0.02)
    feeder.enabled["twist"] = True
    ros.spin_for(0.3)

    stop = ros.call(SetBool, f"{NODE}/record", SetBool.Request(data=False))
    assert stop.success and str(first) in stop.message
    topics = bag_topics(first)
    assert topics["/wheel/contact_wrench"] == "geometry_msgs/msg/WrenchStamped"
    assert topics["/wheel/spoke_phases"] == "std_msgs/msg/UInt8MultiArray"
    assert topics["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
    assert topics["/joint_states"] == "sensor_msgs/msg/JointState"
    assert topics["/wheel/hub_twist"] == "geometry_msgs/msg/TwistStamped"
    assert topics["/wheel/hub_pose"] == "geometry_msgs/msg/PoseStamped"
    by_topic: dict[str, list[Any]] = {}
    for topic, _, log_ns, msg in read_messages(first):
        by_topic.setdefault(topic, []).append((log_ns, msg))
    for topic in topics:
        assert by_topic.get(topic), f"nothing recorded on {topic}"
    recorded = by_topic["/wheel/contact_wrench"]
    assert all(log_ns == stamp_ns(msg.header.stamp) for log_ns, msg in recorded)
    assert max(msg.wrench.force.z for _, msg in recorded) == pytest.approx(
        float(load_deflection(tire, 0.01).load_n), rel=0.02)
    assert any(math.isinf(msg.twist.linear.x) for _, msg in by_topic["/wheel/hub_twist"])  # as received
    wrench_stamps = [log_ns for log_ns, _ in recorded]  # phases go with every phase_divisor-th (10th) wrench
    phase_stamps = [log_ns for log_ns, _ in by_topic["/wheel/spoke_phases"]]
    assert set(phase_stamps) <= set(wrench_stamps)
    assert abs(len(phase_stamps) - len(wrench_stamps) / 10) <= 2

    again = ros.call(SetBool, f"{NODE}/record", SetBool.Request(data=True))
    assert not again.success and "already exists" in again.message and "'record'" in again.message
    (result,) = set_parameters(ros, record_path="")
    assert result.successful
    start = ros.call(SetBool, f"{NODE}/record", SetBool.Request(data=True))
    assert start.success, start.message
    ros.spin_for(0.3)
    assert node.stop(signal.SIGTERM) == 0
    (second,) = list((tmp_path / "runs").iterdir())
    assert str(second.relative_to(tmp_path)) in start.message
    assert sum(1 for topic, *_ in read_messages(second) if topic == "/wheel/contact_wrench") > 0
