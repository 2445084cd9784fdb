"""Per-spoke contact state as a ``sensor_msgs/PointCloud2``, stamped like the wrench.

One point per spoke in contact, in the wheel's hub frame (the wrench's frame) at its
terrain anchor C: where the spoke's force acts on the terrain. Fields:

| field | type | meaning |
| --- | --- | --- |
| ``x``, ``y``, ``z`` | float32 | C relative to the wheel centre [m] (x forward, y left, z up) |
| ``spoke`` | uint16 | spoke index i (angle 2 pi i / M - spin) |
| ``phase`` | uint8 | 1 stick, 2 forward slip, 3 backward slip, 4 lateral slip (``model.Phase``) |
| ``normal_force`` | float64 | F_z of the terrain on the spoke [N] |
| ``tangential_x``, ``tangential_y`` | float64 | F_x, F_y of the terrain on the spoke [N] |

A sliding spoke's anchor moves against (tangential_x, tangential_y), minus tip damping
where it is on: that is its slip direction. The spoke forces (spring and tip damping)
sum to the wrench's force, but for the soil resistances on the hub (bulldozing, side
wedge). Free spokes carry no force and are left out; their phase is on the compact
phase topic.
"""
from __future__ import annotations

import array
import struct

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2, PointField

from ..model import Phase, SpokeWheels

_NS = 1_000_000_000

#: (name, PointField datatype, numpy dtype) in the order of the point layout.
FIELDS = (("x", PointField.FLOAT32, "<f4"), ("y", PointField.FLOAT32, "<f4"), ("z", PointField.FLOAT32, "<f4"),
          ("spoke", PointField.UINT16, "<u2"), ("phase", PointField.UINT8, "u1"),
          ("normal_force", PointField.FLOAT64, "<f8"), ("tangential_x", PointField.FLOAT64, "<f8"),
          ("tangential_y", PointField.FLOAT64, "<f8"))
POINT_DTYPE = np.dtype({"names": [f[0] for f in FIELDS], "formats": [f[2] for f in FIELDS],
                        "offsets": [0, 4, 8, 12, 14, 16, 24, 32], "itemsize": 40})
POINT_FIELDS = [PointField(name=name, offset=POINT_DTYPE.fields[name][1], datatype=kind, count=1)
                for name, kind, _ in FIELDS]


def spoke_points(model: SpokeWheels, row: int) -> np.ndarray:
    """Structured array (POINT_DTYPE) of wheel ``row``'s spokes in contact."""
    inside, anchor, force = model.contact_spokes(row)
    out = np.empty(inside.size, dtype=POINT_DTYPE)
    out["x"], out["y"], out["z"] = anchor[:, 0], anchor[:, 1], anchor[:, 2]
    out["spoke"] = inside
    out["phase"] = model.phase[row, inside]
    out["normal_force"] = force[:, 2]
    out["tangential_x"] = force[:, 0]
    out["tangential_y"] = force[:, 1]
    return out


def spoke_cloud(model: SpokeWheels, row: int, stamp: object, frame_id: str) -> PointCloud2:
    """The cloud of wheel ``row`` with the header of its wrench (``stamp``: a builtin_interfaces Time)."""
    return _cloud_message(spoke_points(model, row), stamp, frame_id)


def _cloud_message(points: np.ndarray, stamp: object, frame_id: str) -> PointCloud2:
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, int(points.size)
    msg.fields = POINT_FIELDS
    msg.is_bigendian = False
    msg.point_step = POINT_DTYPE.itemsize
    msg.row_step = POINT_DTYPE.itemsize * int(points.size)
    msg.data = array.array("B", points.tobytes())  # rclpy serializes an array.array ~10x faster than bytes
    msg.is_dense = True
    return msg


def read_cloud(msg: PointCloud2) -> np.ndarray:
    """The points of a cloud written by :func:`spoke_cloud`, as a POINT_DTYPE array (for consumers and tests)."""
    names = [f.name for f in msg.fields]
    if names != [f[0] for f in FIELDS] or msg.point_step != POINT_DTYPE.itemsize or msg.is_bigendian:
        raise ValueError(f"not a spoke cloud: fields {names}, point_step {msg.point_step}")
    return np.frombuffer(bytes(msg.data), dtype=POINT_DTYPE, count=msg.width * msg.height)


class CloudEncoder:
    """CDR bytes of :func:`spoke_cloud` messages of one frame, without building a message per publication.

    The bytes up to ``point_step`` are a template serialized once (stamp and width are
    written into it); ``row_step``, the data and ``is_dense`` follow. The result
    deserializes to ``spoke_cloud(...)`` (checked at construction) and goes to
    ``Publisher.publish`` and ``BagWriter.write_raw`` as it is: about a tenth of the time
    of building the message and serializing it.
    """

    _SEC, _NANOSEC, _WIDTH, _ROW_STEP = 0x5EC5EC5, 0x0ABCDEF1, 0x3A5A5A5B, 0x2C3C4C5D  # unique in the bytes

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        msg = PointCloud2(height=1, width=self._WIDTH, fields=POINT_FIELDS, is_bigendian=False,
                          point_step=POINT_DTYPE.itemsize, row_step=self._ROW_STEP, is_dense=True)
        msg.header.stamp = Time(sec=self._SEC, nanosec=self._NANOSEC)
        msg.header.frame_id = frame_id
        data = serialize_message(msg)
        self._order = "<" if data[1] & 1 else ">"  # CDR encapsulation: little or big endian
        at = [_offset(data, struct.pack(f"{self._order}{f}", *v)) for f, v in
              (("iI", (self._SEC, self._NANOSEC)), ("I", (self._WIDTH,)), ("I", (self._ROW_STEP,)))]
        self._stamp_at, self._width_at, row_step_at = at
        if data[row_step_at:] != struct.pack(f"{self._order}II", self._ROW_STEP, 0) + b"\x01":
            raise RuntimeError("PointCloud2 CDR layout not as expected")
        self._head = bytearray(data[:row_step_at])
        self._tail = struct.Struct(f"{self._order}II")
        probe = np.zeros(3, dtype=POINT_DTYPE)
        probe["x"], probe["spoke"], probe["phase"], probe["normal_force"] = (0.5, -1.0, 2.0), (4, 5, 6), (1, 2, 3), 7.0
        stamp = 1_234_567_890_123
        expected = _cloud_message(probe, _stamp(stamp), frame_id)
        if deserialize_message(self.encode_points(stamp, probe), PointCloud2) != expected:
            raise RuntimeError("PointCloud2 CDR layout not as expected")

    def encode(self, stamp_ns: int, model: SpokeWheels, row: int) -> bytes:
        """The CDR bytes of ``spoke_cloud(model, row, stamp, frame_id)``."""
        return self.encode_points(stamp_ns, spoke_points(model, row))

    def encode_points(self, stamp_ns: int, points: np.ndarray) -> bytes:
        """The CDR bytes of the cloud of ``points`` (POINT_DTYPE) stamped ``stamp_ns``."""
        head = self._head
        sec, nanosec = divmod(stamp_ns, _NS)
        struct.pack_into(f"{self._order}iI", head, self._stamp_at, sec, nanosec)
        struct.pack_into(f"{self._order}I", head, self._width_at, points.size)
        size = points.nbytes
        return b"".join((head, self._tail.pack(size, size), points.tobytes(), b"\x01"))


def _stamp(ns: int) -> Time:
    sec, nanosec = divmod(ns, _NS)
    return Time(sec=sec, nanosec=nanosec)


def _offset(data: bytes, field: bytes) -> int:
    at = data.find(field)
    if at < 0 or data.find(field, at + 1) >= 0:
        raise RuntimeError(f"cannot place a field of {len(field)} bytes in a PointCloud2 template")
    return at
