"""``replay``: publishes a bag into the graph, as its sim-time source or paced to the wall clock.

Usage::

    replay BAG [--topics T ...] [--remap FROM:=TO ...] [--start S] [--duration S]
               [--participants NODE ...] [--block-s S] [--wall] [--rate F]
               [--progress | --no-progress] [--ros-args ...]

Default mode, sim time: ``replay`` is the graph's time source and follows
:mod:`acm_graph.sim_sync` exactly as ``engine_sim`` does. The bag is cut into
the blocks it was recorded in (:mod:`acm_bag.replay`: the windows of
``/engine/cas``, or ``--block-s``); for each block it publishes the block's
messages (the recorded CDR bytes, unchanged, with publishers of the real
message classes), then its ``BlockDone`` with the cumulative counts, then
``/clock`` = the block end, and waits for the ``--participants`` to report the
block done (bounded by ``--block-timeout``). The clock is the bag's own graph
time, so the recorded stamps stay consistent with it. ``--rate F`` adds a
speed limit of F times real time.

``--wall``: the same blocks paced to the wall clock (``--rate``, default 1),
nobody waited for; ``/clock`` is still published (``--no-clock`` to leave it)
so nodes with ``use_sim_time`` follow the bag's time.

Start-up: the graph's streams are reliable but volatile, so a message sent
before DDS has matched a subscriber is lost to it. Before the first message
``replay`` therefore waits until every topic it publishes (and ``/clock``) has
a matched subscriber, bounded by ``--wait-subscribers`` (default 10 s of wall
time; 0 skips the wait), then half a second more for the subscribers' side of
the match. Topics that found no subscriber by then are named in one log line.

By default only the vehicle-bag topics are replayed (``/engine/cas``,
``/engine/cam``, ``/lab/engine_displacement``, ``/vehicle/engine_state``, those
the bag has): what the graph's own nodes produce during a replay (e.g.
``/lab/transmitted_force`` from ``mount_sim``) must not be published twice.
``--topics`` chooses others; ``/clock`` and ``/sim/block_done`` are never
replayed. A one-line progress display goes to a terminal only.

Exit codes: 0 when the bag has been replayed (or on SIGINT), 2 with one line on
stderr for a bad bag or argument.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from itertools import chain
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from acm_bag.errors import BagError, MissingTopicError, UnknownTypeError
from acm_bag.record_node import graph_profile, split_ros_args
from acm_bag.replay import (
    BLOCK_TOPIC,
    BagSource,
    Block,
    WallPacer,
    iter_blocks,
    parse_remaps,
    progress_line,
    select_topics,
)
from acm_bag.typestore import message_class
from acm_graph import diagnostics, qos
from acm_graph.node_main import make_executor, quiet_collector
from acm_graph.sim_sync import BlockSync
from acm_graph.time_source import TimeSource

__all__ = ['ReplaySettings', 'main']


@dataclass(frozen=True)
class ReplaySettings:
    """What to replay and how (see the module docstring)."""

    bag: Path
    topics: tuple[str, ...] = ()
    remap: tuple[tuple[str, str], ...] = ()
    wall: bool = False
    rate: float | None = None  # bag s per wall s (wall: default 1; sim: a limit)
    start_s: float = 0.0  # skip this much graph time [s]
    duration_s: float = 0.0  # replay this much graph time [s] (0: all)
    block_s: float | None = None  # fixed block length [s] (default: /engine/cas windows)
    participants: tuple[str, ...] = ()
    block_timeout_s: float = 2.0  # wall-clock wait per block [s]
    startup_timeout_s: float = 30.0  # wall-clock wait for the participants' hellos [s]
    settle_s: float = 0.5  # wall-clock wait after the hellos (DDS matching) [s]
    wait_subscribers_s: float = 10.0  # wall-clock wait for a matched subscriber per topic [s]
    drop_after_misses: int = 3
    clock: bool = True  # publish /clock in wall mode too
    progress: bool = False


def _publisher_qos(topic: str, offered: tuple) -> QoSProfile:
    profile = graph_profile(topic)
    if profile is not None:
        return profile
    reliable = not offered or all(
        getattr(q.reliability, 'name', '') != 'BEST_EFFORT' for q in offered
    )
    latched = bool(offered) and all(
        getattr(q.durability, 'name', '') == 'TRANSIENT_LOCAL' for q in offered
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=200,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class ReplayNode(Node):
    """Thin ROS shell: publishes the blocks the core cuts from the bag, and the time."""

    def __init__(
        self, cfg: ReplaySettings, source: BagSource, topics: list[str], classes: dict[str, type]
    ) -> None:
        super().__init__('replay')
        self.cfg = cfg
        remap = dict(cfg.remap)
        self.out = {t: remap.get(t, t) for t in topics}
        self.pubs = {
            t: self.create_publisher(
                classes[t], self.out[t], _publisher_qos(self.out[t], source.topics[t].offered_qos)
            )
            for t in topics
        }
        self.clock_pub = self.create_publisher(Clock, qos.TOPICS['clock'], qos.CLOCK)
        self.sync = BlockSync(self, outputs=list(self.out.values()), inputs={})
        self.time_source = TimeSource(
            self.sync,
            participants=cfg.participants,
            block_timeout_s=cfg.block_timeout_s,
            drop_after_misses=cfg.drop_after_misses,
        )
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id='replay')
        self.blocks = 0
        self.published = 0
        self.late_blocks = 0

    def publish_block(self, blk: Block) -> None:
        for m in blk.messages:
            self.pubs[m.topic].publish(m.data)
            self.sync.published(self.out[m.topic])
        self.published += len(blk.messages)
        self.blocks += 1

    def publish_clock(self, t_ns: int) -> None:
        c = Clock()
        c.clock.sec = int(t_ns // 1_000_000_000)
        c.clock.nanosec = int(t_ns % 1_000_000_000)
        self.clock_pub.publish(c)

    def publish_diagnostics(self, t_ns: int) -> None:
        level = diagnostics.WARN if self.time_source.deadline_misses else diagnostics.OK
        self.diag.publish(
            level,
            'replaying',
            {
                'bag': str(self.cfg.bag),
                'blocks': self.blocks,
                'messages': self.published,
                'deadline_misses': self.time_source.deadline_misses,
            },
            stamp_ns=t_ns,
        )

    def unmatched_topics(self) -> list[str]:
        """Output topics (and /clock) whose publisher has no matched subscription yet."""
        pubs = [*self.pubs.values()]
        if self.cfg.clock or not self.cfg.wall:
            pubs.append(self.clock_pub)
        return [p.topic_name for p in pubs if p.get_subscription_count() == 0]

    def wait_acked(self, timeout_s: float = 5.0) -> None:
        """Give reliable subscribers the last messages before the process ends (bounded)."""
        deadline = time.monotonic() + timeout_s  # a dead subscriber never acknowledges
        for pub in [*self.pubs.values(), self.clock_pub]:
            left = max(0.01, deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=round(left * 1e9)))


class _Progress:
    def __init__(self, enabled: bool, source: BagSource) -> None:
        self.enabled = enabled
        self.t_end = source.end_ns
        self.t0: int | None = None
        self.wall0 = time.monotonic()
        self._last = 0.0

    def update(self, blk: Block, blocks: int, *, final: bool = False) -> None:
        if not self.enabled:
            return
        if self.t0 is None:
            self.t0 = blk.start_ns
            self.t_end = max(self.t_end, blk.end_ns)
            self.wall0 = time.monotonic()
        now = time.monotonic()
        if final or now - self._last > 0.2:
            self._last = now
            line = progress_line(
                t_ns=blk.end_ns,
                t0_ns=self.t0,
                t_end_ns=max(self.t_end, blk.end_ns),
                blocks=blocks,
                wall_s=now - self.wall0,
            )
            sys.stdout.write('\r' + line + ('\n' if final else ''))
            sys.stdout.flush()


def _wait_for_subscribers(node: ReplayNode, spin_once) -> None:
    """Hold the first message until every output has a matched subscriber (bounded)."""
    cfg = node.cfg
    deadline = time.monotonic() + cfg.wait_subscribers_s
    missing = node.unmatched_topics()
    while missing and time.monotonic() < deadline and rclpy.ok():
        spin_once(0.02)
        missing = node.unmatched_topics()
    if missing and cfg.wait_subscribers_s > 0:
        node.get_logger().warn(
            f'no subscriber matched within {cfg.wait_subscribers_s:g} s on '
            f'{", ".join(missing)}: those messages go to nobody'
        )
    # The writer side has matched; give the readers' side of the same match a moment.
    end = time.monotonic() + (cfg.settle_s if cfg.wait_subscribers_s > 0 else 0.0)
    while time.monotonic() < end and rclpy.ok():
        spin_once(0.02)


def _run(node: ReplayNode, executor: Executor, blocks, progress: _Progress) -> None:
    cfg = node.cfg

    def spin_once(timeout_s: float) -> None:
        executor.spin_once(timeout_sec=timeout_s)

    first = next(blocks, None)
    if first is None:
        raise MissingTopicError(f'{cfg.bag}: no messages to replay on the selected topics')
    blocks = chain([first], blocks)
    rate = cfg.rate if cfg.rate is not None else (1.0 if cfg.wall else None)
    pacer = WallPacer(rate) if rate is not None else None
    _wait_for_subscribers(node, spin_once)
    if not cfg.wall:
        node.publish_clock(first.start_ns)
        missing = node.time_source.wait_startup(
            spin_once, timeout_s=cfg.startup_timeout_s, settle_s=cfg.settle_s
        )
        if missing:
            node.get_logger().warn(
                f'starting without participants {missing}: no hello within '
                f'{cfg.startup_timeout_s:g} s'
            )
        # Again, now that the participants' /clock subscriptions are matched: a listening
        # participant needs the start tick to see the first block.
        node.publish_clock(first.start_ns)
    last = first
    for blk in blocks:
        if not rclpy.ok():
            return
        if pacer is not None:
            due = time.monotonic() + pacer.delay_s(blk.end_ns, time.monotonic())
            while rclpy.ok() and time.monotonic() < due:
                spin_once(max(0.0, min(0.005, due - time.monotonic())))
        node.publish_block(blk)
        node.sync.done(blk.end_ns)
        if not cfg.wall or cfg.clock:
            node.publish_clock(blk.end_ns)
        if not cfg.wall:
            late = node.time_source.wait_block(blk.end_ns, spin_once)
            if late:
                node.late_blocks += 1
                node.get_logger().warn(
                    f'block ending {blk.end_ns * 1e-9:.3f} s: no answer from {late}',
                    throttle_duration_sec=2.0,
                )
        if node.blocks % 10 == 0:
            node.publish_diagnostics(blk.end_ns)
        progress.update(blk, node.blocks)
        last = blk
    progress.update(last, node.blocks, final=True)
    node.publish_diagnostics(last.end_ns)
    node.wait_acked()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='replay',
        description='Replay a bag into the ACM graph (sim-time source by default).',
        epilog='ROS arguments go after --ros-args.',
    )
    p.add_argument('bag', type=Path, help='rosbag2 bag directory (MCAP storage)')
    p.add_argument(
        '--topics',
        nargs='+',
        default=None,
        metavar='T',
        help='topics to replay (default: the vehicle-bag topics of the bag)',
    )
    p.add_argument(
        '--remap',
        nargs='+',
        default=[],
        metavar='FROM:=TO',
        help='publish topic FROM under the name TO',
    )
    p.add_argument('--wall', action='store_true', help='pace to the wall clock (no waiting)')
    p.add_argument(
        '--rate',
        type=float,
        default=None,
        metavar='F',
        help='bag seconds per wall second (--wall: default 1; sim time: a limit)',
    )
    p.add_argument(
        '--start',
        type=float,
        default=0.0,
        metavar='S',
        help='skip the first S seconds of the bag (graph time)',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=0.0,
        metavar='S',
        help='replay S seconds of graph time (default: to the end)',
    )
    p.add_argument(
        '--block-s',
        type=float,
        default=None,
        metavar='S',
        help='fixed block length (default: the windows of /engine/cas)',
    )
    p.add_argument(
        '--participants',
        nargs='+',
        default=[],
        metavar='NODE',
        help='sim time: nodes to wait for after each block (e.g. mount_sim)',
    )
    p.add_argument(
        '--block-timeout',
        type=float,
        default=2.0,
        metavar='S',
        help='wall-clock wait per block for the participants (default 2)',
    )
    p.add_argument(
        '--startup-timeout',
        type=float,
        default=30.0,
        metavar='S',
        help='wall-clock wait for the participants to appear (default 30)',
    )
    p.add_argument(
        '--wait-subscribers',
        type=float,
        default=10.0,
        metavar='S',
        help='wall-clock wait for a matched subscriber on every topic before the '
        'first message (default 10; 0: do not wait)',
    )
    p.add_argument(
        '--clock',
        action=argparse.BooleanOptionalAction,
        default=True,
        help='with --wall, publish /clock too (default on)',
    )
    p.add_argument(
        '--progress',
        action=argparse.BooleanOptionalAction,
        default=None,
        help='one-line progress display (default: when stdout is a terminal)',
    )
    return p


def _settings(ns: argparse.Namespace) -> ReplaySettings:
    for name in ('start', 'duration', 'block_timeout', 'startup_timeout', 'wait_subscribers'):
        if not getattr(ns, name) >= 0:
            raise BagError(
                f'--{name.replace("_", "-")} {getattr(ns, name)!r} must not be negative'
            )
    if ns.rate is not None and not ns.rate > 0:
        raise BagError(f'--rate {ns.rate!r} must be positive')
    if ns.block_s is not None and not 1e-4 <= ns.block_s <= 10.0:
        raise BagError(f'--block-s {ns.block_s!r} must be within 0.0001 .. 10 s')
    progress = sys.stdout.isatty() if ns.progress is None else ns.progress
    return ReplaySettings(
        bag=ns.bag,
        topics=tuple(ns.topics or ()),
        remap=tuple(parse_remaps(ns.remap).items()),
        wall=ns.wall,
        rate=ns.rate,
        start_s=ns.start,
        duration_s=ns.duration,
        block_s=ns.block_s,
        participants=tuple(ns.participants),
        block_timeout_s=max(ns.block_timeout, 0.01),
        startup_timeout_s=ns.startup_timeout,
        wait_subscribers_s=ns.wait_subscribers,
        clock=ns.clock,
        progress=progress,
    )


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_bag replay``."""
    cli, ros_argv = split_ros_args(list(sys.argv if args is None else args))
    ns = _parser().parse_args(cli)
    source = None
    try:
        cfg = _settings(ns)
        source = BagSource(cfg.bag)
        topics = select_topics(source.topics, cfg.topics or None, bag=str(source.path))
        classes = {}
        for t in topics:
            try:
                classes[t] = message_class(source.topics[t].msgtype)
            except UnknownTypeError as exc:
                raise UnknownTypeError(f'{source.path}: {t}: {exc}') from None
        block_ns = round(cfg.block_s * 1e9) if cfg.block_s is not None else None
        blocks = iter_blocks(
            source, topics, block_ns=block_ns, start_s=cfg.start_s, duration_s=cfg.duration_s
        )
        if block_ns is None:
            source.require([BLOCK_TOPIC], why='its windows define the blocks; or give --block-s')
            source.require_type(BLOCK_TOPIC, 'acm_msgs/msg/PulseTrain')
        source.verify(topics)  # a damaged bag fails here, before anything is published
    except BagError as exc:
        if source is not None:
            source.close()
        print(f'replay: {exc}', file=sys.stderr)
        return 2
    rclpy.init(args=ros_argv)
    node = None
    executor = None
    rc = 0
    try:
        node = ReplayNode(cfg, source, topics, classes)
        executor = make_executor()
        executor.add_node(node)
        quiet_collector()  # no gen-2 collection walks the start-up objects (node_main)
        _run(node, executor, blocks, _Progress(cfg.progress, source))
        node.get_logger().info(
            f'replay: {node.published} messages in {node.blocks} blocks from {cfg.bag}, '
            f'{node.time_source.deadline_misses} deadline misses'
        )
    except BagError as exc:
        if cfg.progress:
            sys.stdout.write('\n')
        print(f'replay: {exc}', file=sys.stderr)
        rc = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        source.close()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
