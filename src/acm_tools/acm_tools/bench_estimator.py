"""``acm-bench estimator``: accuracy, lock and compute time of the estimator core (issue #4).

Batch, in one process, no middleware: per 10 ms block the engine core (its
defaults: 1 us timer, 0.05 deg tooth-pitch errors, 500 ns edge jitter), the
mount core passive (no coil command: the ACM is off, so the load-cell force
is the truth the estimate is held against) and two estimator cores fed the
same pulses: one with the wheel's tooth table learned in an earlier
coast-down (:func:`acm_tools.loop.learn_tooth_table`, as the ECU keeps it)
and one without a table. The shipped gain map turns the speed harmonic into
the force harmonic, as in the node.

Truth
    The firing-order (order 2) phasor of the load-cell force, demodulated
    against the true crank angle by
    :func:`acm_estimator.core.calibration.force_phasor`: ``F(t) ~ |F|
    cos(2 theta + arg F)``, the convention of ``acm_msgs/HarmonicEstimate``
    (and of ``acm-bench control``). The load cell also carries the engine's
    roll mode (10 Hz, excited at random by the cycle-to-cycle variation, as
    large as the firing order itself at 1500 rev/min) and the half orders of
    the cylinder spread; demodulated over a span of one cycle or less these
    leak into the order-2 fit by 4 to 10 % (and more over spans that are not
    whole cycles), so the force is first high-passed with zero phase (4th-order
    Butterworth run forward and backward, corner 0.6 x the lowest firing
    frequency of the run) and the filter's gain at the span's mean firing
    frequency divided out. Over the whole steady interval this truth and the
    raw one differ by about 0.1 % (``truth`` in the JSON).
Estimates
    The valid analysis-window results of ``Estimator.process_block`` (a
    360 deg window ends every 180 deg), each covering ``[stamp - window_s,
    stamp]``: the truth of an estimate (or of a group of them) is
    demodulated over exactly the time their windows span. (The per-block
    ``latest_at`` results the controller gets repeat the newest window,
    re-stamped to the block end; they add no information here.)
Accuracy against averaging time (steady points)
    The steady interval is cut into consecutive segments of the averaging
    time; the windows whose stamps fall into a segment are averaged as
    complex phasors (what ``average_windows`` does online) and held against
    the truth over the span of those windows. Per segment: amplitude error
    ``|F_e| / |F_t| - 1`` [%], phase error ``arg(F_e / F_t)`` [deg] and the
    complex error ``|F_e - F_t| / |F_t|`` [%]; over the segments their mean
    (the bias), RMS and 95th percentile of the magnitude.
Run-up
    Per 0.2 s frame the same comparison; phase and amplitude errors are
    counted only in frames whose truth amplitude is at least a quarter of the
    median (near the speed where gas and inertia torques cancel the phase
    means little); the complex error is taken over all frames, relative to
    ``max(|F_t|, median |F_t|)`` and to the median alone.
Lock
    Time from the first CAS edge the estimator ever sees to the end of the
    block that gives its first valid estimate (when it can first be
    published), in engine cycles (720 deg of true crank angle travelled).
    ``engine_sim`` starts on the engine's periodic solution at speed at
    t = 0, always at cylinder-1 TDC, so "first pulses" means an estimator
    cold start on a running engine; besides that start, fresh estimators are
    started at 16 phases spread over one cycle later in the run (their first
    block cut at the start time), which covers where in the cycle the pulses
    begin.
Compute
    Wall time (``time.perf_counter``) and CPU time of the thread
    (``time.thread_time``) of ``process_block`` + ``latest_at`` per block,
    median and 99th percentile, on whatever machine runs it (the wall-clock
    tail includes preemption by other processes; the load average is kept).
"""

from __future__ import annotations

import cmath
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.signal import butter, sosfiltfilt, sosfreqz

from acm_estimator.core.calibration import force_phasor
from acm_estimator.core.estimator import Estimator, HarmonicResult
from acm_estimator.core.gain_map import GainMap
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothTable
from acm_model.params import load_actuator_params, load_mount_params
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = [
    'AVERAGING_S',
    'bench_estimator',
    'error_stats',
    'markdown_table',
    'segment_phasors',
]

BLOCK_NS = 10_000_000
ORDER = 2.0
#: Averaging times of the steady table [s]: None = each window alone, 'all' = the whole interval.
AVERAGING_S: tuple = (None, 0.1, 0.2, 0.5, 1.0, 'all')
VARIANTS = ('learned', 'none')  # tooth table: learned in a coast-down, or none
GOAL_AMP_PCT, GOAL_PHASE_DEG, GOAL_RUNUP_DEG, GOAL_LOCK_CYCLES = 2.0, 1.0, 3.0, 2.0
HP_CORNER = 0.6  # truth high-pass corner / lowest firing frequency
_TINY = 0.25  # run-up frames below this x median amplitude: no phase
_LOCK_PHASES = 16
_TAIL_S = 0.3  # simulated past the judged interval (filter ends)


@dataclass(frozen=True, eq=False)
class _Block:
    cas: np.ndarray
    cam: np.ndarray
    t0: int
    t1: int
    load: float
    fuel_cut: bool


@dataclass(eq=False)
class _Run:
    """Traces of one passive run and what each estimator gave."""

    t_ns: np.ndarray  # load-cell sample times [ns]
    force_n: np.ndarray  # chassis force [N]
    theta_rad: np.ndarray  # true crank angle at the force samples, unwrapped [rad]
    speed_rpm: np.ndarray  # true crank speed at the force samples [rev/min]
    blocks: list  # the engine's blocks of pulses (for the lock sweep)
    windows: dict  # variant -> valid window results
    first_valid_ns: dict  # variant -> (block end, stamp) of the first valid estimate
    block_s: dict  # variant -> per-block compute time, wall clock [s]
    block_cpu_s: dict  # variant -> the same, CPU time of the thread [s]
    faults: dict  # variant -> fault counts (non-zero kinds)
    faults_before_lock: dict  # variant -> the same, up to the first valid estimate
    tables_learned: dict  # variant -> tables learned during the run

    force_hp_n: np.ndarray  # the force high-passed (zero phase), see truth()
    hp_sos: np.ndarray  # that high-pass (second-order sections)

    def truth(self, t0_ns: int, t1_ns: int, *, high_pass: bool = True) -> complex:
        """Order-2 phasor of the force over ``[t0_ns, t1_ns]`` against the true angle [N].

        ``high_pass``: demodulate the zero-phase high-passed force, its gain
        at the span's mean firing frequency divided out (the default);
        otherwise the raw force, as ``acm-bench control`` does.
        """
        i0, i1 = np.searchsorted(self.t_ns, [t0_ns, t1_ns], side='left')
        i1 = max(i1 + 1, i0 + 16)
        sl = slice(i0, i1)
        if not high_pass:
            return complex(
                force_phasor(self.t_ns[sl], self.force_n[sl], self.theta_rad[sl], [ORDER])[0]
            )
        f_hz = ORDER * float(np.mean(self.speed_rpm[sl])) / 60.0
        _, h = sosfreqz(self.hp_sos, worN=[f_hz], fs=self.rate_hz)
        return complex(
            force_phasor(self.t_ns[sl], self.force_hp_n[sl], self.theta_rad[sl], [ORDER])[0]
        ) / float(abs(h[0]) ** 2)

    @property
    def rate_hz(self) -> float:
        return 1e9 / float(self.t_ns[1] - self.t_ns[0])

    def mean_rpm(self, t0_ns: np.ndarray, t1_ns: np.ndarray) -> np.ndarray:
        """Mean true speed over each span [rev/min]."""
        i0 = np.searchsorted(self.t_ns, t0_ns)
        i1 = np.maximum(np.searchsorted(self.t_ns, t1_ns), i0 + 1)
        c = np.concatenate(([0.0], np.cumsum(self.speed_rpm)))
        return (c[i1] - c[i0]) / (i1 - i0)

    def angle_at(self, t_ns: float) -> float:
        return float(np.interp(t_ns, self.t_ns, self.theta_rad))


def _estimators(
    gain_map: GainMap, table: ToothTable, settings: EstimatorSettings
) -> dict[str, Estimator]:
    return {
        'learned': Estimator(settings, gain_map=gain_map, tooth_table=table),
        'none': Estimator(settings, gain_map=gain_map, tooth_table=None),
    }


def _simulate(engine: EngineSettings, duration_s: float, estimators: dict[str, Estimator]) -> _Run:
    sim = EngineSimulator(engine)
    plant = MountPlant(MountSettings(), load_mount_params(), load_actuator_params())
    n = round(duration_s * 1e9 / BLOCK_NS)
    tf, f, td, th, w, blocks = [], [], [], [], [], []
    wins: dict[str, list[HarmonicResult]] = {k: [] for k in estimators}
    first: dict[str, tuple[int, int] | None] = dict.fromkeys(estimators)
    cost = {k: np.empty(n) for k in estimators}
    cpu = {k: np.empty(n) for k in estimators}
    early: dict[str, dict] = {k: {} for k in estimators}
    for i in range(n):
        b = sim.advance(sim.time_ns + BLOCK_NS)
        out = plant.advance(
            b.t_start_ns,
            b.t_end_ns,
            x_start_ns=b.displacement_start_ns,
            x_rate_hz=b.displacement_rate_hz,
            x_m=b.displacement_m,
        )
        tf.append(out.start_ns + np.arange(len(out.transmitted_force_n)) * (1e9 / out.rate_hz))
        f.append(out.transmitted_force_n)
        td.append(
            b.displacement_start_ns
            + np.arange(len(b.crank_angle_rad)) * (1e9 / b.displacement_rate_hz)
        )
        th.append(b.crank_angle_rad)
        w.append(b.crank_speed_rad_s)
        blk = _Block(b.cas_edge_ns, b.cam_edge_ns, b.t_start_ns, b.t_end_ns, b.load, b.fuel_cut)
        blocks.append(blk)
        for name, est in estimators.items():
            c0, p0 = time.perf_counter(), time.thread_time()
            res = est.process_block(
                blk.cas, blk.cam, blk.t0, blk.t1, load=blk.load, fuel_cut=blk.fuel_cut
            )
            est.latest_at(blk.t1, max_age_s=0.1)
            cost[name][i] = time.perf_counter() - c0
            cpu[name][i] = time.thread_time() - p0
            ok = [r for r in res if r.valid]
            wins[name] += ok
            if ok and first[name] is None:
                first[name] = (blk.t1, ok[0].stamp_ns)
                early[name] = {k: v for k, v in est.fault_counts.items() if v}
    t_ns = np.concatenate(tf)
    td_ns = np.concatenate(td)
    # one unwrap over the whole run (the truth angle is wrapped into [0, 4 pi) per sample)
    theta = np.interp(t_ns, td_ns, np.unwrap(np.concatenate(th), period=4 * math.pi))
    rpm = np.interp(t_ns, td_ns, np.concatenate(w)) * 60.0 / (2 * math.pi)
    force = np.concatenate(f)
    # The load cell also carries the engine-roll mode (10 Hz, excited at random by the
    # cycle-to-cycle variation) and the half orders of the cylinder spread: demodulated
    # over a span of a cycle or less they leak into the firing order by several per cent.
    # A zero-phase high-pass (forward-backward, no phase at all) well below the lowest
    # firing frequency of the run removes them.
    f_low = ORDER * float(np.percentile(rpm, 1)) / 60.0
    rate = 1e9 / float(t_ns[1] - t_ns[0])
    sos = butter(4, HP_CORNER * f_low, 'highpass', fs=rate, output='sos')
    return _Run(
        t_ns,
        force,
        theta,
        rpm,
        blocks,
        wins,
        first,
        cost,
        cpu,
        {k: {kk: v for kk, v in e.fault_counts.items() if v} for k, e in estimators.items()},
        early,
        {k: e.tables_learned for k, e in estimators.items()},
        sosfiltfilt(sos, force),
        sos,
    )


# ------------------------------------------------------------------------------- statistics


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


def _accuracy(
    run: _Run, variant: str, *, t_from_s: float, t_to_s: float, averaging: Sequence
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
        st.update(
            averaging_s=seg,
            mean_span_s=float(np.mean(s['span_s'])),
            windows_per_segment=float(np.mean(s['n'])),
            true_amplitude_n=float(np.mean(np.abs(s['true']))),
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


def _truth_check(run: _Run, t_from_s: float, t_to_s: float) -> dict:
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


def _runup(run: _Run, variant: str, *, t_from_s: float, t_to_s: float, frame_s: float) -> dict:
    start, end, ph = window_arrays(run.windows[variant])
    out = {}
    for key, seg in (('frames', frame_s), ('single', None)):
        s = segment_phasors(start, end, ph, run.truth, t_from_s=t_from_s, t_to_s=t_to_s, seg_s=seg)
        amp_t = np.abs(s['true'])
        med = float(np.median(amp_t))
        big = amp_t >= _TINY * med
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


def _cycles(run: _Run, t0_ns: float, t1_ns: float) -> float:
    return (run.angle_at(t1_ns) - run.angle_at(t0_ns)) / (4 * math.pi)


def _lock_from(run: _Run, est: Estimator, start_ns: int, *, max_s: float = 3.0) -> dict:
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


def _lock(
    run: _Run,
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
    # a cycle at the speed there, cut into _LOCK_PHASES start times
    t_a = sweep_from_s * 1e9
    i = int(np.searchsorted(run.t_ns, t_a))
    target = run.theta_rad[i] + 4 * math.pi * np.arange(_LOCK_PHASES) / _LOCK_PHASES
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


def _compute(run: _Run, variant: str) -> dict:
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


def _points() -> list[tuple[str, EngineSettings]]:
    e = EngineSettings()
    steady = replace(e, scenario='steady', steady_load=0.3)
    return [
        ('idle D 750 rpm', e),
        ('steady 1500 rpm', replace(steady, steady_speed_rpm=1500.0)),
        ('steady 3000 rpm', replace(steady, steady_speed_rpm=3000.0)),
    ]


def bench_estimator(
    *,
    log=print,
    settle_s: float = 1.0,
    measure_s: float = 20.0,
    runup: bool = True,
    points: Sequence[str] | None = None,
    averaging: Sequence = AVERAGING_S,
    gain_map: GainMap | None = None,
    tooth_table: ToothTable | None = None,
) -> dict:
    """Accuracy against averaging time, run-up tracking, lock and compute time.

    Parameters
    ----------
    log : callable
        Progress lines.
    settle_s, measure_s : float
        Steady points: estimates before ``settle_s`` are not judged; then
        ``measure_s`` of them are [s].
    runup : bool
        Also the 800-3000 rev/min run-up (10 s).
    points : sequence of str, optional
        Names of the steady points to run (all three by default).
    averaging : sequence
        Averaging times [s] (None: each window, 'all': the whole interval).
    gain_map, tooth_table : optional
        The shipped map and the table learned in the default engine's
        coast-down unless given.

    Returns
    -------
    dict
        JSON-ready: ``settings``, and per operating point ``accuracy`` (per
        tooth-table variant, one row per averaging time) or ``runup``, and
        ``lock`` and ``compute``.
    """
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_tools.loop import learn_tooth_table

    t_start = time.monotonic()
    load_before = os.getloadavg()[0]
    settings = EstimatorSettings()
    gm = gain_map if gain_map is not None else load_gain_map(default_gain_map_file())
    base = EngineSettings()
    # The wheel (its errors) depends on the seed only: one table serves every scenario.
    table = tooth_table if tooth_table is not None else learn_tooth_table(base)
    tables = {'learned': table, 'none': None}
    res: dict = {
        'settings': {
            'timer_resolution_ns': base.timer_resolution_ns,
            'tooth_pitch_error_std_deg': base.tooth_pitch_error_std_deg,
            'edge_jitter_std_ns': base.edge_jitter_std_ns,
            'seed': base.seed,
            'window_deg': settings.window_deg,
            'average_windows': settings.average_windows,
            'order': ORDER,
            'settle_s': settle_s,
            'measure_s': measure_s,
            'goals': {
                'amplitude_pct': GOAL_AMP_PCT,
                'phase_deg': GOAL_PHASE_DEG,
                'runup_phase_deg': GOAL_RUNUP_DEG,
                'lock_cycles': GOAL_LOCK_CYCLES,
            },
        },
        'points': {},
    }
    chosen = [p for p in _points() if points is None or p[0] in points]
    for name, eng in chosen:
        run = _simulate(eng, settle_s + measure_s + _TAIL_S, _estimators(gm, table, settings))
        row: dict = {
            'accuracy': {},
            'lock': {},
            'compute': {},
            'faults': run.faults,
            'tables_learned': run.tables_learned,
            'truth': _truth_check(run, settle_s, settle_s + measure_s),
        }
        for v in VARIANTS:
            row['accuracy'][v] = _accuracy(
                run, v, t_from_s=settle_s, t_to_s=settle_s + measure_s, averaging=averaging
            )
            row['lock'][v] = _lock(run, v, settings, gm, tables[v], sweep_from_s=settle_s + 1.0)
            row['compute'][v] = _compute(run, v)
        res['points'][name] = row
        a, lk = row['accuracy']['learned'], row['lock']['learned']
        log(
            f'  {name:18s} single window {a[0]["amplitude_rms_pct"]:.2f} % / '
            f'{a[0]["phase_rms_deg"]:.2f} deg RMS, lock {lk["at_start_cycles"]:.2f} cycles,'
            f' {row["compute"]["learned"]["median_ms"]:.2f} ms/block '
            f'({time.monotonic() - t_start:.0f} s)'
        )
    if runup:
        eng = replace(base, scenario='runup')
        run = _simulate(eng, eng.runup_duration_s + 0.5, _estimators(gm, table, settings))
        row = {
            'runup': {},
            'lock': {},
            'compute': {},
            'faults': run.faults,
            'tables_learned': run.tables_learned,
        }
        for v in VARIANTS:
            row['runup'][v] = _runup(
                run, v, t_from_s=0.4, t_to_s=eng.runup_duration_s, frame_s=0.2
            )
            row['lock'][v] = _lock(run, v, settings, gm, tables[v], sweep_from_s=0.5)
            row['compute'][v] = _compute(run, v)
        res['points']['run-up 800-3000 rpm'] = row
        r = row['runup']['learned']['frames']
        log(
            f'  {"run-up 800-3000 rpm":18s} phase max {r["phase_max_deg"]:.2f} deg at '
            f'{r["phase_worst_rpm"]:.0f} rpm ({time.monotonic() - t_start:.0f} s)'
        )
    res['wall_s'] = time.monotonic() - t_start
    res['load_average'] = {
        'before': load_before,
        'after': os.getloadavg()[0],
        'cpus': os.cpu_count(),
    }
    return res


# ------------------------------------------------------------------------------- Markdown


def _avg_label(seg) -> str:
    if seg is None:
        return 'one window'
    if seg == 'all':
        return 'whole interval'
    return f'{seg:g} s'


def markdown_table(res: dict) -> str:
    """The figures of :func:`bench_estimator` as Markdown tables."""
    s = res['settings']
    lines = [
        f'Estimator accuracy against the load-cell truth (order {s["order"]:g}, '
        f'{s["window_deg"]:g} deg windows, {s["timer_resolution_ns"] / 1000:g} us timer, '
        f'tooth errors {s["tooth_pitch_error_std_deg"]:g} deg std; steady points judged '
        f'from {s["settle_s"]:g} s for {s["measure_s"]:g} s). Errors over the segments: '
        'bias (mean) / RMS / 95th percentile; complex error |F_e - F_t| / |F_t|. '
        f'Goal: {s["goals"]["amplitude_pct"]:g} % and {s["goals"]["phase_deg"]:g} deg. '
        "Truth spread: RMS of the segments' truth about the whole-interval truth (the "
        "firing order's own variation).",
        '',
        '| operating point | tooth table | averaging | segments | span [s] | amplitude [N] '
        '| amplitude error [%] | phase error [deg] | complex error RMS / p95 [%] '
        '| p95 within goal | truth spread [% / deg] |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, rows in row.get('accuracy', {}).items():
            for r in rows:
                lines.append(
                    f'| {name} | {v} | {_avg_label(r["averaging_s"])} | {r["segments"]} | '
                    f'{r["mean_span_s"]:.3f} | {r["true_amplitude_n"]:.2f} | '
                    f'{r["amplitude_bias_pct"]:+.2f} / {r["amplitude_rms_pct"]:.2f} / '
                    f'{r["amplitude_p95_pct"]:.2f} | {r["phase_bias_deg"]:+.2f} / '
                    f'{r["phase_rms_deg"]:.2f} / {r["phase_p95_deg"]:.2f} | '
                    f'{r["complex_rms_pct"]:.2f} / {r["complex_p95_pct"]:.2f} | '
                    f'{"yes" if r["meets_goal_p95"] else "no"} | '
                    f'{r["truth_spread"]["amplitude_rms_pct"]:.2f} / '
                    f'{r["truth_spread"]["phase_rms_deg"]:.2f} |'
                )
    ru = [(n, r) for n, r in res['points'].items() if 'runup' in r]
    if ru:
        lines += [
            '',
            f'Run-up tracking, {s["goals"]["runup_phase_deg"]:g} deg goal: phase and '
            f'amplitude over the frames with |F_t| >= {_TINY:g} x median |F_t|; complex '
            'error |F_e - F_t| over all frames, relative to max(|F_t|, median |F_t|) '
            '(relative where the force is above its typical amplitude, against the '
            'typical one near the gas / inertia cancellation) and to the median alone. '
            'rpm: mean true speed of the frame.',
            '',
            '| run-up | tooth table | averaging | frames (judged) | median / min '
            'amplitude [N] (min at rpm) | phase error max / RMS [deg] (worst at rpm) '
            '| amplitude error RMS / max [%] | complex / typical max / RMS [%] '
            '(worst at rpm) | complex / median max / RMS [%] | within goal |',
            '|---|---|---|---|---|---|---|---|---|---|',
        ]
        for name, row in ru:
            for v, d in row['runup'].items():
                for key, lab in (('frames', '0.2 s frames'), ('single', 'one window')):
                    r = d[key]
                    lines.append(
                        f'| {name} | {v} | {lab} | {r["segments"]} '
                        f'({r["segments_phase_judged"]}) | {r["median_amplitude_n"]:.2f} / '
                        f'{r["min_amplitude_n"]:.2f} ({r["rpm_min_amplitude"]:.0f}) | '
                        f'{r["phase_max_deg"]:.2f} / {r["phase_rms_deg"]:.2f} '
                        f'({r["phase_worst_rpm"]:.0f}) | {r["amplitude_rms_pct"]:.2f} / '
                        f'{r["amplitude_max_pct"]:.2f} | {r["complex_vs_typical_max_pct"]:.2f} / '
                        f'{r["complex_vs_typical_rms_pct"]:.2f} ({r["complex_worst_rpm"]:.0f}) | '
                        f'{r["complex_vs_median_max_pct"]:.2f} / '
                        f'{r["complex_vs_median_rms_pct"]:.2f} | '
                        f'{"yes" if r["meets_goal"] else "no"} |'
                    )
    lines += [
        '',
        f'Lock: first CAS edge to the end of the block giving the first valid '
        f'estimate, in engine cycles (720 deg); goal {s["goals"]["lock_cycles"]:g}. '
        "'engine_sim start': the run's own start (engine at speed at t = 0, "
        f"cylinder-1 TDC); 'any phase': {_LOCK_PHASES} fresh estimators started over "
        'one cycle later in the run.',
        '',
        '| operating point | tooth table | engine_sim start [cycles] | any phase: '
        'median / max [cycles] | faults at start |',
        '|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, lk in row['lock'].items():
            faults = ', '.join(f'{k} {n}' for k, n in lk['start_faults'].items()) or '-'
            lines.append(
                f'| {name} | {v} | {lk["at_start_cycles"]:.2f} | '
                f'{lk["sweep_median_cycles"]:.2f} / {lk["sweep_max_cycles"]:.2f} | '
                f'{faults} |'
            )
    la = res.get('load_average', {})
    lines += [
        '',
        'Compute: process_block + latest_at per 10 ms block, wall clock '
        '(time.perf_counter) and CPU time of the thread (time.thread_time); load average '
        f'{la.get("before", math.nan):.1f} before, {la.get("after", math.nan):.1f} after, '
        f'on {la.get("cpus", "?")} CPUs (wall-clock tails include preemption).',
        '',
        '| operating point | tooth table | blocks | wall median / p99 / max [ms] '
        '| CPU median / p99 / max [ms] |',
        '|---|---|---|---|---|',
    ]
    for name, row in res['points'].items():
        for v, c in row['compute'].items():
            lines.append(
                f'| {name} | {v} | {c["blocks"]} | {c["median_ms"]:.3f} / '
                f'{c["p99_ms"]:.3f} / {c["max_ms"]:.3f} | {c["cpu_median_ms"]:.3f} / '
                f'{c["cpu_p99_ms"]:.3f} / {c["cpu_max_ms"]:.3f} |'
            )
    return '\n'.join(lines)
