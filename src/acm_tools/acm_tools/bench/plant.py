"""``acm-bench plant``: the graph's speed, CPU time and memory per node.

Runs engine_sim + mount_sim (``--full``: also the estimator and the controller) as separate
processes on the sim-time block protocol and prints the sim-time / wall-time ratio, CPU time
(in all, and per block over the block loop: without the start-up) and peak resident memory of
each node, as a Markdown table, and writes ``plant.json``
(``graph.json`` with ``--full``) with :func:`~acm_tools.bench.common.machine_reference`.

``--block-s`` runs the block protocol with longer (or shorter) blocks than the 10 ms
default (``graph_20ms.json`` for 20 ms): most of a node's CPU goes to the messages of each
block, not to its numbers, so longer blocks run the graph faster, at the price of a block
more latency in the loop the controller's prediction has to bridge.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from acm_tools.bench.common import (
    add_out,
    duration_ok,
    engine_figures,
    engine_loop_cpu_s,
    error,
    machine_reference,
    out_folder,
)
from acm_tools.graph_runner import GraphRunner

__all__ = ['DEFAULT_BLOCK_S', 'add_parser', 'bench_plant', 'result_stem', 'run']

DEFAULT_BLOCK_S = 0.01
"""engine_sim's default block [s]."""


def bench_plant(
    *,
    scenario: str,
    duration_s: float,
    out: Path,
    rpm: float,
    full: bool = False,
    block_s: float = DEFAULT_BLOCK_S,
) -> dict:
    """Run engine_sim + mount_sim (+ estimator and controller when ``full``) for
    ``duration_s`` of sim time in blocks of ``block_s``; return the figures (with
    :func:`machine_reference`). The controller lengthens its windows to the blocks."""
    reference = machine_reference()
    runner = GraphRunner(out / 'logs')
    try:
        runner.start('acm_plant_sim', 'mount_sim')
        if full:
            runner.start('acm_estimator', 'estimator')
            runner.start('acm_controller', 'controller')
        engine = runner.start_time_source(
            '-p',
            f'scenario:={scenario}',
            '-p',
            f'steady_speed_rpm:={rpm}',
            '-p',
            f'block_s:={block_s}',
            duration_s=duration_s,
        )
        t0 = time.monotonic()
        others = [n for n in runner.nodes if n is not engine]
        # The nodes' CPU when the block loop starts (engine_sim names its participants
        # then): what they spend starting up is not the loop's.
        loop_cpu0: dict[str, float] = {}
        deadline = t0 + duration_s * 20 + 120
        while engine.proc.poll() is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f'engine_sim did not finish; see {engine.log_path}')
            if not loop_cpu0 and 'waiting for [' in engine.output():
                runner.sample()
                loop_cpu0 = {n.name: n.cpu_s for n in others}
            runner.sample()
            time.sleep(0.1)
        rc = engine.proc.returncode
        wall = time.monotonic() - t0
        runner.sample()
    finally:
        codes = runner.stop()
    figures = engine_figures(engine.output())
    if rc != 0 or figures is None:
        raise RuntimeError(f'engine_sim failed (exit {rc}); see {engine.log_path}')
    sim_s, loop_wall_s, misses = figures
    blocks = max(round(sim_s / block_s), 1)
    loop_cpu = {n.name: n.cpu_s - loop_cpu0[n.name] for n in others if n.name in loop_cpu0}
    engine_cpu = engine_loop_cpu_s(engine.output())
    if engine_cpu is not None:
        loop_cpu[engine.name] = engine_cpu
    return {
        'scenario': scenario,
        'block_s': block_s,
        'sim_time_s': sim_s,
        'loop_wall_s': loop_wall_s,
        'process_wall_s': wall,
        'realtime_factor': sim_s / loop_wall_s,
        'deadline_misses': misses,
        'machine_reference': reference,
        'nodes': {
            n.name: {
                'cpu_s': round(n.cpu_s, 3),
                'loop_cpu_ms_per_block': round(loop_cpu[n.name] * 1e3 / blocks, 3)
                if n.name in loop_cpu
                else None,
                'peak_rss_mb': round(n.peak_rss_bytes / 2**20, 1),
                'exit_code': codes.get(n.name),
            }
            for n in runner.nodes
        },
    }


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench plant`` (its options) with the top parser's ``subparsers``."""
    pl = subparsers.add_parser('plant', help='sim-time / wall-time ratio, CPU and memory per node')
    pl.add_argument('--scenario', default='idle_d')
    pl.add_argument('--rpm', type=float, default=1500.0, help='speed of the steady scenario')
    pl.add_argument('--duration', type=float, default=10.0, help='sim time to run [s]')
    add_out(pl)
    pl.add_argument(
        '--full', action='store_true', help='the full graph: also estimator and controller'
    )
    pl.add_argument(
        '--block-s',
        type=float,
        default=DEFAULT_BLOCK_S,
        help='block length of the sim-time protocol [s] (engine_sim block_s); results in '
        'graph_<ms>ms.json unless 0.01',
    )
    pl.set_defaults(run=run)


def result_stem(full: bool, block_s: float) -> str:
    """``graph`` / ``plant``, with ``_<ms>ms`` for another block than the default."""
    stem = 'graph' if full else 'plant'
    return stem if block_s == DEFAULT_BLOCK_S else f'{stem}_{block_s * 1e3:g}ms'


def run(args: argparse.Namespace) -> int:
    """``acm-bench plant`` with the parsed ``args``; the exit code."""
    if not duration_ok(args.duration):
        return 2
    if not 0.001 <= args.block_s <= 0.1:
        error(f'--block-s {args.block_s:g}: expected a block of 0.001-0.1 s')
        return 2
    out = out_folder(args)
    try:
        res = bench_plant(
            scenario=args.scenario,
            duration_s=args.duration,
            out=out,
            rpm=args.rpm,
            full=args.full,
            block_s=args.block_s,
        )
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        error(str(exc))
        return 1
    stem = result_stem(args.full, args.block_s)
    (out / f'{stem}.json').write_text(json.dumps(res, indent=2))
    graph = 'full graph' if args.full else 'engine_sim + mount_sim'
    print(
        f'| graph | scenario | block | sim time | wall | sim/wall | deadline misses |\n'
        f'|---|---|---|---|---|---|---|\n'
        f'| {graph} | {res["scenario"]} | {args.block_s * 1e3:g} ms | '
        f'{res["sim_time_s"]:.1f} s | {res["loop_wall_s"]:.2f} s | '
        f'{res["realtime_factor"]:.1f}x | {res["deadline_misses"]} |\n'
    )
    ref = res['machine_reference']
    print(
        f'machine reference: 2e6 Python loop turns {ref["python_loop_s"]:.3f} s, mount plant '
        f'core over 0.2 s of sim time {ref["plant_core_s"]:.3f} s\n'
    )
    print('| node | CPU [s] | CPU per block in the loop [ms] | peak RSS [MB] |\n|---|---|---|---|')
    for name, n in res['nodes'].items():
        per = n.get('loop_cpu_ms_per_block')
        per_text = '-' if per is None else f'{per:.2f}'
        print(f'| {name} | {n["cpu_s"]:.2f} | {per_text} | {n["peak_rss_mb"]:.0f} |')
    print(f'\nwrote {out / (stem + ".json")}')
    return 0
