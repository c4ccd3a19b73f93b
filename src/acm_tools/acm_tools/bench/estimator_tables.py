"""The result of ``acm-bench estimator`` as Markdown tables (:func:`markdown_table`)."""

from __future__ import annotations

import math

from acm_tools.bench.estimator import LOCK_PHASES, TINY

__all__ = ['geometry_table', 'markdown_table', 'wheels_table']


def _avg_label(seg) -> str:
    if seg is None:
        return 'one window'
    if seg == 'all':
        return 'whole interval'
    return f'{seg:g} s'


def markdown_table(res: dict) -> str:
    """The figures of :func:`acm_tools.bench.estimator.bench_estimator` as Markdown tables."""
    s = res['settings']
    lines = [
        f'Estimator accuracy against the load-cell truth (order {s["order"]:g}, '
        f'{s["window_deg"]:g} deg windows, {s["timer_resolution_ns"] / 1000:g} us timer, '
        f'tooth errors {s["tooth_pitch_error_std_deg"]:g} deg std; steady points judged '
        f'from {s["settle_s"]:g} s for {s["measure_s"]:g} s). Errors over the segments: '
        'bias (mean) / RMS / 95th percentile; complex error |F_e - F_t| / |F_t|. '
        f'Goal: {s["goals"]["amplitude_pct"]:g} % and {s["goals"]["phase_deg"]:g} deg. '
        "Truth spread: RMS of the segments' truth about the whole-interval truth (the "
        "firing order's own variation).",
        '',
        '| operating point | tooth table | averaging | segments | span [s] | amplitude [N] '
        '| amplitude error [%] | phase error [deg] | complex error RMS / p95 [%] '
        '| p95 within goal | truth spread [% / deg] |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, rows in row.get('accuracy', {}).items():
            for r in rows:
                lines.append(
                    f'| {name} | {v} | {_avg_label(r["averaging_s"])} | {r["segments"]} | '
                    f'{r["mean_span_s"]:.3f} | {r["true_amplitude_n"]:.2f} | '
                    f'{r["amplitude_bias_pct"]:+.2f} / {r["amplitude_rms_pct"]:.2f} / '
                    f'{r["amplitude_p95_pct"]:.2f} | {r["phase_bias_deg"]:+.2f} / '
                    f'{r["phase_rms_deg"]:.2f} / {r["phase_p95_deg"]:.2f} | '
                    f'{r["complex_rms_pct"]:.2f} / {r["complex_p95_pct"]:.2f} | '
                    f'{"yes" if r["meets_goal_p95"] else "no"} | '
                    f'{r["truth_spread"]["amplitude_rms_pct"]:.2f} / '
                    f'{r["truth_spread"]["phase_rms_deg"]:.2f} |'
                )
    ru = [(n, r) for n, r in res['points'].items() if 'runup' in r]
    if ru:
        lines += [
            '',
            f'Run-up tracking, {s["goals"]["runup_phase_deg"]:g} deg goal: phase and '
            f'amplitude over the frames with |F_t| >= {TINY:g} x median |F_t|; complex '
            'error |F_e - F_t| over all frames, relative to max(|F_t|, median |F_t|) '
            '(relative where the force is above its typical amplitude, against the '
            'typical one near the gas / inertia cancellation) and to the median alone. '
            'rpm: mean true speed of the frame.',
            '',
            '| run-up | tooth table | averaging | frames (judged) | median / min '
            'amplitude [N] (min at rpm) | phase error max / RMS [deg] (worst at rpm) '
            '| amplitude error RMS / max [%] | complex / typical max / RMS [%] '
            '(worst at rpm) | complex / median max / RMS [%] | within goal |',
            '|---|---|---|---|---|---|---|---|---|---|',
        ]
        for name, row in ru:
            for v, d in row['runup'].items():
                for key, lab in (('frames', '0.2 s frames'), ('single', 'one window')):
                    r = d[key]
                    lines.append(
                        f'| {name} | {v} | {lab} | {r["segments"]} '
                        f'({r["segments_phase_judged"]}) | {r["median_amplitude_n"]:.2f} / '
                        f'{r["min_amplitude_n"]:.2f} ({r["rpm_min_amplitude"]:.0f}) | '
                        f'{r["phase_max_deg"]:.2f} / {r["phase_rms_deg"]:.2f} '
                        f'({r["phase_worst_rpm"]:.0f}) | {r["amplitude_rms_pct"]:.2f} / '
                        f'{r["amplitude_max_pct"]:.2f} | {r["complex_vs_typical_max_pct"]:.2f} / '
                        f'{r["complex_vs_typical_rms_pct"]:.2f} ({r["complex_worst_rpm"]:.0f}) | '
                        f'{r["complex_vs_median_max_pct"]:.2f} / '
                        f'{r["complex_vs_median_rms_pct"]:.2f} | '
                        f'{"yes" if r["meets_goal"] else "no"} |'
                    )
    lines += [
        '',
        f'Lock: first CAS edge to the end of the block giving the first valid '
        f'estimate, in engine cycles (720 deg); goal {s["goals"]["lock_cycles"]:g}. '
        "'engine_sim start': the run's own start (engine at speed at t = 0, "
        f"cylinder-1 TDC); 'any phase': {LOCK_PHASES} fresh estimators started over "
        'one cycle later in the run.',
        '',
        '| operating point | tooth table | engine_sim start [cycles] | any phase: '
        'median / max [cycles] | faults at start |',
        '|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, lk in row['lock'].items():
            faults = ', '.join(f'{k} {n}' for k, n in lk['start_faults'].items()) or '-'
            lines.append(
                f'| {name} | {v} | {lk["at_start_cycles"]:.2f} | '
                f'{lk["sweep_median_cycles"]:.2f} / {lk["sweep_max_cycles"]:.2f} | '
                f'{faults} |'
            )
    lines += wheels_table(res.get('wheels', []))
    lines += geometry_table(res.get('geometry'))
    la = res.get('load_average', {})
    lines += [
        '',
        'Compute: process_block + latest_at per 10 ms block, wall clock '
        '(time.perf_counter) and CPU time of the thread (time.thread_time); load average '
        f'{la.get("before", math.nan):.1f} before, {la.get("after", math.nan):.1f} after, '
        f'on {la.get("cpus", "?")} CPUs (wall-clock tails include preemption).',
        '',
        '| operating point | tooth table | blocks | wall median / p99 / max [ms] '
        '| CPU median / p99 / max [ms] |',
        '|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, c in row['compute'].items():
            lines.append(
                f'| {name} | {v} | {c["blocks"]} | {c["median_ms"]:.3f} / '
                f'{c["p99_ms"]:.3f} / {c["max_ms"]:.3f} | {c["cpu_median_ms"]:.3f} / '
                f'{c["cpu_p99_ms"]:.3f} / {c["cpu_max_ms"]:.3f} |'
            )
    return '\n'.join(lines)


def _faults(d: dict) -> str:
    return ', '.join(f'{k} {n}' for k, n in d.items()) or '0'


def wheels_table(rows: list[dict]) -> list[str]:
    """Lines of the wheel and timer table (:mod:`acm_tools.bench.estimator_wheels`); [] if none."""
    if not rows:
        return []
    lines = [
        '',
        'Wheels and timers (clean data: every fault is a false one). Table: learned in one '
        'coast-down of that wheel and timer, held against the true tooth errors. Per '
        'operating point, with the learned table / without: faults, valid analysis windows '
        'of the judged interval, phase error of single windows (bias / RMS), the 0.2 s '
        'averages with the learned table (95th percentiles of amplitude and phase error) and '
        'the phase error of the whole interval. Sweep: the decoder alone on more wheels '
        '(seeds 1..) at each point.',
        '',
        '| wheel and timer | table: revs, wheel / left RMS [deg] | operating point '
        '| faults learned / none | valid windows [%] | phase one window, learned '
        '[deg] | phase one window, none [deg] | 0.2 s averages, learned: p95 [%] / [deg] '
        '| phase whole, learned / none [deg] | sweep: faults (wheels with any) |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lr = r['learning']
        tab = f'{lr["revolutions"]}, {lr["wheel_rms_deg"]:.3f} / {lr["residual_rms_deg"]:.4f}'
        for name, p in r['points'].items():
            a, b = p['variants']['learned'], p['variants']['none']
            sw = p.get('sweep')
            sweep = (
                f'{_faults(sw["faults"])} ({sw["wheels_with_faults"]} of {sw["wheels"]}, '
                f'{sw["seconds"]:g} s each)'
                if sw
                else '-'
            )
            lines.append(
                f'| {r["condition"]} | {tab} | {name} | {_faults(p["faults"]["learned"])} / '
                f'{_faults(p["faults"]["none"])} | {a["valid_windows_pct"]:.1f} / '
                f'{b["valid_windows_pct"]:.1f} | {a["single"]["phase_bias_deg"]:+.2f} / '
                f'{a["single"]["phase_rms_deg"]:.2f} | {b["single"]["phase_bias_deg"]:+.2f} / '
                f'{b["single"]["phase_rms_deg"]:.2f} | {_averaged(a)} | '
                f'{a["whole"]["phase_bias_deg"]:+.2f} / '
                f'{b["whole"]["phase_bias_deg"]:+.2f} | {sweep} |'
            )
    return lines


def _averaged(variant: dict) -> str:
    avg = variant.get('averaged')  # (not in the results of earlier versions)
    if not avg:
        return '-'
    return f'{avg["amplitude_p95_pct"]:.1f} / {avg["phase_p95_deg"]:.2f}'


def geometry_table(res: dict | None) -> list[str]:
    """Lines of the second-engine table (:mod:`acm_tools.bench.estimator_geometry`); [] if none."""
    if not res:
        return []
    g = res['engine']
    lines = [
        '',
        f'A second engine (stroke {g["stroke_m"]:g} m, con-rod {g["conrod_length_m"]:g} m, '
        f'reciprocating mass {g["reciprocating_mass_kg"]:g} kg, J0 '
        f'{g["crank_inertia_kg_m2"]:g} kg m^2): its tooth table learned in its coast-down '
        'with its own geometry and with the default geometry (tables '
        f'{res["learning"]["table_difference_rms_deg"]:.4f} deg RMS apart). 0.2 s segments: '
        'the default-geometry estimate against the true-geometry one (mean / largest), and '
        "each against the load-cell truth (the shipped gain map is the default engine's, so "
        "these carry its mismatch), and the estimate with the engine's own gain map, "
        f'calibrated in situ on another car of the model ({len(res["own_map"]["rpm_grid"])} x '
        f'{len(res["own_map"]["load_grid"])} grid nodes, seed {res["own_map"]["seed"]}), '
        'against the truth: bias and 95th percentile, and the 95th percentile of the complex '
        'error in N beside the force to cancel. docs/engine_model.md: why the '
        'coast-down cannot find the geometry itself.',
        '',
        '| operating point | default vs true geometry: amplitude [%] | phase [deg] '
        '| vs truth, true geometry: amplitude bias [%] / phase bias [deg] '
        '| vs truth, default geometry | own map vs truth: amplitude bias / p95 [%] '
        '| phase bias / p95 [deg] | own map: error p95 / true amplitude [N] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for name, p in res['points'].items():
        d, t = p['default_vs_true'], p['vs_truth']
        a, b, o = t['true geometry'], t['default geometry'], t['own map']
        lines.append(
            f'| {name} | {d["amplitude_mean_pct"]:+.2f} / {d["amplitude_max_pct"]:.2f} | '
            f'{d["phase_mean_deg"]:+.2f} / {d["phase_max_deg"]:.2f} | '
            f'{a["amplitude_bias_pct"]:+.1f} / {a["phase_bias_deg"]:+.2f} | '
            f'{b["amplitude_bias_pct"]:+.1f} / {b["phase_bias_deg"]:+.2f} | '
            f'{o["amplitude_bias_pct"]:+.2f} / {o["amplitude_p95_pct"]:.2f} | '
            f'{o["phase_bias_deg"]:+.2f} / {o["phase_p95_deg"]:.2f} | '
            f'{o["error_p95_n"]:.3f} / {o["true_amplitude_n"]:.2f} |'
        )
    return lines
