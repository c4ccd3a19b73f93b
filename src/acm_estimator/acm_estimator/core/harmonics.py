"""Engine-order analysis of the crank speed in the angle domain (paper Section 5).

The firing order of an inline 4 is order 2 of the crank revolution: two firing
events per revolution. Each analysis window spans whole firing periods of
cycle angle (default 360 deg = 2 firing events) from one *boundary tooth* to
another (the teeth nearest to the firing TDCs, 0 and 180 deg of the
revolution); a new window ends every 180 deg, so there is an estimate at
least once per firing event.

Method
------
Within a window the tooth edges give exact angles ``theta_i`` (tooth error
removed) and noisy times ``t_i`` (timer jitter and quantisation, independent
per edge). So the fit is made on time as a function of angle, where that noise
is white and ordinary least squares is right::

    t(theta) = sum_{p<=d} c_p u^p + sum_k [a_k cos(k theta) + b_k sin(k theta)],
    u = (theta - theta_centre) / half_width

The polynomial (degree ``trend_degree``, default 3) takes the mean-speed trend
(a run-up or a coast-down), so the harmonics are right while the speed changes
in the window. The fitted slope ``g = dt/dtheta`` is the reciprocal speed; on a
uniform angle grid ``w = 1 / g`` is fitted again with a polynomial plus the
same orders, which turns the result into the speed harmonic

    ripple_k(theta) = A_k cos(k theta + phi_k)    [rad/s],

``theta`` the cycle angle (0 at cylinder-1 TDC of firing), including the
small non-linear mixing of ``1/g`` at a large idle ripple. Orders the user does
not ask for (``nuisance_orders``) are fitted too so that they do not leak.

The standard error of ``A_k`` follows from the residual of the time fit,
``se(A_k) = k W^2 se(a_k, b_k)``, and the phase standard error is
``se(A_k) / A_k``. The quality of an order is
``completeness / (1 + (se(phi_k) / quality_phase_ref)^2)``, where completeness
is the fraction of the ``average_windows`` windows that were available.

Stamps: an estimate is stamped with the time of the edge that ends its
(last) window; ``crank_angle_rad`` is the cycle angle of that edge and
``speed_rad_s`` the trend speed there (the ripple-free mean speed at the
stamp), so a consumer extrapolates ``theta(t) = crank_angle + speed (t - stamp)``.
The harmonic is the average over the window, i.e. it refers to the window
centre, half a window before the stamp.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from acm_estimator.core.crank_state import CrankPoints, Status
from acm_estimator.core.settings import EstimatorSettings

__all__ = [
    'HarmonicAnalyzer',
    'HarmonicEstimate',
    'WindowFit',
    'analyse_points',
    'boundary_teeth',
    'fit_window',
]

TWO_PI = 2.0 * math.pi
FOUR_PI = 4.0 * math.pi
_GRID = 256
_CACHE_MAX = 256


@dataclass(frozen=True, eq=False)
class WindowFit:
    """Fit of one analysis window.

    Attributes
    ----------
    start_ns, end_ns : int
        Times of the first and last edge of the window [ns].
    theta_start_rad, theta_end_rad : float
        Their unwrapped cycle angles [rad].
    orders : tuple of float
        The fitted orders.
    phasor : numpy.ndarray of complex
        ``A_k exp(j phi_k)`` per fitted order [rad/s].
    se_rad_s : numpy.ndarray
        Standard error of ``A_k`` per fitted order [rad/s].
    speed_end_rad_s : float
        Trend (ripple-free) speed at the last edge [rad/s].
    speed_mean_rad_s : float
        Mean speed over the window's angle [rad/s].
    residual_rms_s : float
        RMS residual of the time fit [s].
    points : int
        Tooth edges used.
    ok : bool
        False when the fit failed (non-positive fitted period somewhere).
    """

    start_ns: int
    end_ns: int
    theta_start_rad: float
    theta_end_rad: float
    orders: tuple[float, ...]
    phasor: np.ndarray
    se_rad_s: np.ndarray
    speed_end_rad_s: float
    speed_mean_rad_s: float
    residual_rms_s: float
    points: int
    ok: bool


@dataclass(frozen=True)
class HarmonicEstimate:
    """Speed harmonics at one stamp (the average of the last windows).

    Attributes
    ----------
    stamp_ns : int
        Time of the edge that ends the last window [ns].
    window_start_ns : int
        Time of the first edge of the first averaged window [ns].
    valid : bool
        True when the windows are complete and the speed is in range.
    status : Status
        OK or OUT_OF_RANGE.
    crank_angle_rad : float
        Cycle crank angle at the stamp, in [0, 4 pi) [rad].
    speed_rad_s : float
        Trend speed at the stamp [rad/s].
    mean_speed_rad_s : float
        Mean speed over the averaged windows [rad/s].
    window_s : float
        Time spanned by the averaged windows [s].
    orders : tuple of float
        Reported engine orders [1].
    frequency_hz : tuple of float
        Frequency of each order at ``speed_rad_s`` [Hz].
    amplitude_rad_s, phase_rad : tuple of float
        ``A_k`` [rad/s] and ``phi_k`` in (-pi, pi] [rad] of
        ``A_k cos(k theta + phi_k)``.
    phase_se_rad : tuple of float
        Standard error of each phase [rad].
    quality : tuple of float
        Per order, 0 (useless) .. 1 (clean) [1].
    windows_used : int
        Windows averaged.
    residual_rms_s : float
        RMS residual of the last window's time fit [s].
    epoch : int
        Decoder lock epoch of the windows.
    """

    stamp_ns: int
    window_start_ns: int
    valid: bool
    status: Status
    crank_angle_rad: float
    speed_rad_s: float
    mean_speed_rad_s: float
    window_s: float
    orders: tuple[float, ...]
    frequency_hz: tuple[float, ...]
    amplitude_rad_s: tuple[float, ...]
    phase_rad: tuple[float, ...]
    phase_se_rad: tuple[float, ...]
    quality: tuple[float, ...]
    windows_used: int
    residual_rms_s: float
    epoch: int


class _Design(NamedTuple):
    x: np.ndarray  # (N, p) basis of the time fit at the tooth angles
    pinv: np.ndarray  # (p, N)
    cov_diag: np.ndarray  # diag of (X^T X)^-1, (p,)
    dgrid: np.ndarray  # (G, p) d basis / d theta on the grid
    proj: np.ndarray  # (p, G) least-squares projection of the speed on its basis
    end_row: np.ndarray  # (p,) speed basis at the window end (trend part only)


_cache: dict[bytes, _Design] = {}


def _basis(
    theta: np.ndarray, thc: float, half: float, cyc0: float, degree: int, orders: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Basis values and angle derivatives at ``theta`` (unwrapped) [1], [1/rad]."""
    u = (theta - thc) / half
    arg = theta - cyc0
    cols, dcols = [], []
    for p in range(degree + 1):
        cols.append(u**p)
        dcols.append(p * u ** (p - 1) / half if p else np.zeros_like(u))
    for k in orders:
        c, s = np.cos(k * arg), np.sin(k * arg)
        cols += [c, s]
        dcols += [-k * s, k * c]
    return np.stack(cols, axis=1), np.stack(dcols, axis=1)


def _design(theta: np.ndarray, degree: int, orders: tuple[float, ...]) -> _Design:
    th0 = float(theta[0])
    cyc0 = FOUR_PI * math.floor(th0 / FOUR_PI)
    key = (
        np.round(theta - th0, 10).tobytes()
        + np.array([round(th0 - cyc0, 10), degree, *orders]).tobytes()
    )
    d = _cache.get(key)
    if d is not None:
        return d
    th1 = float(theta[-1])
    thc, half = 0.5 * (th0 + th1), 0.5 * (th1 - th0)
    x, _ = _basis(theta, thc, half, cyc0, degree, orders)
    pinv = np.linalg.pinv(x)
    cov_diag = np.diag(np.linalg.inv(x.T @ x))
    grid = th0 + (np.arange(_GRID) + 0.5) * (th1 - th0) / _GRID
    sg, dg = _basis(grid, thc, half, cyc0, degree, orders)
    proj = np.linalg.pinv(sg)
    end_row = np.zeros(x.shape[1])
    end_row[: degree + 1] = 1.0  # u = 1 at the window end
    d = _Design(x, pinv, cov_diag, dg, proj, end_row)
    if len(_cache) >= _CACHE_MAX:
        _cache.clear()
    _cache[key] = d
    return d


def fit_window(
    t_ns: np.ndarray, theta_rad: np.ndarray, orders: tuple[float, ...], *, trend_degree: int = 3
) -> WindowFit:
    """Speed harmonics of one window of tooth edges.

    Parameters
    ----------
    t_ns : numpy.ndarray of int64
        Edge times, ascending [ns].
    theta_rad : numpy.ndarray
        Unwrapped cycle angles of the edges, tooth error removed [rad]. The
        window should span whole firing periods.
    orders : tuple of float
        Engine orders to fit [1].
    trend_degree : int, optional
        Degree of the mean-speed trend polynomial [1].

    Returns
    -------
    WindowFit
        Phasors ``A_k exp(j phi_k)`` of the speed ripple ``A_k cos(k theta + phi_k)``.
    """
    th = np.asarray(theta_rad, dtype=float)
    tn = np.asarray(t_ns, dtype=np.int64)
    d = _design(th, trend_degree, tuple(float(k) for k in orders))
    t = (tn - tn[0]) * 1e-9
    c = d.pinv @ t
    resid = t - d.x @ c
    n, p = d.x.shape
    dof = max(n - p, 1)
    sigma2 = float(resid @ resid) / dof
    g = d.dgrid @ c
    nk = len(orders)
    nan = np.full(nk, np.nan)
    if not np.all(g > 0.0):
        return WindowFit(
            int(tn[0]),
            int(tn[-1]),
            float(th[0]),
            float(th[-1]),
            tuple(orders),
            nan.astype(complex),
            nan,
            math.nan,
            math.nan,
            math.sqrt(sigma2),
            n,
            False,
        )
    w = 1.0 / g
    sc = d.proj @ w
    w_mean = float(w.mean())
    i0 = trend_degree + 1
    alpha, beta = sc[i0::2], sc[i0 + 1 :: 2]
    phasor = alpha - 1j * beta
    ks = np.asarray(orders, dtype=float)
    se_t = np.sqrt(sigma2 * 0.5 * (d.cov_diag[i0::2] + d.cov_diag[i0 + 1 :: 2]))
    se = ks * w_mean * w_mean * se_t
    return WindowFit(
        int(tn[0]),
        int(tn[-1]),
        float(th[0]),
        float(th[-1]),
        tuple(orders),
        phasor,
        se,
        float(d.end_row @ sc),
        w_mean,
        math.sqrt(float(resid @ resid) / n),
        n,
        True,
    )


def boundary_teeth(settings: EstimatorSettings) -> tuple[int, ...]:
    """Teeth whose edges end the analysis windows: nearest to revolution angles 0 and 180 deg."""
    n = settings.teeth_present
    psi = np.mod(settings.tooth0_angle_deg + np.arange(n) * 360.0 / settings.teeth_per_rev, 360.0)
    out = []
    for target in (0.0, 180.0):
        dist = np.abs((psi - target + 180.0) % 360.0 - 180.0)
        out.append(int(np.argmin(dist)))
    return tuple(out)


class HarmonicAnalyzer:
    """Streaming engine-order analysis of confirmed tooth points.

    Parameters
    ----------
    settings : EstimatorSettings, optional
        Orders, window, averaging, trend degree, speed range; defaults if omitted.
    """

    def __init__(self, settings: EstimatorSettings | None = None) -> None:
        self.settings = settings if settings is not None else EstimatorSettings()
        self.settings.validate()
        s = self.settings
        self._boundary = np.array(boundary_teeth(s), dtype=np.int64)
        self._kb = round(s.window_deg / 180.0)
        self._window = math.radians(s.window_deg)
        self._fit_orders = s.fit_orders
        self._n_rep = len(s.orders)
        self._qref = math.radians(s.quality_phase_ref_deg)
        self.reset()

    def reset(self) -> None:
        """Forget buffered points and the averaging history."""
        self._t = np.zeros(0, dtype=np.int64)
        self._th = np.zeros(0)
        self._tooth = np.zeros(0, dtype=np.int64)
        self._ep = np.zeros(0, dtype=np.int64)
        self._bidx: list[int] = []
        self._fits: deque[tuple[int, WindowFit]] = deque(maxlen=self.settings.average_windows)

    def add_points(self, points: CrankPoints) -> list[HarmonicEstimate]:
        """Add the confirmed points of one block; returns the estimates of windows they end.

        Parameters
        ----------
        points : CrankPoints
            Points from :meth:`CrankDecoder.process_block`.

        Returns
        -------
        list of HarmonicEstimate
            One per window completed by these points, in time order.
        """
        if not len(points):
            return []
        base = self._t.size
        self._t = np.concatenate([self._t, points.t_ns])
        self._th = np.concatenate([self._th, points.theta_rad])
        self._tooth = np.concatenate([self._tooth, points.tooth])
        self._ep = np.concatenate([self._ep, points.epoch])
        new_b = (np.flatnonzero(np.isin(points.tooth, self._boundary)) + base).tolist()
        out = []
        for e in new_b:
            self._bidx.append(e)
            if len(self._bidx) > self._kb:
                est = self._window_at(self._bidx[-1 - self._kb], e)
                if est is not None:
                    out.append(est)
        self._trim()
        return out

    def _trim(self) -> None:
        if len(self._bidx) > self._kb:
            self._bidx = self._bidx[-self._kb :]
        cut = self._bidx[0] if self._bidx else max(self._t.size - 1, 0)
        if cut > 0:
            self._t, self._th = self._t[cut:], self._th[cut:]
            self._tooth, self._ep = self._tooth[cut:], self._ep[cut:]
            self._bidx = [b - cut for b in self._bidx]

    def _window_at(self, s: int, e: int) -> HarmonicEstimate | None:
        ep = int(self._ep[e])
        if int(self._ep[s]) != ep:
            return None
        n = self.settings.teeth_present
        if not np.all(np.mod(np.diff(self._tooth[s : e + 1]), n) == 1):
            return None
        span = self._th[e] - self._th[s]
        if abs(span - self._window) > math.radians(1.0):
            return None
        fit = fit_window(
            self._t[s : e + 1],
            self._th[s : e + 1],
            self._fit_orders,
            trend_degree=self.settings.trend_degree,
        )
        if not fit.ok:
            return None
        if self._fits and self._fits[-1][0] != ep:
            self._fits.clear()
        self._fits.append((ep, fit))
        return self._estimate()

    def _estimate(self) -> HarmonicEstimate:
        s = self.settings
        fits = [f for _, f in self._fits]
        last = fits[-1]
        nw = len(fits)
        m = self._n_rep
        ph = np.mean([f.phasor[:m] for f in fits], axis=0)
        span = last.theta_end_rad - fits[0].theta_start_rad
        n_indep = max(span / self._window, 1.0)
        se = np.sqrt(np.mean([f.se_rad_s[:m] ** 2 for f in fits], axis=0) / n_indep)
        amp = np.abs(ph)
        with np.errstate(divide='ignore', invalid='ignore'):
            phase_se = np.where(amp > 0, se / amp, np.inf)
        completeness = nw / s.average_windows
        quality = completeness / (1.0 + (phase_se / self._qref) ** 2)
        w_end = last.speed_end_rad_s
        w_mean = float(np.mean([f.speed_mean_rad_s for f in fits]))
        rpm = w_mean * 60.0 / TWO_PI
        in_range = s.min_rpm <= rpm <= s.max_rpm
        ks = np.asarray(s.orders, dtype=float)
        return HarmonicEstimate(
            stamp_ns=last.end_ns,
            window_start_ns=fits[0].start_ns,
            valid=bool(in_range),
            status=Status.OK if in_range else Status.OUT_OF_RANGE,
            crank_angle_rad=float(np.mod(last.theta_end_rad, FOUR_PI)),
            speed_rad_s=float(w_end),
            mean_speed_rad_s=w_mean,
            window_s=(last.end_ns - fits[0].start_ns) * 1e-9,
            orders=tuple(float(k) for k in s.orders),
            frequency_hz=tuple(float(v) for v in ks * w_end / TWO_PI),
            amplitude_rad_s=tuple(float(v) for v in amp),
            phase_rad=tuple(float(v) for v in np.angle(ph)),
            phase_se_rad=tuple(float(v) for v in phase_se),
            quality=tuple(float(v) for v in np.clip(quality, 0.0, 1.0)),
            windows_used=nw,
            residual_rms_s=last.residual_rms_s,
            epoch=self._fits[-1][0],
        )


def analyse_points(
    points: CrankPoints, *, settings: EstimatorSettings | None = None
) -> list[HarmonicEstimate]:
    """Batch form of :class:`HarmonicAnalyzer` over a whole record of confirmed points.

    Parameters
    ----------
    points : CrankPoints
        Confirmed tooth points (e.g. ``decode_edges(...).points``), ascending time.
    settings : EstimatorSettings, optional
        Orders, window and averaging; defaults if omitted.

    Returns
    -------
    list of HarmonicEstimate
        The same estimates, in the same order, as the streaming analyzer gives
        for the same points however they are cut into blocks.
    """
    return HarmonicAnalyzer(settings).add_points(points)
