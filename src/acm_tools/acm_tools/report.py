"""``acm-report``: what the ACM did, from a bag: figures and a short summary.

Usage::

    acm-report BAG [--out DIR] [--on-at S] [--settle S] [--frame-s S] [--long-frame-s S]
               [--cylinders N]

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
``third_octave.png``
    The 1/3-octave band levels of the chassis force (5 Hz .. 2 kHz), ACM off
    and on, and the change per band in dB.
``summary.md``, ``report.json``, ``frames.csv``
    The numbers: firing-order and RMS reduction in dB, their median and worst
    1 s frame over the ACM-on part, the 1/3-octave table, the estimator's
    errors, and the per-frame values they come from (every figure with the
    window it is over).

Definitions (all computable from the bag alone; :mod:`acm_tools.orders`):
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

A long run is judged by frames of ``--long-frame-s`` (1 s): every such frame
wholly inside "on" gets its own reduction ``20 log10(off / frame)`` against
the off level above (firing order and RMS alike); the report gives the
median and the worst (smallest) of them, and when the worst frame was.

The 1/3-octave table: Welch PSD (Hann, 50 % overlap, one segment length for
off and on, at most 4 s and at most half the shorter state) of the off and
of the on force, integrated over the exact band edges ``fm 10**(-1/20) ..
fm 10**(1/20)`` with ``fm = 1000 * 10**(n/10)`` Hz (bins weighted by their
overlap with the band), for the IEC 61260 base-10 nominal centres 5 Hz .. 2
kHz; per band the RMS force off and on and ``change_db = 20 log10(on /
off)`` (positive: the ACM raised the band). The goal "no band above 0.03 N
RMS raised by more than 1 dB" is checked over the bands whose ACM-on level
exceeds 0.03 N RMS (``worst_band_rise_db``, ``band_goal_met``).

Times in ``report.json`` and the summary (``*_window_*``, ``*_t_s``) are
seconds after the first force sample, like ``--on-at`` and ``frames.csv``.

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

from acm_bag.errors import BagError, MissingTopicError, OutputExistsError
from acm_bag.replay import BagSource
from acm_tools.orders import (
    CrankSpeedTracker,
    OrderTracker,
    SpectrumAccumulator,
    db,
    firing_order,
    wrap_rad,
)

__all__ = [
    'BAND_FLOOR_N',
    'BAND_RISE_LIMIT_DB',
    'OUTPUT_FILES',
    'THIRD_OCTAVE_CENTRES_HZ',
    'BagReport',
    'ReportSettings',
    'analyse_bag',
    'band_rms',
    'main',
    'third_octave_edges_hz',
    'write_report',
]

FORCE_TOPIC = '/lab/transmitted_force'
CAS_TOPIC = '/engine/cas'
HARMONIC_TOPIC = '/acm/harmonic'
COMMAND_TOPIC = '/acm/coil_command'

#: Every file the report may write (a re-run removes those it no longer makes).
OUTPUT_FILES = ('force_time.png', 'force_spectrum.png', 'order_vs_rpm.png',
                'harmonic_estimate.png', 'third_octave.png', 'frames.csv', 'report.json',
                'summary.md')

#: IEC 61260-1 base-10 nominal 1/3-octave centre frequencies of the table [Hz].
THIRD_OCTAVE_CENTRES_HZ = (5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0, 63.0,
                           80.0, 100.0, 125.0, 160.0, 200.0, 250.0, 315.0, 400.0, 500.0, 630.0,
                           800.0, 1000.0, 1250.0, 1600.0, 2000.0)
#: Bands whose ACM-on level exceeds this count for the band goal [N RMS].
BAND_FLOOR_N = 0.03
#: The band goal: no counted band raised by more than this [dB].
BAND_RISE_LIMIT_DB = 1.0

_ENVELOPE_POINTS = 3000
_ZOOM_S = 0.25
_RUNUP_RPM = 200.0
_LEVEL_FLOOR_N = 1e-9        # band levels below this count as this (finite dB) [N RMS]
_AMPLITUDE_FLOOR_N = 1e-12   # frame levels below this count as this (finite dB) [N]


@dataclass(frozen=True)
class ReportSettings:
    """How the bag is analysed.

    Attributes
    ----------
    on_at_s : float or None
        ACM on, seconds after the first force sample [s]; None: from the first
        enabled ``/acm/coil_command``.
    settle_s : float
        Left out after ``t_on`` [s].
    frame_s : float
        Analysis frame of the off/on levels and ``frames.csv`` [s].
    long_frame_s : float
        Frame of the long-run median and worst reduction [s].
    cylinders : int
        Inline four-stroke: firing order ``z / 2`` [1].
    spectrum_segment_s : float
        Longest segment of ``force_spectrum.png`` (resolution 0.5 Hz) [s].
    third_octave_segment_s : float
        Longest Welch segment of the 1/3-octave table (resolution 0.25 Hz) [s].
    """

    on_at_s: float | None = None
    settle_s: float = 0.5
    frame_s: float = 0.5
    cylinders: int = 4
    spectrum_segment_s: float = 2.0
    long_frame_s: float = 1.0
    third_octave_segment_s: float = 4.0

    def validate(self) -> None:
        """Raise :class:`BagError` (one line, the option named) for a bad setting."""
        if not 0.05 <= self.frame_s <= 10.0:
            raise BagError(f'--frame-s {self.frame_s!r} must be within 0.05 .. 10 s')
        if not 0.05 <= self.long_frame_s <= 60.0:
            raise BagError(f'--long-frame-s {self.long_frame_s!r} must be within 0.05 .. 60 s')
        if not 0.25 <= self.third_octave_segment_s <= 60.0:
            raise BagError(f'third_octave_segment_s {self.third_octave_segment_s!r} must be '
                           f'within 0.25 .. 60 s')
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
    # Windows of the figures above: [start, end] of their frames, s after the first force sample.
    off_window_s: list | None = None
    on_window_s: list | None = None
    frame_s: float = 0.5                                # frame of the figures above [s]
    # Long run: one reduction per long frame wholly in "on", against order_off_n / rms_off_n.
    long_frame_s: float = 1.0
    long_frames_on: int = 0
    long_on_window_s: list | None = None
    order_reduction_median_db: float | None = None
    order_reduction_worst_db: float | None = None    # the smallest frame reduction
    order_reduction_worst_t_s: float | None = None   # mid of that frame [s after first sample]
    rms_reduction_median_db: float | None = None
    rms_reduction_worst_db: float | None = None
    rms_reduction_worst_t_s: float | None = None
    # 1/3-octave bands of the chassis force: dicts centre_hz, lower_hz, upper_hz,
    # off_n_rms, on_n_rms, change_db (20 log10(on / off), positive: raised).
    third_octave: list = field(default_factory=list)
    third_octave_segment_s: float | None = None
    third_octave_resolution_hz: float | None = None
    third_octave_segments_off: int = 0
    third_octave_segments_on: int = 0
    third_octave_off_window_s: list | None = None
    third_octave_on_window_s: list | None = None
    band_floor_n: float = BAND_FLOOR_N
    band_rise_limit_db: float = BAND_RISE_LIMIT_DB
    worst_band_rise_db: float | None = None          # largest change_db, bands on > floor
    worst_band_centre_hz: float | None = None
    band_goal_met: bool | None = None                # worst_band_rise_db <= the limit
    curves: dict = field(default_factory=dict, repr=False)
    frames: list = field(default_factory=list, repr=False)
    long_frames: list = field(default_factory=list, repr=False)

    def numbers(self) -> dict:
        """The ``report.json`` content: every field but the curves and the frame lists."""
        d = asdict(self)
        d.pop('curves')
        d.pop('frames')
        d.pop('long_frames')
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


def third_octave_edges_hz(centre_hz: float) -> tuple[float, float]:
    """Exact edges of the base-10 1/3-octave band with nominal centre ``centre_hz`` [Hz].

    Parameters
    ----------
    centre_hz : float
        IEC 61260-1 nominal centre frequency (5, 6.3, 8, ..., 2000) [Hz].

    Returns
    -------
    (lower, upper) : tuple of float
        ``fm 10**(-1/20)`` and ``fm 10**(1/20)`` with the exact mid-band
        frequency ``fm = 1000 * 10**(n/10)`` nearest the nominal one [Hz];
        neighbouring bands share their edges.
    """
    n = round(10.0 * math.log10(centre_hz / 1000.0))
    fm = 1000.0 * 10.0 ** (n / 10.0)
    return fm * 10.0 ** (-1.0 / 20.0), fm * 10.0 ** (1.0 / 20.0)


def band_rms(freqs_hz: np.ndarray, psd: np.ndarray, lower_hz: float, upper_hz: float) -> float:
    """RMS of a one-sided PSD integrated over ``lower_hz .. upper_hz`` [unit of the signal].

    Parameters
    ----------
    freqs_hz : array
        Equally spaced bin frequencies from 0 [Hz].
    psd : array
        One-sided power spectral density per bin [unit**2 / Hz].
    lower_hz, upper_hz : float
        Band edges [Hz].

    Notes
    -----
    Bin ``k`` stands for ``f_k - df/2 .. f_k + df/2`` and counts with the part
    of that interval inside the band, so the edges are exact, not rounded to
    bins.
    """
    f = np.asarray(freqs_hz, dtype=float)
    if f.size < 2:
        return float('nan')
    df = f[1] - f[0]
    overlap = np.clip(np.minimum(f + df / 2, upper_hz) - np.maximum(f - df / 2, lower_hz),
                      0.0, None)
    return math.sqrt(max(0.0, float(np.sum(np.asarray(psd, dtype=float) * overlap))))


def _psd(acc: SpectrumAccumulator) -> np.ndarray:
    """One-sided PSD [N**2 / Hz] from a :class:`SpectrumAccumulator`'s amplitude spectrum.

    The accumulator scales a bin as ``2 |X| / sum w`` (peak amplitude), the
    density is ``2 |X|**2 / (fs sum w**2)``: ``amp**2 (sum w)**2 / (2 fs sum w**2)``.
    """
    w = np.hanning(acc.n)
    return acc.amplitude ** 2 * float(w.sum()) ** 2 / (2.0 * acc.rate_hz * float(np.sum(w * w)))


def _third_octave_table(spectra: dict, rate_hz: float) -> list[dict]:
    """Rows ``centre_hz, lower_hz, upper_hz, off_n_rms, on_n_rms, change_db``.

    Bands above the Nyquist frequency are left out; a state without a Welch
    segment has None levels; ``change_db`` is ``20 log10(on / off)`` with
    levels below 1e-9 N counted as 1e-9 N [dB].
    """
    psd = {s: (_psd(a) if a.segments else None) for s, a in spectra.items()}
    freqs = spectra['off'].frequencies_hz
    rows = []
    for fc in THIRD_OCTAVE_CENTRES_HZ:
        lo, hi = third_octave_edges_hz(fc)
        if hi > rate_hz / 2:
            continue
        lv = {s: (band_rms(freqs, p, lo, hi) if p is not None else None) for s, p in psd.items()}
        change = None
        if lv['off'] is not None and lv['on'] is not None:
            change = db(max(lv['on'], _LEVEL_FLOOR_N) / max(lv['off'], _LEVEL_FLOOR_N))
        rows.append({'centre_hz': fc, 'lower_hz': lo, 'upper_hz': hi, 'off_n_rms': lv['off'],
                     'on_n_rms': lv['on'], 'change_db': change})
    return rows


def _window_s(frames: list, t0_ns: int) -> list | None:
    """[first start, last end] of ``frames`` [s after ``t0_ns``], None without frames."""
    if not frames:
        return None
    return [(frames[0].start_ns - t0_ns) * 1e-9, (frames[-1].end_ns - t0_ns) * 1e-9]


def _span_s(span: tuple[int, int], start_ns: int, end_ns: int) -> list | None:
    """``span`` [ns] clipped to the force ``start_ns .. end_ns`` [s after ``start_ns``]."""
    a, b = max(span[0], start_ns), min(span[1], end_ns)
    return [(a - start_ns) * 1e-9, (b - start_ns) * 1e-9] if b > a else None


def _long_run(rep: BagReport, long_frames: list, t_on: int | None, settle_ns: int) -> None:
    """Median and worst reduction per long frame in "on" (module docstring) into ``rep``."""
    on = [f for f in long_frames if _state(f.start_ns, f.end_ns, t_on, settle_ns) == 'on']
    rep.long_frames_on = len(on)
    rep.long_on_window_s = _window_s(on, rep.force_start_ns)
    for kind, ref, level in (('order', rep.order_off_n, lambda f: abs(f.order)),
                             ('rms', rep.rms_off_n, lambda f: f.rms)):
        if not on or ref is None or not ref > 0:
            continue
        red = np.array([20.0 * math.log10(ref / max(level(f), _AMPLITUDE_FLOOR_N)) for f in on])
        worst = int(np.argmin(red))
        setattr(rep, f'{kind}_reduction_median_db', float(np.median(red)))
        setattr(rep, f'{kind}_reduction_worst_db', float(red[worst]))
        setattr(rep, f'{kind}_reduction_worst_t_s', (on[worst].mid_ns - rep.force_start_ns) * 1e-9)


def _band_goal(rep: BagReport) -> None:
    """The largest change among bands whose ACM-on level exceeds the floor, into ``rep``."""
    counted = [r for r in rep.third_octave if r['on_n_rms'] is not None
               and r['change_db'] is not None and r['on_n_rms'] > rep.band_floor_n
               and math.isfinite(r['change_db'])]
    if counted:
        worst = max(counted, key=lambda r: r['change_db'])
        rep.worst_band_rise_db = worst['change_db']
        rep.worst_band_centre_hz = worst['centre_hz']
        rep.band_goal_met = bool(worst['change_db'] <= rep.band_rise_limit_db)
    elif any(r['change_db'] is not None for r in rep.third_octave):
        rep.band_goal_met = True            # no band above the floor: none raised above it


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
        # The long-run frames: the same per-frame measurement, a second frame length.
        long_tracker = None if cfg.long_frame_s == cfg.frame_s else OrderTracker(
            rate_hz=ctx.rate_hz, frame_s=cfg.long_frame_s, speed=speed, order=order)
        span = {'off': (ctx.force_start_ns, t_on if t_on is not None else ctx.force_end_ns),
                'on': (t_on + settle_ns if t_on is not None else ctx.force_end_ns,
                       ctx.force_end_ns)}
        halves = [(b - a) * 1e-9 / 2 for a, b in span.values() if b > a]
        seg_s = min(cfg.spectrum_segment_s, max([0.25, *halves]))
        fmax = max(250.0, 6 * order * float(np.max(ctx.speed_rpm)) / 60.0)
        spectra = {s: SpectrumAccumulator(rate_hz=ctx.rate_hz, segment_s=seg_s,
                                          max_frequency_hz=fmax) for s in ('off', 'on')}
        # 1/3 octaves: one segment length for both states (the same leakage and resolution).
        lengths = [(b - a) * 1e-9 for a, b in span.values() if b > a]
        band_seg_s = min(cfg.third_octave_segment_s, max([0.25, min(lengths, default=0) / 2]))
        band_fmax = third_octave_edges_hz(THIRD_OCTAVE_CENTRES_HZ[-1])[1] * 1.05
        bands = {s: SpectrumAccumulator(rate_hz=ctx.rate_hz, segment_s=band_seg_s,
                                        max_frequency_hz=band_fmax) for s in ('off', 'on')}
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
                for acc in (*spectra.values(), *bands.values()):
                    acc.break_()
            expected = start + x.size * period
            t = start + np.arange(x.size) * period
            tracker.add(start, x)
            if long_tracker is not None:
                long_tracker.add(start, x)
            env.add(t.astype(np.int64), x)
            for s, (a, b) in span.items():
                sel = (t >= a) & (t < b)
                if not sel.any():
                    continue
                for acc in (spectra[s], bands[s]):
                    if not sel[0]:
                        acc.break_()        # the state begins inside this block
                    acc.add(x[sel])
                    if not sel[-1]:
                        acc.break_()        # ... or ends inside it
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
        late_or_gaps=gaps, frame_s=cfg.frame_s, long_frame_s=cfg.long_frame_s)
    sums = {}
    for s in ('off', 'on'):
        sel = [f for f, st in zip(frames, states, strict=True) if st == s]
        setattr(rep, f'{s}_window_s', _window_s(sel, ctx.force_start_ns))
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
    long_frames = frames if long_tracker is None else long_tracker.frames
    _long_run(rep, long_frames, t_on, settle_ns)
    rep.third_octave = _third_octave_table(bands, ctx.rate_hz)
    rep.third_octave_segment_s = bands['off'].n / ctx.rate_hz
    rep.third_octave_resolution_hz = ctx.rate_hz / bands['off'].n
    rep.third_octave_segments_off = bands['off'].segments
    rep.third_octave_segments_on = bands['on'].segments
    if bands['off'].segments:
        rep.third_octave_off_window_s = _span_s(span['off'], ctx.force_start_ns,
                                                ctx.force_end_ns)
    if bands['on'].segments:
        rep.third_octave_on_window_s = _span_s(span['on'], ctx.force_start_ns, ctx.force_end_ns)
    _band_goal(rep)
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
    rep.long_frames = [(f, _state(f.start_ns, f.end_ns, t_on, settle_ns)) for f in long_frames]
    return rep


# -- output --------------------------------------------------------------------------------
def _t_axis(t_ns, rep: BagReport):
    ref = rep.t_on_ns if rep.t_on_ns is not None else rep.force_start_ns
    return (np.asarray(t_ns, dtype=float) - ref) * 1e-9


def _fmt(x, spec: str = '.2f', unit: str = '') -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return 'n/a'
    return f'{x:{spec}}{unit}'


def _win(w: list | None) -> str:
    """``'4.0-60.0 s'`` for a window [s], ``'n/a'`` for None."""
    return 'n/a' if w is None else f'{w[0]:.1f}-{w[1]:.1f} s'


def _frames_of(n: int, frame_s: float) -> str:
    return f'{n} frame{"" if n == 1 else "s"} of {frame_s:g} s'


def _window_lines(rep: BagReport) -> list[str]:
    """What each figure is over, one line each (the summary and the terminal)."""
    off = _frames_of(rep.frames_off, rep.frame_s)
    on = _frames_of(rep.frames_on, rep.frame_s)
    lines = [f'ACM off {_win(rep.off_window_s)} ({off}) vs ACM on {_win(rep.on_window_s)} '
             f'({on}): firing order {_fmt(rep.order_reduction_db, ".1f", " dB")}, RMS '
             f'{_fmt(rep.rms_reduction_db, ".1f", " dB")}']
    if rep.long_frames_on:
        long = _frames_of(rep.long_frames_on, rep.long_frame_s)
        lines.append(
            f'ACM on {_win(rep.long_on_window_s)}, {long}: firing order median '
            f'{_fmt(rep.order_reduction_median_db, ".1f", " dB")}, worst '
            f'{_fmt(rep.order_reduction_worst_db, ".1f", " dB")} '
            f'(at {_fmt(rep.order_reduction_worst_t_s, ".1f", " s")}); RMS median '
            f'{_fmt(rep.rms_reduction_median_db, ".1f", " dB")}, worst '
            f'{_fmt(rep.rms_reduction_worst_db, ".1f", " dB")} '
            f'(at {_fmt(rep.rms_reduction_worst_t_s, ".1f", " s")})')
    else:
        lines.append(f'ACM on: no whole frame of {rep.long_frame_s:g} s after the settle time')
    if rep.worst_band_rise_db is not None:
        goal = 'met' if rep.band_goal_met else 'NOT met'
        band = (f'largest change of a band above {rep.band_floor_n:g} N RMS '
                f'{rep.worst_band_rise_db:+.1f} dB at {rep.worst_band_centre_hz:g} Hz '
                f'(goal <= {rep.band_rise_limit_db:+g} dB: {goal})')
    elif rep.band_goal_met:
        band = f'no band above {rep.band_floor_n:g} N RMS with the ACM on'
    else:
        band = 'no comparison (needs force with the ACM off and on)'
    lines.append(f'1/3 octaves 5 Hz-2 kHz, ACM off {_win(rep.third_octave_off_window_s)} vs '
                 f'ACM on {_win(rep.third_octave_on_window_s)}: {band}')
    return lines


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
        f'| window | {_win(rep.off_window_s)} | {_win(rep.on_window_s)} | |',
        '',
        'Times are seconds after the first force sample.',
        '',
    ]
    lines += ['Windows:', '', *[f'- {w}' for w in _window_lines(rep)], '']
    if rep.long_frames_on:
        lines += [
            f'## Long run: ACM on {_win(rep.long_on_window_s)}, '
            f'{_frames_of(rep.long_frames_on, rep.long_frame_s)}',
            '',
            f'Reduction of each {rep.long_frame_s:g} s frame against the ACM-off level '
            f'({_fmt(rep.order_off_n, ".3g", " N")} firing order, '
            f'{_fmt(rep.rms_off_n, ".3g", " N")} RMS, ACM off {_win(rep.off_window_s)}).',
            '',
            '| | median | worst | worst frame at |',
            '|---|---|---|---|',
            f'| firing-order reduction | {_fmt(rep.order_reduction_median_db, ".1f", " dB")} | '
            f'{_fmt(rep.order_reduction_worst_db, ".1f", " dB")} | '
            f'{_fmt(rep.order_reduction_worst_t_s, ".1f", " s")} |',
            f'| RMS reduction | {_fmt(rep.rms_reduction_median_db, ".1f", " dB")} | '
            f'{_fmt(rep.rms_reduction_worst_db, ".1f", " dB")} | '
            f'{_fmt(rep.rms_reduction_worst_t_s, ".1f", " s")} |',
            '',
        ]
    if rep.third_octave:
        lines += [
            f'## 1/3-octave bands of the chassis force: ACM off '
            f'{_win(rep.third_octave_off_window_s)} vs on {_win(rep.third_octave_on_window_s)}',
            '',
            f'Welch PSD, {rep.third_octave_segment_s:g} s Hann segments '
            f'({rep.third_octave_resolution_hz:.3g} Hz resolution; '
            f'{rep.third_octave_segments_off} off, {rep.third_octave_segments_on} on), '
            f'integrated over the exact band edges. Change = 20 log10(on / off); bold: ACM on '
            f'above {rep.band_floor_n:g} N RMS and raised by more than '
            f'{rep.band_rise_limit_db:g} dB.',
            '',
            '| centre [Hz] | band [Hz] | ACM off [N RMS] | ACM on [N RMS] | change [dB] |',
            '|---|---|---|---|---|',
        ]
        for r in rep.third_octave:
            ch = _fmt(r['change_db'], '+.1f')
            if (r['change_db'] is not None and r['on_n_rms'] is not None
                    and r['on_n_rms'] > rep.band_floor_n
                    and r['change_db'] > rep.band_rise_limit_db):
                ch = f'**{ch}**'
            lines.append(f'| {r["centre_hz"]:g} | {r["lower_hz"]:.4g}-{r["upper_hz"]:.4g} | '
                         f'{_fmt(r["off_n_rms"], ".3g")} | {_fmt(r["on_n_rms"], ".3g")} | '
                         f'{ch} |')
        lines.append('')
        if rep.worst_band_rise_db is not None:
            lines += [f'Largest change of a band above {rep.band_floor_n:g} N RMS (ACM on): '
                      f'**{rep.worst_band_rise_db:+.1f} dB at {rep.worst_band_centre_hz:g} Hz**; '
                      f'goal "no such band raised by more than {rep.band_rise_limit_db:g} dB": '
                      f'{"met" if rep.band_goal_met else "NOT met"}.', '']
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
              'Definitions: see `acm-report --help` and acm_tools/report.py.', '']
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
    if _plot_third_octave(rep, out / 'third_octave.png', plt, colors):
        made.append('third_octave.png')
    return made


def _plot_third_octave(rep: BagReport, path: Path, plt, colors: dict) -> bool:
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
        level = 20 * np.log10(np.maximum(np.array(lv, dtype=float), _LEVEL_FLOOR_N))
        axes[0].stairs(level, edges, color=colors[s], lw=1.4, baseline=None,
                       label=f'ACM {s} {_win(win)}')
    axes[0].axhline(20 * math.log10(rep.band_floor_n), color='k', ls=':', lw=0.8,
                    label=f'{rep.band_floor_n:g} N RMS')
    axes[0].set(ylabel='band level [dB re 1 N RMS]',
                title='Chassis force, 1/3-octave bands (exact edges, Welch PSD)')
    axes[0].legend(loc='upper right')
    change = np.array([np.nan if r['change_db'] is None else r['change_db'] for r in rows])
    if np.isfinite(change).any():
        counted = np.array([r['on_n_rms'] is not None and r['on_n_rms'] > rep.band_floor_n
                            for r in rows])
        bad = counted & (change > rep.band_rise_limit_db)
        left, right = edges[:-1] * 1.02, edges[1:] / 1.02     # a gap between the bars
        face = np.where(bad, 'tab:red', np.where(counted, 'tab:blue', '0.75'))
        axes[1].bar(left, np.nan_to_num(change), width=right - left, align='edge', color=face)
        axes[1].axhline(rep.band_rise_limit_db, color='tab:red', ls='--', lw=0.8,
                        label=f'+{rep.band_rise_limit_db:g} dB (bands above '
                              f'{rep.band_floor_n:g} N RMS: blue; grey: below)')
        axes[1].axhline(0.0, color='k', lw=0.6)
        axes[1].legend(loc='lower right')
    axes[1].set(xlabel='frequency [Hz]', ylabel='change on vs off [dB]')
    axes[1].set_xscale('log')
    axes[1].set_xlim(edges[0], edges[-1])
    for ax in axes:
        ax.grid(True, which='both', alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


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
    p.add_argument('--long-frame-s', type=float, default=1.0, metavar='S',
                   help='frame of the long-run median and worst reduction (default 1)')
    p.add_argument('--cylinders', type=int, default=4, metavar='N',
                   help='cylinders of the inline four-stroke engine (default 4)')
    ns = p.parse_args(argv)
    out = ns.out if ns.out is not None else ns.bag.parent / f'{ns.bag.name}_report'
    cfg = ReportSettings(on_at_s=ns.on_at, settle_s=ns.settle, frame_s=ns.frame_s,
                         long_frame_s=ns.long_frame_s, cylinders=ns.cylinders)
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
    for line in _window_lines(rep):
        print(f'  {line}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
