"""Test helper process: a block-protocol participant that commands constant coil currents.

For each CAS block it publishes a 30 ms /acm/coil_command window starting at
the block's end, with ``current_1_a`` / ``current_2_a`` from its parameters,
until ``stop_after_s`` of sim time; after that it keeps answering the block
protocol but commands nothing (the amplifier must then fail safe).
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from acm_graph import qos
from acm_graph.sim_sync import BlockGate, BlockSync, ParticipantSettings
from acm_msgs.msg import CoilCommand, PulseTrain


class Commander(Node):
    def __init__(self) -> None:
        super().__init__('coil_commander')
        self.i1 = float(self.declare_parameter('current_1_a', 1.5).value)
        self.i2 = float(self.declare_parameter('current_2_a', 1.0).value)
        self.stop_ns = round(float(self.declare_parameter('stop_after_s', 0.5).value) * 1e9)
        self.rate = 20000.0
        t = qos.TOPICS
        self.pub = self.create_publisher(CoilCommand, t['coil_command'], qos.DATA)
        self.sync = BlockSync(self, outputs=[t['coil_command']], inputs={t['cas']: 0})
        self.gate = BlockGate(
            self, self.sync, process=self._process, settings=ParticipantSettings()
        )
        self.create_subscription(PulseTrain, t['cas'], self._on_cas, qos.DATA)
        self.sync.start_hello(ready=lambda: self.count_publishers(t['cas']) > 0)
        self.seq = 0

    def _on_cas(self, msg: PulseTrain) -> None:
        self.sync.received(qos.TOPICS['cas'])
        self.gate.submit(msg.window_start_ns, msg.window_end_ns)

    def _process(self, start_ns: int, end_ns: int) -> None:
        if end_ns > self.stop_ns:
            return
        n = 600
        self.seq += 1
        m = CoilCommand(
            start_time_ns=end_ns,
            sample_rate_hz=self.rate,
            sequence=self.seq,
            enable=True,
            mode=CoilCommand.MODE_TEST,
            current_1_a=[self.i1] * n,
            current_2_a=[self.i2] * n,
        )
        m.header.stamp.sec = end_ns // 1_000_000_000
        m.header.stamp.nanosec = end_ns % 1_000_000_000
        self.pub.publish(m)
        self.sync.published(qos.TOPICS['coil_command'])


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = Commander()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
