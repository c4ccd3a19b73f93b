"""``acm-sample-bags OUT_DIR``: record the sample bags of ``bags/`` with the simulator.

* ``vehicle_idle_d``: 5 s at 750 rev/min idle in D; pulses and engine-side
  motion only (what a vehicle recording holds), no control;
* ``vehicle_runup``: the 800 to 3000 rev/min run-up in 10 s, same topics;
* ``closed_loop_idle``: 4 s of the closed loop at idle, the ACM off for the
  first 2 s and on for the last 2 s, with the lab and amplifier signals.

Every run is the sim-time graph with ``record --sync`` as a participant, so
the bags are complete and the same seed gives the same bags.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from acm_tools.graph_runner import GraphRunner

__all__ = ['VEHICLE_TOPICS', 'main']

VEHICLE_TOPICS = ('/engine/cas', '/engine/cam', '/lab/engine_displacement',
                  '/vehicle/engine_state')
CLOSED_LOOP_TOPICS = (*VEHICLE_TOPICS, '/lab/transmitted_force', '/lab/runner_displacement',
                      '/acm/harmonic', '/acm/coil_sense', '/engine/crank_state', '/diagnostics')


def _record(out: Path, name: str, *, scenario: str, duration_s: float, topics, closed_loop):
    bag = out / name
    if bag.exists():
        shutil.rmtree(bag)
    runner = GraphRunner(out / 'logs' / name)
    try:
        runner.start('acm_tools', 'record', args=[str(bag), '--sync', '--topics', *topics])
        names = ['record']
        if closed_loop:
            runner.start('acm_plant_sim', 'mount_sim')
            runner.start('acm_estimator', 'estimator')
            runner.start('acm_controller', 'controller', '-p', f'enable_at_s:={duration_s / 2}')
            names += ['mount_sim', 'estimator', 'controller']
        plist = '[' + ','.join(f"'{n}'" for n in names) + ']'
        engine = runner.start('acm_plant_sim', 'engine_sim', '-p', f'scenario:={scenario}',
                              '-p', f'duration_s:={duration_s}', '-p', f'participants:={plist}',
                              '-p', 'settle_s:=1.0')
        rc = runner.wait(engine, timeout_s=duration_s * 60 + 120)
    finally:
        codes = runner.stop()
    if rc != 0 or any(c not in (0, None) for c in codes.values()):
        raise RuntimeError(f'{name}: a node failed ({codes}); logs in {out / "logs" / name}')
    size = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
    print(f'wrote {bag} ({size:.1f} MB)')


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-sample-bags`` console script."""
    p = argparse.ArgumentParser(prog='acm-sample-bags', description=__doc__.splitlines()[0])
    p.add_argument('out', nargs='?', default='bags', help='folder for the bags (default: bags)')
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        _record(out, 'vehicle_idle_d', scenario='idle_d', duration_s=5.0,
                topics=VEHICLE_TOPICS, closed_loop=False)
        _record(out, 'vehicle_runup', scenario='runup', duration_s=10.5,
                topics=VEHICLE_TOPICS, closed_loop=False)
        _record(out, 'closed_loop_idle', scenario='idle_d', duration_s=4.0,
                topics=CLOSED_LOOP_TOPICS, closed_loop=True)
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        print(f'acm-sample-bags: {exc}', file=sys.stderr)
        return 1
    shutil.rmtree(out / 'logs', ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
