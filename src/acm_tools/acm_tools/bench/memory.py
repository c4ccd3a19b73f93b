"""``acm-bench memory``: resident memory of every node over a long closed-loop run.

The goal (issue #7): each node under 150 MB RSS, and flat over a 10-minute
run. This runs the full graph like ``acm-bench plant --full`` (engine_sim in
``idle_d``, mount_sim, estimator, controller with the ACM on) for
``duration_s`` of sim time (default 600 s), samples each node's memory every
few wall seconds with psutil and reports per node:

- RSS after warm-up (the sample nearest ``warmup_fraction`` of the sim time),
  at the end of the run, and the peak over the process's life (start-up
  included, as ``acm-bench plant`` reports it);
- the growth: the least-squares slope of RSS over the second half of the run
  in MB per 10 minutes of sim time. The run is called *flat* when that slope
  is below :data:`FLAT_MB_PER_10MIN` (2 MB per 10 min);
- USS and PSS at the end: RSS counts every mapped page of the shared
  libraries (libllvmlite, libfastrtps, libpython ...) in full in each
  process; USS is what the process alone holds (freed when it exits), PSS
  its fair share of the shared pages.

Sim time of a sample is interpolated linearly between the engine's log
lines at the start and the end of its block loop (the graph runs at a near
constant sim/wall ratio); samples before the first block (imports, DDS
discovery) have no sim time and count only for the peak.

Writes ``memory.json`` (summary) and ``memory_samples.csv`` (all samples).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from acm_tools.bench.common import add_out, duration_ok, engine_figures, error, out_folder

__all__ = [
    'FLAT_MB_PER_10MIN',
    'GOAL_MB',
    'add_parser',
    'growth_mb_per_10min',
    'memory_table',
    'run',
    'run_memory',
    'sim_time_map',
    'summarize_node',
    'write_outputs',
]

GOAL_MB = 150.0
"""Issue #7: RSS of each node below this [MB]."""

FLAT_MB_PER_10MIN = 2.0
"""A node is flat when its fitted RSS growth over the second half is below this [MB/10 min]."""

MB = 2**20
_START = re.compile(r'\[(\d+(?:\.\d+)?)\] \[engine_sim\]: engine_sim: scenario')
_END = re.compile(r'\[(\d+(?:\.\d+)?)\] \[engine_sim\]: engine_sim: simulated ([0-9.]+) s in')


def growth_mb_per_10min(t_s: Sequence[float], v_mb: Sequence[float]) -> float:
    """Least-squares slope of ``v_mb`` over ``t_s``, in MB per 600 s.

    ``nan`` with fewer than 3 samples or no spread in time.
    """
    n = len(t_s)
    if n != len(v_mb):
        raise ValueError(f'{n} times but {len(v_mb)} values')
    if n < 3:
        return math.nan
    tm = sum(t_s) / n
    vm = sum(v_mb) / n
    stt = sum((t - tm) ** 2 for t in t_s)
    if stt <= 0.0:
        return math.nan
    stv = sum((t - tm) * (v - vm) for t, v in zip(t_s, v_mb, strict=True))
    return 600.0 * stv / stt


def summarize_node(
    samples: Sequence[tuple[float | None, float]],
    *,
    duration_s: float,
    warmup_fraction: float = 0.1,
    flat_mb_per_10min: float = FLAT_MB_PER_10MIN,
) -> dict:
    """Figures of one node from ``(sim_s or None, rss_mb)`` samples.

    ``warmup_rss_mb``: the sample nearest ``warmup_fraction * duration_s``;
    ``end_rss_mb``: the last sample with a sim time; ``peak_rss_mb``: the
    largest of all; ``growth_mb_per_10min``: the slope over the samples with
    sim time at or after half the duration (:func:`growth_mb_per_10min`);
    ``flat``: that slope below ``flat_mb_per_10min`` (``None`` when it could
    not be fitted); ``under_goal``: the peak below :data:`GOAL_MB`.
    """
    if not samples:
        raise ValueError('no samples')
    timed = [(t, v) for t, v in samples if t is not None]
    peak = max(v for _, v in samples)
    out = {
        'samples': len(samples),
        'peak_rss_mb': peak,
        'under_goal': peak < GOAL_MB,
        'warmup_rss_mb': None,
        'end_rss_mb': None,
        'growth_mb_per_10min': None,
        'flat': None,
    }
    if not timed:
        return out
    t_warm = warmup_fraction * duration_s
    out['warmup_rss_mb'] = min(timed, key=lambda s: abs(s[0] - t_warm))[1]
    out['end_rss_mb'] = timed[-1][1]
    late = [(t, v) for t, v in timed if t >= 0.5 * duration_s]
    g = growth_mb_per_10min([t for t, _ in late], [v for _, v in late])
    if not math.isnan(g):
        out['growth_mb_per_10min'] = g
        out['flat'] = g < flat_mb_per_10min
    return out


def sim_time_map(
    engine_log: str, *, duration_s: float, first_epoch: float, last_epoch: float
) -> Callable[[float], float | None]:
    """Wall-clock epoch -> sim time [s] of the run, from the engine's log lines.

    Linear between the loop's start line (sim 0) and its end line (the sim
    time it reports); before the start: ``None``; after the end: the end
    time. Without those lines, linear from ``first_epoch`` to ``last_epoch``.
    """
    m0, m1 = _START.search(engine_log), _END.search(engine_log)
    if m0 and m1 and float(m1.group(1)) > float(m0.group(1)):
        e0, e1, sim_end = float(m0.group(1)), float(m1.group(1)), float(m1.group(2))
    else:
        e0, e1, sim_end = first_epoch, max(last_epoch, first_epoch + 1e-9), duration_s
    rate = sim_end / (e1 - e0)

    def to_sim(epoch: float) -> float | None:
        if epoch < e0:
            return None
        return min(sim_end, (epoch - e0) * rate)

    return to_sim


def _sample(proc) -> tuple[float, float, float] | None:
    """(RSS, USS, PSS) of a psutil process [MB], or ``None`` when it is gone."""
    import psutil

    try:
        m = proc.memory_full_info()
    except psutil.Error:
        return None
    return m.rss / MB, m.uss / MB, m.pss / MB


def run_memory(
    *,
    duration_s: float = 600.0,
    out: Path,
    scenario: str = 'idle_d',
    sample_period_s: float = 3.0,
    warmup_fraction: float = 0.1,
    flat_mb_per_10min: float = FLAT_MB_PER_10MIN,
    env: Mapping[str, str] | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Run the full graph closed loop for ``duration_s`` of sim time and sample memory."""
    from acm_tools.graph_runner import GraphRunner

    runner = GraphRunner(out / 'logs')  # its domain is reserved, never shared with another graph
    return _run_graph(
        runner,
        duration_s=duration_s,
        scenario=scenario,
        sample_period_s=sample_period_s,
        warmup_fraction=warmup_fraction,
        flat_mb_per_10min=flat_mb_per_10min,
        env=env,
        log=log,
    )


def _warnings(text: str, keep: int = 5) -> dict:
    lines = [ln for ln in text.splitlines() if ln.startswith(('[WARN]', '[ERROR]', '[FATAL]'))]
    return {'count': len(lines), 'first': lines[:keep]}


def _run_graph(
    runner, *, duration_s, scenario, sample_period_s, warmup_fraction, flat_mb_per_10min, env, log
) -> dict:
    import psutil

    runner.env.update(env or {})
    rows: list[tuple[str, float, float, float, float]] = []  # (node, epoch, rss, uss, pss)
    t_begin = time.monotonic()
    try:
        runner.start('acm_plant_sim', 'mount_sim')
        runner.start('acm_estimator', 'estimator')
        runner.start('acm_controller', 'controller', '-p', 'enable:=true')
        engine = runner.start_time_source('-p', f'scenario:={scenario}', duration_s=duration_s)
        procs = {n.name: psutil.Process(n.proc.pid) for n in runner.nodes}
        deadline = time.monotonic() + duration_s * 20 + 120
        next_log = time.monotonic() + 60.0
        while engine.proc.poll() is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f'engine_sim did not finish within {duration_s * 20 + 120:g} s')
            if runner.failed():
                bad = ', '.join(
                    f'{n.name} (exit {n.proc.returncode}, {n.log_path})' for n in runner.failed()
                )
                raise RuntimeError(f'node failed during the run: {bad}')
            runner.sample()
            now = time.time()
            for n in runner.nodes:
                s = _sample(procs[n.name]) if n.proc.poll() is None else None
                if s is not None:
                    rows.append((n.name, now, *s))
            if time.monotonic() >= next_log:
                next_log += 60.0
                cur = {r[0]: r[2] for r in rows[-len(runner.nodes) :]}
                log(
                    f'  {time.monotonic() - t_begin:5.0f} s wall: '
                    + ', '.join(f'{k} {v:.0f} MB' for k, v in cur.items())
                )
            time.sleep(sample_period_s)
        rc = engine.proc.returncode
    finally:
        codes = runner.stop()
    wall = time.monotonic() - t_begin
    text = engine.output()
    figures = engine_figures(text)
    if rc != 0 or figures is None:
        raise RuntimeError(f'engine_sim failed (exit {rc}); see {engine.log_path}')
    sim_s, loop_wall_s, misses = figures
    to_sim = sim_time_map(
        text,
        duration_s=duration_s,
        first_epoch=rows[0][1] if rows else 0.0,
        last_epoch=rows[-1][1] if rows else 1.0,
    )
    samples = [(node, to_sim(epoch), rss, uss, pss) for node, epoch, rss, uss, pss in rows]
    nodes = {}
    for n in runner.nodes:
        mine = [s for s in samples if s[0] == n.name]
        if not mine:
            continue
        fig = summarize_node(
            [(s[1], s[2]) for s in mine],
            duration_s=sim_s,
            warmup_fraction=warmup_fraction,
            flat_mb_per_10min=flat_mb_per_10min,
        )
        # the runner's own sampling (every process, also its last moments) for the peak
        fig['peak_rss_mb'] = max(fig['peak_rss_mb'], n.peak_rss_bytes / MB)
        fig['under_goal'] = fig['peak_rss_mb'] < GOAL_MB
        timed = [s for s in mine if s[1] is not None]
        fig['end_uss_mb'] = timed[-1][3] if timed else None
        fig['end_pss_mb'] = timed[-1][4] if timed else None
        fig['cpu_s'] = round(n.cpu_s, 1)
        fig['exit_code'] = codes.get(n.name)
        nodes[n.name] = fig
    return {
        'scenario': scenario,
        'controller': 'enabled from the start (enable:=true, enable_at_s -1)',
        'sim_time_s': sim_s,
        'loop_wall_s': loop_wall_s,
        'process_wall_s': round(wall, 1),
        'realtime_factor': sim_s / loop_wall_s,
        'deadline_misses': misses,
        'sample_period_s': sample_period_s,
        'warmup_fraction': warmup_fraction,
        'flat_threshold_mb_per_10min': flat_mb_per_10min,
        'goal_mb': GOAL_MB,
        'env': dict(env or {}),
        'ros_domain_id': int(runner.env['ROS_DOMAIN_ID']),
        'log_warnings': {n.name: _warnings(n.output()) for n in runner.nodes},
        'nodes': nodes,
        'samples': samples,
    }


def _f(v, fmt='.0f') -> str:
    return '-' if v is None else format(v, fmt)


def memory_table(res: dict) -> str:
    """Markdown table of :func:`run_memory`'s result, and the verdicts."""
    warm = res['warmup_fraction'] * res['sim_time_s']
    lines = [
        f'| node | RSS at {warm:.0f} s [MB] | RSS at end [MB] | peak RSS [MB] | '
        f'growth, 2nd half [MB/10 min] | USS / PSS at end [MB] | CPU [s] | flat | '
        f'< {res["goal_mb"]:.0f} MB |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for name, n in res['nodes'].items():
        flat = '-' if n['flat'] is None else ('yes' if n['flat'] else '**no**')
        goal = 'yes' if n['under_goal'] else '**no**'
        lines.append(
            f'| {name} | {_f(n["warmup_rss_mb"])} | {_f(n["end_rss_mb"])} | '
            f'{_f(n["peak_rss_mb"])} | {_f(n["growth_mb_per_10min"], "+.2f")} | '
            f'{_f(n["end_uss_mb"])} / {_f(n["end_pss_mb"])} | {n["cpu_s"]:.0f} | '
            f'{flat} | {goal} |'
        )
    nodes = res['nodes'].values()
    flat_all = all(n['flat'] for n in nodes)
    over = [k for k, n in res['nodes'].items() if not n['under_goal']]
    grow = [k for k, n in res['nodes'].items() if not n['flat']]
    lines.append('')
    lines.append(
        f'{res["sim_time_s"]:.0f} s sim in {res["loop_wall_s"]:.0f} s wall '
        f'({res["realtime_factor"]:.2f}x), {res["deadline_misses"]} deadline misses. '
        + (
            'Flat: every node grew less than '
            f'{res["flat_threshold_mb_per_10min"]:g} MB per 10 min over the second half.'
            if flat_all
            else f'NOT flat: {", ".join(grow)} grew {res["flat_threshold_mb_per_10min"]:g} MB per '
            '10 min or more over the second half (or could not be fitted).'
        )
    )
    lines.append(
        f'Goal < {res["goal_mb"]:.0f} MB RSS: '
        + ('met by every node.' if not over else f'missed by {", ".join(over)}.')
    )
    warn = {k: w for k, w in res.get('log_warnings', {}).items() if w['count']}
    if warn:
        first = next(iter(warn.values()))['first'][0]
        lines.append(
            'Disturbed run (a step in memory may come from it): warnings in the logs of '
            + ', '.join(f'{k} ({w["count"]})' for k, w in warn.items())
            + f'; first: {first}'
        )
    return '\n'.join(lines)


def write_outputs(res: dict, out: Path) -> list[Path]:
    """Write ``memory.json`` (without the samples) and ``memory_samples.csv``."""
    out.mkdir(parents=True, exist_ok=True)
    js, cs = out / 'memory.json', out / 'memory_samples.csv'
    js.write_text(json.dumps({k: v for k, v in res.items() if k != 'samples'}, indent=2))
    with cs.open('w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['node', 'sim_s', 'rss_mb', 'uss_mb', 'pss_mb'])
        for node, t, rss, uss, pss in res['samples']:
            w.writerow(
                [node, '' if t is None else f'{t:.2f}', f'{rss:.2f}', f'{uss:.2f}', f'{pss:.2f}']
            )
    return [js, cs]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench memory`` (its options) with the top parser's ``subparsers``."""
    me = subparsers.add_parser('memory', help='RSS per node over a long closed-loop run (flat?)')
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
    add_out(me)
    me.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench memory`` with the parsed ``args``; the exit code."""
    if not duration_ok(args.duration):
        return 2
    out = out_folder(args)
    env = dict(e.split('=', 1) for e in args.env if '=' in e)
    try:
        res = run_memory(
            duration_s=args.duration, out=out, env=env, sample_period_s=args.sample_period
        )
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        error(str(exc))
        return 1
    paths = write_outputs(res, out)
    print()
    print(memory_table(res))
    print(f'\n({res["process_wall_s"]:.0f} s wall)')
    print('wrote ' + ', '.join(str(q) for q in paths))
    return 0
