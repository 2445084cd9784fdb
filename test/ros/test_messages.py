"""The per-wheel CDR templates the node publishes: the same messages as building and serializing them."""
from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from std_msgs.msg import UInt8MultiArray

from tire_terrain_ros.ros import messages as m


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "rear_left_hub", "x" * 37, "räder"])
def test_wrench_bytes_are_the_wrench_message(frame_id: str) -> None:
    encoder = m.WrenchEncoder(frame_id)
    rng = np.random.default_rng(7)
    for _ in range(200):
        stamp = int(rng.integers(0, 2**31 * 1_000_000_000))
        values = rng.normal(size=3) * 10.0 ** rng.integers(-6, 7)
        data = encoder.encode(stamp, *values)
        assert isinstance(data, bytes)
        assert deserialize_message(data, WrenchStamped) == m.wrench(stamp, frame_id, *values)
    nan = deserialize_message(encoder.encode(5, float("nan"), 0.0, -0.0), WrenchStamped)
    assert np.isnan(nan.wrench.force.x) and np.signbit(nan.wrench.torque.y)


@pytest.mark.parametrize("spokes", [3, 5, 8, 180, 360, 361])
def test_phase_bytes_are_the_phase_message(spokes: int) -> None:
    encoder = m.PhasesEncoder(spokes)
    rng = np.random.default_rng(spokes)
    for _ in range(50):
        codes = rng.integers(0, 4, spokes).astype(np.uint8)
        assert deserialize_message(encoder.encode(codes), UInt8MultiArray) == m.phases(codes)
    rows = rng.integers(0, 4, (3, spokes)).astype(np.uint8)
    for codes in (rows[1], rows[2][::-1], rows[0].astype(np.int64)):  # a model row, a strided view, another dtype
        assert deserialize_message(encoder.encode(codes), UInt8MultiArray) == m.phases(codes)
