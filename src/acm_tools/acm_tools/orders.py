"""Order analysis of engine vibration: crank speed, order tracking, spectra. Numbers only.

An inline four-stroke engine with ``z`` cylinders fires ``z / 2`` times per crank
revolution, so its firing order is ``z / 2`` (2 for the 4-cylinder engine) and
the firing frequency is ``f = (z / 2) rpm / 60`` (25 Hz at 750 rpm). The ACM
cancels that one harmonic; the paper's Fig. 18 judges it by the firing-order
force and the RMS force with the ACM off and on, in dB.

The firing-order amplitude of a frame of force samples ``x_i`` is measured by
order tracking: with the order phase ``phi_i`` integrated from the crank speed
(so a run-up is followed), the complex amplitude is

    a = 2 sum_i w_i (x_i - mean x) exp(-j phi_i) / sum_i w_i

with a Hann window ``w``; for ``x = A cos(phi + p)`` it gives ``A exp(j p)``.
Levels in dB are ``20 log10(A / 1 N)``, reductions ``20 log10(A_off / A_on)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    'CampbellAccumulator',
    'CrankSpeedTracker',
    'CrossSpectrumAccumulator',
    'OrderFrame',
    'OrderTracker',
    'SpectrumAccumulator',
    'ac_rms',
    'db',
    'firing_frequency_hz',
    'firing_order',
    'order_amplitude',
    'wrap_rad',
]


def firing_order(cylinders: int = 4) -> float:
    """Firing order of an inline four-stroke engine [1] (2.0 for 4 cylinders)."""
    return cylinders / 2.0


def firing_frequency_hz(rpm, *, cylinders: int = 4):
    """Firing frequency at crank speed ``rpm`` [rev/min] [Hz]: ``(z / 2) rpm / 60``."""
    return firing_order(cylinders) * np.asarray(rpm, dtype=float) / 60.0


def db(ratio) -> float:
    """``20 log10(ratio)`` [dB]; NaN for a ratio that is not positive."""
    r = float(ratio)
    return 20.0 * math.log10(r) if r > 0 and math.isfinite(r) else float('nan')


def wrap_rad(x):
    """Angle(s) wrapped into ``(-pi, pi]`` [rad]."""
    return -((-np.asarray(x) + np.pi) % (2 * np.pi) - np.pi)


def ac_rms(x: np.ndarray) -> float:
    """RMS of ``x`` about its mean (the dynamic part) [unit of x]."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean((x - x.mean()) ** 2))) if x.size else float('nan')


def order_amplitude(x: np.ndarray, phase_rad: np.ndarray) -> complex:
    """Complex amplitude ``A exp(j p)`` of the component ``A cos(phase + p)`` in ``x``.

    Parameters
    ----------
    x : array
        Samples [any unit].
    phase_rad : array
        Phase of the tracked order at each sample [rad].

    Notes
    -----
    Hann-windowed projection (module docstring); the mean is removed first.
    With ten or more cycles in the frame the error from other orders and the
    negative-frequency image is far below 0.1 dB.
    """
    x = np.asarray(x, dtype=float)
    w = np.hanning(x.size)
    return complex(
        2.0 * np.sum(w * (x - x.mean()) * np.exp(-1j * np.asarray(phase_rad))) / np.sum(w)
    )


class CrankSpeedTracker:
    """Mean crank speed per block from the edge times of a tooth wheel with a gap.

    Parameters
    ----------
    teeth_per_rev : int
        Wheel pitch count including the missing teeth (60 for a 60-2 wheel).
    missing_teeth : int
        Teeth removed for the reference gap (2).

    Notes
    -----
    An edge interval more than 1.8 times the last normal interval spans the
    gap, ``missing_teeth + 1`` pitches; every other interval is one pitch of
    ``2 pi / teeth_per_rev``. The speed of a block is the angle covered by its
    intervals (including the one from the previous block's last edge) over
    their time.
    """

    def __init__(self, *, teeth_per_rev: int = 60, missing_teeth: int = 2) -> None:
        self.teeth = int(teeth_per_rev)
        self.missing = int(missing_teeth)
        self._last_edge: int | None = None
        self._typical: float | None = None

    def update(self, edge_time_ns) -> tuple[int, float] | None:
        """Feed one block's edges [ns]; return ``(mid_time_ns, rpm)`` or None without speed."""
        edges = np.asarray(edge_time_ns, dtype=np.int64)
        if self._last_edge is not None and edges.size:
            edges = np.concatenate(([self._last_edge], edges))
        if edges.size:
            self._last_edge = int(edges[-1])
        if edges.size < 2:
            return None
        dt = np.diff(edges).astype(float)
        if np.any(dt <= 0):
            dt = dt[dt > 0]
            if not dt.size:
                return None
        pitches = np.ones_like(dt)
        for i, d in enumerate(dt):
            ref = self._typical if self._typical is not None else float(np.median(dt))
            if d > 1.8 * ref:
                pitches[i] = self.missing + 1
            else:
                self._typical = d
        revs = pitches.sum() / self.teeth
        rpm = revs / (dt.sum() * 1e-9) * 60.0
        return int((edges[0] + edges[-1]) // 2), float(rpm)


class _Pieces:
    """A FIFO of samples kept as the pieces they came in (no copy per append)."""

    def __init__(self) -> None:
        self._pieces: list[np.ndarray] = []
        self.size = 0

    def clear(self) -> None:
        self._pieces = []
        self.size = 0

    def append(self, x: np.ndarray) -> None:
        if x.size:
            self._pieces.append(x)
            self.size += x.size

    def take(self, n: int, advance: int) -> np.ndarray:
        """The first ``n`` samples; then drop the first ``advance`` of them."""
        if len(self._pieces) > 1:
            self._pieces = [np.concatenate(self._pieces)]
        head = self._pieces[0]
        out = head[:n].copy()
        rest = head[advance:]
        self._pieces = [rest] if rest.size else []
        self.size -= advance
        return out


def _hann_segments(
    rate_hz: float, segment_s: float, max_frequency_hz: float | None
) -> tuple[int, np.ndarray, int, np.ndarray]:
    """Segment length, Hann window, bins kept and their frequencies of a spectral estimate.

    ``n = segment_s * rate_hz`` samples (at least 16), the bins up to ``max_frequency_hz``
    (all without it); the accumulators step by half a segment.
    """
    n = max(16, round(segment_s * rate_hz))
    freqs = np.fft.rfftfreq(n, 1.0 / rate_hz)
    keep = (
        freqs.size
        if max_frequency_hz is None
        else int(np.searchsorted(freqs, max_frequency_hz, side='right'))
    )
    return n, np.hanning(n), keep, freqs[:keep]


class SpectrumAccumulator:
    """Welch average of the amplitude spectrum of a signal fed in pieces.

    Parameters
    ----------
    rate_hz : float
        Sample rate [Hz].
    segment_s : float
        Segment length [s] (resolution ``1 / segment_s`` Hz).
    max_frequency_hz : float, optional
        Keep bins up to this frequency only [Hz].

    Notes
    -----
    Hann window, 50 % overlap, mean removed per segment, peak-amplitude
    scaling ``2 |X(f)| / sum w`` (a sinusoid on a bin reads its amplitude),
    power-averaged over the segments. :meth:`break_` drops a partial segment
    (at a gap in the data or where the ACM state changes).
    """

    def __init__(
        self, *, rate_hz: float, segment_s: float, max_frequency_hz: float | None = None
    ) -> None:
        self.rate_hz = float(rate_hz)
        self.n, self._w, self._keep, self.frequencies_hz = _hann_segments(
            self.rate_hz, segment_s, max_frequency_hz
        )
        self.hop = self.n // 2
        self._power = np.zeros(self._keep)
        self.segments = 0
        self._buf = _Pieces()

    def add(self, samples: np.ndarray) -> None:
        """Append contiguous samples."""
        self._buf.append(np.asarray(samples, dtype=float))
        while self._buf.size >= self.n:
            seg = self._buf.take(self.n, self.hop)
            spec = np.fft.rfft(self._w * (seg - seg.mean()))[: self._keep]
            self._power += (2.0 * np.abs(spec) / self._w.sum()) ** 2
            self.segments += 1

    def break_(self) -> None:
        """The next samples do not continue the previous ones."""
        self._buf.clear()

    @property
    def amplitude(self) -> np.ndarray:
        """Averaged amplitude spectrum [unit of the signal]; NaN without a segment."""
        if not self.segments:
            return np.full(self._keep, np.nan)
        return np.sqrt(self._power / self.segments)


class CampbellAccumulator:
    """Amplitude spectra of consecutive frames with their crank speed: a Campbell diagram.

    Parameters
    ----------
    rate_hz : float
        Sample rate [Hz].
    frame_s : float
        Frame length [s] (resolution ``1 / frame_s`` Hz); frames overlap by half.
    speed : callable
        ``speed(t_ns) -> rpm`` for an array of times [ns] (the crank speed table).
    max_frequency_hz : float
        Keep bins up to this frequency [Hz].

    Notes
    -----
    Each frame: Hann window, mean removed, peak-amplitude scaling ``2 |X(f)| / sum w``
    (a sinusoid on a bin reads its amplitude), the crank speed at the frame's middle.
    Samples are fed as blocks with their start time; a block that does not continue the
    previous one starts the frames afresh. Memory: one row of ``max_frequency_hz *
    frame_s`` numbers per frame.
    """

    def __init__(
        self,
        *,
        rate_hz: float,
        frame_s: float,
        speed: Callable[[np.ndarray], np.ndarray],
        max_frequency_hz: float,
    ) -> None:
        self.rate_hz = float(rate_hz)
        self.n, self._w, self._keep, self.frequencies_hz = _hann_segments(
            self.rate_hz, frame_s, max_frequency_hz
        )
        self.hop = self.n // 2
        self._speed = speed
        self._period_ns = 1e9 / self.rate_hz
        self._rows: list[np.ndarray] = []
        self._mid_ns: list[float] = []
        self._buf = _Pieces()
        self._head_ns = 0.0  # time of the buffer's first sample [ns]
        self._next_ns: float | None = None  # start of a block that continues [ns]

    def add(self, start_ns: int, samples: np.ndarray) -> None:
        """One block of samples, the first at ``start_ns`` [ns]."""
        x = np.asarray(samples, dtype=float)
        if self._next_ns is None or abs(start_ns - self._next_ns) > 0.5 * self._period_ns:
            self._buf.clear()
            self._head_ns = float(start_ns)
        self._next_ns = start_ns + x.size * self._period_ns
        self._buf.append(x)
        while self._buf.size >= self.n:
            seg = self._buf.take(self.n, self.hop)
            spec = np.fft.rfft(self._w * (seg - seg.mean()))[: self._keep]
            self._rows.append(2.0 * np.abs(spec) / self._w.sum())
            self._mid_ns.append(self._head_ns + 0.5 * (self.n - 1) * self._period_ns)
            self._head_ns += self.hop * self._period_ns

    @property
    def mid_ns(self) -> np.ndarray:
        """Middle of each frame [ns]."""
        return np.asarray(self._mid_ns, dtype=float)

    @property
    def rpm(self) -> np.ndarray:
        """Crank speed at the middle of each frame [rev/min]."""
        t = self.mid_ns
        return np.asarray(self._speed(t), dtype=float) if t.size else np.zeros(0)

    @property
    def amplitude(self) -> np.ndarray:
        """Amplitude spectra, one row per frame [unit of the signal]."""
        if not self._rows:
            return np.zeros((0, self._keep))
        return np.vstack(self._rows)


class CrossSpectrumAccumulator:
    """Welch averages of an input's and an output's auto- and cross-spectra, fed in pieces.

    Parameters
    ----------
    rate_hz : float
        Sample rate of both signals, on one time grid [Hz].
    segment_s : float
        Segment length [s] (resolution ``1 / segment_s`` Hz).
    max_frequency_hz : float
        Keep bins up to this frequency [Hz].

    Notes
    -----
    Hann window, 50 % overlap, mean removed per segment; ``S_xx = <|X|^2>``,
    ``S_yy = <|Y|^2>``, ``S_xy = <conj(X) Y>`` over the segments. The H1 estimate of
    the frequency response ``H1 = S_xy / S_xx`` is unbiased by noise on the output, and
    the coherence ``|S_xy|^2 / (S_xx S_yy)`` (0..1) says how much of the output is the
    input's linear response (Bendat & Piersol, Random Data, ch. 9). :meth:`break_` drops a
    partial segment (a gap, a change of the ACM state).
    """

    def __init__(self, *, rate_hz: float, segment_s: float, max_frequency_hz: float) -> None:
        self.rate_hz = float(rate_hz)
        self.n, self._w, self._keep, self.frequencies_hz = _hann_segments(
            self.rate_hz, segment_s, max_frequency_hz
        )
        self.hop = self.n // 2
        self._sxx = np.zeros(self._keep)
        self._syy = np.zeros(self._keep)
        self._sxy = np.zeros(self._keep, dtype=complex)
        self.segments = 0
        self._x = _Pieces()
        self._y = _Pieces()

    def add(self, x: np.ndarray, y: np.ndarray) -> None:
        """Append contiguous samples of the input ``x`` and the output ``y`` (same length)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.shape != y.shape:
            raise ValueError(f'input and output pieces differ: {x.shape} and {y.shape}')
        self._x.append(x)
        self._y.append(y)
        while self._x.size >= self.n:
            a = self._x.take(self.n, self.hop)
            b = self._y.take(self.n, self.hop)
            fa = np.fft.rfft(self._w * (a - a.mean()))[: self._keep]
            fb = np.fft.rfft(self._w * (b - b.mean()))[: self._keep]
            self._sxx += np.abs(fa) ** 2
            self._syy += np.abs(fb) ** 2
            self._sxy += np.conj(fa) * fb
            self.segments += 1

    def break_(self) -> None:
        """The next samples do not continue the previous ones."""
        self._x.clear()
        self._y.clear()

    @property
    def h1(self) -> np.ndarray:
        """``S_xy / S_xx`` [output unit / input unit]; NaN without a segment or input."""
        with np.errstate(divide='ignore', invalid='ignore'):
            h = self._sxy / self._sxx
        return np.where(self._sxx > 0, h, np.nan + 0j) if self.segments else h * np.nan

    @property
    def sxx(self) -> np.ndarray:
        """The input's auto-spectrum, averaged over the segments [input unit^2 / Hz, up to a
        constant]; zeros without a segment."""
        return self._sxx / max(self.segments, 1)

    @property
    def coherence(self) -> np.ndarray:
        """``|S_xy|^2 / (S_xx S_yy)`` [1]; NaN without a segment or signal."""
        den = self._sxx * self._syy
        with np.errstate(divide='ignore', invalid='ignore'):
            g = np.abs(self._sxy) ** 2 / den
        return np.where(den > 0, np.minimum(g, 1.0), np.nan) if self.segments else g * np.nan


@dataclass(frozen=True)
class OrderFrame:
    """The firing order and the overall level in one frame of the signal."""

    start_ns: int
    end_ns: int
    rpm: float  # mean crank speed [rev/min]
    firing_hz: float  # mean firing frequency [Hz]
    order: complex  # firing-order complex amplitude, phase arbitrary [N]
    rms: float  # AC RMS of the frame [N]
    measured: complex  # firing order referred to the estimator's crank angle [N]
    estimated: complex  # the estimator's amplitude and phase, frame mean [N]

    @property
    def mid_ns(self) -> int:
        return (self.start_ns + self.end_ns) // 2


class OrderTracker:
    """Cuts a sampled signal into frames and tracks the firing order through each.

    Parameters
    ----------
    rate_hz : float
        Sample rate of the signal [Hz].
    frame_s : float
        Frame length [s].
    speed : callable
        ``speed(t_ns) -> rpm`` for an array of times [ns] (crank speed table).
    order : float
        Tracked engine order (2.0: the 4-cylinder firing order).
    reference : tuple of arrays, optional
        The estimator's crank reference ``(t_ns, angle_rad, speed_rad_s,
        amplitude_n, phase_rad)``, one row per valid estimate in time order;
        the crank angle at ``t`` is extrapolated from the last estimate before
        ``t``, and the firing order measured in that angle is compared with
        the estimate (HarmonicEstimate.msg phase convention).
    """

    def __init__(
        self,
        *,
        rate_hz: float,
        frame_s: float,
        speed: Callable,
        order: float = 2.0,
        reference: tuple | None = None,
    ) -> None:
        self.rate_hz = float(rate_hz)
        self.n = max(16, round(frame_s * rate_hz))
        self.speed = speed
        self.order = float(order)
        self.ref = reference
        self.frames: list[OrderFrame] = []
        self._t0: int | None = None  # time of the first buffered sample [ns]
        self._buf = _Pieces()
        self._next_ns: float | None = None

    def add(self, start_ns: int, samples: np.ndarray) -> list[OrderFrame]:
        """Append a block of samples starting at ``start_ns``; return frames completed.

        A block that does not continue the previous one (a gap, an overlap)
        drops the partial frame and starts a new one.
        """
        samples = np.asarray(samples, dtype=float)
        period = 1e9 / self.rate_hz
        if self._next_ns is None or abs(start_ns - self._next_ns) > 0.5 * period:
            self._buf.clear()
            self._t0 = int(start_ns)
        self._buf.append(samples)
        self._next_ns = start_ns + samples.size * period
        done = []
        while self._buf.size >= self.n:
            x = self._buf.take(self.n, self.n)
            t = self._t0 + np.arange(self.n) * period
            done.append(self._frame(t, x))
            self._t0 = round(self._t0 + self.n * period)
        self.frames.extend(done)
        return done

    def _frame(self, t: np.ndarray, x: np.ndarray) -> OrderFrame:
        rpm = np.asarray(self.speed(t), dtype=float)
        f = self.order * rpm / 60.0
        phase = 2 * np.pi * np.cumsum(f) / self.rate_hz
        measured = estimated = complex(np.nan, np.nan)
        if self.ref is not None and len(self.ref[0]):
            rt, ang, w, amp, ph = self.ref
            idx = np.searchsorted(rt, t, side='right') - 1
            if idx[0] >= 0:
                theta = ang[idx] + w[idx] * (t - rt[idx]) * 1e-9
                measured = order_amplitude(x, self.order * theta)
                sel = slice(idx[0], idx[-1] + 1)
                estimated = complex(
                    np.mean(amp[sel]) * np.exp(1j * np.angle(np.mean(np.exp(1j * ph[sel]))))
                )
        return OrderFrame(
            start_ns=int(t[0]),
            end_ns=round(t[-1] + 1e9 / self.rate_hz),
            rpm=float(rpm.mean()),
            firing_hz=float(f.mean()),
            order=order_amplitude(x, phase),
            rms=ac_rms(x),
            measured=measured,
            estimated=estimated,
        )
