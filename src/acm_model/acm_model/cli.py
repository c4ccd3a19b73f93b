"""``acm-model``: look at the mount model from the command line.

``acm-model bode --out DIR`` writes the curves of the paper's Fig. 8 (dynamic
stiffness and loss angle of the engine-side driving point, |T_xc|, |T_yc| and
the phase of T_yc, 1-200 Hz) as a CSV file and a PNG plot.
``acm-model info`` prints the parameters and the derived figures.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from acm_model import actuator, mount
from acm_model.errors import ModelError
from acm_model.params import load_actuator_params, load_mount_params

__all__ = ['main']


def _derived(mp, ap) -> dict[str, float]:
    f = np.linspace(0.1, 200.0, 4000)
    k = mount.driving_point_stiffness(mp, f)
    la = mount.loss_angle_deg(k)
    k_run = actuator.runner_stiffness_eq14(mp)
    return {
        'static_stiffness_n_per_m': mount.static_stiffness(mp),
        'loss_angle_peak_hz': float(f[np.argmax(la)]),
        'loss_angle_peak_deg': float(np.max(la)),
        'runner_resonance_hz': float(np.sqrt(k_run / mp.runner_mass_kg) / (2 * np.pi)),
        'force_at_i_max_nominal_gap_n': float(
            actuator.maxwell_force(ap, ap.max_current_a, 0.0, 0.0)
        ),
        'ideal_gap_inductance_h': float(actuator.ideal_gap_inductance(ap, ap.nominal_gap_m)),
    }


#: Most frequencies of one Bode plot (a few seconds of work; more adds nothing to a plot).
MAX_POINTS = 100_000


def _cmd_bode(args: argparse.Namespace) -> int:
    mp = load_mount_params(args.mount)
    ap = load_actuator_params(args.actuator)
    if not (0.0 < args.fmin < args.fmax):
        raise ModelError(f'need 0 < --fmin < --fmax, got {args.fmin} and {args.fmax}')
    if not 2 <= args.points <= MAX_POINTS:
        raise ModelError(f'--points must be from 2 to {MAX_POINTS}, got {args.points}')
    f = np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.points)
    r = mount.frequency_response(mp, f)
    kdp = -r.kxx
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(f'{out}: cannot create output folder ({exc.strerror})') from None
    csv_path = out / 'fig8_frequency_response.csv'
    with csv_path.open('w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                'freq_hz',
                'stiffness_n_per_m',
                'loss_angle_deg',
                'kyy_mag_n_per_m',
                'txc_mag',
                'txc_phase_deg',
                'tyc_mag',
                'tyc_phase_deg',
            ]
        )
        for i in range(len(f)):
            w.writerow(
                [
                    f'{f[i]:.6g}',
                    f'{abs(kdp[i]):.6g}',
                    f'{np.degrees(np.angle(kdp[i])):.6g}',
                    f'{abs(r.kyy[i]):.6g}',
                    f'{abs(r.txc[i]):.6g}',
                    f'{np.degrees(np.angle(r.txc[i])):.6g}',
                    f'{abs(r.tyc[i]):.6g}',
                    f'{np.degrees(np.angle(r.tyc[i])):.6g}',
                ]
            )
    png_path = out / 'fig8_frequency_response.png'
    _plot(f, kdp, r, png_path)
    d = _derived(mp, ap)
    print(f'wrote {csv_path}')
    print(f'wrote {png_path}')
    print(
        f'static stiffness {d["static_stiffness_n_per_m"] / 1e3:.1f} kN/m '
        f'(K_r {mp.main_stiffness_n_per_m / 1e3:.0f} kN/m plus the fluid path); '
        f'loss-angle peak {d["loss_angle_peak_deg"]:.1f} deg at '
        f'{d["loss_angle_peak_hz"]:.1f} Hz; '
        f'runner resonance {d["runner_resonance_hz"]:.0f} Hz'
    )
    return 0


def _plot(f, kdp, r, path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    ax[0, 0].semilogx(f, np.abs(kdp) / 1e3, label='engine side, -K_xx')
    ax[0, 0].semilogx(f, np.abs(r.kyy) / 1e3, '--', label='chassis side, |K_yy|')
    ax[0, 0].set_ylabel('dynamic stiffness [kN/m]')
    ax[0, 0].set_title('(a) dynamic stiffness')
    ax[0, 0].legend()
    ax[0, 1].semilogx(f, np.degrees(np.angle(kdp)))
    ax[0, 1].set_ylabel('loss angle [deg]')
    ax[0, 1].set_title('(b) loss angle, engine side')
    ax[1, 0].semilogx(f, np.abs(r.txc), label='|T_xc| (engine side)')
    ax[1, 0].semilogx(f, np.abs(r.tyc), label='|T_yc| (chassis side)')
    ax[1, 0].set_ylabel('force transmissibility [1]')
    ax[1, 0].set_title('(c) force transmissibility')
    ax[1, 0].legend()
    ax[1, 1].semilogx(f, np.degrees(np.unwrap(np.angle(r.txc))), label='T_xc')
    ax[1, 1].semilogx(f, np.degrees(np.unwrap(np.angle(r.tyc))), label='T_yc')
    ax[1, 1].set_ylabel('phase [deg]')
    ax[1, 1].set_title('(c) phase of the transmissibility')
    ax[1, 1].legend()
    for a in ax.flat:
        a.grid(True, which='both', alpha=0.3)
    for a in ax[1]:
        a.set_xlabel('frequency [Hz]')
    fig.suptitle('ACM model (Lee & Lee Eqs. 1-6, Table 2), base fixed')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cmd_info(args: argparse.Namespace) -> int:
    mp = load_mount_params(args.mount)
    ap = load_actuator_params(args.actuator)
    print('mount (Table 2):')
    for k, v in vars(mp).items():
        print(f'  {k:34s} {v:.6g}')
    print('actuator (Table 3):')
    for k, v in vars(ap).items():
        print(f'  {k:34s} {v:.6g}')
    print('derived:')
    for k, v in _derived(mp, ap).items():
        print(f'  {k:34s} {v:.6g}')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-model`` console script."""
    parser = argparse.ArgumentParser(prog='acm-model', description=__doc__.splitlines()[0])
    parser.add_argument('--mount', help='mount parameter YAML (default: Table 2)')
    parser.add_argument('--actuator', help='actuator parameter YAML (default: Table 3)')
    sub = parser.add_subparsers(dest='cmd', required=True)
    b = sub.add_parser('bode', help='write the Fig. 8 curves as CSV and PNG')
    b.add_argument('--out', default='out/model', help='output folder (default: out/model)')
    b.add_argument('--fmin', type=float, default=1.0, help='lowest frequency [Hz]')
    b.add_argument('--fmax', type=float, default=200.0, help='highest frequency [Hz]')
    b.add_argument('--points', type=int, default=400, help='number of frequencies')
    sub.add_parser('info', help='print parameters and derived figures')
    args = parser.parse_args(argv)
    try:
        return _cmd_bode(args) if args.cmd == 'bode' else _cmd_info(args)
    except ModelError as exc:
        print(f'acm-model: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
