"""Tooth-error learning in one fuel-cut coast-down with a 10 us timer and a rough wheel."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_engine import coast_down_engine, rough_wheel

from acm_estimator.core import EstimatorSettings, ToothErrorLearner, decode_edges


def _coast_down(errors: np.ndarray, timer_ns: int):
    """The coast-down of ``coast_down_engine``, stamped by ``timer_ns``."""
    cas, _ang, cam = coast_down_engine().edges(errors_rad=errors, timer_ns=timer_ns, seed=3)
    return cas, cam


@pytest.mark.parametrize('timer_ns', [1000, 10_000])
def test_one_coast_down_learns_a_rough_wheel_with_a_coarse_timer(timer_ns):
    errors = rough_wheel(11, 0.08, runout_deg=0.1)
    truth = errors - errors.mean()
    cas, cam = _coast_down(errors, timer_ns)
    settings = EstimatorSettings(timer_resolution_ns=timer_ns)
    track = decode_edges(cas, cam, settings=settings)
    assert not any(track.fault_counts.values()), track.fault_counts
    learner = ToothErrorLearner(settings)
    learner.add_points(track.points, fuel_cut=True)
    table = learner.table()  # raises unless enough revolutions and speed spread were seen
    left = math.degrees(float(np.sqrt(np.mean((np.array(table.correction_rad) - truth) ** 2))))
    print(
        f'\n{timer_ns / 1000:g} us timer: wheel errors {math.degrees(truth.std()):.4f} deg rms, '
        f'{left:.4f} deg left after {table.revolutions_used} revolutions'
    )
    # the same goal as with the default wheel and timer: a tenth of the wheel's errors left
    assert left < 0.1 * math.degrees(truth.std())
