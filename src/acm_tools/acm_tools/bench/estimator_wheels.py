"""``acm-bench estimator``, wheels and timers: false faults, learning and accuracy (issue #18).

The main benchmark (:mod:`acm_tools.bench.estimator`) uses the engine's default wheel
(0.05 deg tooth errors) and a 1 us timer. Here the same engine runs with each
:data:`CONDITIONS` entry (timer 1 and 10 us, tooth errors 0.05 deg, and 0.08 deg with a
0.1 deg once-per-revolution run-out), short:

Learning
    The tooth table learned in one coast-down of that wheel and timer
    (:func:`acm_tools.loop.learn_tooth_table`), held against the wheel's true errors
    (RMS and largest tooth, deg); its faults.
Operating points
    Idle, 1500 and 3000 rev/min (``settle_s`` + ``measure_s``) and the run-up (from
    0.4 s to its end), with the learned table and
    without one: the faults on this clean data (every one is false), the share of the
    analysis windows of the judged interval that gave a valid estimate, lock at the start,
    and the single-window, 0.2 s average (95th percentiles) and whole-interval errors
    against the load-cell truth (:func:`acm_tools.bench.estimator_stats.accuracy`).
Decoder alone, many wheels
    :data:`SWEEP_WHEELS` wheels (seeds 1..) of each condition, the decoder alone over
    ``sweep_s`` at each point: false faults in all, and wheels with any.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from acm_estimator.core.gain_map import GainMap
    from acm_plant_sim.core.engine import EngineSettings

__all__ = ['CONDITIONS', 'SWEEP_WHEELS', 'bench_wheels', 'condition_engine']

#: (label, timer [ns], tooth-pitch error std [deg], run-out amplitude [deg]).
CONDITIONS: tuple[tuple[str, int, float, float], ...] = (
    ('1 us, 0.05 deg', 1000, 0.05, 0.0),
    ('1 us, 0.08 deg + 0.1 deg run-out', 1000, 0.08, 0.1),
    ('10 us, 0.05 deg', 10_000, 0.05, 0.0),
    ('10 us, 0.08 deg + 0.1 deg run-out', 10_000, 0.08, 0.1),
)
SWEEP_WHEELS = 20
_SINGLE = ('phase_bias_deg', 'phase_rms_deg', 'amplitude_bias_pct', 'amplitude_rms_pct')
#: The averages the issue's goal is set on [s]: 2 % and 1 deg (1.5 deg at 3000 rev/min).
AVERAGE_S = 0.2
EDGES = 58  # edges a revolution of the 60-2 wheel, for the timer's bound
_AVERAGED = (
    'segments',
    'amplitude_p95_pct',
    'phase_p95_deg',
    'phase_bias_deg',
    'error_p95_n',
    'true_amplitude_n',
    'true_amplitude_min_n',
    'rpm_at_min_amplitude',
)


def condition_engine(
    base: EngineSettings, timer_ns: int, std_deg: float, runout_deg: float
) -> EngineSettings:
    """``base`` with the wheel and timer of one condition."""
    return replace(
        base,
        timer_resolution_ns=timer_ns,
        tooth_pitch_error_std_deg=std_deg,
        wheel_runout_deg=runout_deg,
    )


def _valid_windows_pct(run, variant: str, t_from_s: float, t_to_s: float) -> float:
    """Valid analysis windows ending in the interval over the most that can (one per 180 deg)."""
    stamps = np.array([r.stamp_ns for r in run.windows[variant]], dtype=np.int64)
    n = int(np.count_nonzero((stamps >= t_from_s * 1e9) & (stamps < t_to_s * 1e9)))
    travelled = run.angle_at(t_to_s * 1e9) - run.angle_at(t_from_s * 1e9)
    return 100.0 * n / (math.floor(travelled / math.pi) + 1)


def _sweep(eng: EngineSettings, settings, duration_s: float) -> dict:
    from acm_estimator.core.decoder import CrankDecoder
    from acm_plant_sim.core.engine import EngineSimulator

    total: dict[str, int] = {}
    wheels_with = 0
    for seed in range(1, SWEEP_WHEELS + 1):
        sim = EngineSimulator(replace(eng, seed=seed))
        dec = CrankDecoder(settings)
        for _ in range(round(duration_s * 100)):
            b = sim.advance(sim.time_ns + 10_000_000)
            dec.process_block(b.cas_edge_ns, b.cam_edge_ns, b.t_start_ns, b.t_end_ns)
        faults = {k: v for k, v in dec.fault_counts.items() if v}
        wheels_with += bool(faults)
        for k, v in faults.items():
            total[k] = total.get(k, 0) + v
    return {
        'wheels': SWEEP_WHEELS,
        'seconds': duration_s,
        'faults': total,
        'wheels_with_faults': wheels_with,
    }


def bench_wheels(
    *,
    gain_map: GainMap,
    log: Callable[[str], object] = print,
    settle_s: float = 1.0,
    measure_s: float = 4.0,
    sweep_s: float = 2.0,
    conditions: Sequence[tuple[str, int, float, float]] = CONDITIONS,
    points: Sequence[str] | None = None,
) -> list[dict]:
    """One row per condition (see the module): learning, operating points, decoder sweep.

    Parameters
    ----------
    gain_map : GainMap
        The map the estimators use.
    log : callable
        Progress lines.
    settle_s, measure_s : float
        Operating points: estimates before ``settle_s`` are not judged, then
        ``measure_s`` of them are [s].
    sweep_s : float
        Decoder-alone run per wheel and point [s]; 0: no sweep.
    conditions : sequence
        :data:`CONDITIONS` entries.
    points : sequence of str, optional
        Names of the operating points (all four by default).
    """
    from acm_estimator.core.settings import EstimatorSettings
    from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
    from acm_tools.bench.estimator_sim import issue_points, make_estimators, simulate
    from acm_tools.bench.estimator_stats import accuracy, lock, timer_bound
    from acm_tools.loop import learn_tooth_table

    rows = []
    for label, timer_ns, std_deg, runout_deg in conditions:
        base = condition_engine(EngineSettings(), timer_ns, std_deg, runout_deg)
        settings = EstimatorSettings(timer_resolution_ns=timer_ns)
        table = learn_tooth_table(base, settings=settings)
        wheel = EngineSimulator(base).wheel.tooth_error_rad
        resid = np.degrees(np.asarray(table.correction_rad) - (wheel - wheel.mean()))
        row: dict = {
            'condition': label,
            'timer_resolution_ns': timer_ns,
            'tooth_pitch_error_std_deg': std_deg,
            'wheel_runout_deg': runout_deg,
            'learning': {
                'revolutions': table.revolutions_used,
                'wheel_rms_deg': float(np.degrees(np.std(wheel))),
                'residual_rms_deg': float(np.sqrt(np.mean(resid**2))),
                'residual_max_deg': float(np.max(np.abs(resid))),
            },
            'points': {},
        }
        chosen = [
            p for p in issue_points(base, settle_s, measure_s) if points is None or p[0] in points
        ]
        for name, eng, t0, t1 in chosen:
            run = simulate(eng, t1 + 0.3, make_estimators(gain_map, table, settings))
            pt: dict = {'faults': run.faults, 'variants': {}}
            tables = {'learned': table, 'none': None}
            for v in ('learned', 'none'):
                acc = accuracy(run, v, t_from_s=t0, t_to_s=t1, averaging=(None, AVERAGE_S, 'all'))
                lk = lock(run, v, settings, gain_map, tables[v], sweep_from_s=t0)
                pt['variants'][v] = {
                    'faults': sum(run.faults[v].values()),
                    'valid_windows_pct': _valid_windows_pct(run, v, t0, t1),
                    'lock_at_start_cycles': lk['at_start_cycles'],
                    'lock_sweep_max_cycles': lk['sweep_max_cycles'],
                    'single': {k: acc[0][k] for k in _SINGLE},
                    'averaged': {k: acc[1][k] for k in _AVERAGED},
                    'whole': {k: acc[2][k] for k in ('phase_bias_deg', 'amplitude_bias_pct')},
                }
            if eng.scenario != 'runup':  # (a bound for a steady speed)
                pt['timer_bound'] = timer_bound(
                    run, t0, t1, timer_ns=timer_ns, average_s=AVERAGE_S, edges=EDGES
                )
            if sweep_s > 0:
                pt['sweep'] = _sweep(eng, settings, sweep_s)
            row['points'][name] = pt
            d = pt['variants']['learned']
            log(
                f'  {label:34s} {name:16s} faults {run.faults}, valid '
                f'{d["valid_windows_pct"]:.0f} %, '
                f'phase bias {d["whole"]["phase_bias_deg"]:+.2f} deg'
            )
        rows.append(row)
    return rows
