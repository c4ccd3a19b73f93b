"""QoS profiles of the ACM graph, one per kind of stream, defined once.

Every data stream of the graph is reliable with a deep history: the sim-time
protocol (``acm_graph.sim_sync``) counts messages and must not lose one, and a
recorder that subscribes with the same profile gets everything. ``/clock`` is
the exception ROS defines: best effort, depth 1 is not used here because a
recorder must see every tick, so it is reliable too (compatible with both
kinds of subscriber).
"""

from __future__ import annotations

import re

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = [
    'CLOCK',
    'DATA',
    'DIAGNOSTICS',
    'ENABLE_SERVICE',
    'SYNC',
    'SYNC_DONE',
    'TOPICS',
    'TOPIC_TYPES',
    'contract_name',
    'done_topic',
    'is_done_topic',
    'is_namespace',
    'root_name',
]

#: Block data (pulses, sampled signals, estimates, commands): reliable, keep 200.
DATA = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def _handshake(durability: DurabilityPolicy) -> QoSProfile:
    """Reliable, keep 200 (no liveliness lease: a dead node is told by its silence,
    :mod:`acm_graph.sim_sync`)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=200,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


#: The block handshake on /sim/block_done (the hellos and the beats of waiting nodes):
#: reliable, keep 200.
SYNC = _handshake(DurabilityPolicy.VOLATILE)

#: Each participant's own block reports, on ``/sim/block_done/<node>`` (:func:`done_topic`):
#: SYNC, and transient local, so that a reader that matched the writer late (discovery
#: at start-up) still gets the reports sent before (up to the depth).
SYNC_DONE = _handshake(DurabilityPolicy.TRANSIENT_LOCAL)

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

#: Topic names of the graph contract (docs/design.md, the graph contract). The engine's
#: (pulses, state), the sim-time protocol's and /diagnostics are absolute: one engine, one
#: clock. Each ACM's own topics (estimate, coil command and sense, enable, its crank decoding)
#: and its lab instruments are relative, so ``-r __ns:=/front`` puts one ACM's nodes and
#: topics under /front; in the root namespace they are /acm/..., /lab/..., as always.
TOPICS = {
    'clock': '/clock',
    'cas': '/engine/cas',
    'cam': '/engine/cam',
    'engine_state': '/vehicle/engine_state',
    'crank_state': 'engine/crank_state',
    'harmonic': 'acm/harmonic',
    'coil_command': 'acm/coil_command',
    'coil_sense': 'acm/coil_sense',
    'engine_displacement': 'lab/engine_displacement',
    'transmitted_force': 'lab/transmitted_force',
    'engine_force': 'lab/engine_force',
    'runner_displacement': 'lab/runner_displacement',
    'diagnostics': '/diagnostics',
    'block_done': '/sim/block_done',
    'enable': 'acm/enable',
}

#: The service that enables and disables one ACM (std_srvs/SetBool), relative as its topics.
ENABLE_SERVICE = 'acm/set_enabled'


def root_name(topic: str) -> str:
    """A topic of :data:`TOPICS` as a node in the root namespace resolves it."""
    return topic if topic.startswith('/') else '/' + topic


def is_namespace(name: str) -> bool:
    """Whether ``name`` is an absolute ROS namespace such as ``/front`` or ``/car/front``."""
    return re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', name) is not None


def contract_name(topic: str) -> str | None:
    """The root name of a graph-contract topic, also under a namespace; None for others.

    ``/front/acm/harmonic`` -> ``/acm/harmonic``; ``/engine/cas`` -> itself; ``/front/engine/cas``
    (the engine's topics are absolute) and ``/other`` -> None.
    """
    if topic in TOPIC_TYPES:
        return topic
    for rel in (v for v in TOPICS.values() if not v.startswith('/')):
        if topic.endswith('/' + rel) and topic.startswith('/'):
            return '/' + rel
    return None


def done_topic(node: str) -> str:
    """The topic of a participant's block reports: ``/sim/block_done`` + its full name.

    ``/mount_sim`` reports on ``/sim/block_done/mount_sim``. Only the nodes that need a
    participant's reports subscribe to them (the time source, and whoever takes one of
    its output topics), not every participant as on one shared topic.
    """
    return TOPICS['block_done'] + (node if node.startswith('/') else '/' + node)


def is_done_topic(name: str) -> bool:
    """Whether ``name`` is a participant's block-report topic (:func:`done_topic`)."""
    return name.startswith(TOPICS['block_done'] + '/')


#: Message type of each topic of :data:`TOPICS` (the graph contract), by topic name.
TOPIC_TYPES = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/engine/cas': 'acm_msgs/msg/PulseTrain',
    '/engine/cam': 'acm_msgs/msg/PulseTrain',
    '/vehicle/engine_state': 'acm_msgs/msg/EngineState',
    '/engine/crank_state': 'sensor_msgs/msg/JointState',
    '/acm/harmonic': 'acm_msgs/msg/HarmonicEstimate',
    '/acm/coil_command': 'acm_msgs/msg/CoilCommand',
    '/acm/coil_sense': 'acm_msgs/msg/CoilSense',
    '/lab/engine_displacement': 'acm_msgs/msg/SampledSignal',
    '/lab/transmitted_force': 'acm_msgs/msg/SampledSignal',
    '/lab/engine_force': 'acm_msgs/msg/SampledSignal',
    '/lab/runner_displacement': 'acm_msgs/msg/SampledSignal',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/sim/block_done': 'acm_msgs/msg/BlockDone',
    '/acm/enable': 'std_msgs/msg/Bool',
}
