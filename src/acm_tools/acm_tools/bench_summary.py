"""``acm-bench summary``: the benchmark's results side by side, against the goals and the paper.

Reads what the other ``acm-bench`` commands wrote into one folder
(``control.json``, ``pullin.json``, ``estimator.json``, ``stiffness.json``, ``thd.json``,
``graph.json``, ``plant.json``, ``latency.json``, ``memory.json``; whichever are
there) and writes ``summary.md`` and ``summary.json``: one table of the
operating points (firing order and RMS per current mode and the FxLMS peer,
estimator error, actuator THD), the paper's figures as the reference row, and
a list of the goals with the measured value and whether it is met. Nothing is
measured here; a missing input file leaves its rows out and says so.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ['summarize']

MODES = ('shaped', 'naive', 'bias', 'fxlms')
STEADY = ('steady 1500 rpm', 'steady 3000 rpm')


def _load(folder: Path, name: str) -> dict | None:
    path = folder / name
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _goal(rows: list, what: str, measured: str, met: bool | None) -> None:
    rows.append({'goal': what, 'measured': measured,
                 'met': None if met is None else bool(met)})


def _control_goals(c: dict, goals: list) -> None:
    def fd(point: str, mode: str = 'shaped') -> float:
        return float(c[point][mode]['firing_db'])

    idle = fd('idle D 750 rpm')
    _goal(goals, 'shaped: firing order at idle >= 30 dB', f'{idle:.1f} dB', idle >= 30.0)
    rms = float(c['idle D 750 rpm']['shaped']['rms_db'])
    _goal(goals, 'shaped: RMS at idle >= 13 dB', f'{rms:.1f} dB', rms >= 13.0)
    for p in STEADY:
        _goal(goals, f'shaped: firing order >= 25 dB, {p}', f'{fd(p):.1f} dB', fd(p) >= 25.0)
        gap = fd(p, 'fxlms') - fd(p)
        _goal(goals, f'shaped within 3 dB of FxLMS, {p}',
              f'{fd(p):.1f} vs {fd(p, "fxlms"):.1f} dB', gap <= 3.0)
    ru = 'run-up 800-3000 rpm'
    _goal(goals, 'shaped: firing order >= 15 dB through the run-up (mean of 0.2 s frames)',
          f'{fd(ru):.1f} dB', fd(ru) >= 15.0)
    _goal(goals, 'shaped better than FxLMS in the run-up',
          f'{fd(ru):.1f} vs {fd(ru, "fxlms"):.1f} dB', fd(ru) > fd(ru, 'fxlms'))
    for p in ('idle, plant +10 %', 'idle, plant -10 %'):
        if p in c:
            snap = ' (runner snapped)' if c[p]['shaped']['end_stop_steps'] else ''
            _goal(goals, f'shaped: firing order >= 20 dB, {p}', f'{fd(p):.1f} dB{snap}',
                  fd(p) >= 20.0 and not snap)


def _estimator_goals(e: dict, goals: list) -> None:
    for name, p in e.get('points', {}).items():
        if 'accuracy' in p:
            rows = {r['averaging_s']: r for r in p['accuracy'].get('learned', [])}
            best = next((rows[a] for a in (0.1, 0.2, 0.5, 1.0) if a in rows
                         and rows[a]['meets_goal_p95']), None)
            one = rows.get(None)
            if one is not None:
                _goal(goals, f'estimator <= 2 % and 1 deg (95th pct), {name}, one window',
                      f"{one['amplitude_p95_pct']:.1f} % / {one['phase_p95_deg']:.2f} deg",
                      bool(one['meets_goal_p95']))
            longest = rows.get(1.0)
            shown = best or longest
            if shown is not None:
                _goal(goals, f'estimator <= 2 % and 1 deg (95th pct), {name}, averaged',
                      f"{shown['amplitude_p95_pct']:.1f} % / {shown['phase_p95_deg']:.2f} deg "
                      f"over {shown['averaging_s']:g} s", best is not None)
        if 'runup' in p:
            fr = p['runup']['learned']['frames']
            _goal(goals, 'estimator run-up phase error <= 3 deg (0.2 s frames)',
                  f"{fr['phase_max_deg']:.2f} deg max", fr['phase_max_deg'] <= 3.0)
        lock = p.get('lock', {}).get('learned')
        if lock:
            worst = max(lock['at_start_cycles'], lock['sweep_max_cycles'])
            _goal(goals, f'estimator lock within 2 engine cycles, {name}',
                  f'{worst:.2f} cycles', worst <= 2.0)


def _table(c: dict, e: dict | None, thd: dict | None) -> list[str]:
    lines = ['| operating point | ' + ' | '.join(f'{m}: order / RMS [dB]' for m in MODES)
             + ' | estimator amplitude / phase error |',
             '|' + '---|' * (len(MODES) + 2),
             '| paper (Lee & Lee, Fig. 18, idle) | 20 / 13 | | | | |']
    for name, row in c.items():
        cells = []
        for m in MODES:
            if m not in row:
                cells.append('')
                continue
            r = row[m]
            worst = f" (worst {r['firing_db_worst']:.1f})" if 'firing_db_worst' in r else ''
            if 'worst_off_n' in r:
                worst = (f" (worst {r['firing_db_worst']:.1f} at {r['worst_rpm']:.0f} rpm, "
                         f"{r['worst_off_n']:.1f} N passive)")
            snap = ' snap' if r['end_stop_steps'] else ''
            cells.append(f"{r['firing_db']:.1f}{worst} / {r['rms_db']:.1f}{snap}")
        est = ''
        p = (e or {}).get('points', {}).get(name)
        if p and 'accuracy' in p:
            whole = p['accuracy']['learned'][-1]
            est = f"{whole['amplitude_bias_pct']:+.2f} % / {whole['phase_bias_deg']:+.2f} deg"
        elif row.get('estimator'):
            x = row['estimator']
            est = f"{x['amplitude_error_pct']:+.1f} % / {x['phase_error_deg']:+.2f} deg"
        lines.append(f'| {name} | ' + ' | '.join(cells) + f' | {est} |')
    if thd:
        modes = [m for m in thd if m != 'settings']
        freqs = list(thd[modes[0]])
        lines += ['', '| actuator force THD (exciter 0.04 mm) | '
                  + ' | '.join(f'{f} Hz' for f in freqs) + ' |',
                  '|---|' + '---|' * len(freqs)]
        for m in modes:
            lines.append(f'| {m} | ' + ' | '.join(
                f"{100 * thd[m][f]['actuator_thd']:.1f} %" for f in freqs) + ' |')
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
    md = ['# ACM benchmark summary', '']
    missing = [n for n, d in (('control.json', c), ('estimator.json', e),
                              ('stiffness.json', st), ('thd.json', thd),
                              ('graph.json', graph), ('latency.json', lat),
                              ('memory.json', mem), ('pullin.json', pull)) if d is None]
    if c:
        md += [*_table(c, e, thd), '']
        _control_goals(c, goals)
    if e:
        _estimator_goals(e, goals)
    if pull:
        touched = [(n, r['sensed']['contact_ms']) for n, r in pull.items()
                   if r['sensed']['end_stop_steps'] > 0]
        fixed = sum(1 for r in pull.values() if r['fixed_limit']['end_stop_steps'] > 0)
        longest = max((ms for _, ms in touched), default=0.0)
        _goal(goals, 'shaped: the runner never on a pole face (acm-bench pullin: low speed, '
              'high load, tip-ins, run-up)',
              f'contact in {len(touched)} of {len(pull)} cases (longest {longest:.2f} ms); '
              f'the fixed limit it replaced: {fixed} of {len(pull)}', not touched)
    if st:
        rows = st['rows']
        bad = [r['frequency_hz'] for r in rows if not r['meets_goal']]
        worst = max(rows, key=lambda r: r['ratio'])
        _goal(goals, 'dynamic stiffness <= 1/4 of passive over 20-100 Hz (paper, Fig. 17)',
              f"ratio {min(r['ratio'] for r in rows):.3f}-{worst['ratio']:.3f}; over 1/4 at "
              + (', '.join(f'{f:g}' for f in bad) + ' Hz' if bad else 'no frequency'),
              not bad)
    if graph:
        rf = float(graph['realtime_factor'])
        ref = graph.get('machine_reference')
        text = f'{rf:.1f}x' + (f" (machine reference: Python loop {ref['python_loop_s']:.3f} s, "
                               f"plant core {ref['plant_core_s']:.3f} s)" if ref else '')
        _goal(goals, 'full graph >= 5x faster than real time', text, rf >= 5.0)
    if mem:
        for name, n in mem['nodes'].items():
            _goal(goals, f'{name}: RSS < 150 MB, flat over {mem["sim_time_s"] / 60:.0f} min',
                  f"peak {n['peak_rss_mb']:.0f} MB, {n['growth_mb_per_10min']:+.1f} MB/10 min",
                  n['under_goal'] and n['flat'])
    elif graph:
        for name, n in graph['nodes'].items():
            _goal(goals, f'{name}: RSS < 150 MB', f"peak {n['peak_rss_mb']:.0f} MB",
                  n['peak_rss_mb'] < 150.0)
    if lat:
        _goal(goals, 'CAS block to coil command (wall clock)',
              f"median {lat['median_ms']:.1f} ms, p99 {lat['p99_ms']:.1f} ms", None)
    md += ['| goal | measured | met |', '|---|---|---|']
    for g in goals:
        met = '-' if g['met'] is None else ('yes' if g['met'] else '**no**')
        md.append(f"| {g['goal']} | {g['measured']} | {met} |")
    n_met = sum(1 for g in goals if g['met'])
    n_all = sum(1 for g in goals if g['met'] is not None)
    md += ['', f'{n_met} of {n_all} goals met.']
    if missing:
        md.append('Not run (no file in the folder): ' + ', '.join(missing) + '.')
    data = {'goals': goals, 'missing': missing, 'found': 8 - len(missing),
            'met': n_met, 'judged': n_all}
    return '\n'.join(md) + '\n', data
