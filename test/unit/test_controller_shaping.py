"""Current shaping (acm_controller.core.shaping): Eqs. 17-18 generalised, naive, bias, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_controller.core import force, shaping
from acm_controller.core.errors import InputError
from acm_model.actuator import magnetic_stiffness, maxwell_force, runner_stiffness_eq14
from acm_model.params import load_actuator_params, load_mount_params


@pytest.fixture(scope='module')
def mount():
    return load_mount_params()


@pytest.fixture(scope='module')
def actuator():
    return load_actuator_params()


def _periods(mount, *, freq_hz, amplitude_n, orders=(2.0,), amplitudes=None, n_periods=2):
    """Request and predicted runner motion over whole periods of the firing order."""
    w = math.pi * freq_hz
    amps = amplitudes or [amplitude_n]
    ph = force.anti_vibration_phasors(
        mount,
        orders=list(orders),
        amplitude_n=amps,
        phase_rad=[0.3 * i + 0.5 for i in range(len(orders))],
        speed_rad_s=w,
    )
    n = round(20000.0 * n_periods / freq_hz)
    wf = force.synthesize(ph, force.CrankReference(0, 0.0, w), start_ns=0, n_samples=n)
    return ph, wf, w


def _harmonics(signal, theta, order, count=10):
    return np.array(
        [2 * np.mean(signal * np.exp(-1j * h * order * theta)) for h in range(1, count + 1)]
    )


def _thd(h):
    return float(np.sqrt(np.sum(np.abs(h[1:]) ** 2)) / abs(h[0]))


@pytest.mark.parametrize(
    ('freq_hz', 'actuator_force_n'), [(25.0, 10.0), (25.0, 55.0), (60.0, 40.0), (100.0, 55.0)]
)
def test_shaped_currents_make_a_sinusoidal_force_at_the_predicted_gaps(
    mount, actuator, freq_hz, actuator_force_n
):
    resp_tyc = abs(force.frequency_response(mount, freq_hz).tyc[0])
    ph, wf, w = _periods(mount, freq_hz=freq_hz, amplitude_n=actuator_force_n * resp_tyc)
    sc = shaping.shape_currents(
        actuator, mount, wf.force_n, wf.runner_m, runner_from_force_m=wf.runner_from_force_m
    )
    assert sc.force_scale == 1.0 and not sc.saturated
    theta = w * wf.time_s
    f = maxwell_force(actuator, sc.current_1_a, sc.current_2_a, wf.runner_m)
    h = _harmonics(f, theta, 2.0)
    target = ph.actuator_n[0]
    assert abs(h[0] / target - 1.0) < 0.01
    assert _thd(h) < 0.01
    # The naive engineer's half-wave sine, sized for the same fundamental at the nominal gap,
    # distorts visibly (sin|sin| alone has a 20 % third harmonic).
    nv = shaping.shape_currents(
        actuator, mount, wf.force_n, wf.runner_m, mode='naive', stiffness_fraction=10.0
    )
    h_naive = _harmonics(
        maxwell_force(actuator, nv.current_1_a, nv.current_2_a, wf.runner_m), theta, 2.0
    )
    assert _thd(h_naive) > 0.15


def test_shaped_mode_with_eq15_runner_is_the_printed_eqs_17_18(mount, actuator):
    # The printed half-period windows mean the phase Omega t + phi, not t.
    big_f, omega, phi = 40.0, 2 * math.pi * 50.0, 0.6
    t = np.arange(800) / 20000.0
    psi = omega * t + phi
    k_eq14 = runner_stiffness_eq14(mount)
    x_eq15 = big_f / (k_eq14 - omega**2 * mount.runner_mass_kg) * np.sin(psi)
    sc = shaping.shape_currents(actuator, mount, big_f * np.sin(psi), x_eq15)
    mu0, n_turns, ap = (actuator.permeability_h_per_m, actuator.coil_turns, actuator.pole_area_m2)
    root = np.sqrt(4 * big_f * np.abs(np.sin(psi)) / (mu0 * n_turns**2 * ap))
    positive = np.mod(psi, 2 * math.pi) <= math.pi
    i1 = np.where(positive, root * (actuator.nominal_gap_m - x_eq15), 0.0)
    i2 = np.where(positive, 0.0, root * (actuator.nominal_gap_m + x_eq15))
    np.testing.assert_allclose(sc.current_1_a, i1, atol=1e-9)
    np.testing.assert_allclose(sc.current_2_a, i2, atol=1e-9)


def test_naive_current_gives_the_requested_fundamental_at_the_nominal_gap(actuator, mount):
    theta = np.linspace(0, 2 * math.pi, 4000, endpoint=False)
    req = 30.0 * np.sin(theta)
    nv = shaping.shape_currents(actuator, mount, req, 0.0, mode='naive', stiffness_fraction=10.0)
    assert np.max(nv.current_1_a) == pytest.approx(shaping.naive_current_amplitude(actuator, 30))
    h = _harmonics(maxwell_force(actuator, nv.current_1_a, nv.current_2_a, 0.0), theta, 1.0)
    assert abs(h[0]) == pytest.approx(30.0, rel=1e-3)
    assert abs(h[2]) / abs(h[0]) == pytest.approx(0.2, rel=1e-2)  # sin|sin|: b3 / b1 = 1/5


def test_smooth_splits_keep_the_force_exact(actuator, mount):
    theta = np.linspace(0, 4 * math.pi, 3000)
    req = 35.0 * np.sin(theta) + 5.0 * np.cos(3 * theta)
    x = 0.3e-3 * np.sin(theta - 0.4)
    for split, b in (('smooth', 4.0), ('flux', 12.0)):
        sc = shaping.shape_currents(actuator, mount, req, x, split=split, smoothing_n=b)
        assert np.min(sc.current_1_a) > 0.0 and np.min(sc.current_2_a) > 0.0  # no zero crossing
        np.testing.assert_allclose(
            maxwell_force(actuator, sc.current_1_a, sc.current_2_a, x), req, atol=1e-9
        )


def test_currents_never_exceed_i_max_for_any_request(actuator, mount):
    rng = np.random.default_rng(7)
    i_max = actuator.max_current_a
    k_run = runner_stiffness_eq14(mount)
    for case in range(150):
        mode = shaping.MODES[case % 3]
        w = rng.uniform(40.0, 330.0)
        n_orders = int(rng.integers(1, 4))
        orders = [2.0, 4.0, 6.0][:n_orders]
        amp = 10 ** rng.uniform(-3, 9, size=n_orders)
        ph = force.anti_vibration_phasors(
            mount,
            orders=orders,
            amplitude_n=amp,
            phase_rad=rng.uniform(-4, 4, size=n_orders),
            speed_rad_s=w,
        )
        wf = force.synthesize(
            ph,
            force.CrankReference(0, rng.uniform(0, 12), w),
            start_ns=int(rng.integers(0, 10**9)),
            n_samples=600,
        )
        gain = np.clip(np.linspace(rng.uniform(-0.5, 1), rng.uniform(0, 1.5), 600), 0, 1)
        split = 'flux' if case % 2 else 'smooth'
        b = float(rng.uniform(0, 10)) if mode == 'shaped' else 0.0  # b [N] the drive would pick
        sc = shaping.shape_currents(
            actuator,
            mount,
            wf.force_n,
            wf.runner_m,
            mode=mode,
            runner_from_force_m=wf.runner_from_force_m,
            gain=gain,
            smoothing_n=b,
            split=split,
            bias_current_a=rng.uniform(0.1, 5.0),
        )
        for cur in (sc.current_1_a, sc.current_2_a):
            assert np.all(np.isfinite(cur)) and np.all(cur >= 0.0) and np.all(cur <= i_max)
        assert 0.0 <= sc.force_scale <= 1.0
        if sc.force_scale < 1.0:
            assert sc.saturated
        if mode == 'shaped' and sc.clipped_samples == 0:
            # Scaled cleanly: the same waveform shape and phase, times scale and gain.
            eff = sc.force_scale * gain
            x = wf.runner_m - (1 - eff) * wf.runner_from_force_m
            got = maxwell_force(actuator, sc.current_1_a, sc.current_2_a, x)
            peak = float(np.max(np.abs(wf.force_n)))
            assert np.max(np.abs(got - eff * wf.force_n)) <= 1e-6 * peak * sc.force_scale + 1e-9
            k_mag = magnetic_stiffness(actuator, sc.current_1_a, sc.current_2_a, x)
            assert np.max(k_mag) <= 0.8 * k_run * (1 + 1e-6)


def test_a_huge_request_is_scaled_and_flagged(actuator, mount):
    _, wf, _ = _periods(mount, freq_hz=40.0, amplitude_n=1e7)
    sc = shaping.shape_currents(
        actuator, mount, wf.force_n, wf.runner_m, runner_from_force_m=wf.runner_from_force_m
    )
    assert sc.saturated and sc.force_scale < 1e-4
    assert max(np.max(sc.current_1_a), np.max(sc.current_2_a)) <= actuator.max_current_a


@pytest.mark.parametrize('bad', ['force', 'runner', 'gain'])
def test_nan_requests_are_rejected(actuator, mount, bad):
    f = np.array([1.0, 2.0, math.nan if bad == 'force' else 3.0])
    x = np.array([0.0, math.nan if bad == 'runner' else 0.0, 0.0])
    g = np.array([1.0, 1.0, math.nan]) if bad == 'gain' else None
    with pytest.raises(InputError, match='must be finite, got nan'):
        shaping.shape_currents(actuator, mount, f, x, gain=g)


def test_unknown_mode_names_the_choices(actuator, mount):
    with pytest.raises(InputError, match="'sine' is not one of shaped, naive, bias"):
        shaping.shape_currents(actuator, mount, [1.0], [0.0], mode='sine')


def test_bias_current_respects_the_stiffness_limit(actuator, mount):
    k_run = runner_stiffness_eq14(mount)
    limit = shaping.max_bias_current(actuator, mount, stiffness_fraction=0.25)
    assert float(magnetic_stiffness(actuator, limit, limit, 0.0)) == pytest.approx(0.25 * k_run)
    assert limit < actuator.max_current_a / 2  # the naive I_max / 2 bias would be too stiff
    req = 20.0 * np.sin(np.linspace(0, 2 * math.pi, 500))
    sc = shaping.shape_currents(
        actuator, mount, req, 0.0, mode='bias', bias_current_a=4.0, bias_stiffness_fraction=0.25
    )
    assert sc.bias_current_a == pytest.approx(limit)
    k_bias = magnetic_stiffness(actuator, sc.bias_current_a, sc.bias_current_a, 0.0)
    assert k_bias <= 0.25 * k_run * (1 + 1e-9)
    # Linear at the nominal gap: f = 4 k_m I_b i_d / g_0^2 is exactly the request.
    np.testing.assert_allclose(
        maxwell_force(actuator, sc.current_1_a, sc.current_2_a, 0.0), req, atol=1e-9
    )
    i_d = 0.5 * (sc.current_1_a - sc.current_2_a)
    km, g0 = actuator.force_constant_n_m2_per_a2, actuator.nominal_gap_m
    np.testing.assert_allclose(4 * km * sc.bias_current_a * i_d / g0**2, req, atol=1e-9)


def test_bias_mode_scales_a_request_beyond_its_swing(actuator, mount):
    req = 200.0 * np.sin(np.linspace(0, 2 * math.pi, 500))
    sc = shaping.shape_currents(
        actuator, mount, req, 0.0, mode='bias', bias_current_a=1.5, stiffness_fraction=10.0
    )
    assert sc.saturated and sc.force_scale < 0.3
    assert np.min(sc.current_2_a) >= 0.0 and np.min(sc.current_1_a) >= 0.0
