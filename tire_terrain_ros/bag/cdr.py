"""CDR encoding of ROS 2 messages without rclpy: the bytes rclpy, Fast DDS and rosbag2 use.

ROS 2 topics carry plain (XCDR1) CDR: a 4-byte encapsulation header (``00 01`` little
endian, ``00 00`` big endian, two option bytes), then the fields in declaration order,
each primitive aligned to its size (counted from after the header), strings as a uint32
length with the terminating NUL, sequences as a uint32 count then the elements, fixed
arrays as the elements alone. Messages are the installed Python message classes
(``geometry_msgs.msg.WrenchStamped``...), which need no rclpy; a field's value has the
type rclpy gives it (``array.array`` for numeric sequences, ``numpy`` arrays for numeric
fixed arrays, lists otherwise), so a decoded message compares equal to rclpy's.

Encoders and decoders are built once per message class from its ``SLOT_TYPES``.
"""
from __future__ import annotations

import array
import importlib
import struct
import sys
from functools import lru_cache
from typing import Any, Callable, TypeVar

import numpy as np
from rosidl_parser import definition as idl

from .errors import CdrError
from .msgdefs import normalize_type_name

__all__ = ["deserialize", "message_class", "serialize"]

_LITTLE = sys.byteorder == "little"
#: struct code of each numeric IDL type (also the array.array typecode).
_NUMERIC = {"float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
            "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q"}
_OTHER = {"boolean": "?", "octet": "c", "char": "B"}
_UNSUPPORTED = (idl.AbstractWString,)

#: A field's value as the generated Python classes hold it: a number, string, array, sequence or nested
#: message, of the type the message definition gives at run time (so no static type fits it).
FieldValue = Any
#: A decoder takes (buffer, position, byte order) and returns (value, new position).
_Decode = Callable[[memoryview, int, str], tuple[FieldValue, int]]
#: An encoder appends a value to the output.
_Encode = Callable[[FieldValue, bytearray], None]
MsgT = TypeVar("MsgT")


def _align(pos: int, size: int) -> int:
    """Position rounded up to a multiple of ``size``, counted from the end of the 4-byte header."""
    return pos + (-(pos - 4)) % size


def _pad(out: bytearray, size: int) -> None:
    out.extend(b"\0" * ((-(len(out) - 4)) % size))


@lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Type`` (or ``pkg/Type``).

    Raises:
        CdrError: the name is malformed or the class is not installed.
    """
    try:
        package, namespace, name = normalize_type_name(type_name).split("/")
        return getattr(importlib.import_module(f"{package}.{namespace}"), name)
    except (ImportError, AttributeError, LookupError) as exc:
        raise CdrError(f"no Python message class for {type_name!r} ({exc})") from None


def _nested_class(t: idl.NamespacedType) -> type:
    return message_class("/".join([*t.namespaces, t.name]))


# -- decoding ---------------------------------------------------------------------------------


def _scalar_decoder(typename: str) -> _Decode:
    code = _NUMERIC.get(typename) or _OTHER.get(typename)
    if code is None:
        raise CdrError(f"IDL type {typename!r} is not supported")
    size = struct.calcsize(code)
    cached = {o: struct.Struct(o + code) for o in "<>"}

    def decode(buf: memoryview, pos: int, order: str) -> tuple[FieldValue, int]:
        pos = _align(pos, size)
        (value,) = cached[order].unpack_from(buf, pos)
        if typename == "char":
            value = chr(value)
        return value, pos + size
    return decode


def _string(buf: memoryview, pos: int, order: str) -> tuple[str, int]:
    pos = _align(pos, 4)
    (length,) = struct.unpack_from(order + "I", buf, pos)
    pos += 4
    if length == 0:
        return "", pos
    end = pos + length
    if end > len(buf):
        raise CdrError(f"string of {length} bytes at offset {pos} runs past the end ({len(buf)} bytes)")
    try:
        return bytes(buf[pos:end - 1]).decode("utf-8"), end
    except UnicodeDecodeError as exc:
        raise CdrError(f"string at offset {pos} is not UTF-8 ({exc})") from None


def _numeric_block(buf: memoryview, pos: int, order: str, code: str, count: int, fixed: bool) -> tuple[FieldValue, int]:
    size = struct.calcsize(code)
    if count:
        pos = _align(pos, size)
    end = pos + count * size
    if end > len(buf):
        raise CdrError(f"{count} elements of {size} bytes at offset {pos} run past the end ({len(buf)} bytes)")
    swap = (order == "<") != _LITTLE
    if fixed:
        values = np.frombuffer(buf, dtype=np.dtype(code).newbyteorder(order), count=count, offset=pos)
        return values.astype(np.dtype(code), copy=True), end
    values = array.array(code)
    values.frombytes(buf[pos:end])
    if swap:
        values.byteswap()
    return values, end


def _element_decoder(t: idl.AbstractType) -> _Decode:
    if isinstance(t, idl.BasicType):
        return _scalar_decoder(t.typename)
    if isinstance(t, idl.AbstractString):
        return _string
    if isinstance(t, idl.NamespacedType):
        cls = _nested_class(t)
        return lambda buf, pos, order: _decoder(cls)(buf, pos, order)
    raise CdrError(f"IDL type {type(t).__name__} is not supported")


def _field_decoder(t: idl.AbstractType) -> _Decode:
    if isinstance(t, _UNSUPPORTED):
        raise CdrError(f"IDL type {type(t).__name__} is not supported")
    if not isinstance(t, idl.AbstractNestedType):
        return _element_decoder(t)
    value_type = t.value_type
    fixed = isinstance(t, idl.Array)
    numeric = isinstance(value_type, idl.BasicType) and value_type.typename in _NUMERIC
    element = None if numeric else _element_decoder(value_type)

    def decode(buf: memoryview, pos: int, order: str) -> tuple[FieldValue, int]:
        if fixed:
            count = t.size
        else:
            pos = _align(pos, 4)
            (count,) = struct.unpack_from(order + "I", buf, pos)
            pos += 4
            if count > len(buf) - pos:
                raise CdrError(f"sequence of {count} elements at offset {pos} cannot fit in {len(buf)} bytes")
        if numeric:
            return _numeric_block(buf, pos, order, _NUMERIC[value_type.typename], count, fixed)
        items = []
        for _ in range(count):
            item, pos = element(buf, pos, order)  # type: ignore[misc]
            items.append(item)
        return items, pos
    return decode


@lru_cache(maxsize=None)
def _decoder(cls: type) -> _Decode:
    names = [f"_{name}" for name in cls.get_fields_and_field_types()]
    fields = list(zip(names, (_field_decoder(t) for t in cls.SLOT_TYPES)))
    check = cls()._check_fields

    def decode(buf: memoryview, pos: int, order: str) -> tuple[FieldValue, int]:
        msg = cls.__new__(cls)
        msg._check_fields = check
        for slot, field in fields:
            value, pos = field(buf, pos, order)
            setattr(msg, slot, value)
        return msg, pos
    return decode


def deserialize(data: bytes | bytearray | memoryview, msg_class: type[MsgT]) -> MsgT:
    """The message of class ``msg_class`` encoded in the CDR bytes ``data``.

    Raises:
        CdrError: not CDR (bad encapsulation header), truncated, or not of this type.
    """
    buf = memoryview(data).cast("B")
    if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
        raise CdrError(f"{msg_class.__name__}: {len(buf)} bytes without a CDR encapsulation header")
    try:
        msg, _ = _decoder(msg_class)(buf, 4, "<" if buf[1] == 1 else ">")
    except (struct.error, IndexError, ValueError) as exc:
        if isinstance(exc, CdrError):
            raise CdrError(f"{msg_class.__name__}: {exc}") from None
        raise CdrError(f"{msg_class.__name__}: truncated or malformed CDR ({exc})") from None
    return msg


# -- encoding ---------------------------------------------------------------------------------


def _scalar_encoder(typename: str) -> _Encode:
    code = _NUMERIC.get(typename) or _OTHER.get(typename)
    if code is None:
        raise CdrError(f"IDL type {typename!r} is not supported")
    size = struct.calcsize(code)
    packer = struct.Struct("<" + code)

    def encode(value: FieldValue, out: bytearray) -> None:
        _pad(out, size)
        out.extend(packer.pack(ord(value) if typename == "char" and isinstance(value, str) else value))
    return encode


def _encode_string(value: str, out: bytearray) -> None:
    data = value.encode("utf-8")
    _pad(out, 4)
    out.extend(struct.pack("<I", len(data) + 1))
    out.extend(data)
    out.append(0)


def _element_encoder(t: idl.AbstractType) -> _Encode:
    if isinstance(t, idl.BasicType):
        return _scalar_encoder(t.typename)
    if isinstance(t, idl.AbstractString):
        return _encode_string
    if isinstance(t, idl.NamespacedType):
        cls = _nested_class(t)
        return lambda value, out: _encoder(cls)(value, out)
    raise CdrError(f"IDL type {type(t).__name__} is not supported")


def _field_encoder(t: idl.AbstractType) -> _Encode:
    if isinstance(t, _UNSUPPORTED):
        raise CdrError(f"IDL type {type(t).__name__} is not supported")
    if not isinstance(t, idl.AbstractNestedType):
        return _element_encoder(t)
    value_type = t.value_type
    fixed = isinstance(t, idl.Array)
    bound = getattr(t, "maximum_size", None)
    code = _NUMERIC.get(value_type.typename) if isinstance(value_type, idl.BasicType) else None
    element = None if code else _element_encoder(value_type)

    def encode(value: FieldValue, out: bytearray) -> None:
        count = len(value)
        if fixed and count != t.size:
            raise CdrError(f"fixed array of {t.size} holds {count} elements")
        if bound is not None and count > bound:
            raise CdrError(f"bounded sequence of at most {bound} holds {count} elements")
        if not fixed:
            _pad(out, 4)
            out.extend(struct.pack("<I", count))
        if code:
            if count:
                _pad(out, struct.calcsize(code))
                out.extend(np.asarray(value, dtype=np.dtype(code).newbyteorder("<")).tobytes())
            return
        for item in value:
            element(item, out)  # type: ignore[misc]
    return encode


@lru_cache(maxsize=None)
def _encoder(cls: type) -> _Encode:
    names = [f"_{name}" for name in cls.get_fields_and_field_types()]
    fields = list(zip(names, (_field_encoder(t) for t in cls.SLOT_TYPES)))

    def encode(msg: object, out: bytearray) -> None:
        for slot, field in fields:
            field(getattr(msg, slot), out)
    return encode


def serialize(msg: object) -> bytes:
    """The CDR bytes (little endian, padded to a multiple of 4) of the message ``msg``.

    Raises:
        CdrError: ``msg`` is not a ROS message, or a field's value cannot be encoded.
    """
    cls = type(msg)
    if not hasattr(cls, "SLOT_TYPES"):
        raise CdrError(f"{cls.__module__}.{cls.__qualname__} is not a ROS message class")
    out = bytearray(b"\x00\x01\x00\x00")
    try:
        _encoder(cls)(msg, out)
    except (struct.error, TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, CdrError):
            raise CdrError(f"{cls.__name__}: {exc}") from None
        raise CdrError(f"{cls.__name__}: a field cannot be encoded ({exc})") from None
    out.extend(b"\0" * (-len(out) % 4))
    return bytes(out)
