"""CDR bytes of the simulator's messages, written into templates instead of built per step.

In lock-step the bridge publishes ten messages and reads four wrenches every
millisecond; building message objects and serializing them costs about a millisecond
a step in rclpy, so each message is serialized once as a template with marker values,
the float64 fields are located in it, and every step writes the stamp and the values
into the template's bytes (:class:`Template`). ``Publisher.publish`` takes the bytes as
they are. CDR (XCDR1, as ROS 2 uses) aligns each float64 to 8 bytes from the start of
the payload, after the 4-byte encapsulation header, so all of a message's doubles sit
in one float64 view of the buffer and a step's values are written with one assignment.
"""
from __future__ import annotations

import struct
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ...errors import TireTerrainError

_NS = 1_000_000_000
_SEC, _NANOSEC = 0x5EC5EC5, 0x0ABCDEF1  # template stamp, unique in the bytes
#: Wrench components in the order the bridge uses: force x, y, z, torque x, y, z.
WRENCH_FIELDS = ("force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z")


class WireError(TireTerrainError, RuntimeError):
    """A message's CDR layout is not what the templates assume."""


def _marker(i: int) -> float:
    """Distinct float64 values whose bytes occur nowhere else in a small message."""
    return (i + 1) * 1.0e300 / 7.0 + 1.0e290 / 3.0


def _set(msg: object, path: str, value: float | Time) -> None:
    """Set ``msg.<path> = value``; a path ends in ``[i]`` for an element of a float64 array."""
    name, _, index = path.partition("[")
    *parents, last = name.split(".")
    target = msg
    for part in parents:
        target = getattr(target, part)
    if index:
        array = getattr(target, last)
        array[int(index.rstrip("]"))] = value
    else:
        setattr(target, last, value)


class Template:
    """One message's CDR bytes with its header stamp and chosen float64 fields writable.

    Args:
        msg: a message with every other field as it should be published (frame ids,
            joint names, array sizes).
        fields: attribute paths of the float64 fields written per message, e.g.
            ``twist.linear.x`` or ``position[2]``.
        stamp: attribute path of the ``builtin_interfaces/Time`` written per message.

    Raises:
        WireError: the serialized layout does not place the fields where CDR would.
    """

    def __init__(self, msg: object, fields: Sequence[str], stamp: str = "header.stamp") -> None:
        self.msg_type = type(msg)
        self.fields = tuple(fields)
        self._stamp_path = stamp
        _set(msg, stamp, Time(sec=_SEC, nanosec=_NANOSEC))
        for i, path in enumerate(self.fields):
            _set(msg, path, _marker(i))
        data = serialize_message(msg)
        self._order = "<" if data[1] & 1 else ">"
        self._buf = bytearray(data)
        self._stamp_at = _unique(data, struct.pack(f"{self._order}iI", _SEC, _NANOSEC))
        count = (len(data) - 4) // 8
        self._doubles = np.frombuffer(self._buf, dtype=f"{self._order}f8", count=count, offset=4)
        index = []
        for i in range(len(self.fields)):
            at = _unique(data, struct.pack(f"{self._order}d", _marker(i)))
            if (at - 4) % 8:
                raise WireError(f"{self.msg_type.__name__}.{self.fields[i]} is not 8-byte aligned in CDR")
            index.append((at - 4) // 8)
        self._index = np.array(index, dtype=np.intp)
        self._template = msg
        self._check()

    def encode(self, stamp_ns: int, values: Sequence[float] | np.ndarray) -> bytes:
        """The CDR bytes of the template with this stamp and ``values`` in ``fields`` order."""
        sec, nanosec = divmod(int(stamp_ns), _NS)
        struct.pack_into(f"{self._order}iI", self._buf, self._stamp_at, sec, nanosec)
        self._doubles[self._index] = values
        return bytes(self._buf)

    def _check(self) -> None:
        values = [0.5 + i for i in range(len(self.fields))]
        expected = self._template
        _set(expected, self._stamp_path, Time(sec=12, nanosec=345))
        for path, value in zip(self.fields, values):
            _set(expected, path, value)
        if deserialize_message(self.encode(12 * _NS + 345, values), self.msg_type) != expected:
            raise WireError(f"{self.msg_type.__name__} CDR layout not as expected")


def _unique(data: bytes, field: bytes) -> int:
    at = data.find(field)
    if at < 0 or data.find(field, at + 1) >= 0:
        raise WireError(f"cannot place a field of {len(field)} bytes in a CDR template")
    return at


def clock_template() -> Template:
    """``rosgraph_msgs/Clock``: only the time is written."""
    return Template(Clock(), (), stamp="clock")


def joint_state_template(joints: Sequence[str]) -> Template:
    """``sensor_msgs/JointState`` of these joints: position, velocity and effort per joint."""
    n = len(joints)
    msg = JointState(name=list(joints), position=[0.0] * n, velocity=[0.0] * n, effort=[0.0] * n)
    fields = [f"{kind}[{i}]" for kind in ("position", "velocity", "effort") for i in range(n)]
    return Template(msg, fields)


#: Twist fields in the bridge's order: linear x, y, z, angular x, y, z.
TWIST_FIELDS = tuple(f"twist.{part}.{axis}" for part in ("linear", "angular") for axis in "xyz")
#: Odometry fields: position x, y, z, orientation x, y, z, w, then the twist as above.
ODOMETRY_FIELDS = (*(f"pose.pose.position.{a}" for a in "xyz"), *(f"pose.pose.orientation.{a}" for a in "xyzw"),
                   *(f"twist.{f}" for f in TWIST_FIELDS))


def twist_template(frame_id: str) -> Template:
    """``geometry_msgs/TwistStamped`` in ``frame_id`` (:data:`TWIST_FIELDS`)."""
    msg = TwistStamped()
    msg.header.frame_id = frame_id
    return Template(msg, TWIST_FIELDS)


def odometry_template(frame_id: str, child_frame_id: str) -> Template:
    """``nav_msgs/Odometry``: the hub's pose in ``frame_id``, its twist in ``child_frame_id``
    (:data:`ODOMETRY_FIELDS`)."""
    msg = Odometry()
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    return Template(msg, ODOMETRY_FIELDS)


def decode_wrench(data: bytes | memoryview) -> tuple[int, str, np.ndarray]:
    """(stamp [ns], frame_id, the six components in :data:`WRENCH_FIELDS` order) of a
    ``geometry_msgs/WrenchStamped`` in CDR.

    Raises:
        WireError: the bytes are too short for the layout they announce.
    """
    data = bytes(data)
    if len(data) < 20:
        raise WireError(f"WrenchStamped of {len(data)} bytes is too short")
    order = "<" if data[1] & 1 else ">"
    sec, nanosec, length = struct.unpack_from(f"{order}iII", data, 4)
    end = 16 + length  # after the frame_id's characters and its NUL
    start = 4 + -(-(end - 4) // 8) * 8
    if length < 1 or start + 48 > len(data):
        raise WireError(f"WrenchStamped of {len(data)} bytes with a frame_id of {length} bytes is malformed")
    frame_id = data[16:end - 1].decode("utf-8", "replace")
    values = np.frombuffer(data, dtype=f"{order}f8", count=6, offset=start).astype(float)
    return sec * _NS + nanosec, frame_id, values


def check_wrench_decoder() -> None:
    """Compare :func:`decode_wrench` with rclpy's deserializer on a sample message.

    Raises:
        WireError: they disagree.
    """
    for frame in ("", "a", "front_left_hub", "x" * 13):
        msg = WrenchStamped()
        msg.header.stamp = Time(sec=3, nanosec=4)
        msg.header.frame_id = frame
        values = [1.5, -2.5, 3.25, -4.0, 5.5, -6.75]
        for path, value in zip(WRENCH_FIELDS, values):
            _set(msg.wrench, path, value)
        stamp, got_frame, got = decode_wrench(serialize_message(msg))
        if stamp != 3 * _NS + 4 or got_frame != frame or list(got) != values:
            raise WireError("WrenchStamped CDR layout not as expected")
