"""``acm-bench pullin``: does the controller keep the runner off the pole faces?

Far beyond what the actuator can give (low speed, high load: the firing-order
request is 1.5-4 times the current drive's force cap) the current-driven
actuator's negative stiffness amplifies the runner motion the plan misses
until the runner lands on a pole. This sweep runs the batch loop
(``acm_tools.loop.run_loop``, the same cores as the graph, the amplifier's
coil voltages and currents passed to the controller as ``/acm/coil_sense``
would) over speed x load x engine seed, a run-up and tip-ins, three times
(:data:`VARIANTS`): with the default drive, ``flux`` (the amplifier holds the
coils' flux linkages: no negative stiffness; its limit is the runner travel
within the sensed deviation), the main result; with the shaped current drive
and its runner sensing; and with the shaped drive and the fixed limit at the
planned gaps that preceded the sensing (``runner_sensing: false``, no margin,
``stiffness_fraction`` 0.65). It counts the integration steps (200 kHz) with
the runner on a pole face and the firing-order reduction.

With ``--margins`` it sweeps the sensing's stiffness margins of the shaped
drive instead (``deviation_margin`` / ``deviation_fast_margin``, the factors
on the largest missed runner motion of the last second and of the last
block): the trade between the force the idle point may have and contact at
the heavy points, for tuning a vehicle's calibration.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace
from multiprocessing import get_context

from acm_tools.bench.common import add_out, error, out_folder, progress, record_commit

__all__ = [
    'VARIANTS',
    'add_parser',
    'bench_margins',
    'bench_pullin',
    'contact_counts',
    'margins_table',
    'parse_margins',
    'pullin_table',
    'run',
]

VARIANTS = ('flux', 'sensed', 'fixed_limit')
"""The drives of the sweep: ``flux`` (the default drive, with its runner sensing), ``sensed``
(the shaped current drive with its runner sensing), ``fixed_limit`` (shaped, the fixed
stiffness limit 0.65 at the planned gaps, no sensing)."""

VARIANT_TITLES = {
    'flux': 'flux (default)',
    'sensed': 'shaped, runner sensing',
    'fixed_limit': 'shaped, fixed limit 0.65',
}

_RPMS = (700.0, 800.0, 1000.0, 1200.0, 1500.0)
_LOADS = (0.4, 0.6, 0.8)
_SEEDS = (1, 2)
STEP_S = 1.0 / 200000.0
"""Duration of one integration step of mount_sim [s]."""


def _cases():
    out = [('idle D 750 rpm', {}, 1)]
    for seed in _SEEDS:
        for rpm in _RPMS:
            for load in _LOADS:
                out.append(
                    (
                        f'{rpm:.0f} rpm, load {load:.1f}, seed {seed}',
                        dict(scenario='steady', steady_speed_rpm=rpm, steady_load=load, seed=seed),
                        1,
                    )
                )
    out.append(('run-up 800-3000 rpm, load 0.6', dict(scenario='runup', runup_load=0.6), 1))
    for rpm in (800.0, 1000.0, 1500.0):
        out.append(
            (
                f'tip-in 0.15 -> 0.8 at {rpm:.0f} rpm',
                dict(scenario='tip_in', steady_speed_rpm=rpm),
                1,
            )
        )
    return out


def _one(job):
    name, kw, variant, *margins = job
    import numpy as np

    from acm_controller.core.controller import ControllerSettings
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.loop import order_levels, run_loop

    if variant not in VARIANTS:
        raise ValueError(f'pull-in variant {variant!r}: expected one of {VARIANTS}')
    ctl = (
        replace(
            ControllerSettings(),
            runner_sensing=False,
            deviation_prior_m=0.0,
            stiffness_fraction=0.65,
        )
        if variant == 'fixed_limit'
        else ControllerSettings()
    )
    mode = 'flux' if variant == 'flux' else 'shaped'
    if margins:
        ctl = replace(ctl, deviation_margin=margins[0][0], deviation_fast_margin=margins[0][1])
    eng = replace(EngineSettings(), **kw)
    runup = kw.get('scenario') == 'runup'
    duration = 11.0 if runup else 6.0
    enable = 0.5 if kw.get('scenario') == 'tip_in' else 1.0
    res = run_loop(
        engine=eng,
        mode=mode,
        enable_at_s=enable,
        duration_s=duration,
        gain_map=load_gain_map(default_gain_map_file()),
        controller=ctl,
    )
    if runup:
        ref = run_loop(
            engine=eng,
            mode='off',
            enable_at_s=0.0,
            duration_s=duration,
            gain_map=load_gain_map(default_gain_map_file()),
        )
        sel = (res.t_s > 1.5) & (res.t_s < 10.5)
        db = float(np.mean(20 * np.log10(order_levels(ref, sel)[0] / order_levels(res, sel)[0])))
    elif kw.get('scenario') == 'tip_in':
        after = res.t_s > 1.5
        ref = run_loop(
            engine=eng,
            mode='off',
            enable_at_s=0.0,
            duration_s=duration,
            gain_map=load_gain_map(default_gain_map_file()),
        )
        db = float(
            20 * np.log10(order_levels(ref, after)[0].mean() / order_levels(res, after)[0].mean())
        )
    else:
        off = order_levels(res, (res.t_s > 0.3) & (res.t_s < 1.0))[0].mean()
        on = order_levels(res, res.t_s > 2.5)[0].mean()
        db = float(20 * math.log10(off / on))
    return (
        name,
        variant,
        {
            'end_stop_steps': int(res.end_stop_steps),
            'contact_ms': res.end_stop_steps * STEP_S * 1e3,
            'firing_db': db,
        },
    )


def bench_pullin(*, variants=VARIANTS, log=print) -> dict:
    """Contact with the poles and firing-order reduction per case and variant.

    ``{case: {variant: {'end_stop_steps', 'contact_ms', 'firing_db'}}}``; one
    log line per case as its last variant finishes.
    """
    cases = _cases()
    jobs = [(name, kw, v) for name, kw, _ in cases for v in variants]
    out: dict[str, dict] = {name: {} for name, _, _ in cases}
    with get_context('fork').Pool(2) as pool:
        for name, variant, r in pool.imap(_one, jobs):
            out[name][variant] = r
            if len(out[name]) == len(variants):
                log(
                    f'  {name:34s} '
                    + ' | '.join(
                        f'{v} {out[name][v]["contact_ms"]:7.2f} ms contact '
                        f'{out[name][v]["firing_db"]:5.1f} dB'
                        for v in variants
                    )
                )
    return out


def contact_counts(res: dict) -> dict[str, dict]:
    """Per variant in ``res``: the cases run, those with contact and the longest contact."""
    out: dict[str, dict] = {}
    for v in VARIANTS:
        runs = {n: r[v] for n, r in res.items() if v in r}
        if not runs:
            continue
        touched = {n: r['contact_ms'] for n, r in runs.items() if r['end_stop_steps'] > 0}
        worst = max(touched, key=touched.get, default='')
        out[v] = {
            'cases': len(runs),
            'cases_with_contact': len(touched),
            'longest_contact_ms': touched[worst] if worst else 0.0,
            'longest_case': worst,
        }
    return out


def pullin_table(res: dict) -> str:
    """Markdown table of :func:`bench_pullin`, with the counts of cases with contact."""
    counts = contact_counts(res)
    vs = [v for v in VARIANTS if v in counts]
    lines = [
        '| case | '
        + ' | '.join(f'{VARIANT_TITLES[v]}: contact [ms] / firing order [dB]' for v in vs)
        + ' |',
        '|---|' + '---|' * len(vs),
    ]
    for name, r in res.items():
        cells = [
            f'{r[v]["contact_ms"]:.2f} / {r[v]["firing_db"]:.1f}' if v in r else '' for v in vs
        ]
        lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    lines.append(
        '| cases with contact | '
        + ' | '.join(f'{counts[v]["cases_with_contact"]} of {counts[v]["cases"]}' for v in vs)
        + ' |'
    )
    return '\n'.join(lines)


def parse_margins(text: str) -> tuple[float, float]:
    """``'0.8/1.2'`` -> (deviation_margin, deviation_fast_margin); ValueError names the text."""
    try:
        slow, fast = (float(v) for v in text.split('/'))
    except ValueError:
        raise ValueError(
            f'margins {text!r}: expected two numbers as PEAK/LAST, e.g. 0.8/1.2'
        ) from None
    if not (0.0 <= slow <= 10.0 and 0.0 <= fast <= 10.0):
        raise ValueError(f'margins {text!r}: each factor must be within 0..10')
    return slow, fast


def bench_margins(margins: list[tuple[float, float]], *, log=print) -> list[dict]:
    """The shaped drive's sensed sweep of :func:`bench_pullin` once per pair of margins."""
    cases = _cases()
    out = []
    with get_context('fork').Pool(2) as pool:
        for pair in margins:
            jobs = [(name, kw, 'sensed', pair) for name, kw, _ in cases]
            runs = {name: r for name, _, r in pool.imap(_one, jobs)}
            touched = {n: r for n, r in runs.items() if r['end_stop_steps'] > 0}
            worst = max(touched, key=lambda n: touched[n]['contact_ms'], default='')
            row = {
                'deviation_margin': pair[0],
                'deviation_fast_margin': pair[1],
                'idle_firing_db': runs['idle D 750 rpm']['firing_db'],
                'cases': len(runs),
                'cases_with_contact': len(touched),
                'contact_ms_total': sum(r['contact_ms'] for r in touched.values()),
                'worst_case': worst,
                'worst_contact_ms': touched[worst]['contact_ms'] if worst else 0.0,
                'runs': runs,
            }
            log(
                f'  margins {pair[0]:g}/{pair[1]:g}: idle {row["idle_firing_db"]:.1f} dB, '
                f'contact in {len(touched)} of {len(runs)} cases'
            )
            out.append(row)
    return out


def margins_table(rows: list[dict]) -> str:
    """Markdown table of :func:`bench_margins`."""
    lines = [
        '| margins (last second / last block) | idle D firing order [dB] '
        '| cases with contact | contact, all cases [ms] | longest contact |',
        '|---|---|---|---|---|',
    ]
    for r in rows:
        worst = f'{r["worst_contact_ms"]:.1f} ms ({r["worst_case"]})' if r['worst_case'] else '-'
        lines.append(
            f'| {r["deviation_margin"]:g} / {r["deviation_fast_margin"]:g} | '
            f'{r["idle_firing_db"]:.1f} | {r["cases_with_contact"]} of {r["cases"]} | '
            f'{r["contact_ms_total"]:.1f} | {worst} |'
        )
    return '\n'.join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench pullin`` (its options) with the top parser's ``subparsers``."""
    pi = subparsers.add_parser(
        'pullin', help='runner on the poles? flux vs shaped (sensing, fixed limit)'
    )
    pi.add_argument(
        '--margins',
        nargs='+',
        default=None,
        metavar='PEAK/LAST',
        help='instead: sweep the sensing stiffness margins (deviation_margin/'
        'deviation_fast_margin pairs, e.g. 0.3/0.5 0.8/1.2)',
    )
    add_out(pi)
    pi.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench pullin`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    try:
        pairs = [parse_margins(m) for m in args.margins or ()]
    except ValueError as exc:
        error(str(exc), prog='acm-bench pullin')
        return 2
    t0 = time.monotonic()
    if pairs:
        print(
            f'acm-bench pullin: shaped drive, {len(pairs)} margin pairs, one line each',
            flush=True,
        )
        res, table, path = (
            bench_margins(pairs, log=progress),
            margins_table,
            out / 'pullin_margins.json',
        )
    else:
        print(
            'acm-bench pullin: flux (default), shaped with runner sensing, shaped with '
            'the fixed limit; one line per case as it finishes',
            flush=True,
        )
        res, table, path = bench_pullin(log=progress), pullin_table, out / 'pullin.json'
    path.write_text(json.dumps(res, indent=2))
    record_commit(out, path.name)
    print()
    print(table(res))
    print(f'\n({time.monotonic() - t0:.0f} s)')
    print(f'wrote {path}')
    return 0
