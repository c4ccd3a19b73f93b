"""Enable, ramps and the estimate watchdog (acm_controller.core.supervisor and the Controller)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.errors import InputError
from acm_controller.core.supervisor import Supervisor
from acm_model.params import load_actuator_params, load_mount_params

MS = 1_000_000
W = 2 * math.pi * 750 / 60  # idle: 25 Hz firing


@pytest.fixture(scope='module')
def params():
    return load_mount_params(), load_actuator_params()


def _estimate(t_ns, *, valid=True, status='OK', amplitude=30.0):
    theta = (W * t_ns * 1e-9) % (4 * math.pi)
    return Estimate(t_ns, valid, status, theta, W, (2.0,), (amplitude,), (0.4,))


def _controller(params, **kw):
    # No plant here: no sensed runner and no margin for missed runner motion.
    kw = {'runner_sensing': False, 'deviation_prior_m': 0.0, **kw}
    return Controller(ControllerSettings(**kw), *params)


def test_watchdog_trips_after_50_ms_and_the_currents_are_zero_after_it(params):
    ctl = _controller(params, ramp_s=0.05)
    windows = []
    for t in range(0, 1001, 10):  # estimates every 10 ms up to t = 1.0 s, then none
        ctl.on_estimate(_estimate(t * MS))
        windows.append(ctl.command((t + 10) * MS, now_ns=t * MS))
    assert np.max(windows[-1].current_1_a) > 1.0 and windows[-1].reason == 'ok'
    for t in range(1010, 1101, 10):
        windows.append(ctl.command((t + 10) * MS, now_ns=t * MS))
    deadline = 1050 * MS
    for w in windows:
        after = w.sample_times_ns() >= deadline
        assert not np.any(w.current_1_a[after]) and not np.any(w.current_2_a[after])
    late = ctl.command(1070 * MS, now_ns=1052 * MS)
    assert not late.enable and late.reason == 'no valid estimate for 52 ms'
    assert ctl.supervisor.status(1049 * MS).tripped is False
    assert ctl.supervisor.status(1050 * MS).tripped is True
    # A window sent before the outage already fades by itself (the amplifier keeps playing it).
    last_good = windows[100]
    assert last_good.start_time_ns == 1010 * MS
    times = last_good.sample_times_ns()
    assert np.max(last_good.current_1_a[times < 1030 * MS]) > 1.0


def test_ramps_are_monotonic(params):
    sup = Supervisor(ramp_s=0.2, watchdog_s=0.05, fault_ramp_s=0.02)
    gains = []
    for t in range(0, 1000, 10):
        sup.on_estimate(t * MS, valid=True)
        if t == 500:
            sup.set_enabled(False, now_ns=t * MS)
        gains.append(sup.gain((t + np.arange(10)) * MS))
    g = np.concatenate(gains)
    up, down = g[:500], g[500:]
    assert np.all(np.diff(up) >= 0) and up[0] == 0.0 and up[199] == pytest.approx(0.995)
    assert up[-1] == 1.0
    assert np.all(np.diff(down) <= 0) and down[200:].max() == 0.0
    assert down[100] == pytest.approx(0.5)
    # The coil current envelope follows: its peak per firing period grows through the ramp.
    ctl = _controller(params, ramp_s=0.2, precompensation=False)
    peaks = []
    for t in range(0, 300, 10):
        ctl.on_estimate(_estimate(t * MS))
        peaks.append(np.max(ctl.command((t + 10) * MS, now_ns=t * MS).current_1_a[:200]))
    per_period = [max(peaks[i : i + 4]) for i in range(0, 28, 4)]
    assert np.all(np.diff(per_period) >= -1e-9) and per_period[-1] > 1.8 * per_period[0]


def test_disable_gives_zero_currents(params):
    off = _controller(params, enable=False)
    for t in range(0, 200, 10):
        off.on_estimate(_estimate(t * MS))
        w = off.command((t + 10) * MS, now_ns=t * MS)
        assert not w.enable and not w.current_1_a.any() and not w.current_2_a.any()
    assert w.reason == 'disabled by parameter'

    ctl = _controller(params, ramp_s=0.1)
    for t in range(0, 700, 10):
        if t == 300:
            ctl.set_enabled(False, now_ns=t * MS)
        ctl.on_estimate(_estimate(t * MS))
        w = ctl.command((t + 10) * MS, now_ns=t * MS)
        if t >= 400:
            assert not w.enable and not w.current_1_a.any() and not w.current_2_a.any()
    assert w.reason == 'disabled at runtime'
    ctl.set_enabled(True, now_ns=700 * MS)
    ctl.on_estimate(_estimate(700 * MS))
    assert ctl.command(710 * MS, now_ns=700 * MS).enable
    ctl.apply_settings(
        ControllerSettings(enable=False, ramp_s=0.1, runner_sensing=False, deviation_prior_m=0.0),
        now_ns=710 * MS,
    )
    w = ctl.command(820 * MS, now_ns=820 * MS)
    assert not w.current_1_a.any() and w.reason == 'disabled by parameter'


@pytest.mark.parametrize('status', ['SYNCING', 2])
def test_an_invalid_estimate_fades_out_fast_and_says_why(params, status):
    ctl = _controller(params, ramp_s=0.05)
    for t in range(0, 300, 10):
        ctl.on_estimate(_estimate(t * MS))
    ctl.on_estimate(_estimate(300 * MS, valid=False, status=status))
    w = ctl.command(300 * MS, now_ns=300 * MS)
    assert w.reason == 'estimate invalid: SYNCING'
    times = w.sample_times_ns()
    both = np.maximum(w.current_1_a, w.current_2_a)
    assert np.max(both[times < 305 * MS]) > 0.5  # a fade, not a step
    after = times >= 300 * MS + round(ctl.settings.watchdog_ramp_s * 1e9)
    assert not w.current_1_a[after].any() and not w.current_2_a[after].any()


def test_a_non_finite_estimate_counts_as_invalid(params):
    ctl = _controller(params)
    ctl.on_estimate(_estimate(0))
    ctl.on_estimate(_estimate(10 * MS, amplitude=math.nan))
    assert (
        ctl.command(20 * MS, now_ns=10 * MS).reason
        == 'estimate invalid: non-finite amplitude or phase'
    )


def test_recovery_after_the_watchdog_ramps_in_from_zero(params):
    sup = Supervisor(ramp_s=0.2, watchdog_s=0.05, fault_ramp_s=0.02)
    for t in range(0, 500, 10):
        sup.on_estimate(t * MS, valid=True)
    assert sup.gain([490 * MS])[0] == 1.0
    sup.on_estimate(800 * MS, valid=True)  # 310 ms later
    g = sup.gain(np.array([800, 850, 900, 1000]) * MS)
    np.testing.assert_allclose(g[:1], [0.0])
    for t in range(810, 901, 10):
        sup.on_estimate(t * MS, valid=True)
    assert sup.gain([900 * MS])[0] == pytest.approx(0.5)
    for t in range(910, 1001, 10):
        sup.on_estimate(t * MS, valid=True)
    assert sup.gain([1000 * MS])[0] == pytest.approx(1.0)


def test_supervisor_is_driven_only_by_the_times_given():
    def run():
        sup = Supervisor()
        for t in (0, 10, 20, 70, 80):
            sup.on_estimate(t * MS, valid=True)
        return sup.gain(np.arange(0, 200, 1) * MS)

    np.testing.assert_array_equal(run(), run())


def test_a_fade_longer_than_the_watchdog_is_rejected():
    with pytest.raises(InputError, match='must not exceed the watchdog'):
        Supervisor(watchdog_s=0.05, fault_ramp_s=0.06)
