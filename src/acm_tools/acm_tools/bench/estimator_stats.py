"""The statistics of ``acm-bench estimator``: estimates held against the truth, per part.

Window phasors averaged per segment of the averaging time (:func:`segment_phasors`) and
their errors (:func:`error_stats`); from those the figures of each part of the benchmark
(:mod:`acm_tools.bench.estimator`): accuracy against averaging time, run-up tracking,
lock and compute time.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Sequence

import numpy as np

from acm_estimator.core.estimator import Estimator, HarmonicResult
from acm_estimator.core.gain_map import GainMap
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothTable
from acm_tools.bench.estimator import (
    GOAL_AMP_PCT,
    GOAL_LOCK_CYCLES,
    GOAL_PHASE_DEG,
    GOAL_RUNUP_DEG,
    LOCK_PHASES,
    TINY,
)
from acm_tools.bench.estimator_sim import ORDER, Run

__all__ = [
    'accuracy',
    'compute',
    'error_stats',
    'lock',
    'runup_tracking',
    'segment_phasors',
    'timer_bound',
    'truth_check',
    'window_arrays',
]


def window_arrays(windows: Sequence[HarmonicResult]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start and end [ns] of each window and its order-2 force phasor [N]."""
    end = np.array([r.stamp_ns for r in windows], dtype=np.int64)
    start = end - np.array([round(r.window_s * 1e9) for r in windows], dtype=np.int64)
    ph = np.array([r.amplitude_n[0] * np.exp(1j * r.phase_rad[0]) for r in windows])
    return start, end, ph


def segment_phasors(
    start_ns: np.ndarray,
    end_ns: np.ndarray,
    phasor: np.ndarray,
    truth: Callable[[int, int], complex],
    *,
    t_from_s: float,
    t_to_s: float,
    seg_s: float | str | None,
) -> dict[str, np.ndarray]:
    """Mean estimate and truth per segment of ``seg_s`` seconds in ``[t_from_s, t_to_s)``.

    Parameters
    ----------
    start_ns, end_ns : numpy.ndarray of int
        Span of each estimate's analysis window [ns], ascending end times.
    phasor : numpy.ndarray of complex
        Each estimate's phasor [N].
    truth : callable
        ``truth(t0_ns, t1_ns)``: the true phasor over that span [N].
    t_from_s, t_to_s : float
        Interval whose window ends (stamps) are used [s].
    seg_s : float, 'all' or None
        Segment length [s]; None: every window alone; 'all': one segment.

    Returns
    -------
    dict
        ``est``, ``true`` (complex per segment), ``span_s`` (time the
        segment's windows span), ``n`` (windows per segment), ``t_s``
        (segment centre) and ``t0_ns``/``t1_ns`` (its span).
    """
    sel = np.flatnonzero((end_ns >= t_from_s * 1e9) & (end_ns < t_to_s * 1e9))
    if seg_s is None:
        groups = [np.array([i]) for i in sel]
    else:
        length = (t_to_s - t_from_s) if seg_s == 'all' else float(seg_s)
        k = np.floor((end_ns[sel] * 1e-9 - t_from_s) / length + 1e-9).astype(np.int64)
        n_full = math.floor((t_to_s - t_from_s) / length + 1e-9)
        groups = [sel[k == j] for j in range(n_full)]
        groups = [g for g in groups if len(g)]
    est, tru, span, cnt, t0s, t1s = [], [], [], [], [], []
    for g in groups:
        t0, t1 = int(start_ns[g].min()), int(end_ns[g].max())
        est.append(np.mean(phasor[g]))
        tru.append(truth(t0, t1))
        span.append((t1 - t0) * 1e-9)
        cnt.append(len(g))
        t0s.append(t0)
        t1s.append(t1)
    return {
        'est': np.array(est, dtype=complex),
        'true': np.array(tru, dtype=complex),
        'span_s': np.array(span),
        'n': np.array(cnt),
        't0_ns': np.array(t0s),
        't1_ns': np.array(t1s),
        't_s': 0.5e-9 * (np.array(t0s) + np.array(t1s)),
    }


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _p95(x: np.ndarray) -> float:
    return float(np.percentile(np.abs(x), 95)) if len(x) else math.nan


def error_stats(
    est: np.ndarray, true: np.ndarray, *, ref_amp: float | None = None
) -> dict[str, float]:
    """Amplitude [%], phase [deg] and complex [%] errors of ``est`` against ``true``.

    The complex error ``|est - true|`` is relative to each ``|true|``, or to
    ``ref_amp`` when given (a typical amplitude, for points where the true
    amplitude itself gets small).
    """
    est = np.asarray(est, dtype=complex)
    true = np.asarray(true, dtype=complex)
    amp = 100.0 * (np.abs(est) / np.abs(true) - 1.0)
    ph = np.degrees(np.angle(est / true))
    ref = np.abs(true) if ref_amp is None else float(ref_amp)
    cx = 100.0 * np.abs(est - true) / ref
    return {
        'segments': len(est),
        'amplitude_bias_pct': float(np.mean(amp)) if len(amp) else math.nan,
        'amplitude_rms_pct': _rms(amp),
        'amplitude_p95_pct': _p95(amp),
        'amplitude_max_pct': float(np.max(np.abs(amp))) if len(amp) else math.nan,
        'phase_bias_deg': float(np.mean(ph)) if len(ph) else math.nan,
        'phase_rms_deg': _rms(ph),
        'phase_p95_deg': _p95(ph),
        'phase_max_deg': float(np.max(np.abs(ph))) if len(ph) else math.nan,
        'complex_rms_pct': _rms(cx),
        'complex_p95_pct': _p95(cx),
        'complex_max_pct': float(np.max(cx)) if len(cx) else math.nan,
    }


# ------------------------------------------------------------------------------- the parts


def accuracy(
    run: Run, variant: str, *, t_from_s: float, t_to_s: float, averaging: Sequence
) -> list[dict]:
    start, end, ph = window_arrays(run.windows[variant])
    whole = segment_phasors(
        start, end, ph, run.truth, t_from_s=t_from_s, t_to_s=t_to_s, seg_s='all'
    )
    f_all = complex(whole['true'][0])
    rows = []
    for seg in averaging:
        s = segment_phasors(start, end, ph, run.truth, t_from_s=t_from_s, t_to_s=t_to_s, seg_s=seg)
        st = error_stats(s['est'], s['true'])
        f_true = np.abs(s['true'])
        i_min = int(np.argmin(f_true)) if len(f_true) else 0
        st.update(
            averaging_s=seg,
            mean_span_s=float(np.mean(s['span_s'])),
            windows_per_segment=float(np.mean(s['n'])),
            true_amplitude_n=float(np.mean(f_true)),
            # the error in N beside the error in %: where the order's force nearly vanishes
            # (the run-up, gas and inertia torques cancelling) the same error is many %
            error_p95_n=_p95(s['est'] - s['true']),
            true_amplitude_min_n=float(f_true[i_min]) if len(f_true) else math.nan,
            rpm_at_min_amplitude=float(
                run.mean_rpm(s['t0_ns'][i_min : i_min + 1], s['t1_ns'][i_min : i_min + 1])[0]
            )
            if len(f_true)
            else math.nan,
        )
        st['meets_goal_p95'] = bool(
            st['amplitude_p95_pct'] <= GOAL_AMP_PCT and st['phase_p95_deg'] <= GOAL_PHASE_DEG
        )
        # how much the segment truth itself moves about the whole-interval truth (the
        # firing order's own cycle-to-cycle variation), and the estimate against the latter
        spread = error_stats(s['true'], np.full(len(s['true']), f_all))
        vs_all = error_stats(s['est'], np.full(len(s['est']), f_all))
        st['truth_spread'] = {
            k: spread[k] for k in ('amplitude_rms_pct', 'phase_rms_deg', 'complex_rms_pct')
        }
        st['vs_whole_interval_truth'] = {
            k: vs_all[k]
            for k in (
                'amplitude_rms_pct',
                'amplitude_p95_pct',
                'phase_rms_deg',
                'phase_p95_deg',
                'complex_rms_pct',
            )
        }
        rows.append(st)
    return rows


def timer_bound(
    run: Run, t_from_s: float, t_to_s: float, *, timer_ns: float, average_s: float, edges: int
) -> dict:
    """What a timer of ``timer_ns`` leaves of the firing order over ``average_s`` at best.

    Each edge time is off by the timer's quantization, ``timer_ns / sqrt(12)`` RMS, which is
    ``sigma`` of crank angle at the run's mean speed. The firing-order angle ripple ``a``
    (the true crank angle over ``[t_from_s, t_to_s]``, its mean speed and drift removed)
    is all the estimator has to see; from ``N`` independent edges in ``average_s``
    (``edges`` a revolution), a least-squares sine has RMS errors ``sigma / a sqrt(2 / N)``
    in relative amplitude and ``sigma / (a sqrt(N / 2))`` rad in phase. A bound, not a
    measurement: errors that are not independent can average better or worse.
    """
    i0, i1 = np.searchsorted(run.t_ns, [t_from_s * 1e9, t_to_s * 1e9])
    t = run.t_ns[i0:i1] * 1e-9
    th = run.theta_rad[i0:i1]
    drift = np.polyfit(t - t.mean(), th, 2)
    ripple = th - np.polyval(drift, t - t.mean())
    basis = np.column_stack([np.cos(ORDER * th), np.sin(ORDER * th)])
    (c, s), *_ = np.linalg.lstsq(basis, ripple, rcond=None)
    a_rad = float(np.hypot(c, s))
    speed = float(drift[1])  # [rad/s]
    sigma = timer_ns * 1e-9 / math.sqrt(12.0) * speed
    n = average_s * speed / (2 * math.pi) * edges
    return {
        'ripple_deg': math.degrees(a_rad),
        'edge_sigma_deg': math.degrees(sigma),
        'edges': n,
        'amplitude_rms_pct': 100.0 * sigma / a_rad * math.sqrt(2.0 / n),
        'phase_rms_deg': math.degrees(sigma / (a_rad * math.sqrt(n / 2.0))),
    }


def truth_check(run: Run, t_from_s: float, t_to_s: float) -> dict:
    """The whole-interval truth with the high-pass and without it (as acm-bench control)."""
    a = run.truth(round(t_from_s * 1e9), round(t_to_s * 1e9))
    b = run.truth(round(t_from_s * 1e9), round(t_to_s * 1e9), high_pass=False)
    return {
        'amplitude_n': abs(a),
        'phase_deg': math.degrees(cmath.phase(a)),
        'raw_amplitude_n': abs(b),
        'raw_phase_deg': math.degrees(cmath.phase(b)),
        'difference_pct': 100.0 * abs(a - b) / abs(b),
    }


def runup_tracking(
    run: Run, variant: str, *, t_from_s: float, t_to_s: float, frame_s: float
) -> dict:
    start, end, ph = window_arrays(run.windows[variant])
    out = {}
    for key, seg in (('frames', frame_s), ('single', None)):
        s = segment_phasors(start, end, ph, run.truth, t_from_s=t_from_s, t_to_s=t_to_s, seg_s=seg)
        amp_t = np.abs(s['true'])
        med = float(np.median(amp_t))
        big = amp_t >= TINY * med
        rpm = run.mean_rpm(s['t0_ns'], s['t1_ns'])
        st = error_stats(s['est'][big], s['true'][big])
        cx = error_stats(s['est'], s['true'], ref_amp=med)
        ph_err = np.degrees(np.angle(s['est'] / s['true']))
        cx_err = 100.0 * np.abs(s['est'] - s['true']) / med
        # relative where the force is above its typical (median) amplitude, against the
        # typical amplitude where it is below (near the gas / inertia cancellation)
        cx_typ = 100.0 * np.abs(s['est'] - s['true']) / np.maximum(amp_t, med)
        i_ph = int(np.argmax(np.where(big, np.abs(ph_err), -1.0)))
        i_cx = int(np.argmax(cx_typ))
        out[key] = {
            'segments': len(amp_t),
            'segments_phase_judged': int(np.count_nonzero(big)),
            'median_amplitude_n': med,
            'min_amplitude_n': float(amp_t.min()),
            'rpm_min_amplitude': float(rpm[int(np.argmin(amp_t))]),
            'phase_max_deg': st['phase_max_deg'],
            'phase_rms_deg': st['phase_rms_deg'],
            'phase_worst_rpm': float(rpm[i_ph]),
            'amplitude_rms_pct': st['amplitude_rms_pct'],
            'amplitude_max_pct': st['amplitude_max_pct'],
            'complex_vs_median_rms_pct': cx['complex_rms_pct'],
            'complex_vs_median_max_pct': cx['complex_max_pct'],
            'complex_vs_median_worst_rpm': float(rpm[int(np.argmax(cx_err))]),
            'complex_vs_typical_rms_pct': _rms(cx_typ),
            'complex_vs_typical_max_pct': float(np.max(cx_typ)),
            'complex_worst_rpm': float(rpm[i_cx]),
            'meets_goal': bool(st['phase_max_deg'] <= GOAL_RUNUP_DEG),
        }
        if key == 'frames':
            out[key]['trace'] = {
                'rpm': rpm.round(1).tolist(),
                'true_amplitude_n': amp_t.round(4).tolist(),
                'phase_error_deg': ph_err.round(3).tolist(),
                'amplitude_error_pct': (100.0 * (np.abs(s['est']) / amp_t - 1)).round(3).tolist(),
                'complex_vs_median_pct': cx_err.round(3).tolist(),
            }
    return out


def _cycles(run: Run, t0_ns: float, t1_ns: float) -> float:
    return (run.angle_at(t1_ns) - run.angle_at(t0_ns)) / (4 * math.pi)


def _lock_from(run: Run, est: Estimator, start_ns: int, *, max_s: float = 3.0) -> dict:
    """Feed ``run``'s pulses from ``start_ns`` on to a fresh ``est``; first valid estimate."""
    k = int(np.searchsorted([b.t1 for b in run.blocks], start_ns, side='right'))
    first_edge = None
    for b in run.blocks[k:]:
        t0 = max(b.t0, start_ns)
        cas, cam = b.cas[b.cas >= t0], b.cam[b.cam >= t0]
        if first_edge is None and len(cas):
            first_edge = int(cas[0])
        res = [
            r
            for r in est.process_block(cas, cam, t0, b.t1, load=b.load, fuel_cut=b.fuel_cut)
            if r.valid
        ]
        if res and first_edge is not None:
            return {
                'cycles': _cycles(run, first_edge, b.t1),
                'cycles_to_stamp': _cycles(run, first_edge, res[0].stamp_ns),
                'seconds': (b.t1 - first_edge) * 1e-9,
            }
        if b.t1 - start_ns > max_s * 1e9:
            break
    return {'cycles': math.inf, 'cycles_to_stamp': math.inf, 'seconds': math.inf}


def lock(
    run: Run,
    variant: str,
    settings: EstimatorSettings,
    gain_map: GainMap,
    table: ToothTable | None,
    *,
    sweep_from_s: float,
) -> dict:
    first_edge = next(int(b.cas[0]) for b in run.blocks if len(b.cas))
    fv = run.first_valid_ns[variant]
    out = {'first_cas_edge_ns': first_edge, 'start_faults': run.faults_before_lock[variant]}
    if fv is None:
        out.update(at_start_cycles=math.inf, at_start_cycles_to_stamp=math.inf)
    else:
        out.update(
            at_start_cycles=_cycles(run, first_edge, fv[0]),
            at_start_cycles_to_stamp=_cycles(run, first_edge, fv[1]),
            at_start_s=(fv[0] - first_edge) * 1e-9,
        )
    # a cycle at the speed there, cut into LOCK_PHASES start times
    t_a = sweep_from_s * 1e9
    i = int(np.searchsorted(run.t_ns, t_a))
    target = run.theta_rad[i] + 4 * math.pi * np.arange(LOCK_PHASES) / LOCK_PHASES
    starts = np.interp(target, run.theta_rad, run.t_ns).round().astype(np.int64)
    sweep = [
        _lock_from(run, Estimator(settings, gain_map=gain_map, tooth_table=table), int(s))
        for s in starts
    ]
    cyc = np.array([s['cycles'] for s in sweep])
    out.update(
        sweep_starts=len(sweep),
        sweep_from_s=sweep_from_s,
        sweep_median_cycles=float(np.median(cyc)),
        sweep_max_cycles=float(cyc.max()),
        sweep_min_cycles=float(cyc.min()),
        sweep_max_cycles_to_stamp=float(max(s['cycles_to_stamp'] for s in sweep)),
    )
    out['meets_goal'] = bool(
        max(out['at_start_cycles'], out['sweep_max_cycles']) <= GOAL_LOCK_CYCLES
    )
    return out


def compute(run: Run, variant: str) -> dict:
    ms = run.block_s[variant] * 1e3
    cpu = run.block_cpu_s[variant] * 1e3
    return {
        'blocks': len(ms),
        'median_ms': float(np.median(ms)),
        'p99_ms': float(np.percentile(ms, 99)),
        'max_ms': float(ms.max()),
        'mean_ms': float(ms.mean()),
        'cpu_median_ms': float(np.median(cpu)),
        'cpu_p99_ms': float(np.percentile(cpu, 99)),
        'cpu_max_ms': float(cpu.max()),
    }
