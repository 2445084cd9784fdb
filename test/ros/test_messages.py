"""The per-wheel CDR templates the node publishes: the same messages as building and serializing them."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message
from std_msgs.msg import UInt8MultiArray

from tire_terrain_ros.ros import messages as m


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "rear_left_hub", "x" * 37, "räder"])
def test_wrench_bytes_are_the_wrench_message(frame_id: str) -> None:
    encoder = m.WrenchEncoder(frame_id)
    rng = np.random.default_rng(7)
    for _ in range(200):
        stamp = int(rng.integers(0, 2**31 * 1_000_000_000))
        values = rng.normal(size=6) * 10.0 ** rng.integers(-6, 7)
        data = encoder.encode(stamp, values)
        assert isinstance(data, bytes)
        msg = deserialize_message(data, WrenchStamped)
        assert msg == m.wrench(stamp, frame_id, values)
        w = msg.wrench
        assert [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z] == list(values)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 1_000_000_000)
        assert msg.header.frame_id == frame_id
    nan = deserialize_message(encoder.encode(5, (float("nan"), 1.0, 0.0, 2.0, -0.0, 3.0)), WrenchStamped)
    assert np.isnan(nan.wrench.force.x) and np.signbit(nan.wrench.torque.y)
    assert (nan.wrench.force.y, nan.wrench.torque.x, nan.wrench.torque.z) == (1.0, 2.0, 3.0)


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


_text = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)


@settings(max_examples=60, deadline=None)
@given(stamp=st.integers(0, 2**31 * 1_000_000_000 - 1), statuses=st.lists(st.tuples(
    st.sampled_from([m.OK, m.WARN, m.ERROR]), _text, _text, _text,
    st.lists(st.tuples(_text, _text), max_size=5)), max_size=4))
def test_diagnostic_bytes_are_the_diagnostic_message(stamp, statuses) -> None:
    """Bytes written field by field deserialize to the message built from the same statuses: every string
    length and alignment (odd lengths, empty strings, multi-byte UTF-8, statuses without values)."""
    given_statuses = [m.Status(level, name, message, hw, tuple(values))
                      for level, name, message, hw, values in statuses]
    got = deserialize_message(m.encode_diagnostic_array(stamp, given_statuses), DiagnosticArray)
    assert got == m.diagnostic_array(stamp, given_statuses)
    assert [m.diagnostic_values(s) for s in got.status] == [dict(s.values) for s in given_statuses]
