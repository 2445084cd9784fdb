"""The node's parameter API over DDS, driven through rclpy's parameter services as ``ros2 param`` drives them:
descriptors with ranges, dump then load, values of every type, and the node surviving all of it."""
from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file, parameter_value_to_python

from .conftest import NodeProcess, RosClient
from .test_node import NODE, Feeder, rover, set_parameters, tire_of

ROS_OWN = {"use_sim_time", "start_type_description_service"}


def list_names(ros: RosClient) -> list[str]:
    return list(ros.call(ListParameters, f"{NODE}/list_parameters", ListParameters.Request()).result.names)


def get_values(ros: RosClient, names: list[str]) -> dict[str, Any]:
    got = ros.call(GetParameters, f"{NODE}/get_parameters", GetParameters.Request(names=names)).values
    return {name: parameter_value_to_python(v) for name, v in zip(names, got)}


def dump(ros: RosClient, path: Path) -> dict[str, Any]:
    """What ``ros2 param dump`` writes: every parameter, nested by '.', under the node's name."""
    values = get_values(ros, sorted(list_names(ros)))
    tree: dict[str, Any] = {}
    for name, value in values.items():
        *parents, leaf = name.split(".")
        node = tree
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    path.write_text(yaml.dump({NODE: {"ros__parameters": tree}}, default_flow_style=False))
    return values


def load(ros: RosClient, path: Path) -> list[Any]:
    """What ``ros2 param load`` does: read the file with rclpy's reader, set every parameter in it."""
    params = list(parameter_dict_from_yaml_file(str(path), target_nodes=[NODE]).values())
    return ros.call(SetParameters, f"{NODE}/set_parameters", SetParameters.Request(parameters=params)).results


def set_raw(ros: RosClient, name: str, value: ParameterValue) -> Any:
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)])
    return ros.call(SetParameters, f"{NODE}/set_parameters", request).results[0]


def start_rolling(ros: RosClient, start_node: Any, **changes: Any) -> tuple[Any, list[WrenchStamped]]:
    params = rover(**changes)
    tire = tire_of(params, "wheel")
    wrenches = ros.collect(WrenchStamped, "/wheel/contact_wrench")
    feeder = Feeder(ros, {"wheel": "wheel_joint"}, tire.radius_m - 0.01)
    feeder.set("wheel", vx=0.05, rate=0.05 / (tire.radius_m * 0.9))
    node = start_node(params)
    ros.spin_until(lambda: len(wrenches) > 20, "wrenches from the node", 20.0)
    return node, wrenches


def wrench_rate(ros: RosClient, wrenches: list[WrenchStamped], seconds: float) -> float:
    count, began = len(wrenches), time.monotonic()
    ros.spin_for(seconds)
    return (len(wrenches) - count) / (time.monotonic() - began)


def stop_time(node: Any, sig: int = signal.SIGINT) -> float:
    began = time.monotonic()
    code = node.stop(sig)
    elapsed = time.monotonic() - began
    assert code == 0, node.log()[-2000:]
    return elapsed


def test_descriptors_carry_ranges_descriptions_and_constraints(ros: RosClient, start_node: Any) -> None:
    start_node(rover())
    names = [n for n in list_names(ros) if n not in ROS_OWN]
    request = DescribeParameters.Request(names=names)
    described = {d.name: d for d in ros.call(DescribeParameters, f"{NODE}/describe_parameters", request).descriptors}
    assert set(described) == set(names) and len(names) > 40
    assert all(d.description for d in described.values()), [n for n, d in described.items() if not d.description]
    mu = described["tire.mu"].floating_point_range[0]
    assert (mu.from_value, mu.to_value) == (0.0, 10.0)
    assert described["tire.k_f_perp"].floating_point_range[0].to_value == math.inf
    assert "or .inf" in described["tire.k_f_perp"].additional_constraints
    divisor = described["publish_divisor"].integer_range[0]
    assert (divisor.from_value, divisor.to_value, divisor.step) == (1, 100_000, 1)
    assert described["max_hub_speed_m_s"].floating_point_range[0].to_value == 1e4
    assert "fixed while the node runs" in described["rate_hz"].additional_constraints
    assert "'' = the shared value" in described["wheel.tire.mu"].description
    assert described["wheel.tire.spokes"].integer_range[0].from_value == 3


def test_dump_then_load_round_trips_and_the_dump_starts_a_node(ros: RosClient, start_node: Any, tmp_path: Path,
                                                                domain_id: int) -> None:
    node, wrenches = start_rolling(ros, start_node, wheel={"tire": {"mu": 0.4}})
    before = dump(ros, tmp_path / "dump.yaml")
    text = (tmp_path / "dump.yaml").read_text()
    assert "null" not in text and "wheel:\n" in text
    assert before["wheel.tire.c1"] == "" and before["wheel.tire.mu"] == 0.4
    results = load(ros, tmp_path / "dump.yaml")
    refused = [r.reason for r in results if not r.successful]
    # rclpy's own start_type_description_service is read-only on every node; all of the node's own apply
    assert len(results) == len(before) and refused == [
        "Trying to set a read-only parameter: start_type_description_service."]
    assert dump(ros, tmp_path / "again.yaml") == before
    assert wrench_rate(ros, wrenches, 0.5) > 100.0  # 250 Hz: the node kept serving
    stop_time(node)
    second = NodeProcess(tmp_path / "dump.yaml", domain_id, tmp_path / "second.log", tmp_path)
    try:
        got = ros.collect(DiagnosticArray, "/diagnostics")
        ros.spin_until(lambda: got, "diagnostics of the node started from the dump", 20.0)
        assert get_values(ros, ["wheel.tire.mu", "wheel.tire.c1", "tire.k_w_par", "rate_hz"]) == {
            "wheel.tire.mu": 0.4, "wheel.tire.c1": "", "tire.k_w_par": math.inf, "rate_hz": 250.0}
    finally:
        assert stop_time(second) < 1.0


def test_a_string_for_the_spoke_count_is_refused_naming_it(ros: RosClient, start_node: Any) -> None:
    node, wrenches = start_rolling(ros, start_node)
    (result,) = set_parameters(ros, tire__spokes="abc")
    assert not result.successful and "tire.spokes" in result.reason and "'abc'" in result.reason
    (result,) = set_parameters(ros, tire__k_f_perp=math.nan)
    assert not result.successful and "tire.k_f_perp" in result.reason and "nan" in result.reason
    (result,) = set_parameters(ros, rate_hz=500.0)
    assert not result.successful and "rate_hz" in result.reason and "500.0" in result.reason
    (result,) = set_parameters(ros, rate_hz=250.0)  # the value it runs with: accepted, as a load of a dump needs
    assert result.successful, result.reason
    assert wrench_rate(ros, wrenches, 0.5) > 100.0
    stop_time(node)


def test_a_parameter_file_with_a_wrong_type_stops_the_node_naming_it(start_node: Any) -> None:
    node = start_node(rover(tire={"spokes": "abc"}))
    assert node.wait_exit() == 2
    log = node.log()
    assert "tire.spokes" in log and "'abc'" in log
    node = start_node(rover(wheel={"tire": {"k_f_perp": -1.0}}))
    assert node.wait_exit() == 2 and "wheel.tire.k_f_perp" in node.log()
    node = start_node(rover(tire={"typo_mu": 0.5}))
    assert node.wait_exit() == 2 and "tire.typo_mu" in node.log() and "unknown tyre parameter" in node.log()


#: Values of every parameter type, and extremes of the numeric ones.
WRONG: list[ParameterValue] = [
    Parameter("x", value=v).get_parameter_value() for v in (
        True, False, 0, -1, 2**63 - 1, -2**63, 0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324,
        "", "abc", "x" * 10_000, "/", [True, False], [1, 2], [1.5, math.nan], ["a", "b"], [])
] + [ParameterValue(type=ParameterType.PARAMETER_BYTE_ARRAY, byte_array_value=[b"\x00", b"\xff"]),
     ParameterValue(type=ParameterType.PARAMETER_NOT_SET)]


def _shown(value: ParameterValue) -> str:
    v = parameter_value_to_python(value)
    return repr(v)[:20] if not isinstance(v, str) or len(v) <= 80 else repr(v[:80])[:20]


def test_values_of_every_type_apply_or_are_refused_naming_parameter_and_value(ros: RosClient, start_node: Any,
                                                                              tmp_path: Path) -> None:
    node, wrenches = start_rolling(ros, start_node, record_path=str(tmp_path / "fuzz_bag"))
    names = sorted(n for n in list_names(ros) if n not in ROS_OWN)  # use_sim_time is rclpy's own
    original = get_values(ros, names)
    refused = applied = 0
    unnamed: list[str] = []
    for name in names:
        for value in WRONG:
            result = set_raw(ros, name, value)
            if result.successful:
                applied += 1
                restore = set_raw(ros, name, Parameter(name, value=original[name]).get_parameter_value())
                assert restore.successful, (name, restore.reason)
            else:
                refused += 1
                if name not in result.reason or (_shown(value).strip("'") not in result.reason
                                                 and value.type != ParameterType.PARAMETER_NOT_SET):
                    unnamed.append(f"{name} = {_shown(value)}: {result.reason[:160]}")
        assert node.proc.poll() is None, f"the node died on {name}:\n{node.log()[-3000:]}"
    print(f"parameter fuzz: {len(names)} parameters x {len(WRONG)} values: {applied} applied (then restored), "
          f"{refused} refused")
    assert unnamed == [], "\n".join(unnamed)
    assert refused > 10 * len(names)
    assert _same_with_nan(get_values(ros, names), original)
    recent, began = len(wrenches), time.monotonic()
    ros.spin_for(2.0)
    elapsed = time.monotonic() - began
    stamps = sorted({w.header.stamp.sec + 1e-9 * w.header.stamp.nanosec for w in wrenches[recent:]})
    assert len(stamps) > 100, f"{len(stamps)} wrenches in {elapsed:.1f} s after the parameter fuzz (250 Hz)"
    # counted on the node's stamps, so a test process that falls behind under load does not count as a slow node
    span = stamps[-1] - stamps[0]
    assert (len(stamps) - 1) / span > 200.0, f"{(len(stamps) - 1) / span:.0f} wrenches per second of stamps (250 Hz)"
    assert span > 0.5 * elapsed, f"the stamps advanced {span:.2f} s in {elapsed:.2f} s: the node fell behind"
    assert all(math.isfinite(w.wrench.force.z) and math.isfinite(w.wrench.force.x) for w in wrenches[recent:])
    assert stop_time(node) < 1.0


def _same_with_nan(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return a.keys() == b.keys() and all(x == y or (x != x and y != y) for x, y in ((a[k], b[k]) for k in a))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_a_recording_node_within_a_second(ros: RosClient, start_node: Any, tmp_path: Path,
                                                        sig: int) -> None:
    node, _ = start_rolling(ros, start_node, record=True, record_path=str(tmp_path / "bag"))
    ros.spin_for(0.3)
    assert stop_time(node, sig) < 1.0
    assert (tmp_path / "bag" / "metadata.yaml").is_file() and (tmp_path / "bag" / "bag_0.mcap").read_bytes()[-8:] \
        == b"\x89MCAP0\r\n"
