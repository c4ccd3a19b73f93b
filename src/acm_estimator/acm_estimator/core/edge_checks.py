"""Checks of crank and cam edges for the decoder: input validation and the tooth-period test.

Every fault has a kind (:data:`FAULT_KINDS`), which the decoder counts. An
edge block is validated first (:func:`check_edges`): values that are not
integer times in the block window (garbage) and times that do not ascend (out
of order, also across blocks) void the block, a repeated time is dropped and
counted as a duplicate.

Tooth periods are predicted from the two previous speed samples
``s = pitch / period`` by linear extrapolation in angle (clamped to +-30 %,
:func:`predict_speed`), and a period is accepted within
``1 / (1 + pitch_tolerance)`` .. ``1 + pitch_tolerance`` of the prediction
(:class:`PeriodTest`). With the default 0.2 a missed tooth (ratio 2), a missed
first tooth after the gap (24 / 18 = 1.33) and any noise edge (it splits a
pitch, so one part is at most half a pitch, or is caught by the next edge) all
fail.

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
    'CheckedEdges',
    'PeriodTest',
    'check_edges',
    'predict_speed',
]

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


def predict_speed(s1: float, m1: float, s2: float | None, m2: float, m_next: float) -> float:
    """Speed predicted for the next pitch from the two previous ones [rad/s].

    Parameters
    ----------
    s1, m1 : float
        Speed of the last pitch [rad/s] and the count angle of its middle [rad].
    s2, m2 : float
        The same for the pitch before; ``s2`` None when there is none yet.
    m_next : float
        Count angle of the middle of the next pitch [rad].

    Returns
    -------
    float
        ``s1`` extrapolated linearly in angle to ``m_next``, clamped to
        ``0.7 s1 .. 1.3 s1``; ``s1`` alone without ``s2``.
    """
    if s2 is None:
        return s1
    sp = s1 + (s1 - s2) * (m_next - m1) / (m1 - m2)
    return min(max(sp, 0.7 * s1), 1.3 * s1)


@dataclass(frozen=True)
class PeriodTest:
    """The tooth-period test: limits on the ratio of a period to its prediction.

    Attributes
    ----------
    lo, hi : float
        Accepted ratios ``1 / (1 + pitch_tolerance)`` .. ``1 + pitch_tolerance`` [1].
    gap_ratio_min, gap_ratio_max : float
        Ratios of the gap period to a tooth period that make a gap [1].
    dropout_periods : float
        A ratio above this is a dropout [1].
    """

    lo: float
    hi: float
    gap_ratio_min: float
    gap_ratio_max: float
    dropout_periods: float

    @classmethod
    def from_settings(cls, settings: EstimatorSettings) -> PeriodTest:
        """The test of ``settings`` (pitch tolerance, gap ratios, dropout periods)."""
        return cls(
            1.0 / (1.0 + settings.pitch_tolerance),
            1.0 + settings.pitch_tolerance,
            settings.gap_ratio_min,
            settings.gap_ratio_max,
            settings.dropout_periods,
        )

    def accepts(self, r: float) -> bool:
        """True when a period ``r`` times its prediction is a plausible tooth period."""
        return not (r < self.lo or r > self.hi)

    def fault_kind(self, r: float, *, gap_next: bool) -> str:
        """The fault (a :data:`FAULT_KINDS` entry) of a period the test did not accept.

        Parameters
        ----------
        r : float
            Period over its prediction [1].
        gap_next : bool
            True when the period should have been the gap's.
        """
        if r > self.dropout_periods:
            return 'dropout'
        if (gap_next and r < self.lo) or (
            not gap_next and self.gap_ratio_min <= r <= self.gap_ratio_max
        ):
            return 'gap_mismatch'
        if r > self.hi:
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
            ``p1 / p0`` a plausible tooth ratio and ``p2`` a gap against both
            ``p1`` and ``p3``.
        """
        if min(p0, p1, p2, p3) <= 0:
            return False
        r_norm = p1 / p0
        g1, g2 = p2 / p1, p2 / p3
        return (
            self.lo <= r_norm <= self.hi
            and self.gap_ratio_min <= g1 <= self.gap_ratio_max
            and self.gap_ratio_min <= g2 <= self.gap_ratio_max
        )
