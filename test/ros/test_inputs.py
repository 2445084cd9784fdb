"""The node's input handling without DDS: plausibility limits, stale inputs, resyncs, wrapped joints, the
step budget. Messages go to the Stepper as the node hands them over, with their receipt times."""
from __future__ import annotations

import math
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from sensor_msgs.msg import JointState

from tire_terrain_ros.model.config import read_params_file
from tire_terrain_ros.ros.node_params import NodeConfig, node_config
from tire_terrain_ros.ros.stepper import Stepper

from .conftest import REPO_ROOT

NS = 1_000_000_000
T0 = 1_000 * NS
RATE_HZ = 1000.0


def rover(**changes: Any) -> NodeConfig:
    flat = read_params_file(REPO_ROOT / "config" / "rover_sand.yaml")
    flat.update({"rate_hz": RATE_HZ, **changes})
    return node_config(flat)


def stepper(cfg: NodeConfig) -> Stepper:
    s = Stepper(cfg.wheels, cfg.rate_hz, cfg.publish_divisor, cfg.phase_divisor, cfg.limits)
    s.start(T0)
    return s


def twist(vx: float, vz: float = 0.0, stamp_ns: int = 0, vy: float = 0.0) -> TwistStamped:
    msg = TwistStamped()
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = vx, vy, vz
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    return msg


def joint(position: float, velocity: float, stamp_ns: int = 0) -> JointState:
    msg = JointState(name=["wheel_joint"], position=[position], velocity=[velocity])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    return msg


def pose(x: float, z: float, stamp_ns: int = 0) -> PoseStamped:
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.z = x, z
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS)
    return msg


def run_to(s: Stepper, t_ns: int) -> None:
    while s.schedule.time_ns(s.schedule.index + 1) <= t_ns:
        s.step()


def reasons(drops: list[Any]) -> list[str]:
    return [exc.reason for _, exc in drops]


def test_an_absurd_twist_or_spin_rate_is_dropped_and_the_held_input_kept() -> None:
    s = stepper(rover())
    wheel = s.by_name["wheel"]
    assert s.twist("wheel", twist(0.2), T0 + 1) == []
    drops = s.twist("wheel", twist(1e6), T0 + 2)
    assert reasons(drops) == ["implausible_speed"] and "1e+06" in str(drops[0][1])
    assert reasons(s.twist("wheel", twist(0.0, -150.0), T0 + 3)) == ["implausible_speed"]
    assert (wheel.vx_m_s, wheel.vz_m_s) == (0.2, 0.0)
    assert s.joint_state(joint(0.0, 2.0), T0 + 4) == []
    assert reasons(s.joint_state(joint(0.0, -1e4), T0 + 5)) == ["implausible_spin_rate"]
    assert wheel.spin_rate_rad_s == 2.0
    assert wheel.dropped["implausible_speed"] == 2 and wheel.dropped["implausible_spin_rate"] == 1


def test_the_limits_are_parameters() -> None:
    s = stepper(rover(max_hub_speed_m_s=2000.0, max_spin_rate_rad_s=5.0))
    assert s.twist("wheel", twist(1500.0), T0 + 1) == []
    assert reasons(s.joint_state(joint(0.0, 6.0), T0 + 2)) == ["implausible_spin_rate"]


def test_a_stale_twist_does_not_keep_moving_the_hub() -> None:
    """Issue 9: a held vz = -0.05 over a 2 s gap sank the hub by 0.1 m and the load grew tenfold."""
    cfg = rover(input_timeout_s=0.1)
    s = stepper(cfg)
    wheel = s.by_name["wheel"]
    radius = wheel.cfg.tire.radius_m
    s.twist("wheel", twist(0.0, 0.0), T0)
    run_to(s, T0 + NS // 10)
    start_height = wheel.kin[1]
    s.twist("wheel", twist(0.0, -0.05), T0 + NS // 10)  # the last twist: then a 2 s gap
    run_to(s, T0 + 21 * NS // 10)
    sunk = start_height - wheel.kin[1]
    assert sunk == pytest.approx(0.05 * 0.1, rel=0.02)  # moved for input_timeout_s, then held
    assert wheel.kin[3] == 0.0  # and the model sees the hub at rest
    assert radius - wheel.kin[1] < 0.1 * radius


def test_a_stale_height_input_holds_its_position() -> None:
    s = stepper(rover(input_timeout_s=0.2, **{"wheel.height_topic": "wheel/hub_pose", "wheel.height_source": "pose"}))
    wheel = s.by_name["wheel"]
    s.twist("wheel", twist(0.5, -0.1), T0)
    s.height("wheel", pose(1.0, 0.05), T0)
    run_to(s, T0 + NS // 10)
    assert wheel.kin[0] == pytest.approx(1.0 + 0.5 * 0.1) and wheel.kin[1] == pytest.approx(0.05 - 0.1 * 0.1)
    s.twist("wheel", twist(0.5, -0.1), T0 + NS // 10)  # the twist stays fresh, the height goes stale at 0.2 s
    run_to(s, T0 + NS)
    assert wheel.kin[0] == pytest.approx(1.0 + 0.5 * 0.2) and wheel.kin[1] == pytest.approx(0.05 - 0.1 * 0.2)
    assert (wheel.kin[2], wheel.kin[3]) == (0.0, 0.0)


def test_a_position_jump_is_dropped_while_fresh_and_taken_once_stale() -> None:
    s = stepper(rover(input_timeout_s=0.1, max_position_step_m=0.2,
                      **{"wheel.height_topic": "wheel/hub_pose", "wheel.height_source": "pose"}))
    wheel = s.by_name["wheel"]
    assert s.height("wheel", pose(0.0, 0.05), T0) == []
    assert s.height("wheel", pose(0.1, 0.06), T0 + NS // 100) == []
    drops = s.height("wheel", pose(0.1, 1.5), T0 + 2 * NS // 100)
    assert reasons(drops) == ["implausible_position"] and "max_position_step_m 0.2" in str(drops[0][1])
    drops = s.height("wheel", pose(0.1, 1e300), T0 + 2 * NS // 100)
    assert reasons(drops) == ["implausible_position"] and "beyond 1e+09" in str(drops[0][1])
    assert reasons(s.height("wheel", pose(500.0, 0.06), T0 + 3 * NS // 100)) == ["implausible_position"]
    assert (wheel.x_m, wheel.height_m) == (0.1, 0.06)
    late = T0 + NS // 100 + 2 * NS // 10  # the held height is stale now: the next one is the new reference
    assert s.height("wheel", pose(3.0, 0.5), late) == []
    assert (wheel.x_m, wheel.height_m, wheel.resyncs) == (3.0, 0.5, 1)
    assert reasons(s.joint_state(joint(2e9, 1.0), late)) == ["implausible_position"]  # a spin angle too


def test_a_far_future_stamp_locks_an_input_out_only_until_it_is_stale() -> None:
    s = stepper(rover(input_timeout_s=0.1))
    wheel = s.by_name["wheel"]
    far = (2**31 - 1) * NS
    assert s.twist("wheel", twist(0.1, stamp_ns=T0), T0) == []
    assert s.twist("wheel", twist(0.2, stamp_ns=far), T0 + NS // 100) == []  # a stamp cannot be judged alone
    assert reasons(s.twist("wheel", twist(0.3, stamp_ns=T0 + NS // 50), T0 + NS // 50)) == ["stamp_backwards"]
    assert wheel.vx_m_s == 0.2
    later = T0 + NS // 100 + NS // 5
    assert s.twist("wheel", twist(0.3, stamp_ns=later), later) == []
    assert (wheel.vx_m_s, wheel.resyncs) == (0.3, 1)
    assert s.twist("wheel", twist(0.4, stamp_ns=later + 1), later + 1) == []  # the order holds again from there


def test_wrapped_joint_angles_turn_the_wheel_continuously() -> None:
    s = stepper(rover())
    wheel = s.by_name["wheel"]
    rate = 30.0
    for i in range(40):  # 0.2 s at 200 Hz: 6 rad, wrapped into (-pi, pi] as some simulators report it
        t = i * NS // 200
        angle = rate * t / NS
        s.joint_state(joint(math.atan2(math.sin(angle), math.cos(angle)), rate, T0 + t), T0 + t)
        assert wheel.spin_rad == pytest.approx(angle, abs=1e-9)
        run_to(s, T0 + t)
    assert sum(wheel.dropped.values()) == 0


def test_a_step_past_the_substep_limit_runs_fewer_substeps_and_is_degraded() -> None:
    cfg = rover(**{"wheel.height_topic": "wheel/hub_pose", "wheel.height_source": "pose"})
    s = stepper(cfg)
    radius = s.by_name["wheel"].cfg.tire.radius_m
    s.height("wheel", pose(0.0, radius - 0.005), T0)
    s.joint_state(joint(0.0, 900.0), T0)  # 0.9 rad per step: ~225 substeps
    model = s.groups[0].model
    assert s.budget_substeps(1e-9) == [1]  # no budget at all: one substep
    result = s.step()
    assert result.degraded and model.substeps_capped and model.substeps_last == 1
    s.set_max_substeps({"wheel": None})
    result = s.step()
    assert not result.degraded and model.substeps_last > 200
    (roomy,) = s.budget_substeps(10.0)  # ten seconds hold far more than 225 substeps
    assert roomy > 1000 and not s.step().degraded
    s.set_max_substeps({"wheel": 7})
    assert s.step().degraded and model.substeps_last == 7


def test_a_lateral_speed_beyond_the_limit_is_dropped_and_the_held_twist_kept() -> None:
    s = stepper(rover())
    wheel = s.by_name["wheel"]
    assert s.twist("wheel", twist(0.2, vy=-0.05), T0 + 1) == []
    drops = s.twist("wheel", twist(0.2, vy=150.0), T0 + 2)
    assert reasons(drops) == ["implausible_speed"] and "150" in str(drops[0][1]) and "vy" in str(drops[0][1])
    assert reasons(s.twist("wheel", twist(0.2, vy=float("nan")), T0 + 3)) == ["non_finite"]
    assert (wheel.vx_m_s, wheel.vy_m_s, wheel.vz_m_s) == (0.2, -0.05, 0.0)
    assert wheel.dropped["implausible_speed"] == 1 and wheel.dropped["non_finite"] == 1


def test_the_lateral_speed_moves_the_hub_along_the_axle_and_stops_when_stale() -> None:
    """y is the integral of linear.y; a stale twist holds it (as x and the height)."""
    s = stepper(rover(input_timeout_s=0.1))
    wheel = s.by_name["wheel"]
    s.twist("wheel", twist(0.0, vy=-0.2), T0)
    run_to(s, T0 + NS // 20)  # 50 steps at 1 kHz
    assert wheel.kin[7] == -0.2
    assert wheel.kin[6] == pytest.approx(-0.2 * 0.05, rel=1e-9)
    run_to(s, T0 + NS)  # stale after 0.1 s: y holds at about -0.02 m
    assert wheel.kin[7] == 0.0
    assert wheel.kin[6] == pytest.approx(-0.2 * 0.1, abs=0.2 * 2e-3)


@pytest.mark.parametrize("height_topic", [True, False])
def test_step_kinematics_are_the_held_inputs_moved_by_their_rates(height_topic: bool) -> None:
    """kinematics() writes out _spin_at, _position_at and the freshness tests for speed: it must give the
    same floats as they do, on random held states, receipt times (missing ones too) and step times."""
    import random

    cfg = rover(**{"wheel.height_topic": "wheel/hub_pose" if height_topic else ""})
    w = stepper(cfg).wheels[0]
    assert bool(w.cfg.height_topic) == height_topic
    timeout, rng = w.limits.timeout_ns, random.Random(3)
    for _ in range(200):
        w.spin_rad, w.spin_rate_rad_s, w.vx_m_s, w.vy_m_s, w.vz_m_s = (rng.uniform(-5, 5) for _ in range(5))
        w.x_m, w.height_m, w.y_m = rng.uniform(-3, 3), rng.uniform(0, 1), rng.uniform(-1, 1)
        for kind in ("joint", "twist", "height"):
            w.inputs[kind].received_ns = T0 + rng.randrange(-3 * timeout, timeout) if rng.random() < 0.8 else None
        w.position_ref_ns = T0 + rng.randrange(-3 * timeout, timeout) if rng.random() < 0.8 else None
        for _ in range(10):
            t, dt = T0 + rng.randrange(-timeout, 4 * timeout), rng.choice([1e-3, 5e-4, 2e-2])
            joint, twist, height = (w.inputs[k].fresh(t, timeout) for k in ("joint", "twist", "height"))
            vx, vy, vz = (w.vx_m_s, w.vy_m_s, w.vz_m_s) if twist else (0.0, 0.0, 0.0)
            if height_topic:
                x, z = w._position_at(t)
                vx, vz = (vx, vz) if height else (0.0, 0.0)
            else:
                x, z = w.x_m + vx * dt, w.height_m + vz * dt
            expected = (x, z, vx, vz, w._spin_at(t), w.spin_rate_rad_s if joint else 0.0, w.y_m + vy * dt, vy)
            assert w.kinematics(t, dt) == expected
