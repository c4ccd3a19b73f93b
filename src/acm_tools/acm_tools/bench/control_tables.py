"""What ``acm-bench control`` prints and draws from its result (``control.json``).

The Markdown table of the operating points per drive, the table of the 60 s idle (also used
by ``acm-bench summary``) and the run-up's firing-order track as a PNG. Light on imports:
``acm-bench summary`` reads the same file.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    'LONG_IDLE_KEY',
    'control_table',
    'long_idle_table',
    'operating_points',
    'plot_runup_track',
]

LONG_IDLE_KEY = 'long_idle'
"""Key of the 60 s idle in control.json (every other key is an operating point)."""


def operating_points(res: dict) -> dict:
    """The operating-point rows of a control.json (without the 60 s idle)."""
    return {k: v for k, v in res.items() if k != LONG_IDLE_KEY}


def control_table(res: dict, modes) -> str:
    """Markdown table of :func:`acm_tools.bench.control.bench_control` for ``modes``.

    One row per operating point, the paper's idle figure as the reference row, and the
    60 s idle (:func:`long_idle_table`) under it when ``res`` holds it.
    """
    head = (
        '| operating point | window | '
        + ' | '.join(f'{m}: order / RMS [dB]' for m in modes)
        + ' | estimator amplitude / phase error |'
    )
    lines = [head, '|' + '---|' * (len(modes) + 3)]
    lines.append(
        '| paper, idle (Lee & Lee Fig. 18) | |'
        + ''.join(' 20 / 13 |' if m == 'shaped' else ' |' for m in modes)
        + ' |'
    )
    for name, row in operating_points(res).items():
        cells = []
        for m in modes:
            c = row.get(m)
            if c is None:
                cells.append('')
                continue
            worst = (
                (
                    f' (worst {c["firing_db_worst"]:.1f} at {c["worst_rpm"]:.0f} rpm, '
                    f'{c["worst_off_n"]:.1f} N passive; largest residual '
                    f'{c["residual_max_n"]:.2f} N)'
                )
                if 'firing_db_worst' in c
                else ''
            )
            snap = ' snap' if c['end_stop_steps'] else ''
            cells.append(f'{c["firing_db"]:.1f}{worst} / {c["rms_db"]:.1f}{snap}')
        e = row.get('estimator')
        est = f'{e["amplitude_error_pct"]:+.1f} % / {e["phase_error_deg"]:+.2f} deg' if e else ''
        lines.append(f'| {name} | {row.get("window", "")} | ' + ' | '.join(cells) + f' | {est} |')
    idle = res.get(LONG_IDLE_KEY)
    if idle:
        lines += ['', long_idle_table(idle)]
    return '\n'.join(lines)


def long_idle_table(idle: dict) -> str:
    """Markdown table of :func:`acm_tools.bench.control.bench_long_idle`."""
    w = idle['window']
    lines = [
        f'Steady idle in D, 750 rpm, per drive: {w["text"]}',
        '',
        f'| drive | order: median / worst {w["frame_s"]:g} s frame [dB] | worst frame | '
        'RMS: median / worst [dB] | passive order / RMS [N] | runner on a pole |',
        '|---|---|---|---|---|---|',
    ]
    for m, r in idle.items():
        if m == 'window':
            continue
        pole = f'yes, {r["end_stop_steps"]} steps' if r['end_stop_steps'] else 'no'
        lines.append(
            f'| {m} | {r["firing_db_median"]:.1f} / {r["firing_db_worst"]:.1f} | '
            f'{r["worst_frame_s"][0]:.0f}-{r["worst_frame_s"][1]:.0f} s | '
            f'{r["rms_db_median"]:.1f} / {r["rms_db_worst"]:.1f} | '
            f'{r["passive_order_n"]:.1f} / {r["passive_rms_n"]:.1f} | '
            f'{pole} |'
        )
    return '\n'.join(lines)


def plot_runup_track(res: dict, modes, path: Path) -> Path | None:
    """Firing-order track of the run-up (level over speed, ACM off and each mode) as a PNG."""
    row = next((r for r in operating_points(res).values() if 'order_track' in r), None)
    if row is None:
        return None
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    rpm = np.asarray(row['order_track']['rpm'])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogy(rpm, row['order_track']['off_n'], 'k-', lw=2, label='ACM off (passive)')
    for m in modes:
        if 'order_track_n' in row.get(m, {}):
            ax.semilogy(
                rpm, row[m]['order_track_n'], '-', label=f'{m} ({row[m]["firing_db"]:.1f} dB mean)'
            )
    ax.set_xlabel('engine speed [rev/min]')
    ax.set_ylabel('firing order (2nd) of the chassis force [N]')
    ax.set_title('Run-up 800-3000 rev/min: firing-order track (0.2 s frames)')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
