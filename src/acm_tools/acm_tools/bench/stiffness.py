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
import math
import time
from pathlib import Path

from acm_tools.bench.common import add_out, error, out_folder, record_commit

__all__ = [
    'DEFAULT_AMPLITUDES_M',
    'DEFAULT_FREQUENCIES_HZ',
    'DEFAULT_MODES',
    'GOAL_RATIO',
    'HEADLINE_AMPLITUDE_M',
    'MODES',
    'PAPER_BAND_HZ',
    'STUDY_FREQUENCIES_HZ',
    'add_parser',
    'reach_table',
    'run',
    'stiffness_table',
    'study_table',
    'write_outputs',
]

DEFAULT_FREQUENCIES_HZ = (20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
"""The paper's control band, 20-100 Hz [Hz] (the rig's default steps)."""

STUDY_FREQUENCIES_HZ = (
    5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 120.0, 150.0,
    200.0,
)  # fmt: skip
"""``acm-bench stiffness``'s steps, 5-200 Hz [Hz]: the paper's band and either side of it
(near 160 Hz the model's T_yc has its zero, the runner's anti-resonance)."""

PAPER_BAND_HZ = (20.0, 100.0)
"""The band of the paper's goal [Hz]."""

DEFAULT_AMPLITUDES_M = (5e-5, 1e-4, 2e-4)
"""Engine-side amplitudes of ``acm-bench stiffness`` [m]: the paper's 0.1 mm, half and twice."""

HEADLINE_AMPLITUDE_M = 1e-4
"""The paper's amplitude, the one the goal is judged at [m]."""

DEFAULT_MODES = ('flux', 'shaped')
"""Drives of ``acm-bench stiffness``: the default flux drive first, the paper's shaped
current drive beside it."""

MODES = ('flux', 'shaped', 'naive', 'bias')
"""Every drive the rig runs."""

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


def _cell(r: dict) -> str:
    """One drive at one step: ratio, the forces, whose a shortfall is."""
    bound = '-' if r['bound_n'] == float('inf') else f'{r["bound_n"]:.0f}'
    why = f' ({r["shortfall"]})' if r['shortfall'] else ''
    snap = ' snap' if r['end_stop_steps'] else ''
    return (
        f'{r["ratio"]:.2g}{why}{snap} | {r["actuator_force_required_n"]:.0f} / {bound} / '
        f'{r["actuator_force_achieved_n"]:.0f} | {100 * r["actuator_thd"]:.1f} %'
    )


def reach_table(studies: list[dict]) -> str:
    """Markdown: per supply, drive and amplitude, how far up from 20 Hz each drive meets the
    paper's 1/4 without a miss, and its ratio at 20, 50 and 100 Hz."""
    lines = [
        '| supply | drive | X [mm] | <= 1/4 from 20 Hz up to | ratio at 20 / 50 / 100 Hz |',
        '|---|---|---|---|---|',
    ]
    lo, hi = PAPER_BAND_HZ
    for st in studies:
        for run in st['runs']:
            rows = [r for r in run['rows'] if lo <= r['frequency_hz'] <= hi]
            upto = None
            for r in rows:
                if not r['meets_goal']:
                    break
                upto = r['frequency_hz']
            at = {r['frequency_hz']: r['ratio'] for r in rows}
            lines.append(
                f'| {st["settings"]["supply_voltage_v"]:g} V | {run["settings"]["mode"]} '
                f'| {run["settings"]["amplitude_m"] * 1e3:g} '
                f'| {"-" if upto is None else f"{upto:g} Hz"} | '
                + ' / '.join(f'{at[f]:.2g}' if f in at else '-' for f in (20.0, 50.0, 100.0))
                + ' |'
            )
    return '\n'.join(lines)


def study_table(study: dict) -> str:
    """Markdown: per amplitude, each drive's stiffness ratio, its forces and THD per step.

    The forces: the actuator force the model requires, the drive's bound on the supply
    (:func:`acm_tools.bench.stiffness_rig.drive_bound`) and the fundamental achieved [N];
    a ratio over the goal names whose the shortfall is (the bound's limit, or the method).
    """
    modes = study['settings']['modes']
    out = []
    for amp in study['settings']['amplitudes_m']:
        runs = {
            r['settings']['mode']: r for r in study['runs'] if r['settings']['amplitude_m'] == amp
        }
        out += [
            f'X = {amp * 1e3:g} mm, {study["settings"]["supply_voltage_v"]:g} V '
            f'(paper, Fig. 17: ratio <= {GOAL_RATIO:g} over 20-100 Hz at 0.1 mm)',
            '',
            '| f [Hz] | passive [kN/m] | '
            + ' | '.join(
                f'{m}: ratio | {m}: force req. / bound / achieved [N] | {m}: THD' for m in modes
            )
            + ' |',
            '|---|---|' + '---|---|---|' * len(modes),
        ]
        first = runs[modes[0]]['rows']
        for i, r0 in enumerate(first):
            cells = ' | '.join(_cell(runs[m]['rows'][i]) for m in modes)
            out.append(
                f'| {r0["frequency_hz"]:g} | {r0["k_passive_n_per_m"] / 1e3:.1f} | {cells} |'
            )
        out.append('')
    return '\n'.join(out)


def write_outputs(res: dict, out: Path, stem: str = 'stiffness') -> list[Path]:
    """Write ``<stem>.json``, ``.csv`` (a line per drive, amplitude and step) and ``.png``
    (the headline amplitude, every drive) of a study
    (:func:`acm_tools.bench.stiffness_rig.stiffness_study`) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f'{stem}.{ext}' for ext in ('json', 'csv', 'png')]
    paths[0].write_text(json.dumps(res, indent=2))
    record_commit(out, paths[0].name)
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
        'bound_n',
        'bound_limit',
        'shortfall',
        'actuator_thd',
        'force_scale_min',
        'limits',
        'saturated',
        'supply_limited',
        'voltage_saturated_steps',
        'end_stop_steps',
    )
    text = [','.join(('mode', 'amplitude_m', *cols))]
    for run in res['runs']:
        head = f'{run["settings"]["mode"]},{run["settings"]["amplitude_m"]:g}'
        for r in run['rows']:
            text.append(
                head
                + ','
                + ','.join(f'{r[c]:.6g}' if isinstance(r[c], float) else str(r[c]) for c in cols)
            )
    paths[1].write_text('\n'.join(text) + '\n')
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    amp = res['headline']['amplitude_m']
    runs = [r for r in res['runs'] if r['settings']['amplitude_m'] == amp]
    rows0 = runs[0]['rows']
    f = [r['frequency_hz'] for r in rows0]
    k_off = np.array([r['k_passive_n_per_m'] for r in rows0]) / 1e3
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.loglog(f, [r['k_model_n_per_m'] / 1e3 for r in rows0], 'k:', label='model K_yx')
    ax.loglog(f, k_off, 'o-', label='control off (passive)')
    for run in runs:
        ax.loglog(
            f,
            [r['k_controlled_n_per_m'] / 1e3 for r in run['rows']],
            's-',
            label=f'control on ({run["settings"]["mode"]})',
        )
    head = runs[0]
    floor = np.array(
        [
            max(0.0, 1.0 - r['bound_n'] / r['actuator_force_required_n'])
            if math.isfinite(r['bound_n'])
            else 0.0
            for r in head['rows']
        ]
    )
    shown = floor > 0
    if np.any(shown):
        ax.loglog(
            np.asarray(f)[shown],
            (floor * k_off)[shown],
            ':',
            color='C1',
            label=f'{head["settings"]["mode"]}: the best its supply bound allows',
        )
    ax.loglog(f, GOAL_RATIO * k_off, '--', color='grey', label='paper goal: 1/4 of passive')
    ax.axvspan(*PAPER_BAND_HZ, color='grey', alpha=0.08)
    ax.set_xlabel('excitation frequency [Hz]')
    ax.set_ylabel('|K_dyn| = |F_y| / X [kN/m]')
    ax.set_title(
        f'Dynamic stiffness, X = {amp * 1e3:g} mm, {res["settings"]["supply_voltage_v"]:g} V '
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
        'stiffness', help='dynamic stiffness off vs on, exciter test (Fig. 17), every drive'
    )
    st.add_argument(
        '--freqs',
        nargs='+',
        type=float,
        default=None,
        help='excitation frequencies [Hz] (default 5 10 15 20 25 30 40 ... 100 120 150 200)',
    )
    st.add_argument(
        '--amplitudes',
        nargs='+',
        type=float,
        default=None,
        help='engine-side displacement amplitudes [m] (default 5e-5 1e-4 2e-4)',
    )
    st.add_argument(
        '--modes',
        nargs='+',
        default=list(DEFAULT_MODES),
        choices=MODES,
        help='drives side by side, the first one judged (default flux shaped)',
    )
    st.add_argument(
        '--supply', type=float, default=13.5, help='coil amplifier supply [V] (default 13.5)'
    )
    add_out(st)
    st.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench stiffness`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    freqs = tuple(args.freqs or STUDY_FREQUENCIES_HZ)
    amps = tuple(args.amplitudes or DEFAULT_AMPLITUDES_M)
    bad = [f for f in freqs if not 5.0 <= f <= 200.0]
    if bad:
        error(f'--freqs {bad[0]:g}: the exciter test runs from 5 to 200 Hz')
        return 2
    bad = [a for a in amps if not 0.0 < a <= 1e-3]
    if bad:
        error(
            f'--amplitudes {bad[0]:g}: expected more than 0 and at '
            f'most 1e-3 m (the engine side moves about 1e-4 m)'
        )
        return 2
    if not 6.0 <= args.supply <= 60.0:
        error(f'--supply {args.supply:g}: expected 6 to 60 V')
        return 2
    from acm_tools.bench.common import progress
    from acm_tools.bench.stiffness_rig import stiffness_study

    t0 = time.monotonic()
    progress(
        f'stiffness: {len(args.modes)} drives x {len(amps)} amplitudes x {len(freqs)} steps, '
        f'{args.supply:g} V'
    )
    res = stiffness_study(
        modes=args.modes,
        amplitudes_m=amps,
        frequencies_hz=freqs,
        supply_voltage_v=args.supply,
        log=progress,
    )
    stem = 'stiffness' if args.supply == 13.5 else f'stiffness_{args.supply:g}v'
    paths = write_outputs(res, out, stem)
    print()
    print(study_table(res))
    head = res['headline']
    miss = [r for r in res['rows'] if not r['meets_goal']]
    print(
        f'({time.monotonic() - t0:.0f} s; {head["mode"]} drive at {head["amplitude_m"] * 1e3:g} '
        f'mm, paper goal <= 1/4 of passive over 20-100 Hz: missed at {len(miss)} of '
        f'{len(res["rows"])} steps; "snap": the runner hit a pole face)'
    )
    print('wrote ' + ', '.join(str(q) for q in paths))
    return 0
