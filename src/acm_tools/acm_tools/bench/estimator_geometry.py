"""``acm-bench estimator``, a second engine: what the tooth learning's geometry is worth (#18).

The estimator reads the crank-train geometry (``stroke_m``, ``conrod_m``,
``reciprocating_mass_kg``, ``crank_inertia_kg_m2``) only in the tooth learning, which
subtracts the reciprocating-inertia pattern from the coast-down
(:mod:`acm_estimator.core.tooth_learning`). Here ``engine_sim`` runs a second engine
(:data:`SECOND_ENGINE`, a 1.6 l in-line 4) and its tooth table is learned in its
coast-down twice (:func:`acm_tools.loop.learn_tooth_table`): with the engine's own
geometry in the estimator settings and with the defaults (the 2.0 l engine's). Both
estimators then get the same pulses at idle, 1500 and 3000 rev/min and through the
run-up; per 0.2 s segment (:func:`acm_tools.bench.estimator_stats.segment_phasors`) the
default-geometry estimate is held against the true-geometry one (the issue's yardstick)
and both against the load-cell truth. The shipped gain map is the 2.0 l engine's, so the
errors against the truth carry its mismatch on this engine; the difference between the
two tables does not. A third estimator has the engine's own gain map, calibrated in situ
as an installer would (``acm-gain-map insitu`` on this engine: the default grids, another
car of the model, seed 7, coil inductance only), and the true-geometry table: its 0.2 s
segments against the truth are the second engine's accuracy. Why the coast-down cannot
find the geometry itself: ``docs/engine_model.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from acm_estimator.core.gain_map import GainMap
    from acm_plant_sim.core.engine import EngineSettings

__all__ = ['SECOND_ENGINE', 'VARIANTS', 'bench_geometry', 'second_engine']

#: The second engine's geometry: EngineSettings field -> value (a 1.6 l in-line 4).
SECOND_ENGINE: dict[str, float] = {
    'stroke_m': 0.0815,
    'conrod_length_m': 0.140,
    'reciprocating_mass_kg': 0.45,
    'crank_inertia_kg_m2': 0.13,
}
VARIANTS = ('true geometry', 'default geometry', 'own map')
#: The calibration car of the own map: the seed ``acm-gain-map`` uses by default.
CALIBRATION_SEED = 7
_SEG_S = 0.2


def second_engine(base: EngineSettings | None = None) -> EngineSettings:
    """``base`` (the defaults if omitted) with the geometry of :data:`SECOND_ENGINE`."""
    from acm_plant_sim.core.engine import EngineSettings

    return replace(base if base is not None else EngineSettings(), **SECOND_ENGINE)


def _compare(run, t_from_s: float, t_to_s: float) -> dict:
    from acm_tools.bench.estimator_stats import error_stats, segment_phasors, window_arrays

    segs = {}
    for v in VARIANTS:
        start, end, ph = window_arrays(run.windows[v])
        segs[v] = segment_phasors(
            start, end, ph, run.truth, t_from_s=t_from_s, t_to_s=t_to_s, seg_s=_SEG_S
        )
    out: dict = {'vs_truth': {}}
    keys = ('segments', 'amplitude_bias_pct', 'amplitude_max_pct', 'phase_bias_deg')
    p95 = ('amplitude_p95_pct', 'phase_p95_deg', 'phase_max_deg')
    for v in VARIANTS:
        st = error_stats(segs[v]['est'], segs[v]['true'])
        out['vs_truth'][v] = {k: st[k] for k in keys + (p95 if v == 'own map' else ())}
        if v == 'own map':  # the force to cancel, and the error in N beside the error in %
            f_true = np.abs(segs[v]['true'])
            out['vs_truth'][v]['true_amplitude_n'] = float(np.mean(f_true))
            out['vs_truth'][v]['error_p95_n'] = float(
                np.percentile(np.abs(segs[v]['est'] - segs[v]['true']), 95)
            )
    a, b = segs['true geometry'], segs['default geometry']
    # the same pulses give the same windows; match the segments by their span all the same
    _, ia, ib = np.intersect1d(a['t1_ns'], b['t1_ns'], return_indices=True)
    amp = 100.0 * (np.abs(b['est'][ib]) / np.abs(a['est'][ia]) - 1.0)
    ph = np.degrees(np.angle(b['est'][ib] / a['est'][ia]))
    out['default_vs_true'] = {
        'segments': len(amp),
        'amplitude_mean_pct': float(np.mean(amp)),
        'amplitude_max_pct': float(np.max(np.abs(amp))),
        'phase_mean_deg': float(np.mean(ph)),
        'phase_max_deg': float(np.max(np.abs(ph))),
    }
    return out


def bench_geometry(
    *,
    gain_map: GainMap,
    log: Callable[[str], object] = print,
    settle_s: float = 1.0,
    measure_s: float = 4.0,
    points: Sequence[str] | None = None,
    rpm_grid: Sequence[float] | None = None,
    load_grid: Sequence[float] | None = None,
) -> dict:
    """The second engine with tables learned with its own and with the default geometry.

    Parameters
    ----------
    gain_map : GainMap
        The map the two geometry variants use (the shipped one).
    log : callable
        Progress lines.
    settle_s, measure_s : float
        Steady points: segments from ``settle_s`` on, ``measure_s`` of them [s]
        (the run-up: 0.4 s to its end).
    points : sequence of str, optional
        Names of the points (all four by default).
    rpm_grid, load_grid : sequence of float, optional
        Grid of the own map [rev/min], [1] (``acm-gain-map``'s defaults if omitted).

    Returns
    -------
    dict
        JSON-ready: ``engine`` (the geometry), ``learning`` (revolutions per table
        and the RMS of their difference [deg]), ``own_map`` (how it was calibrated) and
        per point ``vs_truth`` (per variant: amplitude bias and largest error [%], phase
        bias [deg] of the 0.2 s segments; the own map's also 95th percentiles [%],
        [deg], the largest phase error, the mean true amplitude [N] and the 95th
        percentile of the complex error [N]) and ``default_vs_true`` (the
        default-geometry estimate against the true-geometry one: mean and largest
        amplitude [%] and phase [deg] differences).
    """
    from acm_estimator.core.estimator import Estimator
    from acm_estimator.core.gain_map import make_gain_map
    from acm_estimator.core.settings import EstimatorSettings
    from acm_tools.bench.estimator_sim import issue_points, simulate
    from acm_tools.gain_map_tool import (
        DEFAULT_LOAD_GRID,
        DEFAULT_RPM_GRID,
        build_map,
        estimator_settings_for,
    )
    from acm_tools.loop import learn_tooth_table

    eng = second_engine()
    defaults = EstimatorSettings()
    own = estimator_settings_for(eng, defaults)
    rpm_grid = list(rpm_grid or [float(v) for v in DEFAULT_RPM_GRID.split(',')])
    load_grid = list(load_grid or [float(v) for v in DEFAULT_LOAD_GRID.split(',')])
    n_nodes = len(rpm_grid) * len(load_grid)
    log(f'  second engine: calibrating its own gain map in situ ({n_nodes} grid nodes)')
    done = [0]

    def _node(_line: str) -> None:
        done[0] += 1
        if done[0] % (7 * len(load_grid)) == 0:  # every 7 speeds
            log(f'    {done[0]} of {n_nodes} nodes')

    _, gains = build_map(
        rpm_grid=rpm_grid,
        load_grid=load_grid,
        insitu=True,
        seed=CALIBRATION_SEED,
        settle_s=1.0,
        measure_s=1.5,
        log=_node,
        engine=eng,
    )
    own_map = make_gain_map(defaults.orders, rpm_grid, load_grid, gains, origin='own map')
    tables = {
        'true geometry': learn_tooth_table(eng, settings=own),
        'default geometry': learn_tooth_table(eng, settings=defaults),
    }
    diff = np.subtract(*(t.correction_rad for t in tables.values()))
    res: dict = {
        'engine': dict(SECOND_ENGINE),
        'learning': {
            'revolutions': {k: t.revolutions_used for k, t in tables.items()},
            'table_difference_rms_deg': float(np.degrees(np.sqrt(np.mean(diff**2)))),
        },
        'own_map': {
            'method': 'in situ (acm-gain-map insitu)',
            'seed': CALIBRATION_SEED,
            'rpm_grid': rpm_grid,
            'load_grid': load_grid,
        },
        'points': {},
    }
    for name, e, t0, t1 in issue_points(eng, settle_s, measure_s):
        if points is not None and name not in points:
            continue
        ests = {
            k: Estimator(defaults, gain_map=gain_map, tooth_table=t) for k, t in tables.items()
        }
        ests['own map'] = Estimator(own, gain_map=own_map, tooth_table=tables['true geometry'])
        run = simulate(e, t1 + 0.3, ests)
        row = _compare(run, t0, t1)
        row['faults'] = run.faults
        res['points'][name] = row
        d, o = row['default_vs_true'], row['vs_truth']['own map']
        log(
            f'  second engine {name:20s} default geometry vs true: amplitude '
            f'{d["amplitude_mean_pct"]:+.2f} %, phase {d["phase_mean_deg"]:+.2f} deg; own map '
            f'vs truth (p95): {o["amplitude_p95_pct"]:.2f} % / {o["phase_p95_deg"]:.2f} deg'
        )
    return res
