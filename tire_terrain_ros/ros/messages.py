"""Conversions between ROS messages and the numbers and arrays of the spoke model.

Inputs are checked here: a message the model cannot use raises :class:`InputError`
carrying the reason it is counted under, so the node drops it and keeps its held
input. Outputs follow REP 103 in a non-spinning hub frame (x forward, z up).
"""
from __future__ import annotations

import array
import math
import struct
from typing import Mapping, NamedTuple, Sequence, Union

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, MultiArrayDimension, UInt8MultiArray
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker

from ..errors import TireTerrainError
from ..model import Phase

#: Reasons an input message is dropped, as counted in the diagnostics: unusable (NaN or infinite,
#: older stamp, no configured joint, malformed) or beyond a plausibility limit (``implausible_*``).
DROP_REASONS = ("non_finite", "stamp_backwards", "unknown_joint", "malformed", "implausible_speed",
                "implausible_spin_rate", "implausible_position")

#: Marker colours (r, g, b) per phase code: free grey, stick green, forward slip red, backward slip blue,
#: lateral slip orange.
PHASE_RGB = {Phase.FREE: (0.6, 0.6, 0.6), Phase.STICK: (0.1, 0.8, 0.1),
             Phase.FORWARD_SLIP: (0.9, 0.2, 0.1), Phase.BACKWARD_SLIP: (0.1, 0.3, 0.9),
             Phase.LATERAL_SLIP: (1.0, 0.6, 0.0)}

#: A value of a diagnostic status, shown as text (see :func:`diagnostic_status`).
DiagnosticValue = Union[bool, int, float, str, np.bool_, np.number]

#: Diagnostic levels by name.
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

_NS = 1_000_000_000


class InputError(TireTerrainError, ValueError):
    """An input message is unusable; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


def type_name(msg_class: type) -> str:
    """Full ROS type name of a message class, e.g. ``geometry_msgs/msg/WrenchStamped``."""
    package = msg_class.__module__.split(".")[0]
    return f"{package}/msg/{msg_class.__name__}"


def stamp_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def to_stamp(ns: int) -> Time:
    """Integer nanoseconds as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def _finite(detail: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise InputError("non_finite", f"{detail} = {values}")


# -- inputs ---------------------------------------------------------------------------


def twist_velocity(msg: TwistStamped) -> tuple[float, float, float]:
    """Hub velocity (vx_m_s, vy_m_s, vz_m_s) in the non-spinning hub frame (x forward, y left along
    the axle, z up); the slip angle is atan2(-vy, vx).

    Raises:
        InputError: ``non_finite`` if a component is NaN or infinite.
    """
    linear = msg.twist.linear
    vx, vy, vz = float(linear.x), float(linear.y), float(linear.z)
    _finite("twist.linear (x, y, z)", vx, vy, vz)
    return vx, vy, vz


def hub_position(msg: Odometry | PoseStamped) -> tuple[float, float]:
    """Hub (x_m, height_m): position.x along the terrain, position.z above its surface.

    Raises:
        InputError: ``non_finite`` if either component is NaN or infinite.
    """
    pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
    x, z = float(pose.position.x), float(pose.position.z)
    _finite("pose.position (x, z)", x, z)
    return x, z


def joint_entries(msg: JointState, joints: Sequence[str]) -> dict[str, tuple[float, float] | InputError]:
    """Spin angle and rate (about +y) of each configured joint the message names.

    Returns:
        Joint name to (position_rad, velocity_rad_s), or to the :class:`InputError`
        of that joint (``non_finite``, or ``malformed`` when it lacks a velocity).

    Raises:
        InputError: ``malformed`` if the array lengths disagree with the names,
            ``unknown_joint`` if none of ``joints`` is in the message.
    """
    names = list(msg.name)
    position, velocity = msg.position, msg.velocity
    if len(position) != len(names) or len(velocity) not in (0, len(names)):
        raise InputError("malformed", f"{len(names)} names, {len(position)} positions, "
                                      f"{len(velocity)} velocities")
    index = {name: i for i, name in enumerate(names)}
    found = [j for j in joints if j in index]
    if not found:
        raise InputError("unknown_joint", f"none of {list(joints)} in {names[:8]}")
    out: dict[str, tuple[float, float] | InputError] = {}
    for joint in found:
        i = index[joint]
        if not len(velocity):
            out[joint] = InputError("malformed", f"{joint}: no velocity")
            continue
        pos, vel = float(position[i]), float(velocity[i])
        try:
            _finite(f"{joint} (position, velocity)", pos, vel)
        except InputError as exc:
            out[joint] = exc
            continue
        out[joint] = (pos, vel)
    return out


# -- outputs --------------------------------------------------------------------------


#: The wrench's components in the order of :func:`wrench`'s values and :class:`WrenchEncoder`.
WRENCH_FIELDS = ("force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z")


def wrench(stamp: int, frame_id: str, values: Sequence[float]) -> WrenchStamped:
    """Terrain-on-wheel wrench at the wheel centre, non-spinning hub frame (REP 103).

    ``values``: (F_x, F_y, F_z [N], M_x, M_y, M_z [N m]) as :data:`WRENCH_FIELDS`: net pull,
    side force, load; overturning moment, torque about the axle, aligning moment.
    """
    msg = WrenchStamped()
    msg.header.stamp = to_stamp(stamp)
    msg.header.frame_id = frame_id
    w = msg.wrench
    (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z) = (float(v) for v in values)
    return msg


def phases(codes: np.ndarray) -> UInt8MultiArray:
    """Per-spoke phase codes (0 free, 1 stick, 2 forward slip, 3 backward slip, 4 lateral slip).

    Spoke i sits at 2 pi i / M minus the spin angle; the layout has one dimension
    labelled ``spoke`` of size and stride M.
    """
    data = np.ascontiguousarray(codes, dtype=np.uint8)
    msg = UInt8MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="spoke", size=data.size, stride=data.size)]
    msg.data = array.array("B", data.tobytes())
    return msg


class WrenchEncoder:
    """CDR bytes of :func:`wrench` messages of one frame, without building a message per step.

    The bytes of a template message are serialized once; each :meth:`encode` writes the
    stamp and the three values into them at their fixed offsets. The result deserializes
    to ``wrench(...)`` (checked at construction; it differs from ``serialize_message``'s
    at most in the alignment padding, which CDR leaves undefined) and goes to
    ``Publisher.publish`` and ``BagWriter.write_raw`` as it is.
    """

    _SEC, _NANOSEC = 0x5EC5EC5, 0x0ABCDEF1  # template values, unique in the bytes
    _MARKERS = tuple((i + 1) * 1.0e300 / 7.0 + 1.0e290 / 3.0 for i in range(6))

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        data = serialize_message(wrench(0, frame_id, self._MARKERS))
        template = deserialize_message(data, WrenchStamped)
        template.header.stamp = Time(sec=self._SEC, nanosec=self._NANOSEC)
        data = serialize_message(template)
        self._order = "<" if data[1] & 1 else ">"  # CDR encapsulation: little or big endian
        self._buf = bytearray(data)
        self._stamp_at = _offset(data, struct.pack(f"{self._order}iI", self._SEC, self._NANOSEC))
        at = [_offset(data, struct.pack(f"{self._order}d", v)) for v in self._MARKERS]
        if at != [at[0] + 8 * i for i in range(6)]:  # the six doubles are contiguous in CDR
            raise RuntimeError("WrenchStamped CDR layout not as expected")
        self._values = struct.Struct(f"{self._order}6d")
        self._values_at = at[0]
        self._stamp = struct.Struct(f"{self._order}iI")
        self._check()

    def encode(self, stamp: int, values: Sequence[float]) -> bytes:
        """The CDR bytes of ``wrench(stamp, frame_id, values)`` (six floats, :data:`WRENCH_FIELDS`)."""
        buf = self._buf
        sec, nanosec = divmod(stamp, _NS)
        self._stamp.pack_into(buf, self._stamp_at, sec, nanosec)
        self._values.pack_into(buf, self._values_at, *values)
        return bytes(buf)

    def _check(self) -> None:
        stamp, values = 1_234_567_890_123, (1.5, -2.25, 3.125, -4.0625, 5.5, -6.75)
        if deserialize_message(self.encode(stamp, values), WrenchStamped) != wrench(stamp, self.frame_id, values):
            raise RuntimeError("WrenchStamped CDR layout not as expected")


class PhasesEncoder:
    """CDR bytes of :func:`phases` messages of one spoke count, without building a message per step.

    As :class:`WrenchEncoder`: a template serialized once, the codes copied into its
    data bytes; the result deserializes to ``phases(codes)``.
    """

    def __init__(self, spokes: int) -> None:
        self.spokes = spokes
        marker = np.full(spokes, 0xA5, dtype=np.uint8)
        data = serialize_message(phases(marker))
        self._buf = bytearray(data)
        self._data_at = data.rfind(marker.tobytes())
        if self._data_at < 0 or data.find(marker.tobytes()) != self._data_at:
            raise RuntimeError("UInt8MultiArray CDR layout not as expected")
        self._data = memoryview(self._buf)[self._data_at:self._data_at + spokes]
        codes = np.arange(spokes, dtype=np.uint8) % 4
        if deserialize_message(self.encode(codes), UInt8MultiArray) != phases(codes):
            raise RuntimeError("UInt8MultiArray CDR layout not as expected")

    def encode(self, codes: np.ndarray) -> bytes:
        """The CDR bytes of ``phases(codes)``; ``codes`` is a uint8 array of ``spokes`` codes."""
        self._data[:] = codes.data if codes.dtype == np.uint8 and codes.flags.c_contiguous else \
            np.ascontiguousarray(codes, dtype=np.uint8).data
        return bytes(self._buf)


def _offset(data: bytes, field: bytes) -> int:
    at = data.find(field)
    if at < 0 or data.find(field, at + 1) >= 0:
        raise RuntimeError(f"cannot place a field of {len(field)} bytes in a CDR template")
    return at


def _text(value: DiagnosticValue) -> str:
    kind = type(value)  # the common types first: some 200 values ten times a second
    if kind is float or kind is np.float64:
        return f"{value:.6g}"
    if kind is str:
        return value  # type: ignore[return-value]
    if kind is int:
        return str(value)
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return str(value)


class Status(NamedTuple):
    """One ``diagnostic_msgs/DiagnosticStatus``, its values already text (:func:`diagnostic_status`)."""

    level: bytes
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def diagnostic_status(name: str, hardware_id: str, level: bytes, message: str,
                      values: Mapping[str, DiagnosticValue]) -> Status:
    """One status with its values as key/value text (floats to 6 significant digits)."""
    return Status(level, name, message, hardware_id, tuple((k, _text(v)) for k, v in values.items()))


def diagnostic_array(stamp: int, statuses: Sequence[Status]) -> DiagnosticArray:
    """The statuses under one header stamp, as a message."""
    msg = DiagnosticArray(status=[
        DiagnosticStatus(level=s.level, name=s.name, message=s.message, hardware_id=s.hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in s.values]) for s in statuses])
    msg.header.stamp = to_stamp(stamp)
    return msg


def encode_diagnostic_array(stamp: int, statuses: Sequence[Status]) -> bytes:
    """The CDR bytes (little endian) of ``diagnostic_array(stamp, statuses)``, written directly.

    Some 200 key/value pairs a report: building the message objects and serializing them
    took about 0.7 ms on the node's thread, ten times a second, against about a fifth of
    that here. Every field is a string, a sequence length, a byte or the stamp, so 4-byte
    alignment (relative to the end of the encapsulation header) is all CDR asks for.
    """
    out = bytearray(b"\x00\x01\x00\x00")
    sec, nanosec = divmod(stamp, _NS)
    out += _STAMP_EMPTY_FRAME.pack(sec, nanosec, 1, 0, len(statuses))  # the header's frame_id is ''
    for status in statuses:
        out += status.level
        for text in (status.name, status.message, status.hardware_id):
            _cdr_string(out, text)
        _cdr_align(out)
        out += _UINT32.pack(len(status.values))
        for key, value in status.values:
            _cdr_string(out, key)
            _cdr_string(out, value)
    return bytes(out)


_UINT32 = struct.Struct("<I")
#: stamp (sec, nanosec), frame_id (length 1, the NUL, three bytes of padding), the status count
_STAMP_EMPTY_FRAME = struct.Struct("<iIIB3xI")


def _cdr_align(out: bytearray) -> None:
    out += b"\x00" * (-(len(out) - 4) % 4)


def _cdr_string(out: bytearray, text: str) -> None:
    data = text.encode("utf-8")
    _cdr_align(out)
    out += _UINT32.pack(len(data) + 1)
    out += data
    out.append(0)


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """The key/value pairs of a status as a dict."""
    return {kv.key: kv.value for kv in status.values}


def spoke_marker(stamp: int, frame_id: str, ns: str, marker_id: int, angles_rad: np.ndarray,
                 codes: np.ndarray, radius_m: float, height_m: float) -> Marker:
    """Spokes as a LINE_LIST in the hub frame, one colour per phase.

    A spoke at angle phi (from the downward vertical, positive forward) runs from the
    centre towards (R sin phi, 0, -R cos phi); spokes reaching below the undisturbed
    surface (at z = -height) end on it, which shows the contact patch.
    """
    marker = Marker(type=Marker.LINE_LIST, action=Marker.ADD, ns=ns, id=marker_id)
    marker.header.stamp = to_stamp(stamp)
    marker.header.frame_id = frame_id
    marker.pose.orientation.w = 1.0
    marker.scale.x = max(radius_m * 0.005, 1e-4)
    sin, cos = np.sin(angles_rad), np.cos(angles_rad)
    length = np.full(angles_rad.shape, float(radius_m))
    below = radius_m * cos > height_m
    length[below] = max(height_m, 0.0) / cos[below]
    colours = {code: ColorRGBA(r=r, g=g, b=b, a=1.0) for code, (r, g, b) in PHASE_RGB.items()}
    origin = Point()
    points: list[Point] = []
    rgba: list[ColorRGBA] = []
    for s, c, length_m, code in zip(sin, cos, length, codes):
        points += [origin, Point(x=float(length_m * s), y=0.0, z=float(-length_m * c))]
        colour = colours.get(int(code), colours[Phase.FREE])
        rgba += [colour, colour]
    marker.points = points
    marker.colors = rgba
    return marker
