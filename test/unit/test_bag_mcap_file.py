"""Plain .mcap files (no metadata.yaml) read as the bags they hold, and bad ones refused."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from acm_bag.errors import CorruptBagError, UnsupportedBagError
from acm_bag.mcap_file import offered_qos_from_metadata
from acm_bag.replay import BagSource, iter_blocks

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'vehicle_idle_d'


def _plain_copy(tmp_path: Path) -> Path:
    plain = tmp_path / 'vehicle.mcap'
    plain.write_bytes(next(BAG.glob('*.mcap')).read_bytes())
    return plain


def test_a_plain_copy_of_a_bags_file_reads_as_the_bag(tmp_path):
    with BagSource(BAG) as bag:
        want_topics = {t: (v.msgtype, v.count) for t, v in bag.topics.items()}
        want_span = (bag.start_ns, bag.end_ns)
        want = list(bag.messages())
        want_blocks = [
            (b.start_ns, b.end_ns, len(b.messages)) for b in iter_blocks(bag, list(bag.topics))
        ]
    with BagSource(_plain_copy(tmp_path)) as plain:
        assert {t: (v.msgtype, v.count) for t, v in plain.topics.items()} == want_topics
        assert (plain.start_ns, plain.end_ns) == want_span
        got = list(plain.messages())
        assert got == want  # topic, type, log time, bytes and order
        assert plain.verify() == len(want)
        assert [
            (b.start_ns, b.end_ns, len(b.messages)) for b in iter_blocks(plain, list(plain.topics))
        ] == (want_blocks)
        qos = plain.topics['/engine/cas'].offered_qos  # from the channel's metadata
        assert [q.reliability.name for q in qos] == ['RELIABLE']
        cas = plain.decode(got[0])
        assert cas.window_end_ns > cas.window_start_ns


def test_a_file_of_another_writer_without_qos_reads_and_decodes(tmp_path):
    """Written with the mcap library's plain writer: ROS 2 schemas, CDR, no rosbag2 metadata."""
    src = next(BAG.glob('*.mcap'))
    out = tmp_path / 'other.mcap'
    with src.open('rb') as f, out.open('wb') as g:
        reader = make_reader(f)
        writer = Writer(g)
        writer.start(profile='ros2', library='another recorder')
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        n = 0
        for schema, channel, message in reader.iter_messages(topics=['/engine/cas']):
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, 'ros2msg', schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, 'cdr', schemas[schema.id]
                )
            writer.add_message(channels[channel.id], message.log_time, message.data, 0)
            n += 1
        writer.finish()
    with BagSource(out) as plain:
        assert list(plain.topics) == ['/engine/cas']
        assert plain.topics['/engine/cas'].count == n == 500
        assert plain.topics['/engine/cas'].offered_qos == ()
        first = next(plain.messages())
        assert plain.decode(first).teeth_per_rev == 60


@pytest.mark.parametrize(
    ('make', 'error', 'match'),
    [
        (
            lambda b: b[: len(b) // 2],
            CorruptBagError,
            r'cut\.mcap: truncated or damaged .*bag-repair',
        ),
        (
            lambda b: b'not an mcap file at all',
            CorruptBagError,
            r'cut\.mcap: truncated or damaged',
        ),
    ],
    ids=['truncated', 'not-mcap'],
)
def test_a_damaged_plain_file_is_one_line_naming_it(tmp_path, make, error, match):
    bad = tmp_path / 'cut.mcap'
    bad.write_bytes(make(next(BAG.glob('*.mcap')).read_bytes()))
    with pytest.raises(error, match=match) as exc:
        BagSource(bad)
    assert '\n' not in str(exc.value)


def test_a_file_that_is_not_ros_2_cdr_is_refused(tmp_path):
    path = tmp_path / 'json.mcap'
    with path.open('wb') as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema('pose', 'jsonschema', b'{}')
        cid = w.register_channel('/pose', 'json', sid)
        w.add_message(cid, 1, b'{}', 1)
        w.finish()
    with pytest.raises(UnsupportedBagError, match=r"json\.mcap: topic /pose is 'json', not ROS"):
        BagSource(path)


def test_offered_qos_of_either_spelling_and_none_of_junk():
    named = offered_qos_from_metadata('- reliability: best_effort\n  durability: volatile\n')
    assert [(q.reliability.name, q.durability.name) for q in named] == [
        ('BEST_EFFORT', 'VOLATILE')
    ]
    numbered = offered_qos_from_metadata('- {reliability: 1, durability: 1, depth: 5}')
    assert [(q.reliability.name, q.durability.name) for q in numbered] == [
        ('RELIABLE', 'TRANSIENT_LOCAL')
    ]
    assert offered_qos_from_metadata('') == ()
    assert offered_qos_from_metadata('[unclosed') == ()
