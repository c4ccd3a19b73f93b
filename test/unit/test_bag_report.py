"""acm-report on synthetic bags with known answers, and recomputed from the bag without it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from acm_tools.bag import report
from acm_tools.bag.report import ReportSettings, analyse_bag, write_report
from helpers.bags import decode_all_mcap, make_bag, mcap_file

AMP, A4, NOISE, RED = 60.0, 6.0, 0.5, 20.0


@pytest.fixture(scope='module')
def idle_bag(tmp_path_factory):
    return make_bag(tmp_path_factory.mktemp('report') / 'idle', duration_s=6.0, on_at_s=3.0,
                    force_amplitude_n=AMP, order4_amplitude_n=A4, noise_n=NOISE,
                    reduction_db=RED)


def _rms(a2: float) -> float:
    return math.sqrt(a2 ** 2 / 2 + A4 ** 2 / 2 + NOISE ** 2)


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
    for name in ('force_time.png', 'force_spectrum.png', 'harmonic_estimate.png',
                 'summary.md', 'frames.csv'):
        assert (out / name).stat().st_size > 0
    assert not (out / 'order_vs_rpm.png').exists()
    summary = (out / 'summary.md').read_text()
    assert f'{nums["order_reduction_db"]:.1f} dB' in summary


def test_the_db_numbers_recomputed_from_the_bag_alone(idle_bag, tmp_path):
    """Decode with mcap + mcap_ros2 only, fit the firing order by least squares."""
    write_report(analyse_bag(idle_bag), tmp_path / 'rep')
    nums = json.loads((tmp_path / 'rep' / 'report.json').read_text())
    msgs = decode_all_mcap(mcap_file(idle_bag))
    t_on = min(m.start_time_ns for m in msgs['/acm/coil_command'] if m.enable)
    edges = np.concatenate([np.asarray(m.edge_time_ns) for m in msgs['/engine/cas']])
    revs = (len(edges) - 1) / 58.0              # 58 edges per turn of a 60-2 wheel
    f_fire = 2 * revs / ((edges[-1] - edges[0]) * 1e-9)
    t = np.concatenate([m.start_time_ns + np.arange(len(m.data)) * 1e9 / m.sample_rate_hz
                        for m in msgs['/lab/transmitted_force']])
    x = np.concatenate([np.asarray(m.data) for m in msgs['/lab/transmitted_force']])

    def levels(sel):
        ts, xs = t[sel] * 1e-9, x[sel] - x[sel].mean()
        basis = np.column_stack([np.cos(2 * np.pi * f_fire * ts),
                                 np.sin(2 * np.pi * f_fire * ts)])
        coef, *_ = np.linalg.lstsq(basis, xs, rcond=None)
        return math.hypot(*coef), math.sqrt(np.mean(xs ** 2))

    amp_off, rms_off = levels(t < t_on)
    amp_on, rms_on = levels(t >= t_on + 0.5e9)
    assert nums['order_reduction_db'] == pytest.approx(20 * math.log10(amp_off / amp_on),
                                                       abs=0.1)
    assert nums['rms_reduction_db'] == pytest.approx(20 * math.log10(rms_off / rms_on), abs=0.1)


def test_on_at_overrides_the_command_and_settle_is_left_out(idle_bag):
    rep = analyse_bag(idle_bag, ReportSettings(on_at_s=4.0, settle_s=1.0))
    assert rep.t_on_source == 'on-at' and rep.t_on_ns == 4_000_000_000
    assert rep.frames_on == 2            # 5.0 .. 6.0 s
    # "off" now holds a second of ACM on: the reduction reads lower than 20 dB.
    assert rep.order_reduction_db < RED - 1


def test_a_run_up_gets_an_order_versus_rpm_plot(tmp_path):
    bag = make_bag(tmp_path / 'runup', duration_s=8.0, rpm_start=900.0, rpm_end=3000.0,
                   on_at_s=4.0, noise_n=0.2)
    rep = analyse_bag(bag)
    assert rep.run_up
    assert rep.rpm_min < 1000 and rep.rpm_max > 2900
    assert rep.order_off_n == pytest.approx(AMP, rel=5e-3)
    assert rep.order_reduction_db == pytest.approx(RED, abs=0.1)
    files = write_report(rep, tmp_path / 'out')
    assert tmp_path / 'out' / 'order_vs_rpm.png' in files
    # A later report of an idle bag into the same folder removes the stale plot.
    write_report(analyse_bag(make_bag(tmp_path / 'idle', duration_s=2.0, on_at_s=1.0)),
                 tmp_path / 'out')
    assert not (tmp_path / 'out' / 'order_vs_rpm.png').exists()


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

    monkeypatch.setattr(report, '_plot', broken)
    with pytest.raises(OSError):
        write_report(rep, tmp_path / 'out')
    assert list(tmp_path.iterdir()) == []
