"""``acm-report BAG``: the command line (argparse) around analyse_bag and write_report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from acm_bag.errors import BagError
from acm_tools.orders import firing_order
from acm_tools.report.analysis import analyse_bag
from acm_tools.report.baseline import baseline_md, compare_with_baseline
from acm_tools.report.model import FORCE_TOPIC, ReportSettings
from acm_tools.report.output import write_report
from acm_tools.report.summary import fmt, stiffness_line, window_lines

__all__ = ['main']


def main(args: list[str] | None = None) -> int:
    """Entry point of ``acm-report``."""
    argv = list(sys.argv[1:] if args is None else args[1:])
    p = argparse.ArgumentParser(
        prog='acm-report', description='Figures and a summary of what the ACM did, from a bag.'
    )
    p.add_argument(
        'bag', type=Path, help='rosbag2 bag directory (MCAP storage), or a plain .mcap file'
    )
    p.add_argument(
        '--out',
        type=Path,
        default=None,
        metavar='DIR',
        help='output folder (default: <BAG>_report beside the bag, without .mcap)',
    )
    p.add_argument(
        '--on-at',
        type=float,
        default=None,
        metavar='S',
        help='ACM on S seconds after the first force sample (default: the first '
        'enabled /acm/coil_command)',
    )
    p.add_argument(
        '--settle',
        type=float,
        default=0.5,
        metavar='S',
        help='seconds after switch-on left out of "on" (default 0.5)',
    )
    p.add_argument(
        '--frame-s',
        type=float,
        default=0.5,
        metavar='S',
        help='analysis frame length (default 0.5)',
    )
    p.add_argument(
        '--long-frame-s',
        type=float,
        default=1.0,
        metavar='S',
        help='frame of the long-run median and worst reduction (default 1)',
    )
    p.add_argument(
        '--cylinders',
        type=int,
        default=4,
        metavar='N',
        help='cylinders of the inline four-stroke engine (default 4)',
    )
    p.add_argument(
        '--namespace',
        default='',
        metavar='NS',
        help='report on the ACM under NS (e.g. /front) in a bag of several',
    )
    p.add_argument(
        '--topic',
        default=FORCE_TOPIC,
        metavar='TOPIC',
        help=f'the chassis force to report on, an acm_msgs/SampledSignal topic [N] (default '
        f'{FORCE_TOPIC}, under --namespace)',
    )
    p.add_argument(
        '--baseline',
        type=Path,
        default=None,
        metavar='OFF_BAG',
        help='a bag of the same scenario and seed with the ACM never on (acm-demo --baseline): '
        'orders 0.5-4, RMS, the roll band and the 1/3-octave bands over the same window '
        '(baseline.md, baseline.json)',
    )
    ns = p.parse_args(argv)
    name = ns.bag.stem if ns.bag.suffix == '.mcap' else ns.bag.name
    out = ns.out if ns.out is not None else ns.bag.parent / f'{name}_report'
    cfg = ReportSettings(
        on_at_s=ns.on_at,
        settle_s=ns.settle,
        frame_s=ns.frame_s,
        long_frame_s=ns.long_frame_s,
        cylinders=ns.cylinders,
        namespace=ns.namespace,
        force_topic=ns.topic,
    )
    try:
        rep = analyse_bag(ns.bag, cfg)
        base = None if ns.baseline is None else compare_with_baseline(ns.bag, ns.baseline, cfg)
        files = write_report(rep, out)
        if base is not None:
            (out / 'baseline.json').write_text(json.dumps(base, indent=2))
            (out / 'baseline.md').write_text(baseline_md(base))
            files += [out / 'baseline.json', out / 'baseline.md']
    except BagError as exc:
        print(f'acm-report: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'acm-report: {exc.filename or out}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    print(
        f'acm-report: {out}: {len(files)} files; firing order '
        f'{fmt(rep.order_reduction_db, ".1f", " dB")}, RMS '
        f'{fmt(rep.rms_reduction_db, ".1f", " dB")}'
    )
    if rep.hardware:
        print(f'  simulated hardware (mount_sim): {rep.hardware}')
    if rep.controller:
        print(f'  controller: {rep.controller}')
    for line in window_lines(rep):
        print(f'  {line}')
    stiff = stiffness_line(rep)
    if stiff:
        print(f'  {stiff}')
    if base is not None:
        firing = next(o for o in base['orders'] if o['order'] == firing_order(ns.cylinders))
        raised = base['raised_bands']
        print(
            f'  against {ns.baseline} over the same {base["frames"]} frames: firing order '
            f'{firing["median_db"]:.1f} dB median / {firing["worst_db"]:.1f} dB worst, RMS '
            f'{base["rms"]["median_db"]:.1f} dB; bands raised: '
            + (', '.join(f'{c:g} Hz' for c in raised) if raised else 'none')
            + ' (baseline.md)'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
