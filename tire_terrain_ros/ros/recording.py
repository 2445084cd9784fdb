"""Record ROS 2 messages into rosbag2 bag folders (MCAP storage), tolerant of crashes.

A bag folder holds ``metadata.yaml`` and ``<folder name>_0.mcap``, laid out as
``ros2 bag record`` (Jazzy) writes them: MCAP profile ``ros2``, ``ros2msg`` schemas, CDR
messages, metadata version 9. Messages are grouped in small chunks that are written whole
and unbuffered, and ``metadata.yaml`` exists from the start, so a recorder killed outright
leaves a folder whose complete chunks :func:`recover` turns back into a valid bag.
:func:`install_signal_handlers` closes a bag properly on SIGINT and SIGTERM.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from .. import __version__
from .msgdefs import MessageDefinitionError, message_definition, normalize_type_name, type_hash

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "METADATA_FILE",
    "BagWriter",
    "RecordingError",
    "install_signal_handlers",
    "qos_to_dict",
    "recover",
]

METADATA_FILE = "metadata.yaml"
DEFAULT_CHUNK_SIZE = 256 * 1024
METADATA_VERSION = 9
_MAGIC = b"\x89MCAP0\r\n"
_LIBRARY = f"tire_terrain_ros/{__version__}; {LIBRARY_IDENTIFIER}"
_COMPRESSION = {"none": CompressionType.NONE, "": CompressionType.NONE,
                "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}
_MESSAGE_OVERHEAD = 31  # opcode, length, channel id, sequence, log and publish time
_TMP_SUFFIXES = (".recover", ".tmp")


class RecordingError(Exception):
    """A bag cannot be created, written, closed or recovered; the message names the path or topic."""


# --- metadata -------------------------------------------------------------------------------


def _duration_dict(duration: Any) -> dict[str, int]:
    ns = int(duration.nanoseconds)
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def qos_to_dict(profile: Any) -> dict[str, Any]:
    """Convert an ``rclpy.qos.QoSProfile`` to rosbag2's version-9 ``offered_qos_profiles`` entry.

    A mapping is taken as already converted and returned as a plain dict.
    """
    if isinstance(profile, Mapping):
        return dict(profile)
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": _duration_dict(profile.deadline),
        "lifespan": _duration_dict(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": _duration_dict(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def _dump_qos(profiles: list[dict[str, Any]]) -> str:
    return yaml.safe_dump(profiles, sort_keys=False).strip() if profiles else "[]"


def _load_qos(text: str) -> list[dict[str, Any]]:
    with contextlib.suppress(yaml.YAMLError):
        loaded = yaml.safe_load(text) if text else []
        if isinstance(loaded, list) and all(isinstance(p, dict) for p in loaded):
            return loaded
    return []


@dataclass
class _TopicInfo:
    name: str
    type_name: str
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    serialization_format: str = "cdr"


@dataclass
class _FileInfo:
    name: str
    count: int = 0
    start_ns: int | None = None
    end_ns: int = 0


def _bag_info(files: Sequence[_FileInfo], topics: Iterable[_TopicInfo],
              custom_data: Mapping[str, str] | None, ros_distro: str) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of metadata.yaml (version 9)."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    start = min(starts, default=0)
    end = max((f.end_ns for f in files if f.start_ns is not None), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": t.qos,
                                "type_description_hash": t.type_hash},
             "message_count": t.count}
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.name for f in files],
        "files": [
            {"path": f.name,
             "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
             "duration": {"nanoseconds": f.end_ns - f.start_ns if f.start_ns is not None else 0},
             "message_count": f.count}
            for f in files
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro,
    }


def _write_metadata_yaml(bag_dir: Path, info: dict[str, Any]) -> None:
    """Replace ``metadata.yaml`` atomically, so a crash never leaves half a file."""
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    tmp = bag_dir / f".{METADATA_FILE}.tmp"
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, bag_dir / METADATA_FILE)
    except OSError as exc:
        raise RecordingError(f"cannot write {bag_dir / METADATA_FILE}: {exc}") from exc


def _read_metadata_yaml(bag_dir: Path) -> dict[str, Any]:
    """The bag information of ``bag_dir``, or an empty dict when absent or unreadable."""
    with contextlib.suppress(OSError, yaml.YAMLError, AttributeError, TypeError):
        info = yaml.safe_load((bag_dir / METADATA_FILE).read_text(encoding="utf-8"))
        return dict(info.get("rosbag2_bagfile_information") or {})
    return {}


def _ros_distro() -> str:
    return os.environ.get("ROS_DISTRO") or "jazzy"


# --- low-level MCAP file ----------------------------------------------------------------------


class _UnbufferedSink:
    """Write-through stream for the mcap writer: each record batch reaches the OS at once.

    Deliberately not an ``io.RawIOBase``, which the mcap writer would wrap in a buffer.
    """

    def __init__(self, path: Path) -> None:
        self._file = open(path, "xb", buffering=0)  # noqa: SIM115 - closed by close()
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data).cast("B")
        while view:
            view = view[self._file.write(view):]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here."""

    def close(self, sync: bool) -> None:
        if sync:
            os.fsync(self._file.fileno())
        self._file.close()


class _McapFile:
    """One ``ros2``-profile MCAP file whose chunk boundaries this class decides."""

    def __init__(self, path: Path, *, chunk_size: int, compression: str) -> None:
        if compression not in _COMPRESSION:
            raise RecordingError(f"unknown compression {compression!r} for {path}; "
                                 f"use one of {sorted(k for k in _COMPRESSION if k)}")
        self.path = path
        self.info = _FileInfo(path.name)
        self.channel_counts: dict[int, int] = {}
        self._chunk_size = chunk_size
        self._pending_bytes = 0
        self._pending_messages = 0
        try:
            self._sink = _UnbufferedSink(path)
        except OSError as exc:
            raise RecordingError(f"cannot create {path}: {exc}") from exc
        try:
            # The writer never closes a chunk by itself; add_message() does, at chunk_size.
            self._writer = Writer(self._sink, chunk_size=2**62,
                                  compression=_COMPRESSION[compression])
            self._writer.start(profile="ros2", library=_LIBRARY)
        except Exception as exc:
            self._sink.close(sync=False)
            raise RecordingError(f"cannot start MCAP file {path}: {exc}") from exc

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._pending_bytes += len(name) + len(data)
        return self._writer.register_schema(name=name, encoding=encoding, data=data)

    def add_channel(self, topic: str, encoding: str, schema_id: int,
                    metadata: Mapping[str, str]) -> int:
        self._pending_bytes += len(topic) + sum(len(k) + len(v) for k, v in metadata.items())
        channel_id = self._writer.register_channel(topic=topic, message_encoding=encoding,
                                                   schema_id=schema_id, metadata=dict(metadata))
        self.channel_counts[channel_id] = 0
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes,
                    publish_time: int, sequence: int = 0) -> None:
        self._writer.add_message(channel_id=channel_id, log_time=log_time, data=data,
                                 publish_time=publish_time, sequence=sequence)
        self.channel_counts[channel_id] += 1
        info = self.info
        info.count += 1
        info.start_ns = log_time if info.start_ns is None else min(info.start_ns, log_time)
        info.end_ns = max(info.end_ns, log_time)
        self._pending_messages += 1
        self._pending_bytes += _MESSAGE_OVERHEAD + len(data)
        if self._pending_bytes >= self._chunk_size:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk (if it holds messages) to the file."""
        if self._pending_messages:
            self._writer.flush()
            self._pending_messages = 0
            self._pending_bytes = 0

    def finish(self, metadata: Mapping[str, Mapping[str, str]]) -> None:
        """Write the last chunk, metadata records, the summary and the footer; close."""
        try:
            self.flush()
            for name, values in metadata.items():
                self._writer.add_metadata(name, dict(values))
            self._writer.finish()
        finally:
            self._sink.close(sync=True)

    def abandon(self) -> None:
        self._sink.close(sync=False)


def _rosbag2_record(info: dict[str, Any]) -> dict[str, dict[str, str]]:
    return {"rosbag2": {"serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                        "ROS_DISTRO": info["ros_distro"]}}


# --- writer -----------------------------------------------------------------------------------


@dataclass
class _Topic(_TopicInfo):
    channel_id: int = 0
    msg_class: type | None = field(default=None, repr=False)


def _message_class(type_name: str) -> type:
    package, namespace, name = normalize_type_name(type_name).split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def _is_bag_entry(path: Path) -> bool:
    name = path.name
    return path.is_file() and (name == METADATA_FILE or name.endswith(".mcap")
                               or name.endswith(_TMP_SUFFIXES))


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
        self._file = _McapFile(self._dir / f"{self._dir.name}_0.mcap",
                               chunk_size=chunk_size, compression=compression)
        self._flush_interval = flush_interval
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._distro = _ros_distro()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._main_depth = 0
        self._deferred: list[Callable[[], None]] = []
        self._closed = False
        self._last_flush = time.monotonic()
        _write_metadata_yaml(self._dir, self._info())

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

    def _check_open(self) -> None:
        if self._closed:
            raise RecordingError(f"bag {self._dir} is closed")

    def _info(self) -> dict[str, Any]:
        return _bag_info([self._file.info], self._topics.values(), self._custom_data,
                         self._distro)

    def _flush_locked(self) -> None:
        try:
            self._file.flush()
        except OSError as exc:
            raise RecordingError(f"cannot write {self._file.path}: {exc}") from exc
        _write_metadata_yaml(self._dir, self._info())
        self._last_flush = time.monotonic()

    # -- public API

    def add_topic(self, topic: str, type_name: str, qos: Any = None) -> None:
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
            msg_class = _message_class(full_type)
        except (ImportError, AttributeError) as exc:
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
                {"offered_qos_profiles": _dump_qos(profiles), "topic_type_hash": digest})
            self._topics[topic] = _Topic(topic, full_type, profiles, digest,
                                         channel_id=channel_id, msg_class=msg_class)
            _write_metadata_yaml(self._dir, self._info())

    def write(self, topic: str, msg: Any, log_time_ns: int) -> None:
        """Serialize ``msg`` to CDR and append it to ``topic``.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            msg: ROS message instance of the topic's type.
            log_time_ns: receive time in nanoseconds (e.g. since the Unix epoch).

        Raises:
            RecordingError: unknown topic, wrong message type, bad time, or closed bag.
        """
        from rclpy.serialization import serialize_message

        known = self._topics.get(topic)
        if known is None:
            self._unknown_topic(topic)
        if known.msg_class is not None and not isinstance(msg, known.msg_class):
            raise RecordingError(f"topic {topic!r} records {known.type_name}, "
                                 f"got {type(msg).__module__}.{type(msg).__qualname__}")
        self.write_raw(topic, serialize_message(msg), log_time_ns)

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
                self._file.finish(_rosbag2_record(info))
            except OSError as exc:
                raise RecordingError(f"cannot finish {self._file.path}: {exc}") from exc
            finally:
                _write_metadata_yaml(self._dir, info)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"BagWriter({str(self._dir)!r}, {state}, {self.message_count} messages)"


# --- signals ----------------------------------------------------------------------------------


def install_signal_handlers(
    writer: BagWriter, signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM),
) -> Callable[[], None]:
    """Close ``writer`` when the process receives one of ``signals``, then chain on.

    After closing, each handler passes the signal to the handler it replaced; where that
    was the default, SIGINT raises ``KeyboardInterrupt`` and other signals raise
    ``SystemExit(128 + signum)``, so ``finally`` blocks still run. A signal the process
    ignores stays ignored. A signal that interrupts the writer mid-write is handled once
    that write is complete. Several writers can be guarded by calling this once per
    writer. Call it from the main thread, before ``rclpy.init()``, so that rclpy's own
    handler forwards to these.

    Returns:
        A function that restores the replaced handlers (where still installed).
    """
    previous: dict[int, Any] = {}
    for signum in signals:
        handler = signal.getsignal(signum)
        if handler is not signal.SIG_IGN:
            previous[signal.Signals(signum)] = handler
    active = True

    def on_signal(signum: int, frame: Any) -> None:
        if writer._main_depth:  # interrupted inside the writer: finish that call first
            writer._deferred.append(lambda: on_signal(signum, frame))
            return
        if active:
            writer.close()
        chained = previous.get(signum)
        if callable(chained):
            chained(signum, frame)
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt
        else:
            raise SystemExit(128 + signum)

    for signum in previous:
        signal.signal(signum, on_signal)

    def restore() -> None:
        nonlocal active
        active = False
        for signum, handler in previous.items():
            if signal.getsignal(signum) is on_signal:
                signal.signal(signum, signal.SIG_DFL if handler is None else handler)

    return restore


# --- recovery ---------------------------------------------------------------------------------


def _intact_summary(path: Path) -> Any:
    """The summary of a complete MCAP file, or ``None`` if the file is truncated."""
    with path.open("rb") as stream:
        stream.seek(0, os.SEEK_END)
        if stream.tell() < 2 * len(_MAGIC):
            return None
        stream.seek(-len(_MAGIC), os.SEEK_END)
        if stream.read() != _MAGIC:
            return None
        stream.seek(0)
        try:
            summary = SeekingReader(stream).get_summary()
        except Exception:  # any malformed footer or summary means: rebuild the file
            return None
    return summary if summary is not None and summary.statistics is not None else None


def _topics_from_channels(channels: Iterable[Channel], schemas: Mapping[int, Schema],
                          counts: Mapping[int, int]) -> list[_TopicInfo]:
    topics = []
    for channel in channels:
        schema = schemas.get(channel.schema_id)
        topics.append(_TopicInfo(
            name=channel.topic,
            type_name=schema.name if schema is not None else "",
            qos=_load_qos(channel.metadata.get("offered_qos_profiles", "")),
            type_hash=channel.metadata.get("topic_type_hash", ""),
            count=counts.get(channel.id, 0),
            serialization_format=channel.message_encoding,
        ))
    return topics


def _stream_records(path: Path) -> Iterator[Any]:
    """Records of ``path`` up to the first broken one: chunks are taken whole or not at all."""
    with path.open("rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        head = stream.read(len(_MAGIC))
        if not _MAGIC.startswith(head) or size == 0:
            if _MAGIC.startswith(head):  # killed before the header was written
                return
            raise RecordingError(f"{path} is not an MCAP file")
        stream.seek(0)
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True,
                              record_size_limit=size)
        records = iter(reader.records)
        while True:
            try:
                record = next(records)
                inner = breakup_chunk(record, validate_crc=True) if isinstance(
                    record, Chunk) else [record]
            except Exception:  # end of file, or a truncated or corrupt record: stop here
                return
            if isinstance(record, DataEnd):
                return
            yield from ((record, r) for r in inner)


def _rebuild(path: Path, custom_data: Mapping[str, str], distro: str) -> tuple[_FileInfo,
                                                                             list[_TopicInfo]]:
    """Rewrite a truncated MCAP file in place from its complete records."""
    tmp = path.with_name(path.name + ".recover")
    tmp.unlink(missing_ok=True)
    out: _McapFile | None = None
    schemas: dict[int, Schema] = {}
    schema_ids: dict[int, int] = {}
    channels: dict[int, Channel] = {}
    channel_ids: dict[int, int] = {}
    extra_metadata: dict[str, dict[str, str]] = {}
    try:
        for outer, record in _stream_records(path):
            if isinstance(record, Header):
                continue
            if out is None:
                compression = outer.compression if isinstance(outer, Chunk) else ""
                if compression not in _COMPRESSION:
                    compression = ""
                out = _McapFile(tmp, chunk_size=DEFAULT_CHUNK_SIZE, compression=compression)
            if isinstance(record, Schema) and record.id not in schema_ids:
                schemas[record.id] = record
                schema_ids[record.id] = out.add_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channels[record.id] = record
                channel_ids[record.id] = out.add_channel(
                    record.topic, record.message_encoding,
                    schema_ids.get(record.schema_id, 0), record.metadata)
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                out.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                                record.publish_time, record.sequence)
            elif isinstance(record, Metadata) and record.name != "rosbag2":
                extra_metadata[record.name] = dict(record.metadata)
        if out is None:
            out = _McapFile(tmp, chunk_size=DEFAULT_CHUNK_SIZE, compression="")
        counts = {old: out.channel_counts[new] for old, new in channel_ids.items()}
        topics = _topics_from_channels(channels.values(), schemas, counts)
        out.info.name = path.name
        info = _bag_info([out.info], topics, custom_data, distro)
        out.finish({**extra_metadata, **_rosbag2_record(info)})
        file_info = out.info
        out = None
        os.replace(tmp, path)
    except OSError as exc:
        raise RecordingError(f"cannot recover {path}: {exc}") from exc
    finally:
        if out is not None:
            out.abandon()
        tmp.unlink(missing_ok=True)
    return file_info, topics


def _summary_stats(path: Path, summary: Any) -> tuple[_FileInfo, list[_TopicInfo]]:
    stats = summary.statistics
    info = _FileInfo(path.name, stats.message_count,
                     stats.message_start_time if stats.message_count else None,
                     stats.message_end_time)
    topics = _topics_from_channels(summary.channels.values(), summary.schemas,
                                   stats.channel_message_counts)
    return info, topics


def _recovery_targets(path: Path) -> tuple[Path | None, dict[str, Any], list[Path]]:
    """Bag folder (or ``None`` for a lone MCAP file), its old metadata, and its MCAP files."""
    if path.is_file():
        old = _read_metadata_yaml(path.parent)
        listed = [Path(p).name for p in old.get("relative_file_paths") or []]
        if not (path.parent / METADATA_FILE).is_file() or (listed and path.name not in listed):
            return None, {}, [path]
        path = path.parent
    if not path.is_dir():
        raise RecordingError(f"no bag at {path}")
    old = _read_metadata_yaml(path)
    names = [Path(p).name for p in old.get("relative_file_paths") or []]
    files = [path / n for n in names if (path / n).is_file()] or sorted(path.glob("*.mcap"))
    if not files:
        raise RecordingError(f"no MCAP file in bag folder {path}")
    return path, old, files


def recover(path: str | os.PathLike[str]) -> int:
    """Make an interrupted recording a valid bag again and rewrite its metadata.yaml.

    A truncated MCAP file (e.g. from a recorder killed with SIGKILL) is rewritten with every
    message of its complete chunks and a fresh summary; complete files are kept as they are.
    metadata.yaml is then rebuilt from the files, keeping the old ``custom_data``.

    Args:
        path: a bag folder, or an MCAP file (its folder's metadata.yaml is rewritten too).

    Returns:
        The number of messages the recovered bag holds.

    Raises:
        RecordingError: no bag or MCAP file at ``path``, or it cannot be rewritten.
    """
    bag_dir, old, files = _recovery_targets(Path(path))
    custom_data = old.get("custom_data") or {}
    distro = str(old.get("ros_distro") or _ros_distro())
    file_infos: list[_FileInfo] = []
    topics: dict[str, _TopicInfo] = {}
    for mcap_path in files:
        summary = _intact_summary(mcap_path)
        if summary is not None:
            file_info, file_topics = _summary_stats(mcap_path, summary)
        else:
            file_info, file_topics = _rebuild(mcap_path, custom_data, distro)
        file_infos.append(file_info)
        for topic in file_topics:
            if topic.name in topics:
                topics[topic.name].count += topic.count
            else:
                topics[topic.name] = topic
    if bag_dir is not None:
        _write_metadata_yaml(bag_dir, _bag_info(file_infos, topics.values(), custom_data, distro))
        for stale in bag_dir.iterdir():
            if stale.name.endswith(_TMP_SUFFIXES) and stale.is_file():
                stale.unlink()
    return sum(f.count for f in file_infos)
