"""``acm-bench readme``: the headline table of ``acm-bench summary`` into README.md.

The command around :func:`acm_tools.readme_results.update_readme`: it replaces the README's
results section by the ``summary_readme.md`` of the benchmark folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from acm_tools.bench.common import add_out, error

__all__ = ['add_parser', 'run']


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench readme`` (its options) with the top parser's ``subparsers``."""
    rd = subparsers.add_parser(
        'readme',
        help="write the headline table into README.md's results "
        'section (from summary_readme.md of acm-bench summary)',
    )
    add_out(rd, 'the folder acm-bench summary wrote')
    rd.add_argument('--readme', type=Path, default=Path('README.md'), help='the README to edit')
    rd.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench readme`` with the parsed ``args``; the exit code."""
    from acm_tools.readme_results import ReadmeError, update_readme

    out = Path(args.out)
    try:
        path = update_readme(args.readme, out)
    except ReadmeError as exc:
        error(str(exc))
        return 2
    print(f'wrote the results section of {path} from {out / "summary_readme.md"}')
    return 0
