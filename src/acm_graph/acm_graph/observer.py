"""Listening participants of the block protocol: recorders and test probes.

An observer publishes nothing but its block reports. It takes part in the
protocol of :mod:`acm_graph.sim_sync` so that the time source neither starts
before its subscriptions are matched nor runs ahead of what it has received.

A recorder already subscribes to every topic it records, the participants'
report topics and ``/clock`` among them. It feeds those to its observer
(:meth:`BlockObserver.hear`, :meth:`BlockObserver.clock`) instead of letting the
observer subscribe to the same topics a second time: each delivery costs the
process a wake-up, and in ``acm-demo`` the doubled ones were 5 of the 24 the
recorder took per block.
"""

from __future__ import annotations

from collections.abc import Iterable

from rclpy.node import Node

from acm_graph import qos
from acm_graph.sim_sync import BlockGate, BlockSync, ParticipantSettings, tick
from acm_msgs.msg import BlockDone

__all__ = ['BlockObserver']


class BlockObserver:
    """A participant that only listens: it acknowledges each block once it has all of it.

    Recorders and test probes use it so that the time source neither starts
    before their subscriptions are matched (the hello waits for a publisher
    on every observed topic) nor runs ahead of what they have received, so no
    message is lost. Blocks are taken from ``/clock`` ticks (the time source
    publishes ``/clock`` after the block's data and its BlockDone).

    Parameters
    ----------
    node : rclpy.node.Node
        The listening node. Its subscription callbacks must call
        :meth:`received` for each observed topic.
    topics : iterable of str
        Observed topics (each taken as a lag-0 input).
    settings : ParticipantSettings
        Waiting behaviour.
    fed_clock : bool
        The node calls :meth:`clock` with each ``/clock`` tick it takes itself;
        the observer does not subscribe to ``/clock``.
    """

    def __init__(
        self,
        node: Node,
        *,
        topics: Iterable[str],
        settings: ParticipantSettings,
        fed_clock: bool = False,
    ) -> None:
        from rosgraph_msgs.msg import Clock as ClockMsg

        self.sync = BlockSync(node, outputs=(), inputs=dict.fromkeys(topics, 0))
        self.gate = BlockGate(node, self.sync, process=lambda s, e: None, settings=settings)
        self._last_tick: int | None = None
        if not fed_clock:
            node.create_subscription(ClockMsg, qos.TOPICS['clock'], self._on_clock, qos.CLOCK)
        self.sync.start_hello(ready=self.sync.inputs_have_publishers)

    def received(self, topic: str) -> None:
        """Count a message on an observed topic."""
        self.sync.received(topic)
        self.gate.poll()

    def adopt_reports(self, node: str, sub) -> bool:
        """Hear participant ``node``'s reports through the caller's ``sub`` (see :meth:`hear`).

        False if the observer listens to that node already (its own subscription):
        then the caller must not feed them too.
        """
        return self.sync.adopt_reports(node, sub)

    def hear(self, msg: BlockDone) -> None:
        """One report from an adopted subscription."""
        self.sync.hear(msg)

    def clock(self, t_ns: int) -> None:
        """One ``/clock`` tick [ns] (with ``fed_clock``)."""
        tick(self, t_ns)

    def _on_clock(self, msg) -> None:
        tick(self, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
