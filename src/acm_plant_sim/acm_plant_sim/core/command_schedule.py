"""The amplifier's command memory: the coil command windows it has, newest wins from its start.

Each ``acm_msgs/CoilCommand`` is one window of current (or flux-linkage)
samples at the command rate, with the voltage feed-forward. The schedule
keeps the recent windows, refuses ones beyond the horizon, clamps samples
beyond I_max (or the largest flux) and, per integration step, looks up the
reference the amplifier follows (:meth:`CommandSchedule.sample`); where
no window covers a step, the step is marked invalid and the fail-safe of
:mod:`acm_plant_sim.core.mount_plant` takes over.

The lookup of one window runs as a compiled kernel (:func:`apply_window`, one of the
simulators' kernels); :meth:`CommandSchedule.sample_reference` is the same in numpy,
for the test that they agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_plant_sim.core.kernels import entry

__all__ = ['CommandSchedule', 'apply_window']

_EMPTY = np.zeros(0)


@entry()
def apply_window(
    t_ns, start_ns, rate_hz, enable, wi1, wi2, wv1, wv2, wl1, wl2, has_flux, lam, lo, hi, gap0, out
):
    """Overwrite the references ``out`` from the window's start on, as sample_reference.

    ``out`` is (i1, i2, v1, v2, valid, flux, l1, l2, dl1, dl2, gp1, gp2) as float rows
    (valid and flux 0 or 1) of ``len(t_ns)``; ``wl1``, ``wl2`` the window's flux
    references (used with ``has_flux``); ``lam`` the flux constant [H m], ``lo``, ``hi``
    the planned gap's range and ``gap0`` the nominal gap [m].
    """
    m = len(wi1)
    scale = rate_hz / 1e9
    for s in range(len(t_ns)):
        if t_ns[s] < start_ns:
            continue
        pos = (t_ns[s] - start_ns) * scale
        j = np.int64(np.floor(pos + 1e-9))
        for r in range(10):
            out[r, s] = 0.0
        out[10, s] = gap0
        out[11, s] = gap0
        if not enable:
            if j < m:
                out[4, s] = 1.0  # a disabled command is a valid command for zero current
            continue
        if j < 0 or j >= m:
            continue
        out[0, s] = wi1[j]
        out[1, s] = wi2[j]
        out[2, s] = wv1[j]
        out[3, s] = wv2[j]
        out[4, s] = 1.0
        if has_flux:
            out[5, s] = 1.0
            nxt = min(j + 1, m - 1)
            frac = min(max(pos - j, 0.0), 1.0)
            for c in range(2):
                ref = wl1 if c == 0 else wl2
                cur = wi1 if c == 0 else wi2
                step = ref[nxt] - ref[j]
                out[6 + c, s] = ref[j] + frac * step
                out[8 + c, s] = step * rate_hz
                if ref[j] > 1e-6:
                    planned = lam * cur[j] / max(ref[j], 1e-12)
                    out[10 + c, s] = min(max(planned, lo), hi)


@dataclass
class _Window:
    start_ns: int
    rate_hz: float
    i1: np.ndarray
    i2: np.ndarray
    v1: np.ndarray
    v2: np.ndarray
    enable: bool
    flux1: np.ndarray | None = None  # flux-linkage references [Wb]; None: a current window
    flux2: np.ndarray | None = None


class CommandSchedule:
    """The amplifier's command memory: overlapping windows, newest wins from its start.

    Parameters
    ----------
    rate_hz : float
        The only command sample rate accepted [Hz].
    max_current_a : float
        I_max [A]; larger samples are clamped and counted.
    max_flux_wb : float, optional
        Largest flux-linkage reference [Wb] (default: unbounded); larger
        samples are clamped and counted.
    horizon_s : float, optional
        Longest window accepted [s]: a longer one is refused before its
        samples are copied (a command may not hold the coils beyond a short
        horizon; the fail-safe takes over when the newest window runs out).
    max_windows : int, optional
        Windows kept at most; the oldest are dropped beyond it.
    """

    def __init__(
        self,
        *,
        rate_hz: float,
        max_current_a: float,
        max_flux_wb: float = math.inf,
        flux_constant_h_m: float = 1.0,
        gap_range_m: tuple[float, float] = (1e-9, math.inf),
        nominal_gap_m: float = 1.0,
        horizon_s: float = math.inf,
        max_windows: int = 64,
    ) -> None:
        self.max_samples = math.inf if math.isinf(horizon_s) else round(horizon_s * rate_hz)
        self.max_windows = int(max_windows)
        self.flux_constant_h_m = flux_constant_h_m
        self.gap_range_m = gap_range_m
        self.nominal_gap_m = nominal_gap_m
        self.rate_hz = rate_hz
        self.max_current_a = max_current_a
        self.max_flux_wb = max_flux_wb
        self._windows: list[_Window] = []
        self.accepted = 0
        self.rejected = 0
        self.clamped_samples = 0
        self.last_reject_reason = ''

    def offer(
        self,
        *,
        start_ns: int,
        rate_hz: float,
        current_1_a,
        current_2_a,
        voltage_ff_1_v,
        voltage_ff_2_v,
        enable: bool,
        flux_1_wb=(),
        flux_2_wb=(),
    ) -> bool:
        """Validate and store a command window; return whether it was accepted.

        A window with flux-linkage arrays (as long as the current arrays, which
        then carry the planned currents for information) is a flux window.
        """
        lengths = [
            len(a)
            for a in (
                current_1_a,
                current_2_a,
                voltage_ff_1_v,
                voltage_ff_2_v,
                flux_1_wb,
                flux_2_wb,
            )
        ]
        if max(lengths) > self.max_samples:
            self.rejected += 1
            self.last_reject_reason = (
                f'window of {max(lengths)} samples is longer than the '
                f'{self.max_samples} of the command horizon'
            )
            return False
        i1 = np.asarray(current_1_a, dtype=float)
        i2 = np.asarray(current_2_a, dtype=float)
        v1 = np.asarray(voltage_ff_1_v, dtype=float)
        v2 = np.asarray(voltage_ff_2_v, dtype=float)
        l1 = np.asarray(flux_1_wb, dtype=float)
        l2 = np.asarray(flux_2_wb, dtype=float)
        reason = ''
        if not math.isfinite(rate_hz) or abs(rate_hz - self.rate_hz) > 1e-6 * self.rate_hz:
            reason = f'sample rate {rate_hz!r} Hz, expected {self.rate_hz:g} Hz'
        elif len(i1) == 0 or len(i1) != len(i2):
            reason = f'current arrays of lengths {len(i1)} and {len(i2)}'
        elif len(v1) not in (0, len(i1)) or len(v2) not in (0, len(i1)):
            reason = f'voltage feed-forward lengths {len(v1)}, {len(v2)} for {len(i1)} samples'
        elif len(l1) != len(l2) or len(l1) not in (0, len(i1)):
            reason = f'flux lengths {len(l1)}, {len(l2)} for {len(i1)} samples'
        elif not (
            np.all(np.isfinite(i1))
            and np.all(np.isfinite(i2))
            and np.all(np.isfinite(v1))
            and np.all(np.isfinite(v2))
            and np.all(np.isfinite(l1))
            and np.all(np.isfinite(l2))
        ):
            reason = 'NaN or infinite samples'
        if reason:
            self.rejected += 1
            self.last_reject_reason = reason
            return False
        over = (i1 > self.max_current_a) | (i1 < 0) | (i2 > self.max_current_a) | (i2 < 0)
        self.clamped_samples += int(np.count_nonzero(over))
        i1 = np.clip(i1, 0.0, self.max_current_a)
        i2 = np.clip(i2, 0.0, self.max_current_a)
        if len(v1) == 0:
            v1 = np.zeros_like(i1)
        if len(v2) == 0:
            v2 = np.zeros_like(i1)
        fl1 = fl2 = None
        if len(l1):
            over = (l1 > self.max_flux_wb) | (l1 < 0) | (l2 > self.max_flux_wb) | (l2 < 0)
            self.clamped_samples += int(np.count_nonzero(over))
            fl1 = np.clip(l1, 0.0, self.max_flux_wb)
            fl2 = np.clip(l2, 0.0, self.max_flux_wb)
        self._windows.append(
            _Window(int(start_ns), rate_hz, i1, i2, v1, v2, bool(enable), fl1, fl2)
        )
        del self._windows[: -self.max_windows]
        self.accepted += 1
        return True

    def _first(self, t_ns: np.ndarray) -> int:
        """Index of the newest window that starts by ``t_ns[0]`` (those before leave nothing)."""
        if len(t_ns):
            t0 = int(t_ns[0])
            for k in range(len(self._windows) - 1, -1, -1):
                if self._windows[k].start_ns <= t0:
                    return k
        return 0

    def sample(self, t_ns: np.ndarray) -> tuple[np.ndarray, ...]:
        """References at ``t_ns``: (i1, i2, vff1, vff2, valid, flux, l1, l2, dl1, dl2, gp1, gp2).

        ``flux`` marks the steps of flux windows, whose references ``l1, l2``
        [Wb] are interpolated linearly between the command samples, with their
        slopes ``dl1, dl2`` [Wb/s] (0 past the last sample), and the gaps the
        window plans, ``gp = Lambda i_plan / lambda_ref`` [m] (the nominal gap
        outside flux windows). Oldest window first, each newer one overwrites
        from its start on, even where it ends sooner (:func:`apply_window`).
        """
        t = np.ascontiguousarray(t_ns, dtype=np.int64)  # [ns], integers
        out = np.zeros((12, len(t)))
        out[10:] = self.nominal_gap_m
        lo, hi = (float(g) for g in self.gap_range_m)
        lam, gap0 = float(self.flux_constant_h_m), float(self.nominal_gap_m)
        for w in self._windows[self._first(t) :]:
            flux = w.flux1 is not None and w.flux2 is not None
            apply_window(
                t, int(w.start_ns), float(w.rate_hz), bool(w.enable), w.i1, w.i2, w.v1, w.v2,
                w.flux1 if flux else _EMPTY, w.flux2 if flux else _EMPTY, flux,
                lam, lo, hi, gap0, out,
            )  # fmt: skip
        valid, flux = out[4] > 0.5, out[5] > 0.5
        return (*out[:4], valid, flux, *out[6:])

    def sample_reference(self, t_ns: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`sample` in numpy (the kernel's reference).

        ``flux`` marks the steps of flux windows, whose references ``l1, l2``
        [Wb] are interpolated linearly between the command samples, with their
        slopes ``dl1, dl2`` [Wb/s] (0 past the last sample), and the gaps the
        window plans, ``gp = Lambda i_plan / lambda_ref`` [m] (the nominal gap
        outside flux windows).
        """
        n = len(t_ns)
        # A newer window replaces the older ones from its start on: those before the
        # newest window that starts by the first instant leave nothing here.
        first = self._first(t_ns)
        i1 = np.zeros(n)
        i2 = np.zeros(n)
        v1 = np.zeros(n)
        v2 = np.zeros(n)
        valid = np.zeros(n, dtype=np.bool_)
        flux = np.zeros(n, dtype=np.bool_)
        fl = [np.zeros(n), np.zeros(n)]
        fd = [np.zeros(n), np.zeros(n)]
        gp = [np.full(n, self.nominal_gap_m), np.full(n, self.nominal_gap_m)]
        for w in self._windows[first:]:  # oldest first; newer ones overwrite from their start
            pos = (t_ns - w.start_ns) * (w.rate_hz / 1e9)
            idx = np.floor(pos + 1e-9).astype(np.int64)
            inside = (idx >= 0) & (idx < len(w.i1))
            from_start = t_ns >= w.start_ns
            # A newer window replaces older ones from its start on, even where it ends sooner.
            valid[from_start] = False
            flux[from_start] = False
            i1[from_start] = 0.0
            i2[from_start] = 0.0
            v1[from_start] = 0.0
            v2[from_start] = 0.0
            for ref in (*fl, *fd):
                ref[from_start] = 0.0
            for gap in gp:
                gap[from_start] = self.nominal_gap_m
            if not w.enable:
                inside[:] = False
                # A disabled command is a valid command for zero current.
                valid[from_start & (idx < len(w.i1))] = True
                continue
            j = idx[inside]
            i1[inside] = w.i1[j]
            i2[inside] = w.i2[j]
            v1[inside] = w.v1[j]
            v2[inside] = w.v2[j]
            valid[inside] = True
            if w.flux1 is not None and w.flux2 is not None:
                flux[inside] = True
                nxt = np.minimum(j + 1, len(w.i1) - 1)
                frac = np.clip(pos[inside] - j, 0.0, 1.0)
                lo, hi = self.gap_range_m
                for ref, cur, out, slope, gap in (
                    (w.flux1, w.i1, fl[0], fd[0], gp[0]),
                    (w.flux2, w.i2, fl[1], fd[1], gp[1]),
                ):
                    step = ref[nxt] - ref[j]
                    out[inside] = ref[j] + frac * step
                    slope[inside] = step * w.rate_hz
                    planned = self.flux_constant_h_m * cur[j] / np.maximum(ref[j], 1e-12)
                    gap[inside] = np.where(
                        ref[j] > 1e-6, np.clip(planned, lo, hi), self.nominal_gap_m
                    )
        return i1, i2, v1, v2, valid, flux, fl[0], fl[1], fd[0], fd[1], gp[0], gp[1]

    def disabled(self, t_ns: np.ndarray) -> np.ndarray:
        """Where a disabled command holds the coils at ``t_ns`` (bool): the steps that
        :meth:`sample` marks valid for zero current because the newest window there is
        disabled (a real amplifier gets the enable bit; its firmware idles the bridge)."""
        t_ns = np.asarray(t_ns)
        out = np.zeros(len(t_ns), dtype=np.bool_)
        for w in self._windows[self._first(t_ns) :]:
            from_start = t_ns >= w.start_ns
            out[from_start] = False
            if not w.enable:
                idx = np.floor((t_ns - w.start_ns) * (w.rate_hz / 1e9) + 1e-9)
                out[from_start & (idx < len(w.i1))] = True
        return out

    def clear(self) -> None:
        """Drop every window: from now on the fail-safe (zero current) until a new one."""
        self._windows = []

    def forget_before(self, t_ns: int) -> None:
        """Drop windows that ended before ``t_ns`` (and are superseded)."""
        keep = []
        for w in self._windows:
            end = w.start_ns + len(w.i1) * 1e9 / w.rate_hz
            if end > t_ns:
                keep.append(w)
        self._windows = keep
