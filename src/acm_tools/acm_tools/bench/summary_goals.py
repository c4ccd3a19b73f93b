"""The goals ``acm-bench summary`` judges, each with the measured value and whether it is met.

Judged from the result files of the other commands (``control.json``, ``estimator.json``,
``pullin.json``) with the default drive, ``flux``; the current drive ``shaped`` (and the
FxLMS peer) are quoted beside it. Also the small accessors of a control.json's cells that
the summary's tables use.
"""

from __future__ import annotations

from acm_tools.bench.control_tables import LONG_IDLE_KEY
from acm_tools.bench.pullin import contact_counts

__all__ = [
    'CURRENT',
    'DEFAULT',
    'ROBUST',
    'RUNUP',
    'STEADY',
    'add_goal',
    'control_goals',
    'estimator_goals',
    'firing_db',
    'fmt_db',
    'mode_result',
    'orders_goals',
    'pullin_goal',
    'second_engine_goals',
    'snapped',
    'wheel_goals',
]

DEFAULT = 'flux'
"""The default drive: the goals are judged with it."""
CURRENT = 'shaped'
"""The current drive shown beside it."""
STEADY = ('steady 1500 rpm', 'steady 3000 rpm')
RUNUP = 'run-up 800-3000 rpm'
ROBUST = ('idle, plant +10 %', 'idle, plant -10 %', 'idle, 12 V supply')


def hardware_goals(hw: dict, goals: list) -> None:
    """The population's goals (``acm-bench hardware``), the flux drive sensorless: median
    unit >= 30 dB, 10th percentile >= 25 dB, no unit below 20 dB, no collapse, at each
    temperature; the shaped drive and FxLMS beside it, not judged."""
    supply = float(hw.get('supply_voltage_v', 13.5))
    for s in hw['summary']:
        text = (
            f'median {s["median_db"]:.1f} dB, 10th percentile {s["p10_db"]:.1f} dB, worst '
            f'unit {s["worst_unit_db"]:.1f} dB ({s["worst_unit"]}), worst frame '
            f'{s["worst_frame_db"]:.1f} dB, {s["units_collapsed"]} of {s["units"]} units '
            f'collapsed; copper {s["copper_loss_w_median"]:.1f} W, <= {s["copper_c_max"]:.0f} '
            f'degC; supply headroom >= {s["headroom_v_min"]:.2f} V'
        )
        judged = s['mode'] == 'flux'
        where = f'{s["units"]} drawn units at {s["ambient_c"]:g} degC on {supply:g} V'
        add_goal(
            goals,
            f'{s["mode"]}, {where} (every hardware effect on): median >= 30 dB, 10th '
            'percentile >= 25 dB, none < 20 dB, no collapse'
            if judged
            else f'{s["mode"]}, {where} (beside it)',
            text,
            (
                s['median_db'] >= 30.0
                and s['p10_db'] >= 25.0
                and s['worst_unit_db'] >= 20.0
                and s['units_collapsed'] == 0
            )
            if judged
            else None,
        )


def add_goal(rows: list, what: str, measured: str, met: bool | None) -> None:
    """Append the goal ``what`` with its ``measured`` text and verdict (None: not judged)."""
    rows.append({'goal': what, 'measured': measured, 'met': None if met is None else bool(met)})


def mode_result(c: dict, point: str, mode: str) -> dict | None:
    """The result of ``mode`` at ``point`` in a control.json ``c``, or None."""
    return c.get(point, {}).get(mode)


def firing_db(c: dict, point: str, mode: str) -> float | None:
    """Firing-order reduction of ``mode`` at ``point`` [dB], or None when not run."""
    r = mode_result(c, point, mode)
    return None if r is None else float(r['firing_db'])


def snapped(c: dict, point: str, mode: str) -> bool:
    """Whether the runner hit a pole face with ``mode`` at ``point``."""
    r = mode_result(c, point, mode)
    return bool(r and r['end_stop_steps'])


def fmt_db(x: float | None, unit: str = ' dB') -> str:
    """``x`` with one decimal and ``unit``, or 'not run'."""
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
            add_goal(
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
        add_goal(
            goals,
            what,
            f'{DEFAULT} {d[key]:.1f} dB{at}{snap(d)}{beside(key)}',
            d[key] >= limit and not d['end_stop_steps'],
        )


def control_goals(c: dict, goals: list) -> None:
    """Append the goals of control.json ``c``: idle, robustness, run-up, steady points."""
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
        cur = ', '.join(fmt_db(firing_db(c, p, CURRENT), '') for p in ROBUST if p in c)
        add_goal(
            goals,
            'plant +-10 % and 12 V supply: >= 25 dB at idle (median 1 s frame, 60 s)',
            f'{DEFAULT} {text} dB ({CURRENT}, last 2 s of 4.5 s: {cur} dB)',
            all(med >= 25.0 and not st for _, med, _, st in vals),
        )
        rows = []
    else:
        rows = [p for p in ROBUST if p in c]
    if rows:
        vals = [(p, firing_db(c, p, DEFAULT), snapped(c, p, DEFAULT)) for p in rows]
        text = ', '.join(
            f'{p.removeprefix("idle, ")}: {fmt_db(v, "")}{" snap" if sn else ""}'
            for p, v, sn in vals
        )
        cur = ', '.join(fmt_db(firing_db(c, p, CURRENT), '') for p in rows)
        ok = (
            None
            if any(v is None for _, v, _ in vals)
            else all(v >= 25.0 and not sn for _, v, sn in vals)
        )
        add_goal(
            goals,
            'plant +-10 % and 12 V supply: >= 25 dB at idle',
            f'{DEFAULT} {text} dB ({CURRENT} {cur} dB)',
            ok,
        )
    pts = [p for p in (RUNUP, *STEADY) if p in c]
    if pts:
        pairs = [(p, firing_db(c, p, DEFAULT), firing_db(c, p, CURRENT)) for p in pts]
        ok = (
            None
            if any(v is None or w is None for _, v, w in pairs)
            else all(v >= w for _, v, w in pairs)
        )
        add_goal(
            goals,
            'run-up and 1500/3000 rpm at least as good as shaped',
            '; '.join(
                f'{p.replace("steady ", "").replace(" 800-3000 rpm", " (mean)")}: '
                f'{fmt_db(v, "")} vs {fmt_db(w, "")} dB'
                for p, v, w in pairs
            ),
            ok,
        )
    for p in STEADY:
        if p not in c:
            continue
        v, fx = firing_db(c, p, DEFAULT), firing_db(c, p, 'fxlms')
        add_goal(
            goals,
            f'{DEFAULT}: firing order >= 25 dB, {p}',
            f'{fmt_db(v)} ({CURRENT} {fmt_db(firing_db(c, p, CURRENT))})',
            None if v is None else v >= 25,
        )
        add_goal(
            goals,
            f'{DEFAULT} within 3 dB of FxLMS, {p}',
            f'{fmt_db(v, "")} vs {fmt_db(fx)} ({CURRENT} {fmt_db(firing_db(c, p, CURRENT))})',
            None if v is None or fx is None else fx - v <= 3.0,
        )
    if RUNUP in c:
        v, fx = firing_db(c, RUNUP, DEFAULT), firing_db(c, RUNUP, 'fxlms')
        add_goal(
            goals,
            f'{DEFAULT}: firing order >= 15 dB through the run-up (mean of 0.2 s frames)',
            f'{fmt_db(v)} ({CURRENT} {fmt_db(firing_db(c, RUNUP, CURRENT))})',
            None if v is None else v >= 15.0,
        )
        add_goal(
            goals,
            f'{DEFAULT} better than FxLMS in the run-up',
            f'{fmt_db(v, "")} vs {fmt_db(fx)} ({CURRENT} {fmt_db(firing_db(c, RUNUP, CURRENT))})',
            None if v is None or fx is None else v > fx,
        )


def pullin_goal(pull: dict, goals: list) -> None:
    """Append the goal of pullin.json ``pull``: no pole contact with the default drive."""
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
        add_goal(
            goals, what, f'pullin.json has no {DEFAULT} runs (acm-bench pullin); {others}', None
        )
        return
    add_goal(
        goals,
        what,
        text(DEFAULT, DEFAULT) + (f'; {others}' if others else ''),
        counts[DEFAULT]['cases_with_contact'] == 0,
    )


def estimator_goals(e: dict, goals: list) -> None:
    """Append the goals of estimator.json ``e``: accuracy, run-up phase, lock."""
    for name, p in e.get('points', {}).items():
        if 'accuracy' in p:
            rows = {r['averaging_s']: r for r in p['accuracy'].get('learned', [])}
            best = next(
                (rows[a] for a in (0.1, 0.2, 0.5, 1.0) if a in rows and rows[a]['meets_goal_p95']),
                None,
            )
            one = rows.get(None)
            if one is not None:
                add_goal(
                    goals,
                    f'estimator <= 2 % and 1 deg (95th pct), {name}, one window',
                    f'{one["amplitude_p95_pct"]:.1f} % / {one["phase_p95_deg"]:.2f} deg',
                    bool(one['meets_goal_p95']),
                )
            longest = rows.get(1.0)
            shown = best or longest
            if shown is not None:
                add_goal(
                    goals,
                    f'estimator <= 2 % and 1 deg (95th pct), {name}, averaged',
                    f'{shown["amplitude_p95_pct"]:.1f} % / {shown["phase_p95_deg"]:.2f} deg '
                    f'over {shown["averaging_s"]:g} s',
                    best is not None,
                )
        if 'runup' in p:
            fr = p['runup']['learned']['frames']
            add_goal(
                goals,
                'estimator run-up phase error <= 3 deg (0.2 s frames)',
                f'{fr["phase_max_deg"]:.2f} deg max',
                fr['phase_max_deg'] <= 3.0,
            )
        lock = p.get('lock', {}).get('learned')
        if lock:
            worst = max(lock['at_start_cycles'], lock['sweep_max_cycles'])
            add_goal(
                goals,
                f'estimator lock within 2 engine cycles, {name}',
                f'{worst:.2f} cycles',
                worst <= 2.0,
            )
    wheel_goals(e.get('wheels'), goals)
    second_engine_goals(e.get('geometry'), goals)


def _phase_goal_deg(point: str) -> float:
    """The issue's phase goal for 0.2 s averages at ``point``: 1.5 deg at 3000 rev/min."""
    return 1.5 if point.startswith('steady 3000') else 1.0  # (the run-up: 1 deg)


def wheel_goals(rows: list | None, goals: list) -> None:
    """Append, per wheel and timer and point, the 0.2 s averages with the learned table.

    Within 2 % and 1 deg (95th percentile), 1.5 deg at 3000 rev/min (issue #18). The
    measured text also gives the error in N (95th percentile of ``|estimate - truth|``)
    beside the mean and the least force of the 0.2 s segments (the run-up's, and its speed:
    the order nearly vanishes where the gas and inertia torques cancel), and at the steady
    points the timer's quantization bound
    (:func:`acm_tools.bench.estimator_stats.timer_bound`).
    """
    for r in rows or []:
        for name, p in r['points'].items():
            avg = p['variants']['learned'].get('averaged')
            if not avg:
                continue
            goal = _phase_goal_deg(name)
            b = p.get('timer_bound')
            bound = (
                f' (the timer alone: {b["amplitude_rms_pct"]:.1f} % / '
                f'{b["phase_rms_deg"]:.2f} deg RMS at best)'
                if b
                else ''
            )
            err = ''
            if 'error_p95_n' in avg:  # the error in N, and the least force it is relative to
                err = (
                    f', {avg["error_p95_n"]:.3f} N of a force of {avg["true_amplitude_n"]:.2f} N'
                    f' (least {avg["true_amplitude_min_n"]:.2f} N'
                    + (
                        f' at {avg["rpm_at_min_amplitude"]:.0f} rpm)'
                        if name.startswith('run-up')
                        else ')'
                    )
                )
            add_goal(
                goals,
                f'{r["condition"]}: <= 2 % and {goal:g} deg (95th pct, 0.2 s), {name}',
                f'{avg["amplitude_p95_pct"]:.1f} % / {avg["phase_p95_deg"]:.2f} deg{err}{bound}',
                avg['amplitude_p95_pct'] <= 2.0 and avg['phase_p95_deg'] <= goal,
            )


def second_engine_goals(g: dict | None, goals: list) -> None:
    """Append the second engine's accuracy with its own in-situ gain map (issue #18).

    0.2 s averages within 2 % and 1 deg (95th percentile), 1.5 deg at 3000 rev/min.
    """
    for name, p in (g or {}).get('points', {}).items():
        o = p['vs_truth'].get('own map')
        if o is None:
            continue
        phase_goal = _phase_goal_deg(name)
        add_goal(
            goals,
            f'second engine, own gain map: <= 2 % and {phase_goal:g} deg (95th pct, 0.2 s), '
            f'{name}',
            f'{o["amplitude_p95_pct"]:.1f} % / {o["phase_p95_deg"]:.2f} deg',
            o['amplitude_p95_pct'] <= 2.0 and o['phase_p95_deg'] <= phase_goal,
        )


def orders_goals(o: dict, goals: list) -> None:
    """Append the goal of orders.json ``o``: the firing and the 4th order at idle together.

    Judged with the default drive cancelling both (``flux 2+4``): each order down by the
    file's ``goal_db`` in the median 1 s frame; the firing order alone and the FxLMS peer
    with both orders beside it (not judged).
    """
    goal = float(o['settings']['goal_db'])
    v = o['variants']
    secs = o['settings']['duration_s'] - o['settings']['enable_at_s']

    def text(name: str) -> str:
        r = v[name]
        top = r['largest_band_rise']
        band = (
            f', band {top["change_db"]:+.1f} dB at {top["centre_hz"]:g} Hz '
            f'({top["on_n_rms"]:.2f} N RMS)'
            if top
            else ''
        )
        return (
            f'{name}: order 2 {r["order_2.0"]["median_db"]:.1f} / '
            f'{r["order_2.0"]["worst_db"]:.1f} dB, order 4 {r["order_4.0"]["median_db"]:.1f} / '
            f'{r["order_4.0"]["worst_db"]:.1f} dB, RMS {r["rms"]["median_db"]:.1f} dB{band}'
        )

    both = f'{DEFAULT} 2+4'
    if both not in v:
        add_goal(goals, 'firing and 4th order together', 'orders.json has no flux 2+4', None)
        return
    r = v[both]
    add_goal(
        goals,
        f'idle, firing and 4th order together ({secs:g} s, median / worst 1 s frame): each '
        f'order >= {goal:g} dB in the median frame',
        '; '.join(text(n) for n in v),
        r['order_2.0']['median_db'] >= goal and r['order_4.0']['median_db'] >= goal,
    )
