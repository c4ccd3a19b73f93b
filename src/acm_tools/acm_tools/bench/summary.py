"""``acm-bench summary``: the benchmark's results side by side, against the goals and the paper.

Reads what the other ``acm-bench`` commands wrote into one folder
(``control.json``, ``pullin.json``, ``estimator.json``, ``stiffness.json``, ``thd.json``,
``graph.json`` (and ``graph_20ms.json``), ``plant.json``, ``latency.json``,
``realtime.json``, ``memory.json``; whichever are there) and writes ``summary.md`` and
``summary.json``: one table of the operating points (firing order and RMS per drive:
the flux drive, the current drives and the FxLMS peer; estimator error, actuator THD), the 60 s
idle per drive, the paper's figures as the reference row, and a list of the
goals with the measured value and whether it is met
(:mod:`acm_tools.bench.summary_goals`). The goals are judged with the default drive,
``flux``; the current drive ``shaped`` is shown beside it. :func:`readme_table` is the
short headline table (``summary_readme.md``) for a README to include verbatim (``acm-bench
readme`` puts it there). Nothing is measured here; a missing input file leaves its rows
out and says so.
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

from acm_tools.bench.common import add_out, engine_figures, error, head_commit, run_commits
from acm_tools.bench.control_tables import LONG_IDLE_KEY, long_idle_table, operating_points
from acm_tools.bench.messages import message_floor
from acm_tools.bench.pullin import contact_counts
from acm_tools.bench.summary_goals import (
    CURRENT,
    DEFAULT,
    ROBUST,
    RUNUP,
    STEADY,
    add_goal,
    control_goals,
    estimator_goals,
    firing_db,
    hardware_goals,
    mode_result,
    orders_goals,
    pullin_goal,
    snapped,
)

__all__ = [
    'add_parser',
    'readme_table',
    'run',
    'stiffness_cells',
    'summarize',
    'supply_binds_above',
]

MODES = ('flux', 'shaped', 'naive', 'bias', 'fxlms')
IDLE = 'idle D 750 rpm'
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


def _core_text(core: dict | None) -> str:
    """The controller core's own time per block (``acm-bench core``), for the CPU goal."""
    if not core:
        return ''
    parts = []
    for supply, r in core['runs'].items():
        calls = r['calls']
        total = sum(st.get('per_block_us', 0.0) for n, st in calls.items() if n != 'design')
        design = calls.get('design', {})
        parts.append(
            f'{supply} {total / 1000:.2f} ms a block'
            + (
                f', a design median {design["median_us"] / 1000:.2f} / max '
                f'{design["max_us"] / 1000:.2f} ms'
                if design.get('calls')
                else ''
            )
        )
    return '; its core alone (acm-bench core, batch loop): ' + '; '.join(parts)


def summarize(folder: Path | str) -> tuple[str, dict]:
    """The Markdown summary and its data for the results in ``folder``."""
    folder = Path(folder)
    c = _load(folder, 'control.json')
    e = _load(folder, 'estimator.json')
    st = _load(folder, 'stiffness.json')
    thd = _load(folder, 'thd.json')
    graph = _load(folder, 'graph.json')
    graph20 = _load(folder, 'graph_20ms.json')
    lat = _load(folder, 'latency.json')
    rt = _load(folder, 'realtime.json')
    rt_fifo = _load(folder, 'realtime_fifo.json')
    core = _load(folder, 'core.json')
    mem = _load(folder, 'memory.json')
    pull = _load(folder, 'pullin.json')
    msgs = _load(folder, 'messages.json')
    prof = _load(folder, 'profile.json')
    orders = _load(folder, 'orders.json')
    hw = _load(folder, 'hardware.json')
    goals: list = []
    md = [
        '# ACM benchmark summary',
        '',
        f'Goals judged with the default drive ({DEFAULT}); the current drive ({CURRENT}) '
        'beside it.',
        '',
    ]
    expected = (
        ('control.json', c),
        ('estimator.json', e),
        ('stiffness.json', st),
        ('thd.json', thd),
        ('graph.json', graph),
        ('latency.json', lat),
        ('realtime.json', rt),
        ('memory.json', mem),
        ('pullin.json', pull),
        ('orders.json', orders),
        ('hardware.json', hw),
    )
    missing = [n for n, d in expected if d is None]
    if c:
        md += [*_table(c, e, thd), '']
        control_goals(c, goals)
    if e:
        estimator_goals(e, goals)
    if pull:
        pullin_goal(pull, goals)
    if orders:
        orders_goals(orders, goals)
    if hw:
        from acm_tools.bench.hardware import population_table

        md += ['## A population of real units (`acm-bench hardware`)', '', population_table(hw)]
        hardware_goals(hw, goals)
    hw_boost = _load(folder, BOOST_POPULATION)
    if hw_boost:
        from acm_tools.bench.hardware import population_table

        v = hw_boost.get('supply_voltage_v', 24.0)
        md += [f'## The population on {v:g} V', '', population_table(hw_boost)]
        hardware_goals(hw_boost, goals)
    if st:
        rows = st['rows']
        bad = [r['frequency_hz'] for r in rows if not r['meets_goal']]
        worst = max(rows, key=lambda r: r['ratio'])
        drive = st.get('headline', {}).get('mode', CURRENT)
        binds = supply_binds_above(st)
        add_goal(
            goals,
            f'dynamic stiffness <= 1/4 of passive over 20-100 Hz at 0.1 mm, {drive} drive '
            '(paper, Fig. 17)',
            f'ratio {min(r["ratio"] for r in rows):.3f}-{worst["ratio"]:.3f}; over 1/4 at '
            + (', '.join(f'{f:g}' for f in bad) + ' Hz' if bad else 'no frequency')
            + (
                f'; from {binds:g} Hz the model asks for more actuator force than the drive '
                'can make on the supply'
                if binds is not None
                else ''
            ),
            not bad,
        )
        from acm_tools.bench.stiffness import study_table

        if 'runs' in st:
            md += ['## Dynamic stiffness, the exciter test (`acm-bench stiffness`)', '']
            md += [study_table(st), '']
    if graph:
        rf = float(graph['realtime_factor'])
        ref = graph.get('machine_reference')
        text = f'{rf:.1f}x' + (
            f' (machine reference: Python loop {ref["python_loop_s"]:.3f} s, '
            f'plant core {ref["plant_core_s"]:.3f} s)'
            if ref
            else ''
        )
        if graph20:
            ref20 = graph20.get('machine_reference')
            text += (
                f"; with 20 ms blocks (block_s, not the goal's default) "
                f'{float(graph20["realtime_factor"]):.1f}x'
                + (f' (Python loop {ref20["python_loop_s"]:.3f} s)' if ref20 else '')
            )
        add_goal(goals, 'full graph >= 5x faster than real time', text, rf >= 5.0)
        floor = message_floor(msgs, prof) if msgs and prof else None
        if floor:
            add_goal(
                goals,
                "what the full graph's messages alone need (acm-bench messages, "
                "acm-bench profile's calls)",
                f'{floor["publishes_per_block"]:.1f} publishes and '
                f'{floor["spins_per_block"]:.1f} takes a block, at least '
                f'{floor["cpu_ms_per_block"]:.1f} ms of CPU a block: with nodes that computed '
                f'nothing at most {floor["max_realtime_factor"]:.1f}x on '
                f'{floor["cores"]} cores',
                None,
            )
        demo_log = folder / 'demo' / 'logs' / 'engine_sim.log'
        demo = engine_figures(demo_log.read_text(errors='replace')) if demo_log.exists() else None
        if demo is not None and demo[1] > 0:
            with_rec = demo[0] / demo[1]
            add_goal(
                goals,
                "acm-demo with its recorder (record --sync) keeps >= 0.8 of the graph's speed",
                f'{with_rec:.2f}x against {rf:.2f}x without it: {with_rec / rf:.2f}',
                with_rec / rf >= 0.8,
            )
        ctl = graph['nodes'].get('controller', {}).get('loop_cpu_ms_per_block')
        if ctl is not None:
            per = ', '.join(
                f'{name} {n["loop_cpu_ms_per_block"]:.2f}'
                for name, n in graph['nodes'].items()
                if n.get('loop_cpu_ms_per_block') is not None
            )
            add_goal(
                goals,
                'controller <= 1 ms CPU a block in the full graph (process, block loop)',
                f'{ctl:.2f} ms (all nodes, ms a block: {per})' + _core_text(core),
                ctl <= 1.0,
            )
    if mem:
        for name, n in mem['nodes'].items():
            add_goal(
                goals,
                f'{name}: RSS < 150 MB, flat over {mem["sim_time_s"] / 60:.0f} min',
                f'peak {n["peak_rss_mb"]:.0f} MB, {n["growth_mb_per_10min"]:+.1f} MB/10 min',
                n['under_goal'] and n['flat'],
            )
    elif graph:
        for name, n in graph['nodes'].items():
            add_goal(
                goals,
                f'{name}: RSS < 150 MB',
                f'peak {n["peak_rss_mb"]:.0f} MB',
                n['peak_rss_mb'] < 150.0,
            )
    if lat:
        add_goal(
            goals,
            'CAS block to coil command (wall clock)',
            f'median {lat["median_ms"]:.1f} ms, p99 {lat["p99_ms"]:.1f} ms',
            None,
        )
    if rt:
        add_goal(
            goals,
            f'wall-clock graph from a vehicle bag ({rt["duration_s"]:g} s at 1x): CAS block to '
            'coil command p99 <= 3 ms, max <= 10 ms, no late command',
            f'median {rt["latency_median_ms"]:.1f} ms, p99 {rt["latency_p99_ms"]:.1f} ms, max '
            f'{rt["latency_max_ms"]:.1f} ms; {rt["late"]} late, {rt["over_one_block"]} over '
            f'one block, {rt["missing"]} without a command'
            + (
                ''
                if rt.get('amplifier_starved_ms') is None
                else f'; the amplifier without a command {rt["amplifier_starved_ms"]:g} ms'
            )
            + ''.join(
                f'; {what} median {st["median_ms"]:.1f} / p99 {st["p99_ms"]:.1f} ms'
                for what, st in (
                    ('CAS block to estimate', rt.get('stages_ms', {}).get('estimator')),
                    ('estimate to command', rt.get('stages_ms', {}).get('controller')),
                )
                if st
            )
            + (
                f'; with SCHED_FIFO (priority {rt_fifo["fifo_priority"]}): median '
                f'{rt_fifo["latency_median_ms"]:.1f} ms, p99 {rt_fifo["latency_p99_ms"]:.1f} ms, '
                f'max {rt_fifo["latency_max_ms"]:.1f} ms, {rt_fifo["late"]} late'
                if rt_fifo
                else ''
            ),
            rt['latency_p99_ms'] <= 3.0
            and rt['latency_max_ms'] <= 10.0
            and rt['late'] == 0
            and rt['missing'] == 0
            and not rt.get('amplifier_starved_ms'),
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
        'found': len(expected) - len(missing),
        'met': n_met,
        'judged': n_all,
    }
    return '\n'.join(md) + '\n', data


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
        return db(firing_db(c, p, m), snapped(c, p, m))

    def runup(m: str) -> str:
        r = mode_result(c, RUNUP, m)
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
    hw = _load(folder, 'hardware.json')
    # (with a population of drawn units, its rows replace the model-error rows: a unit's
    # errors are drawn each on its own, not paired; summary.md keeps both)
    for p in () if hw else ROBUST:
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
    hw_boost = _load(folder, BOOST_POPULATION)
    for pop in (hw, hw_boost):
        for s in _population_rows(pop):
            row(
                f'{pop["units"]} units at {s[0]:g} degC, {_supply(pop):g} V: median / 10th pct '
                '/ worst unit; collapsed',
                '-',
                s[1],
                '>= 30 / 25 / 20 dB; 0',
            )
    if pull:
        k = contact_counts(pull)

        def contact(v: str) -> str:
            return f'{k[v]["cases_with_contact"]} of {k[v]["cases"]}' if v in k else '-'

        row(
            'pull-in sweep: cases with the runner on a pole face',
            '-',
            [contact('flux'), contact('sensed'), '-'],
            'none',
        )
    st = _load(folder, 'stiffness.json')
    cells = stiffness_cells(st, (DEFAULT, CURRENT))
    if cells:
        row(
            'dynamic stiffness on / off, 0.1 mm: 20 / 50 / 100 Hz (exciter, 13.5 V)',
            '<= 0.25',
            [*cells, '-'],
            '<= 0.25 (20-100 Hz)',
        )
    lines += [
        '',
        f'{commit_text(folder, commit)}, {day or datetime.date.today().isoformat()} '
        '(`acm-bench` control, pullin'
        + (', hardware' if hw else '')
        + (', stiffness' if cells else '')
        + ', summary).'
        + (
            f' Drawn units: every hardware effect on, {hw["on_s"]:g} s at idle each'
            + (', with their end-of-line records' if hw.get('eol') else '')
            + f', on {_supply(hw):g} V'
            + (
                f' and on {_supply(hw_boost):g} V ({", ".join(hw_boost["drives"])})'
                if hw_boost
                else ''
            )
            + '; collapsed: a 1 s frame < 10 dB. The other rows: the ideal plant.'
            if hw
            else ''
        ),
    ]
    return '\n'.join(lines) + '\n'


BOOST_POPULATION = 'hardware_24v.json'
"""The population on a 24 V supply (``acm-bench hardware --supply-v 24``), beside the
13.5 V one (``hardware.json``) in the summary and the README's table when it is there."""


#: The result files the README's table is made of.
README_INPUTS = (
    'control.json',
    'pullin.json',
    'hardware.json',
    BOOST_POPULATION,
    'stiffness.json',
)


def commit_text(folder: Path | str, commit: str | None = None) -> str:
    """'Commit X' of the table: ``commit``, else the commits the benchmarks recorded for
    their files (:func:`acm_tools.bench.common.record_commit`; 'Commits X (files), Y
    (files)' when they differ), else this checkout's HEAD."""
    if commit:
        return f'Commit {commit}'
    known = run_commits(Path(folder), README_INPUTS)
    if not known:
        return f'Commit {head_commit()}'
    by: dict[str, list[str]] = {}
    for name, c in known.items():
        by.setdefault(c, []).append(name.removesuffix('.json'))
    if len(by) == 1:
        return f'Commit {next(iter(by))}'
    return 'Commits ' + ', '.join(f'{c} ({", ".join(n)})' for c, n in by.items())


def stiffness_cells(
    st: dict | None, modes: tuple[str, ...], freqs: tuple[float, ...] = (20.0, 50.0, 100.0)
) -> list[str]:
    """The stiffness ratio of each drive at 0.1 mm and ``freqs`` (``acm-bench stiffness``'s
    study), a cell per drive (``-`` where it was not run); [] without a study."""
    if not st or 'runs' not in st:
        return []
    out = []
    for m in modes:
        run = next(
            (
                r
                for r in st['runs']
                if r['settings']['mode'] == m and r['settings']['amplitude_m'] == 1e-4
            ),
            None,
        )
        rows = {r['frequency_hz']: r for r in run['rows']} if run else {}
        out.append(
            ' / '.join(f'{rows[f]["ratio"]:.2g}' if f in rows else '-' for f in freqs)
            if rows
            else '-'
        )
    return out


def supply_binds_above(st: dict | None) -> float | None:
    """The lowest step of the headline drive at the paper's amplitude where the model asks
    for more actuator force than the drive's bound on the supply [Hz] (None: none, or no
    study)."""
    if not st or 'runs' not in st:
        return None
    head = st['headline']
    for run in st['runs']:
        if (
            run['settings']['mode'] == head['mode']
            and run['settings']['amplitude_m'] == (head['amplitude_m'])
        ):
            for r in run['rows']:
                if r['actuator_force_required_n'] > r['bound_n']:
                    return float(r['frequency_hz'])
    return None


def _supply(hw: dict) -> float:
    return float(hw.get('supply_voltage_v', 13.5))


def _population_rows(hw: dict | None) -> list[tuple[float, list[str]]]:
    """Per temperature of ``acm-bench hardware``: the cells of flux, shaped and FxLMS."""
    if not hw:
        return []
    out = []
    for t in hw['temperatures_c']:
        cells = []
        for m in (DEFAULT, CURRENT, 'fxlms'):
            s = next((x for x in hw['summary'] if x['mode'] == m and x['ambient_c'] == t), None)
            cells.append(
                '-'
                if s is None
                else f'{s["median_db"]:.1f} / {s["p10_db"]:.1f} / {s["worst_unit_db"]:.1f} dB; '
                f'{s["units_collapsed"]}'
            )
        out.append((t, cells))
    return out


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench summary`` (its options) with the top parser's ``subparsers``."""
    su = subparsers.add_parser(
        'summary', help='all results of a folder side by side, against the goals'
    )
    add_out(su, 'the folder the other commands wrote')
    su.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench summary`` with the parsed ``args``; the exit code."""
    out = Path(args.out)
    text, data = summarize(out)
    if not data['found']:
        error(
            f'{out}: no benchmark results there (control.json, '
            f'estimator.json, ...); run the other acm-bench commands first'
        )
        return 2
    wrote = [out / 'summary.md', out / 'summary.json']
    (out / 'summary.md').write_text(text)
    (out / 'summary.json').write_text(json.dumps(data, indent=2))
    print(text)
    headline = readme_table(out)
    if headline is not None:
        (out / 'summary_readme.md').write_text(headline)
        wrote.append(out / 'summary_readme.md')
        print(headline)
    print('wrote ' + ', '.join(str(q) for q in wrote))
    return 0
