"""A DDS participant that speaks ROS 2: topic names, type names, QoS and a loopback configuration.

ROS 2's rmw layers map a topic ``/scan`` to the DDS topic ``rt/scan`` and a message type to its
``::msg::dds_::`` name (:mod:`supsafe.ros2.dds.idl`); samples are XCDR1 (classic CDR), which the
writers here are told to use, as rmw_cyclonedds does. QoS comes from :mod:`supsafe.ros2.qos`.

:func:`loopback_config` is a Cyclone DDS configuration for one machine: the loopback interface only,
no multicast (discovery by unicast to localhost's participant ports), so a test never sends a
packet off the machine; ``Domain(domain_id, config)`` applies it to this process's participants.
"""

from __future__ import annotations

from typing import Any

from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ...errors import SupsafeError
from ..qos import QosSpec

__all__ = ["DdsTransport", "dds_topic_name", "loopback_config", "dds_qos"]

#: Participants on one domain that unicast discovery probes (ports of participant indices 0..N-1).
MAX_PARTICIPANTS = 20


def dds_topic_name(ros_topic: str) -> str:
    """ROS 2 topic -> DDS topic: ``/scan`` -> ``rt/scan``, ``/pf/pose/odom`` -> ``rt/pf/pose/odom``."""
    name = str(ros_topic)
    if not name.startswith("/") or name == "/" or "//" in name or name.endswith("/"):
        raise SupsafeError(f"a ROS 2 topic name is absolute (/name[/name...]), got {ros_topic!r}")
    return "rt" + name


def loopback_config(interface: str = "lo") -> str:
    """A Cyclone DDS configuration: ``interface`` only, no multicast, unicast discovery on localhost."""
    return ("<CycloneDDS><Domain><General><Interfaces>"
            f'<NetworkInterface name="{interface}"/>'
            "</Interfaces><AllowMulticast>false</AllowMulticast></General>"
            "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
            f"<MaxAutoParticipantIndex>{MAX_PARTICIPANTS - 1}</MaxAutoParticipantIndex>"
            '<Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>')


def dds_qos(spec: QosSpec) -> Qos:
    """The Cyclone DDS QoS of a :class:`~supsafe.ros2.qos.QosSpec`, with XCDR1 as ROS 2 uses."""
    reliability = (Policy.Reliability.Reliable(duration(milliseconds=100)) if spec.reliability == "reliable"
                   else Policy.Reliability.BestEffort)
    return Qos(reliability, Policy.History.KeepLast(spec.depth), Policy.Durability.Volatile,
               Policy.DataRepresentation(use_cdrv0_representation=True))


class DdsTransport:
    """One participant on ``domain_id`` (configured by ``config``, e.g. :func:`loopback_config`;
    None: the process's CYCLONEDDS_URI or Cyclone's defaults) with ROS 2-named readers and writers."""

    def __init__(self, domain_id: int = 0, config: str | None = None) -> None:
        if not (isinstance(domain_id, int) and 0 <= domain_id <= 232):
            raise SupsafeError(f"domain_id must be an integer in [0, 232], got {domain_id!r}")
        self.domain = Domain(domain_id, config) if config is not None else None  # kept alive with the participant
        self.participant = DomainParticipant(domain_id)
        self._topics: dict = {}

    def _topic(self, ros_topic: str, msg_type: Any) -> Topic:
        key = (ros_topic, msg_type)
        if key not in self._topics:
            self._topics[key] = Topic(self.participant, dds_topic_name(ros_topic), msg_type)
        return self._topics[key]

    def writer(self, ros_topic: str, msg_type: Any, qos: QosSpec) -> DataWriter:
        return DataWriter(self.participant, self._topic(ros_topic, msg_type), qos=dds_qos(qos))

    def reader(self, ros_topic: str, msg_type: Any, qos: QosSpec) -> DataReader:
        return DataReader(self.participant, self._topic(ros_topic, msg_type), qos=dds_qos(qos))

    def read_condition(self, reader: DataReader) -> ReadCondition:
        """A condition that is true while ``reader`` holds samples (for a :class:`WaitSet`)."""
        return ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)

    @staticmethod
    def matched(endpoint: Any) -> int:
        """How many remote endpoints a reader or writer is matched with."""
        if isinstance(endpoint, DataWriter):
            return len(endpoint.get_matched_subscriptions())
        return len(endpoint.get_matched_publications())
