"""The text outputs of ``acm-report``: ``summary.md``, ``frames.csv`` and the window lines.

Times are seconds after the first force sample; a value that is not there
(no ACM-on part, no estimate) reads ``n/a``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from acm_tools.report.model import BagReport

__all__ = [
    'fmt',
    'fmt_win',
    'frames_of',
    'stiffness_line',
    'summary_md',
    'window_lines',
    'write_frames_csv',
]


def fmt(x, spec: str = '.2f', unit: str = '') -> str:
    """``x`` formatted with ``spec`` and ``unit``; ``'n/a'`` for None or not finite."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'n/a'
    return f'{x:{spec}}{unit}'


def fmt_win(w: list | None) -> str:
    """``'4.0-60.0 s'`` for a window [s], ``'n/a'`` for None."""
    return 'n/a' if w is None else f'{w[0]:.1f}-{w[1]:.1f} s'


def frames_of(n: int, frame_s: float) -> str:
    """``'3 frames of 0.5 s'``."""
    return f'{n} frame{"" if n == 1 else "s"} of {frame_s:g} s'


def window_lines(rep: BagReport) -> list[str]:
    """What each figure is over, one line each (the summary and the terminal)."""
    off = frames_of(rep.frames_off, rep.frame_s)
    on = frames_of(rep.frames_on, rep.frame_s)
    lines = [
        f'ACM off {fmt_win(rep.off_window_s)} ({off}) vs ACM on {fmt_win(rep.on_window_s)} '
        f'({on}): firing order {fmt(rep.order_reduction_db, ".1f", " dB")}, RMS '
        f'{fmt(rep.rms_reduction_db, ".1f", " dB")}'
    ]
    if rep.long_frames_on:
        long = frames_of(rep.long_frames_on, rep.long_frame_s)
        lines.append(
            f'ACM on {fmt_win(rep.long_on_window_s)}, {long}: firing order median '
            f'{fmt(rep.order_reduction_median_db, ".1f", " dB")}, worst '
            f'{fmt(rep.order_reduction_worst_db, ".1f", " dB")} '
            f'(at {fmt(rep.order_reduction_worst_t_s, ".1f", " s")}); RMS median '
            f'{fmt(rep.rms_reduction_median_db, ".1f", " dB")}, worst '
            f'{fmt(rep.rms_reduction_worst_db, ".1f", " dB")} '
            f'(at {fmt(rep.rms_reduction_worst_t_s, ".1f", " s")})'
        )
    else:
        lines.append(f'ACM on: no whole frame of {rep.long_frame_s:g} s after the settle time')
    if rep.worst_band_rise_db is not None:
        goal = 'met' if rep.band_goal_met else 'NOT met'
        band = (
            f'largest change of a band above {rep.band_floor_n:g} N RMS '
            f'{rep.worst_band_rise_db:+.1f} dB at {rep.worst_band_centre_hz:g} Hz '
            f'(goal <= {rep.band_rise_limit_db:+g} dB: {goal})'
        )
        if not rep.band_goal_met:
            beyond = ', '.join(f'{c:g}' for c in rep.bands_raised_beyond_spread_hz) or 'none'
            band = f"{band}; raised beyond the two windows' spread: {beyond} (Hz)"
    elif rep.band_goal_met:
        band = f'no band above {rep.band_floor_n:g} N RMS with the ACM on'
    else:
        band = 'no comparison (needs force with the ACM off and on)'
    lines.append(
        f'1/3 octaves 5 Hz-2 kHz, ACM off {fmt_win(rep.third_octave_off_window_s)} vs '
        f'ACM on {fmt_win(rep.third_octave_on_window_s)}: {band}'
    )
    return lines


def summary_md(rep: BagReport, figures: list[str]) -> str:
    """The ``summary.md`` text: tables of the numbers, every figure with its window."""
    lines = _overview_lines(rep)
    lines += ['Windows:', '', *[f'- {w}' for w in window_lines(rep)], '']
    if rep.long_frames_on:
        lines += _long_run_lines(rep)
    if rep.third_octave:
        lines += _third_octave_lines(rep)
    if rep.estimate_frames:
        lines += _estimate_lines(rep)
    if len(rep.estimated_orders) > 1:
        lines += _orders_lines(rep)
    if rep.frf_segments_off or rep.frf_segments_on:
        lines += [
            'Measured frequency response /lab/engine_displacement -> chassis force (H1 and '
            f'coherence, frf.png and frf.csv): {rep.frf_segments_off} segments ACM off, '
            f"{rep.frf_segments_on} on, of {rep.frf_segment_s:g} s; the datasheet model's "
            '|K_yx| beside them.',
            '',
        ]
    if rep.stiffness_at_peaks:
        lines += _stiffness_lines(rep)
    if rep.late_or_gaps:
        lines += [f'Note: {rep.late_or_gaps} gaps in the force samples.', '']
    lines += [
        'Figures: ' + ', '.join(f'[{f}]({f})' for f in figures),
        '',
        'Definitions: see `acm-report --help` and the docstring of acm_tools.report.',
        '',
    ]
    return '\n'.join(lines)


def _overview_lines(rep: BagReport) -> list[str]:
    """Title, force, switch-on, crank speed and the off/on table."""
    on = (
        'never (no enabled /acm/coil_command, no --on-at)'
        if rep.t_on_ns is None
        else f'{(rep.t_on_ns - rep.force_start_ns) * 1e-9:.3f} s after the first force sample '
        f'(from {rep.t_on_source})'
    )
    lines = [
        f'# ACM report: `{rep.bag}`',
        '',
        f'- force: {rep.force_topic}, {(rep.force_end_ns - rep.force_start_ns) * 1e-9:.2f} s at '
        f'{rep.rate_hz:g} Hz',
        f'- ACM on: {on}',
        f'- crank speed from /{rep.speed_source}: {rep.rpm_min:.0f} .. {rep.rpm_max:.0f} rpm'
        f'{" (run-up)" if rep.run_up else ""}; firing order {rep.order:g}',
        *([f'- simulated hardware (mount_sim): {rep.hardware}'] if rep.hardware else []),
        *([f'- controller: {rep.controller}'] if rep.controller else []),
        '',
        '| | ACM off | ACM on | reduction |',
        '|---|---|---|---|',
        f'| firing frequency | {fmt(rep.firing_hz_off, ".2f", " Hz")} | '
        f'{fmt(rep.firing_hz_on, ".2f", " Hz")} | |',
        f'| firing-order force | {fmt(rep.order_off_n, ".3g", " N")} | '
        f'{fmt(rep.order_on_n, ".3g", " N")} | **{fmt(rep.order_reduction_db, ".1f", " dB")}**'
        f' |',
        f'| RMS force (AC) | {fmt(rep.rms_off_n, ".3g", " N")} | '
        f'{fmt(rep.rms_on_n, ".3g", " N")} | **{fmt(rep.rms_reduction_db, ".1f", " dB")}** |',
        f'| frames | {rep.frames_off} | {rep.frames_on} | |',
        f'| window | {fmt_win(rep.off_window_s)} | {fmt_win(rep.on_window_s)} | |',
        '',
        'Times are seconds after the first force sample.',
        '',
    ]
    return lines


def _long_run_lines(rep: BagReport) -> list[str]:
    """The long-run section: median and worst frame reduction."""
    return [
        f'## Long run: ACM on {fmt_win(rep.long_on_window_s)}, '
        f'{frames_of(rep.long_frames_on, rep.long_frame_s)}',
        '',
        f'Reduction of each {rep.long_frame_s:g} s frame against the ACM-off level '
        f'({fmt(rep.order_off_n, ".3g", " N")} firing order, '
        f'{fmt(rep.rms_off_n, ".3g", " N")} RMS, ACM off {fmt_win(rep.off_window_s)}).',
        '',
        '| | median | worst | worst frame at |',
        '|---|---|---|---|',
        f'| firing-order reduction | {fmt(rep.order_reduction_median_db, ".1f", " dB")} | '
        f'{fmt(rep.order_reduction_worst_db, ".1f", " dB")} | '
        f'{fmt(rep.order_reduction_worst_t_s, ".1f", " s")} |',
        f'| RMS reduction | {fmt(rep.rms_reduction_median_db, ".1f", " dB")} | '
        f'{fmt(rep.rms_reduction_worst_db, ".1f", " dB")} | '
        f'{fmt(rep.rms_reduction_worst_t_s, ".1f", " s")} |',
        '',
    ]


def _third_octave_lines(rep: BagReport) -> list[str]:
    """The 1/3-octave section: the band table and the band goal."""
    lines = [
        f'## 1/3-octave bands of the chassis force: ACM off '
        f'{fmt_win(rep.third_octave_off_window_s)} vs on '
        f'{fmt_win(rep.third_octave_on_window_s)}',
        '',
        f'Welch PSD, {rep.third_octave_segment_s:g} s Hann segments '
        f'({rep.third_octave_resolution_hz:.3g} Hz resolution; '
        f'{rep.third_octave_segments_off} off, {rep.third_octave_segments_on} on), '
        f'integrated over the exact band edges. Change = 20 log10(on / off); bold: ACM on '
        f'above {rep.band_floor_n:g} N RMS and raised by more than '
        f'{rep.band_rise_limit_db:g} dB. Spread: the change the two windows alone can show '
        f'for noise-like content (exceeded with 5 % probability by two windows of the same '
        f'level; order lines scatter less).',
        '',
        '| centre [Hz] | band [Hz] | ACM off [N RMS] | ACM on [N RMS] | change [dB] '
        '| spread [dB] |',
        '|---|---|---|---|---|---|',
    ]
    for r in rep.third_octave:
        ch = fmt(r['change_db'], '+.1f')
        if (
            r['change_db'] is not None
            and r['on_n_rms'] is not None
            and r['on_n_rms'] > rep.band_floor_n
            and r['change_db'] > rep.band_rise_limit_db
        ):
            ch = f'**{ch}**'
        lines.append(
            f'| {r["centre_hz"]:g} | {r["lower_hz"]:.4g}-{r["upper_hz"]:.4g} | '
            f'{fmt(r["off_n_rms"], ".3g")} | {fmt(r["on_n_rms"], ".3g")} | '
            f'{ch} | {fmt(r.get("spread_db"), ".1f")} |'
        )
    lines.append('')
    if rep.worst_band_rise_db is not None:
        lines += [
            f'Largest change of a band above {rep.band_floor_n:g} N RMS (ACM on): '
            f'**{rep.worst_band_rise_db:+.1f} dB at {rep.worst_band_centre_hz:g} Hz**; '
            f'goal "no such band raised by more than {rep.band_rise_limit_db:g} dB": '
            f'{"met" if rep.band_goal_met else "NOT met"}.',
            '',
        ]
        if not rep.band_goal_met:
            beyond = rep.bands_raised_beyond_spread_hz
            lines += [
                'Raised beyond the limit and beyond their spread: '
                + (', '.join(f'{c:g} Hz' for c in beyond) if beyond else 'none')
                + '; the others raised beyond the limit may be the two windows.',
                '',
            ]
    return lines


def _estimate_lines(rep: BagReport) -> list[str]:
    """Estimated against measured firing harmonic, ACM off."""
    return [
        f'Estimated vs measured firing harmonic (ACM off, {rep.estimate_frames} frames): '
        f'amplitude {fmt(rep.estimate_amplitude_error_db, "+.2f", " dB")}, phase '
        f'{fmt(rep.estimate_phase_error_deg, "+.1f", " deg")} '
        f'(RMS {fmt(rep.estimate_phase_rms_deg, ".1f", " deg")}).',
        '',
    ]


def _orders_lines(rep: BagReport) -> list[str]:
    """Every order the estimator published: levels, reduction, estimate errors."""
    lines = [
        'Every estimated order (/acm/harmonic): its level in the chassis force, ACM off and on '
        f'({rep.frame_s:g} s frames), and the estimate against it with the ACM off:',
        '',
        '| order | off [N] | on [N] | reduction | estimate amplitude | estimate phase |',
        '|---|---|---|---|---|---|',
    ]
    for r in rep.estimated_orders:
        lines.append(
            f'| {r["order"]:g} | {fmt(r["off_n"], ".3g")} | {fmt(r["on_n"], ".3g")} | '
            f'{fmt(r["reduction_db"], ".1f", " dB")} | '
            f'{fmt(r["estimate_amplitude_error_db"], "+.2f", " dB")} | '
            f'{fmt(r["estimate_phase_error_deg"], "+.1f", " deg")} |'
        )
    return [*lines, '']


def _stiffness_lines(rep: BagReport) -> list[str]:
    """The measured dynamic stiffness off and on at the displacement's peaks (Fig. 17)."""
    lines = [
        "Dynamic stiffness |F_y / X| at the peaks of the displacement (an exciter's steps, "
        "an engine's orders; H1, frf.csv):",
        '',
        '| frequency | ACM off | ACM on | on / off | coherence off / on |',
        '|---|---|---|---|---|',
    ]
    for r in rep.stiffness_at_peaks:
        lines.append(
            f'| {r["frequency_hz"]:g} Hz | {r["off_n_per_m"]:.4g} N/m | '
            f'{r["on_n_per_m"]:.4g} N/m | {r["ratio"]:.3g} | '
            f'{r["coherence_off"]:.3f} / {r["coherence_on"]:.3f} |'
        )
    return [*lines, '']


def stiffness_line(rep: BagReport) -> str | None:
    """One line of the dynamic stiffness on / off at the displacement's peaks, or None."""
    if not rep.stiffness_at_peaks:
        return None
    ratios = ', '.join(
        f'{r["frequency_hz"]:g} Hz {r["ratio"]:.3g}' for r in rep.stiffness_at_peaks
    )
    return f'dynamic stiffness on / off at the displacement peaks: {ratios}'


def write_frf_csv(rep: BagReport, path: Path) -> bool:
    """``frf.csv``: the measured frequency response per state and the model's; False
    (nothing written) without a displacement in the bag."""
    frf = rep.curves.get('frf')
    if frf is None or not (rep.frf_segments_off or rep.frf_segments_on):
        return False
    cols = ['frequency_hz', 'model_abs_n_per_m']
    data = [frf['frequencies_hz'], frf['model_n_per_m']]
    for s in ('off', 'on'):
        h, coh, segs = frf[s]
        if segs:
            cols += [f'{s}_abs_n_per_m', f'{s}_phase_deg', f'{s}_coherence']
            data += [np.abs(h), np.degrees(np.angle(h)), coh]
    with path.open('w', encoding='utf-8') as fh:
        fh.write(','.join(cols) + '\n')
        for row in zip(*data, strict=True):
            fh.write(','.join(f'{v:.6g}' for v in row) + '\n')
    return True


def write_frames_csv(rep: BagReport, path: Path) -> None:
    """``frames.csv``: one row per frame of ``frame_s`` (``t_mid_s``: after the first sample)."""
    with path.open('w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(
            [
                't_mid_s',
                'state',
                'rpm',
                'firing_hz',
                'order_amplitude_n',
                'rms_n',
                'estimated_amplitude_n',
                'estimated_phase_rad',
                'measured_amplitude_n',
                'measured_phase_rad',
            ]
        )
        for fr, st in rep.frames:
            w.writerow(
                [
                    f'{(fr.mid_ns - rep.force_start_ns) * 1e-9:.6f}',
                    st,
                    f'{fr.rpm:.3f}',
                    f'{fr.firing_hz:.5f}',
                    f'{abs(fr.order):.6g}',
                    f'{fr.rms:.6g}',
                    f'{abs(fr.estimated):.6g}',
                    f'{np.angle(fr.estimated):.6f}',
                    f'{abs(fr.measured):.6g}',
                    f'{np.angle(fr.measured):.6f}',
                ]
            )
