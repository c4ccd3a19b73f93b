"""``acm-bench thd``: the actuator force THD of each drive in the exciter test.

At 25, 50 and 100 Hz, 0.04 mm, through mount_sim's amplifier and force law
(:func:`acm_tools.bench.stiffness_rig.dynamic_stiffness`); writes ``thd.json``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence

from acm_tools.bench.common import add_out, error, out_folder

__all__ = ['add_parser', 'run', 'thd_by_mode', 'thd_table']


def thd_by_mode(
    *,
    modes: Sequence[str] = ('flux', 'shaped', 'naive', 'bias'),
    frequencies_hz: Sequence[float] = (25.0, 50.0, 100.0),
    amplitude_m: float = 4e-5,
    supply_voltage_v: float = 13.5,
    log: Callable[[str], None] = print,
) -> dict:
    """Actuator-force THD of each drive in the exciter test, through the plant.

    The controller's commands drive mount_sim's core (its flux loops or PI current loops
    on the supply, Eq. 13 at the simulated runner position), cancelling the force of
    an ``amplitude_m`` excitation (default 0.04 mm: about 20-35 N of actuator
    force over 25-100 Hz, under the limits at 25 Hz); the THD is harmonics 2
    to 10 of the actuator force over its fundamental.

    Returns
    -------
    dict
        ``{mode: {frequency: row of dynamic_stiffness}}`` plus ``settings``.
    """
    from acm_tools.bench.stiffness_rig import dynamic_stiffness

    out: dict = {'settings': {'amplitude_m': amplitude_m, 'supply_voltage_v': supply_voltage_v}}
    for mode in modes:
        res = dynamic_stiffness(
            frequencies_hz=frequencies_hz,
            amplitude_m=amplitude_m,
            mode=mode,
            supply_voltage_v=supply_voltage_v,
            log=lambda *_: None,
        )
        out[mode] = {f'{r["frequency_hz"]:g}': r for r in res['rows']}
        log(
            f'  {mode:7s} '
            + '  '.join(
                f'{r["frequency_hz"]:g} Hz {100 * r["actuator_thd"]:.1f} %' for r in res['rows']
            )
        )
    return out


def thd_table(res: dict) -> str:
    """THD per mode and frequency as Markdown (with the achieved force and flags)."""
    modes = [m for m in res if m != 'settings']
    freqs = list(res[modes[0]])
    lines = [
        '| mode | ' + ' | '.join(f'{f} Hz: THD / force [N] / reduction' for f in freqs) + ' |',
        '|---|' + '---|' * len(freqs),
    ]
    for m in modes:
        cells = []
        for f in freqs:
            r = res[m][f]
            flags = ' snap' if r['end_stop_steps'] else ''
            flags += ' (limited)' if r['saturated'] else ''
            cells.append(
                f'{100 * r["actuator_thd"]:.1f} % / {r["actuator_force_achieved_n"]:.1f}'
                f' / {r["reduction_db"]:.1f} dB{flags}'
            )
        lines.append(f'| {m} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench thd`` (its options) with the top parser's ``subparsers``."""
    th = subparsers.add_parser('thd', help='actuator force THD per drive at 25, 50, 100 Hz')
    th.add_argument('--supply', type=float, default=13.5, help='coil supply [V]')
    add_out(th)
    th.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench thd`` with the parsed ``args``; the exit code."""
    out = out_folder(args)
    if not 6.0 <= args.supply <= 60.0:
        error(f'--supply {args.supply:g}: expected 6 to 60 V')
        return 2
    res = thd_by_mode(supply_voltage_v=args.supply)
    (out / 'thd.json').write_text(json.dumps(res, indent=2, default=str))
    print()
    print(thd_table(res))
    print(
        f"\n(exciter 0.04 mm, {args.supply:g} V supply, through mount_sim's amplifier "
        f'and force law; "snap": the runner hit a pole face)'
    )
    print(f'wrote {out / "thd.json"}')
    return 0
