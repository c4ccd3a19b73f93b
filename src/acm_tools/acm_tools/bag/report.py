"""``acm-report``: what the ACM did, from a bag: figures and a short summary.

Usage::

    acm-report BAG [--out DIR] [--on-at S] [--settle S] [--frame-s S] [--cylinders N]

Writes into DIR (default ``<BAG>_report`` beside the bag):

``force_time.png``
    The chassis force ``/lab/transmitted_force`` over time with the ACM off
    and on (time 0: ACM on), a zoom on the switch-on, and the firing-order and
    RMS levels per frame (the paper's Fig. 18 c).
``force_spectrum.png``
    Its amplitude spectrum in dB re 1 N, ACM off and on, firing order marked
    (Fig. 18 d).
``order_vs_rpm.png``
    For a run-up (crank speed spanning 200 rpm or more): the firing-order cut
    and the overall level against rpm.
``harmonic_estimate.png``
    When the bag has ``/acm/harmonic``: estimated against measured amplitude
    and phase of the firing harmonic.
``summary.md``, ``report.json``, ``frames.csv``
    The numbers: firing-order and RMS reduction in dB, the estimator's errors,
    and the per-frame values they come from.

Definitions (all computable from the bag alone; :mod:`acm_tools.bag.orders`):
``t_on`` is ``--on-at`` seconds after the first force sample, or else the
``start_time_ns`` of the first enabled ``/acm/coil_command``. "Off" is the
force before ``t_on``, "on" the force from ``t_on + settle`` (default 0.5 s,
the controller's transient is left out). The force is cut into frames of
``--frame-s`` (0.5 s); a frame counts for a state when it lies wholly inside
it. Per frame the firing order (order ``z / 2``, followed through the crank
speed from ``/engine/cas``, else from ``/acm/harmonic``) is measured by a
Hann-windowed projection, and the AC RMS. A state's order level is the RMS of
its frames' order amplitudes, its RMS the root of their mean square, and the
reductions are ``20 log10(off / on)``.

The bag is read twice, streaming: first the small topics (crank speed,
estimates, commands), then the force, frame by frame; memory does not grow
with the bag beyond a few numbers per block. Outputs are written under a
temporary name and renamed when all are complete.

Exit codes: 0, or 2 with one line on stderr for a bad bag (not found, not a
bag, sqlite3, damaged MCAP, missing topics, unknown types) or argument.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from acm_tools.bag.errors import BagError, MissingTopicError, OutputExistsError
from acm_tools.bag.orders import (
    CrankSpeedTracker,
    OrderTracker,
    SpectrumAccumulator,
    db,
    firing_order,
    wrap_rad,
)
from acm_tools.bag.replay import BagSource

__all__ = [
    'OUTPUT_FILES',
    'BagReport',
    'ReportSettings',
    'analyse_bag',
    'main',
    'write_report',
]

FORCE_TOPIC = '/lab/transmitted_force'
CAS_TOPIC = '/engine/cas'
HARMONIC_TOPIC = '/acm/harmonic'
COMMAND_TOPIC = '/acm/coil_command'

#: Every file the report may write (a re-run removes those it no longer makes).
OUTPUT_FILES = ('force_time.png', 'force_spectrum.png', 'order_vs_rpm.png',
                'harmonic_estimate.png', 'frames.csv', 'report.json', 'summary.md')

_ENVELOPE_POINTS = 3000
_ZOOM_S = 0.25
_RUNUP_RPM = 200.0


@dataclass(frozen=True)
class ReportSettings:
    """How the bag is analysed."""

    on_at_s: float | None = None     # ACM on, seconds after the first force sample [s]
    settle_s: float = 0.5            # left out after t_on [s]
    frame_s: float = 0.5             # analysis frame [s]
    cylinders: int = 4               # inline four-stroke: firing order z / 2
    spectrum_segment_s: float = 2.0  # longest spectrum segment (resolution 0.5 Hz) [s]

    def validate(self) -> None:
        if not 0.05 <= self.frame_s <= 10.0:
            raise BagError(f'--frame-s {self.frame_s!r} must be within 0.05 .. 10 s')
        if not self.settle_s >= 0:
            raise BagError(f'--settle {self.settle_s!r} must not be negative')
        if self.on_at_s is not None and not self.on_at_s >= 0:
            raise BagError(f'--on-at {self.on_at_s!r} must not be negative')
        if not (isinstance(self.cylinders, int) and 2 <= self.cylinders <= 16
                and self.cylinders % 2 == 0):
            raise BagError(f'--cylinders {self.cylinders!r}: an even number 2 .. 16')


@dataclass
class BagReport:
    """The numbers of a report (``report.json``) and the curves for its figures."""

    bag: str
    force_start_ns: int
    force_end_ns: int
    rate_hz: float
    t_on_ns: int | None
    t_on_source: str                    # 'on-at', 'coil_command' or 'none'
    speed_source: str                   # 'engine/cas' or 'acm/harmonic'
    order: float
    rpm_min: float
    rpm_max: float
    run_up: bool
    firing_hz_off: float | None = None
    firing_hz_on: float | None = None
    order_off_n: float | None = None
    order_on_n: float | None = None
    order_reduction_db: float | None = None
    rms_off_n: float | None = None
    rms_on_n: float | None = None
    rms_reduction_db: float | None = None
    frames_off: int = 0
    frames_on: int = 0
    estimate_frames: int = 0
    estimate_amplitude_error_db: float | None = None   # mean 20 log10(est / measured), ACM off
    estimate_phase_error_deg: float | None = None      # mean wrap(est - measured), ACM off
    estimate_phase_rms_deg: float | None = None
    late_or_gaps: int = 0
    curves: dict = field(default_factory=dict, repr=False)
    frames: list = field(default_factory=list, repr=False)

    def numbers(self) -> dict:
        d = asdict(self)
        d.pop('curves')
        d.pop('frames')
        return d


# -- pass 1: the small topics ----------------------------------------------------------------
@dataclass
class _Context:
    speed_t: np.ndarray
    speed_rpm: np.ndarray
    speed_source: str
    ref: tuple | None
    t_on_cmd: int | None
    force_start_ns: int
    force_end_ns: int
    rate_hz: float


def _first_pass(src: BagSource, cfg: ReportSettings) -> _Context:
    src.require([FORCE_TOPIC], why='the chassis force is what the report is about')
    src.require_type(FORCE_TOPIC, 'acm_msgs/msg/SampledSignal')
    have_cas = CAS_TOPIC in src.topics
    have_h = HARMONIC_TOPIC in src.topics
    if not (have_cas or have_h):
        raise MissingTopicError(f'{src.path}: neither {CAS_TOPIC} nor {HARMONIC_TOPIC} in the '
                                f'bag, so the firing frequency is unknown')
    if have_cas:
        src.require_type(CAS_TOPIC, 'acm_msgs/msg/PulseTrain')
    if have_h:
        src.require_type(HARMONIC_TOPIC, 'acm_msgs/msg/HarmonicEstimate')
    have_cmd = COMMAND_TOPIC in src.topics
    if have_cmd:
        src.require_type(COMMAND_TOPIC, 'acm_msgs/msg/CoilCommand')
    order = firing_order(cfg.cylinders)
    tracker = None
    cas_t: list[int] = []
    cas_rpm: list[float] = []
    h_rows: list[tuple] = []
    t_on_cmd = None
    first_force = last_force = None
    topics = [t for t in (CAS_TOPIC, HARMONIC_TOPIC, COMMAND_TOPIC, FORCE_TOPIC)
              if t in src.topics]
    for msg in src.messages(topics):
        if msg.topic == FORCE_TOPIC:
            if first_force is None:
                first_force = msg
            last_force = msg
            continue
        m = src.decode(msg)
        if msg.topic == CAS_TOPIC:
            if tracker is None:
                tracker = CrankSpeedTracker(teeth_per_rev=int(m.teeth_per_rev) or 60,
                                            missing_teeth=int(m.missing_teeth))
            got = tracker.update(m.edge_time_ns)
            if got is not None:
                cas_t.append(got[0])
                cas_rpm.append(got[1])
        elif msg.topic == HARMONIC_TOPIC:
            if not m.valid:
                continue
            orders = np.asarray(m.order, dtype=float)
            hit = np.flatnonzero(np.abs(orders - order) < 1e-6)
            if not hit.size:
                continue
            i = int(hit[0])
            t = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
            h_rows.append((t, float(m.crank_angle_rad), float(m.engine_speed_rad_s),
                           float(m.amplitude_n[i]), float(m.phase_rad[i]),
                           float(m.engine_speed_rpm)))
        elif msg.topic == COMMAND_TOPIC and m.enable:
            t_on_cmd = int(m.start_time_ns) if t_on_cmd is None else min(t_on_cmd,
                                                                          int(m.start_time_ns))
    if first_force is None:
        raise MissingTopicError(f'{src.path}: {FORCE_TOPIC} has no messages')
    f0 = src.decode(first_force)
    f1 = src.decode(last_force)
    rate = float(f0.sample_rate_hz)
    if not rate > 0:
        raise BagError(f'{src.path}: {FORCE_TOPIC} sample rate {rate!r} Hz')
    start = int(f0.start_time_ns)
    end = int(f1.start_time_ns + round(len(f1.data) * 1e9 / rate))
    ref = None
    if h_rows:
        h = np.array(h_rows, dtype=float)
        order_idx = np.argsort(h[:, 0], kind='stable')
        h = h[order_idx]
        ref = (h[:, 0].astype(np.int64), h[:, 1], h[:, 2], h[:, 3], h[:, 4])
    if cas_t:
        speed_t, speed_rpm, source = np.array(cas_t, np.int64), np.array(cas_rpm), 'engine/cas'
    elif h_rows:
        speed_t, speed_rpm, source = ref[0], h[:, 5], 'acm/harmonic'
    else:
        raise MissingTopicError(f'{src.path}: no crank speed in {CAS_TOPIC} or valid '
                                f'{HARMONIC_TOPIC} messages')
    return _Context(speed_t, speed_rpm, source, ref, t_on_cmd, start, end, rate)


# -- pass 2: the force ---------------------------------------------------------------------
class _Envelope:
    """Min and max of the signal per time bucket (the time plot, in bounded memory)."""

    def __init__(self, t0_ns: int, t1_ns: int, points: int) -> None:
        self.t0 = t0_ns
        self.width = max(1, (t1_ns - t0_ns) // points + 1)
        n = points + 1
        self.lo = np.full(n, np.inf)
        self.hi = np.full(n, -np.inf)

    def add(self, t_ns: np.ndarray, x: np.ndarray) -> None:
        idx = np.clip((t_ns - self.t0) // self.width, 0, self.lo.size - 1).astype(np.int64)
        np.minimum.at(self.lo, idx, x)
        np.maximum.at(self.hi, idx, x)

    def curves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ok = np.isfinite(self.lo)
        t = self.t0 + (np.arange(self.lo.size) + 0.5) * self.width
        return t[ok], self.lo[ok], self.hi[ok]


def _state(start_ns: int, end_ns: int, t_on: int | None, settle_ns: int) -> str:
    if t_on is None or end_ns <= t_on:
        return 'off'
    if start_ns >= t_on + settle_ns:
        return 'on'
    return 'transition'


def analyse_bag(path: os.PathLike | str, cfg: ReportSettings = ReportSettings()) -> BagReport:
    """Analyse a bag (two streaming passes); see the module docstring for the definitions.

    Raises
    ------
    BagError
        A bad bag, or one without the topics the report needs.
    """
    cfg.validate()
    with BagSource(path) as src:
        ctx = _first_pass(src, cfg)
        if cfg.on_at_s is not None:
            t_on, t_on_source = ctx.force_start_ns + round(cfg.on_at_s * 1e9), 'on-at'
        elif ctx.t_on_cmd is not None:
            t_on, t_on_source = ctx.t_on_cmd, 'coil_command'
        else:
            t_on, t_on_source = None, 'none'
        settle_ns = round(cfg.settle_s * 1e9)
        order = firing_order(cfg.cylinders)

        def speed(t_ns):
            return np.interp(t_ns, ctx.speed_t, ctx.speed_rpm)

        tracker = OrderTracker(rate_hz=ctx.rate_hz, frame_s=cfg.frame_s, speed=speed,
                               order=order, reference=ctx.ref)
        span = {'off': (ctx.force_start_ns, t_on if t_on is not None else ctx.force_end_ns),
                'on': (t_on + settle_ns if t_on is not None else ctx.force_end_ns,
                       ctx.force_end_ns)}
        halves = [(b - a) * 1e-9 / 2 for a, b in span.values() if b > a]
        seg_s = min(cfg.spectrum_segment_s, max([0.25, *halves]))
        fmax = max(250.0, 6 * order * float(np.max(ctx.speed_rpm)) / 60.0)
        spectra = {s: SpectrumAccumulator(rate_hz=ctx.rate_hz, segment_s=seg_s,
                                          max_frequency_hz=fmax) for s in ('off', 'on')}
        env = _Envelope(ctx.force_start_ns, ctx.force_end_ns, _ENVELOPE_POINTS)
        zoom_t: list[np.ndarray] = []
        zoom_x: list[np.ndarray] = []
        period = 1e9 / ctx.rate_hz
        expected = None
        gaps = 0
        for msg in src.messages([FORCE_TOPIC]):
            m = src.decode(msg)
            x = np.asarray(m.data, dtype=float)
            if not x.size:
                continue
            start = int(m.start_time_ns)
            if abs(float(m.sample_rate_hz) - ctx.rate_hz) > 1e-6 * ctx.rate_hz:
                raise BagError(f'{src.path}: {FORCE_TOPIC} changes its sample rate to '
                               f'{m.sample_rate_hz!r} Hz at message {msg.index}')
            if expected is not None and abs(start - expected) > 0.5 * period:
                gaps += 1
                for acc in spectra.values():
                    acc.break_()
            expected = start + x.size * period
            t = start + np.arange(x.size) * period
            tracker.add(start, x)
            env.add(t.astype(np.int64), x)
            for s, (a, b) in span.items():
                sel = (t >= a) & (t < b)
                if not sel.any():
                    continue
                if not sel[0]:
                    spectra[s].break_()     # the state begins inside this block
                spectra[s].add(x[sel])
                if not sel[-1]:
                    spectra[s].break_()     # ... or ends inside it
            if t_on is not None:
                near = np.abs(t - t_on) <= _ZOOM_S * 1e9
                if np.any(near):
                    zoom_t.append(t[near])
                    zoom_x.append(x[near])
    frames = tracker.frames
    states = [_state(f.start_ns, f.end_ns, t_on, settle_ns) for f in frames]
    rpm = np.array([f.rpm for f in frames]) if frames else ctx.speed_rpm
    rep = BagReport(
        bag=str(Path(path)), force_start_ns=ctx.force_start_ns, force_end_ns=ctx.force_end_ns,
        rate_hz=ctx.rate_hz, t_on_ns=t_on, t_on_source=t_on_source,
        speed_source=ctx.speed_source, order=order, rpm_min=float(np.min(rpm)),
        rpm_max=float(np.max(rpm)), run_up=float(np.ptp(rpm)) >= _RUNUP_RPM,
        late_or_gaps=gaps)
    sums = {}
    for s in ('off', 'on'):
        sel = [f for f, st in zip(frames, states, strict=True) if st == s]
        if not sel:
            continue
        amp = math.sqrt(float(np.mean([abs(f.order) ** 2 for f in sel])))
        rms = math.sqrt(float(np.mean([f.rms ** 2 for f in sel])))
        fhz = float(np.mean([f.firing_hz for f in sel]))
        sums[s] = (amp, rms)
        setattr(rep, f'order_{s}_n', amp)
        setattr(rep, f'rms_{s}_n', rms)
        setattr(rep, f'firing_hz_{s}', fhz)
        setattr(rep, f'frames_{s}', len(sel))
    if 'off' in sums and 'on' in sums:
        rep.order_reduction_db = db(sums['off'][0] / sums['on'][0])
        rep.rms_reduction_db = db(sums['off'][1] / sums['on'][1])
    est = [f for f, st in zip(frames, states, strict=True)
           if st == 'off' and np.isfinite(f.measured.real) and np.isfinite(f.estimated.real)
           and abs(f.measured) > 0]
    if est:
        rep.estimate_frames = len(est)
        rep.estimate_amplitude_error_db = float(np.mean([db(abs(f.estimated) / abs(f.measured))
                                                         for f in est]))
        err = np.degrees(wrap_rad([np.angle(f.estimated) - np.angle(f.measured) for f in est]))
        rep.estimate_phase_error_deg = float(np.mean(err))
        rep.estimate_phase_rms_deg = float(np.sqrt(np.mean(err ** 2)))
    et, elo, ehi = env.curves()
    rep.curves = {
        'envelope': (et, elo, ehi),
        'zoom': (np.concatenate(zoom_t) if zoom_t else np.zeros(0),
                 np.concatenate(zoom_x) if zoom_x else np.zeros(0)),
        'spectrum': {s: (a.frequencies_hz, a.amplitude, a.segments) for s, a in spectra.items()},
        'has_estimate': ctx.ref is not None,
    }
    rep.frames = list(zip(frames, states, strict=True))
    return rep


# -- output --------------------------------------------------------------------------------
def _t_axis(t_ns, rep: BagReport):
    ref = rep.t_on_ns if rep.t_on_ns is not None else rep.force_start_ns
    return (np.asarray(t_ns, dtype=float) - ref) * 1e-9


def _fmt(x, spec: str = '.2f', unit: str = '') -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'n/a'
    return f'{x:{spec}}{unit}'


def _summary_md(rep: BagReport, figures: list[str]) -> str:
    on = ('never (no enabled /acm/coil_command, no --on-at)' if rep.t_on_ns is None else
          f'{(rep.t_on_ns - rep.force_start_ns) * 1e-9:.3f} s after the first force sample '
          f'(from {rep.t_on_source})')
    lines = [
        f'# ACM report: `{rep.bag}`',
        '',
        f'- force: {FORCE_TOPIC}, {(rep.force_end_ns - rep.force_start_ns) * 1e-9:.2f} s at '
        f'{rep.rate_hz:g} Hz',
        f'- ACM on: {on}',
        f'- crank speed from /{rep.speed_source}: {rep.rpm_min:.0f} .. {rep.rpm_max:.0f} rpm'
        f'{" (run-up)" if rep.run_up else ""}; firing order {rep.order:g}',
        '',
        '| | ACM off | ACM on | reduction |',
        '|---|---|---|---|',
        f'| firing frequency | {_fmt(rep.firing_hz_off, ".2f", " Hz")} | '
        f'{_fmt(rep.firing_hz_on, ".2f", " Hz")} | |',
        f'| firing-order force | {_fmt(rep.order_off_n, ".3g", " N")} | '
        f'{_fmt(rep.order_on_n, ".3g", " N")} | **{_fmt(rep.order_reduction_db, ".1f", " dB")}**'
        f' |',
        f'| RMS force (AC) | {_fmt(rep.rms_off_n, ".3g", " N")} | '
        f'{_fmt(rep.rms_on_n, ".3g", " N")} | **{_fmt(rep.rms_reduction_db, ".1f", " dB")}** |',
        f'| frames | {rep.frames_off} | {rep.frames_on} | |',
        '',
    ]
    if rep.estimate_frames:
        lines += [
            f'Estimated vs measured firing harmonic (ACM off, {rep.estimate_frames} frames): '
            f'amplitude {_fmt(rep.estimate_amplitude_error_db, "+.2f", " dB")}, phase '
            f'{_fmt(rep.estimate_phase_error_deg, "+.1f", " deg")} '
            f'(RMS {_fmt(rep.estimate_phase_rms_deg, ".1f", " deg")}).',
            '',
        ]
    if rep.late_or_gaps:
        lines += [f'Note: {rep.late_or_gaps} gaps in the force samples.', '']
    lines += ['Figures: ' + ', '.join(f'[{f}]({f})' for f in figures), '',
              'Definitions: see `acm-report --help` and acm_tools/bag/report.py.', '']
    return '\n'.join(lines)


def _plot(rep: BagReport, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    made = []
    frames = rep.frames
    colors = {'off': '0.55', 'on': 'tab:blue', 'transition': 'tab:orange'}
    t_label = 't - t_on [s]' if rep.t_on_ns is not None else 't [s]'
    # Fig. 18 c: time domain.
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), constrained_layout=True)
    et, elo, ehi = rep.curves['envelope']
    ts = _t_axis(et, rep)
    if rep.t_on_ns is None:
        axes[0].fill_between(ts, elo, ehi, color=colors['off'], lw=0, label='ACM off')
    else:
        off = ts < 0
        axes[0].fill_between(ts[off], elo[off], ehi[off], color=colors['off'], lw=0,
                             label='ACM off')
        axes[0].fill_between(ts[~off], elo[~off], ehi[~off], color=colors['on'], lw=0,
                             label='ACM on')
        axes[0].axvline(0.0, color='k', lw=0.8, ls='--')
    axes[0].set(xlabel=t_label, ylabel='transmitted force [N]',
                title='Chassis force (min/max envelope)')
    axes[0].legend(loc='upper right')
    zt, zx = rep.curves['zoom']
    if zt.size:
        axes[1].plot(_t_axis(zt, rep), zx, color='k', lw=0.6)
        axes[1].axvline(0.0, color='k', lw=0.8, ls='--')
    axes[1].set(xlabel=t_label, ylabel='force [N]', title='Switch-on, full resolution')
    if frames:
        tm = _t_axis([f.mid_ns for f, _ in frames], rep)
        axes[2].plot(tm, [20 * np.log10(max(abs(f.order), 1e-12)) for f, _ in frames],
                     '.-', label=f'order {rep.order:g}')
        axes[2].plot(tm, [20 * np.log10(max(f.rms, 1e-12)) for f, _ in frames], '.-',
                     label='RMS (AC)')
        axes[2].legend(loc='upper right')
    axes[2].set(xlabel=t_label, ylabel='level [dB re 1 N]', title='Per frame')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(out / 'force_time.png', dpi=110)
    plt.close(fig)
    made.append('force_time.png')
    # Fig. 18 d: spectrum.
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    for s, (freqs, amp, nseg) in rep.curves['spectrum'].items():
        if nseg:
            ax.plot(freqs, 20 * np.log10(np.maximum(amp, 1e-9)), color=colors[s], lw=0.9,
                    label=f'ACM {s} ({nseg} segments)')
    for s in ('off', 'on'):
        f = getattr(rep, f'firing_hz_{s}')
        if f is not None:
            ax.axvline(f, color=colors[s], ls='--', lw=0.8)
    fhz = rep.firing_hz_off if rep.firing_hz_off is not None else rep.firing_hz_on
    if fhz is not None and rep.order_reduction_db is not None:
        ax.annotate(f'firing order: {rep.order_reduction_db:.1f} dB', xy=(fhz, 0.98),
                    xycoords=('data', 'axes fraction'), ha='left', va='top')
    ax.set(xlabel='frequency [Hz]', ylabel='amplitude [dB re 1 N]',
           title='Chassis force spectrum' + (f' (firing order at {fhz:.1f} Hz)' if fhz else ''))
    ax.set_xlim(0, max(4 * fhz if fhz else 0, 100.0))
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right')
    fig.savefig(out / 'force_spectrum.png', dpi=110)
    plt.close(fig)
    made.append('force_spectrum.png')
    if rep.run_up and frames:
        fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
        for s in ('off', 'on'):
            sel = [f for f, st in frames if st == s]
            if sel:
                r = [f.rpm for f in sel]
                ax.plot(r, [20 * np.log10(max(abs(f.order), 1e-12)) for f in sel], '.-',
                        color=colors[s], label=f'order {rep.order:g}, ACM {s}')
                ax.plot(r, [20 * np.log10(max(f.rms, 1e-12)) for f in sel], ':',
                        color=colors[s], label=f'overall RMS, ACM {s}')
        ax.set(xlabel='crank speed [rev/min]', ylabel='level [dB re 1 N]',
               title='Firing-order cut and overall level against speed')
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.savefig(out / 'order_vs_rpm.png', dpi=110)
        plt.close(fig)
        made.append('order_vs_rpm.png')
    est = [(f, s) for f, s in frames if np.isfinite(f.estimated.real)
           and np.isfinite(f.measured.real)]
    if est:
        fig, axes = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True, sharex=True)
        tm = _t_axis([f.mid_ns for f, _ in est], rep)
        axes[0].plot(tm, [abs(f.estimated) for f, _ in est], '.-', label='estimated')
        axes[0].plot(tm, [abs(f.measured) for f, _ in est], '.-', label='measured')
        axes[0].set(ylabel='amplitude [N]', title='Firing harmonic: estimate vs measurement '
                    '(comparable while the ACM is off)')
        axes[1].plot(tm, np.degrees([np.angle(f.estimated) for f, _ in est]), '.-',
                     label='estimated')
        axes[1].plot(tm, np.degrees([np.angle(f.measured) for f, _ in est]), '.-',
                     label='measured')
        axes[1].set(xlabel=t_label, ylabel='phase [deg]')
        lo, hi = axes[1].get_ylim()
        if hi - lo < 10.0:                  # do not blow hundredths of a degree up
            mid = 0.5 * (lo + hi)
            axes[1].set_ylim(mid - 5.0, mid + 5.0)
        for ax in axes:
            if rep.t_on_ns is not None:
                ax.axvline(0.0, color='k', lw=0.8, ls='--')
            ax.grid(True, alpha=0.3)
            ax.legend(loc='upper right')
        fig.savefig(out / 'harmonic_estimate.png', dpi=110)
        plt.close(fig)
        made.append('harmonic_estimate.png')
    return made


def _frames_csv(rep: BagReport, path: Path) -> None:
    with path.open('w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['t_mid_s', 'state', 'rpm', 'firing_hz', 'order_amplitude_n', 'rms_n',
                    'estimated_amplitude_n', 'estimated_phase_rad', 'measured_amplitude_n',
                    'measured_phase_rad'])
        for fr, st in rep.frames:
            w.writerow([f'{(fr.mid_ns - rep.force_start_ns) * 1e-9:.6f}', st, f'{fr.rpm:.3f}',
                        f'{fr.firing_hz:.5f}', f'{abs(fr.order):.6g}', f'{fr.rms:.6g}',
                        f'{abs(fr.estimated):.6g}', f'{np.angle(fr.estimated):.6f}',
                        f'{abs(fr.measured):.6g}', f'{np.angle(fr.measured):.6f}'])


def write_report(rep: BagReport, out: os.PathLike | str) -> list[Path]:
    """Write figures, ``summary.md``, ``report.json`` and ``frames.csv`` into ``out``.

    Everything goes to a temporary folder first and is moved into ``out`` only
    when complete; files of an earlier report that this one does not make are
    removed.

    Raises
    ------
    OutputExistsError
        ``out`` exists and is not a directory.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f'{out}: exists and is not a directory')
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f'.{out.name}.partial-{os.getpid()}'
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        made = _plot(rep, tmp)
        _frames_csv(rep, tmp / 'frames.csv')
        (tmp / 'report.json').write_text(json.dumps(rep.numbers(), indent=2) + '\n',
                                         encoding='utf-8')
        (tmp / 'summary.md').write_text(_summary_md(rep, made), encoding='utf-8')
        files = [*made, 'frames.csv', 'report.json', 'summary.md']
        if not out.exists():
            os.rename(tmp, out)
        else:
            for name in OUTPUT_FILES:
                if name not in files and (out / name).exists():
                    (out / name).unlink()
            for name in files:             # summary.md last: it marks a complete report
                os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / f for f in files]


def main(args: list[str] | None = None) -> int:
    """Entry point of ``acm-report``."""
    argv = list(sys.argv[1:] if args is None else args[1:])
    p = argparse.ArgumentParser(
        prog='acm-report', description='Figures and a summary of what the ACM did, from a bag.')
    p.add_argument('bag', type=Path, help='rosbag2 bag directory (MCAP storage)')
    p.add_argument('--out', type=Path, default=None, metavar='DIR',
                   help='output folder (default: <BAG>_report beside the bag)')
    p.add_argument('--on-at', type=float, default=None, metavar='S',
                   help='ACM on S seconds after the first force sample (default: the first '
                        'enabled /acm/coil_command)')
    p.add_argument('--settle', type=float, default=0.5, metavar='S',
                   help='seconds after switch-on left out of "on" (default 0.5)')
    p.add_argument('--frame-s', type=float, default=0.5, metavar='S',
                   help='analysis frame length (default 0.5)')
    p.add_argument('--cylinders', type=int, default=4, metavar='N',
                   help='cylinders of the inline four-stroke engine (default 4)')
    ns = p.parse_args(argv)
    out = ns.out if ns.out is not None else ns.bag.parent / f'{ns.bag.name}_report'
    cfg = ReportSettings(on_at_s=ns.on_at, settle_s=ns.settle, frame_s=ns.frame_s,
                         cylinders=ns.cylinders)
    try:
        rep = analyse_bag(ns.bag, cfg)
        files = write_report(rep, out)
    except BagError as exc:
        print(f'acm-report: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'acm-report: {exc.filename or out}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    print(f'acm-report: {out}: {len(files)} files; firing order '
          f'{_fmt(rep.order_reduction_db, ".1f", " dB")}, RMS '
          f'{_fmt(rep.rms_reduction_db, ".1f", " dB")}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
