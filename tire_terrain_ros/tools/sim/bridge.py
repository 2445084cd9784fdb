"""The MuJoCo rover on the other end of the tyre node's topics (executable ``mujoco_rover``).

It reads the same parameter files as the node (tyre, ``wheels``, per-wheel topics and
joint names) plus its own section (``mujoco_rover``: ``vehicle.*`` and the settings
below), so both sides agree on every name by construction. Per wheel, in ``wheels``
order (front left, front right, rear left, rear right), it publishes the hub state the
node takes (:mod:`.rover` defines the hub frame) and applies the wrench it returns:

- ``joint_states_topic`` (``sensor_msgs/JointState``): spin angle and rate about the
  hub's +y and the motor torque (effort) of every ``<wheel>.joint_name``;
- ``<wheel>.twist_topic`` (``geometry_msgs/TwistStamped``, frame ``<wheel>.frame_id``):
  hub velocity and the hub frame's angular velocity;
- ``<wheel>.height_topic`` (``nav_msgs/Odometry``, frame ``terrain_frame``, child
  ``<wheel>.frame_id``): position x, y travelled along the heading, z = height of the
  wheel centre above the terrain; orientation of the hub frame; the twist again;
- ``/clock`` (``rosgraph_msgs/Clock``) in lock-step;
- in: ``<wheel>.wrench_topic`` (``geometry_msgs/WrenchStamped``), all six components
  applied at the wheel centre; ``/cmd_vel`` (``geometry_msgs/Twist``: linear.x forward
  speed, angular.z yaw rate, to wheel speeds by skid steer); ``/wheel_torque_cmd``
  (``sensor_msgs/JointState``, effort per joint name: those wheels take the torque).

Lock-step (``mode: lockstep``, the node with ``use_sim_time``): step k publishes the hub
state stamped t_k and then ``/clock`` = t_k, waits until the wrench of every wheel stamped
t_k has arrived, applies it and steps MuJoCo to t_k+1. The node handles the state while
its clock still reads t_k-1 (the bridge sent it before the clock), so its step at t_k
holds the state from t_k-1 and extrapolates it by one step with the rates, as it does
for any input; the bag it records holds exactly what it computed from, so a replay of
the bag reproduces its wrenches. Free-running (``mode: free``, the node on the system
clock): MuJoCo steps in real time with the latest wrenches, their loads carried to the
present (:mod:`.free`, :mod:`.latency`); the state goes out every ``state_divisor`` steps.
Parameters: :mod:`.settings`.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ...jsontypes import JSONObject
from ...model import ParameterError
from ...ros.spin import make_executor
from . import wire
from .errors import BridgeError
from .free import run_free
from .plots import run_plots
from .rover import HubState, Rover
from .scenarios import wheel_speeds
from .settings import SETTINGS, read_settings
from .summary import summarize
from .trace import Trace
from .vehicle import BRIDGE_NODE

_NS = 1_000_000_000
QOS = QoSProfile(depth=10)
STATE_QOS = qos_profile_sensor_data  # best effort: what the node subscribes with, and cheaper to publish
#: Sim time of the first clock tick [ns] (0 means "no time yet" to rclpy).
FIRST_TICK_STEPS = 1

class RoverBridge(Node):
    """Publishes the rover's hub states, applies the node's wrenches, steps MuJoCo."""

    def __init__(self, **kwargs: Any) -> None:  # rclpy Node options (context, parameter_overrides, ...)
        super().__init__(BRIDGE_NODE, automatically_declare_parameters_from_overrides=True, **kwargs)
        for name, (default, doc) in SETTINGS.items():
            if not self.has_parameter(name):
                self.declare_parameter(name, default, ParameterDescriptor(description=doc, dynamic_typing=True))
        names = self.list_parameters([], 0).names
        flat = {p.name: p.value for p in self.get_parameters(names)}
        self.settings, self.cfg, self.vehicle = read_settings(flat)
        self.add_on_set_parameters_callback(lambda params: SetParametersResult(
            successful=False, reason="the rover reads its parameters at start; restart it to change them"))
        s, cfg = self.settings, self.cfg
        self.dt_ns = round(_NS / cfg.rate_hz)
        self.names = [w.name for w in cfg.wheels]
        joints = [w.joint_name for w in cfg.wheels]
        self.rover = Rover(self.vehicle, joints, 1.0 / cfg.rate_hz, s.scenario.slope_rad)
        self.tires = [w.tire for w in cfg.wheels]
        self.clock_pub = self.create_publisher(Clock, "/clock", STATE_QOS)
        self.joint_pub = self.create_publisher(JointState, _absolute(cfg.joint_states_topic), STATE_QOS)
        self.twist_pubs = [self.create_publisher(TwistStamped, _absolute(w.twist_topic), STATE_QOS)
                           for w in cfg.wheels]
        self.height_pubs = [self.create_publisher(Odometry, _absolute(w.height_topic), STATE_QOS) for w in cfg.wheels]
        self.clock_msg = wire.clock_template()
        self.joint_msg = wire.joint_state_template(joints)
        self.twist_msgs = [wire.twist_template(w.frame_id) for w in cfg.wheels]
        self.height_msgs = [wire.odometry_template(s.terrain_frame, w.frame_id) for w in cfg.wheels]
        wire.check_wrench_decoder()
        self.wrench = np.zeros((4, 6))
        self.wrench_ns = np.full(4, -1, dtype=np.int64)
        self.ignored_wrenches = 0
        self.wrench_subs = [self.create_subscription(WrenchStamped, _absolute(w.wrench_topic),
                                                     lambda data, i=i: self._on_wrench(i, data), QOS, raw=True)
                            for i, w in enumerate(cfg.wheels)]
        self.joint_index = {j: i for i, j in enumerate(joints)}
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd_vel, QOS)
        self.create_subscription(JointState, "/wheel_torque_cmd", self._on_torque_cmd, QOS)
        self.external = s.scenario.name == "external"
        self.command = (0.0, 0.0)
        self.refused_commands = 0
        self.failure: str | None = None
        self.trace = Trace(capacity=int(s.scenario.duration_s * cfg.rate_hz) + 2 if s.scenario.duration_s else 4096,
                           meta={"mode": s.mode, "scenario": s.scenario.name, "wheels": self.names,
                                 "config": f"{self.tires[0].variant} R = {self.tires[0].radius_m:g} m, "
                                           f"{self.vehicle.mass_kg:g} kg",
                                 "rate_hz": cfg.rate_hz, "scenario_settings": s.scenario.__dict__,
                                 "vehicle": self.vehicle.to_mapping()})
        self.get_logger().info(f"rover: {self.vehicle.mass_kg:g} kg, wheels {', '.join(self.names)}; "
                               f"scenario {s.scenario.name}, {s.mode} at {cfg.rate_hz:g} Hz")

    # -- inputs ---------------------------------------------------------------------------

    def _on_wrench(self, i: int, data: bytes) -> None:
        try:
            stamp, _, values = wire.decode_wrench(data)
        except wire.WireError as exc:
            self.ignored_wrenches += 1
            self.get_logger().warning(f"{self.names[i]}: ignored wrench ({exc})", throttle_duration_sec=1.0)
            return
        if not np.all(np.isfinite(values)):
            self.failure = f"wheel {self.names[i]}: wrench stamped {stamp} ns is not finite: {values.tolist()}"
            return
        if stamp < self.wrench_ns[i]:
            self.ignored_wrenches += 1
            return
        self.wrench[i] = values
        self.wrench_ns[i] = stamp

    def _on_cmd_vel(self, msg: Twist) -> None:
        speed, yaw = float(msg.linear.x), float(msg.angular.z)
        if not (math.isfinite(speed) and math.isfinite(yaw)) or abs(speed) > self.settings.max_speed_m_s:
            self.refused_commands += 1
            self.get_logger().warning(f"/cmd_vel refused: linear.x = {speed!r}, angular.z = {yaw!r} (finite, "
                                      f"|linear.x| <= max_speed_m_s = {self.settings.max_speed_m_s:g})",
                                      throttle_duration_sec=1.0)
            return
        if not self.external:
            return
        self.command = (speed, yaw)
        self.rover.command_speeds(wheel_speeds(speed, yaw, self.vehicle.track_m, self.vehicle.wheel_radius_m))

    def _on_torque_cmd(self, msg: JointState) -> None:
        torque, chosen = np.zeros(4), np.zeros(4, dtype=bool)
        if len(msg.effort) != len(msg.name):
            self.refused_commands += 1
            self.get_logger().warning(f"/wheel_torque_cmd refused: {len(msg.name)} names, {len(msg.effort)} efforts",
                                      throttle_duration_sec=1.0)
            return
        for name, effort in zip(msg.name, msg.effort):
            i = self.joint_index.get(name)
            if i is None or not math.isfinite(effort):
                self.refused_commands += 1
                self.get_logger().warning(f"/wheel_torque_cmd refused: joint {name!r}, effort {effort!r} (known "
                                          f"joints: {', '.join(self.joint_index)}; finite)", throttle_duration_sec=1.0)
                return
            limit = self.vehicle.motor_torque_nm
            torque[i], chosen[i] = float(np.clip(effort, -limit, limit)), True
        if self.external and chosen.any():
            self.rover.command_torques(torque, chosen)

    # -- outputs --------------------------------------------------------------------------

    def publish_state(self, stamp_ns: int) -> HubState:
        """Publish the hub state of every wheel, stamped ``stamp_ns``; returns it."""
        hubs = self.rover.hubs()
        torque = self.rover.motor_torque_nm()
        self.joint_pub.publish(self.joint_msg.encode(stamp_ns, np.concatenate(
            [hubs.spin_rad, hubs.spin_rate_rad_s, torque])))
        quat = hubs.quaternion_xyzw
        for i in range(4):
            twist = np.concatenate([hubs.velocity_m_s[i], hubs.frame_rate_rad_s[i]])
            self.twist_pubs[i].publish(self.twist_msgs[i].encode(stamp_ns, twist))
            pose = (hubs.x_m[i], hubs.y_m[i], hubs.height_m[i], *quat)
            self.height_pubs[i].publish(self.height_msgs[i].encode(stamp_ns, np.concatenate([pose, twist])))
        return hubs

    def _record(self, hubs: HubState, t_s: float, wait_s: float, bridge_s: float) -> None:
        tr, rover = self.trace, self.rover
        body = rover.body_state()
        k = tr.row()
        a = tr.arrays
        a["t_s"][k] = t_s
        a["body_position_m"][k] = body["position_m"]
        a["body_velocity_m_s"][k] = body["velocity_m_s"]
        a["pitch_rad"][k] = body["pitch_rad"]
        a["heading_rad"][k] = body["heading_rad"]
        a["yaw_rate_rad_s"][k] = body["yaw_rate_rad_s"]
        a["height_m"][k] = hubs.height_m
        a["hub_velocity_m_s"][k] = hubs.velocity_m_s
        a["spin_rate_rad_s"][k] = hubs.spin_rate_rad_s
        a["joint_rate_rad_s"][k] = hubs.joint_rate_rad_s
        a["wrench"][k] = self.wrench
        a["motor_torque_nm"][k] = rover.motor_torque_nm()
        a["speed_ref_rad_s"][k] = rover.speed_ref_rad_s
        a["drawbar_n"][k] = rover.drawbar_n
        a["wait_s"][k] = wait_s
        a["bridge_s"][k] = bridge_s

    # -- stepping -------------------------------------------------------------------------

    def _control(self, t_s: float) -> float:
        """Set the scenario's commands for the step from ``t_s``; returns the drawbar pull [N]."""
        if self.external:
            return 0.0
        command = self.settings.scenario.command(t_s)
        if command is None:
            self.rover.brake()
            return 0.0
        speed, yaw, drawbar = command
        self.rover.command_speeds(wheel_speeds(speed, yaw, self.vehicle.track_m, self.vehicle.wheel_radius_m))
        return drawbar

    def _physics(self, t_s: float, wrench: np.ndarray | None = None) -> None:
        drawbar = self._control(t_s)
        self.rover.apply(self.wrench if wrench is None else wrench, drawbar)
        self.rover.step()
        if self.rover.diverged():
            raise BridgeError(f"the physics diverged at t = {self.rover.time_s:.4f} s (wrenches "
                              f"{self.wrench.tolist()}); check the tyre and vehicle parameters")

    def wait_for_topics(self, executor: Executor, stop: threading.Event) -> None:
        """Until the node subscribes to every input and publishes every wrench.

        Raises:
            BridgeError: not within ``start_timeout_s``.
        """
        pubs = [self.joint_pub, *self.twist_pubs, *self.height_pubs]
        if self.settings.mode == "lockstep":
            pubs.append(self.clock_pub)
        end = time.monotonic() + self.settings.start_timeout_s
        while not stop.is_set():
            missing = [p.topic_name for p in pubs if p.get_subscription_count() == 0]
            missing += [s.topic_name for s in self.wrench_subs if s.get_publisher_count() == 0]
            if not missing:
                break
            if time.monotonic() > end:
                raise BridgeError(f"after {self.settings.start_timeout_s:g} s nobody serves {missing}: is the tyre "
                                  "node running in this ROS_DOMAIN_ID with the same parameter files?")
            executor.spin_once(timeout_sec=0.05)
        several = [s.topic_name for s in self.wrench_subs if s.get_publisher_count() > 1]
        if several:
            self.get_logger().warning(f"more than one publisher on {several}: lock-step takes the latest wrench")

    def _wait_wrenches(self, executor: Executor, stamp_ns: int, timeout_s: float, stop: threading.Event,
                       resend: bool) -> bool:
        """Spin until every wheel's wrench stamped ``stamp_ns`` is in; False on timeout or stop."""
        end = time.monotonic() + timeout_s
        resend_at = time.monotonic() + 0.5 * timeout_s
        while not stop.is_set():
            if self.failure:
                raise BridgeError(self.failure)
            if np.all(self.wrench_ns == stamp_ns):
                return True
            if self.wrench_ns.max() > stamp_ns + 10 * _NS:
                raise BridgeError(f"wrenches stamped {int(self.wrench_ns.max())} ns, far ahead of the sim time "
                                  f"{stamp_ns} ns: is the node running with use_sim_time:=true?")
            now = time.monotonic()
            if now > end:
                return False
            if resend and now > resend_at:  # /clock is best effort at the node: send it again once
                self.clock_pub.publish(self.clock_msg.encode(stamp_ns, ()))
                self.trace.meta["resent_clock_ticks"] = self.trace.meta.get("resent_clock_ticks", 0) + 1
                resend_at = end
            executor.spin_once(timeout_sec=min(0.05, max(end - now, 0.0)))
        return False

    def run_lockstep(self, executor: Executor, stop: threading.Event) -> None:
        """Warm up until the node answers a clock tick, then step in lock-step to the end."""
        s = self.settings
        tick = FIRST_TICK_STEPS * self.dt_ns
        end = time.monotonic() + s.start_timeout_s
        while True:  # warm-up: the rover held at rest, the clock ticking until the node's wrenches come back
            self.publish_state(tick)
            self.clock_pub.publish(self.clock_msg.encode(tick, ()))
            if self._wait_wrenches(executor, tick, 0.2, stop, resend=False):
                break
            if stop.is_set():
                return
            if time.monotonic() > end:
                raise BridgeError(f"no wrench of every wheel for a clock tick within {s.start_timeout_s:g} s "
                                  f"(last stamps {self.wrench_ns.tolist()}): is the node on use_sim_time:=true?")
            tick += self.dt_ns
        base = tick
        self.trace.meta["sim_start_ns"] = base
        self._record(self.rover.hubs(), 0.0, 0.0, 0.0)
        steps = round(s.scenario.duration_s * self.cfg.rate_hz) if s.scenario.duration_s else None
        k = 0
        wall0, cpu0, clock0 = time.perf_counter(), time.process_time(), time.time()
        while (steps is None or k < steps) and not stop.is_set():
            began = time.perf_counter()
            self._physics(k * self.rover.dt_s)
            k += 1
            stamp = base + k * self.dt_ns
            hubs = self.publish_state(stamp)
            self.clock_pub.publish(self.clock_msg.encode(stamp, ()))
            sent = time.perf_counter()
            if not self._wait_wrenches(executor, stamp, s.step_timeout_s, stop, resend=True):
                if stop.is_set():
                    break
                late = [n for n, t in zip(self.names, self.wrench_ns) if t != stamp]
                raise BridgeError(f"step {k}: no wrench stamped {stamp} ns from {late} within "
                                  f"{s.step_timeout_s:g} s; is the node still running?")
            done = time.perf_counter()
            self._record(hubs, k * self.rover.dt_s, done - sent, sent - began)
            self.trace.arrays["bridge_s"][self.trace.rows - 1] += time.perf_counter() - done  # the record too
        wall = time.perf_counter() - wall0
        self.trace.meta.update(wall_time_s=wall, real_time_factor=(k * self.rover.dt_s / wall) if wall > 0 else None,
                               loop_cpu_s=time.process_time() - cpu0, loop_wall_clock_s=(clock0, time.time()))

    def finish(self) -> JSONObject | None:
        """Write trace.npz, summary.json and the plots into ``run_dir``; returns the summary."""
        self.trace.meta.update(refused_commands=self.refused_commands, ignored_wrenches=self.ignored_wrenches)
        if not self.settings.run_dir or self.trace.rows == 0:
            return None
        out = Path(self.settings.run_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.trace.save(out / "trace.npz")
        try:
            summary = summarize(self.trace, self.tires, self.vehicle, self.settings.scenario, self.names)
        except ValueError as exc:  # a run that failed early or diverged: no steady values to read
            summary = {"scenario": self.settings.scenario.name, "wheels": self.names, "summary_error": str(exc)}
        summary["failure"] = self.failure
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
        if self.trace.rows > 1:
            run_plots(self.trace, self.names, self.vehicle.wheel_radius_m, out, summary)
        return summary


def _json_default(value: object) -> int | float:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON: {value!r}")


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else f"/{topic}"


def main(args: list[str] | None = None) -> int:
    """Run the rover until its scenario ends (or SIGINT/SIGTERM); 0 = ran to the end."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda signum, frame: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    bridge: RoverBridge | None = None
    code = 0
    try:
        try:
            bridge = RoverBridge()
        except (ParameterError, ValueError) as exc:
            rclpy.logging.get_logger(BRIDGE_NODE).fatal(f"cannot start: {exc}")
            return 2
        executor = make_executor()
        executor.add_node(bridge)
        try:
            bridge.wait_for_topics(executor, stop)
            if bridge.settings.mode == "lockstep":
                bridge.run_lockstep(executor, stop)
            else:
                run_free(bridge, executor, stop)
        except BridgeError as exc:
            bridge.failure = str(exc)
            bridge.get_logger().error(str(exc))
            code = 1
        summary = bridge.finish()
        if summary is not None:
            bridge.get_logger().info(f"wrote {bridge.settings.run_dir}/summary.json: {summary.get('steps')} steps, "
                                     f"real-time factor {summary.get('real_time_factor')}")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if bridge is not None:
            bridge.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
