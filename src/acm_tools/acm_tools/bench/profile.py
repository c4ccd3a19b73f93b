"""``acm-bench profile``: where each node's time goes, per 10 ms block.

Runs the full graph (engine_sim, mount_sim, estimator, controller; idle in D)
with every node under ``cProfile`` on its main thread's CPU clock
(``ACM_PROFILE_DIR``, see :mod:`acm_graph.node_main`), then splits each node's
main-thread CPU into kinds of work by where the code lives:

- ``cores``: the ROS-free physics, estimation and control (``acm_model``, the
  node packages' ``core``), numpy and scipy called from them included;
- ``node glue``: the node modules (building and reading messages, buffering);
- ``block protocol``: :mod:`acm_graph` (sim_sync, diagnostics, message arrays);
- ``messages``: the rosidl-generated Python message classes (constructors and
  field setters, which check every value);
- ``rclpy``: the client library in Python and its C extension (executor,
  publish, take, serialization);
- ``other``: the standard library and the rest.

A function's own time (``tottime``) counts for the kind of its file, except
numpy and scipy, whose time goes to the kind of their caller. Profiling slows
Python code down (every call is timed), so the shares say where the time goes;
the speed itself is what ``acm-bench plant --full`` measures. The DDS threads'
CPU (serialization in C++, transport) is not in the main thread: the table
gives it as the process CPU minus the main thread's.
"""

from __future__ import annotations

import argparse
import json
import pstats
import time
from pathlib import Path

from acm_tools.bench.common import add_out, duration_ok, engine_figures, error, out_folder

__all__ = ['KINDS', 'add_parser', 'bench_profile', 'kind_of', 'run', 'split_profile']

KINDS = ('cores', 'node glue', 'block protocol', 'messages', 'rclpy', 'other')
"""The kinds of work, in the order of the table."""

BLOCK_S = 0.01
NODES = ('engine_sim', 'mount_sim', 'estimator', 'controller')
_PASS_THROUGH = ('/numpy/', '/scipy/')


def kind_of(filename: str, funcname: str = '') -> str | None:
    """The kind of work of code in ``filename`` (None: numpy or scipy, the caller's kind).

    >>> kind_of('/x/src/acm_estimator/acm_estimator/core/decoder.py')
    'cores'
    >>> kind_of('/x/build/acm_msgs/acm_msgs/msg/_coil_command.py')
    'messages'
    >>> kind_of('~', "<method 'publish' of 'rclpy._rclpy_pybind11.Publisher' objects>")
    'rclpy'
    """
    f = filename.replace('\\', '/')
    if f == '~':  # a built-in: by the name of its type or module
        if 'rclpy' in funcname:
            return 'rclpy'
        if 'numpy' in funcname:
            return None
        return 'other'
    if any(p in f for p in _PASS_THROUGH):
        return None
    if '/acm_msgs/' in f:
        return 'messages'
    if '/rclpy/' in f:
        return 'rclpy'
    if '/acm_graph/' in f:
        return 'block protocol'
    if '/acm_model/' in f or '/core/' in f:
        return 'cores'
    if any(f'/{p}/' in f for p in ('acm_plant_sim', 'acm_estimator', 'acm_controller')):
        return 'node glue'
    return 'other'


def split_profile(stats: pstats.Stats, top: int = 8) -> tuple[dict[str, float], list[dict]]:
    """Own time per kind [s] and the ``top`` functions by own time of one profile."""
    raw = stats.stats  # type: ignore[attr-defined]
    kinds = dict.fromkeys(KINDS, 0.0)
    rows = []
    for (filename, line, func), (_cc, nc, tt, _ct, callers) in raw.items():
        kind = kind_of(filename, func)
        if kind is None:  # numpy/scipy: to the kinds of its callers, by their share of calls
            total = sum(c[1] for c in callers.values()) or 1
            for (cf, _cl, cfunc), c in callers.items():
                kinds[kind_of(cf, cfunc) or 'cores'] += tt * c[1] / total
        else:
            kinds[kind] += tt
        where = filename if filename == '~' else f'{Path(filename).name}:{line}'
        rows.append({'function': f'{where} {func}', 'calls': nc, 'own_s': tt})
    rows.sort(key=lambda r: -r['own_s'])
    return kinds, rows[:top]


def bench_profile(*, duration_s: float, out: Path, scenario: str = 'idle_d') -> dict:
    """Run the full graph under the profiler for ``duration_s`` of sim time; the figures."""
    from acm_tools.graph_runner import GraphRunner

    prof_dir = out / 'profile'
    for old in prof_dir.glob('*.prof'):
        old.unlink()
    runner = GraphRunner(out / 'logs')
    runner.env['ACM_PROFILE_DIR'] = str(prof_dir)
    try:
        runner.start('acm_plant_sim', 'mount_sim')
        runner.start('acm_estimator', 'estimator')
        runner.start('acm_controller', 'controller')
        engine = runner.start_time_source('-p', f'scenario:={scenario}', duration_s=duration_s)
        t0 = time.monotonic()
        rc = runner.wait(engine, timeout_s=duration_s * 40 + 120)
        wall = time.monotonic() - t0
    finally:
        runner.stop()
    figures = engine_figures(engine.output())
    if rc != 0 or figures is None:
        raise RuntimeError(f'engine_sim failed (exit {rc}); see {engine.log_path}')
    sim_s, loop_wall_s, misses = figures
    blocks = round(sim_s / BLOCK_S)
    nodes = {}
    for run in runner.nodes:
        path = prof_dir / f'{run.name}.prof'
        if not path.exists():
            raise RuntimeError(f'{run.name} wrote no profile ({path}); see {run.log_path}')
        stats = pstats.Stats(str(path))
        kinds, top = split_profile(stats)
        main_s = sum(kinds.values())
        nodes[run.name] = {
            'main_thread_ms_per_block': 1e3 * main_s / blocks,
            'process_ms_per_block': 1e3 * run.cpu_s / blocks,
            'kinds_ms_per_block': {k: 1e3 * v / blocks for k, v in kinds.items()},
            'top': [dict(r, own_ms_per_block=1e3 * r['own_s'] / blocks) for r in top],
        }
    return {
        'scenario': scenario,
        'sim_time_s': sim_s,
        'blocks': blocks,
        'loop_wall_s': loop_wall_s,
        'process_wall_s': wall,
        'deadline_misses': misses,
        'nodes': nodes,
    }


def profile_table(res: dict) -> str:
    """Markdown: per node, CPU per block by kind of work, then the top functions."""
    head = '| node | ' + ' | '.join(KINDS) + ' | main thread | DDS threads |'
    md = [
        f'Profiled full graph, {res["scenario"]}, {res["sim_time_s"]:.1f} s of sim time '
        f'({res["blocks"]} blocks) in {res["loop_wall_s"]:.1f} s wall under the profiler; '
        'CPU per block [ms] (main thread by kind of work; DDS threads = process CPU minus '
        'main thread).',
        '',
        head,
        '|' + '---|' * (len(KINDS) + 3),
    ]
    for name, n in res['nodes'].items():
        k = n['kinds_ms_per_block']
        other_threads = max(0.0, n['process_ms_per_block'] - n['main_thread_ms_per_block'])
        md.append(
            f'| {name} | '
            + ' | '.join(f'{k[kind]:.2f}' for kind in KINDS)
            + f' | {n["main_thread_ms_per_block"]:.2f} | {other_threads:.2f} |'
        )
    for name, n in res['nodes'].items():
        md += ['', f'{name}: functions with the most own time', '']
        md += ['| function | calls per block | own time per block [ms] |', '|---|---|---|']
        for r in n['top']:
            md.append(
                f'| `{r["function"]}` | {r["calls"] / res["blocks"]:.1f} | '
                f'{r["own_ms_per_block"]:.3f} |'
            )
    return '\n'.join(md) + '\n'


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench profile`` (its options) with the top parser's ``subparsers``."""
    pr = subparsers.add_parser(
        'profile', help='where each node of the full graph spends its CPU, per block'
    )
    pr.add_argument('--duration', type=float, default=5.0, help='sim time to run [s]')
    pr.add_argument('--scenario', default='idle_d')
    add_out(pr)
    pr.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench profile`` with the parsed ``args``; the exit code."""
    if not duration_ok(args.duration):
        return 2
    out = out_folder(args)
    print(f'acm-bench profile: the full graph under cProfile for {args.duration:g} s of sim time')
    try:
        res = bench_profile(duration_s=args.duration, out=out, scenario=args.scenario)
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        error(str(exc))
        return 1
    (out / 'profile.json').write_text(json.dumps(res, indent=2))
    table = profile_table(res)
    (out / 'profile.md').write_text(table)
    print(table)
    print(
        f'wrote {out / "profile.json"}, {out / "profile.md"} and the raw profiles in '
        f'{out / "profile"}'
    )
    return 0
