"""``acm-bench readme``: put the benchmark's headline table into README.md, generated.

The README's results section lies between two marker lines::

    <!-- results:begin ... -->
    ...
    <!-- results:end -->

and is replaced by the ``summary_readme.md`` that ``acm-bench summary`` wrote
into the benchmark folder (it names the commit and date of the run). Nothing
is measured here: a README figure is always a benchmark's output, never
typed by hand.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ['BEGIN', 'END', 'ReadmeError', 'splice']

BEGIN = '<!-- results:begin'
END = '<!-- results:end -->'


class ReadmeError(Exception):
    """A README without the markers, or a benchmark folder without the table."""


def splice(readme_text: str, table_md: str) -> str:
    """``readme_text`` with the text between the result markers replaced by ``table_md``.

    Raises
    ------
    ReadmeError
        When the markers are missing, repeated or out of order.
    """
    lines = readme_text.splitlines(keepends=True)
    begins = [i for i, line in enumerate(lines) if line.lstrip().startswith(BEGIN)]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(begins) != 1 or len(ends) != 1 or ends[0] < begins[0]:
        raise ReadmeError(f'expected one {BEGIN!r} line and, after it, one {END!r} line')
    body = table_md.strip('\n') + '\n'
    return ''.join(lines[: begins[0] + 1]) + body + ''.join(lines[ends[0] :])


def update_readme(readme: Path, bench_dir: Path) -> Path:
    """Rewrite ``readme``'s results section from ``bench_dir/summary_readme.md``."""
    table = bench_dir / 'summary_readme.md'
    if not table.is_file():
        raise ReadmeError(f'{table}: not found; run acm-bench summary --out {bench_dir} first')
    try:
        text = readme.read_text(encoding='utf-8')
    except OSError as exc:
        raise ReadmeError(f'{readme}: cannot read ({exc.strerror})') from None
    new = splice(text, table.read_text(encoding='utf-8'))
    readme.write_text(new, encoding='utf-8')
    return readme
