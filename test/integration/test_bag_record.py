"""``record`` as a real process: nothing lost at the graph's rates, and safe against SIGKILL."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from acm_bag.recorder import McapScan
from acm_bag.replay import BagSource
from helpers import publish_graph_rates
from helpers.bags import decode_all_mcap
from helpers.procs import node_argv, ros_environment, wait_for

pytestmark = pytest.mark.ros

PUBLISHER = Path(publish_graph_rates.__file__)


def _plain(value):
    """A message (rclpy, rosbags or mcap_ros2) or field as nested Python values."""
    if hasattr(value, 'get_fields_and_field_types'):
        return {k: _plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, list | tuple) or type(value).__name__ == 'array':
        return [_plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    if isinstance(value, bytes):  # rclpy's scalar 'byte' is bytes of length 1
        return value[0] if len(value) == 1 else list(value)
    return value


def _same(expected, got) -> None:
    """Every field of the rclpy message ``expected`` equals the field of ``got``."""
    for name in expected.get_fields_and_field_types():
        want = getattr(expected, name)
        have = getattr(got, name)
        if hasattr(want, 'get_fields_and_field_types'):
            _same(want, have)
        elif isinstance(want, list) and want and hasattr(want[0], 'get_fields_and_field_types'):
            assert len(want) == len(have), name
            for w, h in zip(want, have, strict=True):
                _same(w, h)
        else:
            assert _plain(want) == _plain(have), name


def _scan_counts(bag: Path) -> dict[str, int]:
    """Messages per topic readable from the (possibly still open) MCAP file."""
    files = list(bag.glob('*.mcap'))
    if not files:
        return {}
    channels, counts = {}, {}
    for rec in McapScan(files[0]):
        kind = type(rec).__name__
        if kind == 'Channel':
            channels[rec.id] = rec.topic
        elif kind == 'Message':
            counts[channels[rec.channel_id]] = counts.get(channels[rec.channel_id], 0) + 1
    return counts


def _start(spawn, tmp_path, out, duration_s):
    recorder = spawn([*node_argv('acm_bag', 'record'), str(out)], name='record')
    counts = tmp_path / 'counts.json'
    publisher = spawn(
        [sys.executable, str(PUBLISHER), '--duration', str(duration_s), '--counts', str(counts)],
        name='publisher',
    )
    return recorder, publisher, counts


def test_record_keeps_every_message_and_field(spawn, tmp_path):
    out = tmp_path / 'bag'
    recorder, publisher, counts_file = _start(spawn, tmp_path, out, 3.0)
    assert publisher.wait(60) == 0, publisher.tail()
    published = json.loads(counts_file.read_text())
    assert len(published) == 14 and sum(published.values()) == 13 * 300 + 30
    wait_for(
        lambda: _scan_counts(out) == published,
        timeout=15.0,
        what='the recorder to flush every message',
    )
    assert recorder.stop() == 0, recorder.tail()
    assert (out / 'metadata.yaml').exists()
    with Reader(out) as r:
        assert {c.topic: c.msgcount for c in r.connections} == published
    # Field by field, read back with rosbags (the bag's own definitions) ...
    with BagSource(out) as src:
        for topic, n in published.items():
            got = [src.decode(m) for m in src.messages([topic])]
            assert len(got) == n
            for k in (0, 1, n // 2, n - 1):
                _same(publish_graph_rates.build(topic, k), got[k])
    # ... and with mcap + mcap_ros2, knowing nothing of this project.
    decoded = decode_all_mcap(next(out.glob('*.mcap')))
    for topic, n in published.items():
        assert len(decoded[topic]) == n
        for k in (0, n - 1):
            _same(publish_graph_rates.build(topic, k), decoded[topic][k])


def test_sigkill_leaves_a_readable_mcap_that_repair_completes(spawn, tmp_path):
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    out = tmp_path / 'bag'
    recorder, publisher, _ = _start(spawn, tmp_path, out, 3.0)
    wait_for(
        lambda: sum(_scan_counts(out).values()) > 1000,
        timeout=30.0,
        what='a second of recording on disk',
    )
    recorder.kill()
    publisher.stop()
    assert not (out / 'metadata.yaml').exists()
    # The mcap library's stream reader reads everything up to the cut.
    schemas, channels, messages = {}, {}, []
    with next(out.glob('*.mcap')).open('rb') as f:
        try:
            for rec in StreamReader(f).records:
                kind = type(rec).__name__
                if kind == 'Schema':
                    schemas[rec.id] = rec
                elif kind == 'Channel':
                    channels[rec.id] = rec
                elif kind == 'Message':
                    messages.append(rec)
        except McapError:
            pass  # the cut: no footer, maybe half a record
    assert len(messages) > 1000
    factory = DecoderFactory()
    first = {}
    for m in messages:
        ch = channels[m.channel_id]
        first.setdefault(
            ch.topic, factory.decoder_for(ch.message_encoding, schemas[ch.schema_id])(m.data)
        )
    assert first['/lab/transmitted_force'].sequence == 1
    _same(publish_graph_rates.build('/engine/cas', 0), first['/engine/cas'])
    # record --repair writes the summary and metadata.yaml from what is there.
    proc = subprocess.run(
        [*node_argv('acm_bag', 'record'), '--repair', str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env=ros_environment(),
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr
    assert 'recovered' in proc.stdout
    with Reader(out) as r:
        assert r.message_count == len(messages)
    with BagSource(out) as src:
        cas = [src.decode(m) for m in src.messages(['/engine/cas'])]
    assert [m.sequence for m in cas] == list(range(1, len(cas) + 1))


def test_a_topic_seen_through_its_subscriber_first_still_names_the_offered_qos(spawn, tmp_path):
    # The estimator subscribes /engine/cas before engine_sim publishes it: the recorder
    # finds the topic with no publisher yet. The metadata must still say what the
    # publishers offer (the graph's profile), as rosbag2 writes it.
    from acm_graph import qos
    from acm_msgs.msg import PulseTrain
    from helpers.procs import TestNode

    probe = TestNode('probe_qos_first')
    try:
        probe.node.create_subscription(PulseTrain, '/engine/cas', lambda _m: None, qos.DATA)
        out = tmp_path / 'bag'
        recorder = spawn(
            [*node_argv('acm_bag', 'record'), str(out), '--topics', '/engine/cas'],
            name='record_qos',
        )
        wait_for(lambda: list(out.glob('*.mcap')), timeout=30.0, what='the bag file')
        time.sleep(2.0)  # the recorder has discovered the topic through the probe by now
        pub = probe.node.create_publisher(PulseTrain, '/engine/cas', qos.DATA)
        wait_for(
            lambda: pub.get_subscription_count() >= 2,
            timeout=30.0,
            what='the recorder to match the publisher',
        )
        for k in range(5):
            pub.publish(PulseTrain(window_start_ns=k * 10, window_end_ns=k * 10 + 10))
        wait_for(
            lambda: _scan_counts(out).get('/engine/cas', 0) == 5,
            timeout=15.0,
            what='five messages on disk',
        )
        assert recorder.stop() == 0, recorder.tail()
    finally:
        probe.close()
    meta = (out / 'metadata.yaml').read_text()
    assert 'offered_qos_profiles: []' not in meta and 'reliability: reliable' in meta


def _plant(spawn, tag, duration_s, settle_s=1.0):
    mount = spawn(node_argv('acm_plant_sim', 'mount_sim'), name=f'mount_{tag}')
    engine = spawn(
        node_argv(
            'acm_plant_sim',
            'engine_sim',
            '-p',
            f'duration_s:={duration_s}',
            '-p',
            "participants:=['mount_sim']",
            '-p',
            f'settle_s:={settle_s}',
        ),
        name=f'engine_{tag}',
    )
    return mount, engine


def test_a_recorder_started_first_loses_nothing_of_the_named_graph_topics(spawn, tmp_path):
    # Without --sync the graph does not wait for the recorder: it subscribes to the named
    # topics of the graph contract at once, before any publisher exists, so the start of
    # the stream is in the bag. (A graph faster than the recorder can take may still cost
    # messages later on; the recorder then says how many.)
    out = tmp_path / 'bag'
    recorder = spawn(
        [*node_argv('acm_bag', 'record'), str(out), '--topics', '/engine/cas', '/clock'],
        name='record_first',
    )
    wait_for(
        lambda: 'recording /engine/cas' in recorder.output(),
        timeout=30.0,
        what='the recorder to subscribe before the graph exists',
    )
    # The engine settles 3 s before its first block: DDS discovery of its new writers by the
    # running recorder took over 1 s in some runs, and the 1 s run then ended before the
    # recorder matched them (an empty bag). What is checked is that the recorder needs no
    # publisher to subscribe, not how fast DDS discovers.
    mount, engine = _plant(spawn, 'first', 1.0, settle_s=3.0)
    assert engine.wait(120) == 0, engine.tail()
    time.sleep(2.0)
    mount.stop()
    assert recorder.stop() == 0, recorder.tail()
    with BagSource(out) as src:
        windows = [src.decode(m).window_start_ns for m in src.messages(['/engine/cas'])]
    assert windows and windows[0] == 0, windows[:3]  # the first block of the run
    if len(windows) < 100:
        line = f'/engine/cas: {len(windows)} of the 100 messages its publishers sent'
        assert line in recorder.output(), recorder.tail()
    else:
        assert windows == [k * 10_000_000 for k in range(100)]
        assert 'messages its publishers sent' not in recorder.output(), recorder.tail()


def test_a_recorder_started_late_says_what_it_missed(spawn, tmp_path):
    mount, engine = _plant(spawn, 'late', 600.0)
    wait_for(lambda: 'waiting for' in engine.output(), timeout=30.0, what='engine_sim')
    time.sleep(2.5)  # the graph runs for a while before the recorder starts
    out = tmp_path / 'bag'
    recorder = spawn(
        [*node_argv('acm_bag', 'record'), str(out), '--topics', '/engine/cas'],
        name='record_late',
    )
    wait_for(
        lambda: _scan_counts(out).get('/engine/cas', 0) >= 50,
        timeout=60.0,
        what='some CAS blocks in the bag',
    )
    # The shortfall is told from the engine's block reports: once the recorder hears them
    # (its report topic is found by discovery, after the named topics it subscribes at once).
    wait_for(
        lambda: 'counting what /engine_sim reports' in recorder.output(),
        timeout=30.0,
        what="the recorder hearing the engine's reports",
    )
    engine.stop()
    mount.stop()
    time.sleep(1.0)
    assert recorder.stop() == 0, recorder.tail()
    got = _scan_counts(out).get('/engine/cas', 0)
    line = re.search(
        r'/engine/cas: (\d+) of the (\d+) messages its publishers sent', recorder.output()
    )
    assert line, recorder.tail()
    assert int(line.group(1)) == got and int(line.group(2)) > got
