"""The figures of ``acm-report`` (matplotlib, Agg), one function each.

``force_time.png`` and ``force_spectrum.png`` (the paper's Fig. 18 c and d),
``order_vs_rpm.png`` and ``campbell.png`` for a run-up, ``frf.png`` when the bag has the
engine-side displacement, ``harmonic_estimate.png`` when the bag has
estimates, ``third_octave.png`` when there are band levels. Time axes are
seconds after ``t_on`` (else after the first force sample).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from acm_tools.report.model import LEVEL_FLOOR_N, BagReport
from acm_tools.report.summary import fmt_win

__all__ = ['plot_figures', 't_axis']

_COLORS = {'off': '0.55', 'on': 'tab:blue', 'transition': 'tab:orange'}
_DPI = 110


def t_axis(t_ns, rep: BagReport):
    """Times ``t_ns`` [ns] as seconds after ``t_on``, else after the first force sample [s]."""
    ref = rep.t_on_ns if rep.t_on_ns is not None else rep.force_start_ns
    return (np.asarray(t_ns, dtype=float) - ref) * 1e-9


def _t_label(rep: BagReport) -> str:
    return 't - t_on [s]' if rep.t_on_ns is not None else 't [s]'


def plot_figures(rep: BagReport, out: Path) -> list[str]:
    """Write the figures that ``rep`` has data for into the folder ``out``; their names."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    made = []
    _plot_force_time(rep, out / 'force_time.png', plt)
    made.append('force_time.png')
    _plot_spectrum(rep, out / 'force_spectrum.png', plt)
    made.append('force_spectrum.png')
    if _plot_order_vs_rpm(rep, out / 'order_vs_rpm.png', plt):
        made.append('order_vs_rpm.png')
    if _plot_campbell(rep, out / 'campbell.png', plt):
        made.append('campbell.png')
    if _plot_harmonic_estimate(rep, out / 'harmonic_estimate.png', plt):
        made.append('harmonic_estimate.png')
    if _plot_frf(rep, out / 'frf.png', plt):
        made.append('frf.png')
    if _plot_third_octave(rep, out / 'third_octave.png', plt):
        made.append('third_octave.png')
    return made


def _plot_force_time(rep: BagReport, path: Path, plt) -> None:
    """Fig. 18 c: the envelope off and on, the zoom on the switch-on, the levels per frame."""
    frames = rep.frames
    t_label = _t_label(rep)
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), constrained_layout=True)
    et, elo, ehi = rep.curves['envelope']
    ts = t_axis(et, rep)
    if rep.t_on_ns is None:
        axes[0].fill_between(ts, elo, ehi, color=_COLORS['off'], lw=0, label='ACM off')
    else:
        off = ts < 0
        axes[0].fill_between(
            ts[off], elo[off], ehi[off], color=_COLORS['off'], lw=0, label='ACM off'
        )
        axes[0].fill_between(
            ts[~off], elo[~off], ehi[~off], color=_COLORS['on'], lw=0, label='ACM on'
        )
        axes[0].axvline(0.0, color='k', lw=0.8, ls='--')
    axes[0].set(
        xlabel=t_label, ylabel='transmitted force [N]', title='Chassis force (min/max envelope)'
    )
    axes[0].legend(loc='upper right')
    zt, zx = rep.curves['zoom']
    if zt.size:
        axes[1].plot(t_axis(zt, rep), zx, color='k', lw=0.6)
        axes[1].axvline(0.0, color='k', lw=0.8, ls='--')
    axes[1].set(xlabel=t_label, ylabel='force [N]', title='Switch-on, full resolution')
    if frames:
        tm = t_axis([f.mid_ns for f, _ in frames], rep)
        axes[2].plot(
            tm,
            [20 * np.log10(max(abs(f.order), 1e-12)) for f, _ in frames],
            '.-',
            label=f'order {rep.order:g}',
        )
        axes[2].plot(
            tm, [20 * np.log10(max(f.rms, 1e-12)) for f, _ in frames], '.-', label='RMS (AC)'
        )
        axes[2].legend(loc='upper right')
    axes[2].set(xlabel=t_label, ylabel='level [dB re 1 N]', title='Per frame')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def _plot_spectrum(rep: BagReport, path: Path, plt) -> None:
    """Fig. 18 d: amplitude spectrum off and on [dB re 1 N], firing frequency marked."""
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    for s, (freqs, amp, nseg) in rep.curves['spectrum'].items():
        if nseg:
            ax.plot(
                freqs,
                20 * np.log10(np.maximum(amp, 1e-9)),
                color=_COLORS[s],
                lw=0.9,
                label=f'ACM {s} ({nseg} segments)',
            )
    for s in ('off', 'on'):
        f = getattr(rep, f'firing_hz_{s}')
        if f is not None:
            ax.axvline(f, color=_COLORS[s], ls='--', lw=0.8)
    fhz = rep.firing_hz_off if rep.firing_hz_off is not None else rep.firing_hz_on
    if fhz is not None and rep.order_reduction_db is not None:
        ax.annotate(
            f'firing order: {rep.order_reduction_db:.1f} dB',
            xy=(fhz, 0.98),
            xycoords=('data', 'axes fraction'),
            ha='left',
            va='top',
        )
    ax.set(
        xlabel='frequency [Hz]',
        ylabel='amplitude [dB re 1 N]',
        title='Chassis force spectrum' + (f' (firing order at {fhz:.1f} Hz)' if fhz else ''),
    )
    ax.set_xlim(0, max(4 * fhz if fhz else 0, 100.0))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right')
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)


def _plot_order_vs_rpm(rep: BagReport, path: Path, plt) -> bool:
    """A run-up: firing-order and overall level per frame against crank speed."""
    frames = rep.frames
    if not (rep.run_up and frames):
        return False
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    for s in ('off', 'on'):
        sel = [f for f, st in frames if st == s]
        if sel:
            r = [f.rpm for f in sel]
            ax.plot(
                r,
                [20 * np.log10(max(abs(f.order), 1e-12)) for f in sel],
                '.-',
                color=_COLORS[s],
                label=f'order {rep.order:g}, ACM {s}',
            )
            ax.plot(
                r,
                [20 * np.log10(max(f.rms, 1e-12)) for f in sel],
                ':',
                color=_COLORS[s],
                label=f'overall RMS, ACM {s}',
            )
    ax.set(
        xlabel='crank speed [rev/min]',
        ylabel='level [dB re 1 N]',
        title='Firing-order cut and overall level against speed',
    )
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return True


def _plot_campbell(rep: BagReport, path: Path, plt) -> bool:
    """A run-up: the chassis force's spectrum against crank speed, the engine orders on it."""
    freqs, rpm, amp, _ = rep.curves.get('campbell', (None, np.zeros(0), None, None))
    if not (rep.run_up and rpm.size >= 2):
        return False
    order = np.argsort(rpm, kind='stable')  # (a run-down reads left to right too)
    level = 20.0 * np.log10(np.maximum(amp[order], LEVEL_FLOOR_N))
    top = float(np.max(level))
    fig, ax = plt.subplots(figsize=(9, 6), constrained_layout=True)
    mesh = ax.pcolormesh(
        rpm[order], freqs, level.T, shading='nearest', cmap='viridis', vmin=top - 60.0, vmax=top
    )
    fig.colorbar(mesh, ax=ax, label='amplitude [dB re 1 N]')
    r = np.array([float(np.min(rpm)), float(np.max(rpm))])
    for k in (0.5, 1.0, 2.0, 4.0, 6.0):
        ax.plot(r, k * r / 60.0, color='w', lw=0.6, ls='--')
        ax.annotate(
            f'{k:g}',
            (r[1], k * r[1] / 60.0),
            color='w',
            fontsize=8,
            xytext=(2, 0),
            textcoords='offset points',
        )
    if rep.t_on_ns is not None:
        mids = rep.curves['campbell'][3]
        on = np.flatnonzero(mids >= rep.t_on_ns)
        if on.size:
            ax.axvline(float(rpm[on[0]]), color='r', lw=0.8, ls=':', label='ACM on')
            ax.legend(loc='upper left')
    ax.set(
        xlabel='crank speed [rev/min]',
        ylabel='frequency [Hz]',
        ylim=(0.0, float(freqs[-1])),
        title=f'Campbell diagram of {rep.force_topic} (0.2 s frames; orders dashed)',
    )
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return True


def _plot_frf(rep: BagReport, path: Path, plt) -> bool:
    """The measured |F / X| per state with its coherence, the datasheet model beside it."""
    frf = rep.curves.get('frf')
    if frf is None or not (rep.frf_segments_off or rep.frf_segments_on):
        return False
    f = frf['frequencies_hz']
    band = f >= 1.0
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True, sharex=True)
    axes[0].semilogy(f[band], frf['model_n_per_m'][band], 'k--', lw=1.0, label='model |K_yx|')
    for s in ('off', 'on'):
        h, coh, segs = frf[s]
        if segs:
            label = f'ACM {s} ({segs} segments of {rep.frf_segment_s:g} s)'
            axes[0].semilogy(f[band], np.abs(h[band]), color=_COLORS[s], lw=0.9, label=label)
            axes[1].plot(f[band], coh[band], color=_COLORS[s], lw=0.9, label=f'ACM {s}')
    axes[0].set(
        ylabel='|F_y / X| [N/m]',
        title='Measured frequency response, engine-side displacement to chassis force (H1)',
    )
    axes[0].legend()
    axes[0].grid(True, which='both', alpha=0.3)
    axes[1].set(xlabel='frequency [Hz]', ylabel='coherence [1]', ylim=(0.0, 1.05))
    axes[1].grid(True, alpha=0.3)
    axes[1].legend()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return True


def _plot_harmonic_estimate(rep: BagReport, path: Path, plt) -> bool:
    """Estimated against measured amplitude [N] and phase [deg] of the firing harmonic."""
    est = [
        (f, s)
        for f, s in rep.frames
        if np.isfinite(f.estimated.real) and np.isfinite(f.measured.real)
    ]
    if not est:
        return False
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True, sharex=True)
    tm = t_axis([f.mid_ns for f, _ in est], rep)
    axes[0].plot(tm, [abs(f.estimated) for f, _ in est], '.-', label='estimated')
    axes[0].plot(tm, [abs(f.measured) for f, _ in est], '.-', label='measured')
    axes[0].set(
        ylabel='amplitude [N]',
        title='Firing harmonic: estimate vs measurement (comparable while the ACM is off)',
    )
    axes[1].plot(tm, np.degrees([np.angle(f.estimated) for f, _ in est]), '.-', label='estimated')
    axes[1].plot(tm, np.degrees([np.angle(f.measured) for f, _ in est]), '.-', label='measured')
    axes[1].set(xlabel=_t_label(rep), ylabel='phase [deg]')
    lo, hi = axes[1].get_ylim()
    if hi - lo < 10.0:  # do not blow hundredths of a degree up
        mid = 0.5 * (lo + hi)
        axes[1].set_ylim(mid - 5.0, mid + 5.0)
    for ax in axes:
        if rep.t_on_ns is not None:
            ax.axvline(0.0, color='k', lw=0.8, ls='--')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right')
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return True


def _plot_third_octave(rep: BagReport, path: Path, plt) -> bool:
    """Band levels off and on (steps over the band edges, log x) and the change per band."""
    rows = rep.third_octave
    if not rows or all(r['off_n_rms'] is None and r['on_n_rms'] is None for r in rows):
        return False
    edges = np.array([rows[0]['lower_hz'], *[r['upper_hz'] for r in rows]])
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True, sharex=True)
    for s, win in (('off', rep.third_octave_off_window_s), ('on', rep.third_octave_on_window_s)):
        lv = [r[f'{s}_n_rms'] for r in rows]
        if all(v is None for v in lv):
            continue
        level = 20 * np.log10(np.maximum(np.array(lv, dtype=float), LEVEL_FLOOR_N))
        axes[0].stairs(
            level, edges, color=_COLORS[s], lw=1.4, baseline=None, label=f'ACM {s} {fmt_win(win)}'
        )
    axes[0].axhline(
        20 * math.log10(rep.band_floor_n),
        color='k',
        ls=':',
        lw=0.8,
        label=f'{rep.band_floor_n:g} N RMS',
    )
    axes[0].set(
        ylabel='band level [dB re 1 N RMS]',
        title='Chassis force, 1/3-octave bands (exact edges, Welch PSD)',
    )
    axes[0].legend(loc='upper right')
    change = np.array([np.nan if r['change_db'] is None else r['change_db'] for r in rows])
    if np.isfinite(change).any():
        counted = np.array(
            [r['on_n_rms'] is not None and r['on_n_rms'] > rep.band_floor_n for r in rows]
        )
        bad = counted & (change > rep.band_rise_limit_db)
        left, right = edges[:-1] * 1.02, edges[1:] / 1.02  # a gap between the bars
        face = np.where(bad, 'tab:red', np.where(counted, 'tab:blue', '0.75'))
        axes[1].bar(left, np.nan_to_num(change), width=right - left, align='edge', color=face)
        axes[1].axhline(
            rep.band_rise_limit_db,
            color='tab:red',
            ls='--',
            lw=0.8,
            label=f'+{rep.band_rise_limit_db:g} dB (bands above '
            f'{rep.band_floor_n:g} N RMS: blue; grey: below)',
        )
        axes[1].axhline(0.0, color='k', lw=0.6)
        axes[1].legend(loc='lower right')
    axes[1].set(xlabel='frequency [Hz]', ylabel='change on vs off [dB]')
    axes[1].set_xscale('log')
    axes[1].set_xlim(edges[0], edges[-1])
    for ax in axes:
        ax.grid(True, which='both', alpha=0.3)
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return True
