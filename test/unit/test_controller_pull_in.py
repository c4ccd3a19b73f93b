"""The shaped controller must not pull the runner onto a pole face (batch loop, pure cores).

Far beyond what the actuator can give (the request is 1.5-4 times the cap at
low speed and high load) a fixed stiffness limit at the planned gaps let the
runner land on the poles and stay there: the current-driven actuator's
negative stiffness amplifies the runner motion the plan misses (the static
offset under the mean chamber pressure, the half orders, the roll mode). The
controller senses the runner from the coils (``runner_sensing``), learns the
motion the model misses and holds the stiffness limit with a margin for the
rest; these points then stay off the poles. The loop passes the amplifier's
own coil voltages and currents to the controller, as the graph does over
``/acm/coil_sense``.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from acm_controller.core.controller import ControllerSettings
from acm_estimator.core.gain_map import load_gain_map
from acm_estimator.node import default_gain_map_file
from acm_plant_sim.core.engine import EngineSettings
from acm_tools.loop import run_loop

pytestmark = pytest.mark.slow  # the whole batch loop per case


def _stops(
    engine: EngineSettings, controller: ControllerSettings | None = None, duration_s: float = 4.0
) -> int:
    res = run_loop(
        engine=engine,
        mode='shaped',
        enable_at_s=1.0,
        duration_s=duration_s,
        gain_map=load_gain_map(default_gain_map_file()),
        controller=controller,
    )
    return res.end_stop_steps


def test_idle_request_beyond_the_cap_keeps_the_runner_off_the_poles():
    assert _stops(EngineSettings()) == 0


@pytest.mark.parametrize(
    ('rpm', 'load'), [(800.0, 0.4), (750.0, 0.6), (1000.0, 0.6), (1200.0, 0.8)]
)
def test_low_speed_high_load_request_keeps_the_runner_off_the_poles(rpm, load):
    engine = replace(EngineSettings(), scenario='steady', steady_speed_rpm=rpm, steady_load=load)
    assert _stops(engine) == 0


def test_without_runner_sensing_the_fixed_limit_lets_the_runner_onto_the_poles():
    # The failure the sensing removes, kept visible: the old fixed limit at the planned gaps.
    engine = replace(EngineSettings(), scenario='steady', steady_speed_rpm=800.0, steady_load=0.4)
    blind = replace(
        ControllerSettings(), runner_sensing=False, deviation_prior_m=0.0, stiffness_fraction=0.65
    )
    assert _stops(engine, blind) > 10_000


def test_tip_in_at_low_speed_keeps_the_runner_off_the_poles():
    engine = replace(EngineSettings(), scenario='tip_in', steady_speed_rpm=800.0)
    assert _stops(engine, duration_s=3.0) == 0


def test_a_reused_limited_design_does_not_command_more_than_it_was_made_for():
    # The design is reused while the request moves by < 2 %: at the limit, a request
    # 1.5 % larger must not come out 1.5 % beyond it.
    import math

    from acm_controller.core.controller import Controller, Estimate

    ctl = Controller(
        replace(
            ControllerSettings(),
            ramp_s=0.0,
            runner_sensing=False,
            deviation_prior_m=0.0,
            force_rise_n_per_s=1e6,
        )
    )
    w = 2 * math.pi * 12.5

    def window(t_ms, amp_n):
        ctl.on_estimate(Estimate(t_ms * 1_000_000, True, 'OK', 0.0, w, (2.0,), (amp_n,), (0.0,)))
        return ctl.command((t_ms + 10) * 1_000_000, now_ns=t_ms * 1_000_000)

    first = window(0, 120.0)
    assert first.saturated
    design = ctl.design
    second = window(10, 120.0 * 1.015)
    assert ctl.design is design  # reused
    assert second.force_amplitude_n <= first.force_amplitude_n * (1 + 1e-9)
