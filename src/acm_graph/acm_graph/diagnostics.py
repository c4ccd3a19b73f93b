"""Publishing a node's health on /diagnostics (diagnostic_msgs/DiagnosticArray)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from acm_graph import qos

__all__ = ['ERROR', 'OK', 'STALE', 'WARN', 'DiagnosticsPublisher']

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


class DiagnosticsPublisher:
    """One status per node on /diagnostics: level, message and key-value counters.

    Parameters
    ----------
    node : rclpy.node.Node
        The publishing node.
    hardware_id : str
        What the status is about (e.g. ``'acm_mount'``).
    """

    def __init__(self, node: Node, *, hardware_id: str) -> None:
        self._node = node
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(
            DiagnosticArray, qos.TOPICS['diagnostics'], qos.DIAGNOSTICS
        )

    def publish(
        self, level: bytes, message: str, values: Mapping[str, Any], *, stamp_ns: int | None = None
    ) -> None:
        """Publish the status now (stamped with ``stamp_ns`` or the node clock)."""
        arr = DiagnosticArray()
        if stamp_ns is None:
            arr.header.stamp = self._node.get_clock().now().to_msg()
        else:
            arr.header.stamp.sec = int(stamp_ns // 1_000_000_000)
            arr.header.stamp.nanosec = int(stamp_ns % 1_000_000_000)
        st = DiagnosticStatus(
            level=level,
            name=self._node.get_fully_qualified_name(),
            message=message,
            hardware_id=self._hardware_id,
        )
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self._pub.publish(arr)
