"""``record``: records the graph's topics into a rosbag2 bag in MCAP storage.

Usage::

    record OUT_DIR [--topics T ...] [--regex R] [--all] [--duration S] [--sync]
                   [--stamp {receive,header}] [--flush-s S] [--ros-args ...]
    record --repair BAG          (same as: bag-repair BAG; bag-repair --salvage
                                 also keeps the messages of a damaged chunk that decode)

The node (``/record``) discovers topics twice a second and subscribes to each
selected one as it appears, raw (the CDR bytes go to the bag untouched), with
a QoS that matches its publishers: the profile of :mod:`acm_graph.qos` for the
graph's own topics, and for other topics the publishers' reliability and
durability as the ROS graph reports them (best effort as soon as one publisher
is best effort, so that every publisher matches). The subscription history is
deeper than the publishers' (1000) so a burst does not overflow it. The core
(:mod:`acm_bag.recorder`) streams the messages into the MCAP file and
flushes a chunk twice a second; see there for crash safety and for what the bag
timestamps mean.

Throughput: queued messages are taken in a loop of their own (:meth:`RecordNode.drain`)
rather than one per executor wait. On the graph's EventsExecutor each message also comes
as an event of its own, so there the drain runs every :data:`DRAIN_S` rather than after
each event (polling every subscription after each event was half the recorder's CPU in
``acm-demo``); it is not left out: a recorder started before the graph once got no event
for a whole topic (none of 100 CAS blocks recorded, in a fresh-clone ``make test``), and
only the drain, which takes what is queued whatever the events, keeps such a topic.
Measured here (2 cores), a dozen graph topics at 10 ms blocks (about 2 MB/s of bag at
real time) are recorded without a loss up to about 8 times real time; a sim-time graph
that runs faster should use ``--sync``.

``--sync`` (sim time): the node runs on sim time (``use_sim_time``), so the bag's
log times are the graph's clock as ``ros2 bag record --use-sim-time`` writes them
(a message gets the latest ``/clock`` tick before it: a block's messages the
block's start), and the recorder also takes part in the block protocol of
:mod:`acm_graph.sim_sync` as a listening participant (:mod:`acm_graph.observer`) on the
topics it records, once their discovery has settled (no new topic for 1 s).
A time source that lists ``record`` among its participants then never runs
ahead of what the recorder has received, however fast the graph runs. The observer
hears ``/clock`` and the participants' reports through their recording (one delivery
of each, not two), and the recorder's own reports are not recorded.

SIGINT and SIGTERM close the bag cleanly (summary, footer, ``metadata.yaml``).
They are handled by a flag the spin loop checks instead of an exception, so
that no signal can land in the middle of writing a record. After a SIGKILL,
``record --repair OUT_DIR`` makes the bag complete again.

Exit codes: 0 on success, 2 with one line on stderr for a bad output path, a
bag that cannot be repaired or a bad argument.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg

from acm_bag.errors import BagError, OutputExistsError, UnknownTypeError
from acm_bag.recorder import STAMP_MODES, BagRecorder, TopicSelection, qos_from_values
from acm_bag.repair import ChunkSalvage, repair_bag
from acm_bag.typestore import message_class, project_typestore
from acm_graph import qos
from acm_graph.node_main import make_executor, quiet_collector, teardown_watchdog
from acm_graph.observer import BlockObserver
from acm_graph.sim_sync import ParticipantSettings
from acm_msgs.msg import BlockDone

__all__ = [
    'RECORD_DEPTH',
    'RecordSettings',
    'graph_profile',
    'main',
    'repair_main',
    'split_ros_args',
    'subscription_qos',
]

#: Wall time between two drains of every subscription on the EventsExecutor [s].
DRAIN_S = 0.02

#: --sync: longest wait for the topics the participants named before taking part anyway [s]
#: (the time source waits 30 s for every participant's hello by default).
ANNOUNCED_WAIT_S = 20.0

#: History depth of the recorder's subscriptions [messages].
RECORD_DEPTH = 1000

#: Topics that carry no block data: an observing recorder does not wait for them.
_NOT_OBSERVED = frozenset(
    {
        qos.TOPICS['clock'],
        qos.TOPICS['block_done'],
        qos.TOPICS['diagnostics'],
        '/rosout',
        '/parameter_events',
    }
)

_GRAPH_QOS = {qos.root_name(name): qos.DATA for name in qos.TOPICS.values()}
_GRAPH_QOS.update(
    {
        qos.TOPICS['clock']: qos.CLOCK,
        qos.TOPICS['diagnostics']: qos.DIAGNOSTICS,
        qos.TOPICS['block_done']: qos.SYNC,
    }
)


@dataclass(frozen=True)
class RecordSettings:
    """What to record, where, and how often to flush."""

    out: Path
    selection: TopicSelection
    duration_s: float = 0.0  # stop after this long on the node clock from the first message [s]
    stamp: str = 'receive'  # bag timestamp: receive time or header stamp
    flush_s: float = 0.5  # period of chunk flushes [s], wall clock
    discovery_s: float = 0.5  # period of topic discovery [s], wall clock
    sync: bool = False  # take part in the sim-time block protocol as an observer
    sync_settle_s: float = 1.0  # --sync: observe once no new topic appeared for this long [s]


def graph_profile(topic: str) -> QoSProfile | None:
    """The :mod:`acm_graph.qos` profile of one of the graph's topics (None for others),
    also under a namespace (``/front/acm/harmonic``)."""
    name = qos.contract_name(topic)
    return None if name is None else _GRAPH_QOS.get(name)


def subscription_qos(topic: str, offered: list[QoSProfile]) -> QoSProfile:
    """The QoS the recorder subscribes ``topic`` with, given its publishers' profiles.

    Parameters
    ----------
    topic : str
        Absolute topic name.
    offered : list of QoSProfile
        The publishers' profiles from ``get_publishers_info_by_topic``.
    """
    any_best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    base = graph_profile(topic)
    if base is not None:
        reliability = ReliabilityPolicy.BEST_EFFORT if any_best_effort else base.reliability
        durability = base.durability
    else:
        reliability = (
            ReliabilityPolicy.RELIABLE
            if offered and not any_best_effort
            else ReliabilityPolicy.BEST_EFFORT
        )
        durability = (
            DurabilityPolicy.TRANSIENT_LOCAL
            if offered and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
            else DurabilityPolicy.VOLATILE
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=reliability,
        durability=durability,
    )


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``(tool arguments, argv for rclpy.init)`` of a command line.

    ROS arguments are those between ``--ros-args`` and ``--`` (or the end).
    rclpy's ``remove_ros_args`` is not used: it also takes every ``FROM:=TO``
    outside ``--ros-args`` for a (deprecated) remap rule, which is the syntax of
    ``replay --remap``.
    """
    cli: list[str] = []
    ros: list[str] = []
    inside = False
    for arg in argv[1:]:
        if arg == '--ros-args':
            inside = True
            ros.append(arg)
        elif inside and arg == '--':
            inside = False
        else:
            (ros if inside else cli).append(arg)
    return cli, [argv[0] if argv else '', *ros]


def _bag_qos(profile: QoSProfile):
    return qos_from_values(
        history=int(profile.history),
        depth=int(profile.depth),
        reliability=int(profile.reliability),
        durability=int(profile.durability),
        deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=int(profile.liveliness),
        liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


class RecordNode(Node):
    """Thin ROS shell: discovers topics, subscribes raw, hands the bytes to the recorder."""

    def __init__(self, cfg: RecordSettings, recorder: BagRecorder) -> None:
        # --sync records a sim-time graph: log times on its clock, as
        # `ros2 bag record --use-sim-time` writes them (the bag's durations are then
        # the graph's, not the recorder's wall clock).
        overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] if cfg.sync else []
        super().__init__('record', parameter_overrides=overrides)
        self.cfg = cfg
        self.recorder = recorder
        self.done = False
        self.first_ns: int | None = None
        self._subs: dict[str, object] = {}
        self._callbacks: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._last_new = time.monotonic()
        self.observer: BlockObserver | None = None
        self._observed: frozenset[str] = frozenset()
        # What the participants of the block protocol say they published, per topic and
        # node (their BlockDone counts): what the bag should hold, to report a shortfall.
        # (Without --sync they are heard here; with it, the observer hears them.)
        self._published: dict[tuple[str, str], int] = {}
        self._report_subs: dict[str, object] = {}
        self._adopted: set[str] = set()  # report topics whose raw messages feed the observer
        # (its own reports: an echo of the recording, not recorded)
        self._own_reports = qos.done_topic(self.get_fully_qualified_name())
        self._counted: set[str] = set()  # participants whose counts were heard
        # Output topics the participants name in their hellos and reports: with --sync the
        # recorder takes part only once it records each selected one, so that no block of
        # theirs is published before it listens (discovery alone can lag under load).
        self._announced: set[str] = set()
        self._t_start = time.monotonic()
        self.create_subscription(
            BlockDone, qos.TOPICS['block_done'], self._on_block_done, qos.SYNC
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(cfg.discovery_s, self.discover, clock=steady)
        self.create_timer(cfg.flush_s, self.flush, clock=steady)
        self.subscribe_named_graph_topics()
        self.discover()

    def subscribe_named_graph_topics(self) -> None:
        """Subscribe at once to each named topic of the graph contract, before any publisher.

        A graph started after the recorder then loses nothing at its start: the
        type and QoS are the contract's (:data:`acm_graph.qos.TOPIC_TYPES`), so
        nothing needs to be discovered first.
        """
        for name in self.cfg.selection.topics:
            msgtype = qos.TOPIC_TYPES.get(name)
            if msgtype is None or name in self._subs:
                continue
            self._subscribe(name, msgtype, [])

    def _on_block_done(self, msg: BlockDone) -> None:
        fresh = [t for t in msg.topics if t not in self._announced]
        if fresh:
            self._announced.update(fresh)
            self._subscribe_announced(fresh)
        if msg.topics and msg.node not in self._counted:
            # (from here on a shortfall of its topics can be told at the end)
            self._counted.add(msg.node)
            self.get_logger().info(f'counting what {msg.node} reports it published')
        for topic, count in zip(msg.topics, msg.published, strict=False):
            key = (msg.node, topic)
            self._published[key] = max(self._published.get(key, 0), int(count))

    def shortfall(self) -> dict[str, tuple[int, int]]:
        """Recorded topics with fewer messages than their publishers reported sent.

        ``topic -> (in the bag, published)``, from the block protocol's counts:
        messages published before the recorder subscribed (a graph that started
        first) or after it stopped. Topics of publishers outside the protocol
        are not counted.
        """
        sent = dict(self._published)
        if self.observer is not None:  # --sync: the reports its observer heard
            for node, rec in self.observer.sync.upstream.items():
                for topic, count in (rec.done[-1][1] if rec.done else {}).items():
                    sent[(node, topic)] = max(sent.get((node, topic), 0), int(count))
        published: dict[str, int] = {}
        for (_node, topic), count in sent.items():
            published[topic] = published.get(topic, 0) + count
        out = {}
        for topic, n in sorted(published.items()):
            got = self.recorder.counts.get(topic)
            if got is not None and got < n:
                out[topic] = (got, n)
        return out

    def discover(self) -> None:
        """Subscribe to every selected topic that has appeared since the last look."""
        for name, types in self.get_topic_names_and_types():
            recorded = self.cfg.selection.matches(name) and name != self._own_reports
            if (
                qos.is_done_topic(name)
                and not self.cfg.sync
                and not recorded
                and name not in self._report_subs
            ):
                # a participant's block reports: what it published, for shortfall() (those
                # recorded are heard through their recording, _report)
                self._report_subs[name] = self.create_subscription(
                    BlockDone,
                    name,
                    self._on_block_done,
                    qos.SYNC_DONE,
                    # (no QoS event handlers: made while discovery churns, as in sim_sync)
                    event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
                )
            if name in self._subs or name in self._skipped or not recorded:
                continue
            if len(types) != 1:
                self.get_logger().warn(
                    f'not recording {name}: it has several types {types}',
                    throttle_duration_sec=10.0,
                )
                continue
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
            if not offered and graph_profile(name) is None:
                continue  # wait for a publisher, to match its QoS
            self._subscribe(name, types[0], offered)
        if (
            self.cfg.sync
            and self.observer is None
            and self._subs
            and time.monotonic() - self._last_new >= self.cfg.sync_settle_s
            and (
                not self._unrecorded_announced()
                or time.monotonic() - self._t_start > ANNOUNCED_WAIT_S
            )
        ):
            self._start_observer()

    def _unrecorded_announced(self) -> list[str]:
        """Selected topics a participant named that the recorder does not record yet."""
        return sorted(
            t
            for t in self._announced
            if t not in self._subs
            and t not in self._skipped
            and t != self._own_reports
            and self.cfg.selection.matches(t)
        )

    def _subscribe_announced(self, topics: list[str]) -> None:
        """Record the graph-contract topics a participant named, before they are discovered."""
        for name in topics:
            contract = qos.contract_name(name)
            msgtype = None if contract is None else qos.TOPIC_TYPES.get(contract)
            if (
                msgtype is None
                or name in self._subs
                or name in self._skipped
                or name == self._own_reports
                or not self.cfg.selection.matches(name)
            ):
                continue  # (another topic: its type comes with its discovery)
            self._subscribe(name, msgtype, [])

    def _subscribe(self, name: str, msgtype: str, offered: list) -> None:
        try:
            cls = message_class(msgtype)
            # A graph topic not seen through a publisher (yet): its publishers offer the
            # graph's profile (acm_graph.qos), which the metadata then says.
            in_bag = offered or [graph_profile(name) or qos.DATA]
            self.recorder.add_topic(name, msgtype, offered_qos=[_bag_qos(p) for p in in_bag])
        except UnknownTypeError as exc:
            self.get_logger().warn(f'not recording {name}: {exc}')
            self._skipped.add(name)
            return
        self._callbacks[name] = self._callback(name)
        self._subs[name] = self.create_subscription(
            cls, name, self._callbacks[name], subscription_qos(name, offered), raw=True
        )
        self._last_new = time.monotonic()
        self.get_logger().info(f'recording {name} ({msgtype})')
        if self.observer is not None:
            self._adopt(name)

    def _adopt(self, name: str) -> None:
        """Feed the observer a participant's reports from their recording (not twice)."""
        if qos.is_done_topic(name):
            node = name[len(qos.TOPICS['block_done']) :]
            if self.observer.adopt_reports(node, self._subs[name]):
                self._adopted.add(name)

    def _start_observer(self) -> None:
        # Only topics with a publisher: the observer's hello waits for one on each.
        observed = sorted(
            t
            for t in self._subs
            if t not in _NOT_OBSERVED and not qos.is_done_topic(t) and self.count_publishers(t) > 0
        )
        # It hears /clock and the participants' reports through their recording.
        self.observer = BlockObserver(
            self,
            topics=observed,
            settings=ParticipantSettings(block_timeout_s=10.0),
            fed_clock=qos.TOPICS['clock'] in self._subs,
        )
        for name in list(self._subs):
            self._adopt(name)
        self._observed = frozenset(observed)
        self.get_logger().info(
            f'taking part in the block protocol as '
            f'{self.get_fully_qualified_name()} on {len(observed)} topics'
        )

    def _callback(self, topic: str):
        clock = self.get_clock().handle  # (its reading without a Time object per message)
        write = self.recorder.write
        report = qos.is_done_topic(topic)
        ticks = topic == qos.TOPICS['clock']

        def on_message(data: bytes) -> None:
            with clock:
                now = clock.get_now().nanoseconds
            if self.first_ns is None:
                self.first_ns = now
            write(topic, now, data)
            if report:
                self._report(topic, data)
            elif ticks and self.observer is not None:
                t = deserialize_message(data, ClockMsg).clock
                self.observer.clock(t.sec * 1_000_000_000 + t.nanosec)
            if topic in self._observed:
                self.observer.received(topic)

        return on_message

    def _report(self, topic: str, data: bytes) -> None:
        """A participant's recorded report: to the observer (--sync), or its counts."""
        if topic in self._adopted:
            self.observer.hear(deserialize_message(data, BlockDone))
        elif not self.cfg.sync:
            self._on_block_done(deserialize_message(data, BlockDone))

    def drain(self, limit: int = 10000) -> int:
        """Take every message already queued on the recorded topics; return how many.

        The executor takes one message per subscription per wait, rebuilding its
        wait set each time; at the graph's sim-time rates that costs more than
        the recording itself. Taking the queued messages directly (as the
        executor's own ``_take_subscription`` does) keeps the recorder ahead.
        """
        n = 0
        for name, sub in self._subs.items():
            callback = self._callbacks[name]
            while n < limit:
                with sub.handle:
                    info = sub.handle.take_message(sub.msg_type, True)
                if info is None:
                    break
                callback(info[0])
                n += 1
        return n

    def flush(self) -> None:
        """Make what was recorded so far crash-safe; end the recording after its duration."""
        self.recorder.flush()
        if self.cfg.duration_s > 0 and self.first_ns is not None:
            elapsed = self.get_clock().now().nanoseconds - self.first_ns
            if elapsed >= self.cfg.duration_s * 1e9:
                self.done = True

    def missing_topics(self) -> list[str]:
        return [t for t in self.cfg.selection.topics if t not in self._subs]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='record',
        description='Record ROS 2 topics into a rosbag2 bag (MCAP storage).',
        epilog='ROS arguments go after --ros-args (e.g. --ros-args -p use_sim_time:=true).',
    )
    p.add_argument('out', nargs='?', type=Path, help='bag directory to create (must not exist)')
    p.add_argument(
        '--topics', nargs='+', default=[], metavar='T', help='record these topics (as they appear)'
    )
    p.add_argument(
        '--regex',
        default=None,
        metavar='R',
        help='record topics whose whole name matches this regular expression',
    )
    p.add_argument(
        '--all',
        action='store_true',
        help='record every topic, including /rosout and /parameter_events',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=0.0,
        metavar='S',
        help='stop after S seconds on the node clock from the first message',
    )
    p.add_argument(
        '--sync',
        action='store_true',
        help='sim time: take part in the block protocol (the time source must list '
        '"record" among its participants) so that nothing is ever lost',
    )
    p.add_argument(
        '--stamp',
        choices=STAMP_MODES,
        default='receive',
        help='bag timestamp: receive time on the node clock (default) or the '
        'message header stamp where there is one',
    )
    p.add_argument(
        '--flush-s',
        type=float,
        default=0.5,
        metavar='S',
        help='flush a chunk to disk every S seconds of wall time (default 0.5)',
    )
    p.add_argument(
        '--repair',
        type=Path,
        default=None,
        metavar='BAG',
        help='instead of recording: make a killed recording a complete bag',
    )
    return p


def _settings(ns: argparse.Namespace) -> RecordSettings:
    if ns.out is None:
        raise BagError('no output bag directory given (record OUT_DIR)')
    if not ns.flush_s > 0 or not ns.duration >= 0:
        raise BagError(f'--flush-s {ns.flush_s} and --duration {ns.duration} must be positive')
    if ns.out.exists():
        raise OutputExistsError(f'{ns.out}: exists already; choose a new bag directory')
    return RecordSettings(
        out=ns.out,
        selection=TopicSelection(topics=tuple(ns.topics), regex=ns.regex, all=ns.all),
        duration_s=ns.duration,
        stamp=ns.stamp,
        flush_s=ns.flush_s,
        sync=ns.sync,
    )


def _repair(bag: Path, *, prog: str, backup: bool = True, salvage: bool = False) -> int:
    try:
        result = repair_bag(bag, backup=backup, salvage=salvage)
    except BagError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'{prog}: {bag}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    if result.intact:
        print(f'{prog}: {result.bag}: complete, nothing to repair')
        return 0
    for chunk in result.damaged_chunks:
        print(f'{prog}: {result.mcap.name}: {_chunk_line(chunk, salvage=salvage)}')
    cut = f'; {result.dropped_bytes} bytes dropped at the cut' if result.dropped_bytes else ''
    if result.skipped_chunks:
        how = 'walked record by record' if salvage else 'left out'
        cut += f'; {result.skipped_chunks} damaged chunks {how}'
    if result.problem:
        cut += f' ({result.problem})'
    kept = f'; original kept as {result.backup.name}' if result.backup else ''
    print(
        f'{prog}: {result.bag}: {result.messages} messages on {len(result.topics)} topics '
        f'recovered from {result.chunks} chunks{cut}{kept}'
    )
    damaged = result.damaged_chunks
    if result.unverified_topics:
        print(
            f'{prog}: {result.bag}: the channels of {" ".join(result.unverified_topics)} '
            'come from a damaged chunk (unverified)'
        )
    if damaged and salvage:
        crc = all(d.problem == 'CRC mismatch' for d in damaged)
        why = 'their CRC failed' if crc else 'their CRC failed or they did not parse'
        print(
            f'{prog}: {result.bag}: kept {result.salvaged_messages} unverified messages from '
            f'{len(damaged)} damaged chunks ({why}; a damaged byte inside one of them would '
            'not show)'
        )
    elif damaged:
        held = sum(d.messages for d in damaged)
        some = '' if all(d.known for d in damaged) else 'at least '
        how = (
            f'put the original back (mv {result.backup} {result.mcap}) and run '
            f'bag-repair --salvage {bag}'
            if result.backup
            else 'run bag-repair --salvage on the original file (not kept: --no-backup)'
        )
        print(
            f'{prog}: {result.bag}: the {len(damaged)} damaged chunks held {some}{held} '
            f'messages, all left out; to keep the ones that decode (unverified: no checksum '
            f'vouches for them), {how}'
        )
    return 0


def _chunk_line(chunk: ChunkSalvage, *, salvage: bool) -> str:
    """One line on a damaged chunk: its messages, what was kept, why the rest went."""
    head = f'damaged chunk at byte {chunk.offset} ({chunk.problem}): '
    if not chunk.known and not chunk.messages:
        what = 'nothing kept' if salvage else 'an unknown number of messages left out'
        return f'{head}{what} ({chunk.stop})'
    if not salvage:
        if chunk.known:
            return f'{head}{chunk.messages} messages left out'
        return (
            f'{head}at least {chunk.messages} messages left out; the count ends where {chunk.stop}'
        )
    of = 'the' if chunk.known else 'the first'
    line = f'{head}kept {chunk.kept} of {of} {chunk.messages} messages'
    line += f', dropped {chunk.messages - chunk.kept}'
    if chunk.dropped:
        line += f' ({", ".join(f"{n} {why}" for why, n in chunk.dropped.items())})'
    if chunk.span is not None:
        line += f', log time {_seconds(chunk.span[0])}..{_seconds(chunk.span[1])} s'
    if chunk.stop:
        line += f'; the rest of the chunk is lost: {chunk.stop}'
    return line


def _seconds(ns: int) -> str:
    """``ns`` [ns] as seconds with all nine decimals (a float would round them)."""
    return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_bag record``."""
    cli, ros_argv = split_ros_args(list(sys.argv if args is None else args))
    ns = _parser().parse_args(cli)
    if ns.repair is not None:
        return _repair(ns.repair, prog='record')
    try:
        cfg = _settings(ns)
        recorder = BagRecorder(
            cfg.out,
            typestore=project_typestore(),
            stamp=cfg.stamp,
            clock='sim' if cfg.sync else 'wall',
        )
        recorder.open()
    except BagError as exc:
        print(f'record: {exc}', file=sys.stderr)
        return 2
    # Signals set a flag (see the module notes): rclpy's own handlers are not installed.
    rclpy.init(args=ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []

    def _on_signal(signum, frame) -> None:
        stop.append(signum)

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    node = None
    executor = None
    rc = 0
    try:
        node = RecordNode(cfg, recorder)
        executor = make_executor()
        executor.add_node(node)
        quiet_collector()  # no gen-2 collection walks the start-up objects (node_main)
        # After every wait on the SingleThreadedExecutor, every DRAIN_S on the EventsExecutor
        # (see the module notes).
        single = isinstance(executor, SingleThreadedExecutor)
        every_s, wait_s = (0.0, 0.05) if single else (DRAIN_S, DRAIN_S)
        next_drain = 0.0
        while rclpy.ok() and not stop and not node.done:
            executor.spin_once(timeout_sec=wait_s)
            now = time.monotonic()
            if now >= next_drain:
                node.drain()
                next_drain = now + every_s
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        missing = node.missing_topics() if node is not None else []
        short = node.shortfall() if node is not None else {}
        try:
            recorder.close()
        except (BagError, OSError) as exc:
            print(f'record: {cfg.out}: cannot close the bag ({exc})', file=sys.stderr)
            rc = 2
        # The bag is complete: a hanging ROS teardown may not keep the process alive.
        guard = teardown_watchdog('record', rc)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        guard.cancel()
    if missing:
        print(f'record: {cfg.out}: never saw {" ".join(missing)}', file=sys.stderr)
    for topic, (got, sent) in short.items():
        print(
            f'record: {cfg.out}: {topic}: {got} of the {sent} messages its publishers sent '
            '(the rest came before the recorder subscribed or after it stopped)',
            file=sys.stderr,
        )
    print(
        f'record: {cfg.out}: {recorder.message_count} messages on {len(recorder.counts)} topics',
        file=sys.stderr,
    )
    return rc


def repair_main(args: list[str] | None = None) -> int:
    """Entry point of ``bag-repair BAG [--no-backup] [--salvage]``."""
    argv = list(sys.argv if args is None else args)
    p = argparse.ArgumentParser(
        prog='bag-repair',
        description='Make a complete bag (MCAP summary, metadata.yaml) of a killed recording. '
        'A chunk whose CRC fails or that does not parse is left out whole (one line each '
        'says how many messages it held).',
    )
    p.add_argument('bag', type=Path, help='bag directory (or its .mcap file)')
    p.add_argument(
        '--no-backup',
        action='store_true',
        help='do not keep the original file as <name>.mcap.orig',
    )
    p.add_argument(
        '--salvage',
        action='store_true',
        help='inside a damaged chunk, walk the records one by one and keep each message '
        "that parses, is on a known channel, has a log time inside the chunk's span and "
        'decodes with its schema; one line per chunk says how many were kept and dropped. '
        'The kept messages are unverified (their CRC failed): a damaged byte inside a '
        'float decodes fine and is wrong',
    )
    ns = p.parse_args(argv[1:])
    return _repair(ns.bag, prog='bag-repair', backup=not ns.no_backup, salvage=ns.salvage)


if __name__ == '__main__':
    sys.exit(main())
