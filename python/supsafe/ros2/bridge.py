"""The message bridge of the ROS 2 node. It is ROS-free and lives in :mod:`supsafe.online.bridge`;
this name stays for the node and for code that imported it from here."""

from __future__ import annotations

from ..online.bridge import STAMP_SOURCES, TWIST_USES, MessageBridge

__all__ = ["MessageBridge", "STAMP_SOURCES", "TWIST_USES"]
