"""``acm-report BAG --baseline OFF``: the ACM-on run against an ACM-off run of the same seed.

A report from one bag compares its ACM-on part with its own ACM-off start: a different
stretch of time, whose random excitation (the roll mode, the cylinders' spread) is not the
one the ACM met. A bag of the same scenario and seed with the ACM never on (``acm-demo
--baseline`` records one beside its run) has the same engine, sample for sample; over the
same window of both, every difference is the ACM's. The comparison, over the ACM-on
window of ``BAG`` (its switch-on plus the settle time to the end of the shorter force
record), per frame of ``long_frame_s``:

* the engine orders :data:`ORDERS` (the half and low orders, the firing order, the 4th),
  each bag's force tracked along its own crank speed (:class:`acm_tools.orders.OrderTracker`
  convention): the median and the worst (smallest) frame of ``20 log10(off / on)``, judged
  only where the ACM-off order exceeds :data:`ORDER_FLOOR_N`;
* the RMS force the same way;
* the 1/3-octave bands from :data:`BAND_RANGE_HZ`, Welch over the whole window in
  segments of :data:`WELCH_SEGMENT_S`: each band's change ``20 log10(on / off)``, and the
  bands the ACM raises (:data:`RAISED_DB` or more where either run exceeds
  :data:`BAND_FLOOR_N` RMS);
* the roll band :data:`ROLL_BAND_HZ` (the engine's roll mode, which no order tracks).

Nothing here judges the bags' provenance: two bags of different seeds or scenarios give
a comparison of two different engines, which the summary cannot tell (their passive
firing orders, listed, can).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from acm_bag.errors import BagError
from acm_bag.replay import BagSource
from acm_tools.orders import ac_rms, order_amplitude
from acm_tools.report.bands import band_rms, third_octave_edges_hz
from acm_tools.report.model import THIRD_OCTAVE_CENTRES_HZ, ReportSettings
from acm_tools.report.passes import read_small_topics, switch_on

__all__ = [
    'BAND_FLOOR_N',
    'BAND_RANGE_HZ',
    'ORDERS',
    'ORDER_FLOOR_N',
    'RAISED_DB',
    'ROLL_BAND_HZ',
    'WELCH_SEGMENT_S',
    'baseline_md',
    'compare_with_baseline',
]

ORDERS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
"""Engine orders compared [1] (2: the firing order of the inline four)."""

ROLL_BAND_HZ = (8.0, 12.0)
"""The engine's roll mode at idle [Hz]."""

BAND_RANGE_HZ = (5.0, 2000.0)
"""1/3-octave band centres compared [Hz]."""

BAND_FLOOR_N = 0.03
"""A band counts as raised only where either run has this much RMS force in it [N]."""

RAISED_DB = 1.0
"""A band is raised by the ACM from this change on [dB]."""

ORDER_FLOOR_N = 0.5
"""An order's reduction means something only where its ACM-off median exceeds this [N]
(below it the tracker measures the noise and the other orders' leakage)."""

WELCH_SEGMENT_S = 4.0
"""Welch segment of the band spectra [s] (0.25 Hz resolution: the 5 Hz band holds 4 bins)."""


def _force(src: BagSource, topic: str) -> tuple[int, float, np.ndarray]:
    """The whole force record: first sample time [ns], rate [Hz], samples [N] (gapless)."""
    start = rate = None
    parts: list[np.ndarray] = []
    next_ns = None
    for msg in src.messages([topic]):
        m = src.decode(msg)
        t0, r = int(m.start_time_ns), float(m.sample_rate_hz)
        if start is None:
            start, rate = t0, r
        elif r != rate:
            raise BagError(f'{src.path}: {topic} changes its rate ({rate:g} -> {r:g} Hz)')
        elif next_ns is not None and abs(t0 - next_ns) > 0.5e9 / r:
            raise BagError(f'{src.path}: {topic} has a gap at {t0 * 1e-9:.3f} s')
        x = np.asarray(m.data, dtype=float)
        parts.append(x)
        next_ns = t0 + round(x.size * 1e9 / r)
    if start is None or rate is None:
        raise BagError(f'{src.path}: {topic} has no messages')
    return start, rate, np.concatenate(parts)


def _read(path: os.PathLike | str, cfg: ReportSettings):
    with BagSource(path, namespace=cfg.namespace) as src:
        ctx = read_small_topics(src, cfg)
        start, rate, x = _force(src, cfg.force_topic)
    return ctx, switch_on(ctx, cfg), start, rate, x


def _psd(x: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.signal import welch

    n = min(round(WELCH_SEGMENT_S * rate), x.size)
    return welch(x - x.mean(), fs=rate, nperseg=n)


def _db(off: float, on: float) -> float:
    return 20.0 * math.log10(max(off, 1e-12) / max(on, 1e-12))


def compare_with_baseline(
    on_path: os.PathLike | str, off_path: os.PathLike | str, cfg: ReportSettings
) -> dict:
    """The ACM-on bag against the ACM-off bag over the on bag's ACM-on window.

    Returns
    -------
    dict
        ``window_s`` (start, end in the bags' time [s]), ``frames``, ``frame_s``,
        ``orders`` (per order: the off and on median amplitude [N], the median and worst
        frame's reduction [dB], ``judged``: the off order above :data:`ORDER_FLOOR_N`),
        ``rms`` (the same for the RMS force), ``roll_band`` (off and on RMS [N], the
        change [dB]), ``bands`` (per 1/3-octave band: centre, off and on RMS [N], change
        [dB], ``raised``) and ``raised_bands`` (their centres).

    Raises
    ------
    BagError
        A bad bag, the on bag without a switch-on, different force rates, a window
        shorter than two frames.
    """
    cfg.validate()
    ctx_on, sw, start_on, rate, x_on = _read(on_path, cfg)
    ctx_off, _, start_off, rate_off, x_off = _read(off_path, cfg)
    if sw.t_on_ns is None:
        raise BagError(f'{on_path}: the ACM never comes on (no enabled coil command; --on-at)')
    if rate_off != rate:
        raise BagError(
            f'{off_path}: force at {rate_off:g} Hz, the ACM-on bag at {rate:g} Hz: '
            'not runs of the same scenario'
        )
    t0 = sw.t_on_ns + sw.settle_ns
    t1 = min(start_on + round(x_on.size * 1e9 / rate), start_off + round(x_off.size * 1e9 / rate))
    n_frame = round(cfg.long_frame_s * rate)
    i_on = max(0, math.ceil((t0 - start_on) * rate * 1e-9 - 1e-9))
    i_off = round((start_on - start_off) * rate * 1e-9) + i_on
    n = min(x_on.size - i_on, x_off.size - i_off, round((t1 - t0) * rate * 1e-9))
    if i_off < 0 or n < 2 * n_frame:
        raise BagError(
            f'{off_path}: fewer than two {cfg.long_frame_s:g} s frames of force in both bags '
            f'after the ACM-on switch-on and settling of {on_path}'
        )
    n -= n % n_frame
    on = x_on[i_on : i_on + n]
    off = x_off[i_off : i_off + n]
    t_ns = start_on + (i_on + np.arange(n)) * (1e9 / rate)
    frames = n // n_frame

    def phase(ctx) -> np.ndarray:  # order-1 phase along each bag's own crank speed [rad]
        rpm = np.interp(t_ns, ctx.speed_t, ctx.speed_rpm)
        return 2.0 * np.pi * np.cumsum(rpm / 60.0) / rate

    ph_on, ph_off = phase(ctx_on), phase(ctx_off)
    orders = []
    for k in ORDERS:
        a_on = np.empty(frames)
        a_off = np.empty(frames)
        for f in range(frames):
            s = slice(f * n_frame, (f + 1) * n_frame)
            a_on[f] = abs(order_amplitude(on[s], k * ph_on[s]))
            a_off[f] = abs(order_amplitude(off[s], k * ph_off[s]))
        red = np.array([_db(a, b) for a, b in zip(a_off, a_on, strict=True)])
        orders.append(
            {
                'order': k,
                'off_median_n': float(np.median(a_off)),
                'on_median_n': float(np.median(a_on)),
                'median_db': float(np.median(red)),
                'worst_db': float(np.min(red)),
                'judged': bool(np.median(a_off) > ORDER_FLOOR_N),
            }
        )
    r_on = np.array([ac_rms(on[f * n_frame : (f + 1) * n_frame]) for f in range(frames)])
    r_off = np.array([ac_rms(off[f * n_frame : (f + 1) * n_frame]) for f in range(frames)])
    red_rms = np.array([_db(a, b) for a, b in zip(r_off, r_on, strict=True)])
    f_on, p_on = _psd(on, rate)
    f_off, p_off = _psd(off, rate)
    bands = []
    lo_c, hi_c = BAND_RANGE_HZ
    for fc in THIRD_OCTAVE_CENTRES_HZ:
        if not lo_c <= fc <= hi_c or third_octave_edges_hz(fc)[1] > rate / 2:
            continue
        lo, hi = third_octave_edges_hz(fc)
        b_off = band_rms(f_off, p_off, lo, hi)
        b_on = band_rms(f_on, p_on, lo, hi)
        change = -_db(b_off, b_on)
        bands.append(
            {
                'centre_hz': fc,
                'off_n_rms': b_off,
                'on_n_rms': b_on,
                'change_db': change,
                'raised': change >= RAISED_DB and max(b_off, b_on) > BAND_FLOOR_N,
            }
        )
    roll_off = band_rms(f_off, p_off, *ROLL_BAND_HZ)
    roll_on = band_rms(f_on, p_on, *ROLL_BAND_HZ)
    return {
        'on_bag': str(on_path),
        'off_bag': str(off_path),
        'window_s': [t0 * 1e-9, (t0 + n * 1e9 / rate) * 1e-9],
        'frames': int(frames),
        'frame_s': cfg.long_frame_s,
        'orders': orders,
        'rms': {
            'off_median_n': float(np.median(r_off)),
            'on_median_n': float(np.median(r_on)),
            'median_db': float(np.median(red_rms)),
            'worst_db': float(np.min(red_rms)),
        },
        'roll_band': {
            'band_hz': list(ROLL_BAND_HZ),
            'off_n_rms': roll_off,
            'on_n_rms': roll_on,
            'change_db': -_db(roll_off, roll_on),
        },
        'bands': bands,
        'raised_bands': [b['centre_hz'] for b in bands if b['raised']],
    }


def baseline_md(res: dict) -> str:
    """The comparison as Markdown (``baseline.md``)."""
    w0, w1 = res['window_s']
    lines = [
        '# ACM on against the ACM-off run',
        '',
        f'`{Path(res["on_bag"]).name}` against `{Path(res["off_bag"]).name}` over '
        f'{w0:.2f}-{w1:.2f} s: {res["frames"]} frames of {res["frame_s"]:g} s, the same '
        'window of both.',
        '',
        '| order | off, median [N] | on, median [N] | reduction: median / worst frame |',
        '|---|---|---|---|',
    ]
    for o in res['orders']:
        red = (
            f'{o["median_db"]:.1f} / {o["worst_db"]:.1f} dB'
            if o['judged']
            else f'- (off below {ORDER_FLOOR_N:g} N)'
        )
        lines.append(
            f'| {o["order"]:g} | {o["off_median_n"]:.3f} | {o["on_median_n"]:.3f} | {red} |'
        )
    r, roll = res['rms'], res['roll_band']
    lines.append(
        f'| RMS | {r["off_median_n"]:.3f} | {r["on_median_n"]:.3f} '
        f'| {r["median_db"]:.1f} / {r["worst_db"]:.1f} dB |'
    )
    lines += [
        '',
        f'Roll band {roll["band_hz"][0]:g}-{roll["band_hz"][1]:g} Hz: {roll["off_n_rms"]:.3f} N '
        f'off, {roll["on_n_rms"]:.3f} N on ({roll["change_db"]:+.1f} dB).',
        '',
        f'1/3-octave bands (Welch, {WELCH_SEGMENT_S:g} s segments); raised: +{RAISED_DB:g} dB '
        f'or more where either run exceeds {BAND_FLOOR_N:g} N RMS:',
        '',
        '| band [Hz] | off [N RMS] | on [N RMS] | change |',
        '|---|---|---|---|',
    ]
    for b in res['bands']:
        flag = ' (raised)' if b['raised'] else ''
        lines.append(
            f'| {b["centre_hz"]:g} | {b["off_n_rms"]:.4f} | {b["on_n_rms"]:.4f} '
            f'| {b["change_db"]:+.1f} dB{flag} |'
        )
    raised = res['raised_bands']
    lines += [
        '',
        'Bands the ACM raises: '
        + (', '.join(f'{c:g} Hz' for c in raised) if raised else 'none')
        + '.',
    ]
    return '\n'.join(lines) + '\n'
