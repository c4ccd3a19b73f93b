"""acm_tools.bench.hardware.effect_costs: one row per effect alone, the ideal first."""

from __future__ import annotations

import math

from acm_plant_sim.core.hardware import draw_unit, ideal_unit
from acm_tools.bench.hardware import effect_costs, effect_values


def test_effect_costs_rows_ideal_then_each_effect_then_all():
    lines: list[str] = []
    rows = effect_costs(
        1.0, seed=0, effects=['sense_gain'], enable_at_s=2.0, settle_s=0.0, log=lines.append
    )
    assert [r['effect'] for r in rows] == ['ideal', 'sense_gain', 'all']
    assert len(lines) == 3
    ideal, gain, _ = rows
    assert ideal['cost_db'] == 0.0 and math.isnan(ideal['copper_c_max'])
    assert ideal['bus_min_v'] == 13.5
    assert gain['values'] == {
        'amplifier.current_sense_gain': draw_unit(0).amplifier.current_sense_gain
    }
    assert gain['cost_db'] == ideal['firing_db_median'] - gain['firing_db_median']
    assert rows[-1]['copper_c_max'] > 23.0  # every effect on: the copper is warm


def test_leave_one_out_runs_all_then_every_effect_but_one():
    rows = effect_costs(
        1.0,
        seed=0,
        effects=['thermal'],
        enable_at_s=2.0,
        settle_s=0.0,
        leave_one_out=True,
        log=lambda _: None,
    )
    assert [r['effect'] for r in rows] == ['all', 'thermal']
    every, cool = rows
    assert every['copper_c_max'] > 23.0  # every effect on: the copper is warm
    assert math.isnan(cool['copper_c_max'])  # all but the thermal one: no copper temperature
    assert cool['cost_db'] == cool['firing_db_median'] - every['firing_db_median']


def test_effect_values_names_the_fields_of_the_effect():
    u = draw_unit(1)
    assert effect_values(u, 'thermal') == {
        'thermal.enabled': True,
        'thermal.thermal_resistance_k_per_w': u.thermal.thermal_resistance_k_per_w,
        'thermal.initial_rise_k': u.thermal.initial_rise_k,
    }


def test_a_population_run_gives_one_row_per_unit_and_its_summary():
    from acm_tools.bench.hardware import bench_population, population_table

    lines: list[str] = []
    res = bench_population(
        units=2, temperatures=[23.0], drives=['flux'], on_s=3.0, workers=1, log=lines.append
    )
    assert len(res['rows']) == 2 and len(lines) == 2
    assert [r['label'] for r in res['rows']] == [draw_unit(0).label, draw_unit(1).label]
    for r in res['rows']:
        assert r['eol']  # (the flux drive with the unit's end-of-line record)
        assert r['frames'] == 2 and 0 <= r['collapsed_frames'] <= 2
        assert r['copper_c_max'] > 23.0  # the copper warms
        assert r['headroom_v_min'] < 13.5
    (s,) = res['summary']
    meds = sorted(r['firing_db_median'] for r in res['rows'])
    assert s['worst_unit_db'] == meds[0] and s['median_db'] == (meds[0] + meds[1]) / 2
    assert s['units'] == 2 and s['units_collapsed'] == sum(
        1 for r in res['rows'] if r['collapsed_frames']
    )
    assert '| flux | 23 degC |' in population_table(res)


def test_the_summary_takes_percentiles_over_the_units():
    from acm_tools.bench.hardware import summarise

    rows = [
        {
            'mode': 'shaped',
            'ambient_c': -20.0,
            'label': f'u{k}',
            'firing_db_median': float(k),
            'firing_db_worst': float(k) - 1.0,
            'collapsed_frames': int(k < 10),
            'copper_loss_w': 20.0,
            'copper_c_max': 40.0 + k,
            'headroom_v_min': 1.0,
        }
        for k in range(1, 21)
    ]
    (s,) = summarise(rows)
    assert s['median_db'] == 10.5 and s['worst_unit'] == 'u1' and s['worst_frame_db'] == 0.0
    assert abs(s['p10_db'] - 2.9) < 1e-9  # numpy's linear percentile of 1..20
    assert s['units_collapsed'] == 9 and s['copper_c_max'] == 60.0


def test_effect_costs_with_the_end_of_line_record_calibrate_each_run_on_its_own_unit(
    monkeypatch,
):
    import acm_tools.bench.hardware as hw

    rigs: list = []

    def production(rig_unit, ambient_c, mode, supply_voltage_v):
        rigs.append((rig_unit, ambient_c, mode, supply_voltage_v))
        return None, (ambient_c, 'ECU ambient')

    monkeypatch.setattr(hw, 'production_inputs', production)
    rows = effect_costs(
        1.0,
        seed=0,
        ambient_c=-20.0,
        effects=['pwm'],
        enable_at_s=2.0,
        settle_s=0.0,
        eol=True,
        supply_voltage_v=24.0,
        log=lambda _: None,
    )
    assert [r['effect'] for r in rows] == ['ideal', 'pwm', 'all']
    rig = draw_unit(0, ambient_c=hw.RIG_TEMPERATURE_C)
    assert [u for u, *_ in rigs] == [ideal_unit(), rig.only({'pwm'}), rig]
    assert {(t, m, v) for _, t, m, v in rigs} == {(-20.0, 'flux', 24.0)}
    assert rows[0]['bus_min_v'] == 24.0  # the supply reaches the car's amplifier


def _spy_controllers(monkeypatch) -> list:
    """The controller settings each ``run_loop`` of this process is given, in order."""
    import acm_tools.loop as loop

    seen: list = []
    real = loop.run_loop

    def spy(**kw):
        seen.append(kw['controller'])
        return real(**kw)

    monkeypatch.setattr(loop, 'run_loop', spy)
    return seen


def test_a_population_without_runner_sensing_says_so_and_runs_without_it(monkeypatch):
    from acm_tools.bench.hardware import bench_population, population_table, run_unit

    seen = _spy_controllers(monkeypatch)
    run_unit(0, 23.0, 'flux', on_s=3.0, eol=False, runner_sensing=False)
    run_unit(0, 23.0, 'flux', on_s=3.0, eol=False)
    assert seen[0].runner_sensing is False and seen[1] is None  # (None: the defaults, sensing on)
    res = bench_population(
        units=1,
        temperatures=[23.0],
        drives=['flux'],
        on_s=3.0,
        workers=1,
        eol=False,
        runner_sensing=False,
        log=lambda _: None,
    )
    assert res['runner_sensing'] is False and len(res['rows']) == 1
    assert 'runner sensing off in the car' in population_table(res)


def test_a_population_with_other_sensed_orders_passes_them_on_and_names_them(monkeypatch):
    from acm_tools.bench.hardware import bench_population, population_table, run_unit

    seen = _spy_controllers(monkeypatch)
    run_unit(0, 23.0, 'flux', on_s=3.0, eol=False, sensed_runner_orders=(0.0, 0.5))
    assert seen[0].runner_sensing is True and seen[0].sensed_runner_orders == (0.0, 0.5)
    res = bench_population(
        units=1,
        temperatures=[23.0],
        drives=['flux'],
        on_s=3.0,
        workers=1,
        eol=False,
        sensed_runner_orders=(),
        log=lambda _: None,
    )
    assert res['sensed_runner_orders'] == [] and len(res['rows']) == 1
    assert 'the runner sensing learning at no order' in population_table(res)


def test_the_cli_refuses_sensed_orders_that_are_not_quarter_orders(capsys):
    from acm_tools.bench.cli import main

    assert main(['hardware', '--sensed-runner-orders', '0', '0.3', '--units', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--sensed-runner-orders' in err[0] and '0.25' in err[0]


def test_a_monitoring_population_passes_the_use_on_and_refuses_the_sensing_off(
    monkeypatch, capsys
):
    from acm_tools.bench.cli import main
    from acm_tools.bench.hardware import run_unit

    seen = _spy_controllers(monkeypatch)
    run_unit(0, 23.0, 'flux', on_s=3.0, eol=False, runner_monitor=True)
    assert seen[0].runner_sensing is True and seen[0].sensed_runner_use == 'monitor'
    assert main(['hardware', '--runner-monitor', '--no-runner-sensing', '--units', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--runner-monitor' in err[0]
