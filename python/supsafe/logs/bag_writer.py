"""A rosbag2 bag directory with one MCAP file, written with the ``mcap`` library's writer and
``rosbags``' CDR serialiser: the ``ros2`` profile, ros2msg schemas, CDR messages, each channel with
its ``offered_qos_profiles``, and a ``metadata.yaml`` of rosbag2 bag format version 5 (what
ROS 2 Humble's rosbag2 writes; later distributions read it), so that ``ros2 bag info DIR``,
rosbags and Foxglove open it.

Every message carries a ``sequence``: the run's step it belongs to. A resumed run keeps the
messages of the steps its checkpoint had (:meth:`BagWriter.resume`), so a bag never loses or
repeats a step, as the CSV log does. :meth:`BagWriter.flush` ends the chunk in progress and syncs
the file: what a checkpoint counts on is then on disk, even if the process dies before
:meth:`BagWriter.close` writes the MCAP summary and the metadata.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from .. import __version__
from ..errors import SupsafeError
from .ros_types import message_definition, missing_dependency, typestore

__all__ = ["BAG_FORMAT_VERSION", "METADATA_FILE", "QOS_RELIABLE", "QOS_SENSOR_DATA", "BagWriter"]

#: The rosbag2 bag format version of the ``metadata.yaml`` written.
BAG_FORMAT_VERSION = 5
METADATA_FILE = "metadata.yaml"

_INFINITE = {"sec": 2147483647, "nsec": 4294967295}  # rmw's "no deadline / lifespan / lease"


def _qos(reliability: int, depth: int) -> str:
    """An ``offered_qos_profiles`` entry as rosbag2 (format 4 to 8) stores it: YAML text of a list
    of one profile, rmw's enum values (history 1 keep-last; reliability 1 reliable, 2 best-effort;
    durability 2 volatile; liveliness 1 automatic)."""
    profile = {"history": 1, "depth": depth, "reliability": reliability, "durability": 2,
               "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": 1,
               "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False}
    return yaml.safe_dump([profile], sort_keys=False).strip()


#: The QoS a LiDAR driver offers (sensor data: best effort, keep last 5).
QOS_SENSOR_DATA = _qos(2, 5)
#: Reliable, keep last 10: odometry, drive commands, supsafe's channels.
QOS_RELIABLE = _qos(1, 10)


class BagWriter:
    """Writes ``directory/file_name`` (MCAP) and ``directory/metadata.yaml``.

    :meth:`add_topic` declares a topic (type, QoS), :meth:`write` adds one message (a rosbags
    message object) at ``stamp_ns`` with the step ``sequence``; :meth:`close` finishes both files.
    The directory may hold other files (a run directory does): rosbag2 reads only what
    ``metadata.yaml`` names."""

    def __init__(self, directory, file_name: str, *, chunk_size: int = 1 << 20) -> None:
        try:
            from mcap.writer import CompressionType, Writer
        except ImportError as exc:
            raise missing_dependency(exc) from None
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / file_name
        self._store = typestore()
        self._fh = open(self.path, "wb")
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=f"supsafe {__version__}")
        self._schemas: dict = {}
        self._topics: dict = {}  # topic -> (channel id, type, qos)
        self._counts: dict = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._closed = False

    # ---- writing ---------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, qos: str = QOS_RELIABLE) -> None:
        if topic in self._topics:
            return
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(type_name, "ros2msg", message_definition(type_name).encode())
            self._schemas[type_name] = schema_id
        channel_id = self._writer.register_channel(topic, "cdr", schema_id, {"offered_qos_profiles": qos})
        self._topics[topic] = (channel_id, type_name, qos)
        self._counts[topic] = 0

    def write(self, topic: str, message, stamp_ns: int, sequence: int) -> None:
        channel_id, type_name, _ = self._topics[topic]
        self.write_raw(topic, bytes(self._store.serialize_cdr(message, type_name)), stamp_ns, sequence)

    def write_raw(self, topic: str, data: bytes, stamp_ns: int, sequence: int) -> None:
        """An already serialised (CDR) message."""
        channel_id = self._topics[topic][0]
        stamp_ns = int(stamp_ns)
        self._writer.add_message(channel_id, log_time=stamp_ns, data=data, publish_time=stamp_ns,
                                 sequence=int(sequence) & 0xFFFFFFFF)
        self._counts[topic] += 1
        if self._first_ns is None or stamp_ns < self._first_ns:
            self._first_ns = stamp_ns
        self._last_ns = max(self._last_ns, stamp_ns)

    def counts(self) -> dict:
        """Messages written so far, per topic."""
        return dict(self._counts)

    def flush(self) -> int:
        """End the chunk in progress and sync the file; returns its length in bytes."""
        self._writer.flush()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return self._fh.tell()

    def close(self) -> None:
        """Finish the MCAP file (its summary and indexes) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
        self._fh.close()
        tmp = self.directory / f".{METADATA_FILE}.tmp"
        tmp.write_text(yaml.safe_dump(self.metadata(), sort_keys=False), encoding="utf-8")
        os.replace(tmp, self.directory / METADATA_FILE)

    def metadata(self) -> dict:
        """The bag's ``metadata.yaml`` content (rosbag2 bag format :data:`BAG_FORMAT_VERSION`)."""
        start = self._first_ns or 0
        duration = self._last_ns - start if self._first_ns is not None else 0
        count = sum(self._counts.values())
        return {"rosbag2_bagfile_information": {
            "version": BAG_FORMAT_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": type_name, "serialization_format": "cdr",
                                    "offered_qos_profiles": qos},
                 "message_count": self._counts[topic]}
                for topic, (_, type_name, qos) in self._topics.items()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
        }}

    # ---- resuming --------------------------------------------------------------------------
    @classmethod
    def resume(cls, directory, file_name: str, keep_below: int, topics: dict) -> BagWriter:
        """A writer that continues the bag ``directory/file_name`` with the messages of the steps
        before ``keep_below`` (their ``sequence``) copied from it; ``topics``: topic -> (type, qos).
        The old file may lack its end (a killed run): what is readable of it is read. Raises when
        it does not hold every step before ``keep_below``."""
        path = Path(directory) / file_name
        old = path.with_name(f".{file_name}.resume")
        if path.is_file() and not old.is_file():
            os.replace(path, old)  # a copy interrupted before has left `old`: start from it again
        if not old.is_file():
            raise SupsafeError(f"{path}: the checkpoint's bag is missing; cannot resume")
        kept = _readable_messages(old, keep_below)
        writer = cls(directory, file_name)
        for topic, (type_name, qos) in topics.items():
            writer.add_topic(topic, type_name, qos)
        last = -1
        for topic, data, stamp, sequence in kept:
            if topic in writer._topics:
                writer.write_raw(topic, data, stamp, sequence)
                last = max(last, sequence)
        if keep_below > 0 and last != keep_below - 1:
            writer.close()
            raise SupsafeError(f"{old}: the bag ends at step {last}, before the checkpoint's last step "
                               f"{keep_below - 1}; cannot resume without losing steps")
        writer.flush()
        old.unlink()
        return writer


def _readable_messages(path: Path, keep_below: int) -> list:
    """(topic, data, log_time, sequence) of the messages of ``path`` with a sequence below
    ``keep_below``, in file order; stops at the first unreadable record (a truncated end)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    out = []
    channels: dict = {}
    with open(path, "rb") as fh:
        try:
            for record in StreamReader(fh).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and record.sequence < keep_below:
                    out.append((channels[record.channel_id], record.data, record.log_time, record.sequence))
        except (McapError, EOFError, ValueError, KeyError, OSError):
            pass  # the end of a file a killed run left: everything before it is kept
    return out
