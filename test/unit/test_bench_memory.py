"""acm-bench memory: the growth fit, the flat verdict, the sim-time map and the table."""

from __future__ import annotations

import json
import math
import random

import pytest

from acm_tools.bench.memory import (
    FLAT_MB_PER_10MIN,
    growth_mb_per_10min,
    memory_table,
    sim_time_map,
    summarize_node,
    write_outputs,
)


def _samples(
    slope_mb_per_10min: float, *, duration_s=600.0, step_s=3.0, base=120.0, noise_mb=0.0, seed=1
):
    rnd = random.Random(seed)
    n = int(duration_s / step_s) + 1
    out = [(None, 40.0), (None, 90.0)]  # start-up, before the first block: no sim time
    for k in range(n):
        t = k * step_s
        out.append((t, base + slope_mb_per_10min * t / 600.0 + rnd.gauss(0.0, noise_mb)))
    return out


def test_fit_returns_the_known_slope():
    t = [0.0, 100.0, 200.0, 300.0, 400.0]
    assert growth_mb_per_10min(t, [5.0 + 0.01 * x for x in t]) == pytest.approx(6.0)
    assert growth_mb_per_10min(t, [7.0] * 5) == pytest.approx(0.0)
    assert math.isnan(growth_mb_per_10min([1.0, 2.0], [1.0, 2.0]))
    assert math.isnan(growth_mb_per_10min([3.0, 3.0, 3.0], [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError):
        growth_mb_per_10min([1.0, 2.0, 3.0], [1.0, 2.0])


def test_growth_is_reported_and_not_flat():
    fig = summarize_node(_samples(10.0, noise_mb=0.3), duration_s=600.0)
    assert fig['growth_mb_per_10min'] == pytest.approx(10.0, abs=0.5)
    assert fig['flat'] is False
    assert fig['warmup_rss_mb'] == pytest.approx(121.0, abs=1.5)  # at 60 s
    assert fig['end_rss_mb'] == pytest.approx(130.0, abs=1.5)
    assert fig['peak_rss_mb'] >= fig['end_rss_mb']
    assert fig['under_goal'] is True


def test_constant_memory_with_page_noise_is_flat():
    fig = summarize_node(_samples(0.0, noise_mb=0.5), duration_s=600.0)
    assert abs(fig['growth_mb_per_10min']) < FLAT_MB_PER_10MIN
    assert fig['flat'] is True


def test_fit_uses_only_the_second_half():
    # fast growth while warming up, then constant: flat
    s = [(t, 100.0 + min(t, 200.0) * 0.2) for t in range(0, 601, 3)]
    fig = summarize_node(s, duration_s=600.0)
    assert fig['growth_mb_per_10min'] == pytest.approx(0.0, abs=1e-9)
    assert fig['flat'] is True


def test_peak_counts_start_up_and_the_goal():
    s = [(None, 210.0)] + [(float(t), 140.0) for t in range(0, 601, 10)]
    fig = summarize_node(s, duration_s=600.0)
    assert fig['peak_rss_mb'] == 210.0
    assert fig['under_goal'] is False
    assert fig['end_rss_mb'] == 140.0


def test_no_timed_samples_gives_no_verdict():
    fig = summarize_node([(None, 50.0), (None, 60.0)], duration_s=600.0)
    assert fig['peak_rss_mb'] == 60.0
    assert fig['flat'] is None and fig['growth_mb_per_10min'] is None
    with pytest.raises(ValueError):
        summarize_node([], duration_s=600.0)


def test_sim_time_from_the_engine_log():
    log = (
        '[INFO] [1000.000000000] [engine_sim]: engine_sim: scenario idle_d, blocks of '
        "10 ms, waiting for ['/mount_sim']\n"
        '[INFO] [1400.000000000] [engine_sim]: engine_sim: simulated 600.000 s in 400.000 '
        's wall (1.50x real time), 0 deadline misses\n'
    )
    to_sim = sim_time_map(log, duration_s=600.0, first_epoch=990.0, last_epoch=1401.0)
    assert to_sim(999.0) is None
    assert to_sim(1000.0) == pytest.approx(0.0)
    assert to_sim(1200.0) == pytest.approx(300.0)
    assert to_sim(1500.0) == pytest.approx(600.0)
    # without the log lines: linear over the sampled span
    to_sim = sim_time_map('', duration_s=60.0, first_epoch=10.0, last_epoch=70.0)
    assert to_sim(40.0) == pytest.approx(30.0)


def test_table_and_outputs(tmp_path):
    nodes = {
        'engine_sim': summarize_node(_samples(0.0), duration_s=600.0),
        'controller': summarize_node(_samples(6.0), duration_s=600.0),
    }
    for n in nodes.values():
        n.update(end_uss_mb=80.0, end_pss_mb=100.0, cpu_s=12.0, exit_code=0)
    res = {
        'sim_time_s': 600.0,
        'loop_wall_s': 400.0,
        'realtime_factor': 1.5,
        'deadline_misses': 0,
        'warmup_fraction': 0.1,
        'flat_threshold_mb_per_10min': FLAT_MB_PER_10MIN,
        'goal_mb': 150.0,
        'nodes': nodes,
        'samples': [
            ('engine_sim', None, 50.0, 20.0, 30.0),
            ('engine_sim', 1.5, 120.0, 80.0, 100.0),
        ],
    }
    text = memory_table(res)
    assert '| engine_sim | 120 |' in text
    assert 'NOT flat: controller' in text
    assert 'met by every node' in text
    assert 'Disturbed' not in text
    res['log_warnings'] = {
        'engine_sim': {'count': 0, 'first': []},
        'mount_sim': {'count': 1, 'first': ['[WARN] [1.0] [mount_sim]: x']},
    }
    assert 'Disturbed run' in memory_table(res) and 'mount_sim (1)' in memory_table(res)
    js, cs = write_outputs(res, tmp_path)
    assert 'samples' not in json.loads(js.read_text())
    assert cs.read_text().splitlines() == [
        'node,sim_s,rss_mb,uss_mb,pss_mb',
        'engine_sim,,50.00,20.00,30.00',
        'engine_sim,1.50,120.00,80.00,100.00',
    ]
