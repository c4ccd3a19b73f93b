"""Anti-vibration force phasors and their synthesis (acm_controller.core.force, Eq. 24)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_loop import run_loop

from acm_controller.core import force
from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.errors import InputError
from acm_model.mount import INPUTS, OUTPUTS, frequency_response, state_space
from acm_model.params import load_actuator_params, load_mount_params


@pytest.fixture(scope='module')
def mount():
    return load_mount_params()


@pytest.fixture(scope='module')
def actuator():
    return load_actuator_params()


@pytest.mark.parametrize('rpm', [750.0, 1500.0, 3000.0])
def test_actuator_force_cancels_the_chassis_harmonic_through_t_yc(mount, rpm):
    w = rpm * 2 * math.pi / 60
    orders = [2.0, 4.0, 6.0]
    ph = force.anti_vibration_phasors(
        mount,
        orders=orders,
        amplitude_n=[30.0, 8.0, 2.0],
        phase_rad=[0.4, -2.0, 3.0],
        speed_rad_s=w,
    )
    resp = frequency_response(mount, np.array(orders) * w / (2 * math.pi))
    residual = ph.chassis_n + resp.tyc * ph.actuator_n
    assert np.all(np.abs(residual) / np.abs(ph.chassis_n) < 1e-9)
    # The engine motion that goes with it makes exactly the estimated harmonic.
    np.testing.assert_allclose(resp.kyx * ph.engine_m, ph.chassis_n, rtol=1e-12)


@pytest.mark.parametrize('freq_hz', [25.0, 60.0, 100.0])
def test_runner_prediction_is_the_mount_response_to_engine_motion_and_force(mount, freq_hz):
    # x_r = T_xc X + H_c f_c, checked against the state-space model (Eqs. 1-6).
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0], amplitude_n=[40.0], phase_rad=[1.0], speed_rad_s=math.pi * freq_hz
    )
    ss = state_space(mount)
    s = 2j * math.pi * freq_hz
    g = ss.c @ np.linalg.solve(s * np.eye(4) - ss.a, ss.b) + ss.d
    u = np.zeros(4, dtype=complex)
    u[INPUTS.index('x')] = ph.engine_m[0]
    u[INPUTS.index('f_c')] = ph.actuator_n[0]
    out = g @ u
    assert out[OUTPUTS.index('x_r')] == pytest.approx(ph.runner_m[0], rel=1e-9)
    assert abs(out[OUTPUTS.index('F_y')]) < 1e-9 * abs(ph.chassis_n[0])  # cancelled


def test_synthesis_predicts_the_crank_angle_from_the_stamp(mount):
    w = 2 * math.pi * 1200 / 60
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0], amplitude_n=[20.0], phase_rad=[0.7], speed_rad_s=w
    )
    crank = force.CrankReference(stamp_ns=5_000_000_000, angle_rad=1.0, speed_rad_s=w)
    wf = force.synthesize(
        ph, crank, start_ns=5_013_000_000, sample_rate_hz=20000.0, duration_s=0.03
    )
    assert wf.time_ns.dtype == np.int64 and wf.time_ns.size == 600
    assert wf.time_ns[0] == 5_013_000_000 and wf.time_ns[1] - wf.time_ns[0] == 50_000
    theta = 1.0 + w * (wf.time_ns - crank.stamp_ns) * 1e-9
    np.testing.assert_allclose(wf.crank_angle_rad, np.mod(theta, 4 * math.pi), atol=1e-9)
    c = ph.actuator_n[0]
    np.testing.assert_allclose(wf.force_n, abs(c) * np.cos(2 * theta + np.angle(c)), atol=1e-9)


def test_delay_compensation_advances_the_waveform(mount):
    w = 2 * math.pi * 3000 / 60
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0], amplitude_n=[20.0], phase_rad=[0.0], speed_rad_s=w
    )
    crank = force.CrankReference(0, 0.0, w)
    base = force.synthesize(ph, crank, start_ns=0, n_samples=400)
    ahead = force.synthesize(ph, crank, start_ns=0, n_samples=400, delay_s=100e-6)
    # Sample i + 2 (100 us later at 20 kHz) of the plain waveform is sample i of the advanced one.
    np.testing.assert_allclose(ahead.force_n[:-2], base.force_n[2:], atol=1e-9)
    np.testing.assert_allclose(ahead.crank_angle_rad, base.crank_angle_rad)


def test_overlapping_windows_agree_where_they_overlap(mount):
    w = 2 * math.pi * 900 / 60
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0, 4.0], amplitude_n=[25.0, 5.0], phase_rad=[0.2, 1.2], speed_rad_s=w
    )
    crank = force.CrankReference(0, 2.0, w)
    a = force.synthesize(ph, crank, start_ns=10_000_000)
    b = force.synthesize(ph, crank, start_ns=20_000_000)
    np.testing.assert_allclose(a.force_n[200:], b.force_n[:400], atol=1e-9)
    np.testing.assert_allclose(a.runner_m[200:], b.runner_m[:400], atol=1e-15)


def test_common_period_of_orders():
    w = 100.0
    assert force.common_period_s([2.0], w) == pytest.approx(math.pi / w)
    assert force.common_period_s([2.0, 4.0, 6.0], w) == pytest.approx(math.pi / w)
    assert force.common_period_s([2.0, 3.0], w) == pytest.approx(2 * math.pi / w)
    assert force.common_period_s([1.5, 2.0], w) == pytest.approx(4 * math.pi / w)


def test_bad_requests_are_rejected_with_the_value(mount):
    with pytest.raises(InputError, match='finite'):
        force.anti_vibration_phasors(
            mount, orders=[2.0], amplitude_n=[math.nan], phase_rad=[0.0], speed_rad_s=100.0
        )
    with pytest.raises(InputError, match='speed'):
        force.anti_vibration_phasors(
            mount, orders=[2.0], amplitude_n=[1.0], phase_rad=[0.0], speed_rad_s=0.0
        )
    with pytest.raises(InputError, match='one amplitude and one phase per order'):
        force.anti_vibration_phasors(
            mount, orders=[2.0, 4.0], amplitude_n=[1.0], phase_rad=[0.0], speed_rad_s=100.0
        )
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0], amplitude_n=[1.0], phase_rad=[0.0], speed_rad_s=100.0
    )
    with pytest.raises(InputError, match='5000'):
        force.synthesize(
            ph, force.CrankReference(0, 0.0, 100.0), start_ns=0, sample_rate_hz=1000.0
        )


@pytest.mark.parametrize('mode, freq_hz', [('flux', 25.0), ('shaped', 25.0), ('shaped', 50.0)])
def test_controller_cancels_the_chassis_force_of_the_time_domain_mount(
    mount, actuator, mode, freq_hz
):
    # End to end: estimate -> Eq. 24 -> shaping -> coil force (Eq. 13 at the simulated runner
    # position) -> mount (Eqs. 1-6); the estimate is the passive chassis harmonic K_yx X.
    w = math.pi * freq_hz
    x = 0.08e-3 * np.exp(0.3j)
    f_passive = complex(frequency_response(mount, freq_hz).kyx[0] * x)
    # The runner of this rig moves exactly as planned: no sensing, no margin for missed motion.
    # (The rig applies the planned currents, so the flux drive runs as the current drive of its
    # plan here; at 50 Hz its 50 N would need more than 13.5 V as a sine: see flux_drive.)
    settings = ControllerSettings(
        mode=mode,
        ramp_s=0.05,
        delay_compensation_s=0.5 / 20000.0 if mode != 'flux' else 0.0,
        runner_sensing=False,
        deviation_prior_m=0.0,
    )
    ctl = Controller(settings, mount, actuator)

    def on_block(t_ns, theta):
        ctl.on_estimate(
            Estimate(
                t_ns,
                True,
                'OK',
                theta,
                w,
                (2.0,),
                (abs(f_passive),),
                (float(np.angle(f_passive)),),
            )
        )
        return ctl.command(t_ns + 10_000_000, now_ns=t_ns)

    res = run_loop(
        mount, actuator, engine_phasor_m=x, speed_rad_s=w, seconds=0.5, on_block=on_block
    )
    residual = res.harmonic(2.0, w, after_s=0.3)
    reduction_db = 20 * math.log10(abs(residual) / abs(f_passive))
    assert reduction_db < -30.0, reduction_db
    assert not res.windows[-1].saturated


def test_the_crank_prediction_follows_the_speed_ripple_it_is_given():
    # A crank at idle: 78.5 rad/s with the firing order's ripple 2.3 rad/s (engine_sim's
    # defaults), integrated finely; predicted from one stamp over 30 ms with and without it.
    w, k, s_k = 78.54, 2.0, 2.3 * np.exp(0.7j)
    dt, n = 1e-6, 30_000
    theta = np.empty(n)
    theta[0] = 1.0
    for i in range(1, n):  # midpoint steps of d theta / dt = w + |S| cos(k theta + arg S)
        a = theta[i - 1]
        mid = a + 0.5 * dt * (w + abs(s_k) * np.cos(k * a + np.angle(s_k)))
        theta[i] = a + dt * (w + abs(s_k) * np.cos(k * mid + np.angle(s_k)))
    line = force.CrankReference(0, 1.0, w)
    ripple = force.CrankReference(0, 1.0, w, (k,), (s_k,))
    err_line = np.max(np.abs(line.angle_at(0, n, 1 / dt) - theta))
    err_ripple = np.max(np.abs(ripple.angle_at(0, n, 1 / dt) - theta))
    assert np.degrees(err_line) > 0.5  # the mean-speed line alone is off by most of a degree
    assert np.degrees(err_ripple) < 0.1 * np.degrees(err_line)  # 0.06 of 1.2 deg measured
    # Empty ripple: the line, bit for bit.
    assert np.array_equal(
        force.CrankReference(0, 1.0, w, (), ()).angle_at(0, 100, 1e4), line.angle_at(0, 100, 1e4)
    )
