"""``acm-bench orders``: the firing and the 4th order together at idle, over a minute.

The batch loop (:func:`acm_tools.loop.run_loop`: the graph's cores and its one-block
latency) at idle in D for ``ENABLE_S + on_s`` (63 s by default), the ACM on from 3 s,
once per variant (:data:`VARIANTS`) and once with the ACM off. The engine does not feel
the mount, so the off run's chassis force is what each variant's run would have had
without the ACM, sample for sample: every figure compares the same window of the two
runs, and what differs is the ACM's doing alone.

* ``flux 2``: the default controller and estimator (the firing order), the shipped map;
* ``flux 2+4``: estimator and controller with ``orders: [2.0, 4.0]`` and a map of both
  orders, measured as ``acm-gain-map prebuilt --orders 2 4`` measures it (the load cell,
  another car: seed 7) on the idle region (650-850 rev/min x load 0.1-0.4);
* ``fxlms 2+4``: the FxLMS peer with both orders and its load cell.

Per 1 s frame after the first second on: the reduction of the 2nd and 4th orders (each
demodulated against the true crank angle) and of the RMS against the same frame of the
off run, their median and worst frame; over the whole on-window the 1/3-octave bands
(Welch, 2.5 s Hann segments) against the off run's, the largest rise of a band above
0.03 N RMS with the ACM on; the actuator's peak force and the steps with the runner on
a pole face. Results in ``orders.json``; ``acm-bench summary`` judges the goal (each of
the two orders down >= 30 dB in the median frame, flux drive).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from multiprocessing import get_context

from acm_tools.bench.common import add_out, error, out_folder, progress

__all__ = [
    'ENABLE_S',
    'GOAL_DB',
    'VARIANTS',
    'add_parser',
    'bench_orders',
    'orders_table',
    'run',
]

VARIANTS = {
    'flux 2': {'mode': 'flux', 'orders': (2.0,), 'map': 'shipped'},
    'flux 2+4': {'mode': 'flux', 'orders': (2.0, 4.0), 'map': 'both'},
    'fxlms 2+4': {'mode': 'fxlms', 'orders': (2.0, 4.0), 'map': 'shipped'},
}
"""Name -> drive (``mode``), the orders of its estimator and controller, its map."""

ENABLE_S = 3.0
"""ACM on at this time of each run [s]."""
SETTLE_S = 1.0
"""First second on not judged [s]."""
FRAME_S = 1.0
"""Frame length [s]."""
GOAL_DB = 30.0
"""Goal of each cancelled order, median frame [dB] (the project's 30 dB, multi-order)."""
BAND_FLOOR_N = 0.03
"""Bands judged: ACM-on level above this [N RMS] (as acm-report's)."""
WELCH_S = 2.5
_REPORTED = (2.0, 4.0)


def _one(job):
    """One run: per-frame order levels and RMS, the Welch PSD, the actuator's peak."""
    name, on_s = job
    from dataclasses import replace

    import numpy as np
    from scipy.signal import welch

    from acm_controller.core.controller import ControllerSettings
    from acm_controller.core.fxlms import FxlmsSettings
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.core.settings import EstimatorSettings
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.gain_map_tool import idle_region_map
    from acm_tools.loop import learn_tooth_table, order_levels, run_loop

    t0 = time.monotonic()
    v = VARIANTS.get(name, {'mode': 'off', 'orders': (2.0,), 'map': 'shipped'})
    orders = tuple(v['orders'])
    eng = EngineSettings()
    res = run_loop(
        engine=eng,
        mode=v['mode'],
        enable_at_s=ENABLE_S if v['mode'] != 'off' else 0.0,
        duration_s=ENABLE_S + on_s,
        gain_map=(
            idle_region_map(orders=_REPORTED, origin='acm-bench orders')
            if v['map'] == 'both'
            else load_gain_map(default_gain_map_file())
        ),
        tooth_table=learn_tooth_table(eng),
        # (the map's orders: the peer does not read the estimate)
        estimator=replace(EstimatorSettings(), orders=orders if v['map'] == 'both' else (2.0,)),
        controller=replace(ControllerSettings(), orders=orders),
        fxlms=replace(FxlmsSettings(), orders=orders),
    )
    sel = res.t_s >= ENABLE_S + SETTLE_S
    levels = {
        str(k): order_levels(res, sel, order=k, frame_s=FRAME_S)[0].tolist() for k in _REPORTED
    }
    rate = 1.0 / (res.t_s[1] - res.t_s[0])
    n = round(FRAME_S * rate)
    x = res.force_n[sel]
    rms = [float(np.std(x[k : k + n])) for k in range(0, len(x) - n + 1, n)]
    f, p = welch(x - x.mean(), fs=rate, nperseg=round(WELCH_S * rate))
    keep = f <= 2500.0
    return (
        name,
        {
            'orders': list(orders),
            'mode': v['mode'],
            'levels_n': levels,
            'rms_n': rms,
            'frame_start_s': ENABLE_S + SETTLE_S,
            'psd_f_hz': f[keep].tolist(),
            'psd_n2_per_hz': p[keep].tolist(),
            'actuator_peak_n': float(np.max(np.abs(res.actuator_force_n[sel]), initial=0.0)),
            'end_stop_steps': int(res.end_stop_steps),
            'wall_s': time.monotonic() - t0,
        },
    )


def _frames(off: list, on: list, start_s: float) -> dict:
    """Median and worst (smallest) reduction of ``on`` against ``off`` per frame [dB]."""
    import numpy as np

    red = 20.0 * np.log10(np.asarray(off) / np.asarray(on))
    worst = int(np.argmin(red))
    return {
        'median_db': float(np.median(red)),
        'worst_db': float(red[worst]),
        'worst_t_s': start_s + (worst + 0.5) * FRAME_S,
        'frames': int(red.size),
    }


def _bands(off: dict, on: dict) -> list[dict]:
    import numpy as np

    from acm_tools.report.bands import band_rms, third_octave_edges_hz
    from acm_tools.report.model import THIRD_OCTAVE_CENTRES_HZ

    f = np.asarray(on['psd_f_hz'])
    rows = []
    for fc in THIRD_OCTAVE_CENTRES_HZ:
        lo, hi = third_octave_edges_hz(fc)
        a = band_rms(f, np.asarray(off['psd_n2_per_hz']), lo, hi)
        b = band_rms(f, np.asarray(on['psd_n2_per_hz']), lo, hi)
        rows.append(
            {
                'centre_hz': fc,
                'off_n_rms': a,
                'on_n_rms': b,
                'change_db': 20.0 * math.log10(max(b, 1e-9) / max(a, 1e-9)),
            }
        )
    return rows


def bench_orders(*, on_s: float = 60.0, log=print) -> dict:
    """Every variant against the ACM-off run; see the module docstring for the figures."""
    from acm_tools.gain_map_tool import IDLE_LOAD_GRID, IDLE_RPM_GRID

    names = ['off', *VARIANTS]
    raw: dict[str, dict] = {}
    with get_context('fork').Pool(2) as pool:
        for name, r in pool.imap_unordered(_one, [(n, on_s) for n in names]):
            raw[name] = r
            log(f'  {name:10s} run done ({r["wall_s"]:.0f} s)')
    off = raw.pop('off')
    out: dict = {
        'settings': {
            'scenario': 'idle D 750 rpm',
            'enable_at_s': ENABLE_S,
            'duration_s': ENABLE_S + on_s,
            'settle_s': SETTLE_S,
            'frame_s': FRAME_S,
            'goal_db': GOAL_DB,
            'map_of_both_orders': {
                'rpm': list(IDLE_RPM_GRID),
                'load': list(IDLE_LOAD_GRID),
                'seed': 7,
            },
        },
        'off': {
            'order_n_median': {
                k: float(sorted(v)[len(v) // 2]) for k, v in off['levels_n'].items()
            },
            'rms_n_median': float(sorted(off['rms_n'])[len(off['rms_n']) // 2]),
        },
        'variants': {},
    }
    for name in VARIANTS:
        r = raw[name]
        bands = _bands(off, r)
        judged = [b for b in bands if b['on_n_rms'] > BAND_FLOOR_N]
        top = max(judged, key=lambda b: b['change_db'], default=None)
        out['variants'][name] = {
            'mode': r['mode'],
            'orders': r['orders'],
            **{
                f'order_{k}': _frames(off['levels_n'][k], r['levels_n'][k], r['frame_start_s'])
                for k in off['levels_n']
            },
            'rms': _frames(off['rms_n'], r['rms_n'], r['frame_start_s']),
            'bands': bands,
            'largest_band_rise': top,
            'actuator_peak_n': r['actuator_peak_n'],
            'end_stop_steps': r['end_stop_steps'],
        }
    return out


def _cell(f: dict) -> str:
    return f'{f["median_db"]:.1f} / {f["worst_db"]:.1f} dB'


def orders_table(res: dict) -> str:
    """Markdown table of :func:`bench_orders`."""
    lines = [
        '| variant | order 2: median / worst 1 s frame | order 4 | RMS | largest rise of a '
        f'band above {BAND_FLOOR_N:g} N | actuator peak | runner on a pole |',
        '|---|---|---|---|---|---|---|',
    ]
    for name, r in res['variants'].items():
        top = r['largest_band_rise']
        band = (
            f'{top["change_db"]:+.1f} dB at {top["centre_hz"]:g} Hz ({top["on_n_rms"]:.2f} N)'
            if top
            else '-'
        )
        lines.append(
            f'| {name} | {_cell(r["order_2.0"])} | {_cell(r["order_4.0"])} | '
            f'{_cell(r["rms"])} | {band} | {r["actuator_peak_n"]:.0f} N | '
            f'{r["end_stop_steps"]} steps |'
        )
    return '\n'.join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench orders`` (its options) with the top parser's ``subparsers``."""
    po = subparsers.add_parser(
        'orders', help='the firing and the 4th order together at idle, over a minute'
    )
    po.add_argument(
        '--on',
        type=float,
        default=60.0,
        metavar='S',
        help='seconds with the ACM on per run (default 60; at least 3)',
    )
    add_out(po)
    po.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench orders`` with the parsed ``args``; the exit code."""
    if not (math.isfinite(args.on) and 3.0 <= args.on <= 3600.0):
        error(f'--on {args.on:g}: must be 3 to 3600 s', prog='acm-bench orders')
        return 2
    out = out_folder(args)
    t0 = time.monotonic()
    print(
        f'acm-bench orders: idle D, {len(VARIANTS)} variants and the ACM off, '
        f'{ENABLE_S + args.on:g} s each on 2 processes; a line per run as it finishes',
        flush=True,
    )
    res = bench_orders(on_s=args.on, log=progress)
    path = out / 'orders.json'
    path.write_text(json.dumps(res, indent=2))
    print()
    print(orders_table(res))
    print(f'\n({time.monotonic() - t0:.0f} s)')
    print(f'wrote {path}')
    return 0
