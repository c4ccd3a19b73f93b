"""``acm-bench core``: the controller's core per call, in the batch loop (no ROS).

The flux-drive controller (:class:`acm_controller.core.controller.Controller`) closes the
loop of :func:`acm_tools.loop.run_loop` at idle in D (the ACM on from 1 s), once on the
13.5 V supply and once on 12 V, where the drive plans beyond the supply. Each call of the
core's per-block entry points is timed on the wall clock (``time.perf_counter``):

* ``on_coil_sense``: the runner observer on one sense block;
* ``on_estimate``: an estimate taken in, the anti-vibration force (Eq. 24);
* ``command``: one command window, and inside it ``design``, the flux drive's design
  (:func:`acm_controller.core.flux_drive.design_flux_drive`), made when the request
  changed beyond what the last design covers.

Per entry: calls, median, 99th percentile and largest time of a call [us], and its mean
over all blocks [us a block]. The core is the controller's arithmetic only; what the node
adds (messages, the block protocol) is in ``acm-bench plant --full`` and ``acm-bench
profile``. Writes ``core.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator

from acm_tools.bench.common import add_out, duration_ok, machine_reference, out_folder, progress

__all__ = ['add_parser', 'bench_core', 'run', 'timed']

#: Supplies the loop runs on [V].
SUPPLIES_V = (13.5, 12.0)

#: The timed entry points: (name, module, class or None, attribute).
ENTRIES = (
    ('on_coil_sense', 'acm_controller.core.controller', 'Controller', 'on_coil_sense'),
    ('on_estimate', 'acm_controller.core.controller', 'Controller', 'on_estimate'),
    ('command', 'acm_controller.core.controller', 'Controller', 'command'),
    ('design', 'acm_controller.core.command_core', None, 'design_flux_drive'),
)


@contextlib.contextmanager
def timed(entries=ENTRIES) -> Iterator[dict[str, list[float]]]:
    """Time every call of ``entries`` while the block runs; yields name -> call times [s].

    Each ``(name, module, class or None, attribute)`` is replaced by a timing wrapper of
    itself and put back on leaving.
    """
    import functools
    import importlib

    times: dict[str, list[float]] = {name: [] for name, *_ in entries}
    restore = []
    for name, module, owner, attr in entries:
        mod = importlib.import_module(module)
        obj = getattr(mod, owner) if owner else mod
        original = getattr(obj, attr)
        calls = times[name]

        def wrapper(*a, _f=original, _calls=calls, **k):
            t0 = time.perf_counter()
            try:
                return _f(*a, **k)
            finally:
                _calls.append(time.perf_counter() - t0)

        setattr(obj, attr, functools.wraps(original)(wrapper))
        restore.append((obj, attr, original))
    try:
        yield times
    finally:
        for obj, attr, original in reversed(restore):
            setattr(obj, attr, original)


def _stats(calls: list[float], blocks: int) -> dict:
    import numpy as np

    us = np.array(calls) * 1e6
    if us.size == 0:
        return {'calls': 0}
    return {
        'calls': int(us.size),
        'median_us': round(float(np.median(us)), 1),
        'p99_us': round(float(np.percentile(us, 99)), 1),
        'max_us': round(float(us.max()), 1),
        'per_block_us': round(float(us.sum()) / max(blocks, 1), 1),
    }


def bench_core(*, duration_s: float) -> dict:
    """The core's call times at idle on each supply of :data:`SUPPLIES_V` (see the module)."""
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.loop import run_loop

    gain_map = load_gain_map(default_gain_map_file())
    runs = {}
    for supply in SUPPLIES_V:
        progress(f'core: idle in D, flux drive, {supply:g} V supply, {duration_s:g} s')
        with timed() as times:
            run_loop(
                engine=EngineSettings(),
                mode='flux',
                enable_at_s=1.0,
                duration_s=duration_s,
                gain_map=gain_map,
                supply_voltage_v=supply,
            )
        blocks = len(times['command'])
        runs[f'{supply:g} V'] = {
            'blocks': blocks,
            'calls': {name: _stats(calls, blocks) for name, calls in times.items()},
        }
    return {'duration_s': duration_s, 'runs': runs, 'machine_reference': machine_reference()}


def table(res: dict) -> str:
    """The Markdown table of :func:`bench_core`'s result."""
    lines = [
        '| supply | entry | calls | median [us] | p99 [us] | max [us] | per block [us] |',
        '|---|---|---|---|---|---|---|',
    ]
    for supply, r in res['runs'].items():
        for name, st in r['calls'].items():
            if not st['calls']:
                lines.append(f'| {supply} | {name} | 0 | - | - | - | - |')
                continue
            lines.append(
                f'| {supply} | {name} | {st["calls"]} | {st["median_us"]:.0f} | '
                f'{st["p99_us"]:.0f} | {st["max_us"]:.0f} | {st["per_block_us"]:.0f} |'
            )
    return '\n'.join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench core`` (its options) with the top parser's ``subparsers``."""
    p = subparsers.add_parser('core', help="the controller's core per call, in the batch loop")
    p.add_argument('--duration', type=float, default=10.0, help='sim time per supply [s]')
    add_out(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench core`` with the parsed ``args``; the exit code."""
    if not duration_ok(args.duration):
        return 2
    out = out_folder(args)
    res = bench_core(duration_s=args.duration)
    (out / 'core.json').write_text(json.dumps(res, indent=2))
    ref = res['machine_reference']
    print(
        table(res)
        + f'\n\nmachine reference: Python loop {ref["python_loop_s"]:.3f} s, plant core '
        f'{ref["plant_core_s"]:.3f} s\nresults in {out / "core.json"}'
    )
    return 0
