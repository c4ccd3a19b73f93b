"""Runner sensing from the coils (acm_controller.core.runner_sense) and the stiffness bound."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from acm_controller.core.errors import InputError
from acm_controller.core.force import CrankReference, anti_vibration_phasors
from acm_controller.core.runner_sense import RunnerObserver, RunnerSensing
from acm_model.actuator import (
    magnetic_stiffness,
    magnetic_stiffness_bound,
    runner_stiffness_eq14,
)
from acm_model.params import load_actuator_params, load_mount_params

FS = 20000.0
BLOCK = 200  # samples per 10 ms block
SUB = 20  # fine steps per sample for the synthetic coils


@pytest.fixture(scope='module')
def act():
    return load_actuator_params()


def _coils(act, x_of_t, t0_s, n, *, r_ohm=None):
    """Sense samples of both coils for a runner x(t) and smooth positive currents.

    The coil law of acm_model (lambda = L_0 g_0 i / g) is integrated on a grid
    20 times finer than the samples; the voltages are the mean over each sample
    period (the integrating ADC), the currents the values at the sample times.
    """
    r = act.coil_resistance_ohm if r_ohm is None else r_ohm
    c = act.coil_inductance_h * act.nominal_gap_m
    tf = t0_s + np.arange(n * SUB + 1) / (FS * SUB)
    w = 2 * math.pi * 25.0
    i1 = 1.0 + 0.8 * np.sin(w * tf)
    i2 = 1.0 - 0.8 * np.sin(w * tf)
    x = x_of_t(tf)
    lam1 = c * i1 / (act.nominal_gap_m - x)
    lam2 = c * i2 / (act.nominal_gap_m + x)
    v1f = np.gradient(lam1, tf) + r * i1
    v2f = np.gradient(lam2, tf) + r * i2
    v1 = v1f[:-1].reshape(n, SUB).mean(axis=1)
    v2 = v2f[:-1].reshape(n, SUB).mean(axis=1)
    return v1, v2, i1[:-1:SUB], i2[:-1:SUB], x[:-1:SUB]


def _runner(t):
    return (
        40e-6
        + 300e-6 * np.sin(2 * math.pi * 25.0 * t + 0.4)
        + 30e-6 * np.sin(2 * math.pi * 9.0 * t)
    )


def test_observer_recovers_the_runner_from_voltages_and_currents(act):
    obs = RunnerObserver(act)
    errs = []
    for k in range(20):
        v1, v2, i1, i2, x = _coils(act, _runner, k * BLOCK / FS, BLOCK)
        track = obs.update(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2)
        assert track is not None
        if k >= 2:
            errs.append(np.max(np.abs(track.runner_m - x)))
    # Well inside the 50-200 um the stiffness margin works with.
    assert max(errs) < 15e-6, max(errs)


def test_observer_follows_a_coil_resistance_that_is_off(act):
    # The coils are 8 % hotter than the parameters say; the fit tracks R.
    obs = RunnerObserver(act)
    hot = 1.08 * act.coil_resistance_ohm
    for k in range(60):
        v1, v2, i1, i2, x = _coils(act, _runner, k * BLOCK / FS, BLOCK, r_ohm=hot)
        track = obs.update(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2)
    assert track is not None
    assert np.max(np.abs(track.runner_m - x)) < 15e-6
    assert obs.resistance_ohm[0] == pytest.approx(hot, rel=0.02)


@pytest.mark.parametrize('factor', [0.95, 1.05])
def test_observer_learns_a_coil_inductance_that_is_off(act, factor):
    # The parameters' coil constant Lambda is 5 % off the coils' (a pole area 5 % off): the
    # complementary gaps (g_1 + g_2 = 2 g_0) identify it within 0.3 s.
    obs = RunnerObserver(replace(act, pole_area_m2=factor * act.pole_area_m2))
    for k in range(40):
        v1, v2, i1, i2, x = _coils(act, _runner, k * BLOCK / FS, BLOCK)
        track = obs.update(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2)
        if k == 0:
            first = np.max(np.abs(track.runner_m - x))
    assert first > 25e-6  # 5 % of the constant is 5 % of every gap at first
    assert np.max(np.abs(track.runner_m - x)) < 5e-6


def test_observer_says_nothing_without_current_or_on_bad_samples(act):
    obs = RunnerObserver(act)
    z = np.zeros(BLOCK)
    assert obs.update(0, FS, z, z, z, z) is None
    v1, v2, i1, i2, _ = _coils(act, _runner, 0.0, BLOCK)
    v1[5] = math.nan
    assert obs.update(10_000_000, FS, v1, v2, i1, i2) is None
    # A malformed sense message is not sensed either (and does not raise).
    v1, v2, i1, i2, _ = _coils(act, _runner, 0.02, BLOCK)
    assert obs.update(20_000_000, 0.0, v1, v2, i1, i2) is None
    assert obs.update(20_000_000, FS, v1[:-3], v2, i1, i2) is None


def test_sensing_learns_the_static_offset_and_widens_the_margin_on_a_burst(act):
    sen = RunnerSensing(
        act,
        orders=(0.0, 0.5),
        learning_s=0.1,
        margin=0.8,
        hold_s=0.2,
        prior_m=150e-6,
        fast_margin=1.2,
    )
    assert sen.deviation_m == pytest.approx(1.2 * 150e-6)  # nothing sensed yet: the prior
    crank = CrankReference(0, 0.0, 2 * math.pi * 12.5)
    offset = 60e-6
    t_jump = 60 * BLOCK / FS + 0.004

    def runner(t):  # at rest at the offset, then 100 um more within 2 ms (smoothly)
        u = np.clip((t - t_jump) / 0.002, 0.0, 1.0)
        return offset + 100e-6 * 0.5 * (1.0 - np.cos(math.pi * u))

    for k in range(60):
        t0 = k * BLOCK / FS
        v1, v2, i1, i2, _ = _coils(act, runner, t0, BLOCK)
        start = round(t0 * 1e9)
        # The plan: the runner at rest, plus what has been learned so far.
        sen.note_window(start, FS, np.full(BLOCK, sen.offset_m))
        assert sen.on_sense(start, FS, v1, v2, i1, i2, active=True, crank=crank)
    assert sen.offset_m == pytest.approx(offset, rel=0.02)
    assert sen.deviation_m < 10e-6  # learned: the plan no longer misses it
    # A sudden 100 um the plan does not know shows at once in the margin.
    t0 = 60 * BLOCK / FS
    v1, v2, i1, i2, _ = _coils(act, runner, t0, BLOCK)
    sen.note_window(round(t0 * 1e9), FS, np.full(BLOCK, sen.offset_m))
    sen.on_sense(round(t0 * 1e9), FS, v1, v2, i1, i2, active=True, crank=crank)
    assert sen.deviation_m == pytest.approx(1.2 * 100e-6, rel=0.15)


def test_an_idle_amplifier_puts_the_margin_back_to_the_prior(act):
    sen = RunnerSensing(
        act,
        orders=(0.0,),
        learning_s=0.1,
        margin=0.8,
        hold_s=0.05,
        prior_m=150e-6,
        fast_margin=1.2,
    )
    crank = CrankReference(0, 0.0, 80.0)
    for k in range(10):
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t, k * BLOCK / FS, BLOCK)
        sen.note_window(round(k * BLOCK / FS * 1e9), FS, np.zeros(BLOCK))
        sen.on_sense(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2, active=True, crank=crank)
    assert sen.deviation_m < 5e-6
    z = np.zeros(BLOCK)
    for k in range(10, 20):
        sen.on_sense(round(k * BLOCK / FS * 1e9), FS, z, z, z, z, active=False, crank=crank)
    assert sen.deviation_m == pytest.approx(1.2 * 150e-6)


def test_stiffness_bound_is_the_worst_case_over_the_band(act):
    i1 = np.array([2.0, 0.5, 1.2])
    i2 = np.array([0.3, 1.8, 1.2])
    x = np.array([0.4e-3, -0.3e-3, 0.0])
    d = 0.12e-3
    dense = np.max(
        [magnetic_stiffness(act, i1, i2, x + e) for e in np.linspace(-d, d, 401)], axis=0
    )
    assert np.allclose(magnetic_stiffness_bound(act, i1, i2, x, d), dense, rtol=1e-9)
    assert np.allclose(
        magnetic_stiffness_bound(act, i1, i2, x, 0.0), magnetic_stiffness(act, i1, i2, x)
    )


def test_sensed_orders_off_the_design_period_are_bounded_not_planned():
    mount = load_mount_params()
    ph = anti_vibration_phasors(
        mount, orders=[2.0], amplitude_n=[30.0], phase_rad=[0.0], speed_rad_s=78.5
    )
    sensed = ph.with_sensed_runner(np.array([0.0, 0.5, 4.0]), np.array([50e-6, 20e-6 * 1j, 5e-6]))
    theta = np.linspace(0.0, 4 * math.pi, 721)
    model = ph.runner_at(theta)
    on_period = sensed.runner_at(theta, design_period_only=True) - model
    assert np.allclose(on_period, 50e-6 + 5e-6 * np.cos(4.0 * theta))
    full = sensed.runner_at(theta) - model
    assert np.allclose(full, on_period + np.real(20e-6j * np.exp(0.5j * theta)))
    assert sensed.sensed_envelope_m() == pytest.approx(20e-6)
    assert replace(sensed).scaled(0.5).sensed_envelope_m() == pytest.approx(20e-6)


def _alarm_sensing(act, *, blocks: int = 5):
    """A sensing with the controller's alarm rule that has followed a centred runner."""
    sen = RunnerSensing(
        act,
        orders=(0.0,),
        learning_s=0.1,
        margin=0.8,
        hold_s=0.05,
        prior_m=150e-6,
        fast_margin=1.2,
        alarm_stiffness_n_per_m=0.25 * runner_stiffness_eq14(load_mount_params()),
    )
    for k in range(blocks):
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t, k * BLOCK / FS, BLOCK)
        sen.note_window(round(k * BLOCK / FS * 1e9), FS, np.zeros(BLOCK))
        assert sen.on_sense(
            round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK
        )
    return sen


CRANK = CrankReference(0, 0.0, 80.0)


def test_coils_that_disagree_without_contact_are_unexplained_not_an_alarm(act):
    """Coils that disagree on the runner while the magnet pulls hard, no gap closed: unsensed."""
    k_eq14 = runner_stiffness_eq14(load_mount_params())
    t0 = 5 * BLOCK / FS
    v1, _, i1, _, _ = _coils(act, lambda t: 0.0 * t, t0, BLOCK)
    _, v2, _, i2, _ = _coils(act, lambda t: 0.0 * t + 400e-6, t0, BLOCK)  # coil 2 disagrees
    v1, v2, i1, i2 = (2.0 * a for a in (v1, v2, i1, i2))  # the coil law is linear in i
    for scale in (1.0, 0.25):  # strong and weak
        sen = _alarm_sensing(act)
        a = [x * scale for x in (v1, v2, i1, i2)]
        assert (magnetic_stiffness(act, a[2], a[3], 0.0).max() > 0.25 * k_eq14) == (scale == 1)
        assert not sen.on_sense(round(t0 * 1e9), FS, *a, active=True, crank=CRANK)
        assert sen.observer.refusal in ('residual', 'jump')
        assert sen.alarm_blocks == 0 and sen.unexplained_blocks == 1
        assert sen.deviation_m == pytest.approx(1.2 * 150e-6)  # back to the prior
        # Both gaps are open: neither coil's incremental inductance is far from L_0.
        assert sen.last_contact_ratio == pytest.approx(1.0, abs=0.1)
    # Without the contact test (contact_gap_m 0) the rule before it: strong ones alarm.
    old = _alarm_sensing(act)
    old.contact_gap_m = 0.0
    assert not old.on_sense(round(t0 * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK)
    assert old.alarm_blocks == 1
    assert old.deviation_m == pytest.approx(1.2 * act.travel_m)


@pytest.mark.parametrize('pole', [+1, -1])
def test_a_runner_on_a_pole_is_confirmed_as_contact_and_takes_the_margin_to_the_poles(act, pole):
    """The runner slams onto a pole and stays: that coil's inductance is 15 L_0 (gap g_min)."""
    sen = _alarm_sensing(act)
    x_pole = pole * act.travel_m
    for k in range(5, 10):
        t0 = k * BLOCK / FS
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t + x_pole, t0, BLOCK)
        sen.note_window(round(t0 * 1e9), FS, np.zeros(BLOCK))
        assert not sen.on_sense(round(t0 * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK)
        assert sen.observer.refusal in ('residual', 'jump', 'beyond_poles')
        assert sen.deviation_m == pytest.approx(1.2 * act.travel_m)
    assert sen.alarm_blocks == 5 and sen.unexplained_blocks == 0
    slopes = sen.observer.incremental_inductance_h() / act.coil_inductance_h
    on, off = (0, 1) if pole > 0 else (1, 0)
    g_on, g_off = act.min_gap_m, 2 * act.nominal_gap_m - act.min_gap_m
    assert slopes[on] == pytest.approx(act.nominal_gap_m / g_on, rel=0.03)
    assert slopes[off] == pytest.approx(act.nominal_gap_m / g_off, rel=0.03)


@pytest.mark.parametrize('error', ['sense offset 50 mA', 'coil constant 10 %'])
def test_a_sensor_or_coil_error_the_fit_refuses_is_unexplained_not_contact(act, error):
    """What the gap fit cannot explain, with the runner free, never raises the margin to the
    travel: a 50 mA current-sense offset, or a coil constant 10 % off the parameters'."""
    offset = 0.05 if error.startswith('sense') else 0.0
    model = act if offset else replace(act, pole_area_m2=act.pole_area_m2 / 1.1)
    sen = RunnerSensing(
        model,
        orders=(0.0,),
        learning_s=0.1,
        margin=0.8,
        hold_s=0.05,
        prior_m=150e-6,
        fast_margin=1.2,
        alarm_stiffness_n_per_m=0.25 * runner_stiffness_eq14(load_mount_params()),
    )
    peak = 0.0
    for k in range(40):
        t0 = k * BLOCK / FS
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t, t0, BLOCK)
        sen.note_window(round(t0 * 1e9), FS, np.zeros(BLOCK))
        sen.on_sense(round(t0 * 1e9), FS, v1, v2, i1 + offset, i2, active=True, crank=CRANK)
        peak = max(peak, sen.deviation_m)
    refused = sum(sen.refused_blocks.get(w, 0) for w in ('residual', 'jump', 'beyond_poles'))
    assert refused >= 1, sen.refused_blocks  # the fit does refuse some
    assert sen.unexplained_blocks == refused and sen.alarm_blocks == 0
    assert peak < 0.5 * act.travel_m


def test_the_planner_gets_the_sensed_coil_resistance_after_a_hot_coil_run(act):
    """Coils 25 % hotter than the datasheet's: the planner plans with the sensed R (after
    the copper estimate's settling), with the runner sensing on or off."""
    from acm_controller.core.controller import Controller, ControllerSettings

    hot = 1.25 * act.coil_resistance_ohm
    ctl = Controller(ControllerSettings(), load_mount_params(), act)
    off = Controller(replace(ControllerSettings(), sensed_coil_planning='datasheet'))
    both = Controller(replace(ControllerSettings(), sensed_coil_planning='both'))
    unsensed = Controller(replace(ControllerSettings(), runner_sensing=False))
    assert ctl.planning_actuator() is ctl.actuator  # nothing sensed yet: nominal
    for k in range(350):
        v1, v2, i1, i2, _ = _coils(act, _runner, k * BLOCK / FS, BLOCK, r_ohm=hot)
        for c in (ctl, off, both, unsensed):
            if c.sensing is not None:
                c.sensing.note_window(round(k * BLOCK / FS * 1e9), FS, np.zeros(BLOCK))
            c.on_coil_sense(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2)
        if k == 10:
            assert ctl.planning_actuator().coil_resistance_ohm == act.coil_resistance_ohm
    plan = ctl.planning_actuator()
    assert plan.coil_resistance_ohm == pytest.approx(hot, rel=0.02)
    assert plan.flux_constant_h_m == pytest.approx(act.flux_constant_h_m, rel=0.01)
    assert off.planning_actuator().coil_resistance_ohm == act.coil_resistance_ohm
    assert both.planning_actuator().coil_resistance_ohm == pytest.approx(hot, rel=0.02)
    assert unsensed.planning_actuator().coil_resistance_ohm == pytest.approx(hot, rel=0.02)


def test_the_planner_gets_the_sensed_coil_constant_only_when_asked(act):
    """Parameters whose pole area is 5 % small: with 'both' the planner's Lambda is the coils'."""
    from acm_controller.core.controller import Controller, ControllerSettings

    model = replace(act, pole_area_m2=0.95 * act.pole_area_m2)
    cores = {
        use: Controller(replace(ControllerSettings(), sensed_coil_planning=use), None, model)
        for use in ('resistance', 'both')
    }
    for k in range(80):
        v1, v2, i1, i2, _ = _coils(act, _runner, k * BLOCK / FS, BLOCK)
        for c in cores.values():
            c.sensing.note_window(round(k * BLOCK / FS * 1e9), FS, np.zeros(BLOCK))
            c.on_coil_sense(round(k * BLOCK / FS * 1e9), FS, v1, v2, i1, i2)
    got = {use: c.planning_actuator().flux_constant_h_m for use, c in cores.items()}
    assert got['both'] == pytest.approx(act.flux_constant_h_m, rel=0.01)
    assert got['resistance'] == model.flux_constant_h_m


@pytest.mark.slow  # the batch loop
def test_the_planner_follows_the_copper_of_a_warming_unit():
    """Batch loop, a unit whose copper starts warm and heats up: the planner's R is the
    plant's, within 3 %, and the flux drive keeps its reduction."""
    from acm_controller.core.controller import ControllerSettings
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_plant_sim.core.hardware import draw_unit
    from acm_tools.loop import run_loop

    unit = draw_unit(0, ambient_c=23.0).only(['thermal', 'coil_resistance'])
    res = run_loop(
        engine=EngineSettings(),
        mode='flux',
        enable_at_s=1.0,
        duration_s=5.0,
        gain_map=load_gain_map(default_gain_map_file()),
        controller=ControllerSettings(),
        unit=unit,
    )
    ctl, plant = res.parts['controller'], res.parts['plant']
    true_r = max(plant.coil_resistance_ohm(5_000_000_000))
    assert true_r > 1.1 * ctl.actuator.coil_resistance_ohm  # warm indeed
    assert ctl.planning_actuator().coil_resistance_ohm == pytest.approx(true_r, rel=0.03)
    assert ctl.sensing.alarm_blocks == 0 and res.end_stop_steps == 0


def test_observer_says_why_it_sensed_nothing(act):
    obs = RunnerObserver(act)
    z = np.zeros(BLOCK)
    assert obs.update(0, FS, z, z, z, z) is None and obs.refusal == 'current'
    v1, v2, i1, i2, _ = _coils(act, _runner, 0.01, BLOCK)
    assert obs.update(10_000_000, 0.0, v1, v2, i1, i2) is None and obs.refusal == 'malformed'
    assert obs.update(20_000_000, FS, *_coils(act, _runner, 0.02, BLOCK)[:4]) is not None
    assert obs.refusal == ''


def test_a_contact_alarm_is_held_as_the_whole_travel_for_hold_s(act):
    """``alarm_hold_m``: what a monitoring sensing gives the plan (nothing without an alarm)."""
    sen = _alarm_sensing(act)
    assert sen.alarm_hold_m == 0.0
    t0 = 5 * BLOCK / FS
    v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t + act.travel_m, t0, BLOCK)
    sen.note_window(round(t0 * 1e9), FS, np.zeros(BLOCK))
    sen.on_sense(round(t0 * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK)
    assert sen.alarm_blocks == 1 and sen.alarm_hold_m == act.travel_m
    # A centred runner sensed for longer than hold_s (0.05 s): the alarm is let go.
    for k in range(6, 6 + math.ceil(0.05 * FS / BLOCK) + 1):
        t = k * BLOCK / FS
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t, t, BLOCK)
        sen.note_window(round(t * 1e9), FS, np.zeros(BLOCK))
        sen.on_sense(round(t * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK)
    assert sen.alarm_hold_m == 0.0


def _sense_a_runner_off_the_plan(act, controllers, *, offset_m=100e-6, blocks=40):
    """Feed each controller the same coil-sense blocks of a runner ``offset_m`` off a
    centred plan, with a crank reference as an estimate would have set it."""
    for ctl in controllers:
        ctl._crank = CRANK
    for k in range(blocks):
        t = k * BLOCK / FS
        blk = _coils(act, lambda t: 0.0 * t + offset_m, t, BLOCK)[:4]
        for ctl in controllers:
            ctl.sensing.note_window(round(t * 1e9), FS, np.zeros(BLOCK))
            ctl.on_coil_sense(round(t * 1e9), FS, *blk)


def test_a_monitoring_controller_plans_as_one_without_sensing_until_an_alarm(act):
    """``sensed_runner_use: monitor``: the plan without runner sensing, the alarm kept."""
    from acm_controller.core.controller import Controller, ControllerSettings

    mount = load_mount_params()
    mon = Controller(ControllerSettings(sensed_runner_use='monitor'), mount, act)
    off = Controller(ControllerSettings(runner_sensing=False), mount, act)
    plan = Controller(ControllerSettings(), mount, act)
    assert mon._options() == off._options()
    # The same sensed blocks of a runner off the plan: the planning sensing learns from
    # them and widens its margin, the monitoring one gives the plan nothing.
    _sense_a_runner_off_the_plan(act, (mon, plan))
    assert plan._options() != off._options()
    assert mon._options() == off._options() and mon.sensing.sensed_blocks > 0
    # A runner on a pole: the monitor takes the margin to the whole travel.
    t = 40 * BLOCK / FS
    mon.sensing.note_window(round(t * 1e9), FS, np.zeros(BLOCK))
    mon.on_coil_sense(
        round(t * 1e9), FS, *_coils(act, lambda t: 0.0 * t + act.travel_m, t, BLOCK)[:4]
    )
    assert mon.sensing.alarm_blocks == 1
    assert mon._options().runner_deviation_m == act.travel_m


def test_the_flux_drive_learns_no_runner_motion_by_default_the_current_drives_do(act):
    """``flux_sensed_runner_orders`` (default none) against ``sensed_runner_orders``."""
    from acm_controller.core.controller import Controller, ControllerSettings

    mount = load_mount_params()
    flux = Controller(ControllerSettings(), mount, act)
    shaped = Controller(ControllerSettings(mode='shaped'), mount, act)
    assert flux.sensing.orders.size == 0
    assert tuple(shaped.sensing.orders) == ControllerSettings().sensed_runner_orders
    # A runner 100 um off the plan: both widen their margin, only the current drive learns.
    _sense_a_runner_off_the_plan(act, (flux, shaped))
    assert flux.sensing.sensed_blocks > 0 and flux.sensing.deviation_m > 50e-6
    assert flux.sensing.offset_m == 0.0
    assert shaped.sensing.offset_m > 30e-6
    # a mode changed at runtime takes the new mode's orders
    flux.apply_settings(replace(flux.settings, mode='shaped'), now_ns=0)
    assert tuple(flux.sensing.orders) == ControllerSettings().sensed_runner_orders


def test_the_first_fits_after_a_restart_count_as_unsensed_with_settle_fits(act):
    """``settle_fits``: a fresh fit's first blocks neither widen the margin nor learn."""
    kw = dict(orders=(0.0,), learning_s=0.1, margin=0.8, hold_s=0.2, prior_m=150e-6)
    settling = RunnerSensing(act, settle_fits=5, **kw)
    at_once = RunnerSensing(act, **kw)
    off = 300e-6  # a runner 300 um off the plan (a centred one)
    for k in range(20):
        t0 = k * BLOCK / FS
        v1, v2, i1, i2, _ = _coils(act, lambda t: 0.0 * t + off, t0, BLOCK)
        for sen in (settling, at_once):
            sen.note_window(round(t0 * 1e9), FS, np.zeros(BLOCK))
            taught = sen.on_sense(round(t0 * 1e9), FS, v1, v2, i1, i2, active=True, crank=CRANK)
            fitted = sen.observer.refusal == ''
            if sen is settling and fitted and sen.observer.fits_since_start <= 5:
                assert not taught and sen.deviation_m == pytest.approx(0.8 * 150e-6), k
            elif fitted:
                assert taught, (k, sen.settle_fits)
    # (the synthetic coils restart the fit once, after its first block: 6 settling fits)
    assert settling.settling_blocks == 6 and at_once.settling_blocks == 0
    assert settling.observer.fits_since_start > 5
    assert settling.deviation_m == pytest.approx(at_once.deviation_m, rel=0.05)
    assert settling.deviation_m > 0.8 * 250e-6  # once settled, the missed 300 um counts
    assert settling.offset_m > 100e-6  # and is learned
    # An idle amplifier restarts the integration: the next fits settle again.
    idle = _coils(act, lambda t: 0.0 * t, 0.0, BLOCK)[:4]
    settling.on_sense(0, FS, *idle, active=False, crank=CRANK)
    assert settling.observer.fits_since_start == 0
    with pytest.raises(InputError, match='settle fits'):
        RunnerSensing(act, settle_fits=-1, **kw)


def test_only_the_flux_drive_lets_its_sensing_settle(act):
    from acm_controller.core.controller import Controller, ControllerSettings

    mount = load_mount_params()
    assert Controller(ControllerSettings(), mount, act).sensing.settle_fits == 5
    shaped = Controller(ControllerSettings(mode='shaped'), mount, act)
    assert shaped.sensing.settle_fits == 0
