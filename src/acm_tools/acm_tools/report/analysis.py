"""``analyse_bag``: the two passes over a bag, then the report's numbers step by step.

Off/on levels and reductions per frame state, the long-run median and worst
frame, the 1/3-octave table and band goal, the estimator's errors; the
definitions are in :mod:`acm_tools.report`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from acm_bag.replay import BagSource
from acm_tools.orders import db, firing_order, wrap_rad
from acm_tools.report.bands import band_goal, third_octave_table
from acm_tools.report.frf import DISPLACEMENT_TOPIC, FRF_SEGMENT_S, FrfPass, stiffness_at_peaks
from acm_tools.report.model import BagReport, ReportSettings
from acm_tools.report.passes import BagContext, ForcePass, SwitchOn, read_small_topics, switch_on

__all__ = ['analyse_bag']

_RUNUP_RPM = 200.0  # a crank-speed span of this or more is a run-up [rev/min]
_AMPLITUDE_FLOOR_N = 1e-12  # frame levels below this count as this (finite dB) [N]
_DEFAULT_SETTINGS = ReportSettings()


def analyse_bag(path: os.PathLike | str, cfg: ReportSettings = _DEFAULT_SETTINGS) -> BagReport:
    """Analyse a bag (two streaming passes); see :mod:`acm_tools.report` for the definitions.

    Parameters
    ----------
    path : path-like
        rosbag2 bag directory (MCAP storage).
    cfg : ReportSettings
        Switch-on, settle time, frame lengths, cylinders.

    Returns
    -------
    BagReport
        The numbers of ``report.json`` and the curves and frames of the figures.

    Raises
    ------
    BagError
        A bad bag, or one without the topics the report needs.
    """
    cfg.validate()
    with BagSource(path, namespace=cfg.namespace) as src:
        ctx = read_small_topics(src, cfg)
        switch = switch_on(ctx, cfg)
        force = ForcePass(ctx, cfg, switch)
        force.run(src)
        frf = None
        if DISPLACEMENT_TOPIC in src.topics:
            src.require_type(DISPLACEMENT_TOPIC, 'acm_msgs/msg/SampledSignal')
            frf = FrfPass(ctx.rate_hz, force.span, cfg.force_topic)
            frf.run(src)
    frames = force.frames
    states = [switch.state(f.start_ns, f.end_ns) for f in frames]
    rep = _new_report(path, ctx, cfg, switch, frames, gaps=force.gaps)
    _off_on_levels(rep, frames, states)
    _long_run(rep, force.long_frames, switch)
    _third_octave(rep, force, ctx)
    band_goal(rep)
    _estimate_errors(rep, frames, states)
    rep.estimated_orders = [
        _order_row(k, t.frames, switch)
        for k, t in sorted(force.order_trackers.items())
        if k in ctx.refs
    ]
    rep.curves = force.curves(has_estimate=ctx.ref is not None)
    if frf is not None:
        rep.curves['frf'] = frf.curves()
        rep.frf_segment_s = FRF_SEGMENT_S
        rep.frf_segments_off = rep.curves['frf']['off'][2]
        rep.frf_segments_on = rep.curves['frf']['on'][2]
        rep.stiffness_at_peaks = stiffness_at_peaks(rep.curves['frf'])
    rep.frames = list(zip(frames, states, strict=True))
    rep.long_frames = [(f, switch.state(f.start_ns, f.end_ns)) for f in force.long_frames]
    return rep


def _new_report(
    path: os.PathLike | str,
    ctx: BagContext,
    cfg: ReportSettings,
    switch: SwitchOn,
    frames: list,
    *,
    gaps: int,
) -> BagReport:
    """The report with what the bag is: force extent, switch-on, crank speed range."""
    rpm = np.array([f.rpm for f in frames]) if frames else ctx.speed_rpm
    return BagReport(
        bag=str(Path(path)),
        force_start_ns=ctx.force_start_ns,
        force_end_ns=ctx.force_end_ns,
        rate_hz=ctx.rate_hz,
        t_on_ns=switch.t_on_ns,
        t_on_source=switch.source,
        speed_source=ctx.speed_source,
        order=firing_order(cfg.cylinders),
        rpm_min=float(np.min(rpm)),
        rpm_max=float(np.max(rpm)),
        run_up=float(np.ptp(rpm)) >= _RUNUP_RPM,
        force_topic=cfg.force_topic,
        late_or_gaps=gaps,
        hardware=ctx.hardware,
        controller=ctx.controller,
        frame_s=cfg.frame_s,
        long_frame_s=cfg.long_frame_s,
    )


def _window_s(frames: list, t0_ns: int) -> list | None:
    """[first start, last end] of ``frames`` [s after ``t0_ns``], None without frames."""
    if not frames:
        return None
    return [(frames[0].start_ns - t0_ns) * 1e-9, (frames[-1].end_ns - t0_ns) * 1e-9]


def _span_s(span: tuple[int, int], start_ns: int, end_ns: int) -> list | None:
    """``span`` [ns] clipped to the force ``start_ns .. end_ns`` [s after ``start_ns``]."""
    a, b = max(span[0], start_ns), min(span[1], end_ns)
    return [(a - start_ns) * 1e-9, (b - start_ns) * 1e-9] if b > a else None


def _off_on_levels(rep: BagReport, frames: list, states: list[str]) -> None:
    """Per state the order level, RMS, firing frequency and window; the reductions."""
    sums = {}
    for s in ('off', 'on'):
        sel = [f for f, st in zip(frames, states, strict=True) if st == s]
        setattr(rep, f'{s}_window_s', _window_s(sel, rep.force_start_ns))
        if not sel:
            continue
        amp = math.sqrt(float(np.mean([abs(f.order) ** 2 for f in sel])))
        rms = math.sqrt(float(np.mean([f.rms**2 for f in sel])))
        fhz = float(np.mean([f.firing_hz for f in sel]))
        sums[s] = (amp, rms)
        setattr(rep, f'order_{s}_n', amp)
        setattr(rep, f'rms_{s}_n', rms)
        setattr(rep, f'firing_hz_{s}', fhz)
        setattr(rep, f'frames_{s}', len(sel))
    if 'off' in sums and 'on' in sums:
        rep.order_reduction_db = db(sums['off'][0] / sums['on'][0])
        rep.rms_reduction_db = db(sums['off'][1] / sums['on'][1])


def _long_run(rep: BagReport, long_frames: list, switch: SwitchOn) -> None:
    """Median and worst reduction per long frame in "on" (against the off level) into ``rep``."""
    on = [f for f in long_frames if switch.state(f.start_ns, f.end_ns) == 'on']
    rep.long_frames_on = len(on)
    rep.long_on_window_s = _window_s(on, rep.force_start_ns)
    for kind, ref, level in (
        ('order', rep.order_off_n, lambda f: abs(f.order)),
        ('rms', rep.rms_off_n, lambda f: f.rms),
    ):
        if not on or ref is None or not ref > 0:
            continue
        red = np.array([20.0 * math.log10(ref / max(level(f), _AMPLITUDE_FLOOR_N)) for f in on])
        worst = int(np.argmin(red))
        setattr(rep, f'{kind}_reduction_median_db', float(np.median(red)))
        setattr(rep, f'{kind}_reduction_worst_db', float(red[worst]))
        setattr(rep, f'{kind}_reduction_worst_t_s', (on[worst].mid_ns - rep.force_start_ns) * 1e-9)


def _third_octave(rep: BagReport, force: ForcePass, ctx: BagContext) -> None:
    """The 1/3-octave table, its Welch segments and the windows they are over, into ``rep``."""
    bands = force.bands
    rep.third_octave = third_octave_table(bands, ctx.rate_hz)
    rep.third_octave_segment_s = bands['off'].n / ctx.rate_hz
    rep.third_octave_resolution_hz = ctx.rate_hz / bands['off'].n
    rep.third_octave_segments_off = bands['off'].segments
    rep.third_octave_segments_on = bands['on'].segments
    if bands['off'].segments:
        rep.third_octave_off_window_s = _span_s(
            force.span['off'], ctx.force_start_ns, ctx.force_end_ns
        )
    if bands['on'].segments:
        rep.third_octave_on_window_s = _span_s(
            force.span['on'], ctx.force_start_ns, ctx.force_end_ns
        )


def _order_row(order: float, frames: list, switch: SwitchOn) -> dict:
    """One estimated order: its level off and on, the reduction, the estimate's errors."""
    states = [switch.state(f.start_ns, f.end_ns) for f in frames]
    row: dict = {'order': order}
    for s in ('off', 'on'):
        sel = [abs(f.order) for f, st in zip(frames, states, strict=True) if st == s]
        row[f'frames_{s}'] = len(sel)
        row[f'{s}_n'] = math.sqrt(float(np.mean(np.square(sel)))) if sel else None
    row['reduction_db'] = (
        db(row['off_n'] / max(row['on_n'], _AMPLITUDE_FLOOR_N))
        if row['off_n'] is not None and row['on_n'] is not None
        else None
    )
    n, amp_db, phase_deg, _ = _estimate_error(frames, states)
    row['estimate_frames'] = n
    row['estimate_amplitude_error_db'] = amp_db
    row['estimate_phase_error_deg'] = phase_deg
    return row


def _estimate_error(frames: list, states: list[str]) -> tuple:
    """Estimated against measured harmonic over the ACM-off frames: ``(frames, mean
    amplitude error [dB], mean phase error [deg], RMS phase error [deg])``, Nones without."""
    est = [
        f
        for f, st in zip(frames, states, strict=True)
        if st == 'off'
        and np.isfinite(f.measured.real)
        and np.isfinite(f.estimated.real)
        and abs(f.measured) > 0
    ]
    if not est:
        return 0, None, None, None
    amp = float(np.mean([db(abs(f.estimated) / abs(f.measured)) for f in est]))
    err = np.degrees(wrap_rad([np.angle(f.estimated) - np.angle(f.measured) for f in est]))
    return len(est), amp, float(np.mean(err)), float(np.sqrt(np.mean(err**2)))


def _estimate_errors(rep: BagReport, frames: list, states: list[str]) -> None:
    """Estimated against measured firing harmonic over the ACM-off frames, into ``rep``."""
    n, amp, phase, phase_rms = _estimate_error(frames, states)
    if n:
        rep.estimate_frames = n
        rep.estimate_amplitude_error_db = amp
        rep.estimate_phase_error_deg = phase
        rep.estimate_phase_rms_deg = phase_rms
