"""Checks of crank and cam edges for the decoder: input validation and the tooth-period test.

Every fault has a kind (:data:`FAULT_KINDS`), which the decoder counts. An
edge block is validated first (:func:`check_edges`): values that are not
integer times in the block window (garbage) and times that do not ascend (out
of order, also across blocks) void the block, a repeated time is dropped and
counted as a duplicate.

Expected tooth period (:func:`expected_period_ns`)
---------------------------------------------------
Once a revolution and :data:`TREND_PERIODS` more edges have been counted, a
period is expected to equal *the same pitch one revolution before*, scaled by
the speed trend: the time of the last ``TREND_PERIODS`` pitches over the time
of the same pitches a revolution earlier. The same teeth appear on both sides,
so the wheel's pitch errors (and its run-out) cancel exactly, and so does
every speed ripple that repeats each revolution (the firing orders of an
inline 4 and the reciprocating inertia). Before that (the first revolution
after the gap is found) the period is expected from the previous one alone,
scaled by the two pitches' angles (tooth table included): the pitch errors
enter as the difference of two neighbouring periods. (Extrapolating the speed
from the two previous periods, as this module once did, predicts the firing
ripple better but turns the pitch errors into a third difference, about 4.5
times their size, and the timer quantum into up to 4 ticks.)

Tolerance (:class:`PeriodTest`)
-------------------------------
A period ``T`` is accepted when ``T / T_expected`` is within ``1 / (1 +
tol)`` .. ``1 + tol`` with ``tol = pitch_tolerance + 2 q / T_expected``: edge
times floored to a timer tick ``q`` (``timer_resolution_ns``) make each
measured period up to one tick off, the expected one too, so the test widens
by two ticks at any speed (at 3000 rev/min a pitch lasts 333 us: 6 % for a
10 us timer). With the default 0.2 a missed tooth (ratio 2), a missed first
tooth after the gap (24 / 18 = 1.33, the gap's two ticks are 3 times smaller
in relative terms) and any noise edge (it splits a pitch, so one part is at
most half a pitch, or is caught by the next edge) all fail.

The reference gap is searched with a ratio test on five edges
(:meth:`PeriodTest.is_gap`): the gap period is ``missing_teeth + 1`` times its
neighbours, and both neighbours must agree. The cam edges are checked in
:mod:`acm_estimator.core.cam_phase`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from acm_estimator.core.settings import EstimatorSettings

__all__ = [
    'FAULT_KINDS',
    'TREND_PERIODS',
    'CheckedEdges',
    'PeriodTest',
    'check_edges',
    'expected_period_ns',
]

#: Pitches over which the speed trend of the one-revolution-back period test is taken [1].
TREND_PERIODS = 8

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


class CheckedEdges(NamedTuple):
    """Result of :func:`check_edges`.

    Attributes
    ----------
    edges_ns : numpy.ndarray of int64 or None
        The valid edge times, duplicates dropped [ns]; None after a fault that
        voids the block.
    fault : str
        The fault kind (``'garbage'`` or ``'out_of_order'``), ``''`` when none.
    duplicates : int
        Edges dropped as duplicates [1].
    """

    edges_ns: np.ndarray | None
    fault: str
    duplicates: int


def check_edges(
    edges: Sequence[int] | np.ndarray,
    window_start_ns: int,
    window_end_ns: int,
    *,
    last_ns: int | None,
) -> CheckedEdges:
    """Validate one block's edge times of one sensor.

    Parameters
    ----------
    edges : array_like
        Edge times as received [ns].
    window_start_ns, window_end_ns : int
        The block window ``[start, end)`` [ns]; an edge outside it is garbage.
    last_ns : int or None
        The sensor's last valid edge time of the previous blocks [ns]; an earlier
        first edge is out of order, an equal one a duplicate.

    Returns
    -------
    CheckedEdges
        Garbage (not numbers, NaN, non-integer, outside the window) and
        out-of-order times void the block; repeated times are dropped and counted.
    """
    try:
        arr = np.asarray(edges)
    except (TypeError, ValueError):
        return CheckedEdges(None, 'garbage', 0)
    if arr.size == 0:
        return CheckedEdges(np.zeros(0, dtype=np.int64), '', 0)
    arr = arr.ravel()
    if arr.dtype.kind == 'f':
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            return CheckedEdges(None, 'garbage', 0)
        arr = arr.astype(np.int64)
    elif arr.dtype.kind in 'iu':
        arr = arr.astype(np.int64)
    else:
        return CheckedEdges(None, 'garbage', 0)
    if np.any(arr < window_start_ns) or np.any(arr >= window_end_ns):
        return CheckedEdges(None, 'garbage', 0)
    d = np.diff(arr)
    if np.any(d < 0):
        return CheckedEdges(None, 'out_of_order', 0)
    if last_ns is not None and arr[0] < last_ns:
        return CheckedEdges(None, 'out_of_order', 0)
    keep = np.ones(arr.size, dtype=bool)
    keep[1:] = d != 0
    if last_ns is not None and arr[0] == last_ns:
        keep[0] = False
    duplicates = 0
    if not np.all(keep):
        duplicates = int(arr.size - np.count_nonzero(keep))
        arr = arr[keep]
    return CheckedEdges(arr, '', duplicates)


def expected_period_ns(
    recent_ns: Sequence[int], *, per_rev: int, previous_based_ns: float
) -> float:
    """Expected duration of the next tooth period [ns].

    Parameters
    ----------
    recent_ns : sequence of int
        Accepted edge times of the current count, oldest first, the last one
        the start of the period expected [ns].
    per_rev : int
        Edges per revolution (``teeth_present``) [1].
    previous_based_ns : float
        The expectation from the previous period alone, ``T_(k-1) dang_k /
        dang_(k-1)`` [ns]: the answer while fewer than ``per_rev +
        TREND_PERIODS + 1`` edges are known.

    Returns
    -------
    float
        ``T_(k-N) (t_(k-1) - t_(k-1-M)) / (t_(k-1-N) - t_(k-1-N-M))`` with
        ``N = per_rev``, ``M = TREND_PERIODS`` and ``t_(k-1)`` the last edge:
        the same pitch one revolution before, scaled by the speed trend.
    """
    n, m = per_rev, TREND_PERIODS
    if len(recent_ns) < n + m + 1:
        return previous_based_ns
    t1 = recent_ns[-1]
    t_n = recent_ns[-1 - n]
    same = recent_ns[-n] - t_n
    return same * (t1 - recent_ns[-1 - m]) / (t_n - recent_ns[-1 - n - m])


@dataclass(frozen=True)
class PeriodTest:
    """The tooth-period test: limits on the ratio of a period to its expected value.

    Attributes
    ----------
    tolerance : float
        ``pitch_tolerance``: accepted ratios ``1 / (1 + tol)`` .. ``1 + tol``
        with ``tol`` this plus the timer's share [1].
    timer_ns : int
        Timer tick the edge times are floored to [ns]; two of them are added
        to the accepted deviation of every period.
    gap_ratio_min, gap_ratio_max : float
        Ratios of the gap period to a tooth period that make a gap [1].
    dropout_periods : float
        A ratio above this is a dropout [1].
    """

    tolerance: float
    timer_ns: int
    gap_ratio_min: float
    gap_ratio_max: float
    dropout_periods: float

    @classmethod
    def from_settings(cls, settings: EstimatorSettings) -> PeriodTest:
        """The test of ``settings`` (pitch tolerance, timer, gap ratios, dropout periods)."""
        return cls(
            settings.pitch_tolerance,
            settings.timer_resolution_ns,
            settings.gap_ratio_min,
            settings.gap_ratio_max,
            settings.dropout_periods,
        )

    def limits(self, expected_ns: float) -> tuple[float, float]:
        """Accepted ratios ``(lo, hi)`` of a period expected to last ``expected_ns`` [ns].

        ``hi = 1 + pitch_tolerance + 2 timer_ns / expected_ns``, ``lo = 1 / hi``.
        """
        hi = 1.0 + self.tolerance + 2.0 * self.timer_ns / max(expected_ns, 1.0)
        return 1.0 / hi, hi

    def accepts(self, r: float, expected_ns: float) -> bool:
        """True when a period ``r`` times its expected ``expected_ns`` [ns] is plausible."""
        lo, hi = self.limits(expected_ns)
        return not (r < lo or r > hi)

    def fault_kind(self, r: float, expected_ns: float, *, gap_next: bool) -> str:
        """The fault (a :data:`FAULT_KINDS` entry) of a period the test did not accept.

        Parameters
        ----------
        r : float
            Period over its expected value [1].
        expected_ns : float
            The expected period [ns].
        gap_next : bool
            True when the period should have been the gap's.
        """
        lo, hi = self.limits(expected_ns)
        if r > self.dropout_periods:
            return 'dropout'
        if (gap_next and r < lo) or (
            not gap_next and self.gap_ratio_min <= r <= self.gap_ratio_max
        ):
            return 'gap_mismatch'
        if r > hi:
            return 'missed_tooth'
        return 'extra_edge'

    def is_gap(self, p0: int, p1: int, p2: int, p3: int) -> bool:
        """True when the periods of five edges show the gap as the third period.

        Parameters
        ----------
        p0, p1, p2, p3 : int
            Four consecutive periods [ns].

        Returns
        -------
        bool
            ``p1 / p0`` a plausible tooth ratio (:meth:`limits` of ``p0``) and
            ``p2`` a gap against both ``p1`` and ``p3``.
        """
        if min(p0, p1, p2, p3) <= 0:
            return False
        lo, hi = self.limits(p0)
        r_norm = p1 / p0
        g1, g2 = p2 / p1, p2 / p3
        return (
            lo <= r_norm <= hi
            and self.gap_ratio_min <= g1 <= self.gap_ratio_max
            and self.gap_ratio_min <= g2 <= self.gap_ratio_max
        )
