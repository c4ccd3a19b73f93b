"""The mount plant with a real unit as its truth (acm_plant_sim.core.hardware), no ROS.

The ideal unit is the ideal plant bit for bit; each effect alone moves the plant the way
its physics says; the plant keeps none of the caller's objects; the batch loop's
controller sees the datasheet, never the unit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from acm_model.params import load_actuator_params, load_mount_params
from acm_model.temperature import copper_resistance_factor
from acm_plant_sim.core.hardware import (
    AMPLIFIER_DATASHEET,
    POPULATION,
    AmplifierTruth,
    CoilTruth,
    HardwareUnit,
    MountTruth,
    ThermalTruth,
    draw_unit,
    ideal_unit,
)
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

BLOCK_NS = 10_000_000
RATE = 20000.0


def _current(i1, i2=None):
    """A command per block: coil currents as functions of time [s] (current windows)."""
    i2 = i1 if i2 is None else i2

    def offer(plant, start_ns, n=600):
        t = (start_ns + np.arange(n) * (1e9 / RATE)) * 1e-9
        plant.schedule.offer(
            start_ns=start_ns,
            rate_hz=RATE,
            current_1_a=np.broadcast_to(i1(t), t.shape),
            current_2_a=np.broadcast_to(i2(t), t.shape),
            voltage_ff_1_v=[],
            voltage_ff_2_v=[],
            enable=True,
        )

    return offer


def _run(unit, seconds, command=None, *, x_of_t=None, settings=None, mount=None, act=None):
    """Blocks of a plant of ``unit`` and the true coil currents at each block's end."""
    plant = MountPlant(
        settings or MountSettings(),
        mount or load_mount_params(),
        act or load_actuator_params(),
        **({} if unit is None else {'unit': unit}),
    )
    blocks, true_i = [], []
    n = round(BLOCK_NS * RATE / 1e9)
    for b in range(round(seconds / (BLOCK_NS * 1e-9))):
        s = b * BLOCK_NS
        t = (s + np.arange(n) * (1e9 / RATE)) * 1e-9
        if command is not None:
            command(plant, s)
        x = np.zeros(n) if x_of_t is None else x_of_t(t)
        blocks.append(plant.advance(s, s + BLOCK_NS, x_start_ns=s, x_rate_hz=RATE, x_m=x))
        true_i.append(plant.coil_currents_a)
    return plant, blocks, np.array(true_i)


def _cat(blocks, name):
    return np.concatenate([getattr(b, name) for b in blocks])


def _phasor(sig, f, skip_s):
    t = np.arange(sig.size) / RATE
    m = t >= skip_s
    basis = np.column_stack(
        [np.cos(2 * np.pi * f * t[m]), np.sin(2 * np.pi * f * t[m]), np.ones(m.sum())]
    )
    (c, s, _), *_ = np.linalg.lstsq(basis, sig[m], rcond=None)
    return complex(c, -s)


def _tail_mean(blocks, name, skip_s=0.5):
    sig = _cat(blocks, name)
    return float(np.mean(sig[round(skip_s * RATE) :]))


def _coil(**kw) -> HardwareUnit:
    return HardwareUnit(label='test', coil=CoilTruth(**kw))


def _amp(**kw) -> HardwareUnit:
    return HardwareUnit(label='test', amplifier=AmplifierTruth(**kw))


STEADY = _current(lambda t: np.full(t.shape, 1.5), lambda t: np.full(t.shape, 0.5))
SINE_100 = _current(lambda t: 1.0 + 0.4 * np.sin(2 * np.pi * 100.0 * t), lambda t: 0.0 * t)
ENGINE = lambda t: 1e-4 * np.sin(2 * np.pi * 25.0 * t + 0.3)  # noqa: E731


# -- the ideal unit is the ideal plant --------------------------------------------------
@pytest.mark.parametrize(
    'unit',
    [
        ideal_unit(),
        # the mount's temperature at the reference temperature: the datasheet mount
        HardwareUnit(mount=MountTruth(temperature_dependent=True)),
    ],
)
def test_ideal_unit_is_the_ideal_plant_bit_for_bit(unit):
    _, ref, ref_i = _run(None, 0.3, SINE_100, x_of_t=ENGINE)
    plant, got, got_i = _run(unit, 0.3, SINE_100, x_of_t=ENGINE)
    assert not plant.unit_block
    for name in ('transmitted_force_n', 'actuator_force_n', 'current_1_a', 'voltage_1_v'):
        assert np.array_equal(_cat(ref, name), _cat(got, name)), name
    assert np.array_equal(ref_i, got_i)
    assert got[-1].bus_voltage_min_v == MountSettings().supply_voltage_v
    assert math.isnan(got[-1].copper_temperature_c[0])


def test_the_unit_block_with_ideal_parts_is_the_ideal_plant_closely():
    # The thermal effect on with no thermal resistance, copper at 20 degC: the unit block
    # with an ideal coil and amplifier (backward Euler against the ideal block's exact step).
    unit = HardwareUnit(ambient_c=20.0, thermal=ThermalTruth(enabled=True))
    _, ref, _ = _run(None, 0.4, SINE_100, x_of_t=ENGINE)
    plant, got, _ = _run(unit, 0.4, SINE_100, x_of_t=ENGINE)
    assert plant.unit_block
    for name in ('actuator_force_n', 'transmitted_force_n'):
        a = _phasor(_cat(ref, name), 100.0, 0.2)
        b = _phasor(_cat(got, name), 100.0, 0.2)
        assert abs(b / a) == pytest.approx(1.0, abs=0.005), name
        assert abs(np.degrees(np.angle(b / a))) < 0.3, name
    r = load_actuator_params().coil_resistance_ohm
    i_ms = np.mean(_cat(got, 'current_1_a') ** 2) + np.mean(_cat(got, 'current_2_a') ** 2)
    assert got[-1].copper_loss_w == pytest.approx(r * i_ms, rel=0.05)


# -- each effect alone -------------------------------------------------------------------
def test_sense_offset_moves_the_true_current_against_it():
    # +20 mA in what the firmware measures: its current loop holds the measurement at the
    # reference, the true current 20 mA below (commanded from the start: no idle for the
    # auto-zero, which is off too).
    _, _, ideal_i = _run(None, 0.6, STEADY)
    no_zero = MountSettings(current_sense_auto_zero=False)
    unit = _amp(current_sense_offset_a=(0.02, -0.01))
    _, blocks, got_i = _run(unit, 0.6, STEADY, settings=no_zero)
    assert got_i[-1, 0] - ideal_i[-1, 0] == pytest.approx(-0.02, abs=0.002)
    assert got_i[-1, 1] - ideal_i[-1, 1] == pytest.approx(+0.01, abs=0.002)
    assert _tail_mean(blocks, 'current_1_a') == pytest.approx(1.5, abs=0.002)


def _after(command, t0_s):
    """``command`` from ``t0_s`` on; before it disabled commands (a valid command for zero
    current), as a controller sends before it enables: the amplifier is idle."""

    def offer(plant, start_ns, n=600):
        if start_ns >= round(t0_s * 1e9):
            command(plant, start_ns)
            return
        zeros = np.zeros(n)
        plant.schedule.offer(
            start_ns=start_ns, rate_hz=RATE, current_1_a=zeros, current_2_a=zeros,
            voltage_ff_1_v=[], voltage_ff_2_v=[], enable=False,
        )  # fmt: skip

    return offer


LSB = 10.0 / 4096
OFFSET_UNIT = _amp(current_sense_offset_a=(0.0203, -0.0137), current_sense_lsb_a=LSB)


def test_auto_zero_estimates_the_offset_within_an_lsb_while_idle():
    # Idle from power-up (no command): the bridge at 0 V, the current zero; after 20 ms
    # the firmware averages 30 ms of readings: the offset, rounded to the ADC's LSB.
    plant, _, _ = _run(OFFSET_UNIT, 0.1, None, x_of_t=ENGINE)
    zero = plant.current_sense_zero_a
    for got, true in zip(zero, OFFSET_UNIT.amplifier.current_sense_offset_a, strict=True):
        assert got != 0.0
        assert abs(got - true) <= 0.5 * LSB + 1e-4
    off = MountSettings(current_sense_auto_zero=False)
    plant, _, _ = _run(OFFSET_UNIT, 0.1, None, settings=off)
    assert plant.current_sense_zero_a == (0.0, 0.0)
    ideal, _, _ = _run(None, 0.1, None)
    assert ideal.current_sense_zero_a == (0.0, 0.0)


def test_auto_zero_puts_the_true_current_on_the_command_despite_the_offset():
    # A 20 mA offset: with the auto-zero the true mean current is within an LSB of the
    # command; without it the loop holds the reading, the true current 20 mA off.
    cmd = _after(STEADY, 0.1)
    _, _, on_i = _run(OFFSET_UNIT, 0.6, cmd)
    no_zero = MountSettings(current_sense_auto_zero=False)
    _, _, off_i = _run(OFFSET_UNIT, 0.6, cmd, settings=no_zero)
    assert abs(on_i[-10:, 0].mean() - 1.5) < LSB
    assert abs(on_i[-10:, 1].mean() - 0.5) < LSB
    assert off_i[-10:, 0].mean() - 1.5 == pytest.approx(-0.0203, abs=LSB)
    assert off_i[-10:, 1].mean() - 0.5 == pytest.approx(+0.0137, abs=LSB)


def test_after_a_fail_safe_the_idle_bridge_lets_the_current_decay_to_zero():
    # Commands stop at 0.3 s: the reference ramps to zero, then the bridge holds 0 V and
    # the true current decays to zero (the loop no longer holds the offset's reading),
    # and the next idle window renews the estimate.
    def until(t1_s):
        def offer(plant, start_ns):
            if start_ns < round(t1_s * 1e9):
                STEADY(plant, start_ns, n=200)

        return offer

    plant, _, true_i = _run(OFFSET_UNIT, 0.45, until(0.3))
    assert np.all(np.abs(true_i[-3:]) < 1e-4)
    for got, true in zip(
        plant.current_sense_zero_a, OFFSET_UNIT.amplifier.current_sense_offset_a, strict=True
    ):
        assert abs(got - true) <= 0.5 * LSB + 1e-4


def test_sense_gain_scales_the_true_current_down():
    _, _, got_i = _run(_amp(current_sense_gain=(1.02, 1.0)), 0.6, STEADY)
    assert got_i[-1, 0] == pytest.approx(1.5 / 1.02, abs=0.002)
    assert got_i[-1, 1] == pytest.approx(0.5, abs=0.002)


def test_sense_quantisation_measures_in_lsb_steps():
    lsb = 10.0 / 4096
    _, blocks, _ = _run(_amp(current_sense_lsb_a=lsb), 0.3, SINE_100)
    i = _cat(blocks, 'current_1_a')
    assert np.allclose(i / lsb, np.round(i / lsb), atol=1e-9)
    assert len(np.unique(i)) > 50  # a sine, not a few levels


def _eq13(blocks, scale=1.0, iron_gap_m=0.0):
    """Eq. 13 at the recorded currents and runner positions, a pole area ``scale`` times
    the datasheet's and an iron gap in series [N]."""
    ap = load_actuator_params()
    i1, i2 = _cat(blocks, 'current_1_a'), _cat(blocks, 'current_2_a')
    xr = _cat(blocks, 'runner_displacement_m')
    g1 = ap.nominal_gap_m - xr + iron_gap_m
    g2 = ap.nominal_gap_m + xr + iron_gap_m
    return scale * ap.force_constant_n_m2_per_a2 * (i1**2 / g1**2 - i2**2 / g2**2)


@pytest.mark.parametrize(
    'coil, scale, iron',
    [({'flux_constant_scale': 1.1}, 1.1, 0.0), ({'iron_gap_m': 0.08e-3}, 1.0, 0.08e-3)],
)
def test_pole_area_and_iron_gap_scale_the_force_at_the_same_current(coil, scale, iron):
    # Eq. 13 with the unit's pole area, and with the iron path's 0.08 mm in series with
    # each gap (at 1.5 mm (1.5 / 1.58)^2 of the force); the ideal plant's Eq. 13 misses it.
    _, got, _ = _run(_coil(**coil), 0.5, STEADY, x_of_t=ENGINE)
    m = slice(round(0.3 * RATE), None)
    fc = _cat(got, 'actuator_force_n')[m]
    assert np.allclose(fc, _eq13(got, scale, iron)[m], rtol=1e-3, atol=1e-3)
    assert not np.allclose(fc, _eq13(got)[m], rtol=0.02)


def test_saturation_caps_the_force():
    big = _current(lambda t: np.full(t.shape, 3.0), lambda t: 0.0 * t)
    _, ref, _ = _run(None, 0.5, big)
    b_sat = 0.45
    _, sat, _ = _run(_coil(saturation_flux_density_t=b_sat), 0.5, big)
    ap = load_actuator_params()
    f_cap = (ap.coil_turns * b_sat * ap.pole_area_m2) ** 2 / (2 * ap.flux_constant_h_m)
    f_ideal = _tail_mean(ref, 'actuator_force_n', 0.3)
    f_sat = _tail_mean(sat, 'actuator_force_n', 0.3)
    assert f_sat < 0.85 * f_ideal
    assert f_sat < f_cap < f_ideal
    # well below saturation nothing changes
    _, low, _ = _run(_coil(saturation_flux_density_t=b_sat), 0.5, STEADY)
    _, low_ref, _ = _run(None, 0.5, STEADY)
    assert _tail_mean(low, 'actuator_force_n', 0.3) == pytest.approx(
        _tail_mean(low_ref, 'actuator_force_n', 0.3), rel=0.03
    )


def test_eddy_currents_delay_the_force_behind_the_current():
    # R_fe = 50 ohm across 18 mH: the magnetising current lags the coil current by
    # atan(omega L / R_fe) = 12.7 deg at 100 Hz.
    _, ref, _ = _run(None, 0.4, SINE_100)
    _, got, _ = _run(_coil(core_loss_resistance_ohm=50.0), 0.4, SINE_100)
    a = _phasor(_cat(ref, 'actuator_force_n'), 100.0, 0.2)
    b = _phasor(_cat(got, 'actuator_force_n'), 100.0, 0.2)
    lag = -np.degrees(np.angle(b / a))
    assert 8.0 < lag < 16.0
    assert abs(b) < abs(a)


def test_leakage_adds_inductance_the_firmware_drives_without_force():
    # A current loop holds the current: the force is the same, the voltage's inductive
    # part grows by (L + L_sigma) / L.
    _, ref, _ = _run(None, 0.4, SINE_100)
    _, got, _ = _run(_coil(leakage_inductance_h=2.0e-3), 0.4, SINE_100)
    ap = load_actuator_params()
    fa = _phasor(_cat(ref, 'actuator_force_n'), 100.0, 0.2)
    fb = _phasor(_cat(got, 'actuator_force_n'), 100.0, 0.2)
    assert abs(fb / fa) == pytest.approx(1.0, abs=0.01)
    va = _phasor(_cat(ref, 'voltage_1_v'), 100.0, 0.2)
    vb = _phasor(_cat(got, 'voltage_1_v'), 100.0, 0.2)
    w = 2 * np.pi * 100.0
    r = ap.coil_resistance_ohm
    # remove the resistive part (the current phasor is the same in both)
    ia = _phasor(_cat(ref, 'current_1_a'), 100.0, 0.2)
    ratio = abs(vb - r * ia) / abs(va - r * ia)
    want = (ap.coil_inductance_h + 2.0e-3) / ap.coil_inductance_h
    assert ratio == pytest.approx(want, rel=0.03)
    assert w > 0


def test_hysteresis_makes_the_flux_lag_the_current():
    slow = _current(lambda t: 1.0 + 0.5 * np.sin(2 * np.pi * 5.0 * t), lambda t: 0.0 * t)
    _, ref, _ = _run(None, 0.8, slow)
    _, got, _ = _run(_coil(coercive_current_a=0.05), 0.8, slow)
    a = _phasor(_cat(ref, 'actuator_force_n'), 5.0, 0.4)
    b = _phasor(_cat(got, 'actuator_force_n'), 5.0, 0.4)
    lag = -np.degrees(np.angle(b / a))
    assert 1.0 < lag < 12.0  # a play 2 x 50 mA wide on a 0.5 A swing: up to asin(0.1) = 5.7 deg


def test_pwm_dead_time_and_switches_cost_voltage_the_firmware_supplies():
    # In steady state the firmware's voltage carries the dead time's 2 t_d f (V_bus + V_d)
    # and the two switches' 2 R_sw i on top of R i.
    # (The firmware's dead-time compensation off.)
    t_d, f, vd, rsw = 1.0e-6, 20000.0, 0.8, 0.03
    unit = _amp(pwm_frequency_hz=f, dead_time_s=t_d, diode_drop_v=vd, switch_resistance_ohm=rsw)
    _, ref, _ = _run(None, 0.6, STEADY)
    _, got, _ = _run(unit, 0.6, STEADY, settings=MountSettings(dead_time_compensation=False))
    dv = _tail_mean(got, 'voltage_1_v') - _tail_mean(ref, 'voltage_1_v')
    want = 2 * t_d * f * (MountSettings().supply_voltage_v + vd) + 2 * rsw * 1.5
    assert dv == pytest.approx(want, rel=0.05)
    assert _tail_mean(got, 'current_1_a') == pytest.approx(1.5, abs=0.002)


def _pwm_unit(ds) -> HardwareUnit:
    return _amp(
        pwm_frequency_hz=ds.pwm_frequency_hz,
        dead_time_s=ds.dead_time_s,
        diode_drop_v=ds.diode_drop_v,
        switch_resistance_ohm=ds.switch_resistance_ohm,
    )


def test_dead_time_compensation_removes_the_datasheet_error_and_only_that():
    # The voltage error the current loop has to make up (its command against the ideal
    # plant's, steady state) is the dead time's and the switches'. With the compensation
    # it is gone for a unit at the datasheet's values, and for a unit that is not, what
    # remains is the difference to the datasheet: the firmware knows the nominal only.
    vs = MountSettings().supply_voltage_v
    ds = AMPLIFIER_DATASHEET
    _, ref, _ = _run(None, 0.6, STEADY)

    def error(unit, comp):
        _, got, _ = _run(unit, 0.6, STEADY, settings=MountSettings(dead_time_compensation=comp))
        assert _tail_mean(got, 'current_1_a') == pytest.approx(1.5, abs=0.002)
        return _tail_mean(got, 'voltage_1_v') - _tail_mean(ref, 'voltage_1_v')

    nominal = _pwm_unit(ds)
    full = ds.dead_time_voltage_v(vs) + 2 * ds.switch_resistance_ohm * 1.5
    assert error(nominal, False) == pytest.approx(full, rel=0.05)
    assert abs(error(nominal, True)) < 0.05 * full
    other = _pwm_unit(dataclasses.replace(ds, dead_time_s=1.0e-6, diode_drop_v=0.9))
    residual = 2 * (1.0e-6 * (vs + 0.9) - ds.dead_time_s * (vs + ds.diode_drop_v)) * 20000.0
    assert error(other, True) == pytest.approx(residual, abs=0.03)


def test_the_amplifier_datasheet_is_the_populations_centre():
    ds = AMPLIFIER_DATASHEET
    for name in ('pwm_frequency_hz', 'dead_time_s', 'diode_drop_v', 'switch_resistance_ohm'):
        tol = POPULATION[f'amplifier.{name}']
        assert getattr(ds, name) == pytest.approx((tol.a + tol.b) / 2, rel=1e-9), name
    assert ds.current_sense_lsb_a == POPULATION['amplifier.current_sense_lsb_a'].a


def test_supply_resistance_sags_the_bus_with_the_current():
    unit = _amp(supply_resistance_ohm=0.1)
    vs = MountSettings().supply_voltage_v
    sags = []
    for i in (0.5, 1.5, 3.0):
        cmd = _current(lambda t, i=i: np.full(t.shape, i))
        _, blocks, _ = _run(unit, 0.5, cmd)
        sag = vs - blocks[-1].bus_voltage_min_v
        # both coils draw d i = (R i / V_s) i from the supply
        assert sag == pytest.approx(0.1 * 2 * 4.0 * i * i / vs, rel=0.1)
        sags.append(sag)
    assert 0.0 < sags[0] < sags[1] < sags[2]


def test_hot_coil_raises_r_and_the_copper_warms_towards_ambient_plus_r_th_p():
    ambient, r_th, cap = 40.0, 3.0, 2.0  # tau = 6 s (a real coil: minutes)
    unit = HardwareUnit(
        label='hot',
        ambient_c=ambient,
        thermal=ThermalTruth(
            enabled=True, thermal_resistance_k_per_w=r_th, thermal_capacitance_j_per_k=cap
        ),
    )
    cmd = _current(lambda t: np.full(t.shape, 2.0))
    plant, blocks, _ = _run(unit, 3.0, cmd)
    r20 = load_actuator_params().coil_resistance_ohm
    assert plant.coil_resistance_ohm(0)[0] > r20 * copper_resistance_factor(ambient) * 0.999
    temps = np.array([b.copper_temperature_c[0] for b in blocks])
    assert temps[0] > ambient and np.all(np.diff(temps[10:]) > 0.0)
    p = blocks[-1].copper_loss_w / 2  # one coil
    assert p == pytest.approx(r20 * copper_resistance_factor(temps[-1]) * 4.0, rel=0.02)
    final = ambient + r_th * p
    want = final + (ambient - final) * math.exp(-3.0 / (r_th * cap))
    assert temps[-1] == pytest.approx(want, abs=0.05 * (final - ambient))
    # the firmware's current loop makes the current whatever R is; its voltage rises with R
    assert _tail_mean(blocks[-10:], 'voltage_1_v', 0.0) > 2.0 * r20 * copper_resistance_factor(
        ambient + 5.0
    )


def test_copper_resistance_tolerance_needs_more_voltage():
    _, ref, _ = _run(None, 0.6, STEADY)
    _, got, _ = _run(_coil(resistance_scale=(1.05, 1.0)), 0.6, STEADY)
    r = load_actuator_params().coil_resistance_ohm
    dv = _tail_mean(got, 'voltage_1_v') - _tail_mean(ref, 'voltage_1_v')
    assert dv == pytest.approx(0.05 * r * 1.5, rel=0.05)


@pytest.mark.parametrize(
    'unit',
    [
        HardwareUnit(mount=MountTruth(stiffness_scale=1.15, runner_spring_scale=0.9)),
        HardwareUnit(ambient_c=-20.0, mount=MountTruth(temperature_dependent=True)),
    ],
)
def test_the_units_rubber_is_the_mount_the_plant_integrates(unit):
    # Rubber spread, and the cold: the passive transmitted force follows the unit's mount
    # (acm_model.mount's frequency response of it), not the datasheet's.
    from acm_model.mount import frequency_response

    amp = 1e-4
    x = lambda t: amp * np.cos(2 * np.pi * 25.0 * t)  # noqa: E731
    _, ref, _ = _run(None, 0.8, x_of_t=x)
    _, got, _ = _run(unit, 0.8, x_of_t=x)
    a = _phasor(_cat(ref, 'transmitted_force_n'), 25.0, 0.5)
    b = _phasor(_cat(got, 'transmitted_force_n'), 25.0, 0.5)
    mp = load_mount_params()
    want = frequency_response(unit.true_mount(mp), 25.0).kyx[0]
    want /= frequency_response(mp, 25.0).kyx[0]
    assert abs(want) > 1.05
    assert abs(b / a) == pytest.approx(abs(want), rel=0.02)


# -- truth apart from belief -------------------------------------------------------------
def test_the_plant_keeps_and_changes_none_of_the_callers_objects():
    mp, ap = load_mount_params(), load_actuator_params()
    mp0, ap0 = dataclasses.replace(mp), dataclasses.replace(ap)
    unit = draw_unit(2, ambient_c=-10.0)
    plant, _, _ = _run(unit, 0.2, STEADY, mount=mp, act=ap)
    held = [plant.mount, plant.actuator, plant.firmware_actuator, *vars(plant).values()]
    assert not any(obj is mp or obj is ap for obj in held)
    assert mp == mp0 and ap == ap0
    assert plant.actuator == unit.true_actuator(ap) != ap
    assert plant.mount == unit.true_mount(mp) != mp
    assert plant.firmware_actuator == ap


def test_the_batch_loop_gives_the_controller_the_datasheet_not_the_unit():
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.loop import run_loop

    unit = draw_unit(3, ambient_c=0.0)
    res = run_loop(
        mode='flux',
        engine=EngineSettings(),
        gain_map=load_gain_map(default_gain_map_file()),
        enable_at_s=0.2,
        duration_s=0.5,
        unit=unit,
    )
    plant, ctl = res.parts['plant'], res.parts['controller']
    assert ctl.actuator == load_actuator_params() and ctl.mount == load_mount_params()
    assert ctl.actuator is not plant.actuator and ctl.actuator is not plant.firmware_actuator
    assert ctl.mount is not plant.mount
    assert ctl.actuator != plant.actuator  # the unit's pole area
    assert ctl.mount != plant.mount  # the unit's rubber at 0 degC
    assert plant.unit is unit and not hasattr(ctl, 'unit')
    assert len(res.copper_loss_w) == len(res.copper_c) == len(res.bus_min_v) == 50
    # Idle until the controller enables (the firmware's bridge at 0 V, no current drawn),
    # the bus sagging once it drives.
    assert np.all(res.bus_min_v[:20] == 13.5) and np.all(res.bus_min_v[21:30] < 13.5)
    assert np.all(res.copper_c > 0.0)


# -- the flux drive's firmware after a zero-flux window ---------------------------------
def _flux(i_of_t):
    """Flux windows: each coil's planned flux linkage that of ``i_of_t`` [A] at the
    nominal gap (the window's currents the same, for information)."""
    act = load_actuator_params()

    def offer(plant, start_ns, n=600):
        t = (start_ns + np.arange(n) * (1e9 / RATE)) * 1e-9
        i = np.broadcast_to(i_of_t(t), t.shape).astype(float)
        lam = act.flux_constant_h_m * i / act.nominal_gap_m
        plant.schedule.offer(
            start_ns=start_ns, rate_hz=RATE, current_1_a=i, current_2_a=i,
            voltage_ff_1_v=[], voltage_ff_2_v=[], enable=True, flux_1_wb=lam, flux_2_wb=lam,
        )  # fmt: skip

    return offer


def test_a_zero_flux_window_never_drives_a_coil_negative_under_a_sense_offset():
    # A cold coil (R 15 % under the firmware's nominal) with a sensed-current offset: after
    # 0.4 s of flux the window's flux goes to zero. The firmware's flux loop, R_hat i_meas
    # plus its flux estimate's error, was positive current feedback with R_hat over the
    # copper's R: the sensed current's error ran away negative, R_hat climbed to its bound
    # and the bridge held the coil at several amps under zero (the runner on a stop). The
    # flux drive plans unipolar flux: no coil is ever driven under zero.
    unit = HardwareUnit(
        label='test',
        coil=CoilTruth(resistance_scale=(0.85, 0.85)),
        amplifier=AmplifierTruth(current_sense_offset_a=(-0.012, 0.027)),
    )
    cmd = _flux(lambda t: np.where(t < 0.4, 1.5, 0.0))
    plant, blocks, true_i = _run(unit, 1.5, cmd)
    assert sum(b.flux_steps for b in blocks) > 0
    assert true_i.min() > -0.05
    assert _cat(blocks, 'current_1_a').min() > -0.05
    assert _cat(blocks, 'current_2_a').min() > -0.05
    r_nom = load_actuator_params().coil_resistance_ohm
    assert all(0.7 * r_nom < r < 1.2 * r_nom for r in plant.resistance_estimate_ohm)
