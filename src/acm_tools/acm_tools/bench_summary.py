"""``acm-bench summary``: the benchmark's results side by side, against the goals and the paper.

Reads what the other ``acm-bench`` commands wrote into one folder
(``control.json``, ``pullin.json``, ``estimator.json``, ``stiffness.json``, ``thd.json``,
``graph.json``, ``plant.json``, ``latency.json``, ``memory.json``; whichever are
there) and writes ``summary.md`` and ``summary.json``: one table of the
operating points (firing order and RMS per drive: the flux drive, the
current drives and the FxLMS peer; estimator error, actuator THD), the 60 s
idle per drive, the paper's figures as the reference row, and a list of the
goals with the measured value and whether it is met. The goals are judged
with the default drive, ``flux``; the current drive ``shaped`` is shown
beside it. :func:`readme_table` is the short headline table
(``summary_readme.md``) for a README to include verbatim. Nothing is
measured here; a missing input file leaves its rows out and says so.
"""

from __future__ import annotations

import datetime
import json
import subprocess
from pathlib import Path

from acm_tools.bench import LONG_IDLE_KEY, long_idle_table, operating_points

__all__ = ['readme_table', 'summarize']

MODES = ('flux', 'shaped', 'naive', 'bias', 'fxlms')
DEFAULT = 'flux'
"""The default drive: the goals are judged with it."""
CURRENT = 'shaped'
"""The current drive shown beside it."""
STEADY = ('steady 1500 rpm', 'steady 3000 rpm')
RUNUP = 'run-up 800-3000 rpm'
IDLE = 'idle D 750 rpm'
ROBUST = ('idle, plant +10 %', 'idle, plant -10 %', 'idle, 12 V supply')
PAPER_IDLE_DB = (20.0, 13.0)
"""Lee & Lee, Fig. 18: firing order and RMS reduction at idle [dB]."""


def _load(folder: Path, name: str) -> dict | None:
    path = folder / name
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _goal(rows: list, what: str, measured: str, met: bool | None) -> None:
    rows.append({'goal': what, 'measured': measured, 'met': None if met is None else bool(met)})


def _cell(c: dict, point: str, mode: str) -> dict | None:
    return c.get(point, {}).get(mode)


def _fd(c: dict, point: str, mode: str) -> float | None:
    r = _cell(c, point, mode)
    return None if r is None else float(r['firing_db'])


def _snapped(c: dict, point: str, mode: str) -> bool:
    r = _cell(c, point, mode)
    return bool(r and r['end_stop_steps'])


def _f(x: float | None, unit: str = ' dB') -> str:
    return 'not run' if x is None else f'{x:.1f}{unit}'


def _idle_goals(c: dict, goals: list) -> None:
    idle = c.get(LONG_IDLE_KEY) or {}
    d, s, fx = idle.get(DEFAULT), idle.get(CURRENT), idle.get('fxlms')

    def beside(key: str) -> str:
        parts = [f'{m} {r[key]:.1f} dB' for m, r in ((CURRENT, s), ('fxlms', fx)) if r]
        return f' ({", ".join(parts)})' if parts else ''

    def snap(r: dict) -> str:
        return ' (runner snapped)' if r['end_stop_steps'] else ''

    for what, key, limit in (
        ('firing order at idle >= 30 dB (median 1 s frame over 60 s)', 'firing_db_median', 30.0),
        ('worst 1 s frame >= 25 dB', 'firing_db_worst', 25.0),
        ('RMS at idle >= 13 dB', 'rms_db_median', 13.0),
    ):
        if d is None:
            _goal(
                goals,
                what,
                f'no 60 s idle with {DEFAULT} in control.json (acm-bench control)',
                None,
            )
            continue
        at = ''
        if key == 'firing_db_worst':
            at = f' at {d["worst_frame_s"][0]:.0f}-{d["worst_frame_s"][1]:.0f} s'
        if key == 'rms_db_median':
            at = ', median 1 s frame'
        _goal(
            goals,
            what,
            f'{DEFAULT} {d[key]:.1f} dB{at}{snap(d)}{beside(key)}',
            d[key] >= limit and not d['end_stop_steps'],
        )


def _control_goals(c: dict, goals: list) -> None:
    _idle_goals(c, goals)
    idle = c.get(LONG_IDLE_KEY, {})
    long_rows = [f'{DEFAULT}, {p.removeprefix("idle, ")}' for p in ROBUST]
    if all(k in idle for k in long_rows):
        vals = [
            (
                k.removeprefix(f'{DEFAULT}, '),
                idle[k]['firing_db_median'],
                idle[k]['firing_db_worst'],
                idle[k]['end_stop_steps'],
            )
            for k in long_rows
        ]
        text = ', '.join(
            f'{name}: {med:.1f} (worst {worst:.1f}){" snap" if st else ""}'
            for name, med, worst, st in vals
        )
        cur = ', '.join(_f(_fd(c, p, CURRENT), '') for p in ROBUST if p in c)
        _goal(
            goals,
            'plant +-10 % and 12 V supply: >= 25 dB at idle (median 1 s frame, 60 s)',
            f'{DEFAULT} {text} dB ({CURRENT}, last 2 s of 4.5 s: {cur} dB)',
            all(med >= 25.0 and not st for _, med, _, st in vals),
        )
        rows = []
    else:
        rows = [p for p in ROBUST if p in c]
    if rows:
        vals = [(p, _fd(c, p, DEFAULT), _snapped(c, p, DEFAULT)) for p in rows]
        text = ', '.join(
            f'{p.removeprefix("idle, ")}: {_f(v, "")}{" snap" if sn else ""}' for p, v, sn in vals
        )
        cur = ', '.join(_f(_fd(c, p, CURRENT), '') for p in rows)
        ok = (
            None
            if any(v is None for _, v, _ in vals)
            else all(v >= 25.0 and not sn for _, v, sn in vals)
        )
        _goal(
            goals,
            'plant +-10 % and 12 V supply: >= 25 dB at idle',
            f'{DEFAULT} {text} dB ({CURRENT} {cur} dB)',
            ok,
        )
    pts = [p for p in (RUNUP, *STEADY) if p in c]
    if pts:
        pairs = [(p, _fd(c, p, DEFAULT), _fd(c, p, CURRENT)) for p in pts]
        ok = (
            None
            if any(v is None or w is None for _, v, w in pairs)
            else all(v >= w for _, v, w in pairs)
        )
        _goal(
            goals,
            'run-up and 1500/3000 rpm at least as good as shaped',
            '; '.join(
                f'{p.replace("steady ", "").replace(" 800-3000 rpm", " (mean)")}: '
                f'{_f(v, "")} vs {_f(w, "")} dB'
                for p, v, w in pairs
            ),
            ok,
        )
    for p in STEADY:
        if p not in c:
            continue
        v, fx = _fd(c, p, DEFAULT), _fd(c, p, 'fxlms')
        _goal(
            goals,
            f'{DEFAULT}: firing order >= 25 dB, {p}',
            f'{_f(v)} ({CURRENT} {_f(_fd(c, p, CURRENT))})',
            None if v is None else v >= 25,
        )
        _goal(
            goals,
            f'{DEFAULT} within 3 dB of FxLMS, {p}',
            f'{_f(v, "")} vs {_f(fx)} ({CURRENT} {_f(_fd(c, p, CURRENT))})',
            None if v is None or fx is None else fx - v <= 3.0,
        )
    if RUNUP in c:
        v, fx = _fd(c, RUNUP, DEFAULT), _fd(c, RUNUP, 'fxlms')
        _goal(
            goals,
            f'{DEFAULT}: firing order >= 15 dB through the run-up (mean of 0.2 s frames)',
            f'{_f(v)} ({CURRENT} {_f(_fd(c, RUNUP, CURRENT))})',
            None if v is None else v >= 15.0,
        )
        _goal(
            goals,
            f'{DEFAULT} better than FxLMS in the run-up',
            f'{_f(v, "")} vs {_f(fx)} ({CURRENT} {_f(_fd(c, RUNUP, CURRENT))})',
            None if v is None or fx is None else v > fx,
        )


def _pullin_goal(pull: dict, goals: list) -> None:
    from acm_tools.bench_pullin import contact_counts

    counts = contact_counts(pull)

    def text(v: str, label: str) -> str:
        k = counts[v]
        worst = (
            f' (longest {k["longest_contact_ms"]:.2f} ms, {k["longest_case"]})'
            if k['cases_with_contact']
            else ''
        )
        return f'{label}: contact in {k["cases_with_contact"]} of {k["cases"]} cases{worst}'

    others = '; '.join(
        text(v, label)
        for v, label in (
            ('sensed', 'shaped with runner sensing'),
            ('fixed_limit', 'the fixed limit it replaced'),
        )
        if v in counts
    )
    what = 'no pole contact in the pull-in sweep with the default drive'
    if DEFAULT not in counts:
        _goal(goals, what, f'pullin.json has no {DEFAULT} runs (acm-bench pullin); {others}', None)
        return
    _goal(
        goals,
        what,
        text(DEFAULT, DEFAULT) + (f'; {others}' if others else ''),
        counts[DEFAULT]['cases_with_contact'] == 0,
    )


def _estimator_goals(e: dict, goals: list) -> None:
    for name, p in e.get('points', {}).items():
        if 'accuracy' in p:
            rows = {r['averaging_s']: r for r in p['accuracy'].get('learned', [])}
            best = next(
                (rows[a] for a in (0.1, 0.2, 0.5, 1.0) if a in rows and rows[a]['meets_goal_p95']),
                None,
            )
            one = rows.get(None)
            if one is not None:
                _goal(
                    goals,
                    f'estimator <= 2 % and 1 deg (95th pct), {name}, one window',
                    f'{one["amplitude_p95_pct"]:.1f} % / {one["phase_p95_deg"]:.2f} deg',
                    bool(one['meets_goal_p95']),
                )
            longest = rows.get(1.0)
            shown = best or longest
            if shown is not None:
                _goal(
                    goals,
                    f'estimator <= 2 % and 1 deg (95th pct), {name}, averaged',
                    f'{shown["amplitude_p95_pct"]:.1f} % / {shown["phase_p95_deg"]:.2f} deg '
                    f'over {shown["averaging_s"]:g} s',
                    best is not None,
                )
        if 'runup' in p:
            fr = p['runup']['learned']['frames']
            _goal(
                goals,
                'estimator run-up phase error <= 3 deg (0.2 s frames)',
                f'{fr["phase_max_deg"]:.2f} deg max',
                fr['phase_max_deg'] <= 3.0,
            )
        lock = p.get('lock', {}).get('learned')
        if lock:
            worst = max(lock['at_start_cycles'], lock['sweep_max_cycles'])
            _goal(
                goals,
                f'estimator lock within 2 engine cycles, {name}',
                f'{worst:.2f} cycles',
                worst <= 2.0,
            )


def _table(c: dict, e: dict | None, thd: dict | None) -> list[str]:
    modes = [m for m in MODES if any(m in r for r in operating_points(c).values())]
    paper = '{:g} / {:g}'.format(*PAPER_IDLE_DB)
    lines = [
        '| operating point | window | '
        + ' | '.join(f'{m}: order / RMS [dB]' for m in modes)
        + ' | estimator amplitude / phase error |',
        '|' + '---|' * (len(modes) + 3),
        '| paper (Lee & Lee, Fig. 18, idle) | |'
        + ''.join(f' {paper} |' if m == CURRENT else ' |' for m in modes)
        + ' |',
    ]
    for name, row in operating_points(c).items():
        cells = []
        for m in modes:
            if m not in row:
                cells.append('')
                continue
            r = row[m]
            worst = f' (worst {r["firing_db_worst"]:.1f})' if 'firing_db_worst' in r else ''
            if 'worst_off_n' in r:
                worst = (
                    f' (worst {r["firing_db_worst"]:.1f} at {r["worst_rpm"]:.0f} rpm, '
                    f'{r["worst_off_n"]:.1f} N passive)'
                )
            snap = ' snap' if r['end_stop_steps'] else ''
            cells.append(f'{r["firing_db"]:.1f}{worst} / {r["rms_db"]:.1f}{snap}')
        est = ''
        p = (e or {}).get('points', {}).get(name)
        if p and 'accuracy' in p:
            whole = p['accuracy']['learned'][-1]
            est = f'{whole["amplitude_bias_pct"]:+.2f} % / {whole["phase_bias_deg"]:+.2f} deg'
        elif row.get('estimator'):
            x = row['estimator']
            est = f'{x["amplitude_error_pct"]:+.1f} % / {x["phase_error_deg"]:+.2f} deg'
        lines.append(f'| {name} | {row.get("window", "")} | ' + ' | '.join(cells) + f' | {est} |')
    if c.get(LONG_IDLE_KEY):
        lines += ['', long_idle_table(c[LONG_IDLE_KEY])]
    if thd:
        modes = [m for m in thd if m != 'settings']
        freqs = list(thd[modes[0]])
        lines += [
            '',
            '| actuator force THD (exciter 0.04 mm) | '
            + ' | '.join(f'{f} Hz' for f in freqs)
            + ' |',
            '|---|' + '---|' * len(freqs),
        ]
        for m in modes:
            lines.append(
                f'| {m} | '
                + ' | '.join(f'{100 * thd[m][f]["actuator_thd"]:.1f} %' for f in freqs)
                + ' |'
            )
    return lines


def summarize(folder: Path | str) -> tuple[str, dict]:
    """The Markdown summary and its data for the results in ``folder``."""
    folder = Path(folder)
    c = _load(folder, 'control.json')
    e = _load(folder, 'estimator.json')
    st = _load(folder, 'stiffness.json')
    thd = _load(folder, 'thd.json')
    graph = _load(folder, 'graph.json')
    lat = _load(folder, 'latency.json')
    mem = _load(folder, 'memory.json')
    pull = _load(folder, 'pullin.json')
    goals: list = []
    md = [
        '# ACM benchmark summary',
        '',
        f'Goals judged with the default drive ({DEFAULT}); the current drive ({CURRENT}) '
        'beside it.',
        '',
    ]
    missing = [
        n
        for n, d in (
            ('control.json', c),
            ('estimator.json', e),
            ('stiffness.json', st),
            ('thd.json', thd),
            ('graph.json', graph),
            ('latency.json', lat),
            ('memory.json', mem),
            ('pullin.json', pull),
        )
        if d is None
    ]
    if c:
        md += [*_table(c, e, thd), '']
        _control_goals(c, goals)
    if e:
        _estimator_goals(e, goals)
    if pull:
        _pullin_goal(pull, goals)
    if st:
        rows = st['rows']
        bad = [r['frequency_hz'] for r in rows if not r['meets_goal']]
        worst = max(rows, key=lambda r: r['ratio'])
        _goal(
            goals,
            'dynamic stiffness <= 1/4 of passive over 20-100 Hz (paper, Fig. 17)',
            f'ratio {min(r["ratio"] for r in rows):.3f}-{worst["ratio"]:.3f}; over 1/4 at '
            + (', '.join(f'{f:g}' for f in bad) + ' Hz' if bad else 'no frequency'),
            not bad,
        )
    if graph:
        rf = float(graph['realtime_factor'])
        ref = graph.get('machine_reference')
        text = f'{rf:.1f}x' + (
            f' (machine reference: Python loop {ref["python_loop_s"]:.3f} s, '
            f'plant core {ref["plant_core_s"]:.3f} s)'
            if ref
            else ''
        )
        _goal(goals, 'full graph >= 5x faster than real time', text, rf >= 5.0)
    if mem:
        for name, n in mem['nodes'].items():
            _goal(
                goals,
                f'{name}: RSS < 150 MB, flat over {mem["sim_time_s"] / 60:.0f} min',
                f'peak {n["peak_rss_mb"]:.0f} MB, {n["growth_mb_per_10min"]:+.1f} MB/10 min',
                n['under_goal'] and n['flat'],
            )
    elif graph:
        for name, n in graph['nodes'].items():
            _goal(
                goals,
                f'{name}: RSS < 150 MB',
                f'peak {n["peak_rss_mb"]:.0f} MB',
                n['peak_rss_mb'] < 150.0,
            )
    if lat:
        _goal(
            goals,
            'CAS block to coil command (wall clock)',
            f'median {lat["median_ms"]:.1f} ms, p99 {lat["p99_ms"]:.1f} ms',
            None,
        )
    md += ['| goal | measured | met |', '|---|---|---|']
    for g in goals:
        met = '-' if g['met'] is None else ('yes' if g['met'] else '**no**')
        md.append(f'| {g["goal"]} | {g["measured"]} | {met} |')
    n_met = sum(1 for g in goals if g['met'])
    n_all = sum(1 for g in goals if g['met'] is not None)
    md += ['', f'{n_met} of {n_all} goals met.']
    if missing:
        md.append('Not run (no file in the folder): ' + ', '.join(missing) + '.')
    data = {
        'goals': goals,
        'missing': missing,
        'found': 8 - len(missing),
        'met': n_met,
        'judged': n_all,
    }
    return '\n'.join(md) + '\n', data


def _commit() -> str:
    """``git rev-parse --short HEAD`` of the checkout this module is in, or 'unknown'."""
    try:
        r = subprocess.run(
            ['git', 'rev-parse', '--short', 'HEAD'],
            capture_output=True,
            text=True,
            timeout=10,
            cwd=Path(__file__).resolve().parent,
        )
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return r.stdout.strip() if r.returncode == 0 and r.stdout.strip() else 'unknown'


def readme_table(
    folder: Path | str, *, commit: str | None = None, day: str | None = None
) -> str | None:
    """The headline table for a README (``summary_readme.md``); None without control.json.

    Idle (the 60 s run: median and worst 1 s frame, RMS) for flux, shaped and
    the FxLMS peer beside the paper's figure, the steady points, the run-up
    (mean and worst 0.2 s frame), the plant +-10 % and the 12 V supply, and
    with pullin.json the cases with pole contact; under it a line with the
    commit (``commit``, default ``git rev-parse --short HEAD`` or 'unknown')
    and the date (``day``, default today).
    """
    folder = Path(folder)
    c = _load(folder, 'control.json')
    if not c:
        return None
    pull = _load(folder, 'pullin.json')
    modes = (DEFAULT, CURRENT, 'fxlms')
    idle = c.get(LONG_IDLE_KEY) or {}

    def db(x: float | None, snap: bool = False) -> str:
        return '-' if x is None else f'{x:.1f} dB{" (snap)" if snap else ""}'

    def idle_cell(m: str, key: str) -> str:
        r = idle.get(m)
        return '-' if r is None else db(r[key], bool(r['end_stop_steps']))

    def point(p: str, m: str) -> str:
        return db(_fd(c, p, m), _snapped(c, p, m))

    def runup(m: str) -> str:
        r = _cell(c, RUNUP, m)
        if r is None:
            return '-'
        snap = ' (snap)' if r['end_stop_steps'] else ''
        return f'{r["firing_db"]:.1f} / {r["firing_db_worst"]:.1f} dB{snap}'

    on = idle.get('window', {})
    idle_win = f'60 s, {on.get("frame_s", 1.0):g} s frames' if on else '60 s'
    lines = [
        '| | paper (Lee & Lee, Fig. 18) | flux (default) | shaped (current drive) '
        '| FxLMS (load cell) | goal |',
        '|---|---|---|---|---|---|',
    ]

    def row(label: str, paper: str, cells: list[str], goal: str) -> None:
        lines.append(f'| {label} | {paper} | ' + ' | '.join(cells) + f' | {goal} |')

    row(
        f'firing order at idle, median frame ({idle_win})',
        f'{PAPER_IDLE_DB[0]:g} dB',
        [idle_cell(m, 'firing_db_median') for m in modes],
        '>= 30 dB',
    )
    row(
        'firing order at idle, worst 1 s frame',
        '-',
        [idle_cell(m, 'firing_db_worst') for m in modes],
        '>= 25 dB',
    )
    row(
        'RMS at idle, median 1 s frame',
        f'{PAPER_IDLE_DB[1]:g} dB',
        [idle_cell(m, 'rms_db_median') for m in modes],
        '>= 13 dB',
    )
    for p in STEADY:
        if p in c:
            row(
                f'firing order, {p} (last 2 s of 4.5 s on)',
                '-',
                [point(p, m) for m in modes],
                '>= 25 dB, as good as shaped',
            )
    if RUNUP in c:
        row(
            'run-up 800-3000 rpm, mean / worst 0.2 s frame',
            '-',
            [runup(m) for m in modes],
            '>= 15 dB mean, as good as shaped',
        )
    for p in ROBUST:
        long_key = f'{DEFAULT}, {p.removeprefix("idle, ")}'
        if long_key in idle:
            r = idle[long_key]
            cell = (
                f'{r["firing_db_median"]:.1f} / {r["firing_db_worst"]:.1f} dB'
                f'{" (snap)" if r["end_stop_steps"] else ""}'
            )
            row(
                f'firing order, {p}: {DEFAULT} median / worst 1 s frame over 60 s; '
                'the others last 2 s of 4.5 s',
                '-',
                [cell, *(point(p, m) for m in modes[1:])],
                '>= 25 dB',
            )
        elif p in c:
            row(f'firing order, {p}', '-', [point(p, m) for m in modes], '>= 25 dB')
    if pull:
        from acm_tools.bench_pullin import contact_counts

        k = contact_counts(pull)

        def contact(v: str) -> str:
            return f'{k[v]["cases_with_contact"]} of {k[v]["cases"]}' if v in k else '-'

        row(
            'pull-in sweep: cases with the runner on a pole face',
            '-',
            [contact('flux'), contact('sensed'), '-'],
            'none',
        )
    lines += [
        '',
        f'Commit {commit or _commit()}, {day or datetime.date.today().isoformat()} '
        '(`acm-bench control`, `acm-bench pullin`, `acm-bench summary`).',
    ]
    return '\n'.join(lines) + '\n'
