"""Order analysis on synthetic signals whose levels are known in dB."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_tools.orders import (
    CampbellAccumulator,
    CrankSpeedTracker,
    OrderTracker,
    SpectrumAccumulator,
    ac_rms,
    db,
    firing_frequency_hz,
    firing_order,
    order_amplitude,
    wrap_rad,
)

FS = 20000.0


def test_firing_frequency_of_the_four_cylinder_engine():
    assert firing_order(4) == 2.0
    assert firing_frequency_hz(750.0) == pytest.approx(25.0)
    assert firing_frequency_hz(3000.0) == pytest.approx(100.0)
    assert firing_frequency_hz(600.0, cylinders=6) == pytest.approx(30.0)


def test_db_and_wrap():
    assert db(10.0) == pytest.approx(20.0)
    assert db(1 / 5) == pytest.approx(-13.98, abs=0.01)
    assert math.isnan(db(0.0))
    assert wrap_rad(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_rad(math.pi) == pytest.approx(math.pi)


@pytest.mark.parametrize('freq_hz', [25.0, 37.3, 100.0])
def test_order_amplitude_reads_amplitude_and_phase_off_bin(freq_hz):
    t = np.arange(int(0.5 * FS)) / FS
    phase = 2 * np.pi * freq_hz * t
    x = 3.0 + 40.0 * np.cos(phase + 0.8) + 5.0 * np.cos(2 * phase + 0.1)
    a = order_amplitude(x, phase)
    assert abs(a) == pytest.approx(40.0, rel=1e-3)
    assert np.angle(a) == pytest.approx(0.8, abs=2e-3)


def test_ac_rms_of_a_sine_with_offset():
    t = np.arange(20000) / FS
    assert ac_rms(5.0 + 10.0 * np.sin(2 * np.pi * 50 * t)) == pytest.approx(
        10 / math.sqrt(2), rel=1e-6
    )


def test_spectrum_peak_reads_the_sine_amplitude_in_db():
    acc = SpectrumAccumulator(rate_hz=FS, segment_s=2.0, max_frequency_hz=500.0)
    t = np.arange(int(10 * FS)) / FS
    x = 60.0 * np.cos(2 * np.pi * 25.0 * t) + 6.0 * np.cos(2 * np.pi * 50.0 * t)
    for k in range(0, x.size, 200):  # fed block by block, as from a bag
        acc.add(x[k : k + 200])
    amp = acc.amplitude
    i25 = np.argmin(np.abs(acc.frequencies_hz - 25.0))
    i50 = np.argmin(np.abs(acc.frequencies_hz - 50.0))
    assert acc.segments == 9
    assert 20 * np.log10(amp[i25]) == pytest.approx(20 * np.log10(60.0), abs=0.01)
    assert 20 * np.log10(amp[i50]) == pytest.approx(20 * np.log10(6.0), abs=0.01)
    assert acc.frequencies_hz[-1] <= 500.0


def test_spectrum_break_drops_the_partial_segment():
    acc = SpectrumAccumulator(rate_hz=1000.0, segment_s=1.0)
    acc.add(np.ones(900))
    acc.break_()
    acc.add(np.ones(900))
    assert acc.segments == 0
    assert np.all(np.isnan(acc.amplitude))


def _wheel_edges(rpm_of_t, duration_s: float, *, teeth=60, missing=2) -> np.ndarray:
    t = np.arange(0, duration_s, 1e-6)
    angle = np.cumsum(2 * np.pi * rpm_of_t(t) / 60.0) * 1e-6
    pitch = 2 * np.pi / teeth
    n = np.arange(1, int(angle[-1] / pitch))
    n = n[(n % teeth) < teeth - missing]
    return (np.interp(n * pitch, angle, t) * 1e9).astype(np.int64)


def test_crank_speed_from_a_60_minus_2_wheel_in_blocks():
    edges = _wheel_edges(lambda t: np.full_like(t, 750.0), 1.0)
    tracker = CrankSpeedTracker()
    speeds = []
    for k in range(100):
        sel = edges[(edges >= k * 10_000_000) & (edges < (k + 1) * 10_000_000)]
        got = tracker.update(sel)
        if got is not None:
            speeds.append(got[1])
    assert len(speeds) >= 98
    assert np.allclose(speeds, 750.0, rtol=2e-3)


def test_crank_speed_follows_a_run_up():
    edges = _wheel_edges(lambda t: 1000.0 + 2000.0 * t, 1.0)
    tracker = CrankSpeedTracker()
    got = [
        tracker.update(edges[(edges >= k * 10_000_000) & (edges < (k + 1) * 10_000_000)])
        for k in range(100)
    ]
    got = [g for g in got if g is not None]
    t_mid = np.array([g[0] for g in got]) * 1e-9
    rpm = np.array([g[1] for g in got])
    assert np.allclose(rpm, 1000.0 + 2000.0 * t_mid, rtol=5e-3)


def test_order_tracker_follows_a_run_up_with_a_constant_amplitude():
    duration = 4.0
    t = np.arange(int(duration * FS)) / FS

    def rpm(t_s):
        return 1000.0 + 500.0 * t_s

    phase = 2 * np.pi * np.cumsum(2 * rpm(t) / 60.0) / FS
    x = 30.0 * np.cos(phase) + 3.0 * np.cos(2 * phase)
    tracker = OrderTracker(rate_hz=FS, frame_s=0.5, speed=lambda t_ns: rpm(t_ns * 1e-9))
    for k in range(0, x.size, 200):
        tracker.add(round(k / FS * 1e9), x[k : k + 200])
    assert len(tracker.frames) == 8
    for f in tracker.frames:
        assert abs(f.order) == pytest.approx(30.0, rel=2e-3)
        assert f.rms == pytest.approx(math.sqrt(30.0**2 / 2 + 3.0**2 / 2), rel=2e-3)
    assert tracker.frames[-1].rpm > tracker.frames[0].rpm + 1500


def test_order_tracker_restarts_its_frame_at_a_gap():
    tracker = OrderTracker(rate_hz=1000.0, frame_s=1.0, speed=lambda t: np.full(len(t), 600.0))
    tracker.add(0, np.zeros(600))
    tracker.add(2_000_000_000, np.zeros(600))  # 1.4 s missing
    assert tracker.frames == []
    tracker.add(2_600_000_000, np.zeros(400))
    assert len(tracker.frames) == 1
    assert tracker.frames[0].start_ns == 2_000_000_000


def test_order_tracker_measures_in_the_estimators_crank_angle():
    # Estimates every 10 ms of crank angle and speed; the force follows the
    # HarmonicEstimate convention F = A cos(2 theta + phase).
    w = 2 * np.pi * 750 / 60
    rt = np.arange(0, 2_000_000_000, 10_000_000, dtype=np.int64)
    ang = (w * rt * 1e-9) % (4 * np.pi)
    ref = (rt, ang, np.full(rt.size, w), np.full(rt.size, 50.0), np.full(rt.size, -1.2))
    t = np.arange(int(2 * FS)) / FS
    x = 45.0 * np.cos(2 * w * t - 1.2)
    tracker = OrderTracker(
        rate_hz=FS, frame_s=0.5, speed=lambda t_ns: np.full(len(t_ns), 750.0), reference=ref
    )
    tracker.add(0, x)
    f = tracker.frames[1]
    assert abs(f.measured) == pytest.approx(45.0, rel=1e-3)
    assert np.angle(f.measured) == pytest.approx(-1.2, abs=1e-3)
    assert abs(f.estimated) == pytest.approx(50.0)
    assert np.angle(f.estimated) == pytest.approx(-1.2)


def test_campbell_frames_read_a_sweeping_order_and_restart_at_a_gap():
    """A 3 N second order through a run-up: each frame reads it at the speed of its middle."""

    def rpm_at(t_ns):
        return 900.0 + 300.0 * np.asarray(t_ns, dtype=float) * 1e-9  # 300 rpm/s

    camp = CampbellAccumulator(rate_hz=FS, frame_s=0.2, speed=rpm_at, max_frequency_hz=300.0)
    block = 200
    t = np.arange(round(3.0 * FS)) / FS
    angle = 2 * np.pi * (900.0 * t + 150.0 * t**2) / 60.0  # crank angle [rad]
    x = 3.0 * np.cos(2 * angle) + 0.5
    for k in range(0, t.size, block):
        if 1.5 <= k / FS < 1.6:
            continue  # 0.1 s lost
        camp.add(round(k / FS * 1e9), x[k : k + block])
    amp, rpm, mid = camp.amplitude, camp.rpm, camp.mid_ns * 1e-9
    assert camp.frequencies_hz[-1] <= 300.0 and amp.shape == (mid.size, camp.frequencies_hz.size)
    # Frames of 0.2 s every 0.1 s: 0.0-1.5 s gives middles 0.1 .. 1.4 s, 1.6-3.0 s gives
    # 1.7 .. 2.9 s; none over the gap.
    np.testing.assert_allclose(
        mid, np.r_[np.arange(1, 15), np.arange(17, 30)] * 0.1 - 0.5 / FS, atol=1e-9
    )
    np.testing.assert_allclose(rpm, 900.0 + 300.0 * mid)
    hz = 2 * rpm / 60.0  # the order's frequency at each frame's middle
    near = np.abs(camp.frequencies_hz[None, :] - hz[:, None]) <= 5.0
    peak = np.where(near, amp, 0.0).max(axis=1)
    np.testing.assert_allclose(peak, 3.0, rtol=0.16)  # Hann scalloping: at most -1.4 dB
    far = (np.abs(camp.frequencies_hz[None, :] - hz[:, None]) > 25.0) & (
        camp.frequencies_hz[None, :] > 10.0
    )
    assert amp[far].max() < 0.02 * 3.0  # nothing but the order (and the removed mean)
