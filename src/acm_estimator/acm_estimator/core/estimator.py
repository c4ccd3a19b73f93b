"""The streaming estimator: decoder + tooth learning + harmonics + gain map (no ROS).

One call per block of pulses (:meth:`Estimator.process_block`) returns the
harmonic estimates completed in that block, as :class:`HarmonicResult` values
whose fields match ``acm_msgs/HarmonicEstimate``; :meth:`Estimator.crank_state_at`
gives the crank joint state; :func:`run_estimator` is the batch form for bag
replay and tests.

The chassis force per order is ``F_k = G_k(rpm, load) S_k`` (paper Eqs. 23-25:
the transmitted force follows the combustion torque, which the crank
acceleration measures), with the gain map of :mod:`acm_estimator.core.gain_map`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from acm_estimator.core.decoder import CrankDecoder, CrankState, Status
from acm_estimator.core.gain_map import GainMap
from acm_estimator.core.harmonics import HarmonicAnalyzer, HarmonicEstimate
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothErrorLearner, ToothTable

__all__ = [
    'MAX_EDGES_PER_BLOCK',
    'EdgeBlock',
    'Estimator',
    'HarmonicResult',
    'pulse_block_problem',
    'run_estimator',
]

TWO_PI = 2.0 * math.pi


MAX_EDGES_PER_BLOCK = 20000
"""Most edges one pulse block may carry: 60 teeth at 10000 rev/min for 2 s (a block is
10 ms; a larger message is refused before its edges are copied)."""


def pulse_block_problem(
    start_ns: int,
    end_ns: int,
    n_edges: int,
    *,
    previous_end_ns: int | None,
    max_edges: int = MAX_EDGES_PER_BLOCK,
) -> str:
    """Why a pulse block cannot be the next block of the stream ('' when it can).

    Parameters
    ----------
    start_ns, end_ns : int
        The block's window [ns].
    n_edges : int
        Number of edge times it carries.
    previous_end_ns : int or None
        End of the previous accepted block [ns]; None before the first.
    max_edges : int
        Largest number of edges accepted.

    Notes
    -----
    Only the window and the size are judged here, cheaply and before any copy;
    edge times outside the window or out of order are the decoder's to refuse.
    A stray message (another publisher, a cam message on the CAS topic) must
    not become a block the graph then waits for. A window after a gap is taken
    (blocks lost upstream are a dropout, which the decoder handles).
    """
    if end_ns <= start_ns:
        return f'window {start_ns}..{end_ns} ns is empty or reversed'
    if n_edges > max_edges:
        return f'{n_edges} edges, more than the {max_edges} a block may carry'
    if previous_end_ns is not None and start_ns < previous_end_ns:
        return (
            f"window starts at {start_ns} ns, before the stream's {previous_end_ns} ns "
            '(a stray or repeated block)'
        )
    return ''


@dataclass(frozen=True)
class HarmonicResult:
    """One harmonic estimate, field for field ``acm_msgs/HarmonicEstimate``.

    Attributes
    ----------
    stamp_ns : int
        Time the estimate refers to [ns]: the tooth edge that ends the analysis
        window, or the block end for a status-only result.
    valid : bool
        True only when every field may be used (status OK).
    status : Status
        OK, NO_SIGNAL, SYNCING, FAULT, OUT_OF_RANGE or OUTSIDE_MAP.
    crank_angle_rad : float
        Cycle crank angle at the stamp, in [0, 4 pi) [rad].
    speed_rad_s : float
        Mean (ripple-free) crank speed at the stamp [rad/s].
    speed_rpm : float
        The same [rev/min].
    load : float
        Engine load used for the gain map [1], NaN if unknown.
    window_s : float
        Time spanned by the analysis window(s) [s].
    orders : tuple of float
        Engine orders [1].
    frequency_hz : tuple of float
        Frequency of each order [Hz].
    amplitude_n, phase_rad : tuple of float
        Chassis-force harmonic ``|F_k| cos(k theta + arg F_k)`` [N], [rad];
        NaN when there is no gain map (or the order is not in it).
    speed_amplitude_rad_s, speed_phase_rad : tuple of float
        Crank-speed harmonic ``A_k cos(k theta + phi_k)`` [rad/s], [rad].
    quality : tuple of float
        Per order, 0 (useless) .. 1 (clean) [1].
    """

    stamp_ns: int
    valid: bool
    status: Status
    crank_angle_rad: float
    speed_rad_s: float
    speed_rpm: float
    load: float
    window_s: float
    orders: tuple[float, ...]
    frequency_hz: tuple[float, ...]
    amplitude_n: tuple[float, ...]
    phase_rad: tuple[float, ...]
    speed_amplitude_rad_s: tuple[float, ...]
    speed_phase_rad: tuple[float, ...]
    quality: tuple[float, ...]


@dataclass(frozen=True, eq=False)
class EdgeBlock:
    """One block of input for :func:`run_estimator` (what one PulseTrain pair carries)."""

    cas_edges_ns: np.ndarray
    cam_edges_ns: np.ndarray
    window_start_ns: int
    window_end_ns: int
    load: float = math.nan
    fuel_cut: bool = False


class Estimator:
    """Streaming firing-harmonic estimator.

    Parameters
    ----------
    settings : EstimatorSettings, optional
        All settings; defaults if omitted.
    gain_map : GainMap, optional
        Speed-to-force gains; without one the force fields are NaN.
    tooth_table : ToothTable, optional
        Tooth-pitch errors to remove from the start (e.g. loaded from a file).
    """

    def __init__(
        self,
        settings: EstimatorSettings | None = None,
        *,
        gain_map: GainMap | None = None,
        tooth_table: ToothTable | None = None,
    ) -> None:
        self.settings = settings if settings is not None else EstimatorSettings()
        self.settings.validate()
        self.decoder = CrankDecoder(self.settings, tooth_table=tooth_table)
        self.analyzer = HarmonicAnalyzer(self.settings)
        self.learner = ToothErrorLearner(self.settings)
        self.gain_map = gain_map
        self._was_cut = False
        self._tables_learned = 0
        self._latest: HarmonicResult | None = None

    # ------------------------------------------------------------------ public API
    @property
    def status(self) -> Status:
        """Decoder status after the last block."""
        return self.decoder.status

    @property
    def fault_counts(self) -> dict[str, int]:
        """Faults seen so far, by kind (see :data:`acm_estimator.core.decoder.FAULT_KINDS`)."""
        return self.decoder.fault_counts

    @property
    def tooth_table(self) -> ToothTable | None:
        """Tooth table in use."""
        return self.decoder.tooth_table

    @property
    def tables_learned(self) -> int:
        """Tables learned and applied during fuel cuts so far."""
        return self._tables_learned

    def set_tooth_table(self, table: ToothTable | None) -> None:
        """Use ``table`` from now on (averaging restarts: the angles change slightly)."""
        self.decoder.set_tooth_table(table)
        self.analyzer.reset()

    def set_gain_map(self, gain_map: GainMap | None) -> None:
        """Use ``gain_map`` from the next estimate on."""
        self.gain_map = gain_map

    def reset(self) -> None:
        """Forget the signal and the averaging (tables, learning and counters kept)."""
        self.decoder.reset()
        self.analyzer.reset()

    def crank_state_at(self, t_ns: int) -> CrankState:
        """Crank joint state at ``t_ns`` (interpolated, or extrapolated a little)."""
        return self.decoder.crank_state_at(t_ns)

    def process_block(
        self,
        cas_edges_ns: Sequence[int] | np.ndarray,
        cam_edges_ns: Sequence[int] | np.ndarray,
        window_start_ns: int,
        window_end_ns: int,
        *,
        load: float = math.nan,
        fuel_cut: bool = False,
    ) -> list[HarmonicResult]:
        """Process one block of crank and cam edges.

        Parameters
        ----------
        cas_edges_ns, cam_edges_ns : array_like of int
            Edge times seen in the block, ascending [ns].
        window_start_ns, window_end_ns : int
            The block window ``[start, end)`` [ns].
        load : float, optional
            Engine load for the gain map [1]; NaN when unknown.
        fuel_cut : bool, optional
            The ECU's fuel-cut flag (no combustion): tooth errors are learned
            only then.

        Returns
        -------
        list of HarmonicResult
            One per analysis window completed in this block, in time order;
            plus, when the decoder is not OK at the block end, one invalid
            result stamped ``window_end_ns`` carrying the status.
        """
        block = self.decoder.process_block(
            cas_edges_ns, cam_edges_ns, window_start_ns, window_end_ns
        )
        s = self.settings
        if s.learn_tooth_errors:
            self.learner.add_points(block.points, fuel_cut=bool(fuel_cut))
            if self._was_cut and not fuel_cut and s.apply_learned_table and self.learner.ready():
                self.set_tooth_table(self.learner.table())
                self._tables_learned += 1
        self._was_cut = bool(fuel_cut)
        load = float(load)
        out = [self._result(est, load) for est in self.analyzer.add_points(block.points)]
        for r in out:
            if r.valid or r.status != Status.OK:
                self._latest = r
        if block.status != Status.OK:
            out.append(self._status_only(int(window_end_ns), block.status, load))
        return out

    def latest_at(self, t_ns: int, *, max_age_s: float) -> HarmonicResult:
        """The newest harmonic estimate, re-referenced to time ``t_ns``.

        The harmonics are referenced to crank angle, so the newest window's
        phasors hold at a later time as long as the engine is steady over the
        gap; what is re-referenced is the crank angle and speed, taken from
        the decoder at ``t_ns`` (interpolated between edges, or extrapolated
        a little past the last one); the speed stays the window's trend speed.
        Publishing this every block gives the
        controller a fresh crank angle every block instead of every firing
        event (at 750 rev/min idle the speed ripple makes a 40 ms extrapolation
        2 deg wrong) and lets its watchdog see a live estimator.

        Parameters
        ----------
        t_ns : int
            Time to refer to [ns] (a block end).
        max_age_s : float
            Largest age of the newest window's stamp still given as valid [s].

        Returns
        -------
        HarmonicResult
            Stamped ``t_ns``; invalid (with the reason as status) when the
            decoder is not locked at ``t_ns`` or the newest window is older
            than ``max_age_s`` or was itself invalid.
        """
        st = self.decoder.crank_state_at(int(t_ns))
        last = self._latest
        if last is None:
            return self._status_only(
                int(t_ns),
                self.decoder.status if self.decoder.status != Status.OK else Status.SYNCING,
                math.nan,
            )
        age_ok = (int(t_ns) - last.stamp_ns) * 1e-9 <= max_age_s
        valid = bool(last.valid and st.valid and age_ok)
        status = (
            last.status
            if not last.valid
            else (st.status if not st.valid else (Status.OK if age_ok else Status.NO_SIGNAL))
        )
        # The mean (trend) speed of the window, not the instantaneous one, is
        # what extrapolates the angle over the command window.
        return replace(
            last,
            stamp_ns=int(t_ns),
            valid=valid,
            status=status,
            crank_angle_rad=float(st.angle_rad) if st.valid else math.nan,
        )

    # ------------------------------------------------------------------ internals
    def _result(self, est: HarmonicEstimate, load: float) -> HarmonicResult:
        s = self.settings
        m = len(est.orders)
        status = est.status
        valid = est.valid
        amp_n = (math.nan,) * m
        ph_n = (math.nan,) * m
        rpm = est.speed_rad_s * 60.0 / TWO_PI
        if valid and self.gain_map is not None:
            look = self.gain_map.lookup(
                rpm,
                load,
                orders=est.orders,
                rpm_margin=s.map_rpm_margin,
                load_margin=s.map_load_margin,
            )
            if not look.inside:
                status, valid = Status.OUTSIDE_MAP, False
            else:
                sp = np.asarray(est.amplitude_rad_s) * np.exp(1j * np.asarray(est.phase_rad))
                f = look.gain * sp
                amp_n = tuple(float(v) for v in np.abs(f))
                ph_n = tuple(float(v) for v in np.angle(f))
        return HarmonicResult(
            stamp_ns=est.stamp_ns,
            valid=valid,
            status=status,
            crank_angle_rad=est.crank_angle_rad,
            speed_rad_s=est.speed_rad_s,
            speed_rpm=rpm,
            load=load,
            window_s=est.window_s,
            orders=est.orders,
            frequency_hz=est.frequency_hz,
            amplitude_n=amp_n,
            phase_rad=ph_n,
            speed_amplitude_rad_s=est.amplitude_rad_s,
            speed_phase_rad=est.phase_rad,
            quality=est.quality,
        )

    def _status_only(self, stamp_ns: int, status: Status, load: float) -> HarmonicResult:
        orders = tuple(float(k) for k in self.settings.orders)
        m = len(orders)
        nan = (math.nan,) * m
        st = self.decoder.crank_state_at(stamp_ns)
        w = st.speed_rad_s if math.isfinite(st.speed_rad_s) else math.nan
        return HarmonicResult(
            stamp_ns=stamp_ns,
            valid=False,
            status=status,
            crank_angle_rad=st.angle_rad,
            speed_rad_s=w,
            speed_rpm=w * 60.0 / TWO_PI,
            load=load,
            window_s=0.0,
            orders=orders,
            frequency_hz=tuple(float(k * w / TWO_PI) for k in orders),
            amplitude_n=nan,
            phase_rad=nan,
            speed_amplitude_rad_s=nan,
            speed_phase_rad=nan,
            quality=(0.0,) * m,
        )


def run_estimator(
    blocks: Iterable[EdgeBlock],
    *,
    settings: EstimatorSettings | None = None,
    gain_map: GainMap | None = None,
    tooth_table: ToothTable | None = None,
) -> tuple[list[HarmonicResult], Estimator]:
    """Batch form of :class:`Estimator`: all blocks of a record in, all results out.

    Parameters
    ----------
    blocks : iterable of EdgeBlock
        The record, block by block, in time order.
    settings, gain_map, tooth_table
        As for :class:`Estimator`.

    Returns
    -------
    results : list of HarmonicResult
        Every result, in time order.
    estimator : Estimator
        The estimator in its final state (fault counts, learned table).
    """
    est = Estimator(settings, gain_map=gain_map, tooth_table=tooth_table)
    out: list[HarmonicResult] = []
    for b in blocks:
        out += est.process_block(
            b.cas_edges_ns,
            b.cam_edges_ns,
            b.window_start_ns,
            b.window_end_ns,
            load=b.load,
            fuel_cut=b.fuel_cut,
        )
    return out, est
