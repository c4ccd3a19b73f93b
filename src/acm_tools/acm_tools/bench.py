"""``acm-bench``: measure the graph's speed and footprint (a benchmark, not a test).

``acm-bench plant`` runs engine_sim + mount_sim as separate processes on the
sim-time block protocol and prints the sim-time / wall-time ratio, CPU time
and peak resident memory of each node, as a Markdown table, and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from acm_tools.graph_runner import GraphRunner

__all__ = ['main']

_RATIO = re.compile(r'simulated ([0-9.]+) s in ([0-9.]+) s wall .*?(\d+) deadline misses')


def _engine_figures(text: str) -> tuple[float, float, int] | None:
    m = _RATIO.search(text)
    if not m:
        return None
    return float(m.group(1)), float(m.group(2)), int(m.group(3))


def bench_plant(*, scenario: str, duration_s: float, out: Path, rpm: float) -> dict:
    """Run engine_sim + mount_sim for ``duration_s`` of sim time; return the figures."""
    runner = GraphRunner(out / 'logs')
    try:
        runner.start('acm_plant_sim', 'mount_sim')
        engine = runner.start(
            'acm_plant_sim', 'engine_sim', '-p', f'scenario:={scenario}',
            '-p', f'steady_speed_rpm:={rpm}', '-p', f'duration_s:={duration_s}',
            '-p', "participants:=['mount_sim']")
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
        'nodes': {n.name: {'cpu_s': round(n.cpu_s, 3),
                           'peak_rss_mb': round(n.peak_rss_bytes / 2**20, 1),
                           'exit_code': codes.get(n.name)} for n in runner.nodes},
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-bench`` console script."""
    p = argparse.ArgumentParser(prog='acm-bench', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    pl = sub.add_parser('plant', help='engine_sim + mount_sim sim-time / wall-time ratio')
    pl.add_argument('--scenario', default='idle_d')
    pl.add_argument('--rpm', type=float, default=1500.0, help='speed of the steady scenario')
    pl.add_argument('--duration', type=float, default=10.0, help='sim time to run [s]')
    pl.add_argument('--out', default='out/bench', help='output folder')
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        res = bench_plant(scenario=args.scenario, duration_s=args.duration, out=out,
                          rpm=args.rpm)
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        print(f'acm-bench: {exc}', file=sys.stderr)
        return 1
    (out / 'plant.json').write_text(json.dumps(res, indent=2))
    print(f"| graph | scenario | sim time | wall | sim/wall | deadline misses |\n"
          f"|---|---|---|---|---|---|\n"
          f"| engine_sim + mount_sim | {res['scenario']} | {res['sim_time_s']:.1f} s | "
          f"{res['loop_wall_s']:.2f} s | {res['realtime_factor']:.1f}x | "
          f"{res['deadline_misses']} |\n")
    print('| node | CPU [s] | peak RSS [MB] |\n|---|---|---|')
    for name, n in res['nodes'].items():
        print(f"| {name} | {n['cpu_s']:.2f} | {n['peak_rss_mb']:.0f} |")
    print(f'\nwrote {out / "plant.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
