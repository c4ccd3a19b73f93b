"""acm-bench latency: pairs each CAS block with its coil command by wall-clock receive time."""

from __future__ import annotations

import pytest

from acm_bag.recorder import BagRecorder
from acm_bag.typestore import project_typestore
from acm_tools.bench import main

T0_NS = 1_797_000_000_000_000_000  # a wall-clock receive time (2026)
BLOCK_NS = 10_000_000


def _bag(path, *, clock: str, delays_ms, t0_ns: int = T0_NS, stamp: str = 'receive'):
    from rclpy.serialization import serialize_message

    from acm_msgs.msg import CoilCommand, PulseTrain

    rec = BagRecorder(path, typestore=project_typestore(), clock=clock, stamp=stamp)
    rec.open()
    rec.add_topic('/engine/cas', 'acm_msgs/msg/PulseTrain')
    rec.add_topic('/acm/coil_command', 'acm_msgs/msg/CoilCommand')
    for k, delay_ms in enumerate(delays_ms):
        end_ns = (k + 1) * BLOCK_NS
        cas = PulseTrain(
            window_start_ns=end_ns - BLOCK_NS, window_end_ns=end_ns, edge_time_ns=[end_ns - 1]
        )
        cas.header.stamp.sec, cas.header.stamp.nanosec = divmod(end_ns, 1_000_000_000)
        # Every array filled: rosbags reads an empty float64[] of Fast-CDR 2 (Jazzy)
        # 4 bytes short.
        one = [0.5]
        cmd = CoilCommand(
            current_1_a=one,
            current_2_a=one,
            voltage_ff_1_v=one,
            voltage_ff_2_v=one,
            flux_1_wb=one,
            flux_2_wb=one,
        )
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(end_ns, 1_000_000_000)
        t_cas = t0_ns + end_ns
        rec.write('/engine/cas', t_cas, serialize_message(cas))
        if delay_ms is not None:
            rec.write('/acm/coil_command', t_cas + round(delay_ms * 1e6), serialize_message(cmd))
    rec.close()
    return path


def test_latency_of_a_wall_clock_bag(tmp_path, capsys):
    delays = [2.0] * 98 + [9.0, None]  # one slow block, one without a command
    bag = _bag(tmp_path / 'wall', clock='wall', delays_ms=delays)
    assert main(['latency', str(bag), '--out', str(tmp_path / 'out')]) == 0
    out = capsys.readouterr().out
    assert 'over 99 blocks: median 2.0 ms' in out and 'max 9.0 ms' in out, out
    assert (tmp_path / 'out' / 'latency.json').exists()


@pytest.mark.parametrize(
    ('kw', 'needle'),
    [
        ({'clock': 'sim'}, 'its log times are sim time'),
        ({'clock': 'wall', 't0_ns': 0}, None),  # a sim clock, however the bag says it
        ({'clock': 'wall', 'stamp': 'header'}, 'header stamps'),
    ],
)
def test_a_bag_without_wall_clock_log_times_is_refused(tmp_path, capsys, kw, needle):
    bag = _bag(tmp_path / 'b', delays_ms=[1.0] * 5, **kw)
    if needle is None:  # the wall-clock default plus a sim clock: only the fallback sees it
        from acm_bag.replay import BagSource

        with BagSource(bag) as src:
            src.custom_data.pop('acm_tools.clock')
        text = (bag / 'metadata.yaml').read_text().replace('acm_tools.clock: wall', 'x: y')
        (bag / 'metadata.yaml').write_text(text)
        needle = 'its log times are sim time'
    assert main(['latency', str(bag), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_bad_bags_are_one_line_and_exit_2(tmp_path, capsys):
    junk = tmp_path / 'junk.yaml'
    junk.write_bytes(bytes(range(256)) * 4)
    (tmp_path / 'empty').mkdir()
    for path in (junk, tmp_path / 'missing', tmp_path / 'empty'):
        assert main(['latency', str(path), '--out', str(tmp_path / 'out')]) == 2
        err = capsys.readouterr().err
        assert err.startswith('acm-bench: ') and len(err.strip().splitlines()) == 1, err
    only_cas = _bag(tmp_path / 'cas_only', clock='wall', delays_ms=[None] * 3)
    assert main(['latency', str(only_cas), '--out', str(tmp_path / 'out')]) == 2
    assert 'no /engine/cas block with a matching' in capsys.readouterr().err
