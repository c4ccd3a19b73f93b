"""60-2 crank decoding with the cam phase: the decoder state machine, edges in, crank angle out.

The decoder is a streaming state machine fed one block of edges at a time
(:meth:`CrankDecoder.process_block`); :func:`decode_edges` runs it over a whole
record. Its modes:

IDLE
    No signal; the first edge starts the search.
SEARCH
    The reference gap is searched with a ratio test (the gap period is
    ``missing_teeth + 1`` times its neighbours, both neighbours must agree).
COUNT
    Teeth are counted, every period checked against the same pitch one
    revolution before scaled by the speed trend (in the first revolution:
    against the previous period), within ``pitch_tolerance`` plus two timer
    ticks (:mod:`acm_estimator.core.edge_checks`: the wheel's pitch errors and
    the per-revolution speed ripple cancel); a revolution is confirmed when the
    next gap comes exactly ``teeth_present`` edges later.
WAIT_CAM
    The count goes on until a cam edge (one per 720 deg; it may have come
    during COUNT) has told the two revolutions of the cycle apart, then the
    decoder locks; two cycles counted without a usable one start the search again.
LOCKED
    Every tooth edge gets its cycle crank angle, with the learned tooth-pitch
    error removed (:class:`~acm_estimator.core.tooth_learning.ToothTable`).

The tests (input validation, tooth periods, the gap) are in
:mod:`acm_estimator.core.edge_checks`, the cam phase in
:mod:`acm_estimator.core.cam_phase`, what is reported and the crank state at
any time in :mod:`acm_estimator.core.crank_state`.

An edge is *confirmed*, and only then reported, when the next edge has passed
the period test too: a noise edge that happens to pass the test is always
caught by the following one, so a reported angle is never a wrong one.

Faults (each counted by kind, see :data:`FAULT_KINDS`) drop the lock and start
the search again: a missed tooth, an extra (noise) edge, a gap where a tooth
should be or the reverse, a dropout (no edge for ``dropout_periods`` expected
periods), out-of-order times, garbage values, a cam edge that contradicts the
revolution count. A duplicated time is dropped and counted but does not drop
the lock. A block window that starts before the previous one ended (time went
back: a replay restarted) counts as out-of-order and resets the decoder. A mean
speed outside ``[min_rpm, max_rpm]`` keeps the count but flags the state
OUT_OF_RANGE. Crank angle is reported only while locked (status OK or
OUT_OF_RANGE); a cam-sensor fault (garbage values) also drops the lock.

Angles: the *count angle* ``c = 2 pi rev + a_j`` runs from the first tooth after
the gap found during the search (``a_j = j pitch + correction_j``); the cycle
angle is ``theta = c + tooth0 + 2 pi o (mod 4 pi)`` with the revolution offset
``o`` in {0, 1} fixed by the cam. Reported points carry the *unwrapped* cycle
angle (continuous within a lock epoch, congruent to the cycle angle mod 4 pi).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from acm_estimator.core.cam_phase import CamPhase
from acm_estimator.core.crank_state import (
    CrankPoints,
    CrankState,
    DecodedBlock,
    DecodedTrack,
    Status,
    angle_speed_at,
    append_history,
    recent_mean_speed,
    unknown_angle_speed,
)
from acm_estimator.core.edge_checks import (
    FAULT_KINDS,
    TREND_PERIODS,
    PeriodTest,
    check_edges,
    expected_period_ns,
)
from acm_estimator.core.settings import EstimatorSettings

if TYPE_CHECKING:
    from acm_estimator.core.tooth_learning import ToothTable

__all__ = [
    'FAULT_KINDS',
    'CrankDecoder',
    'CrankPoints',
    'CrankState',
    'DecodedBlock',
    'DecodedTrack',
    'Status',
    'decode_edges',
]

TWO_PI = 2.0 * math.pi
FOUR_PI = 4.0 * math.pi


# decoder modes
_IDLE, _SEARCH, _COUNT, _WAIT_CAM, _LOCKED = range(5)


class CrankDecoder:
    """Streaming 60-2 + cam decoder.

    Parameters
    ----------
    settings : EstimatorSettings, optional
        Wheel geometry, tolerances and speed range; defaults if omitted.
    tooth_table : ToothTable, optional
        Learned tooth-pitch errors to remove; none if omitted.
    """

    def __init__(
        self, settings: EstimatorSettings | None = None, *, tooth_table: ToothTable | None = None
    ) -> None:
        self.settings = settings if settings is not None else EstimatorSettings()
        self.settings.validate()
        s = self.settings
        self._n = s.teeth_present
        self._pitch = s.pitch_rad
        self._tooth0 = math.radians(s.tooth0_angle_deg)
        self._test = PeriodTest.from_settings(s)
        self._cam = CamPhase(
            tooth0_rad=self._tooth0,
            cam_rad=math.radians(s.cam_edge_angle_deg),
            tolerance_rad=math.radians(s.cam_tolerance_deg),
        )
        self._half_tick = s.timer_resolution_ns // 2
        self._counts = dict.fromkeys(FAULT_KINDS, 0)
        self._epoch = 0
        self._table: ToothTable | None = None
        self.set_tooth_table(tooth_table)
        self.reset()

    # ------------------------------------------------------------------ public API
    def reset(self) -> None:
        """Forget the signal (fault counters and the tooth table are kept)."""
        self._mode = _IDLE
        self._fault_latched = False
        self._out_of_range = False
        self._last_cas_ns: int | None = None
        self._last_cam_ns: int | None = None
        self._prev_window_end: int | None = None
        self._cam.clear()
        self._clear_tracking()

    def set_tooth_table(self, table: ToothTable | None) -> None:
        """Use ``table`` (or none) for the tooth angles from the next edge on.

        Raises
        ------
        ToothTableError
            When the table is for another wheel.
        """
        n = self.settings.teeth_present
        corr = np.zeros(n)
        if table is not None:
            table.check_wheel(self.settings)
            corr = np.asarray(table.correction_rad, dtype=float)
        self._table = table
        a = np.arange(n) * self.settings.pitch_rad + corr
        self._a = a
        self._dang = np.append(np.diff(a), TWO_PI + a[0] - a[-1])
        if getattr(self, '_mode', _IDLE) in (_COUNT, _WAIT_CAM, _LOCKED):
            self._c_last = TWO_PI * self._rev + float(a[self._j])

    @property
    def tooth_table(self) -> ToothTable | None:
        """The tooth table in use (None: nominal angles)."""
        return self._table

    @property
    def status(self) -> Status:
        """Status after the last block."""
        if self._mode == _IDLE:
            return Status.NO_SIGNAL
        if self._mode != _LOCKED:
            return Status.FAULT if self._fault_latched else Status.SYNCING
        return Status.OUT_OF_RANGE if self._out_of_range else Status.OK

    @property
    def locked(self) -> bool:
        """True while the tooth count and the cam phase are known."""
        return self._mode == _LOCKED

    @property
    def epoch(self) -> int:
        """Lock epoch of the current (or last) lock."""
        return self._epoch

    @property
    def fault_counts(self) -> dict[str, int]:
        """Faults seen so far, by kind (every kind of :data:`FAULT_KINDS` present)."""
        return dict(self._counts)

    def process_block(
        self,
        cas_edges_ns: Sequence[int] | np.ndarray,
        cam_edges_ns: Sequence[int] | np.ndarray,
        window_start_ns: int,
        window_end_ns: int,
    ) -> DecodedBlock:
        """Decode one block of edges.

        Parameters
        ----------
        cas_edges_ns, cam_edges_ns : array_like of int
            Crank-tooth and cam edge times seen in the block, ascending [ns].
        window_start_ns, window_end_ns : int
            The observed window ``[start, end)`` [ns]; a block without edges
            means nothing was seen in it.

        Returns
        -------
        DecodedBlock
            Edges confirmed in this block and the status at ``window_end_ns``.
        """
        ws, we = int(window_start_ns), int(window_end_ns)
        self._out: list[tuple[int, float, int, int]] = []
        if self._prev_window_end is not None:
            if ws < self._prev_window_end:
                # time went back (a replay restarted, a clock reset): start afresh
                self._counts['out_of_order'] += 1
                self.reset()
            elif ws > self._prev_window_end:
                self._counts['block_gap'] += 1
        self._prev_window_end = we
        cas = self._clean(cas_edges_ns, ws, we, cam=False)
        cam = self._clean(cam_edges_ns, ws, we, cam=True)
        if cam is not None and cam.size:
            self._cam.add(cam)
        if cas is not None:
            for t in cas.tolist():
                self._edge(t)
        self._check_silence(we)
        self._flush_history()
        self._update_range()
        pts = CrankPoints.from_rows(self._out, self._epoch)
        self._out = []
        return DecodedBlock(pts, self.status, we)

    def angle_speed_at(
        self, t_ns: np.ndarray | Sequence[int] | int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Crank angle and speed at given times, by a local cubic through the tooth points.

        Between confirmed edges a cubic through the 6 nearest points, past the
        last edge the mean speed of the last firing period for at most
        ``max_extrapolation_s`` (see :func:`acm_estimator.core.crank_state.angle_speed_at`).

        Parameters
        ----------
        t_ns : int or array_like of int
            Query times [ns].

        Returns
        -------
        angle_rad : numpy.ndarray
            Cycle crank angle in [0, 4 pi) [rad], NaN where unknown.
        speed_rad_s : numpy.ndarray
            Crank speed [rad/s], NaN where unknown.
        known : numpy.ndarray of bool
            True where the angle is known (locked and covered).
        extrapolated : numpy.ndarray of bool
            True where the time is past the last confirmed edge.
        """
        tq = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        if self._mode != _LOCKED:
            return unknown_angle_speed(tq.shape)
        return angle_speed_at(
            tq, self._h_t, self._h_th, max_extrapolation_s=self.settings.max_extrapolation_s
        )

    def crank_state_at(self, t_ns: int) -> CrankState:
        """The crank joint state at ``t_ns`` (see :meth:`angle_speed_at`)."""
        a, w, known, extra = self.angle_speed_at(int(t_ns))
        status = self.status
        return CrankState(
            int(t_ns),
            bool(known[0]) and status == Status.OK,
            status,
            float(a[0]),
            float(w[0]),
            bool(extra[0]),
        )

    def mean_speed_rad_s(self) -> float:
        """Mean crank speed over the last firing period of confirmed edges [rad/s], NaN if none."""
        if self._h_t.size < 2:
            return math.nan
        return recent_mean_speed(self._h_t, self._h_th)

    # ------------------------------------------------------------------ internals
    def _clear_tracking(self) -> None:
        self._hist: list[int] = []
        self._span: list[tuple[int, int, int]] = []
        self._pending: tuple[int, int, int] | None = None
        self._cam.forget()
        self._j = 0
        self._rev = 0
        self._t_last = 0
        self._c_last = 0.0
        self._c_start = 0.0
        self._s1 = 0.0
        self._recent: list[int] = []
        self._n_since = 0
        self._h_t = np.zeros(0, dtype=np.int64)
        self._h_th = np.zeros(0)
        self._h_new: list[tuple[int, float]] = []
        self._offset = 0.0

    def _fault(self, kind: str, t: int | None = None) -> None:
        self._counts[kind] += 1
        self._fault_latched = True
        self._clear_tracking()
        self._out_of_range = False
        self._mode = _SEARCH
        if t is not None:
            self._hist = [t]

    def _clean(
        self, edges: Sequence[int] | np.ndarray, ws: int, we: int, *, cam: bool
    ) -> np.ndarray | None:
        """Validated edge times (+ half a tick), or None after a fault that voids the block."""
        checked = check_edges(
            edges, ws, we, last_ns=self._last_cam_ns if cam else self._last_cas_ns
        )
        arr = checked.edges_ns
        if arr is None:
            self._fault(checked.fault)
            return None
        self._counts['duplicate'] += checked.duplicates
        if arr.size:
            if cam:
                self._last_cam_ns = int(arr[-1])
            else:
                self._last_cas_ns = int(arr[-1])
        return arr + self._half_tick

    def _edge(self, t: int) -> None:
        mode = self._mode
        if mode == _IDLE:
            self._mode = _SEARCH
            self._hist = [t]
            return
        if mode == _SEARCH:
            self._search(t)
            return
        # tracking: COUNT, WAIT_CAM or LOCKED
        j = self._j
        n = self._n
        j_next = j + 1 if j + 1 < n else 0
        dang = self._dang[j]
        c_last = self._c_last
        expected = expected_period_ns(
            self._recent, per_rev=n, previous_based_ns=dang / self._s1 * 1e9
        )
        period_ns = t - self._t_last
        r = period_ns / expected
        if not self._test.accepts(r, expected):
            self._fault(self._test.fault_kind(r, expected, gap_next=j_next == 0), t)
            return
        # accepted
        rev = self._rev + (1 if j_next == 0 else 0)
        c_new = TWO_PI * rev + float(self._a[j_next])
        self._s1 = dang / (period_ns * 1e-9)
        self._push(t)
        t_prev = self._t_last
        self._t_last, self._c_last, self._j, self._rev = t, c_new, j_next, rev
        if mode == _LOCKED:
            if self._place_cams(t_prev, c_last, t, c_new):
                return  # a cam edge contradicted the count
            p = self._pending
            if p is not None:
                self._emit(p)
            self._pending = (t, j_next, rev)
            if self._cam.missed_cycle(c_new):
                self._counts['cam_missing'] += 1
            return
        self._span.append((t, j_next, rev))
        if mode == _COUNT:
            self._n_since += 1
            if j_next == 0 and self._n_since >= n:
                self._mode = _WAIT_CAM
        self._place_cams(t_prev, c_last, t, c_new)
        if self._mode == _WAIT_CAM:
            if self._cam.offset is not None:
                self._lock(self._cam.offset)
            elif c_new - self._c_start > 2.0 * FOUR_PI:
                # two cycles counted and no usable cam edge: start again
                self._counts['cam_missing'] += 1
                self._fault_latched = True
                self._clear_tracking()
                self._mode = _SEARCH
                self._hist = [t]

    def _search(self, t: int) -> None:
        h = self._hist
        h.append(t)
        if len(h) > 5:
            del h[0]
        # cam edges older than the newest gap candidate can never be placed
        if len(h) >= 2:
            self._cam.drop_before(h[-2])
        if len(h) < 5:
            return
        p2, p3 = h[3] - h[2], h[4] - h[3]
        if not self._test.is_gap(h[1] - h[0], h[2] - h[1], p2, p3):
            return
        # h[3] is tooth 0, h[4] tooth 1 of revolution 0
        a, dang = self._a, self._dang
        self._rev = 0
        self._j = 1
        self._t_last = h[4]
        self._c_start = float(a[0])
        self._c_last = float(a[1])
        self._s1 = dang[0] / (p3 * 1e-9)
        self._recent = list(h)  # teeth n-3, n-2, n-1, 0, 1: consecutive edges
        self._n_since = 1
        self._span = [(h[3], 0, 0), (h[4], 1, 0)]
        self._cam.forget()
        self._mode = _COUNT
        self._place_cams(h[3], float(a[0]), h[4], float(a[1]))
        self._hist = []

    def _push(self, t: int) -> None:
        """Keep ``t`` among the recent edge times (a revolution and the trend pitches)."""
        rec = self._recent
        rec.append(t)
        keep = self._n + TREND_PERIODS + 1
        if len(rec) > 2 * keep:
            del rec[:-keep]

    def _place_cams(self, t0: int, c0: float, t1: int, c1: float) -> bool:
        """Place queued cam edges between two accepted tooth edges; True if one contradicted."""
        spurious, mismatch = self._cam.place(t0, c0, t1, c1)
        self._counts['cam_spurious'] += spurious
        if mismatch:
            self._fault('cam_mismatch')
        return mismatch

    def _lock(self, o: int) -> None:
        self._epoch += 1
        self._mode = _LOCKED
        self._fault_latched = False
        off = self._tooth0 + TWO_PI * o
        self._offset = off
        for p in self._span[:-1]:
            self._emit(p)
        self._pending = self._span[-1]
        self._span = []

    def _emit(self, p: tuple[int, int, int]) -> None:
        t, j, rev = p
        th = TWO_PI * rev + float(self._a[j]) + self._offset
        self._out.append((t, th, j, rev))
        self._h_new.append((t, th))

    def _flush_history(self) -> None:
        """Move the points confirmed in this block to the history."""
        self._h_t, self._h_th = append_history(
            self._h_t, self._h_th, self._h_new, history_s=self.settings.history_s
        )
        self._h_new = []

    def _check_silence(self, we: int) -> None:
        s = self.settings
        mode = self._mode
        if mode == _IDLE:
            return
        if mode == _SEARCH:
            h = self._hist
            if not h:
                return
            if len(h) >= 2:
                per = (h[-1] - h[-2]) * (s.missing_teeth + 1)
            else:
                per = int(60e9 / (s.min_rpm * s.teeth_per_rev)) * (s.missing_teeth + 1)
            if we - 1 - h[-1] > s.dropout_periods * per:
                self._counts['dropout'] += 1
                self._clear_tracking()
                self._mode = _IDLE
            return
        expected = self._dang[self._j] / self._s1 * 1e9
        if we - 1 - self._t_last > s.dropout_periods * expected:
            self._counts['dropout'] += 1
            self._fault_latched = False
            self._clear_tracking()
            self._mode = _IDLE

    def _update_range(self) -> None:
        if self._mode != _LOCKED or self._h_t.size < 2:
            self._out_of_range = False
            return
        rpm = recent_mean_speed(self._h_t, self._h_th) * 60.0 / TWO_PI
        bad = not (self.settings.min_rpm <= rpm <= self.settings.max_rpm)
        if bad and not self._out_of_range:
            self._counts['speed_out_of_range'] += 1
        self._out_of_range = bad


def decode_edges(
    cas_edges_ns: Sequence[int] | np.ndarray,
    cam_edges_ns: Sequence[int] | np.ndarray,
    *,
    settings: EstimatorSettings | None = None,
    tooth_table: ToothTable | None = None,
    block_ns: int = 10_000_000,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> DecodedTrack:
    """Run the streaming decoder over a whole record (batch form, for replay and tests).

    Parameters
    ----------
    cas_edges_ns, cam_edges_ns : array_like of int
        All crank and cam edge times of the record, ascending [ns].
    settings : EstimatorSettings, optional
        Decoder settings.
    tooth_table : ToothTable, optional
        Tooth errors to remove.
    block_ns : int, optional
        Block length the record is cut into [ns].
    start_ns, end_ns : int, optional
        Record window [ns]; by default from the first to just past the last edge.

    Returns
    -------
    DecodedTrack
        Confirmed points, status per block and fault counts.
    """
    cas = np.asarray(cas_edges_ns, dtype=np.int64)
    cam = np.asarray(cam_edges_ns, dtype=np.int64)
    first = min([int(x[0]) for x in (cas, cam) if x.size] or [0])
    last = max([int(x[-1]) for x in (cas, cam) if x.size] or [0])
    t0 = first if start_ns is None else int(start_ns)
    t1 = last + 1 if end_ns is None else int(end_ns)
    dec = CrankDecoder(settings, tooth_table=tooth_table)
    parts, ends, stats = [], [], []
    for ws in range(t0, t1, int(block_ns)):
        we = min(ws + int(block_ns), t1)
        a = cas[np.searchsorted(cas, ws) : np.searchsorted(cas, we)]
        b = cam[np.searchsorted(cam, ws) : np.searchsorted(cam, we)]
        out = dec.process_block(a, b, ws, we)
        parts.append(out.points)
        ends.append(we)
        stats.append(int(out.status))
    return DecodedTrack(
        CrankPoints.concatenate(parts),
        np.array(ends, dtype=np.int64),
        np.array(stats, dtype=np.int64),
        dec.fault_counts,
        dec,
    )
