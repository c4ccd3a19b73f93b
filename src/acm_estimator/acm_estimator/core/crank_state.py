"""What the crank decoder reports, and the crank's angle and speed at any time from it.

The decoder reports confirmed tooth edges with their crank angle
(:class:`CrankPoints`), per block in a :class:`DecodedBlock` and over a record
in a :class:`DecodedTrack`. It keeps the recent points of the lock epoch as a
history (two parallel arrays, time [ns] and unwrapped cycle angle [rad], see
:func:`append_history`) and answers "where is the crank at time t" from it
(:func:`angle_speed_at`, giving a :class:`CrankState`):

- between confirmed edges a cubic is fitted by least squares to the 6 nearest
  (time, angle) points (3 either side, :func:`local_cubic`), which follows the
  firing ripple (12 deg of the firing order per tooth) and averages the timer
  jitter;
- past the last edge the angle is extrapolated with the mean speed of the last
  firing period (:func:`recent_mean_speed`: the last pi rad, half a revolution),
  for at most ``max_extrapolation_s``.

The functions are pure: arrays in, arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from acm_model.status import EstimateStatus

if TYPE_CHECKING:
    from acm_estimator.core.decoder import CrankDecoder

__all__ = [
    'CrankPoints',
    'CrankState',
    'DecodedBlock',
    'DecodedTrack',
    'Status',
    'angle_speed_at',
    'append_history',
    'local_cubic',
    'recent_mean_speed',
    'unknown_angle_speed',
]

FOUR_PI = 4.0 * math.pi

HISTORY_CAP = 8192
"""Most confirmed points kept in the history [1]."""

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

    @classmethod
    def from_rows(cls, rows: Sequence[tuple[int, float, int, int]], epoch: int) -> CrankPoints:
        """Points of one epoch from ``(t_ns, theta_rad, tooth, revolution)`` rows."""
        if not rows:
            return cls.empty()
        t, th, j, rev = zip(*rows, strict=True)
        return cls(
            np.array(t, dtype=np.int64),
            np.array(th),
            np.array(j, dtype=np.int64),
            np.array(rev, dtype=np.int64),
            np.full(len(t), epoch, dtype=np.int64),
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
    """What one block gave the decoder: the newly confirmed edges and the status at its end.

    Attributes
    ----------
    points : CrankPoints
        Edges confirmed in the block.
    status : Status
        Decoder status at the block end.
    window_end_ns : int
        End of the block window [ns].
    """

    points: CrankPoints
    status: Status
    window_end_ns: int


@dataclass(frozen=True, eq=False)
class DecodedTrack:
    """Result of :func:`~acm_estimator.core.decoder.decode_edges` over a whole record.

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
        The decoder in its final state (for
        :meth:`~acm_estimator.core.decoder.CrankDecoder.angle_speed_at`).
    """

    points: CrankPoints
    block_end_ns: np.ndarray
    status: np.ndarray
    fault_counts: dict[str, int]
    decoder: CrankDecoder


def append_history(
    t_ns: np.ndarray,
    theta_rad: np.ndarray,
    new: Sequence[tuple[int, float]],
    *,
    history_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The history with ``new`` points appended and the old ones cut.

    Parameters
    ----------
    t_ns, theta_rad : numpy.ndarray
        The history: confirmed edge times [ns] (int64) and their unwrapped
        cycle angles [rad], ascending.
    new : sequence of (int, float)
        Newly confirmed ``(t_ns, theta_rad)`` points, ascending, after the history.
    history_s : float
        Time span kept behind the newest point [s]; at least 8 points and at
        most :data:`HISTORY_CAP` are kept.

    Returns
    -------
    t_ns, theta_rad : numpy.ndarray
        The new history (the inputs when ``new`` is empty).
    """
    if not new:
        return t_ns, theta_rad
    t, th = zip(*new, strict=True)
    ht = np.concatenate([t_ns, np.array(t, dtype=np.int64)])
    hth = np.concatenate([theta_rad, np.array(th)])
    cut = ht[-1] - int(history_s * 1e9)
    i0 = max(int(np.searchsorted(ht, cut)), ht.size - HISTORY_CAP)
    i0 = min(i0, max(ht.size - 8, 0))
    return ht[i0:], hth[i0:]


def recent_mean_speed(t_ns: np.ndarray, theta_rad: np.ndarray) -> float:
    """Mean crank speed over the last half revolution of a history of at least 2 points [rad/s].

    Parameters
    ----------
    t_ns, theta_rad : numpy.ndarray
        The history (see :func:`append_history`) [ns], [rad].
    """
    i = int(np.searchsorted(theta_rad, theta_rad[-1] - math.pi + 1e-6))
    i = min(i, t_ns.size - 2)
    return float((theta_rad[-1] - theta_rad[i]) / ((t_ns[-1] - t_ns[i]) * 1e-9))


def unknown_angle_speed(
    shape: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`angle_speed_at` gives where nothing is known: NaN, NaN, False, False."""
    return (
        np.full(shape, np.nan),
        np.full(shape, np.nan),
        np.zeros(shape, dtype=bool),
        np.zeros(shape, dtype=bool),
    )


def angle_speed_at(
    tq_ns: np.ndarray,
    t_ns: np.ndarray,
    theta_rad: np.ndarray,
    *,
    max_extrapolation_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Crank angle and speed at the times ``tq_ns`` from a history of confirmed points.

    A local cubic between the points (:func:`local_cubic`), the mean speed of the
    last firing period (:func:`recent_mean_speed`) for at most
    ``max_extrapolation_s`` past the last one; nothing before the first one.

    Parameters
    ----------
    tq_ns : numpy.ndarray of int64
        Query times [ns], 1-d.
    t_ns, theta_rad : numpy.ndarray
        The history (see :func:`append_history`) [ns], [rad]; fewer than 2
        points give nothing.
    max_extrapolation_s : float
        Longest extrapolation past the last point [s].

    Returns
    -------
    angle_rad : numpy.ndarray
        Cycle crank angle in [0, 4 pi) [rad], NaN where unknown.
    speed_rad_s : numpy.ndarray
        Crank speed [rad/s], NaN where unknown.
    known : numpy.ndarray of bool
        True where the angle is known (covered by the history or just past it).
    extrapolated : numpy.ndarray of bool
        True where the time is past the last point.
    """
    ang, spd, known, extra = unknown_angle_speed(tq_ns.shape)
    ht, hth = t_ns, theta_rad
    if ht.size < 2:
        return ang, spd, known, extra
    inside = (tq_ns >= ht[0]) & (tq_ns <= ht[-1])
    if np.any(inside):
        a, w = local_cubic(ht, hth, tq_ns[inside])
        ang[inside], spd[inside] = a, w
        known[inside] = True
    dt = (tq_ns - ht[-1]) * 1e-9
    ahead = (dt > 0) & (dt <= max_extrapolation_s)
    if np.any(ahead):
        w_mean = recent_mean_speed(ht, hth)
        ang[ahead] = hth[-1] + w_mean * dt[ahead]
        spd[ahead] = w_mean
        known[ahead] = True
        extra[ahead] = True
    ang[known] = np.mod(ang[known], FOUR_PI)
    return ang, spd, known, extra


def local_cubic(ht: np.ndarray, hth: np.ndarray, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and slope at ``tq`` of cubics fitted to the 6 points around each query.

    Parameters
    ----------
    ht, hth : numpy.ndarray
        Point times [ns] (int64, ascending, at least 2) and angles [rad].
    tq : numpy.ndarray of int64
        Query times within ``[ht[0], ht[-1]]`` [ns].

    Returns
    -------
    angle_rad, speed_rad_s : numpy.ndarray
        The fitted angle (unwrapped, like ``hth``) [rad] and its slope [rad/s].

    Notes
    -----
    The time is scaled by the pitch period ``ht[i + 1] - ht[i]`` of the query's
    interval and the angle taken relative to ``hth[i]``, so the normal
    equations stay well conditioned; with fewer than 6 points the degree drops
    to the points available minus one.
    """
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
