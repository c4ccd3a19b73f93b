"""``acm-gain-map``: build the estimator's gain map, pre-built or in situ, from records.

The gain map is the complex gain, per engine order, from the crank-speed
harmonic the estimator measures to the chassis-force harmonic the controller
must cancel, over a grid of speed and load (Eqs. 19-25). Two ways to build it:

* ``acm-gain-map prebuilt``: as production ACMs ship it, from lab records
  that also hold the load cell (``/lab/transmitted_force``);
* ``acm-gain-map insitu``: the paper's third contribution, without any lab
  sensor: the amplifier injects a small carrier, the runner displacement
  follows from the coils' inductance (Eq. 26) and the chassis force from the
  model (Eq. 27 and K_yx).

The records are bags (``--bags DIR ...``: one bag per grid node, or folders of
such bags, plus a coast-down bag for the wheel's tooth-pitch errors,
``--coast-down BAG`` or a ``coast_down/`` bag beside them), or, without
``--bags``, operating points run on the simulator's cores in this process
(fast, the same numbers the nodes would publish). ``acm-gain-map record-lab
OUT`` records such bags with the simulator's node graph. The simulated car is
``engine_sim``'s default 2.0 l engine, or the engine of an ``engine_sim`` parameter file
(``--engine-params FILE``): every engine needs its own map (``docs/engine_model.md``).
``acm-gain-map compare --maps A B`` reports how far one map is from another.

Examples::

    acm-gain-map record-lab out/lab --rpm-grid 700,750,800 --load-grid 0.2
    acm-gain-map prebuilt --bags out/lab --out out/map.yaml
    acm-gain-map insitu --out out/insitu.yaml          # simulated records
    acm-gain-map insitu --engine-params my_engine.yaml --out out/my_engine.yaml
    acm-gain-map compare --maps out/map.yaml out/insitu.yaml
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from acm_bag.errors import BagError
from acm_estimator.core.calibration import (
    OperatingPoint,
    force_phasor,
    gains_from_points,
    insitu_force_phasor,
    mean_speed_phasor,
    runner_displacement_from_sense,
)
from acm_estimator.core.errors import EstimatorError
from acm_estimator.core.estimator import Estimator
from acm_estimator.core.gain_map import load_gain_map, make_gain_map, save_gain_map
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothTable
from acm_model.errors import ModelError
from acm_model.params import (
    MountParams,
    load_actuator_params,
    load_mount_params,
    load_yaml_section,
)
from acm_model.settings import settings_from_mapping
from acm_plant_sim.core.engine import EngineSettings
from acm_tools.calibration_records import (
    Block,
    bag_blocks,
    record_lab_bags,
    simulated_blocks,
    tooth_table_from_bag,
)

__all__ = [
    'IDLE_LOAD_GRID',
    'IDLE_RPM_GRID',
    'bag_points',
    'build_map',
    'engine_from_params_file',
    'estimator_settings_for',
    'find_bags',
    'idle_region_map',
    'main',
    'map_settings',
    'measure_point',
]

#: 50 rev/min steps below 1000 rev/min, where the gain bends most (roll mode near 10 Hz).
DEFAULT_RPM_GRID = ','.join(str(v) for v in [*range(600, 1000, 50), *range(1000, 3001, 100)])
DEFAULT_LOAD_GRID = '0.1,0.2,0.4,0.6,0.9'
#: How far a bag's measured mean may be from its grid node [rev/min], [1].
RPM_TOLERANCE = 25.0
LOAD_TOLERANCE = 0.025


def measure_point(
    blocks: Iterator[Block],
    *,
    settle_s: float,
    settings: EstimatorSettings | None = None,
    tooth_table: ToothTable | None = None,
    measure_s: float | None = None,
    source: str = 'the record',
) -> OperatingPoint:
    """Crank-speed and chassis-force harmonics of one steady record.

    The blocks from ``settle_s`` after the first block's start on are measured,
    for ``measure_s`` if given, else to the end of the record.

    The force (load cell, or in situ the runner displacement from the coil
    carrier turned into force through the model) is demodulated against the
    crank angle the estimator decodes from the same record's pulses, one
    block late so that the angle is interpolated between edges, never
    extrapolated.
    """
    s = settings or EstimatorSettings()
    est = Estimator(s, tooth_table=tooth_table)
    mount = load_mount_params()
    actuator = load_actuator_params()
    orders = tuple(float(k) for k in s.orders)
    t_all, y_all, th_all, amps, phases, loads, speeds = [], [], [], [], [], [], []
    prev: Block | None = None
    t0: int | None = None
    insitu = False
    for b in blocks:
        t0 = b.start_ns if t0 is None else t0
        res = est.process_block(b.cas_ns, b.cam_ns, b.start_ns, b.end_ns, load=b.load)
        age_s = (b.start_ns - t0) * 1e-9
        if measure_s is not None and age_s >= settle_s + measure_s:
            break
        measuring = age_s >= settle_s
        for r in res:
            if measuring and r.valid:
                amps.append(r.speed_amplitude_rad_s)
                phases.append(r.speed_phase_rad)
                speeds.append(r.speed_rad_s)
        if measuring and prev is not None:
            n = max(len(prev.force_n), len(prev.coil_v))
            t = prev.sample_start_ns + np.round(np.arange(n) * (1e9 / prev.rate_hz)).astype(
                np.int64
            )
            ang, _, known, _ = est.decoder.angle_speed_at(t)
            ok = np.asarray(known, dtype=bool)
            if len(prev.force_n):
                y = prev.force_n
            else:
                insitu = True
                y = runner_displacement_from_sense(
                    actuator,
                    voltage_v=prev.coil_v,
                    current_a=prev.coil_i,
                    rate_hz=prev.rate_hz,
                    carrier_hz=prev.carrier_hz,
                    coil=1,
                )
                ok &= np.isfinite(y)
            t_all.append(t[ok])
            y_all.append(np.asarray(y)[ok])
            th_all.append(np.asarray(ang)[ok])
            loads.append(b.load)
        prev = b
    if not amps or not t_all:
        raise EstimatorError(
            f'{source}: no valid estimate, or no force or coil samples, '
            f'{settle_s:g} s after its start'
        )
    t = np.concatenate(t_all)
    y = np.concatenate(y_all)
    th = np.concatenate(th_all)
    ph = force_phasor(t, y, th, orders)
    speed = float(np.mean(speeds))
    if insitu:
        ph = insitu_force_phasor(mount, ph, orders, speed)
    sp = mean_speed_phasor(np.asarray(amps), np.asarray(phases))
    return OperatingPoint(
        rpm=speed * 60 / (2 * math.pi),
        load=float(np.mean(loads)),
        orders=orders,
        speed_phasor=tuple(complex(v) for v in sp),
        force_phasor=tuple(complex(v) for v in ph),
    )


def engine_from_params_file(path: str | Path) -> EngineSettings:
    """The engine of an ``engine_sim`` parameter file (the ``--params-file`` YAML).

    The file's ``engine_sim`` (or ``/**``) section holds ``ros__parameters``; its
    engine settings are read and checked as engine_sim checks them, its time-source and
    mount-output settings are not needed here, and any other key is refused with one line
    naming it.
    """
    from acm_plant_sim.engine_node import MountOutputSettings, TimeSourceSettings

    try:
        node = load_yaml_section(path, 'engine_sim', error=EstimatorError)
    except EstimatorError as exc:
        if 'expected a top-level mapping' not in str(exc):
            raise  # the file itself: missing, unreadable, not YAML
        try:
            node = load_yaml_section(path, '/**', error=EstimatorError)
        except EstimatorError:
            raise EstimatorError(
                f'{path}: expected an engine_sim parameter file '
                "(a top-level 'engine_sim' or '/**' mapping with ros__parameters)"
            ) from None
    params = node.get('ros__parameters')
    if not isinstance(params, dict):
        raise EstimatorError(f'{path}: expected ros__parameters under engine_sim')
    node_only = (TimeSourceSettings, MountOutputSettings)
    not_engine = {f.name for c in node_only for f in dataclasses.fields(c)} | {'use_sim_time'}
    engine = {k: v for k, v in params.items() if k not in not_engine}
    return settings_from_mapping(EngineSettings, engine, origin=str(path))


def estimator_settings_for(
    engine: EngineSettings, base: EstimatorSettings | None = None
) -> EstimatorSettings:
    """``base`` (the defaults if omitted) with ``engine``'s crank-train geometry.

    The geometry is what the estimator's tooth learning needs of the engine
    (:mod:`acm_estimator.core.tooth_learning`); an installer sets it from the
    engine's data, as this does from the simulated engine's.
    """
    return replace(
        base or EstimatorSettings(),
        stroke_m=engine.stroke_m,
        conrod_m=engine.conrod_length_m,
        reciprocating_mass_kg=engine.reciprocating_mass_kg,
        crank_inertia_kg_m2=engine.crank_inertia_kg_m2,
    )


def map_settings(orders: Sequence[float] | None = None) -> EstimatorSettings:
    """The estimator's settings a map of ``orders`` [1] is measured with (checked).

    ``None``: the defaults (the firing order). The estimator that uses the map
    must report the same orders (its ``orders`` parameter).
    """
    s = EstimatorSettings()
    if orders is not None:
        s = replace(s, orders=tuple(float(k) for k in orders))
    s.validate()
    return s


def _log_point(log, rpm: float, load: float, pt: OperatingPoint) -> None:
    g = pt.gain[0]
    log(
        f'  {rpm:6.0f} rev/min  load {load:4.2f}:  |G| {abs(g):8.3f} N/(rad/s)  '
        f'arg {math.degrees(math.atan2(g.imag, g.real)):7.1f} deg  '
        f'(|F| {abs(pt.force_phasor[0]):6.2f} N, |S| {abs(pt.speed_phasor[0]):5.3f} rad/s)'
    )


def build_map(
    *,
    rpm_grid: Sequence[float],
    load_grid: Sequence[float],
    insitu: bool,
    seed: int,
    settle_s: float,
    measure_s: float,
    log=print,
    mount: MountParams | None = None,
    engine: EngineSettings | None = None,
    orders: Sequence[float] | None = None,
):
    """Measure every grid node on the simulator cores; return the points and the
    gains (orders, rpm, load).

    The calibration car is ``engine`` (engine_sim's defaults if omitted) with
    ``seed``. Its tooth-pitch errors are learned first in a coast-down, with the
    engine's own geometry (:func:`estimator_settings_for`), and removed, so the map
    does not carry that one wheel's errors. ``orders``: the engine orders of the
    map [1] (default the estimator's, the firing order).
    """
    from acm_tools.loop import learn_tooth_table

    car = replace(engine or EngineSettings(), seed=int(seed))
    table = learn_tooth_table(car, settings=estimator_settings_for(car))
    points = []
    for rpm in rpm_grid:
        for load in load_grid:
            blocks = simulated_blocks(
                rpm=rpm,
                load=load,
                duration_s=settle_s + measure_s,
                seed=seed,
                carrier_hz=2000.0 if insitu else 0.0,
                engine=car,
                mount=mount,
            )
            pt = measure_point(
                blocks, settings=map_settings(orders), settle_s=settle_s, tooth_table=table
            )
            # Index the point by its grid node (the measured mean wanders a few rev/min).
            points.append(replace(pt, rpm=float(rpm), load=float(load)))
            _log_point(log, rpm, load, pt)
    gains = gains_from_points(points, rpm_grid, load_grid)
    return points, gains


IDLE_RPM_GRID = (650.0, 700.0, 750.0, 800.0, 850.0)
IDLE_LOAD_GRID = (0.1, 0.2, 0.4)


def idle_region_map(
    *,
    mount: MountParams | None = None,
    orders: Sequence[float] | None = None,
    origin: str = '',
):
    """A pre-built map of the idle region only (:data:`IDLE_RPM_GRID` x :data:`IDLE_LOAD_GRID`).

    Measured as ``acm-gain-map prebuilt`` measures one (the load cell, the car of seed 7,
    1 s settling, 1.5 s measured per node) on ``mount`` (the shipped one if omitted), for
    ``orders`` (the firing order if omitted): the benchmarks' maps of a mismatched mount
    and of several orders. Returns a :class:`~acm_estimator.core.gain_map.GainMap`.
    """
    rg, lg = list(IDLE_RPM_GRID), list(IDLE_LOAD_GRID)
    _, g = build_map(
        rpm_grid=rg,
        load_grid=lg,
        insitu=False,
        seed=7,
        settle_s=1.0,
        measure_s=1.5,
        log=lambda *_: None,
        mount=mount,
        orders=orders,
    )
    return make_gain_map(map_settings(orders).orders, rg, lg, g, origin=origin)


def find_bags(paths: Sequence[Path | str]) -> tuple[list[Path], Path | None]:
    """The calibration bags under ``paths`` and the coast-down bag among them, if any.

    A path is a bag (a folder with ``metadata.yaml``) or a folder of bags; a
    bag named ``coast_down`` is the tooth-table record.

    Raises
    ------
    EstimatorError
        A path does not exist or holds no bag.
    """
    bags, coast = [], None
    for p in map(Path, paths):
        if not p.exists():
            raise EstimatorError(f'{p}: no such bag or folder')
        found = (
            [p]
            if (p / 'metadata.yaml').is_file()
            else sorted(d for d in p.iterdir() if (d / 'metadata.yaml').is_file())
        )
        if not found:
            raise EstimatorError(f'{p}: not a bag (no metadata.yaml) and holds no bag')
        for b in found:
            if b.name == 'coast_down':
                coast = b
            else:
                bags.append(b)
    if not bags:
        raise EstimatorError(
            f'{", ".join(map(str, paths))}: only a coast-down bag, no operating point'
        )
    return bags, coast


def _snap(value: float, grid: Sequence[float] | None, tol: float, step: float) -> float:
    if grid is None:
        return round(value / step) * step
    i = int(np.argmin(np.abs(np.asarray(grid) - value)))
    return float(grid[i]) if abs(grid[i] - value) <= tol else math.nan


def bag_points(
    bags: Sequence[Path],
    *,
    insitu: bool,
    settle_s: float,
    measure_s: float | None = None,
    tooth_table: ToothTable | None,
    rpm_grid: Sequence[float] | None = None,
    load_grid: Sequence[float] | None = None,
    log=print,
    orders: Sequence[float] | None = None,
):
    """Measure one operating point per bag and arrange them on a grid (of ``orders``).

    Each bag's measured mean speed and load name its grid node: the nearest
    node of ``rpm_grid`` / ``load_grid`` (within 25 rev/min and 0.025), or,
    without a grid, the speed rounded to 10 rev/min and the load to 0.01,
    every combination of which must then be present.

    Returns
    -------
    points, gains, rpm_grid, load_grid

    Raises
    ------
    EstimatorError
        A bag lies off the grid, two bags share a node, or a node has no bag
        (one line naming them).
    """
    nodes: dict[tuple[float, float], tuple[Path, OperatingPoint]] = {}
    for bag in bags:
        pt = measure_point(
            bag_blocks(bag, insitu=insitu),
            settings=map_settings(orders),
            settle_s=settle_s,
            measure_s=measure_s,
            tooth_table=tooth_table,
            source=str(bag),
        )
        key = (
            _snap(pt.rpm, rpm_grid, RPM_TOLERANCE, 10.0),
            _snap(pt.load, load_grid, LOAD_TOLERANCE, 0.01),
        )
        if not all(math.isfinite(k) for k in key):
            raise EstimatorError(
                f'{bag}: measured {pt.rpm:.0f} rev/min, load {pt.load:.2f} is '
                f'not on the grid (within {RPM_TOLERANCE:g} rev/min and '
                f'{LOAD_TOLERANCE:g})'
            )
        if key in nodes:
            raise EstimatorError(
                f'{bag} and {nodes[key][0]}: both at {key[0]:.0f} rev/min, '
                f'load {key[1]:.2f}; give one bag per grid node'
            )
        nodes[key] = (bag, replace(pt, rpm=key[0], load=key[1]))
        _log_point(log, key[0], key[1], pt)
    rg = list(rpm_grid) if rpm_grid is not None else sorted({k[0] for k in nodes})
    lg = list(load_grid) if load_grid is not None else sorted({k[1] for k in nodes})
    missing = [f'{r:.0f} rev/min load {g:.2f}' for r in rg for g in lg if (r, g) not in nodes]
    if missing:
        raise EstimatorError(
            f'no bag for {len(missing)} grid node(s): '
            f'{", ".join(missing[:4])}{" ..." if len(missing) > 4 else ""}'
        )
    if len(rg) < 2:
        raise EstimatorError(
            f'the bags cover one speed ({rg[0]:.0f} rev/min); a map needs at least two'
        )
    points = [p for _, p in nodes.values()]
    return points, gains_from_points(points, rg, lg), rg, lg


def _grid(text: str, flag: str) -> list[float]:
    """The grid of ``start:stop:step`` or ``a,b,c``: finite, strictly increasing, not empty.

    Raises
    ------
    EstimatorError
        One line naming ``flag`` and what is wrong with ``text``.
    """
    try:
        parts = [float(v) for v in text.split(':' if ':' in text else ',')]
    except ValueError:
        raise EstimatorError(f'{flag} {text!r}: give start:stop:step or a,b,c (numbers)') from None
    if not all(math.isfinite(v) for v in parts):
        raise EstimatorError(f'{flag} {text!r}: every value must be finite')
    if ':' in text:
        if len(parts) != 3:
            raise EstimatorError(f'{flag} {text!r}: start:stop:step takes three numbers')
        a, b, c = parts
        if c <= 0.0:
            raise EstimatorError(f'{flag} {text!r}: the step must be > 0')
        if b < a:
            raise EstimatorError(f'{flag} {text!r}: stop is below start (an empty grid)')
        parts = [float(v) for v in np.arange(a, b + 1e-9 * max(1.0, abs(b)), c)]
    if any(q <= p for p, q in itertools.pairwise(parts)):
        raise EstimatorError(f'{flag} {text!r}: the values must increase')
    return parts


def _compare(a, b) -> str:
    """Map ``b`` against map ``a`` at ``a``'s grid nodes (those inside ``b``'s grid)."""
    lines = [
        '| rpm | load | |G| a | |G| b | ratio b/a | phase b-a [deg] |',
        '|---|---|---|---|---|---|',
    ]
    worst = 0.0
    outside = 0
    for rpm in a.rpm_grid:
        for load in a.load_grid:
            ga = complex(a.lookup(float(rpm), float(load)).gain[0])
            lb = b.lookup(float(rpm), float(load))
            if not lb.inside:
                outside += 1
                lines.append(f'| {rpm:.0f} | {load:.2f} | {abs(ga):.3f} | outside B | | |')
                continue
            gb = complex(lb.gain[0])
            err = abs(gb - ga) / abs(ga)
            worst = max(worst, err)
            lines.append(
                f'| {rpm:.0f} | {load:.2f} | {abs(ga):.3f} | {abs(gb):.3f} | '
                f'{abs(gb) / abs(ga):.3f} | '
                f'{math.degrees(np.angle(gb / ga)):+.2f} |'
            )
    n = len(a.rpm_grid) * len(a.load_grid)
    if outside == n:
        raise EstimatorError("compare: no grid node of map A lies inside map B's grid")
    lines.append(f'\nlargest complex difference |G_b - G_a| / |G_a|: {worst:.1%}')
    if outside:
        lines.append(f"({outside} of {n} nodes of A lie outside B's grid and are not compared)")
    return '\n'.join(lines)


def _write_map(args, rpm_grid, load_grid, gains, source: str, tooth: str) -> Path:
    insitu = args.method == 'insitu'
    how = (
        (
            'in situ: runner displacement from the coil carrier (Eq. 26), force through '
            'T_xc and K_yx of acm_model (Eq. 27)'
        )
        if insitu
        else 'pre-built: chassis force of the load cell over the crank-speed harmonic'
    )
    meta = {
        'method': args.method,
        'how': how,
        'settle_s': args.settle,
        'tooth_errors': tooth,
        'source': source,
    }
    if not args.bags:
        meta.update(seed=args.seed, measure_s=args.measure)
    gm = make_gain_map(
        map_settings(args.orders).orders,
        rpm_grid,
        load_grid,
        gains,
        metadata=meta,
        origin=args.out,
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_gain_map(
        gm,
        out,
        header=(
            f'ACM gain map ({args.method}), written by acm-gain-map.\n'
            'Complex gain from the crank-speed harmonic S_k [rad/s] to the chassis-force '
            'harmonic F_k [N]\nthat the estimator outputs: F_k = G_k(rpm, load) S_k, both '
            'as A cos(k theta + phi).'
        ),
    )
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-gain-map`` console script."""
    p = argparse.ArgumentParser(prog='acm-gain-map', description=__doc__.splitlines()[0])
    p.add_argument('method', choices=('prebuilt', 'insitu', 'compare', 'record-lab'))
    p.add_argument('folder', nargs='?', help='record-lab: folder for the bags')
    p.add_argument('--out', help='gain map file to write (YAML)')
    p.add_argument(
        '--bags',
        nargs='+',
        metavar='BAG',
        help='build from these bags (or folders of bags) instead of simulating',
    )
    p.add_argument(
        '--coast-down',
        metavar='BAG',
        help='coast-down bag for the tooth-pitch errors (default: a coast_down/ bag among --bags)',
    )
    p.add_argument(
        '--rpm-grid',
        help='start:stop:step or a,b,c [rev/min] (default for '
        f'simulated records: {DEFAULT_RPM_GRID}; for bags: what they cover)',
    )
    p.add_argument(
        '--load-grid',
        help=f'a,b,c or start:stop:step [1] (default '
        f'{DEFAULT_LOAD_GRID}; for bags: what they cover)',
    )
    p.add_argument(
        '--orders',
        nargs='+',
        type=float,
        metavar='K',
        help='engine orders of the map [1] (default: the firing order, 2); the estimator '
        'and controller then take the same orders parameter, e.g. --orders 2 4',
    )
    p.add_argument('--seed', type=int, default=7, help='seed of the simulated car')
    p.add_argument(
        '--engine-params',
        metavar='FILE',
        help="simulated records: the car's engine from an engine_sim parameter file "
        '(default: engine_sim.yaml, the 2.0 l engine)',
    )
    p.add_argument(
        '--settle',
        type=float,
        default=1.0,
        help='settling time at the start of each record, not measured [s]',
    )
    p.add_argument(
        '--measure',
        type=float,
        default=1.5,
        help='measuring time per simulated or recorded point [s]',
    )
    p.add_argument(
        '--insitu',
        action='store_true',
        help='record-lab: in-situ records '
        '(coil signals with the carrier) instead of the load cell',
    )
    p.add_argument(
        '--no-coast-down',
        action='store_true',
        help='record-lab: skip the coast-down record (tooth table)',
    )
    p.add_argument('--maps', nargs=2, metavar=('A', 'B'), help='compare: two map files')
    args = p.parse_args(argv)
    try:
        if not (math.isfinite(args.settle) and args.settle >= 0.0):
            raise EstimatorError(f'--settle {args.settle:g}: must be >= 0 [s]')
        if not (math.isfinite(args.measure) and args.measure > 0.0):
            raise EstimatorError(f'--measure {args.measure:g}: must be > 0 [s]')
        if args.method == 'compare':
            if not args.maps:
                raise EstimatorError('compare needs --maps A B')
            a, b = (load_gain_map(f) for f in args.maps)
            print(_compare(a, b))
            return 0
        map_settings(args.orders)  # a bad --orders: one line before any work
        if args.engine_params and args.bags:
            raise EstimatorError('--engine-params is for simulated records, not with --bags')
        engine = engine_from_params_file(args.engine_params) if args.engine_params else None
        rpm_grid = _grid(args.rpm_grid, '--rpm-grid') if args.rpm_grid is not None else None
        load_grid = _grid(args.load_grid, '--load-grid') if args.load_grid is not None else None
        if args.method == 'record-lab':
            if not args.folder:
                raise EstimatorError('record-lab needs the folder for the bags')
            rg = rpm_grid or _grid(DEFAULT_RPM_GRID, '--rpm-grid')
            lg = load_grid or _grid(DEFAULT_LOAD_GRID, '--load-grid')
            bad = [r for r in rg if not 600 <= r <= 3000]
            if bad:
                raise EstimatorError(
                    f'--rpm-grid {bad[0]:g}: engine_sim holds steady speeds '
                    f'from 600 to 3000 rev/min'
                )
            print(
                f'acm-gain-map record-lab: {len(rg)} speeds x {len(lg)} loads '
                f'({"in situ" if args.insitu else "load cell"}) into {args.folder}'
            )
            record_lab_bags(
                Path(args.folder),
                rpm_grid=rg,
                load_grid=lg,
                insitu=args.insitu,
                seed=args.seed,
                duration_s=args.settle + args.measure,
                coast_down=not args.no_coast_down,
                engine_params=Path(args.engine_params) if args.engine_params else None,
                engine=engine,
            )
            return 0
        if not args.out:
            raise EstimatorError('--out FILE is required')
        insitu = args.method == 'insitu'
        if args.bags:
            bags, coast = find_bags(args.bags)
            coast = Path(args.coast_down) if args.coast_down else coast
            print(f'acm-gain-map {args.method}: {len(bags)} bags')
            table = tooth_table_from_bag(coast) if coast else None
            tooth = (
                f'learned from {coast} and removed'
                if coast
                else "not removed (no coast-down record): the map carries the wheel's errors"
            )
            _, gains, rpm_grid, load_grid = bag_points(
                bags,
                insitu=insitu,
                settle_s=args.settle,
                measure_s=args.measure,
                tooth_table=table,
                rpm_grid=rpm_grid,
                load_grid=load_grid,
                orders=args.orders,
            )
            source = 'bags: ' + ', '.join(b.name for b in bags)
        else:
            rpm_grid = rpm_grid or _grid(DEFAULT_RPM_GRID, '--rpm-grid')
            load_grid = load_grid or _grid(DEFAULT_LOAD_GRID, '--load-grid')
            print(
                f'acm-gain-map {args.method}: {len(rpm_grid)} speeds x {len(load_grid)} '
                f'loads (simulated)'
            )
            _, gains = build_map(
                rpm_grid=rpm_grid,
                load_grid=load_grid,
                insitu=insitu,
                seed=args.seed,
                settle_s=args.settle,
                measure_s=args.measure,
                engine=engine,
                orders=args.orders,
            )
            source = 'acm_plant_sim cores (engine_sim, mount_sim)'
            if args.engine_params:
                source += f', engine of {args.engine_params}'
            tooth = 'learned in a coast-down and removed'
        out = _write_map(args, rpm_grid, load_grid, gains, source, tooth)
        print(f'wrote {out}')
        return 0
    except (
        EstimatorError,
        ModelError,
        BagError,
        OSError,
        ValueError,
        RuntimeError,
        TimeoutError,
    ) as exc:
        print(f'acm-gain-map: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
