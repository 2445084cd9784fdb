"""Read rosbag2 MCAP bags (folders or single ``.mcap`` files): topics, messages, raw CDR bytes.

:func:`read_messages` yields messages in log-time order per file, decoded by :mod:`.cdr`
into the installed Python message classes; :func:`write_order` yields the raw bytes in
the order they were written, which for a bag the node recorded is the order in which it
handled them (what an offline replay needs).
"""
from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.summary import Summary

from ..jsontypes import JSONObject
from . import cdr
from .errors import CdrError, ReaderError
from .mcapfile import MAGIC
from .metadata import METADATA_FILE
from .qos import load_qos

__all__ = ["Channel", "ReaderError", "bag_files", "bag_topics", "read_messages", "write_order"]


def bag_files(bag_path: str | os.PathLike[str]) -> list[Path]:
    """The MCAP files of a bag folder (in metadata.yaml order), or ``[bag_path]`` for a file.

    Raises:
        ReaderError: nothing at ``bag_path``, or a folder without MCAP files.
    """
    path = Path(bag_path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise ReaderError(f"no bag at {path}")
    names: list[str] = []
    try:
        info = yaml.safe_load((path / METADATA_FILE).read_text(encoding="utf-8"))
        names = [Path(p).name for p in info["rosbag2_bagfile_information"]["relative_file_paths"]]
    except FileNotFoundError:
        pass
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise ReaderError(f"unreadable {path / METADATA_FILE}: {exc}") from None
    files = [path / name for name in names] or sorted(path.glob("*.mcap"))
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise ReaderError(f"bag {path} lists missing files {missing}")
    if not files:
        raise ReaderError(f"no MCAP file in bag folder {path}")
    return files


def _check_complete(path: Path, head: bytes, tail: bytes) -> None:
    if head != MAGIC:
        raise ReaderError(f"{path} is not an MCAP file")
    if tail != MAGIC:
        raise ReaderError(
            f"{path} is truncated (no MCAP footer), e.g. its recorder was killed; "
            "run tire_terrain_ros.bag.recover() on it first"
        )


def _open_summary(path: Path, stream: IO[bytes]) -> tuple[SeekingReader, Summary | None]:
    size = stream.seek(0, os.SEEK_END)
    stream.seek(max(size - len(MAGIC), 0))
    tail = stream.read()
    stream.seek(0)
    _check_complete(path, stream.read(len(MAGIC)), tail)
    stream.seek(0)
    reader = SeekingReader(stream)
    try:
        return reader, reader.get_summary()
    except (McapError, ValueError, EOFError) as exc:
        raise ReaderError(f"{path}: unreadable MCAP summary ({exc}); run recover() on it") from None


def _file_topics(path: Path) -> dict[str, str]:
    try:
        with path.open("rb") as stream:
            reader, summary = _open_summary(path, stream)
            if summary is None:
                channels: dict[str, str] = {}
                for schema, channel, _ in reader.iter_messages():
                    channels.setdefault(channel.topic, schema.name if schema else "")
                return channels
            return {c.topic: summary.schemas[c.schema_id].name if c.schema_id else ""
                    for c in summary.channels.values()}
    except OSError as exc:
        raise ReaderError(f"cannot read {path}: {exc}") from None


def bag_topics(bag_path: str | os.PathLike[str]) -> dict[str, str]:
    """Topic name to type name (e.g. ``geometry_msgs/msg/WrenchStamped``) of a bag.

    Raises:
        ReaderError: missing, non-MCAP or truncated file.
    """
    topics: dict[str, str] = {}
    for path in bag_files(bag_path):
        topics.update(_file_topics(path))
    return topics


def read_messages(
    bag_path: str | os.PathLike[str], topics: Iterable[str] | None = None, *, raw: bool = False,
) -> Iterator[tuple[str, str, int, Any]]:
    """Yield ``(topic, type_name, log_time_ns, msg)`` in log-time order per file.

    Args:
        bag_path: a bag folder or an ``.mcap`` file.
        topics: topics to read; all when ``None``.
        raw: yield the CDR bytes instead of deserialized messages.

    Raises:
        ReaderError: missing, non-MCAP or truncated file, a requested topic absent from the
            bag (the message lists the available ones), a non-CDR topic, a type whose
            Python message class is not installed, or bytes that are not its CDR.
    """
    files = bag_files(bag_path)
    wanted = None if topics is None else list(dict.fromkeys(topics))
    if wanted is not None:
        available: dict[str, str] = {}
        for path in files:
            available.update(_file_topics(path))
        absent = [t for t in wanted if t not in available]
        if absent:
            raise ReaderError(f"topic(s) {absent} not in bag {bag_path}; "
                              f"available: {sorted(available)}")
    for path in files:
        try:
            with path.open("rb") as stream:
                reader, _ = _open_summary(path, stream)
                for schema, channel, message in reader.iter_messages(topics=wanted):
                    type_name = schema.name if schema is not None else ""
                    if raw:
                        yield channel.topic, type_name, message.log_time, message.data
                        continue
                    if channel.message_encoding != "cdr":
                        raise ReaderError(f"topic {channel.topic!r} in {path} is encoded as "
                                          f"{channel.message_encoding!r}, not cdr")
                    try:
                        msg = cdr.deserialize(message.data, cdr.message_class(type_name))
                    except CdrError as exc:
                        raise ReaderError(f"topic {channel.topic!r} in {path}: {exc}") from None
                    yield channel.topic, type_name, message.log_time, msg
        except OSError as exc:
            raise ReaderError(f"cannot read {path}: {exc}") from None
        except McapError as exc:
            raise ReaderError(f"{path}: corrupt MCAP data ({exc}); try recover()") from None


@dataclass(frozen=True)
class Channel:
    """A recorded topic as :func:`write_order` yields it: name, type and offered QoS."""

    topic: str
    type_name: str
    qos: list[JSONObject]


def write_order(bag: str | os.PathLike[str], topics: set[str] | None = None) -> Iterator[tuple[Channel, int, bytes]]:
    """Messages of a bag in the order they were written: (channel, log time, CDR bytes).

    Raises:
        ReaderError: missing, non-MCAP, truncated or corrupt file.
    """
    bag_topics(bag)  # checks every file is a complete MCAP file
    for path in bag_files(bag):
        channels: dict[int, Channel] = {}
        try:
            with path.open("rb") as stream:
                for schema, channel, message in SeekingReader(stream).iter_messages(log_time_order=False):
                    if topics is not None and channel.topic not in topics:
                        continue
                    known = channels.get(channel.id)
                    if known is None:
                        known = channels[channel.id] = Channel(
                            channel.topic, schema.name if schema else "",
                            load_qos(channel.metadata.get("offered_qos_profiles", "")))
                    yield known, message.log_time, message.data
        except (McapError, EOFError, ValueError) as exc:
            raise ReaderError(f"{path}: corrupt MCAP data ({exc})") from None
        except OSError as exc:
            raise ReaderError(f"cannot read {path}: {exc}") from None
