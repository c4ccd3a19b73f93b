"""The sim-time block protocol of the ACM graph.

Time advances in fixed blocks (10 ms by default). The **time source**
(``engine_sim``, or ``replay``) publishes the data of block ``k`` (covering
``[t_k, t_k+1)``), then its own ``BlockDone`` for ``t_k+1``, then ``/clock =
t_k+1``. Every **participant** (``mount_sim``, ``estimator``, ``controller``,
...) waits until its inputs for the block are complete, computes, publishes
its outputs, and then publishes ``acm_msgs/BlockDone`` on its own topic
``/sim/block_done/<node>`` (:func:`acm_graph.qos.done_topic`) with the block end
and the cumulative count of messages it has published on each output topic. Only
the nodes that need a participant's reports subscribe to them: the time source, and
the participants that take one of its output topics (each BlockDone delivered costs
the receiving process a wake-up; on one shared topic every participant heard every
other). The shared ``/sim/block_done`` carries the hellos,
and a report published there by a foreign participant is still heard. The time
source starts block ``k+1`` only when every participant has reported block ``k``
done (or the wall-clock ``block timeout`` has passed: the miss is counted in
``/diagnostics`` and the graph goes on with what it has, as a real amplifier
would).

Inputs are complete when, for each input topic, every live upstream participant that
publishes that topic has reported the required block done *and* as many messages as it
says it published on the topic have arrived (the counts make the protocol independent of
the order in which DDS delivers messages of different topics). The required block is the
current one for ordinary inputs (``lag_blocks = 0``) and the previous one for inputs that
close the loop (``lag_blocks = 1``, e.g. ``mount_sim``'s coil command, computed from the
previous block's pulses: the one block of pipeline latency the controller compensates).

Upstream publishers that do not take part in the protocol (a vehicle gateway, a tool) are
not waited for. A participant that stops answering is waited for up to the timeout each
block, and dropped after ``drop_after_misses`` consecutive misses until it answers again.
A killed or stopped (SIGSTOP) participant is noticed sooner, by its silence: a
participant that waits for its inputs says so with a hello on ``/sim/block_done`` every
:data:`BEAT_S`, so a node waited for that has sent nothing for :data:`SILENT_S` (no report,
no hello) is dead or stopped, not one that waits in turn for a dead one. A participant's
gate then drops it at once, and the time source later
(:data:`acm_graph.time_source.SOURCE_SILENT_S`; by then the
others have dropped the dead one and answered): a dead node costs the graph about 0.8 s,
not a timeout per block. (DDS liveliness events would tell the same, but the
``rmw_fastrtps`` of these wheels can deadlock a process that takes one while a sample
arrives: its event lock and the reader's lock are taken in opposite orders.) With the
same inputs and no timeouts, every node sees the same messages for each block on every
run, whatever the CPU load. In wall-time mode nobody waits; ``BlockDone`` is still sent
(recorders count with it), but a wall-time participant does not subscribe to it.

Start-up: participants publish a hello (``BlockDone`` with ``sequence = 0`` and
``block_end_ns = -1``) on ``/sim/block_done`` every 0.2 s until their first block, once
each of their input topics has a publisher and they hear the reports of each participant
among those publishers (report writers are transient local: a reader matched late still
gets the reports sent before it). The time source waits for a hello from each expected
participant (bounded by its start-up timeout) and a short settling time.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from acm_graph import qos
from acm_model.settings import setting
from acm_msgs.msg import BlockDone

__all__ = [
    'AUTO',
    'BlockGate',
    'BlockSync',
    'ParticipantSettings',
    'UpstreamRecord',
    'tick',
]


@dataclass(frozen=True)
class ParticipantSettings:
    """ROS parameters every block-protocol participant has."""

    sync_blocks: bool = setting(
        True, unit='', description='take part in the sim-time block protocol (false: wall time)'
    )
    block_timeout_s: float = setting(
        2.0,
        unit='s',
        low=0.01,
        high=60.0,
        description="wall-clock wait for a block's inputs before going on without them",
    )
    drop_after_misses: int = setting(
        3,
        unit='1',
        low=1,
        high=1000,
        description='consecutive misses after which a silent upstream node is not waited for',
    )
    diagnostics_period_blocks: int = setting(
        10, unit='1', low=1, high=10000, description='publish /diagnostics every this many blocks'
    )


HELLO_BLOCK_NS = -1

#: No QoS event handlers on the block-protocol subscriptions: rclpy's EventsExecutor
#: crashed on such handlers made while discovery churns (ros2/rclpy#1644), and taking a
#: liveliness event can deadlock rmw_fastrtps (see the module notes).
_NO_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)

AUTO = 'auto'
"""A time source's participants ``['auto']``: whoever says hello at start-up."""

AUTO_LISTEN_S = 5.0
"""Wall time an ``auto`` time source looks for participants before its first block [s].

A new DDS participant took up to about 2 s here to discover those already running."""

AUTO_QUIET_S = 1.0
"""... and on, this long after the latest new hello [s]."""

WAITING_LOG_S = 1.0
"""Period at which a waiting node says what it waits for (log and /diagnostics) [s]."""

BEAT_S = 0.1
"""A participant that waits for its inputs says it is alive this often [s] (a hello on
``/sim/block_done``): silence then means a node is dead or stopped, not one that waits in
turn for a dead one."""

SILENT_S = 0.5
"""A node waited for that has sent nothing for this long is taken for dead [s] (five beats;
a computation of a block takes a few ms)."""

STALLED_S = 0.25
"""A node whose own poll timer did not run for this long was stopped or starved itself
[s]: it takes nobody for dead until its timer runs on time again, counts the others'
silence from then, and does not take one it has not heard of since for dead for as long
again as it was away (it reads their messages of meanwhile first)."""

GRAPH_REFRESH_S = 0.1
"""A waiting node reads the ROS graph (who publishes what) afresh at most this often [s]:
each look costs about a millisecond, and a node with a backlog polls at every message."""

#: Period of the BlockGate's steady poll timer [s]. The input callbacks
#: (BlockDone included) are what complete a block; the timer only notices
#: timeouts and upstream nodes that left the graph. (At 2 ms it woke every
#: node 500 times a second.)
POLL_PERIOD_S = 0.02

#: Blocks that may be due at a participant in a running graph: the time source publishes
#: block k+1 once every participant has answered block k-1 (engine_sim's ``lead_blocks``),
#: so a node still at block k can have k+1 due too. More than that: it was left behind.
MAX_DUE_BLOCKS = 2


@dataclass
class UpstreamRecord:
    """What one participant has reported: recent block ends with their counts."""

    done: deque = field(default_factory=lambda: deque(maxlen=64))  # (block_end_ns, counts)
    topics: tuple[str, ...] = ()
    misses: int = 0
    dropped: bool = False
    heard: float = -1.0  # monotonic time of its latest BlockDone or hello [s]

    def silent_for(self, now: float) -> float:
        """Wall time since it was last heard of [s] (infinite if never)."""
        return now - self.heard if self.heard >= 0.0 else float('inf')

    def counts_at(self, block_end_ns: int) -> dict[str, int] | None:
        for end, counts in reversed(self.done):
            if end == block_end_ns:
                return counts
            if end < block_end_ns:
                return None
        return None

    def last_end(self) -> int | None:
        return self.done[-1][0] if self.done else None

    def passed(self, block_end_ns: int) -> bool:
        """Whether it reported a later block and this one is not among its kept reports:
        reports arrive in order, so that one never comes (it skipped the block, or it is
        older than the reports kept)."""
        last = self.last_end()
        return last is not None and last > block_end_ns and self.counts_at(block_end_ns) is None


class BlockSync:
    """Participant side of the protocol: counts, upstream tracking, BlockDone.

    Parameters
    ----------
    node : rclpy.node.Node
        The participant.
    outputs : iterable of str
        Output topics whose published messages this helper counts
        (call :meth:`published` after each publish).
    inputs : mapping of str to int
        Input topics and their lag in blocks (0 or 1). Call :meth:`received`
        from each input's subscription callback.
    """

    def __init__(self, node: Node, *, outputs: Iterable[str], inputs: Mapping[str, int]) -> None:
        self.node = node
        self.name = node.get_fully_qualified_name()
        self.outputs = tuple(outputs)
        self.inputs = dict(inputs)
        self._published = dict.fromkeys(self.outputs, 0)
        self._received = dict.fromkeys(self.inputs, 0)
        # Messages a late-joining participant can never receive (published
        # before it subscribed): learnt at the first timeout, see note_timeout.
        self._offset = dict.fromkeys(self.inputs, 0)
        self._shortfall: dict[str, int] = {}
        self.upstream: dict[str, UpstreamRecord] = {}
        self.sequence = 0
        # Hellos (the start-up's, and the beats of a waiting node) on the shared topic; the
        # block reports on this node's own topic, for those that need them (listen_to).
        self._pub = node.create_publisher(BlockDone, qos.TOPICS['block_done'], qos.SYNC)
        self._done_pub = node.create_publisher(BlockDone, qos.done_topic(self.name), qos.SYNC_DONE)
        self._done_subs: dict[str, object] = {}
        self._listening = True
        # The block this node is at [ns] and the length of its blocks: a dropped upstream
        # node takes part again once it reports a block this recent (caught up).
        self.current_end_ns: int | None = None
        self._block_hint_ns = 0
        #: How many blocks behind this node's current one a dropped node may report and
        #: take part again: 1 for participants (a lagged input is a block behind), 0 for
        #: the time source (a late report of the dropped block itself proves nothing).
        self.rejoin_slack_blocks = 1
        self._sub = node.create_subscription(
            BlockDone,
            qos.TOPICS['block_done'],
            self._on_done,
            qos.SYNC,
            event_callbacks=_NO_EVENTS,
        )
        self._graph_cache: dict[str, set[str]] = {}
        self._graph_time = -1.0
        self._hello_timer = None
        self.on_upstream_done: Callable[[], None] | None = None
        self._last_sent = -1.0  # monotonic time of this node's latest report or beat [s]
        self._last_awake = time.monotonic()  # this node's loop ran last [s] (awake)
        self._resumed_at = self._last_awake  # ... and came back from a stop [s]
        self._catch_up_s = 0.0  # how long after that it may still be reading old messages [s]

    # -- counting ------------------------------------------------------------
    def published(self, topic: str, n: int = 1) -> None:
        """Count ``n`` messages published on output ``topic``."""
        self._published[topic] += n

    def received(self, topic: str) -> None:
        """Count one message received on input ``topic``."""
        self._received[topic] += 1

    # -- upstream ------------------------------------------------------------
    def dead_among(self, nodes: Iterable[str], waiting_since: float, silent_s: float) -> set[str]:
        """Those of ``nodes`` taken for dead: silent for ``silent_s`` of a wait as long.

        A node waited for that waits in turn says so every :data:`BEAT_S`; one that has
        sent nothing (no report, no hello) for ``silent_s`` is dead or stopped. A node
        just heard of (one that resumes) is alive.
        """
        now = time.monotonic()
        if now - self._last_awake > STALLED_S:
            return set()  # (this node's own timer is late: it cannot tell)
        if now - max(waiting_since, self._resumed_at) <= silent_s:
            return set()
        out = set()
        for n in nodes:
            rec = self.upstream.get(n) or UpstreamRecord()
            if rec.heard < self._resumed_at and now < self._resumed_at + self._catch_up_s:
                continue  # (not heard of since this node came back: its messages may be queued)
            if rec.silent_for(now) > silent_s:
                out.add(n)
        return out

    def awake(self, *, catch_up: bool = True) -> float:
        """This node's poll timer (or the time source's loop) runs; the monotonic time [s].

        After a gap of :data:`STALLED_S` (the node was stopped or starved) the others'
        silence is counted from now, and a node not heard of since is not taken for dead
        for as long again (up to 10 s; not without ``catch_up``: the time source, which
        has only the reports to read).
        """
        now = time.monotonic()
        away = now - self._last_awake
        if away > STALLED_S:
            self._resumed_at = now
            self._catch_up_s = min(away, 10.0) if catch_up else 0.0
        self._last_awake = now
        return now

    def stop_listening(self) -> None:
        """Stop hearing others' BlockDone (a wall-clock node waits for nobody).

        Its own still go out, for recorders; each one not received saves a wake-up.
        """
        self._listening = False
        if self._sub is not None:
            self.node.destroy_subscription(self._sub)
            self._sub = None
        for sub in self._done_subs.values():
            self.node.destroy_subscription(sub)
        self._done_subs = {}

    def listen_to(self, node: str) -> None:
        """Subscribe to the block reports of participant ``node`` (once; not its own)."""
        if not self._listening or node == self.name or node in self._done_subs:
            return
        if '_NODE_NAME_UNKNOWN_' in node:
            return  # an endpoint seen before its node's name: named on a later look
        self._done_subs[node] = self.node.create_subscription(
            BlockDone,
            qos.done_topic(node),
            self._on_done,
            qos.SYNC_DONE,
            event_callbacks=_NO_EVENTS,
        )

    def adopt_reports(self, node: str, sub) -> bool:
        """Hear ``node``'s reports through ``sub``, a subscription of its report topic that
        the caller already has and feeds to :meth:`hear` (a recorder's raw one), instead of
        a second subscription; False (nothing changed) if this node listens to it already."""
        if not self._listening or node == self.name or node in self._done_subs:
            return False
        self._done_subs[node] = sub
        return True

    def hear(self, msg: BlockDone) -> None:
        """Take one report of a participant (from an adopted subscription)."""
        self._on_done(msg)

    def listen_to_upstream(self) -> bool:
        """Listen to every publisher of an input topic; True once each one's reports match.

        A reader matched to the report writer of each upstream publisher: its reports
        reach this node (the writer keeps them for a reader that matched late too,
        :data:`~acm_graph.qos.SYNC_DONE`).
        """
        ready = True
        live = self._publishers_of(qos.TOPICS['block_done'], True)
        for topic in self.inputs:
            for pub in self._publishers_of(topic, False):
                if pub == self.name or pub not in live:
                    continue  # (a publisher outside the protocol is not waited for)
                self.listen_to(pub)
                sub = self._done_subs.get(pub)
                ready = ready and sub is not None and sub.get_publisher_count() > 0
        self._graph_time = -1.0  # (the first block reads the graph afresh)
        return ready

    def _on_done(self, msg: BlockDone) -> None:
        if msg.node == self.name:
            return
        rec = self.upstream.setdefault(msg.node, UpstreamRecord())
        rec.heard = time.monotonic()
        rec.topics = tuple(msg.topics)
        if msg.block_end_ns != HELLO_BLOCK_NS:
            rec.done.append((msg.block_end_ns, dict(zip(msg.topics, msg.published, strict=False))))
            rec.misses = 0
            now = self.current_end_ns
            slack = self.rejoin_slack_blocks * self._block_hint_ns
            if now is None or msg.block_end_ns >= now - slack:
                rec.dropped = False  # (a node still catching up stays dropped)
        if self.on_upstream_done is not None:
            self.on_upstream_done()

    def _publishers_of(self, topic: str, refresh: bool) -> set[str]:
        now = time.monotonic()
        if (refresh and now - self._graph_time > GRAPH_REFRESH_S) or now - self._graph_time > 1.0:
            self._graph_cache = {}
            self._graph_time = now
        if topic not in self._graph_cache:
            infos = self.node.get_publishers_info_by_topic(topic)
            names = set()
            for i in infos:
                ns = i.node_namespace.rstrip('/')
                names.add(f'{ns}/{i.node_name}')
            self._graph_cache[topic] = names
        return self._graph_cache[topic]

    def at_block(self, block_end_ns: int) -> None:
        """This node is now at the block ending ``block_end_ns`` [ns]."""
        if self.current_end_ns is not None and block_end_ns > self.current_end_ns:
            self._block_hint_ns = block_end_ns - self.current_end_ns
        self.current_end_ns = block_end_ns

    def missing_inputs(
        self,
        block_end_ns: int,
        block_ns: int,
        *,
        refresh: bool = False,
        first_block_end_ns: int | None = None,
    ) -> list[str]:
        """Upstream participants whose data for the block has not all arrived.

        The block ends at ``block_end_ns`` and lasts ``block_ns`` (for lagged inputs) [ns];
        ``refresh`` re-reads the ROS graph (who publishes what) instead of the cache; lagged
        inputs that refer to a block before the run's first (ending ``first_block_end_ns``)
        are complete by definition. Returns the ``'node:topic'`` entries still missing
        (empty when ready).
        """
        self._shortfall = {}
        return list(self._gaps(block_end_ns, block_ns, refresh, first_block_end_ns))

    def inputs_complete(self, block_end_ns: int, block_ns: int, first_block_end_ns=None) -> bool:
        """Whether :meth:`missing_inputs` (cached graph) is empty; stops at the first gap."""
        gaps = self._gaps(block_end_ns, block_ns, False, first_block_end_ns, {})
        return next(gaps, None) is None

    def _gaps(self, block_end_ns, block_ns, refresh, first_block_end_ns, shortfall=None):
        """The entries of :meth:`missing_inputs`, one at a time (shortfalls into ``shortfall``)."""
        shortfall = self._shortfall if shortfall is None else shortfall
        live = self._publishers_of(qos.TOPICS['block_done'], refresh)
        for topic, lag in self.inputs.items():
            required = block_end_ns - lag * block_ns
            if first_block_end_ns is not None and required < first_block_end_ns:
                continue
            expected = 0
            for pub in self._publishers_of(topic, refresh):
                if pub == self.name or pub not in live:
                    continue
                self.listen_to(pub)
                rec = self.upstream.get(pub)
                if rec is not None and rec.dropped:
                    continue
                # (not heard of yet: waited for; a time source's first report can come
                # after its first /clock)
                counts = rec.counts_at(required) if rec is not None else None
                if counts is None:
                    if rec is not None and rec.passed(required):
                        continue  # (a node that catches up: nothing to wait for)
                    yield f'{pub}:{topic}'
                    continue
                expected += counts.get(topic, 0)
            have = self._received[topic] + self._offset[topic]
            if have < expected:
                shortfall[topic] = expected - have
                yield f'*:{topic} ({have}/{expected})'

    def note_timeout(
        self, missing: list[str], drop_after_misses: int, dead: Iterable[str] = ()
    ) -> None:
        """Count a deadline miss against each named upstream node; drop chronic ones.

        A count shortfall that outlives the timeout is taken as messages
        published before this node subscribed (a late join, or a lost
        message): it is absorbed once so the following blocks are checked
        strictly again. Nodes in ``dead`` (:meth:`dead_among`) are dropped at once.
        """
        for topic, short in self._shortfall.items():
            self._offset[topic] += short
        self._shortfall = {}
        dead = set(dead)
        for entry in missing:
            node = entry.split(':', 1)[0]
            if node == '*':
                continue
            rec = self.upstream.setdefault(node, UpstreamRecord())
            rec.misses += 1
            if rec.misses >= drop_after_misses or node in dead:
                rec.dropped = True

    # -- downstream ----------------------------------------------------------
    def _message(self, block_end_ns: int, sequence: int) -> BlockDone:
        m = BlockDone(node=self.name, block_end_ns=int(block_end_ns), sequence=sequence)
        m.topics = list(self.outputs)
        m.published = [self._published[t] for t in self.outputs]
        if block_end_ns >= 0:
            m.header.stamp.sec = int(block_end_ns // 1_000_000_000)
            m.header.stamp.nanosec = int(block_end_ns % 1_000_000_000)
        return m

    def done(self, block_end_ns: int) -> None:
        """Report the block done (after all outputs of the block were published)."""
        self.sequence += 1
        self._stop_hello()
        self._done_pub.publish(self._message(block_end_ns, self.sequence))
        self._last_sent = time.monotonic()

    def beat(self) -> None:
        """While waiting: a hello once :data:`BEAT_S` has passed since the latest one or
        report, so that a node waiting for a dead one is not taken for dead itself."""
        now = time.monotonic()
        if now - self._last_sent >= BEAT_S:
            self._last_sent = now
            self._pub.publish(self._message(HELLO_BLOCK_NS, self.sequence))

    def start_hello(self, ready: Callable[[], bool] | None = None) -> None:
        """Announce this participant every 0.2 s (wall) until its first block."""

        def _hello() -> None:
            # Not before this node hears its upstream publishers' reports.
            upstream = self.listen_to_upstream()
            if (ready is None or ready()) and upstream:
                self._pub.publish(self._message(HELLO_BLOCK_NS, 0))

        self._hello_timer = self.node.create_timer(
            0.2, _hello, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _stop_hello(self) -> None:
        if self._hello_timer is not None:
            self._hello_timer.cancel()
            self.node.destroy_timer(self._hello_timer)
            self._hello_timer = None

    def inputs_have_publishers(self) -> bool:
        """True when every input topic has at least one publisher in the graph."""
        return all(self.node.count_publishers(t) > 0 for t in self.inputs)


class BlockGate:
    """Runs a participant's per-block work in order, once the block's inputs are complete.

    The node calls :meth:`submit` when the data that defines a block has
    arrived (e.g. a displacement block) and :meth:`poll` from every input
    callback (BlockDone included); a steady timer polls every
    :data:`POLL_PERIOD_S` too, for the timeouts. In sim time (``wait=True``) a
    block is processed when :meth:`BlockSync.missing_inputs` is empty, or
    after ``block_timeout_s`` of wall time (a deadline miss, counted); in wall
    time it is processed at once. After processing, the gate publishes the
    participant's BlockDone.

    Parameters
    ----------
    node : rclpy.node.Node
        The participant.
    sync : BlockSync
        Its protocol helper.
    process : callable
        ``process(start_ns, end_ns)``: the block's work, publishing outputs
        and counting them with ``sync.published``.
    settings : ParticipantSettings
        Whether to wait (sim time) and for how long.
    skip_stale : bool
        For the real-time software (the controllers): when more than
        :data:`MAX_DUE_BLOCKS` are due, the node was left behind (stopped, then
        dropped by the time source);
        it reports the stale blocks done without processing them and computes the
        newest, with every input received meanwhile, as a controller that lost
        time must. A simulator of the physical world (mount_sim) processes every
        block. In a running graph at most :data:`MAX_DUE_BLOCKS` are due at a time.
    """

    def __init__(
        self,
        node: Node,
        sync: BlockSync,
        *,
        process: Callable[[int, int], None],
        settings: ParticipantSettings,
        skip_stale: bool = False,
    ) -> None:
        self.node = node
        self.sync = sync
        self.process = process
        self.wait = settings.sync_blocks
        self.block_timeout_s = settings.block_timeout_s
        self.drop_after_misses = settings.drop_after_misses
        self._due: deque[tuple[int, int, float]] = deque()
        self.first_end_ns: int | None = None
        self.deadline_misses = 0
        self.last_missing: list[str] = []
        self.processed = 0
        self.skip_stale = skip_stale
        self.skipped = 0  # stale blocks reported done without processing
        self._resync = False  # blocks were skipped: inputs lost meanwhile are not waited for
        self._block_ns = 0  # length of the latest ordinary block [ns]
        sync.on_upstream_done = self.poll
        if not self.wait:
            sync.stop_listening()  # upstream reports are only for waiting
        self._timer = node.create_timer(
            POLL_PERIOD_S, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._started = time.monotonic()
        #: Also told what the node waits for (``diagnostics.DiagnosticsPublisher``), if set.
        self.diagnostics = None
        self._wait_timer = None
        if self.wait:
            self._wait_timer = node.create_timer(
                WAITING_LOG_S, self._say_waiting, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def _on_timer(self) -> None:
        self.sync.awake()
        self.poll()

    def waiting_for(self) -> str | None:
        """What the node has waited for at least :data:`WAITING_LOG_S`, or None."""
        now = time.monotonic()
        if not self.processed and not self._due:
            return (
                f'waiting for the sim-time source for {now - self._started:.0f} s: no block '
                'yet (start engine_sim or replay BAG, which take every running node of the '
                "block protocol by default, participants:=['auto']; -p sync_blocks:=false "
                'runs this node on wall time instead)'
            )
        if self._due and now - self._due[0][2] >= WAITING_LOG_S:
            start_ns, end_ns, since = self._due[0]
            missing = self.sync.missing_inputs(
                end_ns, end_ns - start_ns, first_block_end_ns=self.first_end_ns
            )
            silent = sorted({m.split(':', 1)[0] for m in missing} - {'*'})
            records = {n: self.sync.upstream.get(n) or UpstreamRecord() for n in silent}
            heard = ', '.join(
                f'{n} silent {r.silent_for(now):.1f} s' if r.heard >= 0 else f'{n} never heard'
                for n, r in records.items()
            )
            return (
                f'waiting {now - since:.0f} s for the inputs of the block ending '
                f'{end_ns * 1e-9:.3f} s: {", ".join(missing) or "(none missing)"} '
                f'{f"({heard}) " if heard else ""}'
                f'(goes on without them after block_timeout_s = {self.block_timeout_s:g} s)'
            )
        return None

    def _say_waiting(self) -> None:
        """Every WAITING_LOG_S while the node waits: what for, on its log and /diagnostics."""
        text = self.waiting_for()
        if text is None:
            return
        self.node.get_logger().info(text)
        if self.diagnostics is not None:
            from acm_graph import diagnostics

            self.diagnostics.publish(diagnostics.WARN, text, {'waiting': 'true'})

    def submit(self, start_ns: int, end_ns: int) -> None:
        """A block ``[start_ns, end_ns)`` is due."""
        if self.first_end_ns is None:
            self.first_end_ns = end_ns
        length = end_ns - start_ns
        if self.skip_stale and self._block_ns and length > 2 * self._block_ns:
            # Ticks were lost: this node was stopped long enough for its /clock history
            # to overflow, and takes part again with the newest block (see skip_stale).
            self.skipped += 1
            self._resync = True
        elif length > 0:
            self._block_ns = length
        self._due.append((start_ns, end_ns, time.monotonic()))
        self.poll()

    def poll(self) -> None:
        """Process every due block whose inputs are complete (or whose wait timed out)."""
        while self.skip_stale and self.wait and len(self._due) > MAX_DUE_BLOCKS:
            _, end_ns, _ = self._due.popleft()
            self.skipped += 1
            self._resync = True
            self.sync.done(end_ns)
        while self._due:
            start_ns, end_ns, since = self._due[0]
            self.sync.at_block(end_ns)
            if self.wait:
                # (most calls come while inputs are still arriving: the first gap says so)
                waited_s = time.monotonic() - since
                if self.sync.inputs_complete(end_ns, end_ns - start_ns, self.first_end_ns):
                    missing = []
                elif waited_s <= 0.05 and waited_s < self.block_timeout_s and not self._resync:
                    self.sync.beat()
                    return
                else:  # (the whole list, the ROS graph read afresh after 50 ms)
                    missing = self.sync.missing_inputs(
                        end_ns,
                        end_ns - start_ns,
                        refresh=waited_s > 0.05,
                        first_block_end_ns=self.first_end_ns,
                    )
                if missing and self._resync and all(m.startswith('*:') for m in missing):
                    # Every upstream block is reported; what is short was published while
                    # this node was stopped and is gone from the DDS history: absorbed.
                    self.sync.note_timeout([], self.drop_after_misses)
                    missing = []
                if missing:
                    upstream = {m.split(':', 1)[0] for m in missing} - {'*'}
                    dead = self.sync.dead_among(upstream, since, SILENT_S)
                    if not dead and time.monotonic() - since < self.block_timeout_s:
                        self.sync.beat()
                        return
                    self.deadline_misses += 1
                    self.last_missing = missing
                    self.sync.note_timeout(missing, self.drop_after_misses, dead)
                    why = (
                        f'{", ".join(sorted(dead))} silent for {SILENT_S:g} s: taken for dead'
                        if dead
                        else f'after block_timeout_s = {self.block_timeout_s:g} s'
                    )
                    self.node.get_logger().warn(
                        f'block ending {end_ns * 1e-9:.3f} s: going on without '
                        f'{", ".join(missing)}, {why}',
                        throttle_duration_sec=2.0,
                    )
            self._due.popleft()
            self._resync = False
            self.process(start_ns, end_ns)
            self.processed += 1
            self.sync.done(end_ns)


def tick(owner, t_ns: int) -> None:
    """Turn a ``/clock`` tick into a due block of ``owner.gate`` (``owner._last_tick`` kept).

    The tick is the end of a block that starts at the previous tick. The time
    source's start tick (t = 0, before the first block) only sets the start;
    a participant that missed it takes its first tick as a zero-length block
    ``[t, t)``, which is all a lag-0 participant needs.
    """
    last = owner._last_tick
    if last is None:
        if t_ns > 0:
            owner.gate.submit(t_ns, t_ns)
        owner._last_tick = t_ns
    elif t_ns > last:
        owner.gate.submit(last, t_ns)
        owner._last_tick = t_ns
