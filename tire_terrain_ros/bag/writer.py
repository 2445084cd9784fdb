"""Write one rosbag2 bag folder (MCAP storage), as ``ros2 bag record`` lays it out.

A bag folder holds ``metadata.yaml`` and ``<folder name>_0.mcap``: MCAP profile ``ros2``,
``ros2msg`` schemas, CDR messages, metadata version 9. Messages are grouped in small
chunks that are written whole and unbuffered (:mod:`.mcapfile`), and ``metadata.yaml``
exists from the start, so a recorder killed outright leaves a folder whose complete
chunks :func:`~.recovery.recover` turns back into a valid bag. Closing on a signal is the
recorder's business (``tire_terrain_ros.ros.recorder``); this writer only lets it wait
until a write in progress is complete (:meth:`BagWriter.defer_if_writing`).
"""
from __future__ import annotations

import contextlib
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from ..jsontypes import JSONObject
from . import cdr
from .errors import CdrError, MessageDefinitionError, RecordingError
from .mcapfile import DEFAULT_CHUNK_SIZE, McapFile
from .metadata import METADATA_FILE, TMP_SUFFIXES, TopicInfo, bag_info, ros_distro, rosbag2_record, write_metadata
from .msgdefs import message_definition, normalize_type_name, type_hash
from .qos import QosProfile, dump_qos, qos_to_dict

#: QoS offered on a topic: a profile, a sequence of them, or entries already converted; None records none.
OfferedQos = QosProfile | Mapping[str, object] | Sequence[QosProfile | Mapping[str, object]] | None

__all__ = ["BagWriter"]


# --- writer -----------------------------------------------------------------------------------


@dataclass
class _Topic(TopicInfo):
    channel_id: int = 0
    msg_class: type | None = field(default=None, repr=False)


def _is_bag_entry(path: Path) -> bool:
    name = path.name
    return path.is_file() and (name == METADATA_FILE or name.endswith(".mcap")
                               or name.endswith(TMP_SUFFIXES))


def _prepare_folder(path: Path, overwrite: bool) -> None:
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise RecordingError(f"bag {path} already exists; pass overwrite=True to replace it")
        if not path.is_dir():
            raise RecordingError(f"cannot overwrite {path}: it is not a bag folder")
        strays = sorted(p.name for p in path.iterdir() if not _is_bag_entry(p))
        if strays:
            raise RecordingError(f"refusing to overwrite {path}: it holds non-bag entries {strays}")
        shutil.rmtree(path)
    try:
        path.mkdir(parents=True)
    except OSError as exc:
        raise RecordingError(f"cannot create bag folder {path}: {exc}") from exc


class BagWriter:
    """Writes one rosbag2 bag folder with MCAP storage.

    Messages are buffered in chunks of about ``chunk_size`` bytes; a chunk is also written
    when ``flush_interval`` seconds have passed since the last one, and ``metadata.yaml`` is
    then refreshed. After a SIGKILL, at most the open chunk is lost (see :func:`recover`).
    The writer is thread safe; use it as a context manager or call :meth:`close`.

    Args:
        path: bag folder to create; the MCAP file is ``<path>/<path.name>_0.mcap``.
        overwrite: replace an existing bag folder (only if it holds nothing but bag files).
        chunk_size: uncompressed bytes per chunk.
        compression: chunk compression, ``"none"``, ``"lz4"`` or ``"zstd"`` (if installed).
        flush_interval: seconds between time-triggered chunk writes; ``None`` disables them.
        custom_data: string pairs stored as ``custom_data`` in metadata.yaml.

    Raises:
        RecordingError: the folder exists (and ``overwrite`` is false) or cannot be created.
    """

    def __init__(self, path: str | os.PathLike[str], *, overwrite: bool = False,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "none",
                 flush_interval: float | None = 1.0,
                 custom_data: Mapping[str, str] | None = None) -> None:
        if chunk_size <= 0:
            raise RecordingError(f"chunk_size must be positive for bag {path}, got {chunk_size}")
        self._dir = Path(path)
        _prepare_folder(self._dir, overwrite)
        self._file = McapFile(self._dir / f"{self._dir.name}_0.mcap",
                               chunk_size=chunk_size, compression=compression)
        self._flush_interval = flush_interval
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._distro = ros_distro()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._main_depth = 0
        self._deferred: list[Callable[[], None]] = []
        self._closed = False
        self._last_flush = time.monotonic()
        write_metadata(self._dir, self._info())

    # -- properties

    @property
    def path(self) -> Path:
        """The bag folder."""
        return self._dir

    @property
    def mcap_path(self) -> Path:
        """The MCAP file inside the bag folder."""
        return self._file.path

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._file.info.count

    @property
    def topics(self) -> dict[str, str]:
        """Topic name to type name for every added topic."""
        return {name: t.type_name for name, t in self._topics.items()}

    # -- internals

    @contextlib.contextmanager
    def _critical(self) -> Iterator[None]:
        """Hold the lock; a signal handler that interrupts the main thread here is deferred."""
        main = threading.current_thread() is threading.main_thread()
        if main:
            self._main_depth += 1
        try:
            with self._lock:
                yield
        finally:
            if main:
                self._main_depth -= 1
                if not self._main_depth and self._deferred:
                    deferred, self._deferred = self._deferred, []
                    for callback in deferred:
                        callback()

    def defer_if_writing(self, callback: Callable[[], None]) -> bool:
        """If the main thread is inside a call of this writer, run ``callback`` when it returns.

        A signal handler runs in the main thread between two bytecodes, possibly in the
        middle of a write; it calls this first, so that it never closes the bag under a
        half-written chunk. Returns whether the callback was deferred (else: call it now).
        """
        if self._main_depth:
            self._deferred.append(callback)
            return True
        return False

    def _check_open(self) -> None:
        if self._closed:
            raise RecordingError(f"bag {self._dir} is closed")

    def _info(self) -> JSONObject:
        return bag_info([self._file.info], self._topics.values(), self._custom_data,
                         self._distro)

    def _flush_locked(self) -> None:
        try:
            self._file.flush()
        except OSError as exc:
            raise RecordingError(f"cannot write {self._file.path}: {exc}") from exc
        write_metadata(self._dir, self._info())
        self._last_flush = time.monotonic()

    # -- public API

    def add_topic(self, topic: str, type_name: str, qos: OfferedQos = None) -> None:
        """Declare a topic before writing to it.

        Args:
            topic: fully qualified topic name, e.g. ``/wheel/wrench``.
            type_name: message type, e.g. ``geometry_msgs/msg/WrenchStamped``.
            qos: offered QoS: an ``rclpy.qos.QoSProfile``, a sequence of them, or
                already-converted dicts (see :func:`qos_to_dict`); ``None`` records none.

        Raises:
            RecordingError: the topic name is invalid, the topic exists with another type,
                or the type's definition or Python class is not installed.
        """
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise RecordingError(f"topic {topic!r} for bag {self._dir} must start with '/'")
        try:
            full_type = normalize_type_name(type_name)
            definition = message_definition(full_type)
        except MessageDefinitionError as exc:
            raise RecordingError(f"topic {topic!r}: {exc}") from None
        try:
            msg_class = cdr.message_class(full_type)
        except CdrError as exc:
            raise RecordingError(f"topic {topic!r}: cannot import {full_type}: {exc}") from None
        try:
            digest = type_hash(full_type)
        except MessageDefinitionError:
            digest = ""
        many = isinstance(qos, Sequence) and not isinstance(qos, (str, bytes))
        try:
            profiles = [qos_to_dict(p) for p in (qos if many else [] if qos is None else [qos])]
        except AttributeError as exc:
            raise RecordingError(f"topic {topic!r}: {qos!r} is not a QoS profile") from exc
        with self._critical():
            self._check_open()
            known = self._topics.get(topic)
            if known is not None:
                if known.type_name != full_type:
                    raise RecordingError(f"topic {topic!r} already recorded as "
                                         f"{known.type_name}, not {full_type}")
                return
            schema_id = self._schemas.get(full_type)
            if schema_id is None:
                schema_id = self._file.add_schema(full_type, "ros2msg", definition.encode())
                self._schemas[full_type] = schema_id
            channel_id = self._file.add_channel(
                topic, "cdr", schema_id,
                {"offered_qos_profiles": dump_qos(profiles), "topic_type_hash": digest})
            self._topics[topic] = _Topic(topic, full_type, profiles, digest,
                                         channel_id=channel_id, msg_class=msg_class)
            write_metadata(self._dir, self._info())

    def write(self, topic: str, msg: object, log_time_ns: int) -> None:
        """Serialize ``msg`` to CDR and append it to ``topic``.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            msg: ROS message instance of the topic's type.
            log_time_ns: receive time in nanoseconds (e.g. since the Unix epoch).

        Raises:
            RecordingError: unknown topic, wrong message type, bad time, or closed bag.
        """
        known = self._topics.get(topic)
        if known is None:
            self._unknown_topic(topic)
        if known.msg_class is not None and not isinstance(msg, known.msg_class):
            raise RecordingError(f"topic {topic!r} records {known.type_name}, "
                                 f"got {type(msg).__module__}.{type(msg).__qualname__}")
        try:
            data = cdr.serialize(msg)
        except CdrError as exc:
            raise RecordingError(f"topic {topic!r}: {exc}") from None
        self.write_raw(topic, data, log_time_ns)

    def write_raw(self, topic: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None) -> None:
        """Append already CDR-serialized ``data`` to ``topic``.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            data: CDR bytes of one message of the topic's type.
            log_time_ns: receive time in nanoseconds.
            publish_time_ns: publish time; defaults to ``log_time_ns`` as in rosbag2.

        Raises:
            RecordingError: unknown topic, bad time, or closed bag (or an I/O failure).
        """
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        if not (0 <= log_time < 2**64 and 0 <= publish_time < 2**64):
            raise RecordingError(f"topic {topic!r}: time {log_time_ns} ns is outside "
                                 f"[0, 2**64) for bag {self._dir}")
        payload = bytes(data)
        with self._critical():
            self._check_open()
            known = self._topics.get(topic)
            if known is None:
                self._unknown_topic(topic)
            try:
                self._file.add_message(known.channel_id, log_time, payload, publish_time)
            except OSError as exc:
                raise RecordingError(f"cannot write {self._file.path}: {exc}") from exc
            known.count += 1
            interval = self._flush_interval
            if interval is not None and time.monotonic() - self._last_flush >= interval:
                self._flush_locked()

    def _unknown_topic(self, topic: str) -> NoReturn:
        raise RecordingError(f"topic {topic!r} was not added to bag {self._dir} "
                             f"(known: {sorted(self._topics)})")

    def flush(self) -> None:
        """Write the open chunk and refresh metadata.yaml (e.g. from a timer when idle).

        Raises:
            RecordingError: the bag is closed or cannot be written.
        """
        with self._critical():
            self._check_open()
            self._flush_locked()

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and the final metadata.yaml. Idempotent.

        Raises:
            RecordingError: the files cannot be written.
        """
        with self._critical():
            if self._closed:
                return
            self._closed = True
            info = self._info()
            try:
                self._file.finish(rosbag2_record(info))
            except OSError as exc:
                raise RecordingError(f"cannot finish {self._file.path}: {exc}") from exc
            finally:
                write_metadata(self._dir, info)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"BagWriter({str(self._dir)!r}, {state}, {self.message_count} messages)"
