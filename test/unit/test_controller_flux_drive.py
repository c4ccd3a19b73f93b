"""The flux drive (acm_controller.core.flux_drive): closed-form split, limits, supply."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_controller.core import force
from acm_controller.core.flux_drive import design_flux_drive, flux_window, track_voltage_limited
from acm_model.actuator import coil_current_from_flux, coil_gaps, flux_force
from acm_model.params import load_actuator_params, load_mount_params

RATE = 20000.0


@pytest.fixture(scope='module')
def mount():
    return load_mount_params()


@pytest.fixture(scope='module')
def actuator():
    return load_actuator_params()


def _window(actuator, mount, amplitude_n, freq_hz, supply_v, n=4000):
    ph = force.phasors_from_actuator_force(
        mount, orders=[2.0], actuator_n=[amplitude_n], speed_rad_s=math.pi * freq_hz
    )
    d = design_flux_drive(actuator, ph, supply_voltage_v=supply_v, voltage_margin=0.03)
    crank = force.CrankReference(0, 0.3, ph.speed_rad_s)
    w = flux_window(actuator, ph, crank, d, start_ns=0, sample_rate_hz=RATE, n_samples=n)
    theta = crank.angle_at(0, n, RATE)
    made = flux_force(actuator, w.flux_1_wb, w.flux_2_wb)
    tail = slice(n // 2, n)  # past the tracking's start-up
    got = 2 / (n // 2) * np.sum(made[tail] * np.exp(-2j * theta[tail]))
    want = (
        2
        / (n // 2)
        * np.sum(
            force.harmonic_sum(ph.orders, ph.actuator_n, theta[tail]) * np.exp(-2j * theta[tail])
        )
    )
    return d, w, got / want


def test_idle_force_fits_13_5_v_as_a_sine_and_the_coils_make_it_exactly(actuator, mount):
    d, w, ratio = _window(actuator, mount, 58.0, 25.0, 13.5)
    assert d.limit == '' and not d.saturated and not d.supply_limited
    assert d.peak_voltage_v <= 13.5 * 0.97 and d.peak_current_a < actuator.max_current_a
    np.testing.assert_allclose(
        flux_force(actuator, w.flux_1_wb, w.flux_2_wb), w.force_n, atol=1e-9
    )
    assert abs(ratio - 1) < 1e-3
    # The planned currents are the fluxes' at the predicted gaps, and the plan's voltage
    # (R i + dlambda/dt) stays within the planning limit.
    g1, _ = coil_gaps(actuator, w.runner_m)
    np.testing.assert_allclose(w.current_1_a, coil_current_from_flux(actuator, w.flux_1_wb, g1))
    assert np.max(np.abs(w.voltage_1_v)) <= 13.5 * 0.97 + 0.05


@pytest.mark.parametrize(
    'supply_v, freq_hz, amplitude_n', [(12.0, 25.0, 58.0), (13.5, 50.0, 50.0)]
)
def test_beyond_the_sine_the_voltage_limited_plan_keeps_the_fundamental(
    actuator, mount, supply_v, freq_hz, amplitude_n
):
    d, w, ratio = _window(actuator, mount, amplitude_n, freq_hz, supply_v)
    assert d.supply_limited and not d.saturated and d.force_scale == 1.0
    assert abs(ratio - 1) < 0.02
    assert np.max(np.abs(w.voltage_1_v)) <= supply_v * 0.97 + 1e-6


def test_far_beyond_the_supply_the_force_is_scaled_and_the_limit_named(actuator, mount):
    d, _, ratio = _window(actuator, mount, 50.0, 100.0, 12.0)
    assert d.saturated and d.limit == 'supply' and 0.3 < d.force_scale < 1.0
    assert abs(ratio) == pytest.approx(d.force_scale, rel=0.03)


def test_the_runner_travel_limits_the_force(actuator, mount):
    ph = force.phasors_from_actuator_force(
        mount, orders=[2.0], actuator_n=[58.0], speed_rad_s=math.pi * 25.0
    )
    free = design_flux_drive(actuator, ph, supply_voltage_v=24.0, voltage_margin=0.03)
    tight = design_flux_drive(
        actuator, ph, supply_voltage_v=24.0, voltage_margin=0.03, runner_deviation_m=0.7e-3
    )
    assert free.limit == '' and tight.limit == 'travel' and tight.force_scale < 1.0
    assert tight.min_gap_m >= actuator.min_gap_m + 0.3e-3 - 1e-9


def test_voltage_limited_tracking_is_the_reference_within_the_limit(actuator):
    t = np.arange(801) / RATE
    ref = 0.03 + 0.01 * np.sin(2 * math.pi * 25 * t)
    g = np.full(t.size, actuator.nominal_gap_m)
    np.testing.assert_allclose(
        track_voltage_limited(actuator, ref, g, dt_s=1 / RATE, voltage_limit_v=13.5),
        ref,
        atol=1e-12,
    )
    step = np.where(t < 0.01, 0.0, 0.05)
    out = track_voltage_limited(actuator, step, g, dt_s=1 / RATE, voltage_limit_v=13.5)
    assert np.all(np.diff(out) <= 13.5 / RATE + 1e-12)  # dlambda/dt never beyond V
    assert out[-1] == pytest.approx(0.05, abs=1e-6)


def _tracking_reference(actuator, ref, gap, dt, vmax, lam):
    """The voltage-limited tracking as a plain Python loop (its law, written out)."""
    r_over = actuator.coil_resistance_ohm / actuator.flux_constant_h_m
    out = [lam]
    for k in range(len(ref) - 1):
        drop = r_over * lam * gap[k]
        v = min(max(drop + (ref[k + 1] - lam) / dt, -vmax), vmax)
        lam = max(lam + (v - drop) * dt, 0.0)
        out.append(lam)
    return np.array(out)


def test_compiled_design_loops_equal_their_model_references(actuator):
    """The design's hand-over evaluation and the voltage-limited tracking, compiled, give
    exactly what the model's numpy functions and the written-out law give."""
    from acm_controller.core.flux_drive import _needs, hand_over_needs_reference

    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(65, 1500))
        th = np.linspace(0.0, 2 * math.pi, n)
        f = rng.uniform(1, 80) * np.cos(th + rng.uniform(0, 6)) + rng.uniform(0, 20) * np.cos(
            2 * th
        )
        gaps = coil_gaps(actuator, rng.uniform(0, 2e-4) * np.cos(th + 1.0))
        b = float(rng.uniform(0.02, 1.5) * np.max(np.abs(f)))
        dt = 1.0 / rng.uniform(5e3, 4e4)
        assert _needs(actuator, f, gaps, dt, b) == hand_over_needs_reference(
            actuator, f, gaps, dt, b
        )
        ref = 0.03 + 0.02 * np.sin(th * rng.uniform(1, 4)) + 0.01 * (th > 3.0)
        vmax = float(rng.uniform(3.0, 14.0))
        got = track_voltage_limited(actuator, ref, gaps[0], dt_s=dt, voltage_limit_v=vmax)
        np.testing.assert_array_equal(
            got, _tracking_reference(actuator, ref, gaps[0], dt, vmax, float(ref[0]))
        )
