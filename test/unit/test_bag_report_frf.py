"""acm-report's measured frequency response (H1, coherence) on an exciter bag of known physics.

The bag: a band-limited random displacement of the engine side (the exciter), the chassis
force the datasheet mount model gives for it with the chassis fixed (acm_model's discrete
mount at 20 kHz), scaled by 1/4 from the switch-on (what an ACM that meets the paper's
exciter goal leaves), the displacement at 10 kHz and the force at 20 kHz as mount_sim
publishes them.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from acm_bag.recorder import BagRecorder
from acm_bag.typestore import project_typestore
from acm_model.mount import DiscreteMount, frequency_response
from acm_model.params import load_mount_params
from acm_tools import report

FS = 20000.0
DURATION_S, ON_AT_S = 24.0, 12.0
ON_GAIN = 0.25


def _exciter_bag(path, *, duration_s=DURATION_S, displacement=True):
    rng = np.random.default_rng(7)
    n = round(duration_s * FS)
    sos = butter(4, 400.0, fs=FS, output='sos')
    x = sosfilt(sos, rng.normal(0.0, 1.0, n))
    x *= 50e-6 / x.std()  # 50 um RMS
    mount = DiscreteMount(load_mount_params(), dt_s=1.0 / FS)
    u = np.zeros((n, 4))
    u[:, 0] = x
    force = mount.simulate(u)[:, 1]
    t = np.arange(n) / FS
    force[t >= ON_AT_S] *= ON_GAIN
    store = project_typestore()
    ty = store.types
    rec = BagRecorder(path, typestore=store)
    rec.open()
    topics = ('/lab/transmitted_force', '/acm/harmonic')
    if displacement:
        topics += ('/lab/engine_displacement',)
    for topic in topics:
        rec.add_topic(
            topic, 'acm_msgs/msg/' + ('HarmonicEstimate' if 'harm' in topic else 'SampledSignal')
        )

    def header(end_ns):
        return ty['std_msgs/msg/Header'](
            stamp=ty['builtin_interfaces/msg/Time'](
                sec=end_ns // 1_000_000_000, nanosec=end_ns % 1_000_000_000
            ),
            frame_id='',
        )

    block = 200
    w = 750.0 * 2 * math.pi / 60
    for k in range(n // block):
        s_ns, e_ns = k * 10_000_000, (k + 1) * 10_000_000
        sig = ty['acm_msgs/msg/SampledSignal']
        for topic, data, rate, q in (
            ('/lab/engine_displacement', x[k * block : (k + 1) * block : 2], FS / 2, 'm'),
            ('/lab/transmitted_force', force[k * block : (k + 1) * block], FS, 'N'),
        ):
            m = sig(
                header=header(e_ns),
                start_time_ns=s_ns,
                sample_rate_hz=rate,
                sequence=k,
                quantity=topic,
                unit=q,
                data=np.ascontiguousarray(data),
            )
            if topic in topics:
                rec.write(topic, e_ns, bytes(store.serialize_cdr(m, 'acm_msgs/msg/SampledSignal')))
        if k % 10 == 0:  # the rig's reference: a steady "crank" at 750 rev/min
            h = ty['acm_msgs/msg/HarmonicEstimate'](
                header=header(e_ns),
                valid=True,
                status=0,
                crank_angle_rad=(w * e_ns * 1e-9) % (4 * math.pi),
                engine_speed_rad_s=w,
                engine_speed_rpm=750.0,
                load=0.0,
                window_s=0.16,
                order=np.array([2.0]),
                frequency_hz=np.array([25.0]),
                amplitude_n=np.array([1.0]),
                phase_rad=np.array([0.0]),
                speed_amplitude_rad_s=np.array([0.0]),
                speed_phase_rad=np.array([0.0]),
                quality=np.array([1.0]),
            )
            rec.write(
                '/acm/harmonic',
                e_ns,
                bytes(store.serialize_cdr(h, 'acm_msgs/msg/HarmonicEstimate')),
            )
    rec.close()
    return path


@pytest.fixture(scope='module')
def exciter_report(tmp_path_factory):
    root = tmp_path_factory.mktemp('frf')
    bag = _exciter_bag(root / 'exciter')
    out = root / 'rep'
    assert report.main(['acm-report', str(bag), '--out', str(out), '--on-at', str(ON_AT_S)]) == 0
    return out


def test_the_measured_frequency_response_is_the_models_off_and_a_quarter_of_it_on(
    exciter_report,
):
    nums = json.loads((exciter_report / 'report.json').read_text())
    assert nums['frf_segment_s'] == 1.0
    # 1 s segments every 0.5 s: 12 s off give 23; on from 12.5 s (settle 0.5 s) to the
    # displacement's last sample (23.9999 s; the force's last 50 us are beyond it) 21.
    assert nums['frf_segments_off'] == 23 and nums['frf_segments_on'] == 21
    with (exciter_report / 'frf.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    f = np.array([float(r['frequency_hz']) for r in rows])
    band = (f >= 10.0) & (f <= 200.0)
    k_yx = np.abs(frequency_response(load_mount_params(), f[band]).kyx)
    model = np.array([float(r['model_abs_n_per_m']) for r in rows])[band]
    np.testing.assert_allclose(model, k_yx, rtol=1e-5)  # (six digits in the csv)
    off = np.array([float(r['off_abs_n_per_m']) for r in rows])[band]
    on = np.array([float(r['on_abs_n_per_m']) for r in rows])[band]
    coh_off = np.array([float(r['off_coherence']) for r in rows])[band]
    coh_on = np.array([float(r['on_coherence']) for r in rows])[band]
    np.testing.assert_allclose(off, k_yx, rtol=0.03)
    np.testing.assert_allclose(on, ON_GAIN * k_yx, rtol=0.03)
    assert coh_off.min() > 0.99 and coh_on.min() > 0.99
    assert (exciter_report / 'frf.png').stat().st_size > 0
    assert 'Measured frequency response' in (exciter_report / 'summary.md').read_text()


def test_a_bag_without_the_displacement_has_no_frequency_response(tmp_path):
    bag = _exciter_bag(tmp_path / 'no_x', duration_s=4.0, displacement=False)
    rep = report.analyse_bag(bag)
    assert 'frf' not in rep.curves
    assert rep.frf_segment_s is None and rep.frf_segments_off == rep.frf_segments_on == 0
    out = tmp_path / 'rep'
    report.write_report(rep, out)
    assert not (out / 'frf.csv').exists() and not (out / 'frf.png').exists()
    assert 'Measured frequency response' not in (out / 'summary.md').read_text()


def test_the_stiffness_is_read_at_the_peaks_both_states_share():
    from acm_tools.report.frf import stiffness_at_peaks

    f = np.arange(0.0, 11.0)
    sxx = np.full(f.size, 1e-6)
    sxx[[3, 7]] = 1.0  # the exciter's two steps
    sxx[2] = sxx[4] = 0.25  # (a Hann window's leakage: not peaks)
    h_off = np.full(f.size, 2.0e5 + 0j)
    h_on = h_off * 0.1
    coh = np.ones(f.size)
    curves = {
        'frequencies_hz': f,
        'off': (h_off, coh, 4),
        'on': (h_on, coh, 4),
        'sxx': {'off': sxx, 'on': np.where(f == 7, 1e-5, sxx)},  # 7 Hz not excited when on
    }
    rows = stiffness_at_peaks(curves)
    assert [r['frequency_hz'] for r in rows] == [3.0]
    assert rows[0]['ratio'] == pytest.approx(0.1)
    assert rows[0]['off_n_per_m'] == pytest.approx(2.0e5)
    # a state without segments: nothing to compare
    assert stiffness_at_peaks({**curves, 'on': (h_on, coh, 0)}) == []
