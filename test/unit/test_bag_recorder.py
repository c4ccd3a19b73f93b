"""The recorder core: complete bags, crash-safe chunks, CRCs; repairing a cut or damaged file."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader

from acm_bag.errors import BagError, CorruptBagError, NotABagError, OutputExistsError
from acm_bag.recorder import (
    CHUNK_BYTES,
    BagRecorder,
    McapScan,
    TopicSelection,
    qos_from_values,
)
from acm_bag.repair import repair_bag
from acm_bag.typestore import package_msg_dir, project_typestore
from helpers.bags import decode_all_mcap, mcap_file


def _signal(store, k: int) -> bytes:
    t = store.types
    msg = t['acm_msgs/msg/SampledSignal'](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=k, nanosec=7), frame_id='x'
        ),
        start_time_ns=k,
        sample_rate_hz=100.0,
        sequence=k,
        quantity='q',
        unit='N',
        data=np.full(300, float(k)),
    )
    return bytes(store.serialize_cdr(msg, 'acm_msgs/msg/SampledSignal'))


def _write(path, n: int, *, flush_at: int | None = None, copy_to=None, stamp='receive'):
    store = project_typestore()
    rec = BagRecorder(path, typestore=store, stamp=stamp)
    rec.open()
    rec.add_topic('/lab/transmitted_force', 'acm_msgs/msg/SampledSignal')
    for k in range(n):
        rec.write('/lab/transmitted_force', 1_000 + k, _signal(store, k))
        if k == flush_at:
            rec.flush()
            shutil.copytree(path, copy_to)  # what a SIGKILL right now would leave
    rec.close()
    return rec


def test_a_closed_bag_reads_back_with_rosbags_and_mcap(tmp_path):
    bag = tmp_path / 'bag'
    rec = _write(bag, 50)
    assert rec.counts == {'/lab/transmitted_force': 50}
    with Reader(bag) as r:
        assert r.message_count == 50
        (conn,) = r.connections
        assert conn.msgtype == 'acm_msgs/msg/SampledSignal'
        assert conn.digest.startswith('RIHS01_')
        times = [t for _, t, _ in r.messages()]
    assert times == [1_000 + k for k in range(50)]
    decoded = decode_all_mcap(mcap_file(bag))['/lab/transmitted_force']
    assert [m.sequence for m in decoded] == list(range(50))
    assert list(decoded[3].data) == [3.0] * 300
    # As rosbag2 on Jazzy writes it: the distribution that serialized the messages.
    assert 'ros_distro: jazzy' in (bag / 'metadata.yaml').read_text()
    # The MCAP schema is the installed .msg text, comments and units included.
    from mcap.reader import make_reader

    with mcap_file(bag).open('rb') as f:
        (schema,) = make_reader(f).get_summary().schemas.values()
    assert schema.encoding == 'ros2msg'
    text = schema.data.decode()
    assert text.startswith((package_msg_dir('acm_msgs') / 'SampledSignal.msg').read_text())
    assert 'MSG: std_msgs/Header' in text


def test_header_stamp_mode_uses_the_message_stamp(tmp_path):
    _write(tmp_path / 'bag', 5, stamp='header')
    with Reader(tmp_path / 'bag') as r:
        assert [t for _, t, _ in r.messages()] == [k * 1_000_000_000 + 7 for k in range(5)]


def test_chunks_carry_a_crc(tmp_path):
    _write(tmp_path / 'bag', 3000)  # about 57 chunks of 128 KiB
    scan = McapScan(mcap_file(tmp_path / 'bag'))
    assert sum(1 for _ in scan) > 3000
    assert scan.chunks >= 3 and scan.complete and not scan.bad_records
    from mcap.reader import make_reader

    with mcap_file(tmp_path / 'bag').open('rb') as f:
        reader = make_reader(f)
        assert all(c.compression == '' for c in reader.get_summary().chunk_indexes)
    with mcap_file(tmp_path / 'bag').open('rb') as f:
        f.seek(reader.get_summary().chunk_indexes[0].chunk_start_offset + 9 + 24)
        assert f.read(4) != b'\x00\x00\x00\x00'
    with mcap_file(tmp_path / 'bag').open('rb') as f:  # every chunk's CRC is its content's
        reader = make_reader(f, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages()) == 3000
        assert len(reader.get_summary().chunk_indexes) >= 50


def test_flushed_data_survives_a_kill_and_repair_completes_the_bag(tmp_path):
    killed = tmp_path / 'killed'
    _write(tmp_path / 'bag', 200, flush_at=120, copy_to=killed)
    assert not (killed / 'metadata.yaml').exists()
    scan = McapScan(mcap_file(killed))
    assert sum(1 for r in scan if type(r).__name__ == 'Message') == 121
    assert not scan.complete
    result = repair_bag(killed)
    assert not result.intact
    assert result.messages == 121 and result.topics == {'/lab/transmitted_force': 121}
    assert result.backup is not None and result.backup.exists()
    with Reader(killed) as r:
        assert r.message_count == 121
        assert r.topics['/lab/transmitted_force'].msgtype == 'acm_msgs/msg/SampledSignal'
    decoded = decode_all_mcap(mcap_file(killed))['/lab/transmitted_force']
    assert [m.sequence for m in decoded] == list(range(121))
    assert repair_bag(killed).intact  # a second repair changes nothing


def test_repair_of_a_file_cut_inside_a_chunk_keeps_the_whole_chunks(tmp_path):
    killed = tmp_path / 'killed'
    _write(tmp_path / 'bag', 3000, flush_at=2999, copy_to=killed)
    f = mcap_file(killed)
    with f.open('r+b') as fh:
        fh.truncate(int(f.stat().st_size * 0.7))
    result = repair_bag(killed, backup=False)
    assert 0 < result.messages < 3000
    assert result.dropped_bytes > 0 and 'cut short' in result.problem
    assert result.backup is None
    with Reader(killed) as r:
        assert r.message_count == result.messages
    seqs = [m.sequence for m in decode_all_mcap(mcap_file(killed))['/lab/transmitted_force']]
    assert seqs == list(range(result.messages))  # whole chunks, from the start, in order


def test_repair_skips_a_damaged_chunk(tmp_path):
    bag = tmp_path / 'bag'
    _write(bag, 3000)
    f = mcap_file(bag)
    with f.open('r+b') as fh:
        fh.seek(f.stat().st_size // 3)
        fh.write(b'\xff' * 32)
    result = repair_bag(bag)
    assert result.skipped_chunks == 1
    # One small chunk is lost (32 bytes damaged: about 53 of the 3000 messages of 2.5 kB).
    assert 3000 - CHUNK_BYTES // 2400 - 1 <= result.messages < 3000
    with Reader(bag) as r:
        assert r.message_count == result.messages


def test_repair_refuses_what_it_cannot_recover(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(NotABagError, match=r'no \.mcap file'):
        repair_bag(tmp_path / 'empty')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap at all')
    with pytest.raises(CorruptBagError, match=r'junk\.mcap: not an MCAP file'):
        repair_bag(tmp_path / 'junk')
    assert not any((tmp_path / 'junk').glob('.repair-*'))


def test_recorder_refuses_an_existing_output(tmp_path):
    with pytest.raises(OutputExistsError, match='exists already'):
        BagRecorder(tmp_path, typestore=project_typestore()).open()


def test_topic_selection():
    default = TopicSelection()
    assert default.matches('/engine/cas')
    assert not default.matches('/rosout')
    assert not default.matches('/parameter_events')
    assert not default.matches('/_hidden/topic')
    assert TopicSelection(all=True).matches('/rosout')
    pick = TopicSelection(topics=('/engine/cas',), regex='/lab/.*')
    assert pick.matches('/engine/cas') and pick.matches('/lab/transmitted_force')
    assert not pick.matches('/engine/cam') and not pick.matches('/x/lab/y')
    with pytest.raises(BagError, match="--regex '\\(' is not a regular expression"):
        TopicSelection(regex='(')


def test_qos_values_convert_to_rosbags():
    q = qos_from_values(
        history=1,
        depth=200,
        reliability=1,
        durability=2,
        deadline_ns=2**63 - 1,
        lifespan_ns=0,
        liveliness=1,
        liveliness_lease_ns=1_500_000_000,
        avoid_ros_namespace_conventions=False,
    )
    assert q.history == QosHistory.KEEP_LAST and q.depth == 200
    assert q.reliability == QosReliability.RELIABLE
    assert q.durability == QosDurability.VOLATILE
    assert (q.deadline.sec, q.deadline.nsec) == (9223372036, 854775807)
    assert (q.liveliness_lease_duration.sec, q.liveliness_lease_duration.nsec) == (1, 500_000_000)
    assert (
        qos_from_values(
            history=99,
            depth=0,
            reliability=0,
            durability=0,
            deadline_ns=0,
            lifespan_ns=0,
            liveliness=0,
            liveliness_lease_ns=0,
            avoid_ros_namespace_conventions=True,
        ).history
        == QosHistory.UNKNOWN
    )


BLOCK_ROS = r"""
import importlib, importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'acm_msgs'):
            raise ImportError(f'{name} must not be imported by a pure core')
        return None
sys.meta_path.insert(0, Block())
for mod in sys.argv[1:]:
    importlib.import_module(mod)
print('imported', len(sys.argv) - 1)
"""


def test_bag_cores_import_without_rclpy():
    import subprocess
    import sys

    mods = [
        'acm_bag.errors',
        'acm_bag.typestore',
        'acm_bag.recorder',
        'acm_bag.repair',
        'acm_bag.replay',
        'acm_tools.orders',
        'acm_tools.report',
        'acm_bag.synth',
    ]
    r = subprocess.run(
        [sys.executable, '-c', BLOCK_ROS, *mods],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert f'imported {len(mods)}' in r.stdout


# -- salvage: the messages of a damaged chunk, record by record ------------------
TOPIC = '/lab/transmitted_force'


def _message_records(bag, which: int) -> list[tuple[int, int]]:
    """(file offset, log time) of each message record of chunk ``which``."""
    from mcap.reader import make_reader

    f = mcap_file(bag)
    with f.open('rb') as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[which]
    raw = f.read_bytes()
    pos, end = chunk.chunk_start_offset + 9 + 40, chunk.chunk_start_offset + chunk.chunk_length
    records = []
    while pos < end:
        if raw[pos] == 5:  # opcode, length, channel id, sequence, then the log time
            records.append((pos, int.from_bytes(raw[pos + 15 : pos + 23], 'little')))
        pos += 9 + int.from_bytes(raw[pos + 1 : pos + 9], 'little')
    return records


#: Messages of 2.5 kB a chunk of the good bag holds: the one that reaches CHUNK_BYTES is
#: the chunk's last (the mcap writer closes a chunk once it holds that much).
PER_CHUNK = 53


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    """3000 messages of 2.5 kB (57 chunks), and the message records of a chunk in the middle.

    Message ``k`` has log time ``1000 + k`` and ``sequence`` ``k``.
    """
    bag = tmp_path_factory.mktemp('salvage') / 'good'
    _write(bag, 3000)
    records = _message_records(bag, 29)  # one in the middle of 57
    assert len(records) == PER_CHUNK
    return bag, records


def _damaged_copy(good_bag, tmp_path, at: int, name: str = 'bag'):
    """A copy of the good bag with the 64 bytes from file offset ``at`` inverted."""
    bag = tmp_path / name
    shutil.copytree(good_bag, bag)
    f = mcap_file(bag)
    data = bytearray(f.read_bytes())
    data[at : at + 64] = bytes(b ^ 0xFF for b in data[at : at + 64])
    f.write_bytes(bytes(data))
    return bag


def _by_sequence(bag) -> dict[int, tuple[int, bytes, object]]:
    """Log time, raw CDR and decoded message of each message, by ``sequence``, via AnyReader."""
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([bag]) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out[msg.sequence] = (t_ns, bytes(raw), msg)
    return out


def _same_message(a, b) -> bool:
    return (
        (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id)
        == (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id)
        and (a.start_time_ns, a.sample_rate_hz, a.sequence, a.quantity, a.unit)
        == (b.start_time_ns, b.sample_rate_hz, b.sequence, b.quantity, b.unit)
        and np.array_equal(a.data, b.data)
    )


@pytest.mark.parametrize(
    ('where', 'skip', 'why'),
    [
        ('payload', 9 + 22, 'do not decode'),  # the CDR header, stamp, frame id: no decode
        ('record header', 9, 'unknown channel'),  # channel id, sequence, times: framing holds
    ],
)
def test_salvage_keeps_all_but_the_hit_message_of_a_damaged_chunk(
    good_bag, tmp_path, where, skip, why
):
    good, records = good_bag
    hit = len(records) // 2
    seqs = [t_ns - 1000 for _, t_ns in records]  # the messages of the chunk
    originals = _by_sequence(good)
    plain = _damaged_copy(good, tmp_path, records[hit][0] + skip, 'plain')
    salvaged = _damaged_copy(good, tmp_path, records[hit][0] + skip, 'salvaged')

    # Without --salvage the damaged chunk goes whole, as before; its count is reported.
    result = repair_bag(plain)
    assert result.skipped_chunks == 1 and result.messages == 3000 - PER_CHUNK
    assert result.salvaged_messages == 0 and result.salvaged_spans == []
    (chunk,) = result.damaged_chunks
    assert chunk.problem == 'CRC mismatch' and chunk.messages == PER_CHUNK and chunk.known
    assert chunk.kept == 0 and chunk.offset == records[0][0] - 9 - 40
    assert not set(seqs) & set(_by_sequence(plain))

    # With it, every message of the chunk but the hit one is back, exactly as it was.
    result = repair_bag(salvaged, salvage=True)
    lost = seqs[hit]
    assert result.skipped_chunks == 1 and result.messages == 3000 - 1
    assert result.salvaged_messages == PER_CHUNK - 1
    assert result.salvaged_spans == [(1000 + seqs[0], 1000 + seqs[-1])]
    (chunk,) = result.damaged_chunks
    assert (chunk.messages, chunk.kept, chunk.dropped, chunk.stop) == (
        PER_CHUNK,
        PER_CHUNK - 1,
        {why: 1},
        '',
    )
    assert result.topics == {TOPIC: 2999}
    repaired = _by_sequence(salvaged)  # opens with rosbags' AnyReader
    assert set(repaired) == set(originals) - {lost}
    for seq, (t_ns, raw, msg) in repaired.items():
        t0, raw0, msg0 = originals[seq]
        assert t_ns == t0 and raw == raw0 and _same_message(msg, msg0), seq
    with Reader(salvaged) as r:
        assert r.message_count == 2999


def test_salvage_stops_at_a_record_that_cannot_be_framed(good_bag, tmp_path):
    # The 64 bytes start at a record's opcode: its length is gone, and with it where every
    # later record of the chunk starts. The records before it are kept, the rest is lost.
    good, records = good_bag
    hit = len(records) // 2
    seqs = [t_ns - 1000 for _, t_ns in records]
    plain = _damaged_copy(good, tmp_path, records[hit][0], 'plain')
    salvaged = _damaged_copy(good, tmp_path, records[hit][0], 'salvaged')
    (chunk,) = repair_bag(plain).damaged_chunks
    assert chunk.messages == hit and not chunk.known  # at least that many
    assert f'record at byte {records[hit][0]} cannot be framed' in chunk.stop
    result = repair_bag(salvaged, salvage=True)
    assert result.salvaged_messages == hit and result.messages == 3000 - PER_CHUNK + hit
    assert result.salvaged_spans == [(1000 + seqs[0], 1000 + seqs[hit - 1])]
    (chunk,) = result.damaged_chunks
    assert (chunk.messages, chunk.kept, chunk.dropped) == (hit, hit, {})
    originals = _by_sequence(good)
    repaired = _by_sequence(salvaged)
    assert set(originals) - set(repaired) == set(seqs[hit:])
    assert all(repaired[s][1] == originals[s][1] for s in seqs[:hit])


def test_salvage_cannot_see_a_damaged_float(good_bag, tmp_path):
    # Why --salvage is opt-in: 64 damaged bytes inside the samples of a message leave it
    # a valid message of its type, with the 8 or 9 samples they touch wrong, and it is kept.
    good, records = good_bag
    hit = len(records) // 2
    at = records[hit][0] + 9 + 22 + 1000  # inside the float64 array of 300 samples
    bag = _damaged_copy(good, tmp_path, at)
    result = repair_bag(bag, salvage=True)
    assert result.salvaged_messages == PER_CHUNK and result.messages == 3000
    seq = records[hit][1] - 1000
    kept = _by_sequence(bag)[seq][2]
    assert not np.array_equal(kept.data, _by_sequence(good)[seq][2].data)
    assert 8 <= np.count_nonzero(kept.data != float(seq)) <= 9


def test_bag_repair_command_reports_the_salvaged_chunk(good_bag, tmp_path):
    import subprocess

    from helpers.procs import node_argv

    good, records = good_bag
    at = records[len(records) // 2][0] + 9 + 22
    offset = records[0][0] - 9 - 40
    for name, flags in (('plain', []), ('salvaged', ['--salvage'])):
        bag = _damaged_copy(good, tmp_path, at, name)
        proc = subprocess.run(
            [*node_argv('acm_bag', 'bag-repair'), *flags, str(bag)],
            capture_output=True,
            text=True,
            timeout=120,
            stdin=subprocess.DEVNULL,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr
        lines = proc.stdout.splitlines()
        assert len(lines) == 3, proc.stdout
        chunk_line, summary, last = lines
        assert chunk_line.startswith(f'bag-repair: good.mcap: damaged chunk at byte {offset} (CRC')
        if flags:
            kept = f'kept {PER_CHUNK - 1} of the {PER_CHUNK} messages, dropped 1 (1 do not decode)'
            assert f'{kept}, log' in chunk_line
            assert f'{3000 - 1} messages on 1 topics recovered' in summary
            assert last == (
                f'bag-repair: {bag}: kept {PER_CHUNK - 1} unverified messages from 1 damaged '
                'chunks (their CRC failed; a damaged byte inside one of them would not show)'
            )
        else:
            assert chunk_line.endswith(f': {PER_CHUNK} messages left out')
            assert f'{3000 - PER_CHUNK} messages on 1 topics recovered' in summary
            assert f'the 1 damaged chunks held {PER_CHUNK} messages, all left out' in last
            assert last.endswith(
                f'to keep the ones that decode (unverified: no checksum vouches for them), put '
                f'the original back (mv {bag}/good.mcap.orig {bag}/good.mcap) and run '
                f'bag-repair --salvage {bag}'
            )


def test_salvage_takes_a_channel_defined_in_the_damaged_chunk(good_bag, tmp_path):
    # The first chunk holds the Schema and Channel records: when it is damaged, the messages
    # of every later chunk have no channel, unless --salvage takes the records that parse.
    good, _ = good_bag
    records = _message_records(good, 0)
    plain = _damaged_copy(good, tmp_path, records[5][0] + 9 + 22, 'plain')
    salvaged = _damaged_copy(good, tmp_path, records[5][0] + 9 + 22, 'salvaged')
    with pytest.raises(CorruptBagError, match='message on channel 1, which was never defined'):
        repair_bag(plain)
    result = repair_bag(salvaged, salvage=True)
    assert result.unverified_topics == (TOPIC,)
    assert result.messages == 2999 and result.salvaged_messages == len(records) - 1
    with Reader(salvaged) as r:
        assert r.message_count == 2999
        assert r.topics[TOPIC].msgtype == 'acm_msgs/msg/SampledSignal'
