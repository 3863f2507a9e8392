"""rosbag2 (Jazzy) bags in MCAP storage: the files ``ivrl_record`` writes and ``ivrl_replay`` reads.

A bag is a folder ``BAG/`` holding ``BAG_0.mcap`` and ``metadata.yaml``, as ``ros2 bag record -s
mcap`` writes it in Jazzy (metadata version 9), so ``ros2 bag info/play``, Foxglove and the
``rosbags`` library read it:

- one MCAP channel per topic: message encoding ``cdr`` (the serialized messages exactly as they
  came off DDS, encapsulation header included), channel metadata ``offered_qos_profiles`` (YAML);
- one schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the ``.msg``
  definition followed by each type it uses (a line of 80 ``=``, ``MSG: pkg/Type``, its
  definition), read from the installed interface packages (``share/<pkg>/msg/*.msg``);
- ``metadata.yaml``: per topic its type, serialization format, offered QoS and message count;
  the file's start time, duration and message count.

The MCAP file is complete once the writer is closed (``ivrl_record`` closes it on SIGINT /
SIGTERM); ``metadata.yaml`` is written then too. Imports no rclpy: what holds QoS profiles is
converted by the nodes (``recorder``, ``replay``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
SEPARATOR = "=" * 80
#: rmw's "infinite" duration as rosbag2 writes it
INFINITE = {"sec": 9223372036, "nsec": 854775807}
METADATA_VERSION = 9


class BagError(ValueError):
    """A bag folder that is missing, incomplete or not a rosbag2 MCAP bag."""


def _msg_file(type_name: str) -> Path:
    """``pkg/msg/Type`` -> its installed ``.msg`` file."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    pkg, _, name = type_name.split("/")
    try:
        path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    except PackageNotFoundError:
        raise BagError(f"message package {pkg!r} of {type_name} is not installed") from None
    if not path.exists():
        raise BagError(f"no message definition {path} for {type_name}")
    return path


def _field_types(text: str, pkg: str) -> list[str]:
    """The non-primitive field types (``pkg/msg/Type``) a .msg definition uses."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = re.split(r"[\[<]", line.split()[0], maxsplit=1)[0]
        if base in PRIMITIVES or "=" in line.split()[0]:
            continue
        dep_pkg, _, name = base.rpartition("/")
        if base == "Header":  # the ROS 1 shorthand some definitions still use
            dep_pkg, name = "std_msgs", "Header"
        out.append(f"{dep_pkg or pkg}/msg/{name}")
    return out


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``pkg/msg/Type``: its definition, then every type it
    depends on (depth first, each once)."""
    seen: dict[str, str] = {}

    def visit(t: str) -> None:
        if t in seen:
            return
        text = _msg_file(t).read_text()
        seen[t] = text
        for dep in _field_types(text, t.split("/")[0]):
            visit(dep)

    visit(type_name)
    main, *deps = seen.items()
    parts = [main[1].rstrip("\n")]
    for t, text in deps:
        pkg, _, name = t.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


@dataclass
class TopicInfo:
    """A recorded topic: type, offered QoS (rosbag2 metadata dicts) and message count."""

    name: str
    type: str
    qos: list[dict[str, Any]]
    channel_id: int = -1
    count: int = 0


@dataclass
class BagWriter:
    """Writes one rosbag2 MCAP bag (``BAG/BAG_0.mcap`` + ``metadata.yaml`` on :meth:`close`)."""

    folder: Path
    topics: dict[str, TopicInfo] = field(default_factory=dict)

    def __post_init__(self):
        from mcap.writer import CompressionType, Writer

        self.folder = Path(self.folder)
        if (self.folder / "metadata.yaml").exists() or list(self.folder.glob("*.mcap")):
            raise BagError(f"{self.folder} already holds a bag (pick another --output)")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.folder.name}_0.mcap"
        self.stream = open(self.folder / self.file_name, "wb")
        self.writer = Writer(self.stream, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="ivrl_ros ivrl_record")
        self.schemas: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns = 0
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos: list[dict[str, Any]]) -> None:
        """Register ``name`` (``pkg/msg/Type``, offered QoS as rosbag2 metadata dicts)."""
        if name in self.topics:
            return
        if type_name not in self.schemas:
            self.schemas[type_name] = self.writer.register_schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
            )
        info = TopicInfo(name, type_name, qos)
        info.channel_id = self.writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=self.schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False)},
        )
        self.topics[name] = info

    def write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """One serialized (CDR) message received at ``stamp_ns`` (ns since the epoch)."""
        info = self.topics[topic]
        self.writer.add_message(
            channel_id=info.channel_id,
            log_time=stamp_ns,
            data=data,
            publish_time=stamp_ns,
            sequence=info.count,
        )
        info.count += 1
        self.first_ns = stamp_ns if self.first_ns is None else min(self.first_ns, stamp_ns)
        self.last_ns = max(self.last_ns, stamp_ns)

    def metadata(self) -> dict[str, Any]:
        """The ``metadata.yaml`` content (rosbag2 version 9)."""
        start = self.first_ns or 0
        duration = max(0, self.last_ns - start) if self.first_ns is not None else 0
        total = sum(t.count for t in self.topics.values())
        return {
            "rosbag2_bagfile_information": {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": total,
                "topics_with_message_count": [
                    {
                        "topic_metadata": {
                            "name": t.name,
                            "type": t.type,
                            "serialization_format": "cdr",
                            "offered_qos_profiles": t.qos,
                            "type_description_hash": "",
                        },
                        "message_count": t.count,
                    }
                    for t in self.topics.values()
                ],
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.file_name],
                "files": [
                    {
                        "path": self.file_name,
                        "starting_time": {"nanoseconds_since_epoch": start},
                        "duration": {"nanoseconds": duration},
                        "message_count": total,
                    }
                ],
                "custom_data": {"recorded_by": "ivrl_ros ivrl_record"},
                "ros_distro": "jazzy",
            }
        }

    def close(self) -> None:
        """Finish the MCAP file (summary, index) and write ``metadata.yaml``."""
        if self.closed:
            return
        self.closed = True
        self.writer.finish()
        self.stream.close()
        tmp = self.folder / ".metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump(self.metadata(), sort_keys=False))
        tmp.replace(self.folder / "metadata.yaml")


@dataclass(frozen=True)
class BagMessage:
    """A recorded message: topic, type, receive time (ns since the epoch) and its CDR bytes."""

    topic: str
    type: str
    stamp_ns: int
    data: bytes


def bag_file(folder: Path) -> Path:
    """The MCAP file of a bag folder (or ``folder`` itself if it is an .mcap file)."""
    folder = Path(folder)
    if folder.suffix == ".mcap" and folder.is_file():
        return folder
    if not folder.is_dir():
        raise BagError(f"{folder}: no such bag folder")
    files = sorted(folder.glob("*.mcap"))
    if not files:
        raise BagError(f"{folder}: no .mcap file in the bag folder")
    return files[0]


def read_topics(folder: Path) -> dict[str, TopicInfo]:
    """Each channel of a bag: topic, type, offered QoS and message count (from the summary)."""
    from mcap.reader import make_reader

    with open(bag_file(folder), "rb") as f:
        summary = make_reader(f).get_summary()
        if summary is None:
            raise BagError(
                f"{bag_file(folder)}: no MCAP summary (was the recorder killed? "
                "`ros2 bag reindex` or `mcap recover` repair it)"
            )
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        out = {}
        for cid, ch in summary.channels.items():
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]") or []
            out[ch.topic] = TopicInfo(
                ch.topic, summary.schemas[ch.schema_id].name, qos, cid, counts.get(cid, 0)
            )
    return out


def read_messages(folder: Path) -> Iterator[BagMessage]:
    """Every message of a bag, in receive-time order."""
    from mcap.reader import make_reader

    with open(bag_file(folder), "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            yield BagMessage(
                channel.topic, schema.name if schema else "", message.log_time, message.data
            )
