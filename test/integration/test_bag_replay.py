"""``replay`` as a real process: the graph's time source, deterministic, paced, lossless."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import pytest

from acm_bag.recorder import McapScan
from acm_bag.replay import VEHICLE_TOPICS, BagSource, iter_blocks
from helpers.bags import make_bag, strip_cdr_padding
from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

DATA_TOPICS = (
    '/engine/cas',
    '/engine/cam',
    '/lab/engine_displacement',
    '/vehicle/engine_state',
    '/engine/crank_state',
    '/acm/harmonic',
    '/acm/coil_command',
    '/acm/coil_sense',
    '/lab/transmitted_force',
    '/lab/engine_force',
    '/lab/runner_displacement',
)


@pytest.fixture(scope='module')
def full_bag(tmp_path_factory):
    return make_bag(tmp_path_factory.mktemp('replay') / 'full', duration_s=2.0, on_at_s=1.0)


class _Probe:
    """A listening block participant that notes, for each message, the block it came in."""

    def __init__(self, name: str, topics: dict) -> None:
        from rosgraph_msgs.msg import Clock

        from acm_graph import qos
        from acm_graph.observer import BlockObserver
        from acm_graph.sim_sync import ParticipantSettings

        self.test_node = TestNode(name)
        node = self.test_node.node
        self.lock = threading.Lock()
        self.got: list[tuple[int, str, bytes]] = []
        self.arrivals: list[float] = []
        self.clock: list[int] = []
        watched = [t for t in topics if t in VEHICLE_TOPICS]
        self.observer = BlockObserver(
            node, topics=watched, settings=ParticipantSettings(block_timeout_s=10.0)
        )
        for topic, cls in topics.items():
            node.create_subscription(
                cls, topic, self._callback(topic, topic in watched), qos.DATA, raw=True
            )
        node.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)

    def _callback(self, topic: str, watched: bool):
        def cb(data: bytes) -> None:
            with self.lock:
                self.got.append((self.observer.gate.processed, topic, bytes(data)))
                self.arrivals.append(time.monotonic())
            if watched:
                self.observer.received(topic)

        return cb

    def _on_clock(self, msg) -> None:
        with self.lock:
            self.clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def close(self) -> None:
        self.test_node.close()


def _topic_classes(extra=()):
    from acm_msgs.msg import EngineState, PulseTrain, SampledSignal

    classes = {
        '/engine/cas': PulseTrain,
        '/engine/cam': PulseTrain,
        '/lab/engine_displacement': SampledSignal,
        '/vehicle/engine_state': EngineState,
    }
    for t in extra:
        classes[t] = SampledSignal
    return classes


def test_sim_time_replay_gives_the_same_blocks_twice(spawn, full_bag):
    with BagSource(full_bag) as src:
        want = [
            [(b.index, m.topic, m.data) for m in b.messages]
            for b in iter_blocks(src, list(VEHICLE_TOPICS))
        ]
    runs = []
    for tag in ('a', 'b'):
        probe = _Probe(f'bag_probe_{tag}', _topic_classes(extra=['/lab/transmitted_force']))
        try:
            replay = spawn(
                [
                    *node_argv('acm_bag', 'replay'),
                    str(full_bag),
                    '--participants',
                    f'bag_probe_{tag}',
                ],
                name=f'replay_{tag}',
            )
            wait_for(lambda r=replay: r.poll() is not None, timeout=60.0, what='replay to end')
            assert replay.wait(5) == 0, replay.tail()
            assert '0 deadline misses' in replay.output(), replay.tail()
            wait_for(lambda p=probe: len(p.got) >= 800, timeout=10.0, what='all 800 messages')
            with probe.lock:
                got = list(probe.got)
                clock = list(probe.clock)
        finally:
            probe.close()
        # Per block, per topic, in order; nothing of what the graph makes itself.
        assert not [g for g in got if g[1] == '/lab/transmitted_force']
        by_block = {}
        for block, topic, data in got:
            by_block.setdefault((block, topic), []).append(data)
        expected = {}
        for blk in want:
            for index, topic, data in blk:
                expected.setdefault((index, topic), []).append(data)
        assert by_block.keys() == expected.keys()
        for key, datas in expected.items():
            assert [
                strip_cdr_padding(d, w) for d, w in zip(by_block[key], datas, strict=True)
            ] == datas, key
        ticks = sorted(set(clock))
        assert ticks[-1] == 2_000_000_000 and ticks[1] - ticks[0] == 10_000_000
        runs.append(by_block)
    assert runs[0] == runs[1]


def test_wall_replay_keeps_the_recorded_timing(spawn, tmp_path):
    bag = make_bag(tmp_path / 'vehicle', duration_s=2.0, vehicle_only=True)
    from acm_msgs.msg import PulseTrain

    probe = _Probe('bag_probe_wall', {**_topic_classes(), '/test/cam': PulseTrain})
    try:
        replay = spawn(
            [
                *node_argv('acm_bag', 'replay'),
                str(bag),
                '--wall',
                '--rate',
                '2',
                '--remap',
                '/engine/cam:=/test/cam',
            ],
            name='replay_wall',
        )
        wait_for(lambda: replay.poll() is not None, timeout=60.0, what='replay to end')
        assert replay.wait(5) == 0, replay.tail()
        wait_for(lambda: len(probe.got) >= 800, timeout=10.0, what='all 800 messages')
        with probe.lock:
            cas_times = [
                t
                for (_, topic, _), t in zip(probe.got, probe.arrivals, strict=True)
                if topic == '/engine/cas'
            ]
            topics = [topic for _, topic, _ in probe.got]
            clock = list(probe.clock)
    finally:
        probe.close()
    assert topics.count('/test/cam') == 200 and '/engine/cam' not in topics
    assert len(cas_times) == 200
    span = cas_times[-1] - cas_times[0]
    assert span == pytest.approx(1.99 / 2, abs=0.15)  # 2 s of bag at twice real time
    assert clock == sorted(clock) and len(clock) >= 199


def _replay_to_the_recorder(spawn, bag) -> None:
    """Replay ``bag``'s data topics as fast as a participant ``record`` allows, to the end."""
    replay = spawn(
        [
            *node_argv('acm_bag', 'replay'),
            str(bag),
            '--topics',
            *DATA_TOPICS,
            '--participants',
            'record',
        ],
        name='replay',
    )
    wait_for(lambda: replay.poll() is not None, timeout=60.0, what='replay to end')
    assert replay.wait(5) == 0, replay.tail()
    assert '0 deadline misses' in replay.output(), replay.tail()


def test_replay_into_record_loses_nothing(spawn, full_bag, tmp_path):
    """replay as fast as the graph allows, record --sync as a participant: the same bytes."""
    out = tmp_path / 'copy'
    recorder = spawn(
        [*node_argv('acm_bag', 'record'), str(out), '--sync', '--topics', *DATA_TOPICS],
        name='record',
    )
    # The recorder finds the topics once replay's publishers exist, and says hello a
    # second after the last one appeared; replay waits for that hello before it starts.
    _replay_to_the_recorder(spawn, full_bag)
    assert 'taking part in the block protocol' in recorder.output(), recorder.tail()

    def flushed() -> int:
        files = list(Path(out).glob('*.mcap'))
        return sum(1 for r in McapScan(files[0]) if type(r).__name__ == 'Message') if files else 0

    wait_for(lambda: flushed() >= 200 * len(DATA_TOPICS), timeout=10.0, what='the copy on disk')
    recorder.signal(signal.SIGTERM)  # SIGTERM closes the bag as SIGINT does
    assert recorder.wait(10) == 0, recorder.tail()
    assert (out / 'metadata.yaml').exists()
    meta = (out / 'metadata.yaml').read_text()
    assert 'ros_distro: jazzy' in meta
    # Every topic says what its publishers offered, as rosbag2 writes it.
    assert meta.count('offered_qos_profiles:') == len(DATA_TOPICS)
    assert "offered_qos_profiles: ''" not in meta and 'offered_qos_profiles: []' not in meta
    with BagSource(full_bag) as a, BagSource(out) as b:
        assert set(b.topics) == set(DATA_TOPICS)
        for topic in DATA_TOPICS:
            src = [m.data for m in a.messages([topic])]
            copy = [m.data for m in b.messages([topic])]
            assert [strip_cdr_padding(c, s) for c, s in zip(copy, src, strict=True)] == src, topic


def test_record_all_feeds_its_observer_from_the_recording(spawn, full_bag, tmp_path):
    """record --all --sync: /clock and the reports come once each, its own are not recorded.

    The observer hears the time source's reports and /clock through the recorder's raw
    recordings of them: no second subscription of either (rclpy's own /clock reader of a
    node on sim time stays).
    """
    out = tmp_path / 'all'
    recorder = spawn([*node_argv('acm_bag', 'record'), str(out), '--all', '--sync'], name='record')
    probe = TestNode('probe_record_all')
    try:
        node = probe.node
        _replay_to_the_recorder(spawn, full_bag)

        def readers(topic: str) -> list[str]:
            return [i.node_name for i in node.get_subscriptions_info_by_topic(topic)]

        # (as the probe discovers them: a third /clock reader would be the observer's own)
        wait_for(
            lambda: (
                readers('/sim/block_done/replay').count('record') == 1
                and readers('/clock').count('record') == 2
            ),  # the recording and rclpy's sim time
            timeout=10.0,
            what="the recorder's one report reader and two /clock readers",
        )
    finally:
        probe.close()
    recorder.signal(signal.SIGTERM)
    assert recorder.wait(10) == 0, recorder.tail()
    with BagSource(out) as bag:
        assert '/sim/block_done/record' not in bag.topics
        assert sum(1 for _ in bag.messages(['/sim/block_done/replay'])) == 200
        assert sum(1 for _ in bag.messages(['/clock'])) >= 200
        assert sum(1 for _ in bag.messages(['/engine/cas'])) == 200


def test_wall_replay_names_the_topics_nobody_listens_to(spawn, tmp_path):
    bag = make_bag(tmp_path / 'vehicle', duration_s=0.2, vehicle_only=True)
    replay = spawn(
        [
            *node_argv('acm_bag', 'replay'),
            str(bag),
            '--wall',
            '--rate',
            '4',
            '--no-clock',
            '--remap',
            '/engine/cas:=/test/nobody_cas',
            '--wait-subscribers',
            '0.5',
        ],
        name='replay_alone',
    )
    wait_for(lambda: replay.poll() is not None, timeout=60.0, what='replay to end')
    assert replay.wait(5) == 0, replay.tail()
    assert 'no subscriber matched within 0.5 s on' in replay.output(), replay.tail()
    assert '/test/nobody_cas' in replay.output(), replay.tail()
