"""``acm-bench``: measure the ACM (a benchmark, not a test).

``acm-bench plant`` runs engine_sim + mount_sim as separate processes on the
sim-time block protocol and prints the sim-time / wall-time ratio, CPU time
and peak resident memory of each node, as a Markdown table, and writes JSON.

``acm-bench control`` sweeps the drives (flux, the default, and the current
drives shaped, naive and bias, and the FxLMS peer) over the operating points
(idle in D, steady 1500 and 3000 rev/min, the 800-3000 rev/min run-up, idle
with the plant's mount parameters 10 % off the controller's model either way,
idle on a 12 V supply) with the batch form of the graph
(:mod:`acm_tools.loop`), and prints the firing-order and RMS reduction of the
chassis force, and the estimator's error; then a 60 s steady idle per drive
(flux, shaped, FxLMS): the reduction per 1 s frame, median and worst.

``acm-bench stiffness``: the paper's Fig. 17 test, dynamic stiffness |F_y|/X off vs on (0.1 mm,
20-100 Hz, exciter as reference; :mod:`acm_tools.bench_stiffness`). ``acm-bench thd``: the
actuator force THD of each current mode at 25, 50 and 100 Hz in the same test.

``acm-bench pullin``: whether the controller keeps the runner off the pole faces far beyond
its force cap (low speed, high load, tip-ins): the flux drive (the default), and the shaped
current drive with its runner sensing and with the fixed limit that preceded it
(:mod:`acm_tools.bench_pullin`).

``acm-bench estimator``: the estimator against the load-cell truth (issue #4: accuracy against
averaging time with and without the learned tooth table, run-up tracking, lock, compute time
per block; :mod:`acm_tools.bench_estimator`).

``acm-bench memory``: RSS of each node over a 10-minute closed-loop run of the full graph, and
whether it stays flat (issue #7; :mod:`acm_tools.bench_memory`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

from acm_tools.graph_runner import GraphRunner

MODES = ('flux', 'shaped', 'naive', 'bias', 'fxlms')
"""Drives of ``acm-bench control``: the flux drive (the default) first, then the current drives
and the FxLMS peer (which has the load cell; it uses the flux drive too)."""

LONG_IDLE_MODES = ('flux', 'shaped', 'fxlms')
"""Drives of the 60 s steady idle of ``acm-bench control``."""

LONG_IDLE_KEY = 'long_idle'
"""Key of the 60 s idle in control.json (every other key is an operating point)."""

WINDOW_STEADY = 'order: last 2 s of 4.5 s on (4-6 s) vs off 0.7-1.45 s'
WINDOW_RUNUP = 'order: 0.2 s frames 1-10 s vs an ACM-off run, mean (worst frame)'

__all__ = ['main']

_RATIO = re.compile(r'simulated ([0-9.]+) s in ([0-9.]+) s wall .*?(\d+) deadline misses')


def _engine_figures(text: str) -> tuple[float, float, int] | None:
    m = _RATIO.search(text)
    if not m:
        return None
    return float(m.group(1)), float(m.group(2)), int(m.group(3))


def machine_reference(repeats: int = 3) -> dict[str, float]:
    """Wall times of two fixed workloads on this machine, best of ``repeats`` [s].

    ``python_loop_s``: 2e6 turns of a pure-Python loop; ``plant_core_s``: the
    mount plant core (its compiled kernel and numpy glue) over 0.2 s of sim
    time. The graph's sim/wall ratio is only comparable between runs with
    similar references. They do not catch everything: in one slow spell of
    this machine the plant core ran 1.4-1.6x slower and the graph 1.5x
    slower with up to half of its CPU idle (the virtual machine's wake-ups),
    while the Python loop did not slow down.
    """
    import numpy as np

    from acm_model.params import load_actuator_params, load_mount_params
    from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

    mount, actuator = load_mount_params(), load_actuator_params()
    x = 1e-4 * np.sin(2 * np.pi * 25.0 * np.arange(200) / 20000.0)
    loop_s = plant_s = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc = 0
        for k in range(2_000_000):
            acc += k
        loop_s = min(loop_s, time.perf_counter() - t0)
        plant = MountPlant(MountSettings(), mount, actuator)
        t0 = time.perf_counter()
        for b in range(20):
            s = b * 10_000_000
            plant.advance(s, s + 10_000_000, x_start_ns=s, x_rate_hz=20000.0, x_m=x)
        plant_s = min(plant_s, time.perf_counter() - t0)
    return {'python_loop_s': round(loop_s, 4), 'plant_core_s': round(plant_s, 4)}


def bench_plant(
    *, scenario: str, duration_s: float, out: Path, rpm: float, full: bool = False
) -> dict:
    """Run engine_sim + mount_sim (+ estimator and controller when ``full``) for
    ``duration_s`` of sim time; return the figures (with :func:`machine_reference`)."""
    reference = machine_reference()
    runner = GraphRunner(out / 'logs')
    try:
        runner.start('acm_plant_sim', 'mount_sim')
        if full:
            runner.start('acm_estimator', 'estimator')
            runner.start('acm_controller', 'controller')
        engine = runner.start_time_source(
            '-p', f'scenario:={scenario}', '-p', f'steady_speed_rpm:={rpm}', duration_s=duration_s
        )
        t0 = time.monotonic()
        rc = runner.wait(engine, timeout_s=duration_s * 20 + 120)
        wall = time.monotonic() - t0
    finally:
        codes = runner.stop()
    figures = _engine_figures(engine.output())
    if rc != 0 or figures is None:
        raise RuntimeError(f'engine_sim failed (exit {rc}); see {engine.log_path}')
    sim_s, loop_wall_s, misses = figures
    return {
        'scenario': scenario,
        'sim_time_s': sim_s,
        'loop_wall_s': loop_wall_s,
        'process_wall_s': wall,
        'realtime_factor': sim_s / loop_wall_s,
        'deadline_misses': misses,
        'machine_reference': reference,
        'nodes': {
            n.name: {
                'cpu_s': round(n.cpu_s, 3),
                'peak_rss_mb': round(n.peak_rss_bytes / 2**20, 1),
                'exit_code': codes.get(n.name),
            }
            for n in runner.nodes
        },
    }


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
    ]


def _db(a: float, b: float) -> float:
    import math

    return 20 * math.log10(a / b) if b > 0 else float('inf')


def operating_points(res: dict) -> dict:
    """The operating-point rows of a control.json (without the 60 s idle)."""
    return {k: v for k, v in res.items() if k != LONG_IDLE_KEY}


def bench_control(*, modes=MODES, log=print, long_idle_s: float = 60.0) -> dict:
    """Firing-order and RMS reduction per operating point and mode (batch loop).

    Logs one line per run as it finishes. With ``long_idle_s`` > 0 the result
    also holds, under :data:`LONG_IDLE_KEY`, :func:`bench_long_idle` of the
    modes of :data:`LONG_IDLE_MODES` among ``modes``.
    """
    import numpy as np

    from acm_estimator.core.calibration import force_phasor
    from acm_estimator.core.gain_map import load_gain_map, make_gain_map
    from acm_estimator.core.settings import EstimatorSettings
    from acm_estimator.node import default_gain_map_file
    from acm_tools.gain_map_tool import build_map
    from acm_tools.loop import learn_tooth_table, order_levels, run_loop

    shipped = load_gain_map(default_gain_map_file())
    out = {}
    t_start = time.monotonic()
    for name, eng, opt in _rows():
        gm = shipped
        if 'mount' in opt:  # the pre-built map is measured on the (mismatched) mount itself
            t0 = time.monotonic()
            rg, lg = [650.0, 700.0, 750.0, 800.0, 850.0], [0.1, 0.2, 0.4]
            _, g = build_map(
                rpm_grid=rg,
                load_grid=lg,
                insitu=False,
                seed=7,
                settle_s=1.0,
                measure_s=1.5,
                log=lambda *_: None,
                mount=opt['mount'],
            )
            gm = make_gain_map(EstimatorSettings().orders, rg, lg, g, origin=name)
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
                    'rms_db': _db(
                        float(np.std(ref.force_n[sel])), float(np.std(res.force_n[sel]))
                    ),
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
                    'firing_db': _db(a_off, a_on),
                    'rms_db': _db(float(np.std(res.force_n[off])), float(np.std(res.force_n[on]))),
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
            from acm_estimator.core.gain_map import make_gain_map
            from acm_estimator.core.settings import EstimatorSettings
            from acm_tools.gain_map_tool import build_map

            mount = _mismatch(opt['mount'])
            rg, lg = [650.0, 700.0, 750.0, 800.0, 850.0], [0.1, 0.2, 0.4]
            _, g = build_map(
                rpm_grid=rg,
                load_grid=lg,
                insitu=False,
                seed=7,
                settle_s=1.0,
                measure_s=1.5,
                log=lambda *_: None,
                mount=mount,
            )
            extra = {
                'plant_mount': mount,
                'gain_map': make_gain_map(EstimatorSettings().orders, rg, lg, g, origin=key),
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


def _control_table(res: dict, modes) -> str:
    head = (
        '| operating point | window | '
        + ' | '.join(f'{m}: order / RMS [dB]' for m in modes)
        + ' | estimator amplitude / phase error |'
    )
    lines = [head, '|' + '---|' * (len(modes) + 3)]
    lines.append(
        '| paper, idle (Lee & Lee Fig. 18) | |'
        + ''.join(' 20 / 13 |' if m == 'shaped' else ' |' for m in modes)
        + ' |'
    )
    for name, row in operating_points(res).items():
        cells = []
        for m in modes:
            c = row.get(m)
            if c is None:
                cells.append('')
                continue
            worst = (
                (
                    f' (worst {c["firing_db_worst"]:.1f} at {c["worst_rpm"]:.0f} rpm, '
                    f'{c["worst_off_n"]:.1f} N passive; largest residual '
                    f'{c["residual_max_n"]:.2f} N)'
                )
                if 'firing_db_worst' in c
                else ''
            )
            snap = ' snap' if c['end_stop_steps'] else ''
            cells.append(f'{c["firing_db"]:.1f}{worst} / {c["rms_db"]:.1f}{snap}')
        e = row.get('estimator')
        est = f'{e["amplitude_error_pct"]:+.1f} % / {e["phase_error_deg"]:+.2f} deg' if e else ''
        lines.append(f'| {name} | {row.get("window", "")} | ' + ' | '.join(cells) + f' | {est} |')
    idle = res.get(LONG_IDLE_KEY)
    if idle:
        lines += ['', long_idle_table(idle)]
    return '\n'.join(lines)


def long_idle_table(idle: dict) -> str:
    """Markdown table of :func:`bench_long_idle`."""
    w = idle['window']
    lines = [
        f'Steady idle in D, 750 rpm, per drive: {w["text"]}',
        '',
        f'| drive | order: median / worst {w["frame_s"]:g} s frame [dB] | worst frame | '
        'RMS: median / worst [dB] | passive order / RMS [N] | runner on a pole |',
        '|---|---|---|---|---|---|',
    ]
    for m, r in idle.items():
        if m == 'window':
            continue
        pole = f'yes, {r["end_stop_steps"]} steps' if r['end_stop_steps'] else 'no'
        lines.append(
            f'| {m} | {r["firing_db_median"]:.1f} / {r["firing_db_worst"]:.1f} | '
            f'{r["worst_frame_s"][0]:.0f}-{r["worst_frame_s"][1]:.0f} s | '
            f'{r["rms_db_median"]:.1f} / {r["rms_db_worst"]:.1f} | '
            f'{r["passive_order_n"]:.1f} / {r["passive_rms_n"]:.1f} | '
            f'{pole} |'
        )
    return '\n'.join(lines)


def plot_runup_track(res: dict, modes, path: Path) -> Path | None:
    """Firing-order track of the run-up (level over speed, ACM off and each mode) as a PNG."""
    row = next((r for r in operating_points(res).values() if 'order_track' in r), None)
    if row is None:
        return None
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    rpm = np.asarray(row['order_track']['rpm'])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogy(rpm, row['order_track']['off_n'], 'k-', lw=2, label='ACM off (passive)')
    for m in modes:
        if 'order_track_n' in row.get(m, {}):
            ax.semilogy(
                rpm, row[m]['order_track_n'], '-', label=f'{m} ({row[m]["firing_db"]:.1f} dB mean)'
            )
    ax.set_xlabel('engine speed [rev/min]')
    ax.set_ylabel('firing order (2nd) of the chassis force [N]')
    ax.set_title('Run-up 800-3000 rev/min: firing-order track (0.2 s frames)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def bench_latency(bag: Path) -> dict:
    """Wall-clock latency from a CAS block to the coil command computed from it.

    From a bag recorded with receive-time stamps (``record``'s default) that
    holds ``/engine/cas`` and ``/acm/coil_command``: for each block end, the
    command stamped with it against the CAS block whose window ends there, both
    as the recorder received them.
    """
    import numpy as np
    from rosbags.rosbag2 import Reader

    from acm_bag.typestore import project_typestore

    ts = project_typestore()
    cas, cmd = {}, {}
    with Reader(bag) as r:
        conns = [c for c in r.connections if c.topic in ('/engine/cas', '/acm/coil_command')]
        for c, t, raw in r.messages(connections=conns):
            m = ts.deserialize_cdr(raw, c.msgtype)
            if c.topic == '/engine/cas':
                cas[m.window_end_ns] = t
            else:
                cmd[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = t
    lat = np.array([cmd[k] - cas[k] for k in cas if k in cmd]) * 1e-6
    if len(lat) == 0:
        raise RuntimeError(f'{bag}: no /engine/cas block with a matching /acm/coil_command')
    return {
        'blocks': len(lat),
        'median_ms': float(np.median(lat)),
        'p99_ms': float(np.percentile(lat, 99)),
        'max_ms': float(lat.max()),
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-bench`` console script."""
    p = argparse.ArgumentParser(prog='acm-bench', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    pl = sub.add_parser('plant', help='sim-time / wall-time ratio, CPU and memory per node')
    pl.add_argument('--scenario', default='idle_d')
    pl.add_argument('--rpm', type=float, default=1500.0, help='speed of the steady scenario')
    pl.add_argument('--duration', type=float, default=10.0, help='sim time to run [s]')
    pl.add_argument('--out', default='out/bench', help='output folder')
    pl.add_argument(
        '--full', action='store_true', help='the full graph: also estimator and controller'
    )
    co = sub.add_parser('control', help='reduction per mode and operating point (batch loop)')
    co.add_argument('--modes', nargs='+', default=list(MODES), choices=MODES)
    co.add_argument(
        '--long-idle',
        type=float,
        default=60.0,
        metavar='SECONDS',
        help='time on of the steady idle per drive (flux, shaped, fxlms); 0: skip',
    )
    co.add_argument('--out', default='out/bench', help='output folder')
    pi = sub.add_parser(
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
    pi.add_argument('--out', default='out/bench', help='output folder')
    la = sub.add_parser('latency', help='CAS block to coil command, from a recorded bag')
    la.add_argument('bag', type=Path, help='bag with /engine/cas and /acm/coil_command')
    la.add_argument('--out', default='out/bench', help='output folder')
    st = sub.add_parser('stiffness', help='dynamic stiffness off vs on, exciter test (Fig. 17)')
    st.add_argument(
        '--freqs',
        nargs='+',
        type=float,
        default=None,
        help='excitation frequencies [Hz] (default 20 25 30 40 ... 100)',
    )
    st.add_argument('--amplitude', type=float, default=1e-4, help='displacement amplitude [m]')
    st.add_argument('--mode', default='shaped', choices=('shaped', 'naive', 'bias'))
    st.add_argument('--out', default='out/bench', help='output folder')
    th = sub.add_parser('thd', help='actuator force THD per current mode at 25, 50, 100 Hz')
    th.add_argument('--supply', type=float, default=13.5, help='coil supply [V]')
    th.add_argument('--out', default='out/bench', help='output folder')
    su = sub.add_parser('summary', help='all results of a folder side by side, against the goals')
    su.add_argument('--out', default='out/bench', help='the folder the other commands wrote')
    rd = sub.add_parser(
        'readme',
        help="write the headline table into README.md's results "
        'section (from summary_readme.md of acm-bench summary)',
    )
    rd.add_argument('--out', default='out/bench', help='the folder acm-bench summary wrote')
    rd.add_argument('--readme', type=Path, default=Path('README.md'), help='the README to edit')
    es = sub.add_parser('estimator', help='estimator accuracy, lock and compute time (batch)')
    es.add_argument('--out', default='out/bench', help='output folder')
    me = sub.add_parser('memory', help='RSS per node over a long closed-loop run (flat?)')
    me.add_argument('--duration', type=float, default=600.0, help='sim time to run [s]')
    me.add_argument(
        '--sample-period', type=float, default=3.0, help='wall time between samples [s]'
    )
    me.add_argument(
        '--env',
        nargs='*',
        default=[],
        metavar='KEY=VALUE',
        help='extra environment of the node processes (experiments)',
    )
    me.add_argument('--out', default='out/bench', help='output folder')
    args = p.parse_args(argv)
    out = Path(args.out)
    if args.cmd == 'summary':
        from acm_tools.bench_summary import readme_table, summarize

        text, data = summarize(out)
        if not data['found']:
            print(
                f'acm-bench: {out}: no benchmark results there (control.json, '
                f'estimator.json, ...); run the other acm-bench commands first',
                file=sys.stderr,
            )
            return 2
        wrote = [out / 'summary.md', out / 'summary.json']
        (out / 'summary.md').write_text(text)
        (out / 'summary.json').write_text(json.dumps(data, indent=2))
        print(text)
        headline = readme_table(out)
        if headline is not None:
            (out / 'summary_readme.md').write_text(headline)
            wrote.append(out / 'summary_readme.md')
            print(headline)
        print('wrote ' + ', '.join(str(q) for q in wrote))
        return 0
    if args.cmd == 'readme':
        from acm_tools.readme_results import ReadmeError, update_readme

        try:
            path = update_readme(args.readme, out)
        except ReadmeError as exc:
            print(f'acm-bench: {exc}', file=sys.stderr)
            return 2
        print(f'wrote the results section of {path} from {out / "summary_readme.md"}')
        return 0
    if getattr(args, 'duration', 1.0) <= 0:
        print(
            f'acm-bench: --duration {args.duration:g}: expected a sim time > 0 s', file=sys.stderr
        )
        return 2
    out.mkdir(parents=True, exist_ok=True)
    if args.cmd == 'latency':
        try:
            res = bench_latency(args.bag)
        except (RuntimeError, OSError, ValueError) as exc:
            print(f'acm-bench: {exc}', file=sys.stderr)
            return 1
        (out / 'latency.json').write_text(json.dumps(res, indent=2))
        print(
            f'CAS block -> coil command over {res["blocks"]} blocks: median '
            f'{res["median_ms"]:.1f} ms, 99th percentile {res["p99_ms"]:.1f} ms, '
            f'max {res["max_ms"]:.1f} ms (wall clock, as the recorder received them)'
        )
        return 0
    if args.cmd == 'thd':
        from acm_tools import bench_stiffness as bs

        if not 6.0 <= args.supply <= 60.0:
            print(f'acm-bench: --supply {args.supply:g}: expected 6 to 60 V', file=sys.stderr)
            return 2
        res = bs.thd_by_mode(supply_voltage_v=args.supply)
        (out / 'thd.json').write_text(json.dumps(res, indent=2, default=str))
        print()
        print(bs.thd_table(res))
        print(
            f"\n(exciter 0.04 mm, {args.supply:g} V supply, through mount_sim's amplifier "
            f'and force law; "snap": the runner hit a pole face)'
        )
        print(f'wrote {out / "thd.json"}')
        return 0
    if args.cmd == 'stiffness':
        from acm_tools import bench_stiffness as bs

        freqs = tuple(args.freqs or bs.DEFAULT_FREQUENCIES_HZ)
        bad = [f for f in freqs if not 5.0 <= f <= 200.0]
        if bad:
            print(
                f'acm-bench: --freqs {bad[0]:g}: the exciter test runs from 5 to 200 Hz',
                file=sys.stderr,
            )
            return 2
        if not 0.0 < args.amplitude <= 1e-3:
            print(
                f'acm-bench: --amplitude {args.amplitude:g}: expected more than 0 and at '
                f'most 1e-3 m (the engine side moves about 1e-4 m)',
                file=sys.stderr,
            )
            return 2
        t0 = time.monotonic()
        res = bs.dynamic_stiffness(
            frequencies_hz=freqs, amplitude_m=args.amplitude, mode=args.mode
        )
        paths = bs.write_outputs(res, out)
        print()
        print(bs.stiffness_table(res))
        miss = [r for r in res['rows'] if not r['meets_goal']]
        print(
            f'\n({time.monotonic() - t0:.0f} s; paper goal <= 1/4 of passive: missed at '
            f'{len(miss)} of {len(res["rows"])} frequencies (!); '
            '"snap": the runner hit a pole face)'
        )
        print('wrote ' + ', '.join(str(q) for q in paths))
        return 0
    if args.cmd == 'estimator':
        from acm_tools import bench_estimator as be

        t0 = time.monotonic()
        res = be.bench_estimator()
        (out / 'estimator.json').write_text(json.dumps(res, indent=2))
        print()
        print(be.markdown_table(res))
        print(f'\n({time.monotonic() - t0:.0f} s)')
        print(f'wrote {out / "estimator.json"}')
        return 0
    if args.cmd == 'memory':
        from acm_tools import bench_memory as bm

        env = dict(e.split('=', 1) for e in args.env if '=' in e)
        try:
            res = bm.run_memory(
                duration_s=args.duration, out=out, env=env, sample_period_s=args.sample_period
            )
        except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
            print(f'acm-bench: {exc}', file=sys.stderr)
            return 1
        paths = bm.write_outputs(res, out)
        print()
        print(bm.memory_table(res))
        print(f'\n({res["process_wall_s"]:.0f} s wall)')
        print('wrote ' + ', '.join(str(q) for q in paths))
        return 0
    if args.cmd == 'pullin':
        from acm_tools.bench_pullin import (
            bench_margins,
            bench_pullin,
            margins_table,
            parse_margins,
            pullin_table,
        )

        try:
            pairs = [parse_margins(m) for m in args.margins or ()]
        except ValueError as exc:
            print(f'acm-bench pullin: {exc}', file=sys.stderr)
            return 2
        t0 = time.monotonic()
        log = lambda m: print(m, flush=True)  # noqa: E731
        if pairs:
            print(
                f'acm-bench pullin: shaped drive, {len(pairs)} margin pairs, one line each',
                flush=True,
            )
            res, table, path = (
                bench_margins(pairs, log=log),
                margins_table,
                out / 'pullin_margins.json',
            )
        else:
            print(
                'acm-bench pullin: flux (default), shaped with runner sensing, shaped with '
                'the fixed limit; one line per case as it finishes',
                flush=True,
            )
            res, table, path = bench_pullin(log=log), pullin_table, out / 'pullin.json'
        path.write_text(json.dumps(res, indent=2))
        print()
        print(table(res))
        print(f'\n({time.monotonic() - t0:.0f} s)')
        print(f'wrote {path}')
        return 0
    if args.cmd == 'control':
        if args.long_idle < 0:
            print(
                f'acm-bench: --long-idle {args.long_idle:g}: expected 0 (skip) or a time > 0 s',
                file=sys.stderr,
            )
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
        res = bench_control(
            modes=modes, long_idle_s=args.long_idle, log=lambda m: print(m, flush=True)
        )
        (out / 'control.json').write_text(json.dumps(res, indent=2))
        print()
        print(_control_table(res, modes))
        print(f'\n({time.monotonic() - t0:.0f} s; "snap": the runner hit a pole face)')
        wrote = [out / 'control.json']
        track = plot_runup_track(res, modes, out / 'runup_order_track.png')
        if track is not None:
            wrote.append(track)
        print('wrote ' + ', '.join(str(q) for q in wrote))
        return 0
    try:
        res = bench_plant(
            scenario=args.scenario, duration_s=args.duration, out=out, rpm=args.rpm, full=args.full
        )
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        print(f'acm-bench: {exc}', file=sys.stderr)
        return 1
    stem = 'graph' if args.full else 'plant'
    (out / f'{stem}.json').write_text(json.dumps(res, indent=2))
    graph = 'full graph' if args.full else 'engine_sim + mount_sim'
    print(
        f'| graph | scenario | sim time | wall | sim/wall | deadline misses |\n'
        f'|---|---|---|---|---|---|\n'
        f'| {graph} | {res["scenario"]} | {res["sim_time_s"]:.1f} s | '
        f'{res["loop_wall_s"]:.2f} s | {res["realtime_factor"]:.1f}x | '
        f'{res["deadline_misses"]} |\n'
    )
    ref = res['machine_reference']
    print(
        f'machine reference: 2e6 Python loop turns {ref["python_loop_s"]:.3f} s, mount plant '
        f'core over 0.2 s of sim time {ref["plant_core_s"]:.3f} s\n'
    )
    print('| node | CPU [s] | peak RSS [MB] |\n|---|---|---|')
    for name, n in res['nodes'].items():
        print(f'| {name} | {n["cpu_s"]:.2f} | {n["peak_rss_mb"]:.0f} |')
    print(f'\nwrote {out / (stem + ".json")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
