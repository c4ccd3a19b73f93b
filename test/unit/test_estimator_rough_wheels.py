"""The tooth-period test on rough wheels and coarse timers: no false faults, real ones caught.

Synthetic edges (``synthetic_engine``, independent of the simulator) from wheels
with 0.05 to 0.08 deg of random pitch error plus a once-per-revolution run-out,
stamped by 1 us and 10 us timers, at idle (firing ripple and cylinder spread),
steady speeds up to 6000 rev/min and a fast run-up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_engine import (
    TWO_PI,
    SyntheticEngine,
    firing_speed,
    rough_wheel,
    runup_mean_speed,
)

from acm_estimator.core import CrankDecoder, EstimatorSettings
from acm_estimator.core.edge_checks import TREND_PERIODS, PeriodTest, expected_period_ns

N_TEETH = 58
PITCH = TWO_PI / 60


def _speed(case: str):
    # idle: firing order and its harmonic plus the cylinder spread (half orders)
    ripple = {2.0: (3.0, 0.7), 4.0: (0.9, -1.0), 1.0: (0.5, 0.2), 0.5: (0.3, 1.1)}
    if case == 'idle 750':
        return firing_speed(750.0, ripple), 30
    if case == 'run-up 800-6000 in 2 s':
        return firing_speed(runup_mean_speed(800.0, 6000.0, 2.0, 0.0), ripple), 110
    rpm = float(case.split()[1])
    return firing_speed(rpm, {2.0: (1.0, 0.7), 4.0: (0.3, -1.0)}), 40


def _edges(case: str, errors: np.ndarray, timer_ns: int, seed: int):
    w, revs = _speed(case)
    eng = SyntheticEngine.from_speed(w, theta_start=0.0, theta_end=revs * TWO_PI)
    cas, _ang, cam = eng.edges(errors_rad=errors, timer_ns=timer_ns, seed=seed)
    return cas, cam


def _decoder(timer_ns: int) -> CrankDecoder:
    return CrankDecoder(EstimatorSettings(timer_resolution_ns=timer_ns))


@pytest.mark.parametrize('timer_ns', [1000, 10_000])
@pytest.mark.parametrize(
    'case', ['idle 750', 'steady 3000', 'steady 6000', 'run-up 800-6000 in 2 s']
)
def test_clean_edges_of_rough_wheels_raise_no_fault(case, timer_ns):
    for k in range(6):
        std = (0.05, 0.08)[k % 2]
        errors = rough_wheel(100 + k, std, runout_deg=0.1)
        cas, cam = _edges(case, errors, timer_ns, seed=k)
        dec = _decoder(timer_ns)
        dec.process_block(cas, cam, int(cas[0]), int(cas[-1]) + 1)
        faults = {f: n for f, n in dec.fault_counts.items() if n}
        assert not faults, (case, timer_ns, k, faults)
        assert dec.locked


def _first_fault_after(dec: CrankDecoder, cas, cam, k_detect: int) -> dict[str, int]:
    """Feed the edges up to and including ``cas[k_detect]``; the faults seen so far."""
    t_end = int(cas[k_detect]) + 1
    dec.process_block(cas[: k_detect + 1], cam[cam < t_end], int(cas[0]), t_end)
    return {f: n for f, n in dec.fault_counts.items() if n}


@pytest.mark.parametrize('timer_ns', [1000, 10_000])
@pytest.mark.parametrize('case', ['steady 3000', 'steady 6000', 'idle 750'])
def test_a_missed_tooth_is_caught_at_the_next_edge(case, timer_ns):
    errors = rough_wheel(7, 0.08, runout_deg=0.1)
    cas, cam = _edges(case, errors, timer_ns, seed=1)
    rng = np.random.default_rng(5)
    # the first revolution after the gap is found (previous-period test) and later ones,
    # every tooth next to the gap among them
    gap_end = 1 + np.flatnonzero(np.diff(cas) > 2.0 * np.median(np.diff(cas)))
    near_gap = [g + d for g in gap_end[3:5] for d in (-2, -1, 0, 1)]
    picks = list(rng.integers(int(gap_end[0]) + 10, cas.size - 10, 16)) + near_gap
    for i in picks:
        bad = np.delete(cas, i)
        faults = _first_fault_after(_decoder(timer_ns), bad, cam, i)
        assert set(faults) & {'missed_tooth', 'gap_mismatch'}, (case, timer_ns, i, faults)


@pytest.mark.parametrize('timer_ns', [1000, 10_000])
@pytest.mark.parametrize('case', ['steady 3000', 'steady 6000', 'idle 750'])
def test_an_extra_edge_is_caught_by_the_next_real_edge(case, timer_ns):
    errors = rough_wheel(8, 0.08, runout_deg=0.1)
    cas, cam = _edges(case, errors, timer_ns, seed=2)
    rng = np.random.default_rng(6)
    picks = rng.integers(100, cas.size - 10, 20)
    fracs = rng.uniform(0.02, 0.98, picks.size)
    for i, f in zip(picks.tolist(), fracs.tolist(), strict=True):
        t_noise = int(cas[i] + f * (cas[i + 1] - cas[i])) // timer_ns * timer_ns
        if not cas[i] < t_noise < cas[i + 1]:
            continue
        bad = np.insert(cas, i + 1, t_noise)
        faults = _first_fault_after(_decoder(timer_ns), bad, cam, i + 2)
        assert set(faults) & {'extra_edge', 'gap_mismatch'}, (case, timer_ns, i, f, faults)


def test_expected_period_cancels_pitch_errors_and_per_revolution_ripple():
    # a wheel error pattern and a speed that repeats every revolution, on a slow trend
    errors = rough_wheel(3, 0.08, runout_deg=0.2)
    w = firing_speed(lambda th: 300.0 + 0.2 * th, {2.0: (8.0, 0.7), 1.0: (2.0, 0.3)})
    eng = SyntheticEngine.from_speed(w, theta_start=0.0, theta_end=6 * TWO_PI, step_deg=0.01)
    cas, _ang, _cam = eng.edges(errors_rad=errors, timer_ns=1, jitter_s=0.0)
    t = cas.astype(np.int64)
    k0 = N_TEETH + TREND_PERIODS + 1
    rel = [
        expected_period_ns(t[:k].tolist(), per_rev=N_TEETH, previous_based_ns=math.nan)
        / (t[k] - t[k - 1])
        - 1.0
        for k in range(k0, t.size)
    ]
    # the pitch errors alone change neighbouring periods by several per cent
    assert np.max(np.abs(np.diff(np.diff(t)) / np.diff(t)[1:])) > 0.03
    assert np.max(np.abs(rel)) < 2e-3
    # too short a record: the previous-period expectation is returned
    assert expected_period_ns([1, 2, 3], per_rev=N_TEETH, previous_based_ns=42.0) == 42.0


def test_tolerance_widens_by_two_timer_ticks():
    test = PeriodTest.from_settings(EstimatorSettings(timer_resolution_ns=10_000))
    lo, hi = test.limits(333_333.0)
    assert hi == pytest.approx(1.2 + 0.06)
    assert lo == pytest.approx(1.0 / hi)
    # the gap (three pitches long) gets a third of that: a missed first tooth stays caught
    assert test.limits(3 * 333_333.0)[1] < 24.0 / 18.0 - 0.05
    assert PeriodTest.from_settings(EstimatorSettings(timer_resolution_ns=0)).limits(1e5)[1] == (
        pytest.approx(1.2)
    )
