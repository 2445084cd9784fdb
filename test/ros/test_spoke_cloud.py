"""The per-spoke PointCloud2: fields, points at the anchors, forces that sum to the wrench, CDR round trip."""
import math

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2

from tire_terrain_ros.model import Phase, SpokeWheels, TireParams
from tire_terrain_ros.ros.spoke_cloud import CloudEncoder, read_cloud, spoke_cloud

TYRE = TireParams(radius_m=0.5, spokes=180, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7,
                  c1=200.0, c2=300.0)


def cornering_wheels() -> SpokeWheels:
    w = SpokeWheels(TYRE, 2)
    w.reset(0.0, 0.47, np.array([0.0, 0.2]))
    vx, omega = 0.9, 2.0
    vy = -vx * math.tan(math.radians(8.0))
    for k in range(1, 401):
        t = k * 1e-3
        w.step(1e-3, vx * t, 0.47, vx, 0.0, omega * t + np.array([0.0, 0.2]), omega, vy * t, vy)
    return w


def test_cloud_points_sit_at_the_anchors_and_sum_to_the_wrench():
    w = cornering_wheels()
    msg = spoke_cloud(w, 1, Time(sec=3, nanosec=500), "rear_hub")
    back = deserialize_message(serialize_message(msg), PointCloud2)
    assert back.header.frame_id == "rear_hub" and back.header.stamp.sec == 3 and back.header.stamp.nanosec == 500
    pts = read_cloud(back)
    inside = np.flatnonzero(w.phase[1] != Phase.FREE)
    assert back.width == inside.size > 10 and back.row_step == back.width * back.point_step
    np.testing.assert_array_equal(pts["spoke"], inside)
    np.testing.assert_array_equal(pts["phase"], w.phase[1, inside])
    assert set(np.unique(pts["phase"])) <= {Phase.STICK, Phase.FORWARD_SLIP, Phase.BACKWARD_SLIP, Phase.LATERAL_SLIP}
    np.testing.assert_allclose(pts["x"], w.anchor_x_m[1, inside], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(pts["y"], w.anchor_y_m[1, inside], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(pts["z"], -w.kinematics[1, 1], rtol=1e-6)
    # the spoke forces (with tip damping) are the wrench's force, exactly as the model sums them
    assert abs(pts["normal_force"].sum() - w.force_z_n[1]) < 1e-9 * w.force_z_n[1]
    assert abs(pts["tangential_x"].sum() - w.force_x_n[1]) < 1e-9 * w.force_z_n[1]
    assert abs(pts["tangential_y"].sum() - w.force_y_n[1]) < 1e-9 * w.force_z_n[1]
    assert w.force_y_n[1] > 0 and pts["tangential_y"].sum() > 0  # slides right, pushed left
    assert np.all(np.hypot(pts["tangential_x"], pts["tangential_y"]) > 0)


def test_a_wheel_in_the_air_gives_an_empty_cloud():
    w = SpokeWheels(TYRE, 1)
    w.reset(0.0, 0.6, 0.0)
    w.step(1e-3, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0)
    msg = spoke_cloud(w, 0, Time(), "hub")
    assert msg.width == 0 and len(msg.data) == 0 and read_cloud(msg).size == 0


def test_encoded_cloud_bytes_are_the_cloud_message():
    """The encoder's bytes deserialize to the message spoke_cloud builds, for a loaded and an empty cloud,
    twice in a row (the template is reused)."""
    w = cornering_wheels()
    encoder = CloudEncoder("rear_hub")
    for row, stamp_ns in ((1, 3_000_000_500), (0, 1_765_000_000_123_456_789)):
        expected = spoke_cloud(w, row, Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000),
                               "rear_hub")
        back = deserialize_message(encoder.encode(stamp_ns, w, row), PointCloud2)
        assert back == expected and back.width > 10
    air = SpokeWheels(TYRE, 1)
    air.reset(0.0, 0.6, 0.0)
    air.step(1e-3, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0)
    back = deserialize_message(encoder.encode(5, air, 0), PointCloud2)
    assert back == spoke_cloud(air, 0, Time(nanosec=5), "rear_hub") and back.width == 0
