"""``acm-bench latency``: wall-clock latency from a CAS block to its coil command, from a bag."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from acm_tools.bench.common import add_out, error, out_folder

__all__ = ['add_parser', 'bench_latency', 'run']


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


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench latency`` (its options) with the top parser's ``subparsers``."""
    la = subparsers.add_parser('latency', help='CAS block to coil command, from a recorded bag')
    la.add_argument('bag', type=Path, help='bag with /engine/cas and /acm/coil_command')
    add_out(la)
    la.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench latency`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    try:
        res = bench_latency(args.bag)
    except (RuntimeError, OSError, ValueError) as exc:
        error(str(exc))
        return 1
    (out / 'latency.json').write_text(json.dumps(res, indent=2))
    print(
        f'CAS block -> coil command over {res["blocks"]} blocks: median '
        f'{res["median_ms"]:.1f} ms, 99th percentile {res["p99_ms"]:.1f} ms, '
        f'max {res["max_ms"]:.1f} ms (wall clock, as the recorder received them)'
    )
    return 0
