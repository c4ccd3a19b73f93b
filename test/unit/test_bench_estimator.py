"""acm-bench estimator: the segment averaging and error statistics, and a short run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_tools.bench.estimator import bench_estimator
from acm_tools.bench.estimator_geometry import bench_geometry
from acm_tools.bench.estimator_stats import error_stats, segment_phasors, timer_bound
from acm_tools.bench.estimator_tables import geometry_table, markdown_table, wheels_table
from acm_tools.bench.estimator_wheels import CONDITIONS, bench_wheels

F0 = 10.0 * np.exp(1j * math.radians(30.0))


def _windows(n=100, hop_ns=10_000_000, length_ns=20_000_000):
    end = length_ns + hop_ns * np.arange(n, dtype=np.int64)
    return end - length_ns, end


def test_known_error_is_returned_at_every_averaging_time():
    start, end = _windows()
    est = np.full(len(end), F0 * 1.02 * np.exp(1j * math.radians(1.0)))
    for seg in (None, 0.1, 0.25, 'all'):
        s = segment_phasors(start, end, est, lambda a, b: F0, t_from_s=0.0, t_to_s=1.1, seg_s=seg)
        st = error_stats(s['est'], s['true'])
        assert st['amplitude_bias_pct'] == pytest.approx(2.0, abs=1e-9)
        assert st['amplitude_rms_pct'] == pytest.approx(2.0, abs=1e-9)
        assert st['phase_bias_deg'] == pytest.approx(1.0, abs=1e-9)
        assert st['phase_p95_deg'] == pytest.approx(1.0, abs=1e-9)
        assert st['complex_rms_pct'] == pytest.approx(
            100 * abs(1.02 * np.exp(1j * math.radians(1.0)) - 1), abs=1e-9
        )
    # 0.1 s segments over [0, 1.1) s, a window ending every 10 ms from 20 ms to 1010 ms
    s = segment_phasors(start, end, est, lambda a, b: F0, t_from_s=0.0, t_to_s=1.1, seg_s=0.1)
    assert s['n'].tolist() == [8] + [10] * 9 + [2]
    assert s['span_s'][1] == pytest.approx(0.11)


def test_truth_is_taken_over_the_span_of_the_averaged_windows():
    # the true amplitude grows linearly in time; estimates that follow it exactly
    start, end = _windows(n=200)

    def truth(t0, t1):
        return F0 * (1.0 + 0.5 * (t0 + t1) * 0.5e-9)

    est = np.array([truth(a, b) for a, b in zip(start, end, strict=True)])
    for seg in (None, 0.2, 'all'):
        s = segment_phasors(start, end, est, truth, t_from_s=0.05, t_to_s=2.0, seg_s=seg)
        st = error_stats(s['est'], s['true'])
        assert st['amplitude_max_pct'] < 1e-9
        assert st['phase_max_deg'] < 1e-9
    # against the truth of the stamps' span instead, the same estimates would be off
    s = segment_phasors(
        start, end, est, lambda a, b: truth(b, b), t_from_s=0.05, t_to_s=2.0, seg_s=0.2
    )
    assert error_stats(s['est'], s['true'])['amplitude_rms_pct'] > 0.1


def test_noise_averages_down_and_complex_error_against_a_typical_amplitude():
    rng = np.random.default_rng(3)
    start, end = _windows(n=1000)
    est = F0 + 0.5 * (rng.standard_normal(len(end)) + 1j * rng.standard_normal(len(end)))
    rms = [
        error_stats(
            **_pair(
                segment_phasors(
                    start, end, est, lambda a, b: F0, t_from_s=0.0, t_to_s=10.0, seg_s=seg
                )
            )
        )['complex_rms_pct']
        for seg in (None, 0.1, 1.0)
    ]
    assert rms[0] == pytest.approx(100 * 0.5 * math.sqrt(2) / 10, rel=0.1)
    assert rms[0] > 2.5 * rms[1] > 2.5 * 2.5 * rms[2]
    # a tiny true amplitude: relative error huge, against the typical amplitude it is not
    st = error_stats(np.array([0.2 + 0j]), np.array([0.1 + 0j]), ref_amp=10.0)
    assert st['complex_max_pct'] == pytest.approx(1.0)
    assert error_stats(np.array([0.2 + 0j]), np.array([0.1 + 0j]))[
        'complex_max_pct'
    ] == pytest.approx(100.0)


def _pair(s):
    return {'est': s['est'], 'true': s['true']}


def test_short_benchmark_at_1500_rpm_has_finite_small_errors():
    res = bench_estimator(
        points=['steady 1500 rpm'],
        settle_s=0.5,
        measure_s=1.5,
        runup=False,
        averaging=(None, 0.5, 'all'),
        log=lambda *_: None,
        wheels=False,
        geometry=False,
    )
    row = res['points']['steady 1500 rpm']
    # the high-passed truth matches the raw demodulation over the whole interval
    assert row['truth']['difference_pct'] < 1.0
    for v in ('learned', 'none'):
        rows = row['accuracy'][v]
        assert [r['averaging_s'] for r in rows] == [None, 0.5, 'all']
        for r in rows:
            for k in ('amplitude_rms_pct', 'phase_rms_deg', 'complex_rms_pct'):
                assert math.isfinite(r[k]), (v, r['averaging_s'], k)
        assert rows[0]['segments'] > 50 and rows[-1]['segments'] == 1
        lk = row['lock'][v]
        assert 0.5 < lk['at_start_cycles'] < 3.0 and lk['sweep_max_cycles'] < 3.0
        c = row['compute'][v]
        assert c['blocks'] > 100 and 0 < c['median_ms'] <= c['p99_ms']
    # a sign or convention slip would put the phase tens of degrees off
    whole = row['accuracy']['learned'][-1]
    assert abs(whole['phase_bias_deg']) < 3.0 and abs(whole['amplitude_bias_pct']) < 5.0
    text = markdown_table(res)
    assert 'steady 1500 rpm' in text and 'one window' in text


def test_timer_bound_of_a_known_ripple():
    from acm_tools.bench.estimator_sim import Run

    w = 2 * math.pi * 25.0  # 1500 rev/min [rad/s]
    a = math.radians(0.14)  # firing-order angle ripple
    t_ns = np.arange(0, 2_000_000_000, 50_000).astype(float)
    t = t_ns * 1e-9
    theta = w * t + a * np.cos(2 * w * t + 0.4)
    run = Run(t_ns, t * 0, theta, t * 0 + 1500.0, [], {}, {}, {}, {}, {}, {}, {}, t * 0, None)
    b = timer_bound(run, 0.1, 1.9, timer_ns=10_000, average_s=0.2, edges=58)
    sigma = 10e-6 / math.sqrt(12) * w
    n = 0.2 * 25.0 * 58
    assert b['ripple_deg'] == pytest.approx(0.14, rel=0.01)
    assert b['edges'] == pytest.approx(n, rel=1e-3)
    assert b['amplitude_rms_pct'] == pytest.approx(100 * sigma / a * math.sqrt(2 / n), rel=0.02)
    assert b['phase_rms_deg'] == pytest.approx(
        math.degrees(sigma / (a * math.sqrt(n / 2))), rel=0.02
    )
    b1 = timer_bound(run, 0.1, 1.9, timer_ns=1_000, average_s=0.2, edges=58)
    assert b1['phase_rms_deg'] == pytest.approx(b['phase_rms_deg'] / 10, rel=1e-6)


def test_short_wheel_bench_10us_rough_wheel_no_false_fault_and_a_learned_table():
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file

    cond = [c for c in CONDITIONS if c[1] == 10_000 and c[3] > 0]
    rows = bench_wheels(
        gain_map=load_gain_map(default_gain_map_file()),
        log=lambda *_: None,
        settle_s=0.5,
        measure_s=1.0,
        sweep_s=0.3,
        conditions=cond,
        points=['steady 3000 rpm'],
    )
    (row,) = rows
    lr = row['learning']
    assert lr['revolutions'] >= 100
    assert lr['residual_rms_deg'] < 0.1 * lr['wheel_rms_deg']
    pt = row['points']['steady 3000 rpm']
    assert pt['faults'] == {'learned': {}, 'none': {}}
    assert pt['sweep']['wheels_with_faults'] == 0
    for v in ('learned', 'none'):
        d = pt['variants'][v]
        assert 95.0 <= d['valid_windows_pct'] <= 100.0
        assert d['lock_at_start_cycles'] < 3.0
    assert abs(pt['variants']['learned']['whole']['phase_bias_deg']) < 3.0
    avg = pt['variants']['learned']['averaged']
    assert avg['segments'] == 5  # 0.2 s averages over the 1 s judged
    # each 0.2 s average takes about 5 windows: well inside one window's scatter (11 deg)
    assert 0.0 < avg['phase_p95_deg'] < 12.0 and avg['amplitude_p95_pct'] > 0.0
    # The 10 us timer's bound there: the engine's firing-order ripple is near 0.08 deg,
    # one edge's quantization 0.05 deg (docs/engine_model.md).
    b = pt['timer_bound']
    assert 0.06 < b['ripple_deg'] < 0.10 and abs(b['edge_sigma_deg'] - 0.052) < 0.002
    assert 2.5 < b['amplitude_rms_pct'] < 6.0 and 1.5 < b['phase_rms_deg'] < 3.5
    text = '\n'.join(wheels_table(rows))
    assert '10 us, 0.08 deg + 0.1 deg run-out' in text and 'steady 3000 rpm' in text
    assert f'{avg["amplitude_p95_pct"]:.1f} / {avg["phase_p95_deg"]:.2f}' in text


def test_second_engine_default_geometry_is_off_at_3000_rpm_and_close_at_idle():
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file

    res = bench_geometry(
        gain_map=load_gain_map(default_gain_map_file()),
        log=lambda *_: None,
        settle_s=0.5,
        measure_s=1.0,
        points=['idle D 750 rpm', 'steady 3000 rpm'],
        rpm_grid=[700.0, 750.0, 800.0, 2900.0, 3000.0],
        load_grid=[0.1, 0.2, 0.4],
    )
    assert set(res['learning']['revolutions'].values()) == {400}
    # the two tables differ by the inertia patterns' difference (0.004 deg RMS), not more
    assert 0.002 < res['learning']['table_difference_rms_deg'] < 0.008
    idle = res['points']['idle D 750 rpm']['default_vs_true']
    fast = res['points']['steady 3000 rpm']['default_vs_true']
    assert idle['segments'] == fast['segments'] == 5
    # measured with 4 s: +0.43 % at idle, -11.7 % at 3000 rev/min (docs/engine_model.md)
    assert 0.2 < idle['amplitude_mean_pct'] < 0.7
    assert -14.0 < fast['amplitude_mean_pct'] < -9.0
    for p in res['points'].values():
        assert p['faults'] == {'true geometry': {}, 'default geometry': {}, 'own map': {}}
    # the shipped map is the 2.0 l engine's: about +52 % on this one; its own in-situ map,
    # calibrated on another car of the model, brings idle within 2 % and 1.5 deg
    shipped = res['points']['idle D 750 rpm']['vs_truth']['true geometry']
    own = res['points']['idle D 750 rpm']['vs_truth']['own map']
    assert shipped['amplitude_bias_pct'] > 40.0
    assert abs(own['amplitude_bias_pct']) < 2.0 and abs(own['phase_bias_deg']) < 1.5
    text = '\n'.join(geometry_table(res))
    assert 'steady 3000 rpm' in text and 'stroke 0.0815 m' in text
