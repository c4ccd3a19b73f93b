"""60-2 crank decoding with the cam phase: tooth edges in, crank angle versus time out.

The decoder is a streaming state machine fed one block of edges at a time
(:meth:`CrankDecoder.process_block`); :func:`decode_edges` runs it over a whole
record. It

1. searches the reference gap with a ratio test (the gap period is
   ``missing_teeth + 1`` times its neighbours, both neighbours must agree);
2. counts teeth, checking every period against a prediction from the two
   previous ones (linear extrapolation of the speed in angle, so the firing
   ripple and the 3-pitch gap are predicted, not tolerated); a revolution is
   confirmed when the next gap comes exactly ``teeth_present`` edges later;
3. uses the cam edge (one per 720 deg) to tell the two revolutions of the
   cycle apart, and locks.

While locked every tooth edge gets its cycle crank angle, with the learned
tooth-pitch error removed (:class:`~acm_estimator.core.tooth_learning.ToothTable`).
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

Tooth periods are predicted from the two previous speed samples
``s = pitch / period`` by linear extrapolation in angle (clamped to +-30 %), and
a period is accepted within ``1 / (1 + pitch_tolerance)`` .. ``1 + pitch_tolerance``
of the prediction. With the default 0.2 a missed tooth (ratio 2), a missed first
tooth after the gap (24 / 18 = 1.33) and any noise edge (it splits a pitch, so
one part is at most half a pitch, or is caught by the next edge) all fail.

Angles: the *count angle* ``c = 2 pi rev + a_j`` runs from the first tooth after
the gap found during the search (``a_j = j pitch + correction_j``); the cycle
angle is ``theta = c + tooth0 + 2 pi o (mod 4 pi)`` with the revolution offset
``o`` in {0, 1} fixed by the cam. Reported points carry the *unwrapped* cycle
angle (continuous within a lock epoch, congruent to the cycle angle mod 4 pi).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from acm_estimator.core.settings import EstimatorSettings
from acm_model.status import EstimateStatus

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

FAULT_KINDS = (
    'missed_tooth',  # a period about twice (or more) its prediction
    'extra_edge',  # a period much shorter than its prediction (noise edge)
    'gap_mismatch',  # the gap where a tooth should be, or a tooth where the gap should be
    'dropout',  # no edge for dropout_periods expected periods
    'out_of_order',  # edge times not ascending (in a block, or across blocks)
    'duplicate',  # the same edge time twice (dropped, the lock is kept)
    'garbage',  # NaN, non-integer, or outside the block window
    'block_gap',  # a block window does not start where the previous one ended
    'cam_mismatch',  # a cam edge contradicting the revolution count (resync)
    'cam_spurious',  # a cam edge far from where any cam edge can be (ignored)
    'cam_missing',  # a cycle without its cam edge (the lock is kept)
    'speed_out_of_range',  # entered OUT_OF_RANGE
)


Status = EstimateStatus
"""State of the estimate (:class:`acm_model.status.EstimateStatus`, the message's codes)."""


@dataclass(frozen=True, eq=False)
class CrankPoints:
    """Confirmed tooth edges with their crank angle (parallel arrays, ascending time).

    Attributes
    ----------
    t_ns : numpy.ndarray of int64
        Edge time, half a timer tick added to the floored stamp [ns].
    theta_rad : numpy.ndarray of float64
        Unwrapped cycle crank angle of the edge, tooth error removed [rad];
        ``theta_rad mod 4 pi`` is the cycle angle. Continuous within an epoch.
    tooth : numpy.ndarray of int64
        Tooth index, 0 = first tooth after the gap [1].
    revolution : numpy.ndarray of int64
        Revolution count within the epoch (+1 at every tooth 0) [1].
    epoch : numpy.ndarray of int64
        Lock epoch: +1 at every (re)lock; angles of different epochs are unrelated.
    """

    t_ns: np.ndarray
    theta_rad: np.ndarray
    tooth: np.ndarray
    revolution: np.ndarray
    epoch: np.ndarray

    def __len__(self) -> int:
        return int(self.t_ns.size)

    @classmethod
    def empty(cls) -> CrankPoints:
        """No points."""
        i = np.zeros(0, dtype=np.int64)
        return cls(i, np.zeros(0), i, i, i)

    @classmethod
    def concatenate(cls, parts: Sequence[CrankPoints]) -> CrankPoints:
        """Join point sets in order."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        return cls(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ('t_ns', 'theta_rad', 'tooth', 'revolution', 'epoch')
            )
        )


@dataclass(frozen=True)
class CrankState:
    """The crankshaft as a joint at one time.

    Attributes
    ----------
    stamp_ns : int
        Time of the state [ns].
    valid : bool
        True when the decoder is locked, the speed is in range and the time is
        covered by confirmed edges or at most ``max_extrapolation_s`` past them.
    status : Status
        Decoder status when the state was asked for.
    angle_rad : float
        Cycle crank angle in [0, 4 pi), 0 at cylinder-1 TDC of firing [rad];
        NaN when unknown.
    speed_rad_s : float
        Crank speed [rad/s]: the local cubic's slope between edges, the mean
        speed of the last firing period when extrapolated; NaN when unknown.
    extrapolated : bool
        True when the time is past the last confirmed edge.
    """

    stamp_ns: int
    valid: bool
    status: Status
    angle_rad: float
    speed_rad_s: float
    extrapolated: bool


@dataclass(frozen=True, eq=False)
class DecodedBlock:
    """What one block gave: the newly confirmed edges and the status at the block end."""

    points: CrankPoints
    status: Status
    window_end_ns: int


@dataclass(frozen=True, eq=False)
class DecodedTrack:
    """Result of :func:`decode_edges` over a whole record.

    Attributes
    ----------
    points : CrankPoints
        Every confirmed edge.
    block_end_ns : numpy.ndarray of int64
        End of each block [ns].
    status : numpy.ndarray of int64
        :class:`Status` at the end of each block.
    fault_counts : dict
        Faults by kind over the record.
    decoder : CrankDecoder
        The decoder in its final state (for :meth:`CrankDecoder.angle_speed_at`).
    """

    points: CrankPoints
    block_end_ns: np.ndarray
    status: np.ndarray
    fault_counts: dict[str, int]
    decoder: CrankDecoder


# decoder modes
_IDLE, _SEARCH, _COUNT, _WAIT_CAM, _LOCKED = range(5)
_HISTORY_CAP = 8192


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
        self._cam = math.radians(s.cam_edge_angle_deg)
        self._cam_tol = math.radians(s.cam_tolerance_deg)
        self._lo = 1.0 / (1.0 + s.pitch_tolerance)
        self._hi = 1.0 + s.pitch_tolerance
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
        self._cam_queue: list[int] = []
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
            self._cam_queue.extend(int(x) for x in cam)
        if cas is not None:
            for t in cas.tolist():
                self._edge(t)
        self._check_silence(we)
        self._flush_history()
        self._update_range()
        pts = self._points_from(self._out)
        self._out = []
        return DecodedBlock(pts, self.status, we)

    def angle_speed_at(
        self, t_ns: np.ndarray | Sequence[int] | int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Crank angle and speed at given times, by a local cubic through the tooth points.

        Between confirmed edges a cubic is fitted by least squares to the 6
        nearest (time, angle) points (3 either side), which follows the firing
        ripple (12 deg of the firing order per tooth) and averages the timer
        jitter; past the last edge the angle is extrapolated with the mean speed
        of the last firing period, for at most ``max_extrapolation_s``.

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
        ang = np.full(tq.shape, np.nan)
        spd = np.full(tq.shape, np.nan)
        known = np.zeros(tq.shape, dtype=bool)
        extra = np.zeros(tq.shape, dtype=bool)
        ht, hth = self._h_t, self._h_th
        if self._mode != _LOCKED or ht.size < 2:
            return ang, spd, known, extra
        inside = (tq >= ht[0]) & (tq <= ht[-1])
        if np.any(inside):
            a, w = _local_cubic(ht, hth, tq[inside])
            ang[inside], spd[inside] = a, w
            known[inside] = True
        dt = (tq - ht[-1]) * 1e-9
        ahead = (dt > 0) & (dt <= self.settings.max_extrapolation_s)
        if np.any(ahead):
            w_mean = self._recent_mean_speed()
            ang[ahead] = hth[-1] + w_mean * dt[ahead]
            spd[ahead] = w_mean
            known[ahead] = True
            extra[ahead] = True
        ang[known] = np.mod(ang[known], FOUR_PI)
        return ang, spd, known, extra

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
        return self._recent_mean_speed()

    # ------------------------------------------------------------------ internals
    def _clear_tracking(self) -> None:
        self._hist: list[int] = []
        self._span: list[tuple[int, int, int]] = []
        self._pending: tuple[int, int, int] | None = None
        self._o: int | None = None
        self._j = 0
        self._rev = 0
        self._t_last = 0
        self._c_last = 0.0
        self._c_start = 0.0
        self._s1 = 0.0
        self._m1 = 0.0
        self._s2: float | None = None
        self._m2 = 0.0
        self._n_since = 0
        self._c_last_cam: float | None = None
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
        try:
            arr = np.asarray(edges)
        except (TypeError, ValueError):
            self._fault('garbage')
            return None
        if arr.size == 0:
            return np.zeros(0, dtype=np.int64)
        arr = arr.ravel()
        if arr.dtype.kind == 'f':
            if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
                self._fault('garbage')
                return None
            arr = arr.astype(np.int64)
        elif arr.dtype.kind in 'iu':
            arr = arr.astype(np.int64)
        else:
            self._fault('garbage')
            return None
        if np.any(arr < ws) or np.any(arr >= we):
            self._fault('garbage')
            return None
        d = np.diff(arr)
        if np.any(d < 0):
            self._fault('out_of_order')
            return None
        last = self._last_cam_ns if cam else self._last_cas_ns
        if last is not None and arr[0] < last:
            self._fault('out_of_order')
            return None
        keep = np.ones(arr.size, dtype=bool)
        keep[1:] = d != 0
        if last is not None and arr[0] == last:
            keep[0] = False
        if not np.all(keep):
            self._counts['duplicate'] += int(arr.size - np.count_nonzero(keep))
            arr = arr[keep]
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
        m_next = c_last + 0.5 * dang
        s1 = self._s1
        if self._s2 is None:
            sp = s1
        else:
            sp = s1 + (s1 - self._s2) * (m_next - self._m1) / (self._m1 - self._m2)
            sp = min(max(sp, 0.7 * s1), 1.3 * s1)
        period = (t - self._t_last) * 1e-9
        r = period * sp / dang
        if r < self._lo or r > self._hi:
            self._classify_fault(r, j_next, t)
            return
        # accepted
        rev = self._rev + (1 if j_next == 0 else 0)
        c_new = TWO_PI * rev + float(self._a[j_next])
        self._s2, self._m2 = s1, self._m1
        self._s1, self._m1 = dang / period, m_next
        t_prev = self._t_last
        self._t_last, self._c_last, self._j, self._rev = t, c_new, j_next, rev
        if mode == _LOCKED:
            if self._cam_queue:
                self._resolve_cams(t_prev, c_last, t, c_new)
                if self._mode != _LOCKED:  # a cam edge contradicted the count
                    return
            p = self._pending
            if p is not None:
                self._emit(p)
            self._pending = (t, j_next, rev)
            if self._c_last_cam is not None and c_new - self._c_last_cam > (
                FOUR_PI + 2.0 * self._cam_tol
            ):
                self._counts['cam_missing'] += 1
                self._c_last_cam += FOUR_PI
            return
        self._span.append((t, j_next, rev))
        if mode == _COUNT:
            self._n_since += 1
            if j_next == 0 and self._n_since >= n:
                self._mode = _WAIT_CAM
        if self._cam_queue:
            self._resolve_cams(t_prev, c_last, t, c_new)
        if self._mode == _WAIT_CAM:
            if self._o is not None:
                self._lock(self._o)
            elif c_new - self._c_start > 2.0 * FOUR_PI:
                # two cycles counted and no usable cam edge: start again
                self._counts['cam_missing'] += 1
                self._fault_latched = True
                self._clear_tracking()
                self._mode = _SEARCH
                self._hist = [t]

    def _classify_fault(self, r: float, j_next: int, t: int) -> None:
        if r > self.settings.dropout_periods:
            kind = 'dropout'
        elif (j_next == 0 and r < self._lo) or (
            j_next != 0 and self.settings.gap_ratio_min <= r <= self.settings.gap_ratio_max
        ):
            kind = 'gap_mismatch'
        elif r > self._hi:
            kind = 'missed_tooth'
        else:
            kind = 'extra_edge'
        self._fault(kind, t)

    def _search(self, t: int) -> None:
        h = self._hist
        h.append(t)
        if len(h) > 5:
            del h[0]
        # cam edges older than the newest gap candidate can never be placed
        if self._cam_queue and len(h) >= 2:
            self._cam_queue = [c for c in self._cam_queue if c >= h[-2]]
        if len(h) < 5:
            return
        p0, p1, p2, p3 = h[1] - h[0], h[2] - h[1], h[3] - h[2], h[4] - h[3]
        if min(p0, p1, p2, p3) <= 0:
            return
        s = self.settings
        r_norm = p1 / p0
        g1, g2 = p2 / p1, p2 / p3
        if not (
            self._lo <= r_norm <= self._hi
            and s.gap_ratio_min <= g1 <= s.gap_ratio_max
            and s.gap_ratio_min <= g2 <= s.gap_ratio_max
        ):
            return
        # h[3] is tooth 0, h[4] tooth 1 of revolution 0
        a, dang = self._a, self._dang
        n = self._n
        gap_ang = dang[n - 1]
        self._rev = 0
        self._j = 1
        self._t_last = h[4]
        self._c_start = float(a[0])
        self._c_last = float(a[1])
        self._s2, self._m2 = gap_ang / (p2 * 1e-9), float(a[0]) - 0.5 * gap_ang
        self._s1, self._m1 = dang[0] / (p3 * 1e-9), float(a[0]) + 0.5 * dang[0]
        self._n_since = 1
        self._span = [(h[3], 0, 0), (h[4], 1, 0)]
        self._o = None
        self._c_last_cam = None
        self._mode = _COUNT
        if self._cam_queue:
            self._resolve_cams(h[3], float(a[0]), h[4], float(a[1]))
        self._hist = []

    def _resolve_cams(self, t0: int, c0: float, t1: int, c1: float) -> None:
        """Place queued cam edges that fall between two accepted tooth edges."""
        keep = []
        for tc in self._cam_queue:
            if tc >= t1:
                keep.append(tc)
            elif tc >= t0:
                self._cam_edge(c0 + (c1 - c0) * (tc - t0) / (t1 - t0))
                if self._mode == _SEARCH:
                    return
        self._cam_queue = keep

    def _cam_edge(self, c_cam: float) -> None:
        d0 = _wrap(self._tooth0 + c_cam - self._cam, FOUR_PI)
        d1 = _wrap(d0 + TWO_PI, FOUR_PI)
        o, d = (0, d0) if abs(d0) <= abs(d1) else (1, d1)
        if abs(d) > self._cam_tol:
            self._counts['cam_spurious'] += 1
            return
        if self._o is None:
            self._o = o
            self._c_last_cam = c_cam
            return
        if o != self._o:
            self._fault('cam_mismatch')
            return
        self._c_last_cam = c_cam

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

    def _points_from(self, out: list[tuple[int, float, int, int]]) -> CrankPoints:
        if not out:
            return CrankPoints.empty()
        t, th, j, rev = zip(*out, strict=True)
        return CrankPoints(
            np.array(t, dtype=np.int64),
            np.array(th),
            np.array(j, dtype=np.int64),
            np.array(rev, dtype=np.int64),
            np.full(len(t), self._epoch, dtype=np.int64),
        )

    def _flush_history(self) -> None:
        if not self._h_new:
            return
        t, th = zip(*self._h_new, strict=True)
        self._h_new = []
        ht = np.concatenate([self._h_t, np.array(t, dtype=np.int64)])
        hth = np.concatenate([self._h_th, np.array(th)])
        cut = ht[-1] - int(self.settings.history_s * 1e9)
        i0 = max(int(np.searchsorted(ht, cut)), ht.size - _HISTORY_CAP)
        i0 = min(i0, max(ht.size - 8, 0))
        self._h_t, self._h_th = ht[i0:], hth[i0:]

    def _recent_mean_speed(self) -> float:
        ht, hth = self._h_t, self._h_th
        i = int(np.searchsorted(hth, hth[-1] - math.pi + 1e-6))
        i = min(i, ht.size - 2)
        return float((hth[-1] - hth[i]) / ((ht[-1] - ht[i]) * 1e-9))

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
        rpm = self._recent_mean_speed() * 60.0 / TWO_PI
        bad = not (self.settings.min_rpm <= rpm <= self.settings.max_rpm)
        if bad and not self._out_of_range:
            self._counts['speed_out_of_range'] += 1
        self._out_of_range = bad


def _wrap(x: float, period: float) -> float:
    """``x`` wrapped into (-period/2, period/2]."""
    return x - period * math.floor(x / period + 0.5)


def _local_cubic(ht: np.ndarray, hth: np.ndarray, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope at ``tq`` of cubics fitted to the 6 points around each query."""
    n = ht.size
    m = min(6, n)
    deg = min(3, m - 1)
    i = np.searchsorted(ht, tq, side='right') - 1
    i = np.clip(i, 0, n - 2)
    lo = np.clip(i - (m // 2 - 1), 0, n - m)
    idx = lo[:, None] + np.arange(m)[None, :]
    tt = ht[idx]
    scale = (ht[i + 1] - ht[i]).astype(float)
    tau = (tt - tq[:, None]) / scale[:, None]
    y = hth[idx] - hth[i][:, None]
    v = tau[:, :, None] ** np.arange(deg + 1)[None, None, :]
    a = np.einsum('qki,qkj->qij', v, v)
    b = np.einsum('qki,qk->qi', v, y)
    c = np.linalg.solve(a, b[:, :, None])[:, :, 0]
    ang = hth[i] + c[:, 0]
    spd = c[:, 1] / (scale * 1e-9) if deg >= 1 else np.zeros(tq.shape)
    return ang, spd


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
