"""acm_tools.bench.hardware.effect_costs: one row per effect alone, the ideal first."""

from __future__ import annotations

import math

from acm_plant_sim.core.hardware import draw_unit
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


def test_effect_values_names_the_fields_of_the_effect():
    u = draw_unit(1)
    assert effect_values(u, 'thermal') == {
        'thermal.enabled': True,
        'thermal.thermal_resistance_k_per_w': u.thermal.thermal_resistance_k_per_w,
        'thermal.initial_rise_k': u.thermal.initial_rise_k,
    }
