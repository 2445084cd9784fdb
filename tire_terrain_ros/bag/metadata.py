"""rosbag2's ``metadata.yaml`` (version 9) and the ``rosbag2`` metadata record of an MCAP file."""
from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..jsontypes import JSONObject
from .errors import RecordingError

__all__ = ["METADATA_FILE", "METADATA_VERSION", "TMP_SUFFIXES", "FileInfo", "TopicInfo", "bag_info", "read_metadata",
           "ros_distro", "rosbag2_record", "write_metadata"]

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
#: Suffixes of scratch files a bag folder may hold (a recovery's rewrite, metadata replacement).
TMP_SUFFIXES = (".recover", ".tmp")


@dataclass
class TopicInfo:
    """One topic of a bag: name, type, offered QoS, RIHS01 type hash and message count."""

    name: str
    type_name: str
    qos: list[JSONObject]
    type_hash: str
    count: int = 0
    serialization_format: str = "cdr"


@dataclass
class FileInfo:
    """One storage file of a bag: its name, message count and log-time span [ns]."""

    name: str
    count: int = 0
    start_ns: int | None = None
    end_ns: int = 0


def bag_info(files: Sequence[FileInfo], topics: Iterable[TopicInfo],
             custom_data: Mapping[str, str] | None, distro: str) -> JSONObject:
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
        "ros_distro": distro,
    }


def write_metadata(bag_dir: Path, info: JSONObject) -> None:
    """Replace ``metadata.yaml`` atomically, so a crash never leaves half a file."""
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    tmp = bag_dir / f".{METADATA_FILE}.tmp"
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, bag_dir / METADATA_FILE)
    except OSError as exc:
        raise RecordingError(f"cannot write {bag_dir / METADATA_FILE}: {exc}") from exc


def read_metadata(bag_dir: Path) -> JSONObject:
    """The bag information of ``bag_dir``, or an empty dict when absent or unreadable."""
    with contextlib.suppress(OSError, yaml.YAMLError, AttributeError, TypeError):
        info = yaml.safe_load((bag_dir / METADATA_FILE).read_text(encoding="utf-8"))
        return dict(info.get("rosbag2_bagfile_information") or {})
    return {}


def ros_distro() -> str:
    """The ROS distribution recorded in new bags (``$ROS_DISTRO``, else jazzy)."""
    return os.environ.get("ROS_DISTRO") or "jazzy"


def rosbag2_record(info: JSONObject) -> dict[str, dict[str, str]]:
    """The ``rosbag2`` metadata record rosbag2 writes into every MCAP file."""
    return {"rosbag2": {"serialized_metadata": yaml.safe_dump(info, sort_keys=False),
                        "ROS_DISTRO": info["ros_distro"]}}
