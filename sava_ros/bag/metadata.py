"""rosbag2's ``metadata.yaml`` (version 9, Jazzy) and the QoS text stored with each topic.

Layout as rosbag2_storage writes it on Jazzy (rosbag2_storage/include/rosbag2_storage/yaml.hpp,
``convert<BagMetadata>::encode``, and rosbag2_storage/src/rosbag2_storage/metadata_io.cpp): the root key
``rosbag2_bagfile_information`` in ``metadata.yaml``, and the same mapping *without* the root key as
``serialized_metadata`` in the MCAP Metadata record named ``rosbag2``. rosbag2 decodes every key of
version 9 unconditionally, so every key is always written.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sava_ros.bag.errors import BagCorruptError, BagNotFoundError
from sava_ros.bag.qos import QosSpec
from sava_ros.files import YamlRefusedError, load_yaml, quote, read_text

METADATA_FILE = "metadata.yaml"
ROOT_KEY = "rosbag2_bagfile_information"
VERSION = 9
STORAGE_ID = "mcap"
ROS_DISTRO = "jazzy"
SERIALIZATION_FORMAT = "cdr"
#: rmw's RMW_DURATION_INFINITE (rmw/time.h), what a publisher on Jazzy reports for unset durations.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
REQUIRED_KEYS = (
    "version",
    "storage_identifier",
    "duration",
    "starting_time",
    "message_count",
    "topics_with_message_count",
    "compression_format",
    "compression_mode",
    "relative_file_paths",
    "files",
    "custom_data",
    "ros_distro",
)


def qos_profile(qos: QosSpec) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's version-9 form (string enums, rclcpp key order)."""
    return {
        "history": qos.history,
        "depth": qos.depth,
        "reliability": qos.reliability,
        "durability": qos.durability,
        "deadline": dict(INFINITE_DURATION),
        "lifespan": dict(INFINITE_DURATION),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE_DURATION),
        "avoid_ros_namespace_conventions": False,
    }


def qos_text(qos: QosSpec) -> str:
    """``offered_qos_profiles`` for MCAP channel metadata: the YAML *text* of a one-profile list.

    rosbag2_storage_mcap stores ``serialize_rclcpp_qos_vector(profiles)`` (a yaml-cpp ``Dump``, which
    has no trailing newline); metadata.yaml (version 9) holds the same list as YAML, not as a string.
    """
    return dump_yaml([qos_profile(qos)]).rstrip("\n")


def qos_profiles(text: str) -> list[dict[str, Any]]:
    """Parse channel ``offered_qos_profiles`` text back into a list (empty if absent or unparsable)."""
    if not text:
        return []
    try:
        value = load_yaml(text)
    except YamlRefusedError:
        return []
    return value if isinstance(value, list) else []


@dataclass(frozen=True)
class TopicStats:
    """One topic as metadata.yaml lists it."""

    name: str
    type: str
    qos_text: str
    type_hash: str
    message_count: int
    serialization_format: str = SERIALIZATION_FORMAT


@dataclass(frozen=True)
class FileStats:
    """One file of the bag: name relative to the bag directory, first log time, duration, count."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int


def bag_metadata(
    *,
    files: Sequence[FileStats],
    topics: Sequence[TopicStats],
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict[str, Any]:
    """The version-9 BagMetadata mapping (no root key).

    Compression stays ``""``/``""``: with MCAP storage, compression is per chunk inside the file (the
    plugin's ``compression`` storage option); rosbag2's ``compression_format``/``_mode`` describe
    whole-file or per-message compression by rosbag2_compression, which we do not use
    (rosbag2_storage_mcap ``update_metadata`` even rejects mode ``message``).
    """
    counted = [f for f in files if f.message_count > 0]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.start_ns + f.duration_ns for f in counted), default=0)
    return {
        "version": VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(t.message_count for t in topics),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": qos_profiles(t.qos_text),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                "duration": {"nanoseconds": f.duration_ns},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro,
    }


def dump_yaml(value: Any) -> str:
    """Block-style YAML in insertion order (the order rosbag2's encoder uses)."""
    return yaml.safe_dump(value, sort_keys=False, default_flow_style=False, allow_unicode=True, width=4096)


def write_metadata_file(bag_dir: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (temp file + rename): a crash never leaves half a file."""
    path = bag_dir / METADATA_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dump_yaml({ROOT_KEY: dict(metadata)}), encoding="utf-8")
    tmp.replace(path)
    return path


def read_metadata_file(bag_dir: Path) -> dict[str, Any]:
    """Read and check ``metadata.yaml``: every key rosbag2 needs, storage ``mcap``, a known version."""
    path = bag_dir / METADATA_FILE
    if not path.exists():
        raise BagNotFoundError(f"{path} does not exist; run `sava bag repair {bag_dir}` to rebuild it")
    try:
        doc = load_yaml(read_text(path, what="bag metadata", error=BagCorruptError))
    except YamlRefusedError as err:
        raise BagCorruptError(f"{path} {err}; run `sava bag repair {bag_dir}`") from err
    meta = doc.get(ROOT_KEY) if isinstance(doc, dict) else None
    if not isinstance(meta, dict):
        raise BagCorruptError(f"{path} has no '{ROOT_KEY}' mapping; run `sava bag repair {bag_dir}`")
    version = meta.get("version")
    required = [k for k in REQUIRED_KEYS if not isinstance(version, int) or version >= _KEY_SINCE.get(k, 1)]
    missing = [k for k in required if k not in meta]
    if missing:
        raise BagCorruptError(f"{path} lacks {', '.join(missing)}; run `sava bag repair {bag_dir}`")
    try:
        _check_shapes(meta)
    except (TypeError, KeyError, ValueError) as err:
        raise BagCorruptError(f"{path} has a malformed field ({err!r}); run `sava bag repair {bag_dir}`") from err
    if meta.get("storage_identifier") != STORAGE_ID:
        raise BagCorruptError(
            f"{path}: storage {quote(meta.get('storage_identifier'))} is not supported (only mcap); "
            "convert the bag with `ros2 bag convert`"
        )
    return meta


def _check_shapes(meta: Mapping[str, Any]) -> None:
    """Raise TypeError/KeyError/ValueError unless the fields the reader uses have the right shapes."""
    if not all(isinstance(p, str) for p in meta["relative_file_paths"]):
        raise TypeError("relative_file_paths must be a list of file names")
    numbers = [meta["starting_time"]["nanoseconds_since_epoch"], meta["duration"]["nanoseconds"], meta["message_count"]]
    for topic in meta["topics_with_message_count"]:
        if not all(isinstance(topic["topic_metadata"][k], str) for k in ("name", "type")):
            raise TypeError("topic name and type must be strings")
        numbers.append(topic["message_count"])
    if not all(isinstance(n, int) for n in numbers):
        raise TypeError("times and counts must be integers")


# Keys older rosbag2 versions lack (rosbag2_storage/include/rosbag2_storage/yaml.hpp decode()).
_KEY_SINCE = {
    "compression_format": 3,
    "compression_mode": 3,
    "files": 5,
    "custom_data": 6,
    "ros_distro": 8,
}
