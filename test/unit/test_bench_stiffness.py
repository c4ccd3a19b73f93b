"""The dynamic-stiffness test of the paper's Fig. 17 on the cores
(acm_tools.bench.stiffness_rig)."""

from __future__ import annotations

import math

import pytest

from acm_model.mount import frequency_response
from acm_model.params import load_mount_params
from acm_tools.bench.stiffness import stiffness_table
from acm_tools.bench.stiffness_rig import dynamic_stiffness, reference_estimate


@pytest.fixture(scope='module')
def result() -> dict:
    return dynamic_stiffness(frequencies_hz=(20.0, 50.0), log=lambda *_: None)


def test_reference_is_the_models_passive_force_on_the_virtual_crank() -> None:
    m = load_mount_params()
    f_hz, x = 50.0, 1e-4
    est = reference_estimate(m, f_hz, x, 123_000_000)
    k = complex(frequency_response(m, f_hz).kyx[0])
    assert est.valid and est.orders == (2.0,)
    assert est.speed_rad_s == pytest.approx(math.pi * f_hz)  # order 2 at 50 Hz
    assert est.amplitude_n[0] == pytest.approx(abs(k) * x)
    # F(t) = A cos(2 theta + phi) with theta = w t / 2: at the stamp it is Re(K X e^{j w t}).
    w = 2 * math.pi * f_hz
    t = 0.123
    f_est = est.amplitude_n[0] * math.cos(2 * est.crank_angle_rad + est.phase_rad[0])
    assert f_est == pytest.approx(
        (k * x * complex(math.cos(w * t), math.sin(w * t))).real, rel=1e-9, abs=1e-9
    )


def test_passive_stiffness_of_the_plant_is_the_models(result: dict) -> None:
    for row in result['rows']:
        # measured: agreement to better than 0.01 % (same model, exact discretisation)
        assert row['k_passive_n_per_m'] == pytest.approx(row['k_model_n_per_m'], rel=0.01)
        assert 2e5 < row['k_passive_n_per_m'] < 5e5  # ~340-350 kN/m with Table 2


def test_control_on_lowers_the_transmitted_force(result: dict) -> None:
    rows = {r['frequency_hz']: r for r in result['rows']}
    # Measured with the shipped settings: 20.9 dB at 20 Hz, 14.3 dB at 50 Hz (force-limited
    # by the negative-stiffness margin, scale 0.91 and 0.81). A working feed-forward with a
    # wrong sign or phase would not reduce at all; 6 dB is a check of function, not a target.
    assert rows[20.0]['reduction_db'] > 6.0
    assert rows[50.0]['reduction_db'] > 6.0
    for r in rows.values():
        assert r['end_stop_steps'] == 0
        assert 0 < r['actuator_force_achieved_n'] <= r['actuator_force_required_n'] * 1.05
    table = stiffness_table(result)
    assert table.count('\n') == 2 + len(rows)  # header, rule, paper row, one per frequency
    assert 'Fig. 17' in table


def test_the_drive_bound_is_what_the_drive_plans_unlimited_and_no_more() -> None:
    from dataclasses import replace

    from acm_controller.core.controller import ControllerSettings
    from acm_controller.core.flux_drive import design_flux_drive
    from acm_model.params import load_actuator_params
    from acm_tools.bench.stiffness_rig import _rig_phasors, drive_bound

    m, a = load_mount_params(), load_actuator_params()
    est = reference_estimate(m, 100.0, 1e-4, 0)
    s = ControllerSettings(mode='flux')
    b = drive_bound(m, a, est, s)
    assert b['bound_limit'] == 'supply'
    ph = _rig_phasors(m, est)
    assert b['bound_n'] == pytest.approx(b['bound_factor'] * abs(ph.actuator_n[0]))

    def saturated(factor: float, supply_v: float = 13.5) -> bool:
        return design_flux_drive(
            a,
            ph.scaled(factor),
            supply_voltage_v=supply_v,
            voltage_margin=s.flux_voltage_margin,
            travel_margin_m=s.travel_margin_m,
            sample_rate_hz=s.sample_rate_hz,
        ).saturated

    assert not saturated(b['bound_factor']) and saturated(1.01 * b['bound_factor'])
    # a larger supply moves the bound up: the supply is what binds
    assert drive_bound(m, a, est, replace(s, supply_voltage_v=24.0))['bound_n'] > b['bound_n']


def test_a_study_runs_every_drive_on_one_passive_run_and_names_its_headline() -> None:
    from acm_tools.bench.stiffness import study_table
    from acm_tools.bench.stiffness_rig import stiffness_study

    lines: list[str] = []
    st = stiffness_study(
        modes=['flux', 'shaped'],
        amplitudes_m=[1e-4],
        frequencies_hz=(25.0, 100.0),
        log=lines.append,
    )
    assert [r['settings']['mode'] for r in st['runs']] == ['flux', 'shaped']
    flux, shaped = (r['rows'] for r in st['runs'])
    assert [r['k_passive_n_per_m'] for r in flux] == [r['k_passive_n_per_m'] for r in shaped]
    assert st['headline'] == {'mode': 'flux', 'amplitude_m': 1e-4}
    assert st['rows'] == flux  # both steps lie in the paper's 20-100 Hz
    at25, at100 = flux
    # 0.1 mm at 25 Hz is well within the flux drive's supply; at 100 Hz the model asks for
    # more than the drive's bound on 13.5 V, and the shortfall is named the supply's.
    assert at25['meets_goal'] and at25['shortfall'] == ''
    assert at25['actuator_force_required_n'] < at25['bound_n']
    assert not at100['meets_goal'] and at100['shortfall'] == 'supply'
    assert at100['actuator_force_required_n'] > at100['bound_n']
    assert at100['actuator_force_achieved_n'] <= at100['bound_n'] * 1.02
    table = study_table(st)
    assert '| 100 |' in table and '(supply)' in table and 'flux: ratio' in table
    assert len(lines) == 2 + 2 * 2  # a header per drive, a line per step


def test_the_reach_table_stops_at_the_first_miss_from_20_hz() -> None:
    from acm_tools.bench.stiffness import reach_table

    def row(f: float, ratio: float) -> dict:
        return {'frequency_hz': f, 'ratio': ratio, 'meets_goal': ratio <= 0.25}

    rows = [row(10, 0.9), row(20, 0.001), row(50, 0.2), row(70, 0.3), row(90, 0.1), row(100, 0.7)]
    st = {
        'settings': {'supply_voltage_v': 13.5},
        'runs': [{'settings': {'mode': 'flux', 'amplitude_m': 1e-4}, 'rows': rows}],
    }
    (line,) = reach_table([st]).splitlines()[2:]
    # 10 Hz lies outside the paper's band; 90 Hz meets 1/4 again, but after a miss at 70
    assert line == '| 13.5 V | flux | 0.1 | 50 Hz | 0.001 / 0.2 / 0.7 |'
