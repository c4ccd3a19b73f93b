"""The time source's side of the sim-time block protocol (:mod:`acm_graph.sim_sync`).

``engine_sim`` and ``replay`` publish each block, then wait with :class:`TimeSource` until
every participant has reported it done (or the block timeout has passed, or a silent
participant is taken for dead) before the next.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from acm_graph import qos
from acm_graph.block_ledger import SOURCE_SILENT_S, SourceLedger
from acm_graph.sim_sync import AUTO, AUTO_LISTEN_S, AUTO_QUIET_S, WAITING_LOG_S, BlockSync

__all__ = ['SOURCE_SILENT_S', 'TimeSource']


class TimeSource:
    """Time-source side: waits for every expected participant to finish each block.

    Parameters
    ----------
    sync : BlockSync
        The time source's own BlockSync (its upstream records hold the
        participants' reports).
    participants : iterable of str
        Node names to wait for (``'mount_sim'`` or ``'/mount_sim'``); ``['auto']``:
        every node that says hello during the start-up (:meth:`wait_startup`), so a
        graph started by hand, nodes first and the time source last, closes the
        loop with default parameters.
    block_timeout_s : float
        Wall-clock time to wait for a block before going on [s].
    drop_after_misses : int
        Consecutive misses after which a participant is no longer waited for.
    """

    def __init__(
        self,
        sync: BlockSync,
        *,
        participants: Iterable[str],
        block_timeout_s: float,
        drop_after_misses: int,
    ) -> None:
        self.sync = sync
        names = tuple(p for p in participants if p)
        self.auto = names == (AUTO,)
        self.participants = (
            () if self.auto else tuple(p if p.startswith('/') else '/' + p for p in names)
        )
        self.ledger = SourceLedger(
            sync.ledger,
            participants=self.participants,
            block_timeout_s=block_timeout_s,
            drop_after_misses=drop_after_misses,
        )
        self.block_timeout_s = block_timeout_s
        for p in self.participants:
            sync.listen_to(p)

    @property
    def deadline_misses(self) -> int:
        return self.ledger.deadline_misses

    def missing_hellos(self) -> list[str]:
        return self.ledger.missing_hellos()

    def wait_startup(
        self, spin_once: Callable[[float], None], *, timeout_s: float, settle_s: float
    ) -> list[str]:
        """Spin until every participant said hello; return those that did not.

        With ``auto`` participants: look for :data:`AUTO_LISTEN_S`, and on while
        new ones keep appearing (each extends the look by :data:`AUTO_QUIET_S`, up
        to ``timeout_s``), for every node with a publisher on ``/sim/block_done``
        (each participant has one from its start, before its hello, which waits
        for its inputs' publishers) or that said hello; all of them take part,
        and the time source then waits for each one's hello as for named ones.
        """
        deadline = time.monotonic() + timeout_s
        said = time.monotonic()
        if self.auto:
            me = self.sync.node.get_fully_qualified_name()
            end = time.monotonic() + min(AUTO_LISTEN_S, timeout_s)
            found: set[str] = set()
            while time.monotonic() < min(end, deadline):
                spin_once(0.05)
                now = set(self.sync.upstream) | self.sync._publishers_of(
                    qos.TOPICS['block_done'], refresh=True
                )
                now.discard(me)
                # An endpoint seen before its node's name: named on a later look.
                now = {n for n in now if '_NODE_NAME_UNKNOWN_' not in n}
                if now - found:
                    for n in now - found:
                        self.sync.listen_to(n)
                    found |= now
                    end = max(end, time.monotonic() + AUTO_QUIET_S)
            self.participants = tuple(sorted(found))
            self.ledger.participants = self.participants
        while self.missing_hellos() and time.monotonic() < deadline:
            spin_once(0.05)
            if time.monotonic() - said >= WAITING_LOG_S:
                said = time.monotonic()
                self.sync.node.get_logger().info(
                    f'waiting for the hello of {", ".join(self.missing_hellos())} (start them, '
                    f'or list the running ones in participants; going on without them after '
                    f'{timeout_s:g} s)'
                )
        settle_end = time.monotonic() + settle_s
        while time.monotonic() < settle_end:
            spin_once(0.02)
        return self.missing_hellos()

    def pending(self, block_end_ns: int) -> list[str]:
        return self.ledger.pending(block_end_ns)

    def wait_block(self, block_end_ns: int, spin_once: Callable[[float], None]) -> list[str]:
        """Spin until all participants reported ``block_end_ns``; return the late ones
        (:meth:`SourceLedger.verdict <acm_graph.block_ledger.SourceLedger.verdict>`)."""
        since = time.monotonic()
        self.sync.at_block(block_end_ns)
        while True:
            now = self.sync.awake(catch_up=False)  # (every block and turn of the wait)
            late = self.ledger.verdict(block_end_ns, since, now)
            if late is not None:
                return late
            # (a waiting time source beats too: a participant that waits for one of its
            # messages still in flight must not take it for dead while it waits up to
            # SOURCE_SILENT_S for a dead participant)
            self.sync.beat()
            spin_once(0.01)
