"""Lock-step over real DDS: a complete set of inputs runs the next step on its arrival, before its due time.

The node and the test share the host clock, so a wrench that arrives before the time
it is stamped with was stepped early, on the input that completed its set; without
lock-step a step runs only once its time has come, so no wrench can arrive early.
"""
from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from sensor_msgs.msg import JointState

from tire_terrain_ros.ros.messages import stamp_ns

from .conftest import RosClient
from .test_node import DIAG_NODE, rover, set_parameters, tire_of, values

RATE_HZ = 20.0  # a period long enough that an early step shows on any machine
SETS = 16


class SetSender:
    """Publishes one wheel's joint state, twist and pose on demand, and keeps every wrench with its arrival."""

    def __init__(self, ros: RosClient, height_m: float) -> None:
        self.ros, self.height_m = ros, height_m
        node = ros.node
        self.joint = node.create_publisher(JointState, "/joint_states", 10)
        self.twist = node.create_publisher(TwistStamped, "/wheel/hub_twist", 10)
        self.pose = node.create_publisher(PoseStamped, "/wheel/hub_pose", 10)
        self.wrenches: list[tuple[int, int]] = []  # (arrival ns, stamp ns)
        node.create_subscription(WrenchStamped, "/wheel/contact_wrench",
                                 lambda msg: self.wrenches.append((time.time_ns(), stamp_ns(msg.header.stamp))), 100)

    def send(self, parts: tuple[str, ...] = ("joint", "twist", "pose")) -> None:
        stamp = self.ros.node.get_clock().now().to_msg()
        if "joint" in parts:
            msg = JointState(name=["wheel_joint"], position=[0.0], velocity=[0.0])
            msg.header.stamp = stamp
            self.joint.publish(msg)
        if "twist" in parts:
            twist = TwistStamped()
            twist.header.stamp = stamp
            self.twist.publish(twist)
        if "pose" in parts:
            pose = PoseStamped()
            pose.header.stamp = stamp
            pose.pose.position.z = self.height_m
            self.pose.publish(pose)

    def early(self, since: int) -> int:
        """Wrenches received from index ``since`` on that arrived before their stamp's time."""
        return sum(arrival < stamp for arrival, stamp in self.wrenches[since:])

    def run_sets(self, count: int, parts: tuple[str, ...] = ("joint", "twist", "pose")) -> None:
        """``count`` sets at 0.13 s: out of phase with the 0.05 s step grid, so each lands anywhere in a period.
        A second set follows each after 5 ms, mostly before the due time of a step the first ran early: it
        waits for the grid (at most one period ahead), and it is no clock jump back."""
        for _ in range(count):
            self.send(parts)
            self.ros.spin_for(0.005)
            self.send(parts)
            self.ros.spin_for(0.125)


def _lockstep_steps(ros: RosClient, diags: list[DiagnosticArray]) -> int:
    """The node's lock-step count in its newest stepping status, from a status sent after this call; an
    input after a step run early, before that step's time, is no clock jump back."""
    seen = len(diags)
    ros.spin_until(lambda: len(diags) > seen + 1, "two more /diagnostics", 10.0)
    (status,) = [s for s in diags[-1].status if s.name == DIAG_NODE]
    assert values(status)["clock_jumps_back"] == "0"
    return int(values(status)["lockstep_steps"])


def test_lockstep_runs_the_step_a_complete_set_starts_before_its_due_time(ros: RosClient, start_node: Any) -> None:
    params = rover(rate_hz=RATE_HZ, lockstep=True, input_timeout_s=1.0, diagnostics_rate_hz=20.0)
    tire = tire_of(params, "wheel")
    diags = ros.collect(DiagnosticArray, "/diagnostics")
    sender = SetSender(ros, tire.radius_m - 0.01)
    start_node(params)
    ros.spin_until(lambda: len(sender.wrenches) > 2, "wrenches from the node", 20.0)

    # a set without its pose is incomplete: every step waits for its time
    before = len(sender.wrenches)
    sender.run_sets(4, ("joint", "twist"))
    assert sender.early(before) == 0
    assert _lockstep_steps(ros, diags) == 0

    before = len(sender.wrenches)
    sender.run_sets(SETS)
    early = sender.early(before)
    # the first set of each pair runs one step early (a set delayed past the step's due time runs it late, as
    # the timer would): at least half of them on any machine; the second does only if the first's step is due
    assert SETS // 2 <= early <= 2 * SETS
    counted = _lockstep_steps(ros, diags)
    assert early <= counted <= 2 * SETS
    stamps = [s for _, s in sender.wrenches[before:]]
    period_ns = round(1e9 / RATE_HZ)
    assert all(b - a == period_ns for a, b in zip(stamps, stamps[1:]))  # the grid and its stamps unchanged

    (result,) = set_parameters(ros, lockstep=False)
    assert result.successful, result.reason
    ros.spin_for(0.2)
    before = len(sender.wrenches)
    sender.run_sets(6)
    assert sender.early(before) == 0
    assert _lockstep_steps(ros, diags) == counted
