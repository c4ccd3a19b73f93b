"""``acm-gain-map``: build the estimator's gain map, pre-built or in situ.

``acm-gain-map prebuilt --out FILE`` measures, at each speed and load of a
grid, the chassis-force harmonic of the load cell and the crank-speed
harmonic the estimator gets from the pulses, and writes their ratio as the
gain map (what a production ACM ships). ``acm-gain-map insitu --out FILE``
does the same without any lab sensor: the amplifier injects a small carrier,
the runner displacement follows from the coils' inductance (Eq. 26) and the
chassis force from the model (Eq. 27 and K_yx). ``--compare FILE`` reports how
far a map is from another.

The operating points are run on the simulator's cores in this process
(engine_sim's and mount_sim's cores, no middleware: the same numbers the
nodes would publish, much faster); a lab record holds the same signals.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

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
from acm_model.params import MountParams, load_actuator_params, load_mount_params
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = ['main', 'measure_point']

BLOCK_NS = 10_000_000
#: 50 rev/min steps below 1000 rev/min, where the gain bends most (roll mode near 10 Hz).
DEFAULT_RPM_GRID = ','.join(str(v) for v in [*range(600, 1000, 50), *range(1000, 3001, 100)])


@dataclass(frozen=True)
class Block:
    """What one 10 ms block of a record holds for calibration."""

    start_ns: int
    end_ns: int
    cas_ns: np.ndarray
    cam_ns: np.ndarray
    load: float
    rate_hz: float
    force_n: np.ndarray          # load cell (pre-built), empty for in situ
    coil_v: np.ndarray           # coil 1 voltage (in situ), empty otherwise
    coil_i: np.ndarray           # coil 1 current (in situ)
    carrier_hz: float


def simulated_blocks(*, rpm: float, load: float, duration_s: float, seed: int,
                     carrier_hz: float = 0.0, carrier_a: float = 0.02,
                     engine: EngineSettings | None = None,
                     mount: MountParams | None = None) -> Iterator[Block]:
    """A steady operating point run on the simulator cores, block by block."""
    es = replace(engine or EngineSettings(), scenario='steady', steady_speed_rpm=float(rpm),
                 steady_load=float(load), seed=int(seed))
    sim = EngineSimulator(es)
    ms = MountSettings(carrier_frequency_hz=carrier_hz, carrier_amplitude_a=carrier_a)
    plant = MountPlant(ms, mount or load_mount_params(), load_actuator_params())
    n_cmd = round(ms.command_rate_hz * 0.03)
    for _ in range(round(duration_s * 1e9 / BLOCK_NS)):
        b = sim.advance(sim.time_ns + BLOCK_NS)
        if carrier_hz > 0:  # a disabled controller keeps commanding zero current
            plant.schedule.offer(start_ns=b.t_start_ns, rate_hz=ms.command_rate_hz,
                                 current_1_a=np.zeros(n_cmd), current_2_a=np.zeros(n_cmd),
                                 voltage_ff_1_v=[], voltage_ff_2_v=[], enable=False)
        out = plant.advance(b.t_start_ns, b.t_end_ns, x_start_ns=b.displacement_start_ns,
                            x_rate_hz=b.displacement_rate_hz, x_m=b.displacement_m)
        insitu = carrier_hz > 0
        yield Block(b.t_start_ns, b.t_end_ns, b.cas_edge_ns, b.cam_edge_ns, float(b.load),
                    out.rate_hz, np.zeros(0) if insitu else out.transmitted_force_n,
                    out.voltage_1_v if insitu else np.zeros(0),
                    out.current_1_a if insitu else np.zeros(0), carrier_hz)


def measure_point(blocks: Iterator[Block], *, settle_s: float,
                  settings: EstimatorSettings | None = None,
                  tooth_table: ToothTable | None = None) -> OperatingPoint:
    """Crank-speed and chassis-force harmonics of one steady record.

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
        measuring = (b.start_ns - t0) * 1e-9 >= settle_s
        for r in res:
            if measuring and r.valid:
                amps.append(r.speed_amplitude_rad_s)
                phases.append(r.speed_phase_rad)
                speeds.append(r.speed_rad_s)
        if measuring and prev is not None:
            n = max(len(prev.force_n), len(prev.coil_v))
            t = prev.start_ns + np.round(np.arange(n) * (1e9 / prev.rate_hz)).astype(np.int64)
            ang, _, known, _ = est.decoder.angle_speed_at(t)
            ok = np.asarray(known, dtype=bool)
            if len(prev.force_n):
                y = prev.force_n
            else:
                insitu = True
                y = runner_displacement_from_sense(
                    actuator, voltage_v=prev.coil_v, current_a=prev.coil_i,
                    rate_hz=prev.rate_hz, carrier_hz=prev.carrier_hz, coil=1)
                ok &= np.isfinite(y)
            t_all.append(t[ok])
            y_all.append(np.asarray(y)[ok])
            th_all.append(np.asarray(ang)[ok])
            loads.append(b.load)
        prev = b
    if not amps or not t_all:
        raise EstimatorError('no valid estimate in the measurement window')
    t = np.concatenate(t_all)
    y = np.concatenate(y_all)
    th = np.concatenate(th_all)
    ph = force_phasor(t, y, th, orders)
    speed = float(np.mean(speeds))
    if insitu:
        ph = insitu_force_phasor(mount, ph, orders, speed)
    sp = mean_speed_phasor(np.asarray(amps), np.asarray(phases))
    return OperatingPoint(rpm=speed * 60 / (2 * math.pi), load=float(np.mean(loads)),
                          orders=orders, speed_phasor=tuple(complex(v) for v in sp),
                          force_phasor=tuple(complex(v) for v in ph))


def build_map(*, rpm_grid: Sequence[float], load_grid: Sequence[float], insitu: bool,
              seed: int, settle_s: float, measure_s: float, log=print,
              mount: MountParams | None = None):
    """Measure every grid node; return the points and the gains (orders, rpm, load).

    The calibration car's tooth-pitch errors are learned first in a coast-down
    and removed, so the map does not carry that one wheel's errors.
    """
    from acm_tools.loop import learn_tooth_table

    table = learn_tooth_table(replace(EngineSettings(), seed=int(seed)))
    points = []
    for rpm in rpm_grid:
        for load in load_grid:
            blocks = simulated_blocks(rpm=rpm, load=load, duration_s=settle_s + measure_s,
                                      seed=seed, carrier_hz=2000.0 if insitu else 0.0,
                                      mount=mount)
            pt = measure_point(blocks, settle_s=settle_s, tooth_table=table)
            # Index the point by its grid node (the measured mean wanders a few rev/min).
            points.append(replace(pt, rpm=float(rpm), load=float(load)))
            g = pt.gain[0]
            log(f'  {rpm:6.0f} rev/min  load {load:4.2f}:  |G| {abs(g):8.3f} N/(rad/s)  '
                f'arg {math.degrees(math.atan2(g.imag, g.real)):7.1f} deg  '
                f'(|F| {abs(pt.force_phasor[0]):6.2f} N, '
                f'|S| {abs(pt.speed_phasor[0]):5.3f} rad/s)')
    gains = gains_from_points(points, rpm_grid, load_grid)
    return points, gains


def _grid(text: str) -> list[float]:
    if ':' in text:
        a, b, c = (float(v) for v in text.split(':'))
        return [float(v) for v in np.arange(a, b + 1e-9, c)]
    return [float(v) for v in text.split(',')]


def _compare(a, b) -> str:
    lines = ['| rpm | load | |G| a | |G| b | ratio b/a | phase b-a [deg] |',
             '|---|---|---|---|---|---|']
    worst = 0.0
    for rpm in a.rpm_grid:
        for load in a.load_grid:
            ga = complex(a.lookup(float(rpm), float(load)).gain[0])
            gb = complex(b.lookup(float(rpm), float(load)).gain[0])
            err = abs(gb - ga) / abs(ga)
            worst = max(worst, err)
            lines.append(f'| {rpm:.0f} | {load:.2f} | {abs(ga):.3f} | {abs(gb):.3f} | '
                         f'{abs(gb) / abs(ga):.3f} | '
                         f'{math.degrees(np.angle(gb / ga)):+.2f} |')
    lines.append(f'\nlargest complex difference |G_b - G_a| / |G_a|: {worst:.1%}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-gain-map`` console script."""
    p = argparse.ArgumentParser(prog='acm-gain-map', description=__doc__.splitlines()[0])
    p.add_argument('method', choices=('prebuilt', 'insitu', 'compare'))
    p.add_argument('--out', help='gain map file to write (YAML)')
    p.add_argument('--rpm-grid', default=DEFAULT_RPM_GRID,
                   help='start:stop:step or a,b,c [rev/min]')
    p.add_argument('--load-grid', default='0.1,0.2,0.4,0.6,0.9',
                   help='a,b,c or start:stop:step [1]')
    p.add_argument('--seed', type=int, default=7, help='seed of the simulated operating points')
    p.add_argument('--settle', type=float, default=1.0, help='settling time per point [s]')
    p.add_argument('--measure', type=float, default=1.5, help='measuring time per point [s]')
    p.add_argument('--maps', nargs=2, metavar=('A', 'B'), help='compare: two map files')
    args = p.parse_args(argv)
    try:
        if args.method == 'compare':
            if not args.maps:
                raise EstimatorError('compare needs --maps A B')
            a, b = (load_gain_map(f) for f in args.maps)
            print(_compare(a, b))
            return 0
        if not args.out:
            raise EstimatorError('--out FILE is required')
        rpm_grid = _grid(args.rpm_grid)
        load_grid = _grid(args.load_grid)
        insitu = args.method == 'insitu'
        print(f'acm-gain-map {args.method}: {len(rpm_grid)} speeds x {len(load_grid)} loads')
        _, gains = build_map(rpm_grid=rpm_grid, load_grid=load_grid, insitu=insitu,
                             seed=args.seed, settle_s=args.settle, measure_s=args.measure)
        s = EstimatorSettings()
        how = ('in situ: runner displacement from the coil carrier (Eq. 26), force through '
               'T_xc and K_yx of acm_model (Eq. 27)') if insitu else \
            'pre-built: chassis force of the load cell over the crank-speed harmonic'
        gm = make_gain_map(s.orders, rpm_grid, load_grid, gains,
                           metadata={'method': args.method, 'how': how, 'seed': args.seed,
                                     'settle_s': args.settle, 'measure_s': args.measure,
                                     'tooth_errors': 'learned in a coast-down and removed',
                                     'source': 'acm_plant_sim cores (engine_sim, mount_sim)'},
                           origin=args.out)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        save_gain_map(gm, out, header=(
            f'ACM gain map ({args.method}), written by acm-gain-map.\n'
            'Complex gain from the crank-speed harmonic S_k [rad/s] to the chassis-force '
            'harmonic F_k [N]\nthat the estimator outputs: F_k = G_k(rpm, load) S_k, both '
            'as A cos(k theta + phi).'))
        print(f'wrote {out}')
        return 0
    except (EstimatorError, ModelError, OSError, ValueError) as exc:
        print(f'acm-gain-map: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
