"""acm-bench messages: the floor the graph's messages set (pure arithmetic on the two JSONs)
and its command line."""

from __future__ import annotations

import pytest

from acm_tools.bench import main
from acm_tools.bench.messages import message_floor


def _profile(blocks: int, calls: dict[str, tuple[int, int]]) -> dict:
    nodes = {
        name: {
            'top': [
                {'function': '~ <built-in method rclpy._rclpy_pybind11.spin_once>', 'calls': s},
                {'function': '~ <built-in method rclpy._rclpy_pybind11.publish>', 'calls': p},
                {'function': 'node.py:1 other', 'calls': 7},
            ]
        }
        for name, (p, s) in calls.items()
    }
    return {'blocks': blocks, 'nodes': nodes}


def _messages(*rows: tuple[float, float, float]) -> dict:
    cases = [{'publish_us': p, 'take_us': t, 'dds_threads_us': d} for p, t, d in rows]
    return {'cases': cases, 'cpu_count': 2}


def test_the_floor_takes_the_cheapest_message_for_every_publish_and_take():
    prof = _profile(100, {'a': (300, 500), 'b': (200, 100)})  # 5 publishes, 6 spins a block
    msgs = _messages((100.0, 150.0, 80.0), (120.0, 140.0, 90.0))
    f = message_floor(msgs, prof)
    assert f['publishes_per_block'] == pytest.approx(5.0)
    assert f['spins_per_block'] == pytest.approx(6.0)
    # 5 x (100 + 80) + 6 x 140 us = 1.74 ms; 2 cores x 10 ms / 1.74 ms
    assert f['cpu_ms_per_block'] == pytest.approx(1.74)
    assert f['max_realtime_factor'] == pytest.approx(20.0 / 1.74)


def test_no_floor_without_the_call_counts_or_the_costs():
    prof = _profile(100, {'a': (300, 500)})
    prof['nodes']['a']['top'] = prof['nodes']['a']['top'][1:]  # (a profile without spin_once)
    assert message_floor(_messages((1.0, 1.0, 1.0)), prof) is None
    assert message_floor({'cases': []}, _profile(100, {'a': (1, 1)})) is None


def test_a_count_out_of_range_is_one_line_and_exit_2(capsys, tmp_path):
    assert main(['messages', '--count', '5', '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['acm-bench: --count 5: expected 10 to 1000000 messages']
    assert not (tmp_path / 'messages.json').exists()
