"""The rules of the sim-time block protocol, without ROS: what a node knows and decides.

:mod:`acm_graph.sim_sync` (a participant's ``BlockSync`` and ``BlockGate``) and
:mod:`acm_graph.time_source` are thin rclpy adapters around the three classes here: they
feed them what arrives (reports, hellos, input messages, ``/clock`` ticks), the wall
clock (every method that needs the time takes ``now``, monotonic seconds) and the ROS
graph (who publishes which topic), and carry out what they decide (process a block,
report it, say hello, log). Nothing here reads a clock or imports rclpy, so every rule is
driven by the unit tests with a fake clock and scripted deliveries.

The rules (docs/design.md, "Sim time: the block protocol", says the same with a sequence
diagram):

* **Records.** Each participant's reports (block end, cumulative messages published per
  output topic) are kept per upstream node, sorted by block end whatever order they came
  in; a hello or beat (``block_end_ns = -1``) only says the node is alive.
* **Completeness.** A block's inputs are complete when, for each input topic, every live
  upstream participant that publishes it has reported the required block (the block
  itself, or ``lag`` blocks before) and as many messages as it says it published on the
  topic have arrived. A node that reported a later block and not this one (its report
  was lost, or it skipped the block) is not waited for. A dropped node is not waited for.
* **Silence.** A node that waits for its inputs beats (a hello) every :data:`BEAT_S`, so a
  node waited for that has sent nothing for :data:`SILENT_S` of this node's own awake
  time is dead or stopped. A count shortfall whose publishers have all been silent that
  long is a lost message (a sample not yet delivered dies with a writer killed after
  its report), absorbed without a miss; nobody is taken for dead for it (an idle publisher,
  nothing due, is silent too).
  Time this node itself was away (stopped, starved: its own loop late by
  :data:`STALLED_S` or more) does not count as anybody's silence, and after a stop of
  :data:`SILENT_S` or more a node not heard of since, that was heard shortly before the
  stop, is given as long again to be heard (its queued messages are read first); one
  already silent when the stop began is not. Every poll of a gate, not only its timer,
  says the node runs.
* **Timeouts.** A block whose inputs are still incomplete after ``block_timeout_s`` of
  this node's awake time is computed without them (a deadline miss, counted); time the
  node was away is no wait.
* **Drops and rejoins.** A participant's gate drops a dead upstream node at once, and one
  that made it wait out the timeout ``drop_after_misses`` times in a row; a dropped node
  takes part again with its first report of a block that is recent enough (the node's
  current block, less ``rejoin_slack_blocks``). The time source drops only the dead: a
  participant it hears is alive and waits in turn for somebody else, so it is waited
  for (up to the timeout per block) and never dropped. It takes a dropped node back
  with its first report of a block after the one it was dropped at, up to
  :data:`MAX_DUE_BLOCKS` behind: waited for again, the node sets the graph's pace and
  catches up. Left to itself, a resumed node slower than the graph that no longer waits
  for it (a loaded machine) can stay behind for good: a controller resumed after a 4 s
  stop had no current at the coils at the end of a 20 s run.
* **Behind the graph.** A node whose upstream has reported a block more than
  :data:`MAX_DUE_BLOCKS` past the one it computes was left behind (it was stopped and
  dropped): what it is short of was published while it was away and has left the DDS
  history, and is not waited for.
* **Lead blocks.** At most :data:`MAX_DUE_BLOCKS` blocks are due at a participant in a
  running graph; a real-time node (``skip_stale``) with more reports the stale ones done
  without computing them and computes the newest.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field

__all__ = [
    'BEAT_S',
    'HELLO_BLOCK_NS',
    'MAX_DUE_BLOCKS',
    'SILENT_S',
    'SOURCE_SILENT_S',
    'STALLED_S',
    'GateLedger',
    'Ledger',
    'SourceLedger',
    'Step',
    'UpstreamRecord',
]

HELLO_BLOCK_NS = -1
"""``block_end_ns`` of a hello or a beat (no block)."""

BEAT_S = 0.1
"""A participant that waits for its inputs says it is alive this often [s] (a hello on
``/sim/block_done``): silence then means a node is dead or stopped, not one that waits in
turn for a dead one."""

SILENT_S = 1.5
"""A node waited for that has sent nothing for this long is taken for dead [s] (fifteen
beats; a computation of a block takes a few ms). Longer than the middleware's own freeze
when a peer dies: when a process of the graph is killed, Fast DDS holds its partners'
loops for about a second (0.9-1.0 s measured in mount_sim, the controller and a probe
after a SIGKILL of the estimator), unevenly, so that with 0.5 s a node that runs late came
back to find a live peer still frozen and took it for dead."""

SOURCE_SILENT_S = 1.75
"""... by the time source [s]: later than by the participants' gates, which by then have
dropped the dead one and answered, so that only the dead one is still waited for."""

STALLED_S = 0.25
"""A node whose own loop (poll timer) did not run for this long was stopped or starved
itself [s]: the time it was away is nobody's silence."""

MAX_DUE_BLOCKS = 2
"""Blocks that may be due at a participant in a running graph: the time source publishes
block k+1 once every participant has answered block k-1 (engine_sim's ``lead_blocks``),
so a node still at block k can have k+1 due too. More than that: it was left behind."""

REPORTS_KEPT = 64
"""Reports kept per upstream node (the latest by block end)."""

CATCH_UP_MAX_S = 10.0
"""The longest a node back from a stop waits to hear a node before it may take it for
dead [s] (as long as it was away, up to this)."""


@dataclass
class UpstreamRecord:
    """What one participant has reported: recent block ends with their counts."""

    done: list = field(default_factory=list)  # (block_end_ns, counts), sorted by block end
    topics: tuple[str, ...] = ()
    misses: int = 0
    dropped: bool = False
    dropped_at_ns: int | None = None  # the block end it was dropped at (the time source's)
    heard: float = -1.0  # monotonic time of its latest BlockDone or hello [s]

    def add(self, block_end_ns: int, counts: dict[str, int]) -> None:
        """Keep one report, in block order (a late one goes in its place, a copy is one)."""
        i = len(self.done)
        while i > 0 and self.done[i - 1][0] > block_end_ns:
            i -= 1
        if i > 0 and self.done[i - 1][0] == block_end_ns:
            self.done[i - 1] = (block_end_ns, counts)
        else:
            self.done.insert(i, (block_end_ns, counts))
        del self.done[:-REPORTS_KEPT]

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
        """Whether it reported a later block and not this one: that one never comes (it
        skipped the block, its report was lost, or it is older than the reports kept)."""
        last = self.last_end()
        return last is not None and last > block_end_ns and self.counts_at(block_end_ns) is None


#: ``publishers(topic, refresh)``: the live participants publishing ``topic`` (the
#: adapter reads the ROS graph; ``refresh`` asks for a fresh look rather than a cache).
Publishers = Callable[[str, bool], Iterable[str]]


class Ledger:
    """One node's view of the protocol: its counts, its upstream records, its silences.

    Parameters
    ----------
    name : str
        The node's full name (its own reports are not recorded).
    outputs : iterable of str
        Output topics whose published messages it counts.
    inputs : mapping of str to int
        Input topics and their lag in blocks (0 or 1); kept by reference (a node may
        change a lag while it runs).
    now : float
        The monotonic time at creation [s].
    """

    def __init__(
        self, name: str, *, outputs: Iterable[str], inputs: dict[str, int], now: float
    ) -> None:
        self.name = name
        self.outputs = tuple(outputs)
        self.inputs = inputs
        self.published_counts = dict.fromkeys(self.outputs, 0)
        self.received_counts = dict.fromkeys(self.inputs, 0)
        # Messages this node can never receive (published before it subscribed, or while
        # it was away): learnt from a shortfall that outlived a wait, see note_timeout.
        self.offset = dict.fromkeys(self.inputs, 0)
        self.shortfall: dict[str, int] = {}
        self.upstream: dict[str, UpstreamRecord] = {}
        self.sequence = 0
        self.current_end_ns: int | None = None
        self.block_hint_ns = 0
        #: How many blocks behind this node's current one a dropped node may report and
        #: take part again: 1 for participants (a lagged input is a block behind), 0 for
        #: the time source (a late report of the dropped block itself proves nothing).
        self.rejoin_slack_blocks = 1
        #: The time source's: a dropped node that reports a block after the one it was
        #: dropped at, at most this many blocks behind, takes part again (None: no such
        #: rule). Waited for again, it sets the graph's pace and catches up; see
        #: SourceLedger.
        self.rejoin_after_drop_blocks: int | None = None
        self.last_sent = -1.0  # this node's latest report or beat [s]
        self.last_awake = now  # this node's loop ran last [s]
        self.resumed_at = now  # ... and came back from time away [s]
        self.catches_up = True  # (the time source does not: it has only the reports)
        self._away: list[tuple[float, float]] = []  # (from, to): this node did not run

    # -- counting ------------------------------------------------------------
    def published(self, topic: str, n: int = 1) -> None:
        self.published_counts[topic] += n

    def received(self, topic: str) -> None:
        self.received_counts[topic] = self.received_counts.get(topic, 0) + 1

    def have(self, topic: str) -> int:
        """Messages of input ``topic`` received or known lost."""
        return self.received_counts.get(topic, 0) + self.offset.get(topic, 0)

    # -- what arrives --------------------------------------------------------
    def hear(
        self,
        node: str,
        block_end_ns: int,
        topics: Iterable[str],
        published: Iterable[int],
        now: float,
    ) -> bool:
        """One report (or hello, ``block_end_ns`` :data:`HELLO_BLOCK_NS`) of ``node``.

        False if it is this node's own."""
        if node == self.name:
            return False
        rec = self.upstream.setdefault(node, UpstreamRecord())
        rec.heard = now
        rec.topics = tuple(topics)
        if block_end_ns != HELLO_BLOCK_NS:
            rec.add(block_end_ns, dict(zip(rec.topics, published, strict=False)))
            rec.misses = 0
            here = self.current_end_ns
            slack = self.rejoin_slack_blocks * self.block_hint_ns
            after = self.rejoin_after_drop_blocks
            if here is None or block_end_ns >= here - slack:
                rec.dropped = False  # (a node still catching up stays dropped)
            elif (
                rec.dropped
                and after is not None
                and rec.dropped_at_ns is not None
                and block_end_ns > rec.dropped_at_ns
                and block_end_ns >= here - after * self.block_hint_ns
            ):
                rec.dropped = False  # (back and following: it sets the pace again)
        return True

    def at_block(self, block_end_ns: int) -> None:
        """This node is now at the block ending ``block_end_ns`` [ns]."""
        if self.current_end_ns is not None and block_end_ns > self.current_end_ns:
            self.block_hint_ns = block_end_ns - self.current_end_ns
        self.current_end_ns = block_end_ns

    # -- this node's own time ------------------------------------------------
    def awake(self, now: float, *, catch_up: bool = True) -> None:
        """This node's loop runs at ``now`` [s] (its poll timer, the time source's wait).

        A gap of :data:`STALLED_S` or more since the last call was time away: nobody's
        silence. After a gap of :data:`SILENT_S` or more (a stop), a node not heard of
        since is given as long again (up to :data:`CATCH_UP_MAX_S`) to be heard, since its
        queued messages are read first (not with ``catch_up`` false: the time source,
        which has only the reports to read).
        """
        away = now - self.last_awake
        self.catches_up = catch_up
        if away >= STALLED_S:
            self._away.append((self.last_awake, now))
            del self._away[:-32]
            self.resumed_at = now
        self.last_awake = now

    def _away_after(self, t: float) -> float:
        """Time this node was away after ``t`` [s]."""
        return sum(b - max(a, t) for a, b in self._away if b > t)

    def awake_since(self, t: float, now: float) -> float:
        """Time this node ran from ``t`` to ``now``, its time away left out [s]."""
        return (now - t) - self._away_after(t)

    def silent_for(self, node: str, now: float) -> float:
        """How long ``node`` has sent nothing, this node's time away left out [s]."""
        rec = self.upstream.get(node)
        if rec is None or rec.heard < 0.0:
            return float('inf')
        return self.awake_since(rec.heard, now)

    def dead_among(
        self, nodes: Iterable[str], waiting_since: float, silent_s: float, now: float
    ) -> set[str]:
        """Those of ``nodes`` taken for dead: silent for ``silent_s`` of a wait as long."""
        if now - self.last_awake >= STALLED_S:
            return set()  # (this node's own loop is late: it cannot tell yet)
        if self.awake_since(waiting_since, now) <= silent_s:
            return set()
        out = set()
        for n in nodes:
            rec = self.upstream.get(n)
            heard = rec.heard if rec is not None else -1.0
            if self.catches_up and self._catching_up(heard, silent_s, now):
                continue
            if self.silent_for(n, now) > silent_s:
                out.add(n)
        return out

    def _catching_up(self, heard: float, silent_s: float, now: float) -> bool:
        """Whether a peer last heard at ``heard`` is still given time to be heard: this
        node stopped (for SILENT_S or more) within ``silent_s`` of its last message, and
        since its return less time has passed than the stop lasted (up to
        :data:`CATCH_UP_MAX_S`). Only the first stop after the message counts: later
        stalls and stops do not prolong it."""
        first = next(((a, b) for a, b in self._away if b > heard), None)
        if first is None or first[0] - heard >= silent_s:
            return False
        stop = first[1] - first[0]
        return stop >= SILENT_S and now < first[1] + min(stop, CATCH_UP_MAX_S)

    # -- inputs ----------------------------------------------------------------
    def gaps(
        self,
        block_end_ns: int,
        block_ns: int,
        publishers: Publishers,
        *,
        refresh: bool = False,
        first_block_end_ns: int | None = None,
        shortfall: dict[str, int] | None = None,
    ) -> Iterator[str]:
        """What the block's inputs lack, one ``'node:topic'`` or ``'*:topic (n/m)'`` at a
        time (count shortfalls also into ``shortfall``). Lagged inputs that refer to a
        block before the run's first (ending ``first_block_end_ns``) are complete."""
        shortfall = self.shortfall if shortfall is None else shortfall
        for topic, lag in self.inputs.items():
            required = block_end_ns - lag * block_ns
            if first_block_end_ns is not None and required < first_block_end_ns:
                continue
            expected = 0
            for pub in publishers(topic, refresh):
                if pub == self.name:
                    continue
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
            have = self.have(topic)
            if have < expected:
                shortfall[topic] = expected - have
                yield f'*:{topic} ({have}/{expected})'

    def missing(self, block_end_ns: int, block_ns: int, publishers: Publishers, **kw) -> list:
        """Every entry of :meth:`gaps` (the shortfalls kept for :meth:`note_timeout`)."""
        self.shortfall = {}
        return list(self.gaps(block_end_ns, block_ns, publishers, **kw))

    def complete(self, block_end_ns: int, block_ns: int, publishers: Publishers, **kw) -> bool:
        """Whether nothing is missing; stops at the first gap."""
        return (
            next(self.gaps(block_end_ns, block_ns, publishers, shortfall={}, **kw), None) is None
        )

    def behind(self, block_end_ns: int, block_ns: int) -> bool:
        """Whether an upstream node reported a block more than :data:`MAX_DUE_BLOCKS`
        after this one: this node was left behind the graph."""
        if block_ns <= 0:
            return False
        limit = block_end_ns + MAX_DUE_BLOCKS * block_ns
        return any(
            (last := rec.last_end()) is not None and last > limit
            for rec in self.upstream.values()
            if not rec.dropped
        )

    def note_timeout(
        self, missing: Iterable[str], drop_after_misses: int, dead: Iterable[str] = ()
    ) -> None:
        """Count a miss against each named upstream node; drop the chronic and the dead.

        A count shortfall that outlived the wait is taken as messages this node can
        never receive (published before it subscribed, or while it was away): absorbed
        once, so the following blocks are checked strictly again.
        """
        for topic, short in self.shortfall.items():
            self.offset[topic] = self.offset.get(topic, 0) + short
        self.shortfall = {}
        dead = set(dead)
        for entry in missing:
            node = entry.split(':', 1)[0]
            if node == '*':
                continue
            rec = self.upstream.setdefault(node, UpstreamRecord())
            rec.misses += 1
            if rec.misses >= drop_after_misses or node in dead:
                rec.dropped = True

    # -- what goes out -------------------------------------------------------
    def report(self, now: float) -> tuple[int, list[int]]:
        """This node reports a block: its sequence number and the counts per output."""
        self.sequence += 1
        self.last_sent = now
        return self.sequence, [self.published_counts[t] for t in self.outputs]

    def counts(self) -> list[int]:
        return [self.published_counts[t] for t in self.outputs]

    def beat_due(self, now: float) -> bool:
        """While waiting: whether to beat now (:data:`BEAT_S` since the latest report or
        beat); if so it counts as sent."""
        if now - self.last_sent >= BEAT_S:
            self.last_sent = now
            return True
        return False


@dataclass(frozen=True)
class Step:
    """What a gate does next: ``kind`` is ``'wait'`` (beat and wait), ``'idle'`` (nothing
    due), ``'skip'`` (report the stale block done without computing it) or ``'process'``
    (compute the block, then report it; ``missing`` non-empty: it goes on without them,
    ``dead`` the nodes taken for dead, else after the timeout)."""

    kind: str
    start_ns: int = 0
    end_ns: int = 0
    missing: tuple[str, ...] = ()
    dead: tuple[str, ...] = ()


class GateLedger:
    """A participant's due blocks, in order, and when each may be computed.

    Parameters
    ----------
    ledger : Ledger
        The node's ledger.
    wait : bool
        Sim time (wait for the inputs); False: wall time, every block at once.
    block_timeout_s : float
        The longest wait for a block's inputs [s].
    drop_after_misses : int
        Timeouts in a row after which an upstream node is not waited for.
    skip_stale : bool
        A real-time node: with more than :data:`MAX_DUE_BLOCKS` due it reports the stale
        ones done without computing them, and a block longer than two (ticks were lost
        while it was stopped) is counted as skipped.
    """

    QUICK_S = 0.05
    """Within this much of a block's arrival a gate only looks for the first gap (most
    checks come while the block's messages are still arriving) [s]."""

    def __init__(
        self,
        ledger: Ledger,
        *,
        wait: bool,
        block_timeout_s: float,
        drop_after_misses: int,
        skip_stale: bool = False,
    ) -> None:
        self.ledger = ledger
        self.wait = wait
        self.block_timeout_s = block_timeout_s
        self.drop_after_misses = drop_after_misses
        self.skip_stale = skip_stale
        self.due: list[tuple[int, int, float]] = []  # (start_ns, end_ns, arrived [s])
        self.first_end_ns: int | None = None
        self.deadline_misses = 0
        self.last_missing: list[str] = []
        self.processed = 0
        self.skipped = 0
        self.resync = False  # blocks were skipped: inputs lost meanwhile are not waited for
        self.block_ns = 0  # length of the latest ordinary block [ns]

    def submit(self, start_ns: int, end_ns: int, now: float) -> None:
        """A block ``[start_ns, end_ns)`` is due."""
        if self.first_end_ns is None:
            self.first_end_ns = end_ns
        length = end_ns - start_ns
        if self.skip_stale and self.block_ns and length > 2 * self.block_ns:
            # Ticks were lost: this node was stopped long enough for its /clock history
            # to overflow, and takes part again with the newest block.
            self.skipped += 1
            self.resync = True
        elif length > 0:
            self.block_ns = length
        self.due.append((start_ns, end_ns, now))

    def step(self, now: float, publishers: Publishers) -> Step:
        """The next thing to do; the caller carries it out and asks again (after a
        ``'process'`` or ``'skip'``, with :meth:`done`)."""
        if not self.due:
            return Step('idle')
        if self.skip_stale and self.wait and len(self.due) > MAX_DUE_BLOCKS:
            start_ns, end_ns, _ = self.due.pop(0)
            self.skipped += 1
            self.resync = True
            return Step('skip', start_ns, end_ns)
        start_ns, end_ns, since = self.due[0]
        led = self.ledger
        led.at_block(end_ns)
        if not self.wait:
            return self._take(Step('process', start_ns, end_ns))
        block_ns = end_ns - start_ns or self.block_ns
        kw = {'first_block_end_ns': self.first_end_ns}
        waited = led.awake_since(since, now)  # (time this node was away is no wait)
        if led.complete(end_ns, block_ns, publishers, **kw):
            return self._take(Step('process', start_ns, end_ns))
        quick = waited <= self.QUICK_S and waited < self.block_timeout_s
        if quick and not self.resync:
            return Step('wait', start_ns, end_ns)
        # (the whole list, the ROS graph read afresh after QUICK_S)
        missing = led.missing(end_ns, block_ns, publishers, refresh=not quick, **kw)
        counts_only = all(m.startswith('*:') for m in missing)
        if missing and counts_only and (self.resync or led.behind(end_ns, block_ns)):
            # Every upstream block is reported; what is short was published while this
            # node was away and is gone from the DDS history: absorbed.
            led.note_timeout([], self.drop_after_misses)
            missing = []
        if not missing:
            return self._take(Step('process', start_ns, end_ns))
        if counts_only:
            # Every report is in and messages are short: once every publisher of the
            # short topics has been silent for SILENT_S, the messages are lost (a
            # sample not yet delivered dies with a writer killed after its report; one sent
            # while this node was stopped left the history), not late: absorbed, no miss,
            # nobody taken for dead (an idle publisher is silent too).
            short = {
                p
                for m in missing
                for p in publishers(m[2:].split(' (', 1)[0], False)
                if p != led.name
            }
            if short and led.dead_among(short, since, SILENT_S, now) == short:
                led.note_timeout([], self.drop_after_misses)
                return self._take(Step('process', start_ns, end_ns))
        upstream = {m.split(':', 1)[0] for m in missing} - {'*'}
        dead = led.dead_among(upstream, since, SILENT_S, now)
        if not dead and waited < self.block_timeout_s:
            return Step('wait', start_ns, end_ns)
        self.deadline_misses += 1
        self.last_missing = missing
        led.note_timeout(missing, self.drop_after_misses, dead)
        return self._take(Step('process', start_ns, end_ns, tuple(missing), tuple(sorted(dead))))

    def _take(self, step: Step) -> Step:
        self.due.pop(0)
        self.resync = False
        self.processed += 1
        return step


class SourceLedger:
    """The time source's side: whom it waits for, and when it goes on without them.

    Parameters
    ----------
    ledger : Ledger
        The time source's ledger (its upstream records hold the participants' reports).
    participants : iterable of str
        Full node names to wait for.
    block_timeout_s : float
        The longest wait for a block [s].
    drop_after_misses : int
        Timeouts in a row after which a participant that is not heard is not waited for.
    """

    def __init__(
        self,
        ledger: Ledger,
        *,
        participants: Iterable[str],
        block_timeout_s: float,
        drop_after_misses: int,
    ) -> None:
        self.ledger = ledger
        ledger.rejoin_slack_blocks = 0
        ledger.rejoin_after_drop_blocks = MAX_DUE_BLOCKS
        self.participants = tuple(participants)
        self.block_timeout_s = block_timeout_s
        self.drop_after_misses = drop_after_misses
        self.deadline_misses = 0

    def missing_hellos(self) -> list[str]:
        return [p for p in self.participants if p not in self.ledger.upstream]

    def pending(self, block_end_ns: int) -> list[str]:
        """The participants that have not reported ``block_end_ns`` (or later)."""
        out = []
        for p in self.participants:
            rec = self.ledger.upstream.get(p)
            if rec is not None and rec.dropped:
                continue
            last = rec.last_end() if rec is not None else None
            if last is None or last < block_end_ns:
                out.append(p)
        return out

    def verdict(self, block_end_ns: int, since: float, now: float) -> list[str] | None:
        """None: wait on; else the participants late for the block (empty: none).

        Going on without somebody is a deadline miss. The dead (silent for
        :data:`SOURCE_SILENT_S` of a wait as long) are dropped at once; one that is
        heard is alive and waits in turn for somebody else (its own gate drops the dead
        one and answers), so it is never dropped, only not waited for beyond the timeout.
        """
        led = self.ledger
        waiting = self.pending(block_end_ns)
        if not waiting:
            return []
        dead = led.dead_among(waiting, since, SOURCE_SILENT_S, now)
        if not dead and led.awake_since(since, now) <= self.block_timeout_s:
            return None
        self.deadline_misses += 1
        for p in waiting:
            rec = led.upstream.setdefault(p, UpstreamRecord())
            if led.silent_for(p, now) <= SOURCE_SILENT_S and p not in dead:
                continue  # (alive: waits for somebody else)
            rec.misses += 1
            if p in dead or rec.misses >= self.drop_after_misses:
                rec.dropped = True
                rec.dropped_at_ns = block_end_ns
        return waiting


def counts_of(topics: Iterable[str], published: Iterable[int]) -> Mapping[str, int]:
    """A report's counts by topic."""
    return dict(zip(topics, published, strict=False))
