"""Test helper process: a bag player that publishes only what ``ros2 bag play --clock`` would.

``ros2 bag play BAG --clock HZ --topics T ... --delay S`` is not installable here
(rosbag2 is not on PyPI), so this stands in for it with the same outputs and
nothing of the project's own replay:

- each recorded message of the chosen topics, its CDR bytes unchanged, at its
  log time (the bag's receive time) relative to the bag's start, at 1x wall time;
- ``/clock`` at ``--clock`` Hz of wall time, the player's bag time at that moment,
  with rosbag2's clock QoS (best effort, keep last 1);
- publishers with the QoS the bag offered (reliable unless a recording offered best
  effort, transient local only when every recording offered it), as rosbag2 adapts it;
- no block reports, no waiting for subscribers (``--delay`` waits a fixed time first,
  as ``ros2 bag play --delay`` does), no hellos.

It reads the bag with rosbags' ``AnyReader`` and publishes with plain rclpy
publishers of the recorded type.

Usage: ``python standard_player.py BAG --topics T ... [--clock HZ] [--delay S]``
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

CLOCK_QOS = QoSProfile(  # rclcpp::ClockQoS(), which rosbag2's player uses
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


def _message_class(msgtype: str) -> type:
    """The rclpy class of ``pkg/msg/Name`` (what rosidl_runtime_py's get_message does)."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _qos(offered: str) -> QoSProfile:
    """rosbag2's adaptation of the recorded offers (metadata.yaml's offered_qos_profiles)."""
    reliable = 'best_effort' not in offered
    latched = bool(offered) and 'volatile' not in offered and 'transient_local' in offered
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=10,  # rosbag2's default publisher depth
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def main() -> int:
    p = argparse.ArgumentParser(prog='standard_player')
    p.add_argument('bag', type=Path)
    p.add_argument('--topics', nargs='+', required=True)
    p.add_argument('--clock', type=float, default=40.0, metavar='HZ')
    p.add_argument('--delay', type=float, default=0.0, metavar='S')
    ns = p.parse_args()

    rclpy.init()
    node = Node('standard_player')
    with AnyReader([ns.bag]) as reader:
        conns = [c for c in reader.connections if c.topic in ns.topics]
        missing = set(ns.topics) - {c.topic for c in conns}
        if missing:
            print(f'standard_player: {ns.bag} has no topic {sorted(missing)}', file=sys.stderr)
            return 2
        pubs = {
            c.topic: node.create_publisher(
                _message_class(c.msgtype), c.topic, _qos(str(c.ext.offered_qos_profiles).lower())
            )
            for c in conns
        }
        clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS)
        start_ns = reader.start_time
        time.sleep(ns.delay)
        wall0 = time.monotonic()
        clock_period = 1.0 / ns.clock
        next_clock = wall0

        def bag_now_ns() -> int:
            return start_ns + round((time.monotonic() - wall0) * 1e9)

        def tick_clock_until(wall_t: float) -> None:
            nonlocal next_clock
            while True:
                now = time.monotonic()
                if next_clock <= min(now, wall_t):
                    c = Clock()
                    t = bag_now_ns()
                    c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
                    clock_pub.publish(c)
                    next_clock += clock_period
                    continue
                if now >= wall_t:
                    return
                time.sleep(min(wall_t, next_clock) - now)

        count = 0
        for conn, log_ns, raw in reader.messages(connections=conns):
            tick_clock_until(wall0 + (log_ns - start_ns) * 1e-9)
            pubs[conn.topic].publish(bytes(raw))
            count += 1
    print(f'standard_player: {count} messages of {len(pubs)} topics', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
