"""Filtered-x LMS full-sensor peer (acm_controller.core.fxlms)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_loop import run_loop

from acm_controller.core.fxlms import FxlmsController, FxlmsSettings, demodulate
from acm_model.errors import ParameterError
from acm_model.mount import frequency_response
from acm_model.params import load_actuator_params, load_mount_params
from acm_model.settings import settings_from_mapping

MS = 1_000_000
RATE = 20000.0
BLOCK = 200


@pytest.fixture(scope='module')
def mount():
    return load_mount_params()


@pytest.fixture(scope='module')
def actuator():
    return load_actuator_params()


def _tone_plant_run(mount, actuator, *, freq_hz, path_error=1.0 + 0j, seconds=1.0, step_size=0.3):
    """Pure-tone plant: F_y = Re((D + S W_applied) e^{j 2 theta}) with S = path_error T_yc.

    The applied force is the intended force phasor of the window the amplifier plays,
    so the loop has the pipeline's one-block delay.
    """
    w = math.pi * freq_hz
    s_true = path_error * frequency_response(mount, freq_hz).tyc[0]
    d = 10.0 * np.exp(0.7j)  # within what the coils can cancel at 100 Hz (25 N actuator force)
    # The current drive (shaped): the supply-limited fundamental is pre-distorted there.
    ctl = FxlmsController(
        FxlmsSettings(step_size=step_size, ramp_s=0.0, mode='shaped'), mount, actuator
    )
    playing = None
    residual = []
    for b in range(int(seconds * RATE / BLOCK)):
        t_ns = b * BLOCK * 50_000
        ctl.on_crank(t_ns, (w * t_ns * 1e-9) % (4 * math.pi), w)
        win = ctl.command(t_ns + 10 * MS, now_ns=t_ns)
        applied = (
            0j
            if playing is None
            else playing.force_amplitude_n * np.exp(1j * playing.force_phase_rad)
        )
        e_phasor = d + s_true * applied
        t = t_ns * 1e-9 + np.arange(BLOCK) / RATE
        ctl.on_error_block(t_ns, RATE, np.real(e_phasor * np.exp(2j * w * t)))
        residual.append(abs(e_phasor) / abs(d))
        playing = win
    return np.array(residual), ctl


@pytest.mark.parametrize('freq_hz', [25.0, 50.0, 100.0])
def test_fxlms_converges_on_a_pure_tone_plant(mount, actuator, freq_hz):
    res, ctl = _tone_plant_run(mount, actuator, freq_hz=freq_hz)
    assert 20 * math.log10(res[-1]) < -30.0
    assert ctl.updates > 10


@pytest.mark.parametrize('path_error', [1.1, 0.9, 1.1 * np.exp(0.1j), 0.9 * np.exp(-0.1j)])
def test_fxlms_stays_stable_with_a_10_percent_secondary_path_error(mount, actuator, path_error):
    res, _ = _tone_plant_run(mount, actuator, freq_hz=50.0, path_error=path_error, seconds=1.5)
    assert 20 * math.log10(res[-1]) < -30.0
    assert np.all(res[-50:] < 0.05)  # converged and staying there, not oscillating


def test_fxlms_cancels_the_chassis_force_of_the_time_domain_mount(mount, actuator):
    # The full chain: crank reference -> weights -> shaping -> Eq. 13 at the simulated runner
    # -> mount (Eqs. 1-6) -> load cell -> demodulation; with a 10 % actuator-gain error
    # (the secondary path is 10 % off the model).
    w = math.pi * 50.0
    x = 0.05e-3 * np.exp(0.3j)
    f_passive = abs(frequency_response(mount, 50.0).kyx[0] * x)
    for force_gain in (1.0, 1.1):
        ctl = FxlmsController(
            FxlmsSettings(step_size=0.3, ramp_s=0.0, delay_compensation_s=0.5 / RATE),
            mount,
            actuator,
        )

        def on_block(t_ns, theta, ctl=ctl):
            ctl.on_crank(t_ns, theta, w)
            return ctl.command(t_ns + 10 * MS, now_ns=t_ns)

        res = run_loop(
            mount,
            actuator,
            engine_phasor_m=x,
            speed_rad_s=w,
            seconds=0.6,
            on_block=on_block,
            on_error=ctl.on_error_block,
            force_gain=force_gain,
        )
        residual = abs(res.harmonic(2.0, w, after_s=0.4))
        assert 20 * math.log10(residual / f_passive) < -30.0, force_gain


def test_fxlms_does_not_adapt_while_disabled(mount, actuator):
    ctl = FxlmsController(FxlmsSettings(enable=False), mount, actuator)
    w = math.pi * 40.0
    for b in range(50):
        t_ns = b * 10 * MS
        ctl.on_crank(t_ns, w * t_ns * 1e-9, w)
        win = ctl.command(t_ns + 10 * MS, now_ns=t_ns)
        assert not win.enable and not win.current_1_a.any()
        t = t_ns * 1e-9 + np.arange(200) / RATE
        ctl.on_error_block(t_ns, RATE, 30.0 * np.cos(2 * w * t))
    assert ctl.updates == 0 and not ctl.weights.any()
    assert win.reason == 'disabled by parameter' and win.mode == 'fxlms'


def test_demodulation_is_unbiased_over_part_of_a_period():
    theta = np.linspace(0.3, 0.3 + math.pi / 2, 100)  # a quarter of a period of order 1
    e = 3.0 + np.real((4.0 - 2.0j) * np.exp(1j * theta)) + np.real(0.5j * np.exp(2j * theta))
    got = demodulate([1.0, 2.0], theta, e)
    np.testing.assert_allclose(got, [4.0 - 2.0j, 0.5j], atol=1e-9)


def test_secondary_path_is_scheduled_with_the_speed(mount, actuator):
    ctl = FxlmsController(FxlmsSettings(orders=(2.0, 4.0)), mount, actuator)
    for w in (80.0, 250.0):
        expect = frequency_response(mount, np.array([2.0, 4.0]) * w / (2 * math.pi)).tyc
        np.testing.assert_allclose(ctl.secondary_path(w), expect)


def test_fxlms_settings_check_leakage_against_the_step():
    with pytest.raises(ParameterError, match='leakage'):
        settings_from_mapping(FxlmsSettings, {'step_size': 0.01, 'leakage': 0.05})
    with pytest.raises(ParameterError, match=r'step_size = 1\.5 is out of range'):
        settings_from_mapping(FxlmsSettings, {'step_size': 1.5})


def test_fxlms_keeps_the_weights_of_kept_orders_on_a_settings_change(mount, actuator):
    ctl = FxlmsController(FxlmsSettings(orders=(2.0, 4.0)), mount, actuator)
    ctl.weights = np.array([10.0 + 1j, 3.0])
    ctl.apply_settings(FxlmsSettings(orders=(2.0, 6.0), step_size=0.5), now_ns=0)
    np.testing.assert_array_equal(ctl.weights, [10.0 + 1j, 0.0])
    assert ctl.settings.step_size == 0.5
