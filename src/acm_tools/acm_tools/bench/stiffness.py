"""``acm-bench stiffness``: dynamic stiffness off vs on in the exciter test (paper Fig. 17).

The engine side of the mount moves harmonically (0.1 mm, 20-100 Hz), the chassis side sits
on a force transducer; ``|F_y| / X`` with the control off and on, against the paper's goal
of at most 1/4 of the passive stiffness. The rig runs on the cores
(:mod:`acm_tools.bench.stiffness_rig`); this module holds the command, its table and the
files it writes (``stiffness.json``, ``.csv``, ``.png``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from acm_tools.bench.common import add_out, error, out_folder

__all__ = [
    'DEFAULT_FREQUENCIES_HZ',
    'GOAL_RATIO',
    'add_parser',
    'run',
    'stiffness_table',
    'write_outputs',
]

DEFAULT_FREQUENCIES_HZ = (20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
"""The paper's control band, 20-100 Hz [Hz]."""

GOAL_RATIO = 0.25
"""Paper Fig. 17: controlled dynamic stiffness at most 1/4 of the passive one."""


def _flags(r: dict) -> str:
    out = []
    if r['saturated']:
        lim = f', {r["limits"]}' if r['limits'] else ''
        out.append(
            f'saturated (scale {r["force_scale_min"]:.2f}{lim})'
            if r['force_scale_min'] < 1 - 1e-9
            else 'saturated'
        )
    if r['supply_limited']:
        out.append('supply-limited')
    if r['voltage_saturated_steps']:
        out.append(f'V at supply {r["voltage_saturated_steps"]} steps')
    if r['end_stop_steps']:
        out.append(f'snap ({r["end_stop_steps"]} steps)')
    return ', '.join(out) or '-'


def stiffness_table(res: dict) -> str:
    """The result as a Markdown table, with the paper's figure as the reference row."""
    lines = [
        '| f [Hz] | model K_yx [kN/m] | passive [kN/m] | controlled [kN/m] | ratio '
        '| reduction [dB] | actuator force req. / cmd / achieved [N] | force THD | flags |',
        '|---|---|---|---|---|---|---|---|---|',
        '| paper (Lee & Lee Fig. 17), 20-100 Hz | | | | <= 0.25 | >= 12.0 | | | |',
    ]
    for r in res['rows']:
        lines.append(
            f'| {r["frequency_hz"]:.0f} | {r["k_model_n_per_m"] / 1e3:.1f} '
            f'| {r["k_passive_n_per_m"] / 1e3:.1f} ({r["passive_vs_model_pct"]:+.2f} %) '
            f'| {r["k_controlled_n_per_m"] / 1e3:.2f} | {r["ratio"]:.3f}'
            f'{"" if r["meets_goal"] else " (!)"} | {r["reduction_db"]:.1f} '
            f'| {r["actuator_force_required_n"]:.1f} / {r["actuator_force_commanded_n"]:.1f} / '
            f'{r["actuator_force_achieved_n"]:.1f} | {100 * r["actuator_thd"]:.1f} % '
            f'| {_flags(r)} |'
        )
    return '\n'.join(lines)


def write_outputs(res: dict, out: Path) -> list[Path]:
    """Write ``stiffness.json``, ``stiffness.csv`` and ``stiffness.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / 'stiffness.json', out / 'stiffness.csv', out / 'stiffness.png']
    paths[0].write_text(json.dumps(res, indent=2))
    cols = (
        'frequency_hz',
        'k_model_n_per_m',
        'k_passive_n_per_m',
        'k_controlled_n_per_m',
        'ratio',
        'reduction_db',
        'actuator_force_required_n',
        'actuator_force_commanded_n',
        'actuator_force_achieved_n',
        'force_scale_min',
        'scale_current_only',
        'scale_current_and_stiffness',
        'runner_amplitude_predicted_m',
        'limits',
        'saturated',
        'supply_limited',
        'voltage_saturated_steps',
        'end_stop_steps',
    )
    text = [','.join(cols)]
    for r in res['rows']:
        text.append(
            ','.join(f'{r[c]:.6g}' if isinstance(r[c], float) else str(r[c]) for c in cols)
        )
    paths[1].write_text('\n'.join(text) + '\n')

    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    f = [r['frequency_hz'] for r in res['rows']]
    k_off = np.array([r['k_passive_n_per_m'] for r in res['rows']]) / 1e3
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogy(f, [r['k_model_n_per_m'] / 1e3 for r in res['rows']], 'k:', label='model K_yx')
    ax.semilogy(f, k_off, 'o-', label='control off (passive)')
    ax.semilogy(
        f,
        [r['k_controlled_n_per_m'] / 1e3 for r in res['rows']],
        's-',
        label=f'control on ({res["settings"]["mode"]})',
    )
    ax.semilogy(f, GOAL_RATIO * k_off, '--', color='grey', label='paper goal: 1/4 of passive')
    ax.set_xlabel('excitation frequency [Hz]')
    ax.set_ylabel('|K_dyn| = |F_y| / X [kN/m]')
    ax.set_title(
        f'Dynamic stiffness, X = {res["settings"]["amplitude_m"] * 1e3:g} mm '
        '(cf. Lee & Lee Fig. 17)'
    )
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench stiffness`` (its options) with the top parser's ``subparsers``."""
    st = subparsers.add_parser(
        'stiffness', help='dynamic stiffness off vs on, exciter test (Fig. 17)'
    )
    st.add_argument(
        '--freqs',
        nargs='+',
        type=float,
        default=None,
        help='excitation frequencies [Hz] (default 20 25 30 40 ... 100)',
    )
    st.add_argument('--amplitude', type=float, default=1e-4, help='displacement amplitude [m]')
    st.add_argument('--mode', default='shaped', choices=('shaped', 'naive', 'bias'))
    add_out(st)
    st.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench stiffness`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    freqs = tuple(args.freqs or DEFAULT_FREQUENCIES_HZ)
    bad = [f for f in freqs if not 5.0 <= f <= 200.0]
    if bad:
        error(f'--freqs {bad[0]:g}: the exciter test runs from 5 to 200 Hz')
        return 2
    if not 0.0 < args.amplitude <= 1e-3:
        error(
            f'--amplitude {args.amplitude:g}: expected more than 0 and at '
            f'most 1e-3 m (the engine side moves about 1e-4 m)'
        )
        return 2
    from acm_tools.bench.stiffness_rig import dynamic_stiffness

    t0 = time.monotonic()
    res = dynamic_stiffness(frequencies_hz=freqs, amplitude_m=args.amplitude, mode=args.mode)
    paths = write_outputs(res, out)
    print()
    print(stiffness_table(res))
    miss = [r for r in res['rows'] if not r['meets_goal']]
    print(
        f'\n({time.monotonic() - t0:.0f} s; paper goal <= 1/4 of passive: missed at '
        f'{len(miss)} of {len(res["rows"])} frequencies (!); '
        '"snap": the runner hit a pole face)'
    )
    print('wrote ' + ', '.join(str(q) for q in paths))
    return 0
