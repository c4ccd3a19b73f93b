"""``acm-sample-bags OUT_DIR``: record the sample bags of ``bags/`` with the simulator.

* ``vehicle_idle_d``: 5 s at 750 rev/min idle in D; pulses and engine-side
  motion only (what a vehicle recording holds), no control;
* ``vehicle_runup``: the 800 to 3000 rev/min run-up in 10 s, same topics;
* ``closed_loop_idle``: 5 s of the closed loop at idle, the ACM off for the
  first 2 s and on for the last 3 s (its first second on the runner
  sensing's prior margin), with the lab and amplifier signals.

``--only NAME`` records one of them.

Every run is the sim-time graph with ``record --sync`` as a participant, so
the bags are complete and the same seed gives the same bags.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from acm_tools.graph_runner import record_graph

__all__ = ['BAGS', 'VEHICLE_TOPICS', 'main']

VEHICLE_TOPICS = (
    '/engine/cas',
    '/engine/cam',
    '/lab/engine_displacement',
    '/vehicle/engine_state',
)
CLOSED_LOOP_TOPICS = (
    *VEHICLE_TOPICS,
    '/lab/transmitted_force',
    '/lab/runner_displacement',
    '/acm/harmonic',
    '/acm/coil_sense',
    '/engine/crank_state',
    '/diagnostics',
)


BAGS = {
    'vehicle_idle_d': dict(scenario='idle_d', duration_s=5.0, topics=VEHICLE_TOPICS),
    'vehicle_runup': dict(scenario='runup', duration_s=10.5, topics=VEHICLE_TOPICS),
    'closed_loop_idle': dict(
        scenario='idle_d', duration_s=5.0, topics=CLOSED_LOOP_TOPICS, enable_at_s=2.0
    ),
}
"""The sample bags: scenario, sim time [s], topics, and when the ACM comes on [s]."""


def _record(
    out: Path,
    name: str,
    *,
    scenario: str,
    duration_s: float,
    topics,
    enable_at_s: float | None = None,
):
    bag = out / name
    nodes = (
        [
            ('acm_plant_sim', 'mount_sim'),
            ('acm_estimator', 'estimator'),
            ('acm_controller', 'controller', '-p', f'enable_at_s:={enable_at_s}'),
        ]
        if enable_at_s is not None
        else []
    )
    record_graph(
        bag,
        out / 'logs' / name,
        topics=list(topics),
        nodes=nodes,
        engine_args=['-p', f'scenario:={scenario}'],
        duration_s=duration_s,
    )
    size = sum(f.stat().st_size for f in bag.iterdir()) / 2**20
    print(f'wrote {bag} ({size:.1f} MB)')


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-sample-bags`` console script."""
    p = argparse.ArgumentParser(prog='acm-sample-bags', description=__doc__.splitlines()[0])
    p.add_argument('out', nargs='?', default='bags', help='folder for the bags (default: bags)')
    p.add_argument('--only', choices=sorted(BAGS), default=None, help='record this bag only')
    args = p.parse_args(argv)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / '.acm-sample-bags-write-test'
        probe.touch()
        probe.unlink()
    except OSError as exc:
        print(f'acm-sample-bags: {out}: cannot write there ({exc.strerror})', file=sys.stderr)
        return 2
    try:
        for name, spec in BAGS.items():
            if args.only in (None, name):
                _record(out, name, **spec)
    except (RuntimeError, FileNotFoundError, TimeoutError) as exc:
        print(f'acm-sample-bags: {exc}', file=sys.stderr)
        return 1
    shutil.rmtree(out / 'logs', ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
