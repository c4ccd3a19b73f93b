"""``write_report``: the report folder, written whole or not at all."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from acm_bag.errors import OutputExistsError
from acm_tools.report.model import OUTPUT_FILES, BagReport
from acm_tools.report.plots import plot_figures
from acm_tools.report.summary import summary_md, write_frames_csv, write_frf_csv

__all__ = ['write_report']


def write_report(rep: BagReport, out: os.PathLike | str) -> list[Path]:
    """Write figures, ``summary.md``, ``report.json`` and ``frames.csv`` into ``out``.

    Everything goes to a temporary folder first and is moved into ``out`` only
    when complete; files of an earlier report that this one does not make are
    removed.

    Raises
    ------
    OutputExistsError
        ``out`` exists and is not a directory.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f'{out}: exists and is not a directory')
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f'.{out.name}.partial-{os.getpid()}'
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        made = plot_figures(rep, tmp)
        write_frames_csv(rep, tmp / 'frames.csv')
        tables = ['frames.csv', *(['frf.csv'] if write_frf_csv(rep, tmp / 'frf.csv') else [])]
        (tmp / 'report.json').write_text(
            json.dumps(rep.numbers(), indent=2) + '\n', encoding='utf-8'
        )
        (tmp / 'summary.md').write_text(summary_md(rep, made), encoding='utf-8')
        files = [*made, *tables, 'report.json', 'summary.md']
        if not out.exists():
            os.rename(tmp, out)
        else:
            for name in OUTPUT_FILES:
                if name not in files and (out / name).exists():
                    (out / name).unlink()
            for name in files:  # summary.md last: it marks a complete report
                os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / f for f in files]
