"""Recovery of interrupted recordings: a truncated MCAP file becomes a valid bag again.

A recorder killed outright (SIGKILL, power loss) leaves an MCAP file without its summary
and footer, and a ``metadata.yaml`` from the last flush. :func:`recover` keeps every
message of the file's complete chunks (CRC-checked), writes a fresh summary, and rebuilds
``metadata.yaml`` from the files.
"""
from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary

from ..jsontypes import JSONObject
from .errors import RecordingError
from .mcapfile import COMPRESSION, DEFAULT_CHUNK_SIZE, MAGIC, McapFile
from .metadata import (METADATA_FILE, TMP_SUFFIXES, FileInfo, TopicInfo, bag_info, read_metadata, ros_distro,
                       rosbag2_record, write_metadata)
from .qos import load_qos

__all__ = ["recover"]


def _intact_summary(path: Path) -> Summary | None:
    """The summary of a complete MCAP file, or ``None`` if the file is truncated."""
    with path.open("rb") as stream:
        stream.seek(0, os.SEEK_END)
        if stream.tell() < 2 * len(MAGIC):
            return None
        stream.seek(-len(MAGIC), os.SEEK_END)
        if stream.read() != MAGIC:
            return None
        stream.seek(0)
        try:
            summary = SeekingReader(stream).get_summary()
        except Exception:  # any malformed footer or summary means: rebuild the file
            return None
    return summary if summary is not None and summary.statistics is not None else None


def _topics_from_channels(channels: Iterable[Channel], schemas: Mapping[int, Schema],
                          counts: Mapping[int, int]) -> list[TopicInfo]:
    topics = []
    for channel in channels:
        schema = schemas.get(channel.schema_id)
        topics.append(TopicInfo(
            name=channel.topic,
            type_name=schema.name if schema is not None else "",
            qos=load_qos(channel.metadata.get("offered_qos_profiles", "")),
            type_hash=channel.metadata.get("topic_type_hash", ""),
            count=counts.get(channel.id, 0),
            serialization_format=channel.message_encoding,
        ))
    return topics


def _stream_records(path: Path) -> Iterator[tuple[McapRecord, McapRecord]]:
    """Records of ``path`` up to the first broken one: chunks are taken whole or not at all."""
    with path.open("rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        head = stream.read(len(MAGIC))
        if not MAGIC.startswith(head) or size == 0:
            if MAGIC.startswith(head):  # killed before the header was written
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


def _rebuild(path: Path, custom_data: Mapping[str, str], distro: str) -> tuple[FileInfo,
                                                                             list[TopicInfo]]:
    """Rewrite a truncated MCAP file in place from its complete records."""
    tmp = path.with_name(path.name + ".recover")
    tmp.unlink(missing_ok=True)
    out: McapFile | None = None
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
                if compression not in COMPRESSION:
                    compression = ""
                out = McapFile(tmp, chunk_size=DEFAULT_CHUNK_SIZE, compression=compression)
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
            out = McapFile(tmp, chunk_size=DEFAULT_CHUNK_SIZE, compression="")
        counts = {old: out.channel_counts[new] for old, new in channel_ids.items()}
        topics = _topics_from_channels(channels.values(), schemas, counts)
        out.info.name = path.name
        info = bag_info([out.info], topics, custom_data, distro)
        out.finish({**extra_metadata, **rosbag2_record(info)})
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


def _summary_stats(path: Path, summary: Summary) -> tuple[FileInfo, list[TopicInfo]]:
    stats = summary.statistics
    info = FileInfo(path.name, stats.message_count,
                     stats.message_start_time if stats.message_count else None,
                     stats.message_end_time)
    topics = _topics_from_channels(summary.channels.values(), summary.schemas,
                                   stats.channel_message_counts)
    return info, topics


def _recovery_targets(path: Path) -> tuple[Path | None, JSONObject, list[Path]]:
    """Bag folder (or ``None`` for a lone MCAP file), its old metadata, and its MCAP files."""
    if path.is_file():
        old = read_metadata(path.parent)
        listed = [Path(p).name for p in old.get("relative_file_paths") or []]
        if not (path.parent / METADATA_FILE).is_file() or (listed and path.name not in listed):
            return None, {}, [path]
        path = path.parent
    if not path.is_dir():
        raise RecordingError(f"no bag at {path}")
    old = read_metadata(path)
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
    distro = str(old.get("ros_distro") or ros_distro())
    file_infos: list[FileInfo] = []
    topics: dict[str, TopicInfo] = {}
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
        write_metadata(bag_dir, bag_info(file_infos, topics.values(), custom_data, distro))
        for stale in bag_dir.iterdir():
            if stale.name.endswith(TMP_SUFFIXES) and stale.is_file():
                stale.unlink()
    return sum(f.count for f in file_infos)
