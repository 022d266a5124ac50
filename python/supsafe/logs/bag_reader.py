"""Reading bags: a rosbag2 bag directory (MCAP or sqlite3 storage), a ROS 1 ``.bag``, or a lone
``.mcap`` file, through ``rosbags``' reader (a lone MCAP file through the ``mcap`` reader with its
ROS 2 decoder). Messages come back decoded, with their topic, type and log time; every reading
failure is one :class:`~supsafe.errors.SupsafeError` line naming the bag.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SupsafeError
from .ros_types import DECISION_TYPE, missing_dependency, typestore

__all__ = ["BagMessage", "Bag", "read_decisions", "DECISION_FIELDS"]

#: The fields of a ``supsafe_msgs/msg/Decision`` that :func:`read_decisions` returns.
DECISION_FIELDS = ("step", "episode", "source", "status", "fallback", "mode", "intervened", "agent_steer",
                   "agent_speed", "applied_steer", "applied_speed", "state", "pending_steer", "observation", "reward",
                   "terminated", "truncated", "collision", "x", "y", "yaw", "speed", "laps", "progress")


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str  #: ROS 2 type name (``sensor_msgs/msg/LaserScan``; a ROS 1 bag's types are named the same way)
    log_time_ns: int
    message: object  #: the decoded message (attribute access, as the ROS type's fields)


def _bag_dir_of(path: Path) -> Path | None:
    """The rosbag2 directory ``path`` is or lies in (a ``.mcap``/``.db3`` beside ``metadata.yaml``)."""
    if path.is_dir():
        return path
    if path.suffix in (".mcap", ".db3") and (path.parent / "metadata.yaml").is_file():
        return path.parent
    return None


class Bag:
    """An open bag: ``topics`` (name -> type) and :meth:`messages`. Use as a context manager."""

    def __init__(self, path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise SupsafeError(f"{self.path}: no such bag")
        self._reader: Any = None  # rosbags' AnyReader
        self._mcap: Any = None  # a lone MCAP file's handle
        self.topics: dict = {}

    def __enter__(self) -> Bag:
        try:
            self._open()
        except BaseException as exc:
            self.__exit__()  # nothing stays open when opening fails
            if isinstance(exc, SupsafeError) or not isinstance(exc, Exception):
                raise
            if isinstance(exc, ImportError):
                raise missing_dependency(exc) from None
            # any reader failure of a malformed bag is one line
            raise SupsafeError(f"{self.path}: not a readable bag ({type(exc).__name__}: {_one_line(exc)})") from None
        return self

    def _open(self) -> None:
        directory = _bag_dir_of(self.path)
        if directory is None and self.path.suffix == ".mcap":
            from mcap.reader import make_reader

            self._mcap = open(self.path, "rb")
            summary = make_reader(self._mcap).get_summary()
            if summary is None:
                raise SupsafeError(f"{self.path}: the MCAP file has no summary (a recording that did not finish)")
            self.topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()
                           if c.schema_id in summary.schemas}
            return
        if directory is None and self.path.suffix != ".bag":
            raise SupsafeError(f"{self.path}: not a bag (expected a rosbag2 directory with metadata.yaml, "
                               "a .mcap file or a ROS 1 .bag file)")
        from rosbags.highlevel import AnyReader

        paths: list[Any] = [directory or self.path]
        reader = AnyReader(paths, default_typestore=typestore())
        reader.open()  # closes itself when it fails
        self._reader = reader
        self.topics = {c.topic: c.msgtype for c in reader.connections}

    def __exit__(self, *exc) -> None:
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()
        if self._mcap is not None:
            self._mcap.close()
            self._mcap = None

    def topics_of_type(self, type_name: str) -> list:
        return sorted(t for t, ty in self.topics.items() if ty == type_name)

    def messages(self, topics) -> Iterator[BagMessage]:
        """The messages on ``topics``, in log-time order, decoded."""
        wanted = set(topics)
        try:
            if self._mcap is not None:
                from mcap.reader import make_reader
                from mcap_ros2.decoder import DecoderFactory

                self._mcap.seek(0)
                reader = make_reader(self._mcap, decoder_factories=[DecoderFactory()])
                for schema, channel, message, decoded in reader.iter_decoded_messages(topics=sorted(wanted)):
                    yield BagMessage(channel.topic, schema.name if schema is not None else "", message.log_time,
                                     decoded)
                return
            reader = self._reader
            assert reader is not None
            connections = [c for c in reader.connections if c.topic in wanted]
            for connection, timestamp, raw in reader.messages(connections=connections):
                yield BagMessage(connection.topic, connection.msgtype, int(timestamp),
                                 reader.deserialize(raw, connection.msgtype))
        except SupsafeError:
            raise
        except Exception as exc:  # noqa: BLE001 - a malformed message is one line
            raise SupsafeError(f"{self.path}: unreadable message ({type(exc).__name__}: {_one_line(exc)})") from None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def read_decisions(path) -> list:
    """The ``supsafe_msgs/msg/Decision`` messages of a bag, in order, as dicts of
    :data:`DECISION_FIELDS` (``state`` and ``observation`` as numpy arrays). Raises when the bag
    has none."""
    with Bag(path) as bag:
        topics = bag.topics_of_type(DECISION_TYPE)
        if not topics:
            raise SupsafeError(f"{path}: no {DECISION_TYPE} topic (not a supsafe recording)")
        out = []
        for m in bag.messages(topics[:1]):
            d = {f: getattr(m.message, f) for f in DECISION_FIELDS}
            d["state"] = np.asarray(d["state"], dtype=np.float64)
            d["observation"] = np.asarray(d["observation"], dtype=np.float32)
            d["log_time_ns"] = m.log_time_ns
            out.append(d)
    return out
