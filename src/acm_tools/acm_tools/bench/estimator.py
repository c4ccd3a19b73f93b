"""``acm-bench estimator``: accuracy, lock and compute time of the estimator core (issue #4).

Batch, in one process, no middleware: per 10 ms block the engine core (its
defaults: 1 us timer, 0.05 deg tooth-pitch errors, 500 ns edge jitter), the
mount core passive (no coil command: the ACM is off, so the load-cell force
is the truth the estimate is held against) and two estimator cores fed the
same pulses: one with the wheel's tooth table learned in an earlier
coast-down (:func:`acm_tools.loop.learn_tooth_table`, as the ECU keeps it)
and one without a table. The shipped gain map turns the speed harmonic into
the force harmonic, as in the node.

Truth
    The firing-order (order 2) phasor of the load-cell force, demodulated
    against the true crank angle by
    :func:`acm_estimator.core.calibration.force_phasor`: ``F(t) ~ |F|
    cos(2 theta + arg F)``, the convention of ``acm_msgs/HarmonicEstimate``
    (and of ``acm-bench control``). The load cell also carries the engine's
    roll mode (10 Hz, excited at random by the cycle-to-cycle variation, as
    large as the firing order itself at 1500 rev/min) and the half orders of
    the cylinder spread; demodulated over a span of one cycle or less these
    leak into the order-2 fit by 4 to 10 % (and more over spans that are not
    whole cycles), so the force is first high-passed with zero phase (4th-order
    Butterworth run forward and backward, corner 0.6 x the lowest firing
    frequency of the run) and the filter's gain at the span's mean firing
    frequency divided out. Over the whole steady interval this truth and the
    raw one differ by about 0.1 % (``truth`` in the JSON).
Estimates
    The valid analysis-window results of ``Estimator.process_block`` (a
    360 deg window ends every 180 deg), each covering ``[stamp - window_s,
    stamp]``: the truth of an estimate (or of a group of them) is
    demodulated over exactly the time their windows span. (The per-block
    ``latest_at`` results the controller gets repeat the newest window,
    re-stamped to the block end; they add no information here.)
Accuracy against averaging time (steady points)
    The steady interval is cut into consecutive segments of the averaging
    time; the windows whose stamps fall into a segment are averaged as
    complex phasors (what ``average_windows`` does online) and held against
    the truth over the span of those windows. Per segment: amplitude error
    ``|F_e| / |F_t| - 1`` [%], phase error ``arg(F_e / F_t)`` [deg] and the
    complex error ``|F_e - F_t| / |F_t|`` [%]; over the segments their mean
    (the bias), RMS and 95th percentile of the magnitude.
Run-up
    Per 0.2 s frame the same comparison; phase and amplitude errors are
    counted only in frames whose truth amplitude is at least a quarter of the
    median (near the speed where gas and inertia torques cancel the phase
    means little); the complex error is taken over all frames, relative to
    ``max(|F_t|, median |F_t|)`` and to the median alone.
Lock
    Time from the first CAS edge the estimator ever sees to the end of the
    block that gives its first valid estimate (when it can first be
    published), in engine cycles (720 deg of true crank angle travelled).
    ``engine_sim`` starts on the engine's periodic solution at speed at
    t = 0, always at cylinder-1 TDC, so "first pulses" means an estimator
    cold start on a running engine; besides that start, fresh estimators are
    started at 16 phases spread over one cycle later in the run (their first
    block cut at the start time), which covers where in the cycle the pulses
    begin.
Compute
    Wall time (``time.perf_counter``) and CPU time of the thread
    (``time.thread_time``) of ``process_block`` + ``latest_at`` per block,
    median and 99th percentile, on whatever machine runs it (the wall-clock
    tail includes preemption by other processes; the load average is kept).

Wheels and timers
    The decoder's false faults, the tooth learning and the accuracy with timers
    of 1 and 10 us and rough wheels (0.08 deg tooth errors with run-out), in short
    runs: :mod:`acm_tools.bench.estimator_wheels`.
A second engine
    A 1.6 l engine whose tooth table is learned with its own geometry and with the
    defaults: what the geometry settings are worth (:mod:`acm_tools.bench.estimator_geometry`).

The runs are made in :mod:`acm_tools.bench.estimator_sim`, judged in
:mod:`acm_tools.bench.estimator_stats` and tabulated in :mod:`acm_tools.bench.estimator_tables`.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from acm_tools.bench.common import add_out, out_folder

if TYPE_CHECKING:
    from acm_estimator.core.gain_map import GainMap
    from acm_estimator.core.tooth_learning import ToothTable
    from acm_plant_sim.core.engine import EngineSettings

__all__ = [
    'AVERAGING_S',
    'VARIANTS',
    'add_parser',
    'bench_estimator',
    'run',
]

#: Averaging times of the steady table [s]: None = each window alone, 'all' = the whole interval.
AVERAGING_S: tuple = (None, 0.1, 0.2, 0.5, 1.0, 'all')
VARIANTS = ('learned', 'none')  # tooth table: learned in a coast-down, or none
GOAL_AMP_PCT, GOAL_PHASE_DEG, GOAL_RUNUP_DEG, GOAL_LOCK_CYCLES = 2.0, 1.0, 3.0, 2.0
TINY = 0.25  # run-up frames below this x median amplitude: no phase
LOCK_PHASES = 16
_TAIL_S = 0.3  # simulated past the judged interval (filter ends)


def _points() -> list[tuple[str, EngineSettings]]:
    from acm_plant_sim.core.engine import EngineSettings

    e = EngineSettings()
    steady = replace(e, scenario='steady', steady_load=0.3)
    return [
        ('idle D 750 rpm', e),
        ('steady 1500 rpm', replace(steady, steady_speed_rpm=1500.0)),
        ('steady 3000 rpm', replace(steady, steady_speed_rpm=3000.0)),
    ]


def bench_estimator(
    *,
    log=print,
    settle_s: float = 1.0,
    measure_s: float = 20.0,
    runup: bool = True,
    points: Sequence[str] | None = None,
    averaging: Sequence = AVERAGING_S,
    gain_map: GainMap | None = None,
    tooth_table: ToothTable | None = None,
    wheels: bool = True,
    geometry: bool = True,
) -> dict:
    """Accuracy against averaging time, run-up tracking, lock and compute time.

    Parameters
    ----------
    log : callable
        Progress lines.
    settle_s, measure_s : float
        Steady points: estimates before ``settle_s`` are not judged; then
        ``measure_s`` of them are [s].
    runup : bool
        Also the 800-3000 rev/min run-up (10 s).
    points : sequence of str, optional
        Names of the steady points to run (all three by default).
    averaging : sequence
        Averaging times [s] (None: each window, 'all': the whole interval).
    gain_map, tooth_table : optional
        The shipped map and the table learned in the default engine's
        coast-down unless given.
    wheels : bool
        Also the wheel and timer conditions
        (:func:`acm_tools.bench.estimator_wheels.bench_wheels`, about 25 s).
    geometry : bool
        Also the second engine
        (:func:`acm_tools.bench.estimator_geometry.bench_geometry`, about 10 s).

    Returns
    -------
    dict
        JSON-ready: ``settings``, and per operating point ``accuracy`` (per
        tooth-table variant, one row per averaging time) or ``runup``, and
        ``lock`` and ``compute``; ``wheels``: one row per wheel and timer
        condition; ``geometry``: the second engine.
    """
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.core.settings import EstimatorSettings
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.bench.estimator_sim import ORDER, make_estimators, simulate
    from acm_tools.bench.estimator_stats import (
        accuracy,
        compute,
        lock,
        runup_tracking,
        truth_check,
    )
    from acm_tools.loop import learn_tooth_table

    t_start = time.monotonic()
    load_before = os.getloadavg()[0]
    settings = EstimatorSettings()
    gm = gain_map if gain_map is not None else load_gain_map(default_gain_map_file())
    base = EngineSettings()
    # The wheel (its errors) depends on the seed only: one table serves every scenario.
    table = tooth_table if tooth_table is not None else learn_tooth_table(base)
    tables = {'learned': table, 'none': None}
    res: dict = {
        'settings': {
            'timer_resolution_ns': base.timer_resolution_ns,
            'tooth_pitch_error_std_deg': base.tooth_pitch_error_std_deg,
            'edge_jitter_std_ns': base.edge_jitter_std_ns,
            'seed': base.seed,
            'window_deg': settings.window_deg,
            'average_windows': settings.average_windows,
            'order': ORDER,
            'settle_s': settle_s,
            'measure_s': measure_s,
            'goals': {
                'amplitude_pct': GOAL_AMP_PCT,
                'phase_deg': GOAL_PHASE_DEG,
                'runup_phase_deg': GOAL_RUNUP_DEG,
                'lock_cycles': GOAL_LOCK_CYCLES,
            },
        },
        'points': {},
    }
    chosen = [p for p in _points() if points is None or p[0] in points]
    for name, eng in chosen:
        run = simulate(eng, settle_s + measure_s + _TAIL_S, make_estimators(gm, table, settings))
        row: dict = {
            'accuracy': {},
            'lock': {},
            'compute': {},
            'faults': run.faults,
            'tables_learned': run.tables_learned,
            'truth': truth_check(run, settle_s, settle_s + measure_s),
        }
        for v in VARIANTS:
            row['accuracy'][v] = accuracy(
                run, v, t_from_s=settle_s, t_to_s=settle_s + measure_s, averaging=averaging
            )
            row['lock'][v] = lock(run, v, settings, gm, tables[v], sweep_from_s=settle_s + 1.0)
            row['compute'][v] = compute(run, v)
        res['points'][name] = row
        a, lk = row['accuracy']['learned'], row['lock']['learned']
        log(
            f'  {name:18s} single window {a[0]["amplitude_rms_pct"]:.2f} % / '
            f'{a[0]["phase_rms_deg"]:.2f} deg RMS, lock {lk["at_start_cycles"]:.2f} cycles,'
            f' {row["compute"]["learned"]["median_ms"]:.2f} ms/block '
            f'({time.monotonic() - t_start:.0f} s)'
        )
    if runup:
        eng = replace(base, scenario='runup')
        run = simulate(eng, eng.runup_duration_s + 0.5, make_estimators(gm, table, settings))
        row = {
            'runup': {},
            'lock': {},
            'compute': {},
            'faults': run.faults,
            'tables_learned': run.tables_learned,
        }
        for v in VARIANTS:
            row['runup'][v] = runup_tracking(
                run, v, t_from_s=0.4, t_to_s=eng.runup_duration_s, frame_s=0.2
            )
            row['lock'][v] = lock(run, v, settings, gm, tables[v], sweep_from_s=0.5)
            row['compute'][v] = compute(run, v)
        res['points']['run-up 800-3000 rpm'] = row
        r = row['runup']['learned']['frames']
        log(
            f'  {"run-up 800-3000 rpm":18s} phase max {r["phase_max_deg"]:.2f} deg at '
            f'{r["phase_worst_rpm"]:.0f} rpm ({time.monotonic() - t_start:.0f} s)'
        )
    if wheels:
        from acm_tools.bench.estimator_wheels import bench_wheels

        res['wheels'] = bench_wheels(gain_map=gm, log=log)
        log(f'  wheels and timers ({time.monotonic() - t_start:.0f} s)')
    if geometry:
        from acm_tools.bench.estimator_geometry import bench_geometry

        res['geometry'] = bench_geometry(gain_map=gm, log=log)
        log(f'  second engine ({time.monotonic() - t_start:.0f} s)')
    res['wall_s'] = time.monotonic() - t_start
    res['load_average'] = {
        'before': load_before,
        'after': os.getloadavg()[0],
        'cpus': os.cpu_count(),
    }
    return res


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench estimator`` (its options) with the top parser's ``subparsers``."""
    es = subparsers.add_parser(
        'estimator', help='estimator accuracy, lock and compute time (batch)'
    )
    add_out(es)
    es.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench estimator`` with the parsed ``args``; the exit code."""
    from acm_tools.bench.estimator_tables import markdown_table

    out = out_folder(args)
    t0 = time.monotonic()
    res = bench_estimator()
    (out / 'estimator.json').write_text(json.dumps(res, indent=2))
    print()
    print(markdown_table(res))
    print(f'\n({time.monotonic() - t0:.0f} s)')
    print(f'wrote {out / "estimator.json"}')
    return 0
