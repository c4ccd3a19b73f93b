"""acm-report on synthetic bags with known answers, and recomputed from the bag without it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from acm_tools import report
from acm_tools.report import ReportSettings, analyse_bag, write_report
from helpers.bags import decode_all_mcap, make_bag, mcap_file

AMP, A4, NOISE, RED = 60.0, 6.0, 0.5, 20.0


@pytest.fixture(scope='module')
def idle_bag(tmp_path_factory):
    return make_bag(
        tmp_path_factory.mktemp('report') / 'idle',
        duration_s=6.0,
        on_at_s=3.0,
        force_amplitude_n=AMP,
        order4_amplitude_n=A4,
        noise_n=NOISE,
        reduction_db=RED,
    )


def _rms(a2: float) -> float:
    return math.sqrt(a2**2 / 2 + A4**2 / 2 + NOISE**2)


def test_idle_reductions_match_the_known_signal(idle_bag, tmp_path):
    out = tmp_path / 'rep'
    assert report.main(['acm-report', str(idle_bag), '--out', str(out)]) == 0
    nums = json.loads((out / 'report.json').read_text())
    assert nums['t_on_source'] == 'coil_command'
    assert nums['t_on_ns'] == 3_000_000_000
    assert nums['firing_hz_off'] == pytest.approx(25.0, abs=0.01)
    assert nums['order_off_n'] == pytest.approx(AMP, rel=2e-3)
    assert nums['order_reduction_db'] == pytest.approx(RED, abs=0.05)
    on = AMP * 10 ** (-RED / 20)
    want_rms_db = 20 * math.log10(_rms(AMP) / _rms(on))
    assert nums['rms_reduction_db'] == pytest.approx(want_rms_db, abs=0.05)
    assert nums['estimate_amplitude_error_db'] == pytest.approx(0.0, abs=0.02)
    assert nums['estimate_phase_error_deg'] == pytest.approx(0.0, abs=0.2)
    assert not nums['run_up']
    for name in (
        'force_time.png',
        'force_spectrum.png',
        'harmonic_estimate.png',
        'summary.md',
        'frames.csv',
    ):
        assert (out / name).stat().st_size > 0
    assert not (out / 'order_vs_rpm.png').exists()
    summary = (out / 'summary.md').read_text()
    assert f'{nums["order_reduction_db"]:.1f} dB' in summary


def _renamed(bag, out, old: str, new: str):
    """A copy of ``bag`` with topic ``old`` recorded as ``new`` (the bytes unchanged)."""
    from rosbags.rosbag2 import Reader

    from acm_bag.recorder import BagRecorder
    from acm_bag.typestore import project_typestore

    rec = BagRecorder(out, typestore=project_typestore())
    rec.open()
    with Reader(bag) as r:
        for conn in r.connections:
            rec.add_topic(new if conn.topic == old else conn.topic, conn.msgtype)
        for conn, t_ns, raw in r.messages():
            rec.write(new if conn.topic == old else conn.topic, t_ns, raw)
    rec.close()
    return out


def test_topic_names_the_chassis_force_to_report_on(idle_bag, tmp_path, capsys):
    bag = _renamed(idle_bag, tmp_path / 'bag', '/lab/transmitted_force', '/chassis/load_cell')
    out = tmp_path / 'rep'
    assert report.main(['acm-report', str(bag), '--out', str(out)]) == 2  # (the default)
    err = capsys.readouterr().err.strip()
    assert '/lab/transmitted_force' in err and '\n' not in err
    args = ['acm-report', str(bag), '--out', str(out), '--topic', '/chassis/load_cell']
    assert report.main(args) == 0
    nums = json.loads((out / 'report.json').read_text())
    assert nums['force_topic'] == '/chassis/load_cell'
    assert nums['order_reduction_db'] == pytest.approx(RED, abs=0.05)
    assert '- force: /chassis/load_cell,' in (out / 'summary.md').read_text()
    capsys.readouterr()
    assert report.main([*args[:-1], 'chassis']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("acm-report: --topic 'chassis': expected an absolute topic name")
    assert report.main([*args[:-1], '/engine/cas']) == 2  # a topic of another type
    assert 'acm_msgs/msg/SampledSignal' in capsys.readouterr().err


def test_every_estimated_order_is_tracked_with_its_reduction_and_estimate_error(tmp_path):
    bag = make_bag(
        tmp_path / 'orders',
        duration_s=6.0,
        on_at_s=3.0,
        force_amplitude_n=AMP,
        order4_amplitude_n=A4,
        order4_reduction_db=12.0,
        estimate_order4=True,
        noise_n=NOISE,
        reduction_db=RED,
    )
    out = tmp_path / 'rep'
    assert report.main(['acm-report', str(bag), '--out', str(out)]) == 0
    rows = {
        r['order']: r for r in json.loads((out / 'report.json').read_text())['estimated_orders']
    }
    assert sorted(rows) == [2.0, 4.0]
    for order, amp, red in ((2.0, AMP, RED), (4.0, A4, 12.0)):
        r = rows[order]
        assert r['off_n'] == pytest.approx(amp, rel=0.01), order
        assert r['reduction_db'] == pytest.approx(red, abs=0.3), order
        assert r['estimate_frames'] > 0
        assert r['estimate_amplitude_error_db'] == pytest.approx(0.0, abs=0.05), order
        assert r['estimate_phase_error_deg'] == pytest.approx(0.0, abs=0.5), order
    summary = (out / 'summary.md').read_text()
    assert '| 4 | 6 | 1.51 | 12.0 dB |' in summary
    # A bag estimating the firing order only has its one row, and no table.
    assert (
        report.main(
            [
                'acm-report',
                str(make_bag(tmp_path / 'one', duration_s=2.0, on_at_s=1.0)),
                '--out',
                str(tmp_path / 'one_rep'),
            ]
        )
        == 0
    )
    one = json.loads((tmp_path / 'one_rep' / 'report.json').read_text())
    assert [r['order'] for r in one['estimated_orders']] == [2.0]
    assert 'Every estimated order' not in (tmp_path / 'one_rep' / 'summary.md').read_text()


def test_a_plain_mcap_file_reports_as_the_bag_it_came_from(idle_bag, tmp_path):
    plain = tmp_path / 'plain' / 'run.mcap'  # the bag's file alone, no metadata.yaml
    plain.parent.mkdir()
    plain.write_bytes(mcap_file(idle_bag).read_bytes())
    assert report.main(['acm-report', str(idle_bag), '--out', str(tmp_path / 'a')]) == 0
    assert report.main(['acm-report', str(plain)]) == 0  # default out: beside the file
    a = json.loads((tmp_path / 'a' / 'report.json').read_text())
    b = json.loads((tmp_path / 'plain' / 'run_report' / 'report.json').read_text())
    assert b['order_reduction_db'] == a['order_reduction_db']
    assert b['rms_reduction_db'] == a['rms_reduction_db']
    assert a.pop('bag') != b.pop('bag')
    assert b == a  # every figure


@pytest.mark.slow
def test_the_db_numbers_recomputed_from_the_bag_alone(idle_bag, tmp_path):
    """Decode with mcap + mcap_ros2 only, fit the firing order by least squares."""
    write_report(analyse_bag(idle_bag), tmp_path / 'rep')
    nums = json.loads((tmp_path / 'rep' / 'report.json').read_text())
    msgs = decode_all_mcap(mcap_file(idle_bag))
    t_on = min(m.start_time_ns for m in msgs['/acm/coil_command'] if m.enable)
    edges = np.concatenate([np.asarray(m.edge_time_ns) for m in msgs['/engine/cas']])
    revs = (len(edges) - 1) / 58.0  # 58 edges per turn of a 60-2 wheel
    f_fire = 2 * revs / ((edges[-1] - edges[0]) * 1e-9)
    t = np.concatenate(
        [
            m.start_time_ns + np.arange(len(m.data)) * 1e9 / m.sample_rate_hz
            for m in msgs['/lab/transmitted_force']
        ]
    )
    x = np.concatenate([np.asarray(m.data) for m in msgs['/lab/transmitted_force']])

    def levels(sel):
        ts, xs = t[sel] * 1e-9, x[sel] - x[sel].mean()
        basis = np.column_stack([np.cos(2 * np.pi * f_fire * ts), np.sin(2 * np.pi * f_fire * ts)])
        coef, *_ = np.linalg.lstsq(basis, xs, rcond=None)
        return math.hypot(*coef), math.sqrt(np.mean(xs**2))

    amp_off, rms_off = levels(t < t_on)
    amp_on, rms_on = levels(t >= t_on + 0.5e9)
    assert nums['order_reduction_db'] == pytest.approx(20 * math.log10(amp_off / amp_on), abs=0.1)
    assert nums['rms_reduction_db'] == pytest.approx(20 * math.log10(rms_off / rms_on), abs=0.1)


def test_on_at_overrides_the_command_and_settle_is_left_out(idle_bag):
    rep = analyse_bag(idle_bag, ReportSettings(on_at_s=4.0, settle_s=1.0))
    assert rep.t_on_source == 'on-at' and rep.t_on_ns == 4_000_000_000
    assert rep.frames_on == 2  # 5.0 .. 6.0 s
    # "off" now holds a second of ACM on: the reduction reads lower than 20 dB.
    assert rep.order_reduction_db < RED - 1


@pytest.mark.slow
def test_a_run_up_gets_an_order_versus_rpm_plot(tmp_path):
    bag = make_bag(
        tmp_path / 'runup',
        duration_s=8.0,
        rpm_start=900.0,
        rpm_end=3000.0,
        on_at_s=4.0,
        noise_n=0.2,
    )
    rep = analyse_bag(bag)
    assert rep.run_up
    assert rep.rpm_min < 1000 and rep.rpm_max > 2900
    assert rep.order_off_n == pytest.approx(AMP, rel=5e-3)
    assert rep.order_reduction_db == pytest.approx(RED, abs=0.1)
    files = write_report(rep, tmp_path / 'out')
    assert tmp_path / 'out' / 'order_vs_rpm.png' in files
    assert tmp_path / 'out' / 'campbell.png' in files
    freqs, rpm, amp, mid = rep.curves['campbell']
    assert rpm[0] < 1000 and rpm[-1] > 2900 and freqs[-1] >= 8 * 2900 / 60
    off = mid < 4e9 - 0.1e9  # frames ending before the switch-on
    near = np.abs(freqs[None, :] - (2 * rpm / 60.0)[:, None]) <= 5.0
    firing = np.where(near, amp, 0.0).max(axis=1)  # the firing order along its line
    np.testing.assert_allclose(firing[off], AMP, rtol=0.16)
    assert np.median(firing[mid > 4.6e9]) < AMP * 10 ** (-(RED - 3) / 20)
    # A later report of an idle bag into the same folder removes the stale plot.
    write_report(
        analyse_bag(make_bag(tmp_path / 'idle', duration_s=2.0, on_at_s=1.0)), tmp_path / 'out'
    )
    assert not (tmp_path / 'out' / 'order_vs_rpm.png').exists()
    assert not (tmp_path / 'out' / 'campbell.png').exists()


def test_without_switch_on_there_is_no_reduction(tmp_path):
    bag = make_bag(tmp_path / 'off', duration_s=2.0, on_at_s=None)
    rep = analyse_bag(bag)
    assert rep.t_on_source == 'none'
    assert rep.order_reduction_db is None and rep.frames_on == 0
    write_report(rep, tmp_path / 'out')
    assert 'n/a' in (tmp_path / 'out' / 'summary.md').read_text()


def test_a_failed_report_leaves_no_output(idle_bag, tmp_path, monkeypatch):
    rep = analyse_bag(idle_bag)

    def broken(rep, out):
        (out / 'force_time.png').write_bytes(b'half')
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(report.output, 'plot_figures', broken)
    with pytest.raises(OSError):
        write_report(rep, tmp_path / 'out')
    assert list(tmp_path.iterdir()) == []


# -- long runs: median and worst frame, 1/3-octave bands ------------------------------------
#: report.json keys other code and older reports rely on (they must stay).
OLD_KEYS = {
    'bag',
    'force_start_ns',
    'force_end_ns',
    'rate_hz',
    't_on_ns',
    't_on_source',
    'speed_source',
    'order',
    'rpm_min',
    'rpm_max',
    'run_up',
    'firing_hz_off',
    'firing_hz_on',
    'order_off_n',
    'order_on_n',
    'order_reduction_db',
    'rms_off_n',
    'rms_on_n',
    'rms_reduction_db',
    'frames_off',
    'frames_on',
    'estimate_frames',
    'estimate_amplitude_error_db',
    'estimate_phase_error_deg',
    'estimate_phase_rms_deg',
    'late_or_gaps',
}

#: Firing-order amplitude [N] per second of the long-run bag: off 0-3 s, the switch-on
#: transient 3-4 s (inside the settle time or the frame that straddles it), then 7 frames.
PER_SECOND = [60.0, 60.0, 60.0, 30.0, 6.0, 3.0, 12.0, 5.0, 4.0, 7.5, 5.5]
ON_FRAMES = PER_SECOND[4:]


@pytest.fixture(scope='module')
def long_bag(tmp_path_factory):
    from helpers.force_bags import make_force_bag

    amp = np.array(PER_SECOND)

    def force(t, theta):
        a = amp[np.minimum(t.astype(int), amp.size - 1)]
        return a * np.cos(2 * theta + 0.7) + A4 * np.cos(4 * theta + 1.1)

    return make_force_bag(
        tmp_path_factory.mktemp('long') / 'long', force, duration_s=len(PER_SECOND)
    )


def _frame_rms(a: float) -> float:
    return math.sqrt(a**2 / 2 + A4**2 / 2)


@pytest.mark.parametrize('frame_s', [0.5, 1.0])
def test_the_median_and_the_worst_second_of_acm_on(long_bag, frame_s):
    rep = analyse_bag(long_bag, ReportSettings(on_at_s=3.0, frame_s=frame_s))
    assert rep.order_off_n == pytest.approx(60.0, rel=1e-4)
    assert rep.long_frames_on == len(ON_FRAMES) == 7
    assert rep.long_on_window_s == pytest.approx([4.0, 11.0])
    order_db = [20 * math.log10(60.0 / a) for a in ON_FRAMES]
    rms_db = [20 * math.log10(_frame_rms(60.0) / _frame_rms(a)) for a in ON_FRAMES]
    # median of dB per frame (20.76 dB, the 5.5 N second), not their mean (20.56 dB)
    assert rep.order_reduction_median_db == pytest.approx(float(np.median(order_db)), abs=0.01)
    assert rep.order_reduction_median_db == pytest.approx(20 * math.log10(60 / 5.5), abs=0.01)
    # the 12 N second (6-7 s); the 30 N transient before 4 s is not an ACM-on frame
    assert rep.order_reduction_worst_db == pytest.approx(20 * math.log10(60 / 12), abs=0.01)
    assert rep.order_reduction_worst_t_s == pytest.approx(6.5)
    assert rep.rms_reduction_median_db == pytest.approx(float(np.median(rms_db)), abs=0.01)
    assert rep.rms_reduction_worst_db == pytest.approx(min(rms_db), abs=0.01)
    assert rep.rms_reduction_worst_t_s == pytest.approx(6.5)


def test_long_run_numbers_and_windows_in_json_summary_and_terminal(long_bag, tmp_path, capsys):
    out = tmp_path / 'rep'
    assert report.main(['acm-report', str(long_bag), '--out', str(out), '--on-at', '3']) == 0
    said = capsys.readouterr().out
    nums = json.loads((out / 'report.json').read_text())
    assert set(nums) >= OLD_KEYS
    assert nums['long_frame_s'] == 1.0 and nums['long_frames_on'] == 7
    assert nums['order_reduction_worst_db'] == pytest.approx(20 * math.log10(5), abs=0.01)
    assert nums['order_reduction_worst_t_s'] == pytest.approx(6.5)
    assert nums['off_window_s'] == pytest.approx([0.0, 3.0])
    assert nums['on_window_s'] == pytest.approx([3.5, 11.0])
    summary = (out / 'summary.md').read_text()
    for text in (summary, said):
        assert 'ACM on 4.0-11.0 s, 7 frames of 1 s' in text
        assert 'ACM off 0.0-3.0 s (6 frames of 0.5 s) vs ACM on 3.5-11.0 s (15 frames' in text
        assert f'worst {nums["order_reduction_worst_db"]:.1f} dB (at 6.5 s)' in text
        assert '1/3 octaves 5 Hz-2 kHz, ACM off 0.0-3.0 s vs ACM on 3.5-11.0 s' in text
    assert (out / 'third_octave.png').stat().st_size > 0


def test_a_bad_long_frame_is_one_line_and_exit_2(long_bag, tmp_path, capsys):
    assert (
        report.main(
            ['acm-report', str(long_bag), '--out', str(tmp_path / 'r'), '--long-frame-s', '0']
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith('acm-report: --long-frame-s 0.0') and '\n' not in err
    assert not (tmp_path / 'r').exists()


def test_an_on_at_past_the_force_record_is_one_line_and_exit_2(long_bag, tmp_path, capsys):
    out = tmp_path / 'r'
    assert report.main(['acm-report', str(long_bag), '--out', str(out), '--on-at', '1000']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('acm-report: --on-at 1000 s is not inside the force record') and (
        '\n' not in err
    )
    assert not out.exists()


# Tones [N amplitude] (off, on) of the band bag; its on part starts at 4.5 s (4 s + settle).
BAND_TONES = {25.0: (AMP, AMP / 10), 50.0: (A4, A4), 400.0: (0.2, 0.4), 1000.0: (0.005, 0.02)}
BAND_NOISE_N, BAND_RATE_HZ = 0.01, 20000.0  # white noise, standard deviation [N]


def _band_level(amplitude_n: float, centre_hz: float) -> float:
    """RMS [N] of a tone plus the white noise in the band (one-sided PSD 2 sigma**2 / fs)."""
    lo, hi = report.third_octave_edges_hz(centre_hz)
    return math.sqrt(amplitude_n**2 / 2 + 2 * BAND_NOISE_N**2 / BAND_RATE_HZ * (hi - lo))


@pytest.fixture(scope='module')
def band_bag(tmp_path_factory):
    from helpers.force_bags import make_force_bag

    rng = np.random.default_rng(7)

    def force(t, theta):
        on = t >= 4.0
        f = np.zeros_like(t)
        for k, (hz, (off_a, on_a)) in enumerate(BAND_TONES.items()):
            phase = theta * hz / 12.5 if hz < 60 else 2 * np.pi * hz * t  # orders 2 and 4
            f += np.where(on, on_a, off_a) * np.cos(phase + 0.3 * k)
        return f + rng.normal(0.0, BAND_NOISE_N, t.shape)

    return make_force_bag(
        tmp_path_factory.mktemp('bands') / 'bands', force, duration_s=8.0, rate_hz=BAND_RATE_HZ
    )


def test_third_octave_bands_find_the_raised_band(band_bag):
    rep = analyse_bag(band_bag, ReportSettings(on_at_s=4.0))
    rows = {r['centre_hz']: r for r in rep.third_octave}
    assert list(rows) == list(report.THIRD_OCTAVE_CENTRES_HZ)
    assert rep.third_octave_off_window_s == pytest.approx([0.0, 4.0])
    assert rep.third_octave_on_window_s == pytest.approx([4.5, 8.0])
    assert rep.third_octave_segments_off >= 3 and rep.third_octave_segments_on >= 3
    for hz, (off_a, on_a) in BAND_TONES.items():
        off, on = _band_level(off_a, hz), _band_level(on_a, hz)
        assert rows[hz]['off_n_rms'] == pytest.approx(off, rel=0.01), hz
        assert rows[hz]['on_n_rms'] == pytest.approx(on, rel=0.01), hz
        assert rows[hz]['change_db'] == pytest.approx(20 * math.log10(on / off), abs=0.1), hz
    # 1 kHz rises by 12 dB but stays below 0.03 N RMS: the 400 Hz band (+6.02 dB) is the worst.
    assert rep.worst_band_centre_hz == 400.0
    assert rep.worst_band_rise_db == pytest.approx(20 * math.log10(2), abs=0.05)
    assert rep.band_goal_met is False
    # A doubled tone is no window-to-window scatter: beyond its spread (a few dB at most).
    assert 0.0 < rows[400.0]['spread_db'] < 3.0
    assert rep.bands_raised_beyond_spread_hz == [400.0]
    lo, hi = report.third_octave_edges_hz(400.0)
    assert (lo, hi) == pytest.approx((398.107 / 10**0.05, 398.107 * 10**0.05), rel=1e-5)
    assert report.third_octave_edges_hz(500.0)[0] == pytest.approx(hi)  # bands abut


def test_third_octave_bands_recomputed_with_scipy_welch(band_bag, tmp_path):
    """scipy.signal.welch on the decoded bag, bins summed inside each band: the same table."""
    from scipy.signal import welch

    rep = analyse_bag(band_bag, ReportSettings(on_at_s=4.0))
    write_report(rep, tmp_path / 'rep')
    nums = json.loads((tmp_path / 'rep' / 'report.json').read_text())
    msgs = decode_all_mcap(mcap_file(band_bag))['/lab/transmitted_force']
    fs = msgs[0].sample_rate_hz
    t = np.concatenate([m.start_time_ns + np.arange(len(m.data)) * 1e9 / fs for m in msgs]) * 1e-9
    x = np.concatenate([np.asarray(m.data) for m in msgs])
    n = round(nums['third_octave_segment_s'] * fs)
    spec = {
        s: welch(x[sel], fs=fs, window='hann', nperseg=n, noverlap=n // 2)
        for s, sel in (('off', t < 4.0), ('on', t >= 4.5))
    }
    for row in nums['third_octave']:
        if row['on_n_rms'] < report.BAND_FLOOR_N:
            continue
        lv = {}
        for s, (f, p) in spec.items():
            inside = (f >= row['lower_hz']) & (f < row['upper_hz'])
            lv[s] = math.sqrt(np.sum(p[inside]) * (f[1] - f[0]))
        assert row['off_n_rms'] == pytest.approx(lv['off'], rel=0.02), row
        assert row['on_n_rms'] == pytest.approx(lv['on'], rel=0.02), row
    summary = (tmp_path / 'rep' / 'summary.md').read_text()
    assert '| 400 | 354.8-446.7 | 0.141 | 0.283 | **+6.0** |' in summary
    assert '**+6.0 dB at 400 Hz**' in summary and 'NOT met' in summary


def test_without_switch_on_the_long_run_and_bands_are_empty(tmp_path):
    rep = analyse_bag(make_bag(tmp_path / 'off', duration_s=2.0, on_at_s=None))
    assert rep.long_frames_on == 0 and rep.order_reduction_median_db is None
    assert rep.order_reduction_worst_db is None and rep.rms_reduction_worst_t_s is None
    assert rep.third_octave and all(
        r['on_n_rms'] is None and r['change_db'] is None for r in rep.third_octave
    )
    assert rep.worst_band_rise_db is None and rep.band_goal_met is None
    files = write_report(rep, tmp_path / 'out')
    assert tmp_path / 'out' / 'third_octave.png' in files
    summary = (tmp_path / 'out' / 'summary.md').read_text()
    assert 'no whole frame of 1 s after the settle time' in summary


@pytest.mark.parametrize('band_bins', [2.9, 11.5])
def test_band_spread_is_what_two_windows_of_the_same_noise_exceed_one_time_in_twenty(band_bins):
    # 3 Welch segments of 1.25 s at 50 % overlap, as `make demo`'s 3 s windows: two windows of
    # one white noise, the band power ratio beyond the spread in about 5 % of 600 pairs.
    from scipy.signal import welch

    from acm_tools.report.bands import change_spread_db, welch_band_dof

    fs, nseg, k = 400.0, 500, 3
    rng = np.random.default_rng(11)
    n = nseg + (k - 1) * nseg // 2
    f, _ = welch(np.zeros(n), fs=fs, nperseg=nseg)
    df = f[1] - f[0]
    lo = 40.0
    hi = lo + band_bins * df
    dof = welch_band_dof(k, band_bins)
    spread = change_spread_db(dof, dof)
    over = 0
    for _ in range(600):
        p = [welch(rng.normal(size=n), fs=fs, nperseg=nseg)[1] for _ in range(2)]
        a, b = (report.band_rms(f, q, lo, hi) for q in p)
        over += 20 * math.log10(a / b) > spread
    assert 0.025 < over / 600 < 0.085, (over, spread, dof)


def test_the_hardware_and_the_controller_configuration_in_diagnostics_reach_the_report():
    from types import SimpleNamespace

    from acm_tools.report.model import DIAGNOSTICS_TOPIC
    from acm_tools.report.passes import _SmallTopics

    def status(hw_id, **values):
        kv = [SimpleNamespace(key=k, value=v) for k, v in values.items()]
        return SimpleNamespace(hardware_id=hw_id, values=kv)

    small = _SmallTopics(2.0)
    small.add(DIAGNOSTICS_TOPIC, SimpleNamespace(status=[status('acm_estimator', blocks='10')]))
    assert small.hardware is None
    said = 'unit seed 3 at -20 degC'
    small.add(
        DIAGNOSTICS_TOPIC,
        SimpleNamespace(status=[status('acm_mount', blocks='10', hardware=said)]),
    )
    small.add(DIAGNOSTICS_TOPIC, SimpleNamespace(status=[status('acm_mount', blocks='20')]))
    assert small.hardware == said
    # the controller (any name) says its configuration the same way
    assert small.controller is None
    config = 'flux drive, 24 V supply, runner sensing off, no end-of-line record'
    small.add(
        DIAGNOSTICS_TOPIC, SimpleNamespace(status=[status('front_ctl', configuration=config)])
    )
    small.add(DIAGNOSTICS_TOPIC, SimpleNamespace(status=[status('front_ctl', windows='9')]))
    assert small.controller == config


@pytest.fixture(scope='module')
def on_and_off_bags(tmp_path_factory):
    d = tmp_path_factory.mktemp('baseline')
    kw = dict(duration_s=14.0, force_amplitude_n=AMP, order4_amplitude_n=A4, noise_n=NOISE)
    on = make_bag(d / 'on', on_at_s=3.0, reduction_db=RED, seed=5, **kw)
    off = make_bag(d / 'off', on_at_s=None, seed=5, **kw)
    return on, off


def test_the_baseline_compares_the_same_window_of_an_acm_off_run(on_and_off_bags, tmp_path):
    on, off = on_and_off_bags
    out = tmp_path / 'rep'
    assert report.main(['acm-report', str(on), '--out', str(out), '--baseline', str(off)]) == 0
    res = json.loads((out / 'baseline.json').read_text())
    assert res['window_s'][0] == pytest.approx(3.5)  # switch-on + the default settle
    assert res['frames'] == 10  # 1 s frames to the end of the 14 s records
    orders = {o['order']: o for o in res['orders']}
    assert orders[2.0]['median_db'] == pytest.approx(RED, abs=0.1)
    assert orders[2.0]['off_median_n'] == pytest.approx(AMP, rel=5e-3)
    # the same seed: the same noise and 4th order in both, sample for sample (what the
    # firing order leaks into the other orders' Hann-windowed tracking differs, by 1e-4 dB)
    assert orders[4.0]['median_db'] == pytest.approx(0.0, abs=0.01) and orders[4.0]['judged']
    # an order the engine does not make is measured but not judged
    assert orders[0.5]['off_median_n'] < 0.5 and not orders[0.5]['judged']
    bands = {b['centre_hz']: b for b in res['bands']}
    assert bands[25.0]['change_db'] < -15.0
    assert all(abs(b['change_db']) < 1e-6 for c, b in bands.items() if not 16 <= c <= 40)
    assert res['raised_bands'] == [] and res['roll_band']['change_db'] == pytest.approx(
        0, abs=1e-6
    )
    md = (out / 'baseline.md').read_text()
    assert '| 2 |' in md and 'Bands the ACM raises: none.' in md


def test_a_baseline_band_the_acm_raises_is_named(on_and_off_bags, tmp_path):
    from acm_tools.report.baseline import compare_with_baseline

    on, off = on_and_off_bags
    # The off run as "on": its firing order is the on bag's twenty decibels louder.
    res = compare_with_baseline(off, on, ReportSettings(on_at_s=3.0))
    assert 25.0 in res['raised_bands']
    assert res['orders'][3]['median_db'] == pytest.approx(-RED, abs=0.1)


def test_a_baseline_without_switch_on_or_of_another_rate_is_one_line_and_exit_2(
    on_and_off_bags, tmp_path, capsys
):
    on, off = on_and_off_bags
    other = make_bag(tmp_path / 'other', duration_s=6.0, on_at_s=None, force_rate_hz=10000.0)
    for bag, base, what in ((off, on, 'never comes on'), (on, other, 'not runs of the same')):
        assert (
            report.main(
                ['acm-report', str(bag), '--out', str(tmp_path / 'r'), '--baseline', str(base)]
            )
            == 2
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0]
