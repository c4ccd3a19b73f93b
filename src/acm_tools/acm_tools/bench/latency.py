"""``acm-bench latency``: wall-clock latency from a CAS block to its coil command, from a bag."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from acm_tools.bench.common import add_out, error, out_folder

__all__ = ['SIM_CLOCK_BEFORE_NS', 'add_parser', 'bench_latency', 'latency_stats', 'run']

#: Log times below this are a sim clock (it starts at 0), not the wall clock [ns].
SIM_CLOCK_BEFORE_NS = 10**17


def bench_latency(bag: Path) -> dict:
    """Wall-clock latency from a CAS block to the coil command computed from it.

    From a bag recorded on the wall clock with receive-time stamps (``record``
    without ``--sync``, its default stamps; ``acm-demo --bag-clock wall``) that
    holds ``/engine/cas`` and ``/acm/coil_command``: for each block end, the
    command stamped with it against the CAS block whose window ends there, both
    as the recorder received them.

    Raises
    ------
    BagError
        The bag cannot be read, lacks the topics, or its log times are sim time
        (``record --sync``, custom data ``acm_tools.clock: sim``) or header
        stamps: they hold no wall-clock delay.
    """

    from acm_bag.errors import BagError
    from acm_bag.replay import BagSource

    cas, cmd = {}, {}
    with BagSource(bag) as src:
        clock = src.custom_data.get('acm_tools.clock')
        # Older bags do not say; a log time before 1973 is a sim clock started at 0.
        if clock == 'sim' or (clock is None and 0 < src.start_ns < SIM_CLOCK_BEFORE_NS):
            raise BagError(
                f'{src.path}: its log times are sim time (recorded with --sync); the latency '
                'needs a wall-clock bag (record without --sync, acm-demo --bag-clock wall)'
            )
        if src.custom_data.get('acm_tools.timestamps') == 'header':
            raise BagError(
                f'{src.path}: its log times are the header stamps (--stamp header); the '
                'latency needs receive times'
            )
        topics = ('/engine/cas', '/acm/coil_command')
        src.require(topics, why='the latency pairs a CAS block with its command')
        for m in src.messages(topics):
            msg = src.decode(m)
            if m.topic == '/engine/cas':
                cas[msg.window_end_ns] = m.log_time_ns
            else:
                cmd[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = (
                    m.log_time_ns
                )
    res = latency_stats(cas, cmd)
    if res is None:
        raise BagError(f'{bag}: no /engine/cas block with a matching /acm/coil_command')
    return res


def latency_stats(cas: dict[int, int], cmd: dict[int, int]) -> dict | None:
    """Blocks, median, 99th percentile and largest latency [ms] of the paired blocks.

    ``cas``: CAS window end -> receive time [ns]; ``cmd``: command stamp (the block end it
    was computed after) -> receive time [ns]. None when no block has both.
    """
    import numpy as np

    lat = np.array([cmd[k] - cas[k] for k in cas if k in cmd]) * 1e-6
    if len(lat) == 0:
        return None
    return {
        'blocks': len(lat),
        'median_ms': float(np.median(lat)),
        'p99_ms': float(np.percentile(lat, 99)),
        'max_ms': float(lat.max()),
    }


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench latency`` (its options) with the top parser's ``subparsers``."""
    la = subparsers.add_parser('latency', help='CAS block to coil command, from a recorded bag')
    la.add_argument('bag', type=Path, help='wall-clock bag with /engine/cas and /acm/coil_command')
    add_out(la)
    la.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench latency`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    from acm_bag.errors import BagError

    try:
        res = bench_latency(args.bag)
    except BagError as exc:
        error(str(exc))
        return 2
    (out / 'latency.json').write_text(json.dumps(res, indent=2))
    print(
        f'CAS block -> coil command over {res["blocks"]} blocks: median '
        f'{res["median_ms"]:.1f} ms, 99th percentile {res["p99_ms"]:.1f} ms, '
        f'max {res["max_ms"]:.1f} ms (wall clock, as the recorder received them)'
    )
    return 0
