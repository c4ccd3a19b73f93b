"""``acm-bench hardware``: what survives a population of real units, side by side.

A seeded population of hardware units (:func:`acm_plant_sim.core.hardware.draw_unit`:
coil, amplifier, current sensor, rubber and fluid, each drawn from its documented
tolerance, docs/hardware.md) at three ambient temperatures, each run at a steady idle in
D (750 rev/min) in the batch loop (:func:`acm_tools.loop.run_loop`) with every effect on,
for the flux drive, the paper's shaped current drive and the FxLMS peer with its load
cell. The controllers know only the nominal datasheet and what they sense or adapt
themselves: the plant's unit never reaches them (``LoopResult.parts``, tested). As a
production unit would, each sensorless drive has the unit's end-of-line record, measured
once on the simulated rig at 23 degC (:mod:`acm_tools.eol`), and the ambient as the
ECU's temperature input (``--no-eol``: the nominal model alone).

Per run, against its own passive start (:func:`acm_tools.bench.control.idle_frames`):
the median and worst 1 s frame of the firing-order reduction, a collapse (any frame below
:data:`COLLAPSE_DB`), the mean copper loss, the peak copper temperature and the supply
headroom (the lowest bus voltage at the bridge less the highest coil voltage commanded
in the same block). Per drive and temperature, over the units: the median, the 10th
percentile and the worst unit of the median frame, the collapses, the loss and the
temperature. ``--effects`` instead runs one unit with each effect alone
(:func:`acm_tools.bench.hardware.effect_costs`): docs/hardware.md's tables of each
effect's own cost, with the end-of-line record of the unit that effect alone makes (as the
population runs) or, ``--no-eol``, on the nominal model.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor

from acm_tools.bench.common import add_out, error, out_folder, progress, record_commit

__all__ = [
    'COLLAPSE_DB',
    'DRIVES',
    'TEMPERATURES_C',
    'add_parser',
    'bench_population',
    'effect_costs',
    'effect_values',
    'effects_stem',
    'effects_table',
    'population_table',
    'production_inputs',
    'run',
    'run_unit',
    'summarise',
]

COLLAPSE_DB = 10.0
"""A 1 s frame whose firing-order reduction is below this is a collapse [dB]."""

DRIVES = ('flux', 'shaped', 'fxlms')
"""The drives compared: the default flux drive, the paper's shaped current drive (both
sensorless) and the FxLMS peer with the load cell they do without."""

TEMPERATURES_C = (-20.0, 23.0, 80.0)
"""Ambient temperatures of the population [degC]: a cold start, the lab, a hot engine bay."""

RIG_TEMPERATURE_C = 23.0
"""The end-of-line rig's temperature [degC]."""


def run_unit(
    seed: int,
    ambient_c: float,
    mode: str,
    *,
    on_s: float,
    enable_at_s: float = 3.0,
    settle_s: float = 1.0,
    frame_s: float = 1.0,
    eol: bool = True,
    supply_voltage_v: float = 13.5,
    runner_sensing: bool = True,
    sensed_runner_orders: tuple[float, ...] | None = None,
    runner_monitor: bool = False,
) -> dict:
    """One unit at one temperature with one drive: the row of :func:`bench_population`.

    With ``eol`` a sensorless drive runs as a production unit would: with the unit's
    end-of-line record, measured once on the rig at :data:`RIG_TEMPERATURE_C`
    (:func:`acm_tools.eol.calibrate_unit`), and the ambient as the ECU's temperature
    input; the FxLMS peer has its load cell instead and takes neither. The unit's
    amplifier, on the rig as in the car, runs on ``supply_voltage_v``, which its controller
    knows. ``runner_sensing`` False: the sensorless drive's runner sensing off in the car;
    ``sensed_runner_orders``: the orders its sensing learns the runner at (None: the
    controller's default); ``runner_monitor``: its sensing only monitors
    (``sensed_runner_use: monitor``).
    """
    import numpy as np

    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_plant_sim.core.hardware import draw_unit
    from acm_tools.bench.control import idle_frames
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    unit = draw_unit(seed, ambient_c=ambient_c)
    t0 = time.process_time()
    calibration, temperature = (
        production_inputs(
            draw_unit(seed, ambient_c=RIG_TEMPERATURE_C), ambient_c, mode, supply_voltage_v
        )
        if eol
        else (None, None)
    )
    res = run_loop(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
        mode=mode,
        enable_at_s=enable_at_s,
        duration_s=enable_at_s + on_s,
        unit=unit,
        calibration=calibration,
        temperature=temperature,
        supply_voltage_v=supply_voltage_v,
        controller=car_controller(runner_sensing, sensed_runner_orders, monitor=runner_monitor),
    )
    r = idle_frames(res, enable_at_s=enable_at_s, settle_s=settle_s, frame_s=frame_s)
    per = np.asarray(r['firing_db_frames'], dtype=float)
    block_s = (enable_at_s + on_s) / len(res.copper_loss_w)
    on = slice(round((enable_at_s + settle_s) / block_s), None)
    hot = res.copper_c[np.isfinite(res.copper_c)]
    headroom = res.bus_min_v[on] - res.voltage_peak_v[on]
    return {
        'seed': seed,
        'label': unit.label,
        'ambient_c': ambient_c,
        'mode': mode,
        'eol': calibration is not None,
        'firing_db_median': r['firing_db_median'],
        'firing_db_worst': r['firing_db_worst'],
        'worst_frame_s': r['worst_frame_s'],
        'rms_db_median': r['rms_db_median'],
        'collapsed_frames': int(np.count_nonzero(per < COLLAPSE_DB)),
        'frames': int(per.size),
        'copper_loss_w': float(np.mean(res.copper_loss_w[on])),
        'copper_c_max': float(np.max(hot)) if hot.size else math.nan,
        'headroom_v_min': float(np.min(headroom)),
        'end_stop_steps': int(res.end_stop_steps),
        'cpu_s': time.process_time() - t0,
    }


def car_controller(
    runner_sensing: bool = True,
    sensed_runner_orders: tuple[float, ...] | None = None,
    *,
    monitor: bool = False,
):
    """The sensorless controller's settings in the car (None: its defaults).

    >>> car_controller() is None
    True
    >>> car_controller(sensed_runner_orders=(0.0,)).sensed_runner_orders
    (0.0,)
    >>> car_controller(monitor=True).sensed_runner_use
    'monitor'
    """
    from acm_controller.core.controller_settings import ControllerSettings

    overrides: dict = {}
    if not runner_sensing:
        overrides['runner_sensing'] = False
    if sensed_runner_orders is not None:  # (the flux drive's and the current drives')
        k = tuple(float(k) for k in sensed_runner_orders)
        overrides['sensed_runner_orders'] = overrides['flux_sensed_runner_orders'] = k
    if monitor:
        overrides['sensed_runner_use'] = 'monitor'
    return ControllerSettings(**overrides) if overrides else None


def orders_suffix(sensed_runner_orders: tuple[float, ...] | None) -> str:
    """The file-name suffix of a population whose sensing learns other orders.

    >>> orders_suffix(None), orders_suffix(()), orders_suffix((0.0, 0.5, 4.0))
    ('', '_orders_none', '_orders_0_0.5_4')
    """
    if sensed_runner_orders is None:
        return ''
    return '_orders_' + ('_'.join(f'{k:g}' for k in sensed_runner_orders) or 'none')


def production_inputs(rig_unit, ambient_c: float, mode: str, supply_voltage_v: float) -> tuple:
    """What a production unit's sensorless controller has beyond the datasheet.

    ``(calibration, temperature)``: the end-of-line record of ``rig_unit`` (the unit as it
    is on the rig, at :data:`RIG_TEMPERATURE_C`, :func:`acm_tools.eol.calibrate_unit`) and
    the ambient as the ECU's temperature input; ``(None, None)`` for the FxLMS peer, which
    has its load cell instead.
    """
    if mode == 'fxlms':
        return None, None
    from acm_controller.core.controller_settings import ControllerSettings
    from acm_tools.eol import calibrate_unit

    calibration = calibrate_unit(
        rig_unit,
        rig_temperature_c=RIG_TEMPERATURE_C,
        controller=ControllerSettings(mode=mode, supply_voltage_v=supply_voltage_v),
    )
    return calibration, (ambient_c, 'ECU ambient')


def _job(args: tuple) -> dict:
    seed, ambient_c, mode, kw = args
    return run_unit(seed, ambient_c, mode, **kw)


def bench_population(
    *,
    units: int = 30,
    temperatures=TEMPERATURES_C,
    drives=DRIVES,
    on_s: float = 60.0,
    workers: int = 0,
    first_seed: int = 0,
    eol: bool = True,
    supply_voltage_v: float = 13.5,
    runner_sensing: bool = True,
    sensed_runner_orders: tuple[float, ...] | None = None,
    runner_monitor: bool = False,
    log=print,
) -> dict:
    """Every unit of the population at every temperature with every drive.

    ``workers`` processes run the units side by side (0: one per core). Logs one line
    per run as it finishes; returns ``{'rows': [...], 'summary': [...], ...}``.
    """
    jobs = [
        (
            seed,
            float(t),
            mode,
            {
                'on_s': on_s,
                'eol': eol,
                'supply_voltage_v': supply_voltage_v,
                'runner_sensing': runner_sensing,
                'sensed_runner_orders': sensed_runner_orders,
                'runner_monitor': runner_monitor,
            },
        )
        for t in temperatures
        for mode in drives
        for seed in range(first_seed, first_seed + units)
    ]
    n = workers or os.cpu_count() or 1
    rows: list[dict] = []
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=n) as pool:
        for k, row in enumerate(pool.map(_job, jobs), 1):
            rows.append(row)
            log(
                f'  [{k}/{len(jobs)}] {row["mode"]:6s} {row["ambient_c"]:5.0f} degC '
                f'{row["label"]}: median {row["firing_db_median"]:5.1f} / worst '
                f'{row["firing_db_worst"]:5.1f} dB, {row["collapsed_frames"]} collapsed '
                f'frames, {row["copper_loss_w"]:4.1f} W, copper <= {row["copper_c_max"]:5.1f} '
                f'degC, headroom {row["headroom_v_min"]:5.2f} V '
                f'({time.monotonic() - t0:.0f} s)'
            )
    return {
        'units': units,
        'first_seed': first_seed,
        'temperatures_c': [float(t) for t in temperatures],
        'drives': list(drives),
        'on_s': on_s,
        'eol': eol,
        'supply_voltage_v': supply_voltage_v,
        'runner_sensing': runner_sensing,
        'sensed_runner_orders': (
            None if sensed_runner_orders is None else list(sensed_runner_orders)
        ),
        'runner_monitor': runner_monitor,
        'rig_temperature_c': RIG_TEMPERATURE_C,
        'collapse_db': COLLAPSE_DB,
        'rows': rows,
        'summary': summarise(rows),
    }


def summarise(rows: list[dict]) -> list[dict]:
    """Per drive and temperature: the population's figures (see the module notes)."""
    import numpy as np

    out = []
    keys = sorted({(r['mode'], r['ambient_c']) for r in rows}, key=lambda k: (k[0], k[1]))
    for mode, t in sorted(keys, key=lambda k: (DRIVES.index(k[0]) if k[0] in DRIVES else 9, k[1])):
        sel = [r for r in rows if r['mode'] == mode and r['ambient_c'] == t]
        med = np.array([r['firing_db_median'] for r in sel])
        worst_frame = np.array([r['firing_db_worst'] for r in sel])
        hot = [r['copper_c_max'] for r in sel if math.isfinite(r['copper_c_max'])]
        out.append(
            {
                'mode': mode,
                'ambient_c': t,
                'units': len(sel),
                'median_db': float(np.median(med)),
                'p10_db': float(np.percentile(med, 10)),
                'worst_unit_db': float(np.min(med)),
                'worst_unit': sel[int(np.argmin(med))]['label'],
                'worst_frame_db': float(np.min(worst_frame)),
                'units_collapsed': sum(1 for r in sel if r['collapsed_frames']),
                'copper_loss_w_median': float(np.median([r['copper_loss_w'] for r in sel])),
                'copper_c_max': float(max(hot)) if hot else math.nan,
                'headroom_v_min': float(min(r['headroom_v_min'] for r in sel)),
            }
        )
    return out


def population_table(res: dict) -> str:
    """Markdown: the summary per drive and temperature."""
    md = [
        f'{res["units"]} units (seeds {res["first_seed"]}..{res["first_seed"] + res["units"] - 1})'
        f' at idle in D, every effect on, {res["on_s"]:g} s with the ACM on each, on '
        f'{res.get("supply_voltage_v", 13.5):g} V'
        + (
            '; the sensorless drives with their end-of-line record (rig at '
            f'{res.get("rig_temperature_c", 23.0):g} degC) and the ambient as ECU input; '
            if res.get('eol')
            else '; the nominal model alone (no end-of-line record); '
        )
        + ('runner sensing off in the car; ' if res.get('runner_sensing') is False else '')
        + _orders_text(res.get('sensed_runner_orders'))
        + (
            'the runner sensing only monitoring (its pole-contact alarm); '
            if res.get('runner_monitor')
            else ''
        )
        + "firing-order reduction per 1 s frame against the unit's own passive start. "
        "Median / 10th percentile / worst unit: of the units' median frames; worst frame: "
        f'of all frames; collapsed: units with a frame below {res["collapse_db"]:g} dB.',
        '',
        '| drive | ambient | median | 10th pct | worst unit | worst frame | collapsed '
        '| copper loss | peak copper | supply headroom |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for s in res['summary']:
        md.append(
            f'| {s["mode"]} | {s["ambient_c"]:g} degC | {s["median_db"]:.1f} dB '
            f'| {s["p10_db"]:.1f} dB | {s["worst_unit_db"]:.1f} dB ({s["worst_unit"]}) '
            f'| {s["worst_frame_db"]:.1f} dB | {s["units_collapsed"]}/{s["units"]} '
            f'| {s["copper_loss_w_median"]:.1f} W | {s["copper_c_max"]:.0f} degC '
            f'| {s["headroom_v_min"]:.2f} V |'
        )
    return '\n'.join(md) + '\n'


def _orders_text(orders) -> str:
    if orders is None:
        return ''
    if not orders:
        return 'the runner sensing learning at no order; '
    return f'the runner sensing learning at orders {", ".join(f"{k:g}" for k in orders)}; '


def effects_table(rows: list[dict], *, leave_one_out: bool = False) -> str:
    """Markdown: each effect's own cost (:func:`acm_tools.bench.hardware.effect_costs`), or
    with ``leave_one_out`` what making each one ideal alone gains."""
    what = 'gain without it' if leave_one_out else 'cost'
    md = [
        f'| effect | its values in the unit | median | worst frame | {what} | copper loss '
        '| bus min |',
        '|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        values = ', '.join(f'{k} {_fmt(v)}' for k, v in r['values'].items()) or '-'
        md.append(
            f'| {r["effect"]} | {values} | {r["firing_db_median"]:.1f} dB '
            f'| {r["firing_db_worst"]:.1f} dB | {r["cost_db"]:.1f} dB '
            f'| {r["copper_loss_w"]:.1f} W | {r["bus_min_v"]:.2f} V |'
        )
    return '\n'.join(md) + '\n'


def _fmt(v) -> str:
    if isinstance(v, (tuple, list)):
        return '(' + ', '.join(_fmt(x) for x in v) + ')'
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench hardware`` (its options) with the top parser's ``subparsers``."""
    p = subparsers.add_parser(
        'hardware', help='a population of real units at three temperatures, three drives'
    )
    p.add_argument('--units', type=int, default=30, help='units of the population (default 30)')
    p.add_argument('--first-seed', type=int, default=0, help='seed of the first unit')
    p.add_argument(
        '--on-s', type=float, default=60.0, help='time with the ACM on per run [s] (default 60)'
    )
    p.add_argument(
        '--temperatures',
        type=float,
        nargs='+',
        default=list(TEMPERATURES_C),
        help='ambient temperatures [degC] (default -20 23 80)',
    )
    p.add_argument(
        '--drives', nargs='+', default=list(DRIVES), choices=DRIVES, help='drives to compare'
    )
    p.add_argument('--workers', type=int, default=0, help='processes side by side (0: per core)')
    p.add_argument(
        '--no-eol',
        action='store_true',
        help='the sensorless drives without their end-of-line record and temperature input '
        '(the nominal model alone)',
    )
    p.add_argument(
        '--supply-v',
        type=float,
        default=13.5,
        help="the amplifiers' supply on the rig and in the car [V] (default 13.5); "
        'another one writes hardware_<V>v.json and .md',
    )
    p.add_argument(
        '--no-runner-sensing',
        action='store_true',
        help='the sensorless drives with their runner sensing off in the car (the '
        "end-of-line rig measures without it anyway; with --effects: the sensing's share of "
        'each cost); writes hardware[_<V>v]_unsensed.json and .md',
    )
    p.add_argument(
        '--sensed-runner-orders',
        type=float,
        nargs='*',
        default=None,
        metavar='K',
        help='the engine orders the sensorless drives learn the runner at (none given: no '
        "learning; default the controller's: flux_sensed_runner_orders and "
        'sensed_runner_orders); writes '
        'hardware..._orders_<K_K...>.json and .md',
    )
    p.add_argument(
        '--runner-monitor',
        action='store_true',
        help="the sensorless drives' runner sensing only monitoring (sensed_runner_use: "
        'monitor: its pole-contact alarm, nothing else for the plan); writes '
        'hardware..._monitor.json and .md',
    )
    p.add_argument(
        '--effects',
        action='store_true',
        help="instead: each effect's own cost on one unit (--first-seed, first temperature, "
        'first drive), as the population runs it (end-of-line record unless --no-eol, '
        '--supply-v)',
    )
    p.add_argument(
        '--leave-one-out',
        action='store_true',
        help='with --effects: every effect but one instead of each alone, and what making '
        'each ideal gains; writes hardware_effects_..._loo.json and .md',
    )
    add_out(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench hardware`` with the parsed ``args``; the exit code."""
    if not 1 <= args.units <= 10_000:
        error(f'--units {args.units}: expected 1 to 10000')
        return 2
    if not (math.isfinite(args.on_s) and 3.0 <= args.on_s <= 3600.0):
        error(f'--on-s {args.on_s}: expected 3 to 3600 s (the frames need 2 s after the settling)')
        return 2
    if any(not (math.isfinite(t) and -40.0 <= t <= 125.0) for t in args.temperatures):
        error(f'--temperatures {args.temperatures}: expected -40 to 125 degC each')
        return 2
    if not 0 <= args.workers <= 64:
        error(f'--workers {args.workers}: expected 0 to 64')
        return 2
    if not (math.isfinite(args.supply_v) and 6.0 <= args.supply_v <= 60.0):
        error(f'--supply-v {args.supply_v}: expected 6 to 60 V')
        return 2
    if args.leave_one_out and not args.effects:
        error('--leave-one-out: only with --effects')
        return 2
    orders = args.sensed_runner_orders
    if orders is not None:
        if args.effects:
            error('--sensed-runner-orders: not with --effects')
            return 2
        if any(
            not (math.isfinite(k) and 0.0 <= k <= 20.0 and k * 4 == round(k * 4)) for k in orders
        ):
            error(f'--sensed-runner-orders {orders}: expected multiples of 0.25 from 0 to 20')
            return 2
        orders = tuple(orders)
    if args.runner_monitor and (args.effects or args.no_runner_sensing):
        error('--runner-monitor: not with --effects or --no-runner-sensing')
        return 2
    out = out_folder(args)
    if args.effects:
        t = args.temperatures[0]
        progress(
            f'hardware --effects: unit {args.first_seed} at {t:g} degC, {args.drives[0]} '
            f'drive, {"every effect but one" if args.leave_one_out else "each effect alone"}, '
            f'{args.on_s:g} s on each, '
            f'{"nominal model" if args.no_eol else "end-of-line record"}, {args.supply_v:g} V'
            + (', runner sensing off' if args.no_runner_sensing else '')
        )
        controller = None
        if args.no_runner_sensing:
            from acm_controller.core.controller_settings import ControllerSettings

            controller = ControllerSettings(runner_sensing=False)
        rows = effect_costs(
            args.on_s,
            seed=args.first_seed,
            ambient_c=t,
            mode=args.drives[0],
            controller=controller,
            eol=not args.no_eol,
            supply_voltage_v=args.supply_v,
            leave_one_out=args.leave_one_out,
            log=progress,
        )
        res = {
            'seed': args.first_seed,
            'ambient_c': t,
            'on_s': args.on_s,
            'eol': not args.no_eol,
            'runner_sensing': not args.no_runner_sensing,
            'supply_voltage_v': args.supply_v,
            'leave_one_out': args.leave_one_out,
            'rows': rows,
        }
        stem = effects_stem(t, eol=not args.no_eol, supply_voltage_v=args.supply_v)
        if args.no_runner_sensing:
            stem += '_unsensed'
        if args.leave_one_out:
            stem += '_loo'
        (out / f'{stem}.json').write_text(json.dumps(res, indent=2))
        record_commit(out, f'{stem}.json')
        table = effects_table(rows, leave_one_out=args.leave_one_out)
        (out / f'{stem}.md').write_text(table)
        print(table)
        print(f'wrote {out / (stem + ".json")} and {out / (stem + ".md")}')
        return 0
    runs = args.units * len(args.temperatures) * len(args.drives)
    progress(
        f'hardware: {args.units} units x {len(args.temperatures)} temperatures x '
        f'{len(args.drives)} drives = {runs} runs of {args.on_s:g} s with the ACM on, '
        f'{args.supply_v:g} V'
    )
    res = bench_population(
        units=args.units,
        temperatures=args.temperatures,
        drives=args.drives,
        on_s=args.on_s,
        workers=args.workers,
        first_seed=args.first_seed,
        eol=not args.no_eol,
        supply_voltage_v=args.supply_v,
        runner_sensing=not args.no_runner_sensing,
        sensed_runner_orders=orders,
        runner_monitor=args.runner_monitor,
        log=progress,
    )
    stem = 'hardware' if args.supply_v == 13.5 else f'hardware_{args.supply_v:g}v'
    if args.no_runner_sensing:
        stem += '_unsensed'
    stem += orders_suffix(orders)
    if args.runner_monitor:
        stem += '_monitor'
    (out / f'{stem}.json').write_text(json.dumps(res, indent=2))
    record_commit(out, f'{stem}.json')
    table = population_table(res)
    (out / f'{stem}.md').write_text(table)
    print(table)
    print(f'wrote {out / (stem + ".json")} and {out / (stem + ".md")}')
    return 0


def effects_stem(ambient_c: float, *, eol: bool, supply_voltage_v: float) -> str:
    """The file name (no suffix) of an effects table: ``hardware_effects_<T>c``, then
    ``_nominal`` without the end-of-line record and ``_<V>v`` off 13.5 V.

    >>> effects_stem(-20.0, eol=False, supply_voltage_v=24.0)
    'hardware_effects_-20c_nominal_24v'
    """
    stem = f'hardware_effects_{ambient_c:g}c'
    if not eol:
        stem += '_nominal'
    if supply_voltage_v != 13.5:
        stem += f'_{supply_voltage_v:g}v'
    return stem


def effect_values(unit, effect: str) -> dict:
    """The fields (``part.field``: value) ``effect`` sets in ``unit``."""
    from acm_plant_sim.core.hardware import EFFECTS

    out = {}
    for path in EFFECTS[effect]:
        part, name = path.split('.')
        out[path] = getattr(getattr(unit, part), name)
    return out


def effect_costs(
    seconds: float = 10.0,
    *,
    seed: int = 0,
    ambient_c: float = 23.0,
    mode: str = 'flux',
    controller=None,
    effects=None,
    enable_at_s: float = 3.0,
    settle_s: float = 1.0,
    frame_s: float = 1.0,
    eol: bool = False,
    supply_voltage_v: float = 13.5,
    leave_one_out: bool = False,
    log=print,
) -> list[dict]:
    """The idle reduction of unit ``seed`` at ``ambient_c`` with each effect alone.

    With ``leave_one_out`` instead: with every effect but one (that one ideal), after the
    run with all of them; ``cost_db`` is then what making that effect ideal gains (this
    row's median less the ``'all'`` row's). Effects that cost little alone can cost much
    together (a warm coil and a bridge's drops that the supply no longer covers).

    Parameters
    ----------
    seconds : float
        How long the ACM is on [s] (from ``enable_at_s``; the frames start ``settle_s``
        after it).
    seed, ambient_c
        The unit (:func:`~acm_plant_sim.core.hardware.draw_unit`) and its ambient [degC].
    mode : str
        The drive (:func:`~acm_tools.loop.run_loop`'s ``mode``).
    controller : ControllerSettings, optional
        The controller's settings (its defaults if omitted; e.g. ``runner_sensing=False``
        to tell the sensing's share of a cost from the drive's).
    effects : iterable of str, optional
        The effects, one run each (default: every one of
        :data:`~acm_plant_sim.core.hardware.EFFECTS`).
    enable_at_s, settle_s, frame_s : float
        As :func:`acm_tools.bench.control.idle_frames` [s].
    eol : bool
        Each run as a production unit (:func:`production_inputs`): the sensorless drive
        with the end-of-line record of that run's unit (the same effects on, on the rig at
        :data:`RIG_TEMPERATURE_C`) and the ambient as its temperature input; False: the
        nominal model alone.
    supply_voltage_v : float
        The amplifier's supply, on the rig and in the car [V].
    leave_one_out : bool
        Every effect but one, each in turn (see above).
    log : callable
        Gets one line per run.

    Returns
    -------
    list of dict
        One row per run, ``'ideal'`` first and ``'all'`` last: ``effect``, ``values`` (the
        effect's fields in the unit), ``firing_db_median``, ``firing_db_worst``,
        ``worst_frame_s``, ``cost_db`` (the ideal row's median less this one's),
        ``copper_loss_w`` (mean over the frames), ``copper_c_max`` (NaN without the
        thermal effect), ``bus_min_v``, ``end_stop_steps``.
    """
    import numpy as np

    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_plant_sim.core.hardware import EFFECTS, draw_unit, ideal_unit
    from acm_tools.bench.control import idle_frames
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    kw = dict(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
        mode=mode,
        controller=controller,
        enable_at_s=enable_at_s,
        duration_s=enable_at_s + seconds,
        supply_voltage_v=supply_voltage_v,
    )
    unit = draw_unit(seed, ambient_c=ambient_c)
    rig = draw_unit(seed, ambient_c=RIG_TEMPERATURE_C)
    names = list(EFFECTS) if effects is None else list(effects)
    if leave_one_out:
        runs = [('all', unit, rig, {})]
        runs += [
            (name, unit.without({name}), rig.without({name}), effect_values(unit, name))
            for name in names
        ]
    else:
        runs = [('ideal', ideal_unit(), ideal_unit(), {})]
        runs += [
            (name, unit.only({name}), rig.only({name}), effect_values(unit, name))
            for name in names
        ]
        runs.append(('all', unit, rig, {}))
    sign = -1.0 if leave_one_out else 1.0
    rows: list[dict] = []
    for name, u, on_rig, values in runs:
        t0 = time.monotonic()
        calibration, temperature = (
            production_inputs(on_rig, ambient_c, mode, supply_voltage_v) if eol else (None, None)
        )
        res = run_loop(unit=u, calibration=calibration, temperature=temperature, **kw)
        r = idle_frames(res, enable_at_s=enable_at_s, settle_s=settle_s, frame_s=frame_s)
        block_s = kw['duration_s'] / len(res.copper_loss_w)
        on = slice(round((enable_at_s + settle_s) / block_s), None)
        hot = res.copper_c[np.isfinite(res.copper_c)]
        row = {
            'effect': name,
            'values': values,
            'eol': calibration is not None,
            'firing_db_median': r['firing_db_median'],
            'firing_db_worst': r['firing_db_worst'],
            'worst_frame_s': r['worst_frame_s'],
            'cost_db': sign * (rows[0]['firing_db_median'] - r['firing_db_median'])
            if rows
            else 0.0,
            'copper_loss_w': float(np.mean(res.copper_loss_w[on])),
            'copper_c_max': float(np.max(hot)) if hot.size else math.nan,
            'bus_min_v': float(np.min(res.bus_min_v)),
            'end_stop_steps': int(res.end_stop_steps),
        }
        rows.append(row)
        log(
            f'  {unit.label} {name:18s} order median {row["firing_db_median"]:5.1f} / worst '
            f'{row["firing_db_worst"]:5.1f} dB (cost {row["cost_db"]:5.1f} dB), copper '
            f'{row["copper_loss_w"]:4.1f} W, bus >= {row["bus_min_v"]:5.2f} V '
            f'({time.monotonic() - t0:.0f} s)'
        )
    return rows
