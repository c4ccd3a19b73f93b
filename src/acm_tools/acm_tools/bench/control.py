"""``acm-bench control``: reduction of the chassis force per drive and operating point.

Sweeps the drives (flux, the default, and the current drives shaped, naive and bias, and
the FxLMS peer) over the operating points (idle in D, steady 1500 and 3000 rev/min, the
800-3000 rev/min run-up, idle with the plant's mount parameters 10 % off the controller's
model either way, idle on a 12 V supply) with the batch form of the graph
(:mod:`acm_tools.loop`), and prints the firing-order and RMS reduction of the chassis force,
and the estimator's error; then a 60 s steady idle per drive (flux, shaped, FxLMS): the
reduction per 1 s frame, median and worst. Writes ``control.json`` and the run-up's
firing-order track (:mod:`acm_tools.bench.control_tables`).
"""

from __future__ import annotations

import argparse
import json
import time

from acm_tools.bench.common import add_out, db, error, out_folder, progress, record_commit
from acm_tools.bench.control_tables import (
    LONG_IDLE_KEY,
    control_table,
    plot_runup_track,
)

MODES = ('flux', 'shaped', 'naive', 'bias', 'fxlms')
"""Drives of ``acm-bench control``: the flux drive (the default) first, then the current drives
and the FxLMS peer (which has the load cell; it uses the flux drive too)."""

LONG_IDLE_MODES = ('flux', 'shaped', 'fxlms')
"""Drives of the 60 s steady idle of ``acm-bench control``."""

WINDOW_STEADY = 'order: last 2 s of 4.5 s on (4-6 s) vs off 0.7-1.45 s'
WINDOW_RUNUP = 'order: 0.2 s frames 1-10 s vs an ACM-off run, mean (worst frame)'

__all__ = [
    'LONG_IDLE_MODES',
    'MODES',
    'WINDOW_RUNUP',
    'WINDOW_STEADY',
    'add_parser',
    'bench_control',
    'bench_long_idle',
    'idle_frames',
    'run',
]


def _mismatch(sign: float):
    from acm_model.params import load_mount_params

    k = 1.0 + 0.1 * sign
    return load_mount_params().scaled(
        main_stiffness_n_per_m=k,
        volumetric_compliance_m5_per_n=2 - k,
        actuator_stiffness_n_per_m=k,
        runner_mass_kg=2 - k,
        actuator_damping_n_s_per_m=k,
        track_fluid_mass_kg=k,
    )


def _rows():
    from dataclasses import replace

    from acm_plant_sim.core.engine import EngineSettings

    e = EngineSettings()
    steady = replace(e, scenario='steady', steady_load=0.3)
    return [
        ('idle D 750 rpm', e, {}),
        ('steady 1500 rpm', replace(steady, steady_speed_rpm=1500.0), {}),
        ('steady 3000 rpm', replace(steady, steady_speed_rpm=3000.0), {}),
        ('run-up 800-3000 rpm', replace(e, scenario='runup'), {'runup': True}),
        ('idle, plant +10 %', e, {'mount': _mismatch(+1)}),
        ('idle, plant -10 %', e, {'mount': _mismatch(-1)}),
        ('idle, 12 V supply', e, {'supply': 12.0}),
        # engine_sim's block_s 0.02 (a faster graph; one block more loop latency)
        ('idle D, 20 ms blocks', e, {'block_ns': 20_000_000}),
        (
            'run-up, 20 ms blocks',
            replace(e, scenario='runup'),
            {'runup': True, 'block_ns': 20_000_000},
        ),
    ]


def bench_control(*, modes=MODES, log=print, long_idle_s: float = 60.0) -> dict:
    """Firing-order and RMS reduction per operating point and mode (batch loop).

    Logs one line per run as it finishes. With ``long_idle_s`` > 0 the result
    also holds, under :data:`LONG_IDLE_KEY`, :func:`bench_long_idle` of the
    modes of :data:`LONG_IDLE_MODES` among ``modes``.
    """
    import numpy as np

    from acm_estimator.core.calibration import force_phasor
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_tools.gain_map_tool import idle_region_map
    from acm_tools.loop import BLOCK_NS, learn_tooth_table, order_levels, run_loop

    shipped = load_gain_map(default_gain_map_file())
    out = {}
    t_start = time.monotonic()
    for name, eng, opt in _rows():
        gm = shipped
        if 'mount' in opt:  # the pre-built map is measured on the (mismatched) mount itself
            t0 = time.monotonic()
            gm = idle_region_map(mount=opt['mount'], origin=name)
            log(
                f'  {name:22s} gain map of the mismatched mount built '
                f'({time.monotonic() - t0:.0f} s)'
            )
        runup = opt.get('runup', False)
        row = {'window': WINDOW_RUNUP if runup else WINDOW_STEADY}
        # The car's own wheel errors, learned in an earlier coast-down (as the ECU keeps them).
        kw = dict(
            engine=eng,
            gain_map=gm,
            plant_mount=opt.get('mount'),
            supply_voltage_v=opt.get('supply', 13.5),
            tooth_table=learn_tooth_table(eng),
            block_ns=opt.get('block_ns', BLOCK_NS),
        )
        if runup:
            ref = run_loop(mode='off', enable_at_s=0.0, duration_s=10.5, **kw)
        for mode in modes:
            t0 = time.monotonic()
            if runup:
                res = run_loop(mode=mode, enable_at_s=0.3, duration_s=10.5, **kw)
                sel = (res.t_s > 1.0) & (res.t_s < 10.0)
                a_off, rpm = order_levels(ref, sel)
                a_on, _ = order_levels(res, sel)
                per = 20 * np.log10(a_off / a_on)
                worst = int(np.argmin(per))
                row['order_track'] = {'rpm': rpm.tolist(), 'off_n': a_off.tolist()}
                row[mode] = {
                    'firing_db': float(np.mean(per)),
                    'firing_db_worst': float(per[worst]),
                    # The worst frame is where the passive order is smallest, often.
                    'worst_rpm': float(rpm[worst]),
                    'worst_off_n': float(a_off[worst]),
                    'residual_max_n': float(np.max(a_on)),
                    'order_track_n': a_on.tolist(),
                    'rms_db': db(float(np.std(ref.force_n[sel])), float(np.std(res.force_n[sel]))),
                    'end_stop_steps': res.end_stop_steps,
                }
            else:
                # On: the last 2 s of 4.5 s with the ACM on (the runner sensing's prior
                # margin has been replaced by what it sensed, FxLMS has converged).
                res = run_loop(mode=mode, enable_at_s=1.5, duration_s=6.0, **kw)
                off = (res.t_s > 0.7) & (res.t_s < 1.45)
                on = res.t_s > 4.0
                a_off = abs(
                    force_phasor(
                        res.t_s[off] * 1e9, res.force_n[off], res.crank_angle_rad[off], [2.0]
                    )[0]
                )
                a_on = abs(
                    force_phasor(
                        res.t_s[on] * 1e9, res.force_n[on], res.crank_angle_rad[on], [2.0]
                    )[0]
                )
                row[mode] = {
                    'firing_db': db(a_off, a_on),
                    'rms_db': db(float(np.std(res.force_n[off])), float(np.std(res.force_n[on]))),
                    'end_stop_steps': res.end_stop_steps,
                }
                if 'estimator' not in row:
                    f_true = force_phasor(
                        res.t_s[off] * 1e9, res.force_n[off], res.crank_angle_rad[off], [2.0]
                    )[0]
                    e = [r for r in res.estimates if 0.7e9 < r.stamp_ns < 1.45e9]
                    f_est = np.mean([r.amplitude_n[0] * np.exp(1j * r.phase_rad[0]) for r in e])
                    row['estimator'] = {
                        'amplitude_error_pct': float(100 * (abs(f_est) / abs(f_true) - 1)),
                        'phase_error_deg': float(np.degrees(np.angle(f_est / f_true))),
                    }
            c = row[mode]
            worst = f' (worst {c["firing_db_worst"]:5.1f})' if 'firing_db_worst' in c else ''
            snap = ' snap' if c['end_stop_steps'] else ''
            log(
                f'  {name:22s} {mode:6s} order {c["firing_db"]:5.1f}{worst} / RMS '
                f'{c["rms_db"]:5.1f} dB{snap} ({time.monotonic() - t0:.0f} s, '
                f'{time.monotonic() - t_start:.0f} s in all)'
            )
        out[name] = row
    idle_modes = tuple(m for m in modes if m in LONG_IDLE_MODES)
    if long_idle_s > 0 and idle_modes:
        out[LONG_IDLE_KEY] = bench_long_idle(modes=idle_modes, on_s=long_idle_s, log=log)
    return out


def _frame_starts(res, sel, frame_s: float):
    """Sample indices of the frames :func:`acm_tools.loop.order_levels` makes of ``sel``."""
    import numpy as np

    idx = np.flatnonzero(sel)
    rate = 1.0 / (res.t_s[1] - res.t_s[0])
    n = max(int(frame_s * rate), 32)
    return [idx[k : k + n] for k in range(0, len(idx) - n + 1, n)]


def idle_frames(res, *, enable_at_s: float, settle_s: float = 1.0, frame_s: float = 1.0) -> dict:
    """Per-frame firing-order and RMS reduction of a run with the ACM on from ``enable_at_s``.

    The passive level is the mean of the ``frame_s`` frames' firing-order
    amplitudes (:func:`acm_tools.loop.order_levels`) and RMS in 1 s ..
    ``enable_at_s``; each frame from ``enable_at_s + settle_s`` on is reduced
    against it. Median and worst frame (its start and end time), both
    measures, and the per-frame series.
    """
    import numpy as np

    from acm_tools.loop import order_levels

    off = (res.t_s >= 1.0) & (res.t_s < enable_at_s)
    on = res.t_s >= enable_at_s + settle_s
    a_off = float(np.mean(order_levels(res, off, frame_s=frame_s)[0]))
    rms_off = float(np.mean([np.std(res.force_n[j]) for j in _frame_starts(res, off, frame_s)]))
    frames = _frame_starts(res, on, frame_s)
    if not frames:
        raise ValueError(f'no {frame_s:g} s frame after {enable_at_s + settle_s:g} s')
    a_on = order_levels(res, on, frame_s=frame_s)[0]
    rms_on = np.array([np.std(res.force_n[j]) for j in frames])
    starts = np.array([res.t_s[j[0]] for j in frames])
    per = 20 * np.log10(a_off / a_on)
    per_rms = 20 * np.log10(rms_off / rms_on)
    worst = int(np.argmin(per))
    return {
        'firing_db_median': float(np.median(per)),
        'firing_db_worst': float(per[worst]),
        'worst_frame_s': [
            round(float(starts[worst]), 3),
            round(float(starts[worst]) + frame_s, 3),
        ],
        'rms_db_median': float(np.median(per_rms)),
        'rms_db_worst': float(np.min(per_rms)),
        'passive_order_n': a_off,
        'passive_rms_n': rms_off,
        'residual_order_median_n': float(np.median(a_on)),
        'frames': len(frames),
        'frame_start_s': np.round(starts, 3).tolist(),
        'firing_db_frames': per.tolist(),
        'rms_db_frames': per_rms.tolist(),
        'end_stop_steps': int(res.end_stop_steps),
    }


def bench_long_idle(
    *,
    modes=LONG_IDLE_MODES,
    on_s: float = 60.0,
    enable_at_s: float = 3.0,
    settle_s: float = 1.0,
    frame_s: float = 1.0,
    variants: bool = True,
    log=print,
) -> dict:
    """A steady idle in D (750 rev/min) with the ACM on for ``on_s``, per drive.

    Passive level: the mean firing-order amplitude (and RMS) of the ``frame_s``
    frames in 1 s .. ``enable_at_s`` (ACM off). With the ACM on, after
    ``settle_s``: the reduction against it per frame, its median and worst
    frame (and when that frame was), for the firing order and the RMS
    (:func:`idle_frames`). With ``variants``, the first drive also with the plant
    10 % off the model either way and on a 12 V supply (keys ``'<drive>, plant +10 %'``
    and so on).
    """
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    kw = dict(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
    )
    duration = enable_at_s + on_s
    t_on = enable_at_s + settle_s
    out: dict = {
        'window': {
            'text': (
                f'{frame_s:g} s frames {t_on:g}-{duration:g} s ({on_s:g} s on from '
                f'{enable_at_s:g} s, first {settle_s:g} s settling) vs passive 1-'
                f'{enable_at_s:g} s'
            ),
            'scenario': 'idle D 750 rpm',
            'enable_at_s': enable_at_s,
            'duration_s': duration,
            'settle_s': settle_s,
            'frame_s': frame_s,
            'passive_s': [1.0, enable_at_s],
        }
    }
    runs = [(mode, mode, {}) for mode in modes]
    if variants and modes:
        # The default drive against a plant 10 % off the model (the gain map measured on
        # that plant, as a pre-built map is) and on a 12 V supply.
        runs += [
            (f'{modes[0]}, {name.removeprefix("idle, ")}', modes[0], opt)
            for name, opt in (
                ('idle, plant +10 %', {'mount': +1}),
                ('idle, plant -10 %', {'mount': -1}),
                ('idle, 12 V supply', {'supply': 12.0}),
            )
        ]
    for key, mode, opt in runs:
        t0 = time.monotonic()
        extra = {}
        if 'mount' in opt:
            from acm_tools.gain_map_tool import idle_region_map

            mount = _mismatch(opt['mount'])
            extra = {
                'plant_mount': mount,
                'gain_map': idle_region_map(mount=mount, origin=key),
            }
        if 'supply' in opt:
            extra = {'supply_voltage_v': opt['supply']}
        res = run_loop(mode=mode, enable_at_s=enable_at_s, duration_s=duration, **{**kw, **extra})
        out[key] = idle_frames(res, enable_at_s=enable_at_s, settle_s=settle_s, frame_s=frame_s)
        r = out[key]
        snap = ' snap' if r['end_stop_steps'] else ''
        log(
            f'  {on_s:g} s idle {key:6s} order median {r["firing_db_median"]:5.1f} / worst '
            f'{r["firing_db_worst"]:5.1f} dB at {r["worst_frame_s"][0]:.0f}-'
            f'{r["worst_frame_s"][1]:.0f} s, RMS {r["rms_db_median"]:5.1f} / '
            f'{r["rms_db_worst"]:5.1f} dB{snap} ({time.monotonic() - t0:.0f} s)'
        )
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench control`` (its options) with the top parser's ``subparsers``."""
    co = subparsers.add_parser(
        'control', help='reduction per mode and operating point (batch loop)'
    )
    co.add_argument('--modes', nargs='+', default=list(MODES), choices=MODES)
    co.add_argument(
        '--long-idle',
        type=float,
        default=60.0,
        metavar='SECONDS',
        help='time on of the steady idle per drive (flux, shaped, fxlms); 0: skip',
    )
    add_out(co)
    co.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench control`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    if args.long_idle < 0:
        error(f'--long-idle {args.long_idle:g}: expected 0 (skip) or a time > 0 s')
        return 2
    t0 = time.monotonic()
    modes = tuple(m for m in MODES if m in args.modes)
    n_runs = len(_rows()) * len(modes) + (
        sum(m in LONG_IDLE_MODES for m in modes) if args.long_idle > 0 else 0
    )
    print(
        f'acm-bench control: {n_runs} closed-loop runs ({", ".join(modes)}; '
        f'{len(_rows())} operating points'
        + (f', {args.long_idle:g} s of idle per drive' if args.long_idle > 0 else '')
        + '), one line each as it finishes',
        flush=True,
    )
    res = bench_control(modes=modes, long_idle_s=args.long_idle, log=progress)
    (out / 'control.json').write_text(json.dumps(res, indent=2))
    record_commit(out, 'control.json')
    print()
    print(control_table(res, modes))
    print(f'\n({time.monotonic() - t0:.0f} s; "snap": the runner hit a pole face)')
    wrote = [out / 'control.json']
    track = plot_runup_track(res, modes, out / 'runup_order_track.png')
    if track is not None:
        wrote.append(track)
    print('wrote ' + ', '.join(str(q) for q in wrote))
    return 0
