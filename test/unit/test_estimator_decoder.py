"""Crank decoding (60-2 + cam) and tooth-error learning of acm_estimator, on synthetic edges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_engine import (
    TWO_PI,
    SyntheticEngine,
    blocks,
    firing_speed,
    standard_coast_down,
    tooth_errors,
)

from acm_estimator.core import (
    FAULT_KINDS,
    CrankDecoder,
    EstimatorSettings,
    LearningError,
    Status,
    ToothErrorLearner,
    ToothTable,
    ToothTableError,
    decode_edges,
    inertia_angle_pattern,
    inertia_speed_ripple,
    load_tooth_table,
    save_tooth_table,
)
from acm_estimator.core.tooth_learning import EngineGeometry, crank_inertia

HALF_TICK = 500  # the decoder adds half of the default 1 us timer tick


def _engine(
    rpm: float, revs: float = 20.0, theta0: float = 1.0, amp: float = 2.0, seed: int = 3
) -> tuple[SyntheticEngine, np.ndarray, np.ndarray, np.ndarray]:
    eng = SyntheticEngine.from_speed(
        firing_speed(rpm, {2.0: (amp, 0.7), 4.0: (0.3 * amp, -1.0)}),
        theta_start=theta0,
        theta_end=theta0 + revs * TWO_PI,
    )
    cas, ang, cam = eng.edges(errors_rad=tooth_errors(1), seed=seed)
    return eng, cas, ang, cam


def _feed(dec: CrankDecoder, cas, cam, t0: int, t1: int, block_ns: int = 10_000_000):
    """Run the decoder; returns the points and (block end, status) per block."""
    pts, stats = [], []
    for a, b, ws, we in blocks(cas, cam, t_start_ns=t0, t_end_ns=t1, block_ns=block_ns):
        out = dec.process_block(a, b, ws, we)
        pts.append(out.points)
        stats.append((we, out.status))
    return pts, stats


def _check_points(pts, cas_real, ang_real, tol_deg: float) -> int:
    """Every reported point is a real edge with its true cycle angle; returns the count."""
    lookup = dict(zip((cas_real + HALF_TICK).tolist(), ang_real.tolist(), strict=True))
    n = 0
    for p in pts:
        for t, th in zip(p.t_ns.tolist(), p.theta_rad.tolist(), strict=True):
            assert t in lookup, f'reported edge at {t} ns is not a real tooth edge'
            err = math.remainder(th - lookup[t], 4.0 * math.pi)
            assert abs(math.degrees(err)) < tol_deg, f'angle off by {math.degrees(err):.3f} deg'
            n += 1
    return n


def _first_ok_cycles(stats, first_edge_ns: int, rpm: float) -> float:
    we = next(we for we, st in stats if st == Status.OK)
    return (we - first_edge_ns) * 1e-9 * rpm / 120.0


@pytest.mark.parametrize('rpm', [750.0, 3000.0])
@pytest.mark.parametrize('theta0', [0.3, 2.9, 5.0, 8.1, 11.7])
def test_locks_within_two_cycles_with_true_angles(rpm, theta0):
    eng, cas, ang, cam = _engine(rpm, revs=12, theta0=theta0)
    dec = CrankDecoder()
    pts, stats = _feed(dec, cas, cam, int(cas[0]) - 3_000_000, int(eng.t_end_s * 1e9))
    assert stats[0][1] in (Status.NO_SIGNAL, Status.SYNCING)
    assert _first_ok_cycles(stats, int(cas[0]), rpm) <= 2.0
    # without a tooth table the angle is off by the wheel's own pitch error only (0.05 deg rms)
    assert _check_points(pts, cas, ang, tol_deg=0.25) > 8 * 58
    assert sum(dec.fault_counts.values()) == 0


def test_tooth_table_removes_the_pitch_error_from_the_angles():
    err = tooth_errors(1)
    eng, cas, ang, cam = _engine(1500.0, revs=8)
    table = ToothTable(tuple(err - err.mean()))
    pts, _ = _feed(CrankDecoder(tooth_table=table), cas, cam, int(cas[0]), int(eng.t_end_s * 1e9))
    # what is left: the mean of the errors (a shift of tooth 0 no speed signal can see)
    # and the half-tick timer offset of each edge time
    _check_points(pts, cas, ang - err.mean(), tol_deg=0.01)


def test_block_size_does_not_change_the_decoded_points():
    eng, cas, _ang, cam = _engine(2000.0, revs=10)
    t1 = int(eng.t_end_s * 1e9)
    ref = None
    for block_ns in (1_000_000, 10_000_000, 37_000_000):
        tr = decode_edges(cas, cam, block_ns=block_ns, start_ns=int(cas[0]), end_ns=t1)
        got = (tr.points.t_ns, tr.points.theta_rad)
        if ref is None:
            ref = got
        else:
            np.testing.assert_array_equal(got[0], ref[0])
            np.testing.assert_allclose(got[1], ref[1], atol=1e-12)


def test_crank_state_interpolates_between_teeth_and_extrapolates():
    err = tooth_errors(1)
    eng, cas, _ang, cam = _engine(750.0, revs=16, amp=3.0)
    dec = CrankDecoder(tooth_table=ToothTable(tuple(err - err.mean())))
    rng = np.random.default_rng(0)
    inside, ahead, snap = [], [], []
    t_end = int(eng.t_end_s * 1e9) - 30_000_000
    for a, b, ws, we in blocks(cas, cam, t_start_ns=int(cas[0]), t_end_ns=t_end):
        dec.process_block(a, b, ws, we)
        if not dec.locked or dec._h_t.size < 20:
            continue
        tq = rng.integers(dec._h_t[0], dec._h_t[-1], 10)
        ang_q, _, known, extra = dec.angle_speed_at(tq)
        assert known.all() and not extra.any()
        true = eng.angle_at(tq * 1e-9) - err.mean()
        inside += [math.remainder(x, 4 * math.pi) for x in ang_q - true]
        i = np.searchsorted(dec._h_t, tq) - 1  # snapping to the last edge, for comparison
        snap += [math.remainder(x, 4 * math.pi) for x in dec._h_th[i] - true]
        st = dec.crank_state_at(we + 10_000_000)
        assert st.valid and st.extrapolated
        ahead.append(
            math.remainder(
                st.angle_rad - eng.angle_at((we + 1e7) * 1e-9) + err.mean(), 4 * math.pi
            )
        )
    inside_deg = np.degrees(np.abs(inside))
    print(
        f'\ncrank angle between teeth at 750 rpm: max {inside_deg.max():.4f} deg '
        f'(snapping to the last edge: {np.degrees(np.abs(snap)).max():.2f} deg); '
        f'extrapolated 10 ms past the block: max {np.degrees(np.abs(ahead)).max():.2f} deg'
    )
    assert inside_deg.max() < 0.05
    assert np.degrees(np.abs(ahead)).max() < 3.0
    st = dec.crank_state_at(int(eng.t_end_s * 1e9) + int(0.2e9))
    assert not st.valid and math.isnan(st.angle_rad)


# ------------------------------------------------------------------------------- faults
def _relock_after(stats, t_fault: int, rpm: float) -> float:
    after = [(we, st) for we, st in stats if we > t_fault]
    bad = next(i for i, (_, st) in enumerate(after) if st != Status.OK)
    ok = next(we for we, st in after[bad:] if st == Status.OK)
    return (ok - t_fault) * 1e-9 * rpm / 120.0


@pytest.mark.parametrize('fault', ['missed_tooth', 'extra_edge', 'dropout', 'cam_mismatch'])
def test_edge_faults_drop_the_lock_and_resync(fault):
    rpm = 1500.0
    eng, cas, ang, cam = _engine(rpm, revs=24)
    i = 58 * 8 + 20
    t_fault = int(cas[i])
    real_cas, real_ang = cas, ang
    if fault == 'missed_tooth':
        cas = np.delete(cas, i)
    elif fault == 'extra_edge':
        cas = np.insert(cas, i + 1, (cas[i] + cas[i + 1]) // 2 + 123)
    elif fault == 'dropout':
        keep = (cas < t_fault) | (cas > t_fault + 30_000_000)
        cas = cas[keep]
    else:  # a cam edge one revolution away from where it belongs (270 deg instead of 630)
        r270 = math.radians(270)
        wrong = 4 * math.pi * round((ang[i] - r270) / (4 * math.pi)) + r270
        t_fault = int(eng.time_at(np.array([wrong]))[0] * 1e9)
        cam = np.sort(np.append(cam, t_fault))
    dec = CrankDecoder()
    pts, stats = _feed(dec, cas, cam, int(cas[0]), int(eng.t_end_s * 1e9))
    assert dec.fault_counts[fault] >= 1, dec.fault_counts
    assert {st for _, st in stats if _ > t_fault} & {Status.FAULT, Status.NO_SIGNAL}
    assert _relock_after(stats, t_fault, rpm) <= 2.5
    _check_points(pts, real_cas, real_ang, tol_deg=0.25)


def test_random_noise_edges_and_missed_teeth_never_give_a_wrong_angle():
    rpm = 2000.0
    eng, cas, ang, cam = _engine(rpm, revs=120, amp=3.0)
    rng = np.random.default_rng(7)
    drop = rng.choice(np.arange(300, cas.size - 300), 12, replace=False)
    noise = rng.integers(int(cas[300]), int(cas[-300]), 12)
    bad_cas = np.unique(np.concatenate([np.delete(cas, drop), noise]))
    dec = CrankDecoder()
    pts, worst = [], 0.0
    for a, b, ws, we in blocks(
        bad_cas, cam, t_start_ns=int(cas[0]), t_end_ns=int(eng.t_end_s * 1e9) - 20_000_000
    ):
        pts.append(dec.process_block(a, b, ws, we).points)
        st = dec.crank_state_at(we)
        if st.valid:  # a miscount would be 6 deg off, a wrong revolution 360 deg
            err = math.remainder(st.angle_rad - eng.angle_at(we * 1e-9), 4 * math.pi)
            worst = max(worst, abs(math.degrees(err)))
    assert worst < 2.0
    n = _check_points(pts, cas, ang, tol_deg=0.25)
    faults = dec.fault_counts
    print(f'\n24 injected faults: {faults}; {n} of {cas.size} edges reported')
    assert faults['missed_tooth'] + faults['extra_edge'] + faults['gap_mismatch'] >= 20
    assert n > 0.6 * cas.size


@pytest.mark.parametrize(
    'case',
    [
        'miss_tooth0',
        'miss_tooth1',
        'miss_tooth56',
        'miss_tooth57',
        'noise_end_of_gap',
        'noise_start_of_gap',
        'noise_after_tooth',
    ],
)
def test_faults_next_to_the_gap_are_caught(case):
    eng, cas, ang, cam = _engine(3000.0, revs=16)
    first0 = (
        58 * 6 + int(np.argmax(np.diff(cas[58 * 6 : 58 * 8]) > 2 * np.median(np.diff(cas)))) + 1
    )
    tooth = {'miss_tooth0': 0, 'miss_tooth1': 1, 'miss_tooth56': -2, 'miss_tooth57': -1}
    if case in tooth:
        bad = np.delete(cas, first0 + tooth[case])
    else:
        a, b = {
            'noise_end_of_gap': (first0 - 1, first0),
            'noise_start_of_gap': (first0 - 1, first0),
            'noise_after_tooth': (first0 + 5, first0 + 6),
        }[case]
        frac = {'noise_end_of_gap': 0.97, 'noise_start_of_gap': 0.03, 'noise_after_tooth': 0.1}
        bad = np.sort(np.append(cas, cas[a] + int(frac[case] * (cas[b] - cas[a]))))
    dec = CrankDecoder()
    pts, stats = _feed(dec, bad, cam, int(cas[0]), int(eng.t_end_s * 1e9))
    assert sum(dec.fault_counts.values()) >= 1
    _check_points(pts, cas, ang, tol_deg=0.25)
    assert stats[-1][1] == Status.OK


def _stream(dec, cas, cam, t0, t1, tamper):
    """Feed blocks, letting ``tamper(k, cas_block)`` replace the k-th block's CAS edges."""
    stats = []
    for k, (a, b, ws, we) in enumerate(blocks(cas, cam, t_start_ns=t0, t_end_ns=t1)):
        out = dec.process_block(tamper(k, a, ws, we), b, ws, we)
        stats.append((we, out.status))
    return stats


@pytest.mark.parametrize('kind', ['out_of_order', 'garbage_nan', 'garbage_window', 'duplicate'])
def test_bad_block_contents_are_detected(kind):
    rpm = 1500.0
    eng, cas, _ang, cam = _engine(rpm, revs=24)
    k_bad = 60

    def tamper(k, a, ws, we):
        if k != k_bad or a.size < 4:
            return a
        if kind == 'out_of_order':
            a = a.copy()
            a[1], a[2] = a[2], a[1]
            return a
        if kind == 'garbage_nan':
            f = a.astype(float)
            f[2] = np.nan
            return f
        if kind == 'garbage_window':
            return np.append(a, we + 5)
        return np.insert(a, 2, a[2])

    dec = CrankDecoder()
    stats = _stream(dec, cas, cam, int(cas[0]), int(eng.t_end_s * 1e9), tamper)
    counts = dec.fault_counts
    key = 'garbage' if kind.startswith('garbage') else kind
    assert counts[key] >= 1, counts
    if kind == 'duplicate':  # dropped, the lock is kept
        assert all(st == Status.OK for _, st in stats[k_bad:])
    else:
        assert stats[k_bad][1] == Status.FAULT
        assert stats[-1][1] == Status.OK


@pytest.mark.parametrize('rpm', [200.0, 8000.0])
def test_impossible_speed_is_out_of_range(rpm):
    eng, cas, _ang, cam = _engine(rpm, revs=10, amp=0.5)
    dec = CrankDecoder()
    _pts, stats = _feed(dec, cas, cam, int(cas[0]), int(eng.t_end_s * 1e9))
    assert stats[-1][1] == Status.OUT_OF_RANGE
    assert dec.fault_counts['speed_out_of_range'] == 1
    st = dec.crank_state_at(stats[-1][0] - 1)
    assert not st.valid


def test_silence_is_no_signal_and_missing_cam_keeps_the_lock():
    rpm = 1500.0
    eng, cas, _ang, cam = _engine(rpm, revs=24)
    t1 = int(eng.t_end_s * 1e9)
    dec = CrankDecoder()
    _, stats = _feed(dec, cas, cam[:3], int(cas[0]), t1 + 100_000_000)
    assert dec.fault_counts['cam_missing'] >= 5
    assert [st for we, st in stats if we < t1][-1] == Status.OK
    assert stats[-1][1] == Status.NO_SIGNAL and dec.fault_counts['dropout'] == 1
    assert set(FAULT_KINDS) == set(dec.fault_counts)


def test_no_edges_at_all_is_no_signal():
    dec = CrankDecoder()
    for k in range(5):
        assert dec.process_block([], [], k * 10_000_000, (k + 1) * 10_000_000).status == (
            Status.NO_SIGNAL
        )


# ------------------------------------------------------------------------------- tooth learning
def test_inertia_ripple_matches_the_first_order_formula():
    geo = EngineGeometry()
    th = np.linspace(0, TWO_PI, 721)
    j = crank_inertia(th, geo)
    first_order = -(j - j.mean()) / (2 * j.mean())
    eps = inertia_speed_ripple(th, geo)
    assert np.max(np.abs(eps - first_order)) < 0.02 * np.max(np.abs(first_order))
    assert 0.004 < np.max(np.abs(eps)) < 0.008  # about 0.55 % for the defaults
    p = inertia_angle_pattern(th, geo)  # integral of eps, period 180 deg
    np.testing.assert_allclose(np.gradient(p, th)[5:-5], eps[5:-5], atol=2e-5)
    np.testing.assert_allclose(p[:360], p[360:720], atol=1e-12)


@pytest.fixture(scope='module')
def coast_down():
    """A fuel-cut coast-down 4200 -> 1400 rev/min with compression torque and tooth errors."""
    return standard_coast_down()


def test_learning_in_fuel_cut_recovers_the_tooth_errors(coast_down):
    _eng, cas, cam, truth = coast_down
    points = decode_edges(cas, cam).points
    rms = {}
    for name, opts in (
        ('full', {}),
        ('no inertia pattern', {'subtract_inertia': False}),
        ('no 1/w^2 regression', {'regress_compression': False}),
    ):
        learner = ToothErrorLearner(**opts)
        assert learner.add_points(points, fuel_cut=False) == 0
        learner.add_points(points, fuel_cut=True)
        rms[name] = math.degrees(float(np.sqrt(np.mean((learner.corrections() - truth) ** 2))))
    learner = ToothErrorLearner()
    learner.add_points(points, fuel_cut=True)
    table = learner.table()
    print(
        f'\ntooth error rms {math.degrees(truth.std()):.4f} deg; left after learning over '
        f'{table.revolutions_used} revolutions '
        f'({table.rpm_min:.0f}-{table.rpm_max:.0f} rev/min): '
        + ', '.join(f'{k} {v:.4f} deg' for k, v in rms.items())
    )
    assert rms['full'] < 0.1 * math.degrees(truth.std())
    assert rms['no inertia pattern'] > 5 * rms['full']
    assert rms['no 1/w^2 regression'] > 5 * rms['full']
    assert 150 < table.revolutions_used < 240


def test_learner_needs_enough_revolutions_and_speed_spread(coast_down):
    _eng, cas, cam, _truth = coast_down
    points = decode_edges(cas, cam).points
    learner = ToothErrorLearner()
    with pytest.raises(LearningError, match='no fuel-cut revolution'):
        learner.corrections()
    few = points.t_ns < points.t_ns[0] + int(0.4e9)
    sub = type(points)(
        *(getattr(points, f)[few] for f in ('t_ns', 'theta_rad', 'tooth', 'revolution', 'epoch'))
    )
    learner.add_points(sub, fuel_cut=True)
    assert not learner.ready()
    with pytest.raises(LearningError, match='revolutions'):
        learner.table()


def test_tooth_table_file_round_trip_and_errors(tmp_path):
    table = ToothTable(
        tuple(tooth_errors(2) - tooth_errors(2).mean()),
        revolutions_used=201,
        rpm_min=1510.0,
        rpm_max=3990.0,
        method='test',
    )
    f = tmp_path / 'teeth.yaml'
    save_tooth_table(table, f)
    text = f.read_text()
    assert text.startswith('# ACM crank tooth-pitch error table')
    assert 'revolutions used: 201' in text and 'wheel: 60-2' in text
    back = load_tooth_table(f)
    assert back == table
    with pytest.raises(ToothTableError, match=r'nope\.yaml: file not found'):
        load_tooth_table(tmp_path / 'nope.yaml')
    f.write_text(text.replace('teeth_per_rev: 60', 'teeth_per_rev: 36'))
    with pytest.raises(ToothTableError, match='correction_rad must be a list of 34 numbers'):
        load_tooth_table(f)
    f.write_text('tooth_table: [1, 2\n')
    with pytest.raises(ToothTableError, match='not valid YAML') as info:
        load_tooth_table(f)
    assert '\n' not in str(info.value)
    with pytest.raises(ToothTableError, match='60-2 wheel, the decoder has 36-2'):
        CrankDecoder(EstimatorSettings(teeth_per_rev=36), tooth_table=table)


def test_time_going_back_resets_and_relocks():
    rpm = 1500.0
    eng, cas, _ang, cam = _engine(rpm, revs=12)
    dec = CrankDecoder()
    t0, t1 = int(cas[0]), int(eng.t_end_s * 1e9)
    _, first = _feed(dec, cas, cam, t0, t1)
    _, again = _feed(dec, cas, cam, t0, t1)  # the same record once more (a replay loop)
    assert dec.fault_counts['out_of_order'] == 1
    assert again[0][1] in (Status.NO_SIGNAL, Status.SYNCING)
    assert again[-1][1] == Status.OK
    assert [st for _, st in first] == [st for _, st in again]


def test_a_stray_pulse_block_is_named_and_not_taken():
    from acm_estimator.core.estimator import pulse_block_problem

    ok = pulse_block_problem(10_000_000, 20_000_000, 12, previous_end_ns=10_000_000)
    assert ok == ''
    assert pulse_block_problem(0, 10_000_000, 12, previous_end_ns=None) == ''
    assert 'empty or reversed' in pulse_block_problem(5, 5, 0, previous_end_ns=None)
    assert 'empty or reversed' in pulse_block_problem(9, 5, 0, previous_end_ns=None)
    assert "before the stream's 20000000 ns" in pulse_block_problem(
        0, 10_000_000, 3, previous_end_ns=20_000_000
    )
    assert pulse_block_problem(40_000_000, 50_000_000, 3, previous_end_ns=20_000_000) == ''
    assert 'more than the 20000 a block may carry' in pulse_block_problem(
        0, 10_000_000, 10_000_000, previous_end_ns=None
    )
