"""Engine-order harmonics of the crank speed and the streaming Estimator, on synthetic edges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_engine import (
    RPM,
    TWO_PI,
    SyntheticEngine,
    firing_speed,
    run_through,
    runup_mean_speed,
    standard_coast_down,
    tooth_errors,
)

from acm_estimator.core import (
    Estimator,
    EstimatorSettings,
    HarmonicAnalyzer,
    Status,
    ToothErrorLearner,
    analyse_points,
    decode_edges,
    fit_window,
)

PHASE2 = 0.7  # phase of the firing-order ripple in every steady test [rad]


def _steady(
    rpm: float,
    amp: float,
    seconds: float,
    *,
    seed: int = 5,
    jitter_s: float = 0.5e-6,
    theta0: float = 1.0,
):
    harm = {2.0: (amp, PHASE2), 4.0: (0.3 * amp, -1.2), 6.0: (0.1 * amp, 2.0)}
    eng = SyntheticEngine.from_speed(
        firing_speed(rpm, harm),
        theta_start=theta0,
        theta_end=theta0 + seconds * rpm / 60.0 * TWO_PI,
    )
    cas, _, cam = eng.edges(errors_rad=tooth_errors(1), seed=seed, jitter_s=jitter_s)
    return eng, cas, cam


def _run(eng, cas, cam, **kw):
    table = kw.pop('tooth_table', None)
    est = Estimator(EstimatorSettings(**kw), tooth_table=table)
    res, dts = run_through(est, cas, cam, t_start_ns=int(cas[0]), t_end_ns=int(eng.t_end_s * 1e9))
    return est, [r for r in res if r.valid], dts


def _errors(
    results, amp: float, order_index: int = 0, phase: float = PHASE2, skip: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    rs = results[skip:]
    pe = np.degrees([math.remainder(r.speed_phase_rad[order_index] - phase, TWO_PI) for r in rs])
    ae = 100.0 * (np.array([r.speed_amplitude_rad_s[order_index] for r in rs]) / amp - 1.0)
    return pe, ae


@pytest.fixture(scope='module')
def learned():
    """The tooth table the Estimator learns by itself during a fuel-cut coast-down."""
    eng, cas, cam, truth = standard_coast_down()
    est = Estimator()
    run_through(
        est, cas, cam, t_start_ns=int(cas[0]), t_end_ns=int(eng.t_end_s * 1e9), fuel_cut=True
    )
    assert est.tables_learned == 0 and est.tooth_table is None  # applied when the cut ends
    est.process_block(
        [], [], int(eng.t_end_s * 1e9), int(eng.t_end_s * 1e9) + 10_000_000, fuel_cut=False
    )
    assert est.tables_learned == 1
    table = est.tooth_table
    rms = math.degrees(float(np.sqrt(np.mean((np.array(table.correction_rad) - truth) ** 2))))
    assert rms < 0.005
    return table


def test_fit_window_is_exact_on_clean_data_with_a_large_ripple():
    # 12 % ripple at idle: 1/w is far from linear in the ripple; no noise, no tooth error
    rpm, amp = 700.0, 9.0
    harm = {2.0: (amp, 0.4), 4.0: (3.0, -2.0)}
    eng = SyntheticEngine.from_speed(
        firing_speed(rpm, harm), theta_start=0.0, theta_end=3 * TWO_PI, step_deg=0.02
    )
    teeth = math.radians(270.0) + np.arange(58) * math.radians(6.0)
    th = np.sort((np.arange(4)[:, None] * TWO_PI + teeth[None, :]).ravel())
    th = th[(th > TWO_PI - 1e-9) & (th < 2 * TWO_PI + 1e-9)]  # one revolution, 59 edges
    assert th.size == 59
    t_ps = np.round(eng.time_at(th) * 1e12).astype(np.int64)  # ps, passed as "ns"
    fit = fit_window(t_ps, th, (2.0, 4.0, 6.0, 8.0))  # so speeds come out / 1000
    assert abs(fit.speed_mean_rad_s * 1000.0 / (rpm * RPM) - 1.0) < 1e-3
    a2 = fit.phasor[0] * 1000.0
    assert abs(abs(a2) / amp - 1.0) < 5e-4
    assert abs(math.degrees(math.remainder(np.angle(a2) - 0.4, TWO_PI))) < 0.02
    a4 = fit.phasor[1] * 1000.0
    assert abs(abs(a4) / 3.0 - 1.0) < 2e-3
    # without the nuisance orders the 1/w mixing products leak into order 2
    bare = fit_window(t_ps, th, (2.0,))
    assert abs(abs(bare.phasor[0] * 1000.0) / amp - 1.0) > 0.02


ACCURACY = [  # rpm, firing-order ripple [rad/s], windows averaged
    (750.0, 3.0, 1),
    (1500.0, 2.0, 4),
    (3000.0, 1.0, 32),
]


@pytest.mark.parametrize(('rpm', 'amp', 'n_avg'), ACCURACY)
def test_steady_speed_harmonic_accuracy_with_the_learned_table(learned, rpm, amp, n_avg):
    eng, cas, cam = _steady(rpm, amp, 3.0)
    _, ok, _ = _run(eng, cas, cam, tooth_table=learned, average_windows=n_avg)
    pe, ae = _errors(ok, amp, skip=n_avg)
    print(
        f'\n{rpm:.0f} rpm, A2 = {amp} rad/s, {n_avg} windows ({ok[-1].window_s:.3f} s): '
        f'phase error mean {pe.mean():+.3f} p95 {np.percentile(np.abs(pe), 95):.3f} '
        f'max {np.abs(pe).max():.3f} deg; amplitude error mean {ae.mean():+.3f} '
        f'p95 {np.percentile(np.abs(ae), 95):.3f} max {np.abs(ae).max():.3f} %'
    )
    assert np.percentile(np.abs(pe), 95) <= 1.0
    assert np.percentile(np.abs(ae), 95) <= 2.0
    assert abs(pe.mean()) <= 0.5 and abs(ae.mean()) <= 1.0


def test_accuracy_versus_averaging_and_tooth_table_at_3000rpm(learned):
    rpm, amp = 3000.0, 1.0
    eng, cas, cam = _steady(rpm, amp, 3.0)
    # the pitfall: per-tooth averages at steady firing speed (as if it were a fuel cut)
    naive = ToothErrorLearner(regress_compression=False, subtract_inertia=False)
    naive.add_points(decode_edges(cas, cam).points, fuel_cut=True)
    lines, p95 = [], {}
    for name, table in (('none', None), ('naive', naive.table()), ('learned', learned)):
        for n_avg in (1, 4, 16, 32):
            if name != 'learned' and n_avg not in (32,):
                continue
            _, ok, _ = _run(eng, cas, cam, tooth_table=table, average_windows=n_avg)
            pe, ae = _errors(ok, amp, skip=n_avg)
            p95[name, n_avg] = (np.percentile(np.abs(pe), 95), np.percentile(np.abs(ae), 95))
            lines.append(
                f'  table {name:7s} N={n_avg:2d} ({ok[-1].window_s:.3f} s): phase mean '
                f'{pe.mean():+7.3f} p95 {p95[name, n_avg][0]:6.3f} deg, amplitude mean '
                f'{ae.mean():+7.2f} p95 {p95[name, n_avg][1]:6.2f} %'
            )
    print(
        '\n3000 rpm, A2 = 1 rad/s, 1 us timer, 0.5 us jitter, 0.05 deg tooth errors:\n'
        + '\n'.join(lines)
    )
    assert p95['none', 32][1] > 4.0  # the wheel's errors alone: several %
    assert p95['naive', 32][1] > 50.0  # the naive table eats the firing order
    assert p95['learned', 32] < (1.0, 2.0)
    assert p95['learned', 1][0] > p95['learned', 4][0] > p95['learned', 32][0]


def test_runup_800_to_3000_rpm_in_10s_is_tracked(learned):
    th0, dur = 2.0, 10.0
    wm = runup_mean_speed(800, 3000, dur, th0)
    w0 = 800 * RPM

    def amp(w):
        return 3.0 * w0 / w  # 3 rad/s at 800 rpm, 0.8 at 3000

    def phs(w):
        return 0.7 + 0.4 * (w - w0) / (2200 * RPM)  # the phase drifts 23 deg

    def speed(theta):
        w = wm(theta)
        return w + amp(w) * np.cos(2 * theta + phs(w)) + 0.3 * amp(w) * np.cos(4 * theta - 1.0)

    alpha = 2200 * RPM / dur
    th_end = th0 + ((3000 * RPM) ** 2 - w0**2) / (2 * alpha)
    eng = SyntheticEngine.from_speed(speed, theta_start=th0, theta_end=th_end)
    cas, _, cam = eng.edges(errors_rad=tooth_errors(1), seed=4)
    _, ok, _dts = _run(eng, cas, cam, tooth_table=learned, average_windows=4)
    ts = np.array([r.stamp_ns for r in ok]) * 1e-9
    w_true = wm(eng.angle_at(ts))  # truth at the stamp (the window end)
    pe = np.degrees(
        np.angle(np.exp(1j * (np.array([r.speed_phase_rad[0] for r in ok]) - phs(w_true))))
    )
    ae = 100.0 * (np.array([r.speed_amplitude_rad_s[0] for r in ok]) / amp(w_true) - 1.0)
    se = 100.0 * (np.array([r.speed_rad_s for r in ok]) / w_true - 1.0)
    print(
        f'\nrun-up 800->3000 rpm in 10 s, 4 windows: {len(ok)} estimates, phase error rms '
        f'{np.sqrt(np.mean(pe**2)):.2f} max {np.abs(pe).max():.2f} deg, amplitude error rms '
        f'{np.sqrt(np.mean(ae**2)):.2f} max {np.abs(ae).max():.2f} %, mean speed error max '
        f'{np.abs(se).max():.3f} %'
    )
    assert (ts[-1] - ts[0]) > 9.5 and len(ok) > 600
    assert np.abs(pe).max() <= 3.0
    assert np.abs(se).max() < 0.2


def test_an_estimate_every_firing_event_stamped_at_the_tdc_edge(learned):
    eng, cas, cam = _steady(1500.0, 2.0, 1.0)
    _est, ok, _ = _run(eng, cas, cam, tooth_table=learned)
    stamps = np.array([r.stamp_ns for r in ok])
    ang = np.array([r.crank_angle_rad for r in ok])
    tdc = np.mod(ang + 0.1, math.pi) - 0.1  # distance to the nearest TDC
    assert np.all(np.abs(tdc) < math.radians(0.5))
    d_ang = np.mod(np.diff(ang), 4 * math.pi)
    np.testing.assert_allclose(d_ang, math.pi, atol=math.radians(0.5))
    assert set((cas + 500).tolist()) >= set(stamps.tolist())  # stamps are edge times
    true_ang = np.mod(eng.angle_at(stamps * 1e-9), 4 * math.pi)
    err = np.degrees(np.abs(np.angle(np.exp(1j * (ang - true_ang)))))
    assert err.max() < 0.05
    for r in ok:
        assert r.frequency_hz[0] == pytest.approx(2 * 1500 / 60, rel=2e-3)
        assert r.speed_rpm == pytest.approx(1500, rel=2e-3)
        assert r.window_s == pytest.approx(60 / 1500, rel=1e-2)
        assert r.status == Status.OK and r.valid
        assert math.isnan(r.amplitude_n[0])  # no gain map


def test_optional_orders_4_and_6(learned):
    eng, cas, cam = _steady(1500.0, 2.0, 2.0)
    _, ok, _ = _run(eng, cas, cam, tooth_table=learned, orders=(2.0, 4.0, 6.0), average_windows=4)
    assert ok[0].orders == (2.0, 4.0, 6.0)
    for i, (amp, ph) in enumerate(((2.0, PHASE2), (0.6, -1.2), (0.2, 2.0))):
        pe, ae = _errors(ok, amp, order_index=i, phase=ph, skip=4)
        print(
            f'\norder {2 * (i + 1)} at 1500 rpm: phase error mean {pe.mean():+.2f} deg, '
            f'amplitude error mean {ae.mean():+.2f} %'
        )
        assert abs(pe.mean()) < 1.0 * (i + 1) ** 2 and abs(ae.mean()) < 2.0 * (i + 1) ** 2


def test_quality_falls_with_noise_and_is_partial_after_a_relock(learned):
    eng, cas, cam = _steady(3000.0, 1.0, 1.0)
    _, clean, _ = _run(eng, cas, cam, tooth_table=learned)
    eng, cas, cam = _steady(3000.0, 1.0, 1.0, jitter_s=5e-6)
    _, noisy, _ = _run(eng, cas, cam, tooth_table=learned)
    q_clean = np.median([r.quality[0] for r in clean])
    q_noisy = np.median([r.quality[0] for r in noisy])
    assert q_clean > 0.8 and q_noisy < 0.5 * q_clean
    eng, cas, cam = _steady(1500.0, 2.0, 1.0)
    cas = np.delete(cas, 58 * 10)  # a missed tooth: relock, then averaging starts again
    _, ok, _ = _run(eng, cas, cam, tooth_table=learned, average_windows=4)
    q = [r.quality[0] for r in ok]
    assert min(q) < 0.3 and max(q) > 0.95


def test_status_results_while_not_locked():
    eng, cas, cam = _steady(1500.0, 2.0, 0.5)
    est = Estimator()
    res, _ = run_through(
        est,
        cas,
        cam,
        t_start_ns=int(cas[0]) - 20_000_000,
        t_end_ns=int(eng.t_end_s * 1e9) + 50_000_000,
    )
    first = res[0]
    assert not first.valid and first.status == Status.NO_SIGNAL
    assert math.isnan(first.speed_amplitude_rad_s[0]) and first.quality == (0.0,)
    assert Status.SYNCING in {r.status for r in res}
    assert res[-1].status == Status.NO_SIGNAL and est.fault_counts['dropout'] == 1
    st = est.crank_state_at(int(cas[-1]))
    assert not st.valid


@pytest.mark.parametrize('rpm', [750.0, 3000.0, 6500.0])
def test_per_block_compute_time(learned, rpm):
    eng, cas, cam = _steady(rpm, 1.0, 1.5)
    _, _ok, dts = _run(
        eng, cas, cam, tooth_table=learned, orders=(2.0, 4.0, 6.0), average_windows=8
    )
    med, p99 = np.median(dts) * 1e3, np.percentile(dts, 99) * 1e3
    print(
        f'\ncompute per 10 ms block at {rpm:.0f} rpm (orders 2, 4, 6, 8 windows averaged): '
        f'median {med:.3f} ms, 99th percentile {p99:.3f} ms, {len(dts)} blocks'
    )
    assert med < 3.0


def test_batch_analysis_equals_the_streaming_one():
    _eng, cas, cam = _steady(2400.0, 1.5, 1.0)
    track = decode_edges(cas, cam)
    settings = EstimatorSettings(average_windows=3)
    batch = analyse_points(track.points, settings=settings)
    stream = HarmonicAnalyzer(settings)
    pieces = []
    for lo in range(0, len(track.points), 17):  # points handed over in odd-sized chunks
        sl = slice(lo, lo + 17)
        part = type(track.points)(
            *(
                getattr(track.points, f)[sl]
                for f in ('t_ns', 'theta_rad', 'tooth', 'revolution', 'epoch')
            )
        )
        pieces += stream.add_points(part)
    assert len(batch) == len(pieces) > 70
    assert batch == pieces
