"""Coil electrics pre-compensation within the supply (acm_controller.core.drive)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_controller.core import coil_electrics, drive, force
from acm_controller.core.shaping import split_currents
from acm_model.actuator import (
    coil_gaps,
    coil_inductance,
    coil_inductance_gap_derivative,
    maxwell_force,
)
from acm_model.params import load_actuator_params, load_mount_params
from acm_tools import drive_study


@pytest.fixture(scope='module')
def mount():
    return load_mount_params()


@pytest.fixture(scope='module')
def actuator():
    return load_actuator_params()


def test_step_voltage_is_r_i_plus_the_flux_derivative(actuator):
    # v = R I + L(g) dI/dt + I dL/dg dg/dt for smooth current and gap, at 200 kHz.
    rate = 200000.0
    t = np.arange(2001) / rate
    i = 1.5 + np.sin(2 * math.pi * 80 * t)
    g = actuator.nominal_gap_m - 0.4e-3 * np.sin(2 * math.pi * 80 * t - 0.5)
    v = coil_electrics.coil_step_voltage(actuator, i, g, sample_rate_hz=rate)
    mid = 0.5 * (t[1:] + t[:-1])
    i_m = 1.5 + np.sin(2 * math.pi * 80 * mid)
    g_m = actuator.nominal_gap_m - 0.4e-3 * np.sin(2 * math.pi * 80 * mid - 0.5)
    di = 2 * math.pi * 80 * np.cos(2 * math.pi * 80 * mid)
    dg = -0.4e-3 * 2 * math.pi * 80 * np.cos(2 * math.pi * 80 * mid - 0.5)
    expect = (
        actuator.coil_resistance_ohm * i_m
        + coil_inductance(actuator, g_m) * di
        + i_m * coil_inductance_gap_derivative(actuator, g_m) * dg
    )
    np.testing.assert_allclose(v, expect, atol=2e-3 * np.max(np.abs(expect)))


def test_planned_current_stays_within_the_voltage_limit(actuator):
    rate = 20000.0
    t = np.arange(801) / rate
    cmd = 3.0 * np.abs(np.sin(2 * math.pi * 50 * t)) ** 0.5  # the raw sqrt shape
    g = np.full(t.shape, actuator.nominal_gap_m)
    cur, volts, limited = coil_electrics.plan_voltage_limited(
        actuator, cmd, g, sample_rate_hz=rate, voltage_limit_v=13.5
    )
    assert limited > 0 and np.max(np.abs(volts)) <= 13.5 + 1e-12
    assert np.all(cur >= 0.0) and np.all(cur <= actuator.max_current_a)
    # Re-deriving the voltage of the plan gives back the plan's voltage.
    np.testing.assert_allclose(
        coil_electrics.coil_step_voltage(actuator, cur, g, sample_rate_hz=rate), volts, atol=1e-9
    )


@pytest.mark.parametrize('freq_hz', [25.0, 50.0])
def test_precompensation_is_exact_when_the_supply_suffices(mount, actuator, freq_hz):
    # 30 N: within 90 % of 13.5 V at 25 and 50 Hz on the 18 mH coil (50 N at 50 Hz is not).
    rep = drive_study.evaluate_drive(
        mount,
        actuator,
        mode='shaped',
        force_amplitude_n=30.0,
        freq_hz=freq_hz,
        supply_voltage_v=13.5,
    )
    assert not rep.supply_limited and not rep.saturated
    assert abs(rep.amplitude_ratio - 1.0) < 0.005
    assert abs(rep.phase_error_deg) < 0.2
    assert rep.thd < 0.005
    assert rep.peak_voltage_v <= 13.5 * 0.9 + 0.05  # the planned voltage kept its margin


def test_precompensation_keeps_the_fundamental_at_100_hz_and_13_5_v(mount, actuator):
    raw = drive_study.evaluate_drive(
        mount,
        actuator,
        mode='shaped',
        force_amplitude_n=30.0,
        freq_hz=100.0,
        precompensation=False,
    )
    pre = drive_study.evaluate_drive(
        mount, actuator, mode='shaped', force_amplitude_n=30.0, freq_hz=100.0, precompensation=True
    )
    # Without it the supply cannot drive the sqrt zero crossings: 40 % of the force and
    # over 20 deg of phase are lost.
    assert raw.amplitude_ratio < 0.8 and raw.phase_error_deg < -10.0
    assert pre.supply_limited  # an exact sine needs more than 13.5 V; pre-distorted instead
    assert abs(pre.amplitude_ratio - 1.0) < 0.05
    assert abs(pre.phase_error_deg) < 3.0
    assert pre.peak_current_a <= actuator.max_current_a


def test_design_prefers_the_smallest_smoothing_that_fits(mount, actuator):
    opts = drive.DriveOptions()
    ph = force.phasors_from_actuator_force(
        mount, orders=[2.0], actuator_n=[50.0], speed_rad_s=math.pi * 25.0
    )
    d = drive.design_drive(actuator, mount, ph, options=opts)
    assert d.split == 'smooth' and 0.0 < d.smoothing_n < 25.0
    assert d.required_voltage_v <= opts.voltage_limit_v
    smaller = drive.DriveDesign(**{**d.__dict__, 'smoothing_n': 0.8 * d.smoothing_n})
    theta = np.linspace(0, math.pi, 801)
    f = force.harmonic_sum(ph.orders, ph.actuator_n, theta)
    x = force.harmonic_sum(ph.orders, ph.runner_m, theta)
    g1, g2 = coil_gaps(actuator, x)
    rate = 20000.0  # 800 samples over the 40 ms period, as the design samples it
    for design, fits in ((d, True), (smaller, False)):
        i1, i2 = split_currents(actuator, f, x, split='smooth', smoothing_n=design.smoothing_n)
        step_voltage = coil_electrics.coil_step_voltage
        v = max(
            np.max(np.abs(step_voltage(actuator, i1, g1, sample_rate_hz=rate))),
            np.max(np.abs(step_voltage(actuator, i2, g2, sample_rate_hz=rate))),
        )
        assert bool(v <= opts.voltage_limit_v * 1.001) == fits


def test_window_commands_match_the_design_force(mount, actuator):
    opts = drive.DriveOptions()
    w = math.pi * 40.0
    ph = force.anti_vibration_phasors(
        mount, orders=[2.0, 4.0], amplitude_n=[12.0, 3.0], phase_rad=[0.5, -1.0], speed_rad_s=w
    )
    d = drive.design_drive(actuator, mount, ph, options=opts)
    crank = force.CrankReference(0, 1.0, w)
    win = drive.drive_window(
        actuator,
        mount,
        ph,
        crank,
        d,
        options=opts,
        start_ns=7_000_000,
        sample_rate_hz=20000.0,
        n_samples=1000,
    )
    assert win.voltage_1_v.size == 1000 and np.max(np.abs(win.voltage_1_v)) <= 13.5 * 0.9 + 1e-9
    got = maxwell_force(actuator, win.current_1_a, win.current_2_a, win.runner_m)
    np.testing.assert_allclose(got, win.force_n, atol=1e-6 * np.max(np.abs(win.force_n)))


@pytest.mark.slow
def test_drive_table_at_13_5_and_12_v(mount, actuator):
    opts = drive.DriveOptions(stiffness_fraction=10.0)  # every mode tries the full 50 N
    reports, text = drive_study.drive_table(mount, actuator, options=opts)
    print('\n' + text)
    reports_12, text_12 = drive_study.drive_table(
        mount, actuator, supply_voltage_v=12.0, options=opts
    )
    print(text_12)
    assert len(reports) == 18
    by = {(r.mode, r.precompensation, r.freq_hz): r for r in reports}
    for f in (25.0, 50.0, 100.0):
        assert by['shaped', True, f].thd < by['naive', False, f].thd
    for f in (25.0, 50.0):
        assert abs(by['shaped', True, f].amplitude_ratio - 1) < 0.05
    # 50 N at 100 Hz through 18 mH is beyond 13.5 V for a current drive: reported as such.
    assert by['shaped', True, 100.0].saturated
    # At 12 V and 100 Hz 50 N is beyond what the coils can make: reported, not hidden.
    r12 = {(r.mode, r.precompensation, r.freq_hz): r for r in reports_12}
    assert r12['shaped', True, 25.0].thd < 0.005
    assert r12['shaped', True, 100.0].saturated
