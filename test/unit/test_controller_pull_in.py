"""The shaped controller must never pull the runner onto a pole face (batch loop, pure cores).

At idle in D the request (57 N) is beyond the pull-in cap and the runner stays
clear. At 800 rev/min and load 0.4 the request is further beyond it (about
85 N) and the runner lands on the poles: a known fault of the force limit
(README, "The control benchmark"), kept here as a strict expected failure so
that the fix shows up as an unexpected pass.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from acm_estimator.core.gain_map import load_gain_map
from acm_estimator.node import default_gain_map_file
from acm_plant_sim.core.engine import EngineSettings
from acm_tools.loop import run_loop


def _stops(engine: EngineSettings) -> int:
    res = run_loop(engine=engine, mode='shaped', enable_at_s=1.0, duration_s=2.5,
                   gain_map=load_gain_map(default_gain_map_file()))
    return res.end_stop_steps


def test_idle_request_beyond_the_cap_keeps_the_runner_off_the_poles():
    assert _stops(EngineSettings()) == 0


@pytest.mark.xfail(strict=True, reason='force limit not yet safe far beyond the cap')
def test_low_speed_high_load_request_keeps_the_runner_off_the_poles():
    engine = replace(EngineSettings(), scenario='steady', steady_speed_rpm=800.0,
                     steady_load=0.4)
    assert _stops(engine) == 0
