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

The rules themselves live in :mod:`acm_graph.block_ledger`, without ROS and with the
clock passed in (its unit tests drive each one with a fake clock); :class:`BlockSync`
and :class:`BlockGate` here, and :mod:`acm_graph.time_source`, are the rclpy adapters
that feed the ledger what arrives and carry out what it decides.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from acm_graph import qos
from acm_graph.block_ledger import (
    BEAT_S,
    HELLO_BLOCK_NS,
    MAX_DUE_BLOCKS,
    SILENT_S,
    STALLED_S,
    GateLedger,
    Ledger,
    UpstreamRecord,
)
from acm_model.settings import setting
from acm_msgs.msg import BlockDone

__all__ = [
    'AUTO',
    'BEAT_S',
    'HELLO_BLOCK_NS',
    'MAX_DUE_BLOCKS',
    'SILENT_S',
    'STALLED_S',
    'BlockGate',
    'BlockSync',
    'ParticipantSettings',
    'UpstreamRecord',
    'is_read',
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

GRAPH_REFRESH_S = 0.1
"""A waiting node reads the ROS graph (who publishes what) afresh at most this often [s]:
each look costs about a millisecond, and a node with a backlog polls at every message."""

GRAPH_CACHE_S = 1.0
"""... and at least this often [s]."""

#: Period of the BlockGate's steady poll timer [s]. The input callbacks
#: (BlockDone included) are what complete a block; the timer only notices
#: timeouts and upstream nodes that left the graph, so every poll starts its
#: period again: it fires only after this long without one (a waiting node), not
#: in a running graph, where it cost each node 0.75-0.85 executor turns a block.
#: (At 2 ms it woke every node 500 times a second.)
POLL_PERIOD_S = 0.02


class BlockSync:
    """Participant side of the protocol: the rclpy adapter of a ledger
    (:class:`~acm_graph.block_ledger.Ledger`).

    It counts what the node publishes and receives, subscribes to the reports of the
    participants upstream of it, feeds every report and hello to the ledger with the
    monotonic time, reads the ROS graph for the ledger (who publishes which topic, cached
    for :data:`GRAPH_REFRESH_S` to :data:`GRAPH_CACHE_S`) and publishes the node's own
    reports and hellos. The rules are the ledger's.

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
        self._full: dict[str, str] = {}
        # Topics by their full names (the node's namespace applied): the reports carry them,
        # and the ledger matches them against the graph and the upstream's reports.
        self.outputs = tuple(self.topic(t) for t in outputs)
        self.inputs = {self.topic(t): lag for t, lag in inputs.items()}
        self.ledger = Ledger(
            self.name, outputs=self.outputs, inputs=self.inputs, now=time.monotonic()
        )
        # Hellos (the start-up's, and the beats of a waiting node) on the shared topic; the
        # block reports on this node's own topic, for those that need them (listen_to).
        self._pub = node.create_publisher(BlockDone, qos.TOPICS['block_done'], qos.SYNC)
        self._done_pub = node.create_publisher(BlockDone, qos.done_topic(self.name), qos.SYNC_DONE)
        self._done_subs: dict[str, object] = {}
        self._listening = True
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

    # -- the ledger's state, as the nodes and tools read it -------------------
    @property
    def upstream(self) -> dict[str, UpstreamRecord]:
        return self.ledger.upstream

    @property
    def sequence(self) -> int:
        return self.ledger.sequence

    @property
    def current_end_ns(self) -> int | None:
        return self.ledger.current_end_ns

    @property
    def rejoin_slack_blocks(self) -> int:
        return self.ledger.rejoin_slack_blocks

    @rejoin_slack_blocks.setter
    def rejoin_slack_blocks(self, value: int) -> None:
        self.ledger.rejoin_slack_blocks = value

    # -- counting ------------------------------------------------------------
    def topic(self, name: str) -> str:
        """The full name of topic ``name`` for this node (its namespace applied)."""
        full = self._full.get(name)
        if full is None:
            full = self._full[name] = self.node.resolve_topic_name(name)
        return full

    def published(self, topic: str, n: int = 1) -> None:
        """Count ``n`` messages published on output ``topic``."""
        self.ledger.published(self.topic(topic), n)

    def received(self, topic: str) -> None:
        """Count one message received on input ``topic``."""
        self.ledger.received(self.topic(topic))

    # -- time ----------------------------------------------------------------
    def awake(self, *, catch_up: bool = True) -> float:
        """This node's poll timer (or the time source's loop) runs; the monotonic time [s]
        (:meth:`Ledger.awake <acm_graph.block_ledger.Ledger.awake>`)."""
        now = time.monotonic()
        self.ledger.awake(now, catch_up=catch_up)
        return now

    def dead_among(self, nodes: Iterable[str], waiting_since: float, silent_s: float) -> set[str]:
        """Those of ``nodes`` taken for dead now (:meth:`Ledger.dead_among
        <acm_graph.block_ledger.Ledger.dead_among>`)."""
        return self.ledger.dead_among(nodes, waiting_since, silent_s, time.monotonic())

    def at_block(self, block_end_ns: int) -> None:
        """This node is now at the block ending ``block_end_ns`` [ns]."""
        self.ledger.at_block(block_end_ns)

    # -- upstream ------------------------------------------------------------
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
        for topic in self.inputs:
            for pub in self._participants_publishing(topic, True):
                sub = self._done_subs.get(pub)
                ready = ready and sub is not None and sub.get_publisher_count() > 0
        self._graph_time = -1.0  # (the first block reads the graph afresh)
        return ready

    def _on_done(self, msg: BlockDone) -> None:
        heard = self.ledger.hear(
            msg.node, msg.block_end_ns, msg.topics, msg.published, time.monotonic()
        )
        if heard and self.on_upstream_done is not None:
            self.on_upstream_done()

    def _publishers_of(self, topic: str, refresh: bool) -> set[str]:
        now = time.monotonic()
        age = now - self._graph_time
        if (refresh and age > GRAPH_REFRESH_S) or age > GRAPH_CACHE_S:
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

    def _participants_publishing(self, topic: str, refresh: bool) -> list[str]:
        """The ledger's ``publishers``: the protocol's participants (they publish on
        ``/sim/block_done``) that publish ``topic``, each listened to; a publisher outside
        the protocol (a vehicle gateway, a tool) is not waited for."""
        live = self._publishers_of(qos.TOPICS['block_done'], refresh)
        out = []
        for pub in self._publishers_of(topic, refresh):
            if pub == self.name or pub not in live:
                continue
            self.listen_to(pub)
            out.append(pub)
        return out

    def missing_inputs(
        self,
        block_end_ns: int,
        block_ns: int,
        *,
        refresh: bool = False,
        first_block_end_ns: int | None = None,
    ) -> list[str]:
        """Upstream participants whose data for the block has not all arrived
        (:meth:`Ledger.missing <acm_graph.block_ledger.Ledger.missing>`)."""
        return self.ledger.missing(
            block_end_ns,
            block_ns,
            self._participants_publishing,
            refresh=refresh,
            first_block_end_ns=first_block_end_ns,
        )

    def inputs_complete(self, block_end_ns: int, block_ns: int, first_block_end_ns=None) -> bool:
        """Whether :meth:`missing_inputs` (cached graph) is empty; stops at the first gap."""
        return self.ledger.complete(
            block_end_ns,
            block_ns,
            self._participants_publishing,
            first_block_end_ns=first_block_end_ns,
        )

    def note_timeout(
        self, missing: list[str], drop_after_misses: int, dead: Iterable[str] = ()
    ) -> None:
        """Count a deadline miss against each named upstream node; drop chronic ones
        (:meth:`Ledger.note_timeout <acm_graph.block_ledger.Ledger.note_timeout>`)."""
        self.ledger.note_timeout(missing, drop_after_misses, dead)

    # -- downstream ----------------------------------------------------------
    def _message(self, block_end_ns: int, sequence: int, counts: list[int]) -> BlockDone:
        m = BlockDone(node=self.name, block_end_ns=int(block_end_ns), sequence=sequence)
        m.topics = list(self.outputs)
        m.published = counts
        if block_end_ns >= 0:
            m.header.stamp.sec = int(block_end_ns // 1_000_000_000)
            m.header.stamp.nanosec = int(block_end_ns % 1_000_000_000)
        return m

    def done(self, block_end_ns: int) -> None:
        """Report the block done (after all outputs of the block were published)."""
        sequence, counts = self.ledger.report(time.monotonic())
        self._stop_hello()
        self._done_pub.publish(self._message(block_end_ns, sequence, counts))

    def beat(self) -> None:
        """While waiting: a hello once :data:`BEAT_S` has passed since the latest one or
        report, so that a node waiting for a dead one is not taken for dead itself."""
        if self.ledger.beat_due(time.monotonic()):
            msg = self._message(HELLO_BLOCK_NS, self.ledger.sequence, self.ledger.counts())
            self._pub.publish(msg)

    def start_hello(self, ready: Callable[[], bool] | None = None) -> None:
        """Announce this participant every 0.2 s (wall) until its first block."""

        def _hello() -> None:
            # Not before this node hears its upstream publishers' reports.
            upstream = self.listen_to_upstream()
            if (ready is None or ready()) and upstream:
                self._pub.publish(self._message(HELLO_BLOCK_NS, 0, self.ledger.counts()))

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

    The rclpy adapter of a :class:`~acm_graph.block_ledger.GateLedger`: the node calls
    :meth:`submit` when the data that defines a block has arrived (e.g. a displacement
    block) and :meth:`poll` from every input callback (BlockDone included); a steady
    timer polls every :data:`POLL_PERIOD_S` too, for the timeouts and the silences. The
    gate carries out what the ledger decides (wait with a beat, process the block, skip a
    stale one) and publishes the participant's BlockDone after each block.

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
        self.ledger = GateLedger(
            sync.ledger,
            wait=settings.sync_blocks,
            block_timeout_s=settings.block_timeout_s,
            drop_after_misses=settings.drop_after_misses,
            skip_stale=skip_stale,
        )
        self.wait = settings.sync_blocks
        self.block_timeout_s = settings.block_timeout_s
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

    # -- the ledger's counters, as the nodes report them ----------------------
    @property
    def deadline_misses(self) -> int:
        return self.ledger.deadline_misses

    @property
    def last_missing(self) -> list[str]:
        return self.ledger.last_missing

    @property
    def processed(self) -> int:
        return self.ledger.processed

    @property
    def skipped(self) -> int:
        return self.ledger.skipped

    @property
    def first_end_ns(self) -> int | None:
        return self.ledger.first_end_ns

    def _on_timer(self) -> None:
        self.poll()

    def waiting_for(self) -> str | None:
        """What the node has waited for at least :data:`WAITING_LOG_S`, or None."""
        now = time.monotonic()
        due = self.ledger.due
        if not self.processed and not due:
            return (
                f'waiting for the sim-time source for {now - self._started:.0f} s: no block '
                'yet (start engine_sim or replay BAG, which take every running node of the '
                "block protocol by default, participants:=['auto']; -p sync_blocks:=false "
                'runs this node on wall time instead)'
            )
        if due and now - due[0][2] >= WAITING_LOG_S:
            start_ns, end_ns, since = due[0]
            missing = self.sync.missing_inputs(
                end_ns, end_ns - start_ns, first_block_end_ns=self.first_end_ns
            )
            silent = sorted({m.split(':', 1)[0] for m in missing} - {'*'})
            led = self.sync.ledger
            heard = ', '.join(
                f'{n} silent {led.silent_for(n, now):.1f} s'
                if n in led.upstream and led.upstream[n].heard >= 0
                else f'{n} never heard'
                for n in silent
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
        self.ledger.submit(start_ns, end_ns, time.monotonic())
        self.poll()

    def poll(self) -> None:
        """Process every due block whose inputs are complete (or whose wait timed out)."""
        # (any callback that polls says the node runs: under a heavy load its poll timer
        # alone came late by 0.25 s and more while messages were taken, and the time
        # counted as away hid a dead peer's silence for seconds)
        self.sync.awake()
        self._timer.reset()  # the timer is for a node that nobody's messages wake
        while True:
            step = self.ledger.step(time.monotonic(), self.sync._participants_publishing)
            if step.kind == 'idle':
                return
            if step.kind == 'wait':
                self.sync.beat()
                return
            if step.kind == 'process':
                if step.missing:
                    why = (
                        f'{", ".join(step.dead)} silent for {SILENT_S:g} s: taken for dead'
                        if step.dead
                        else f'after block_timeout_s = {self.block_timeout_s:g} s'
                    )
                    self.node.get_logger().warn(
                        f'block ending {step.end_ns * 1e-9:.3f} s: going on without '
                        f'{", ".join(step.missing)}, {why}',
                        throttle_duration_sec=2.0,
                    )
                self.process(step.start_ns, step.end_ns)
            self.sync.done(step.end_ns)


def is_read(publisher) -> bool:
    """Whether any reader is matched to ``publisher`` now.

    A participant builds and publishes an instrument output (mount_sim's ``lab/*``, the
    estimator's ``engine/crank_state``) only while somebody reads it: a recorder, a view,
    a load-cell controller. Nothing in the graph waits for these topics by default, and
    unread they cost a build and a publish a block each (4 of the 17 publishes a block of
    the four-node graph). The counts in the block reports are of what was published, so a
    reader that joins later waits for nothing that was never sent.
    """
    return publisher.get_subscription_count() > 0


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
