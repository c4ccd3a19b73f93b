"""The runs ``acm-bench estimator`` judges: engine, passive mount and estimators, in batch.

Per 10 ms block the engine core, the mount core passive (the load-cell force is the truth)
and the estimator cores fed the same pulses (:func:`simulate`); the traces and what each
estimator gave are kept in a :class:`Run`, which also gives the truth over any span
(:meth:`Run.truth`). The method is described in :mod:`acm_tools.bench.estimator`.
"""

from __future__ import annotations

import math
import time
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
    'BLOCK_NS',
    'HP_CORNER',
    'ORDER',
    'Block',
    'Run',
    'issue_points',
    'make_estimators',
    'simulate',
]

BLOCK_NS = 10_000_000
ORDER = 2.0
HP_CORNER = 0.6  # truth high-pass corner / lowest firing frequency


@dataclass(frozen=True, eq=False)
class Block:
    """One block of the engine pulses, as the estimator gets it."""

    cas: np.ndarray
    cam: np.ndarray
    t0: int
    t1: int
    load: float
    fuel_cut: bool


@dataclass(eq=False)
class Run:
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


def issue_points(
    base: EngineSettings, settle_s: float, measure_s: float
) -> list[tuple[str, EngineSettings, float, float]]:
    """(name, engine, judged from [s], judged to [s]) of issue #18's operating points.

    Idle, 1500 and 3000 rev/min (load 0.3) from ``settle_s`` for ``measure_s``, and the
    whole run-up from the first lock on (0.4 s).
    """
    steady = replace(base, scenario='steady', steady_load=0.3)
    t1 = settle_s + measure_s
    return [
        ('idle D 750 rpm', base, settle_s, t1),
        ('steady 1500 rpm', replace(steady, steady_speed_rpm=1500.0), settle_s, t1),
        ('steady 3000 rpm', replace(steady, steady_speed_rpm=3000.0), settle_s, t1),
        ('run-up 800-3000 rpm', replace(base, scenario='runup'), 0.4, base.runup_duration_s),
    ]


def make_estimators(
    gain_map: GainMap, table: ToothTable, settings: EstimatorSettings
) -> dict[str, Estimator]:
    """The two estimators of a run: with the learned tooth ``table`` and without one."""
    return {
        'learned': Estimator(settings, gain_map=gain_map, tooth_table=table),
        'none': Estimator(settings, gain_map=gain_map, tooth_table=None),
    }


def simulate(engine: EngineSettings, duration_s: float, estimators: dict[str, Estimator]) -> Run:
    """Run ``engine`` passive for ``duration_s``, feeding every block to ``estimators``."""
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
        blk = Block(b.cas_edge_ns, b.cam_edge_ns, b.t_start_ns, b.t_end_ns, b.load, b.fuel_cut)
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
    return Run(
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
