"""The flux drive cancels the firing and the 4th order together, with the runner sensing on.

The batch loop (acm_tools.loop: engine_sim's, mount_sim's, the estimator's and the
controller's cores, the graph's one-block latency) at idle in D, a map of both orders
measured like acm-gain-map's pre-built one on the idle region, and the controller's
defaults but for its orders. The sensed half orders once entered the window's planned
currents and so the amplifier's current model: with two orders that loop diverged
(30 dB at the firing order, actuator force spikes to 108 N where 65 N was planned;
docs/coil_model.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from acm_controller.core.controller import ControllerSettings
from acm_estimator.core.settings import EstimatorSettings
from acm_plant_sim.core.engine import EngineSettings
from acm_tools.gain_map_tool import idle_region_map
from acm_tools.loop import learn_tooth_table, order_levels, run_loop

pytestmark = pytest.mark.slow  # a map and two runs of the batch loop

ORDERS = (2.0, 4.0)
RUN: dict = {}  # the runs' common arguments, set by the fixture


@pytest.fixture(scope='module')
def runs():
    eng = EngineSettings()
    kw = dict(
        engine=eng,
        gain_map=idle_region_map(orders=ORDERS),
        tooth_table=learn_tooth_table(eng),
        estimator=replace(EstimatorSettings(), orders=ORDERS),
        duration_s=9.0,
    )
    RUN.update(kw)
    off = run_loop(mode='off', enable_at_s=0.0, **kw)
    on = run_loop(
        mode='flux',
        enable_at_s=2.0,
        controller=replace(ControllerSettings(), orders=ORDERS),
        **kw,
    )
    return off, on


def _reduction_db(off, on, order: float) -> float:
    sel = on.t_s > 5.0
    a_off, _ = order_levels(off, sel, order=order, frame_s=1.0)
    a_on, _ = order_levels(on, sel, order=order, frame_s=1.0)
    return float(20 * np.log10(np.mean(a_off) / np.mean(a_on)))


def test_both_orders_fall_with_the_runner_sensing_on(runs):
    off, on = runs
    assert _reduction_db(off, on, 2.0) >= 35.0
    # 25 dB measured; 17 dB without the crank's speed ripple in the prediction (below).
    assert _reduction_db(off, on, 4.0) >= 20.0
    assert on.end_stop_steps == 0


def test_the_crank_prediction_with_its_speed_ripple_buys_the_4th_order(runs):
    # Along the mean speed alone the crank is up to 0.8 deg off at idle: the firing order's
    # command, phase-modulated by it, puts some 0.8 N of 4th order in at the wrong phase.
    off, on = runs
    kw = dict(RUN)
    line = run_loop(
        mode='flux',
        enable_at_s=2.0,
        controller=replace(ControllerSettings(), orders=ORDERS, crank_ripple=False),
        **kw,
    )
    assert _reduction_db(off, line, 4.0) < _reduction_db(off, on, 4.0) - 4.0


def test_the_actuator_makes_no_more_force_than_the_two_orders_need(runs):
    # 57 N of the firing order and 6.5 N of the 4th: at most about 65 N at the peak.
    _, on = runs
    assert float(np.max(np.abs(on.actuator_force_n[on.t_s > 5.0]))) <= 75.0
