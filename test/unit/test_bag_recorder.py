"""The recorder core: complete bags, crash-safe chunks, CRCs, and the repair of a cut file."""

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
    repair_bag,
)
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
    _write(tmp_path / 'bag', 3000)  # several 1 MiB chunks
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
    # One small chunk is lost (32 bytes damaged: about 52 of the 3000 messages of 2.5 kB).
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
