"""QoS profiles of the ACM graph, one per kind of stream, defined once.

Every data stream of the graph is reliable with a deep history: the sim-time
protocol (``acm_graph.sim_sync``) counts messages and must not lose one, and a
recorder that subscribes with the same profile gets everything. ``/clock`` is
the exception ROS defines: best effort, depth 1 is not used here because a
recorder must see every tick, so it is reliable too (compatible with both
kinds of subscriber).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['CLOCK', 'DATA', 'DIAGNOSTICS', 'SYNC', 'TOPICS']

#: Block data (pulses, sampled signals, estimates, commands): reliable, keep 200.
DATA = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The block handshake on /sim/block_done: reliable, keep 200.
SYNC = DATA

#: /clock from the time source: reliable, keep 50.
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /diagnostics: reliable, keep 20.
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=20,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Topic names of the graph contract (shared/DESIGN.md).
TOPICS = {
    'clock': '/clock',
    'cas': '/engine/cas',
    'cam': '/engine/cam',
    'engine_state': '/vehicle/engine_state',
    'crank_state': '/engine/crank_state',
    'harmonic': '/acm/harmonic',
    'coil_command': '/acm/coil_command',
    'coil_sense': '/acm/coil_sense',
    'engine_displacement': '/lab/engine_displacement',
    'transmitted_force': '/lab/transmitted_force',
    'engine_force': '/lab/engine_force',
    'runner_displacement': '/lab/runner_displacement',
    'diagnostics': '/diagnostics',
    'block_done': '/sim/block_done',
    'enable': '/acm/enable',
}
