"""Output supervisor: enable, ramps in and out, and the estimate watchdog (no ROS, no clock).

The supervisor turns events (enable/disable, valid or invalid estimates) into
a gain ``g(t)`` in [0, 1] that multiplies the actuator force of every command
sample. It is driven only by the times it is given (integer nanoseconds of
the node's clock, sim time or wall time alike); it never reads a clock.

Gain
----
``g(t) = min(r(t), e(t))`` where

* ``r(t)`` is a ramp, re-anchored at every event at the gain the output had
  then, and running towards 1 (enabled and the estimate valid) or 0 at
  ``1 / ramp_s`` per second; an invalid estimate ramps out at the faster
  ``1 / fault_ramp_s``;
* ``e(t) = clip((t_v + watchdog_s - t) / fault_ramp_s, 0, 1)`` is the watchdog
  envelope of the last valid estimate's stamp ``t_v``: every window a
  controller computes already fades to zero by ``t_v + watchdog_s``. If no
  newer valid estimate arrives, the output is zero from that time on even
  when the controller stops sending (one late estimate costs a partial fade
  at the tail of a window, not a jump).

After the watchdog has run out the ramp restarts from zero, so a recovered
estimate ramps the force in again over ``ramp_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core.errors import InputError

__all__ = ['Supervisor', 'SupervisorStatus']


@dataclass(frozen=True)
class SupervisorStatus:
    """What the supervisor says at one time.

    Attributes
    ----------
    gain : float
        Output gain at that time [1].
    active : bool
        True when the gain is above zero (the output may be non-zero).
    tripped : bool
        True when the watchdog has run out (no valid estimate for ``watchdog_s``).
    reason : str
        Why the output is what it is: ``'ok'``, ``'ramping in'``,
        ``'disabled by parameter'``, ``'no valid estimate for 52 ms'``,
        ``'estimate invalid: SYNCING'``, ``'no valid estimate yet'``.
    """

    gain: float
    active: bool
    tripped: bool
    reason: str


def _check_time(name: str, value: float, *, positive: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
        bound = '> 0' if positive else '>= 0'
        raise InputError(f'{name} must be finite and {bound} s, got {value!r}')
    return v


class Supervisor:
    """Enable, ramp and watchdog logic behind every command window.

    Parameters
    ----------
    enabled : bool
        Initial enable (the ``enable`` setting).
    ramp_s : float
        Ramp-in and ramp-out time from 0 to full force and back [s], >= 0.
    watchdog_s : float
        Longest time without a valid estimate before the output is zero [s], > 0.
    fault_ramp_s : float
        Fade time of the watchdog and of an invalid estimate [s], in [0, watchdog_s].

    Examples
    --------
    >>> sup = Supervisor(ramp_s=0.2, watchdog_s=0.05, fault_ramp_s=0.02)
    >>> sup.on_estimate(0, valid=True)
    >>> float(sup.gain([10_000_000])[0])   # 10 ms into the 0.2 s ramp
    0.05
    >>> float(sup.gain([60_000_000])[0])   # the watchdog has run out at 50 ms
    0.0
    """

    def __init__(
        self,
        *,
        enabled: bool = True,
        ramp_s: float = 0.2,
        watchdog_s: float = 0.05,
        fault_ramp_s: float = 0.02,
    ) -> None:
        self._enabled = bool(enabled)
        self._disable_reason = 'disabled by parameter'
        self._last_valid_ns: int | None = None
        self._last_stamp_ns: int | None = None
        self._estimate_ok = False
        self._status_text = ''
        self._t0_ns = 0
        self._g0 = 0.0
        self._target = 0.0
        self._rate = 0.0
        self.reconfigure(ramp_s=ramp_s, watchdog_s=watchdog_s, fault_ramp_s=fault_ramp_s)

    def reconfigure(self, *, ramp_s: float, watchdog_s: float, fault_ramp_s: float) -> None:
        """Change the ramp and watchdog times (takes effect at the next event)."""
        ramp = _check_time('ramp time', ramp_s)
        watchdog = _check_time('watchdog time', watchdog_s, positive=True)
        fade = _check_time('watchdog fade time', fault_ramp_s)
        if fade > watchdog:
            raise InputError(
                f'watchdog fade time ({fault_ramp_s!r} s) must not exceed the watchdog '
                f'time ({watchdog_s!r} s)'
            )
        self.ramp_s, self.watchdog_s, self.fault_ramp_s = ramp, watchdog, fade

    # -- the gain ---------------------------------------------------------------------------

    def _ramp(self, times_ns: np.ndarray) -> np.ndarray:
        dt = np.maximum((times_ns - self._t0_ns) * 1e-9, 0.0)
        if self._target >= self._g0:
            return np.minimum(self._target, self._g0 + self._rate * dt)
        return np.maximum(self._target, self._g0 - self._rate * dt)

    def _envelope(self, times_ns: np.ndarray) -> np.ndarray:
        if self._last_valid_ns is None:
            return np.zeros(times_ns.shape)
        deadline = self._last_valid_ns + round(self.watchdog_s * 1e9)
        left = (deadline - times_ns) * 1e-9
        if self.fault_ramp_s <= 0.0:
            return (left > 0.0).astype(float)
        return np.clip(left / self.fault_ramp_s, 0.0, 1.0)

    def gain(self, times_ns: np.ndarray | list[int]) -> np.ndarray:
        """Output gain in [0, 1] at the given times [ns], from the events seen so far.

        Parameters
        ----------
        times_ns : array_like of int
            Sample times [ns].

        Returns
        -------
        numpy.ndarray
            Gain per time [1]; zero from ``t_v + watchdog_s`` on, whatever comes later.
        """
        t = np.asarray(times_ns, dtype=np.int64)
        return np.minimum(self._ramp(t), self._envelope(t))

    def _gain_at(self, t_ns: int) -> float:
        return float(self.gain(np.array([t_ns]))[0])

    def _anchor(self, t_ns: int, target: float, ramp_s: float) -> None:
        self._g0 = self._gain_at(t_ns)
        self._t0_ns = int(t_ns)
        self._target = target
        self._rate = 1.0 / max(ramp_s, 1e-9)

    def _running_target(self) -> float:
        return 1.0 if self._enabled and self._estimate_ok else 0.0

    # -- events -----------------------------------------------------------------------------

    def set_enabled(self, enabled: bool, *, now_ns: int, reason: str = '') -> None:
        """Enable or disable the output at ``now_ns``; it ramps over ``ramp_s``.

        Parameters
        ----------
        enabled : bool
            New state.
        now_ns : int
            Time of the change [ns].
        reason : str, optional
            Shown while disabled; default ``'disabled by parameter'``.
        """
        self._enabled = bool(enabled)
        if not enabled:
            self._disable_reason = reason or 'disabled by parameter'
        self._anchor(now_ns, self._running_target(), self.ramp_s)

    def on_estimate(self, stamp_ns: int, *, valid: bool, status: str = 'OK') -> None:
        """Register an estimate stamped ``stamp_ns``; older stamps than the last are ignored.

        Parameters
        ----------
        stamp_ns : int
            The estimate's stamp [ns].
        valid : bool
            Whether the estimate may be used.
        status : str
            Status name of an invalid estimate, for the reason text.
        """
        stamp = int(stamp_ns)
        if self._last_stamp_ns is not None and stamp < self._last_stamp_ns:
            return
        self._last_stamp_ns = stamp
        self._status_text = str(status)
        if valid:
            self._estimate_ok = True
            self._anchor(stamp, self._running_target(), self.ramp_s)  # before moving t_v
            self._last_valid_ns = stamp
        else:
            self._estimate_ok = False
            self._anchor(stamp, 0.0, self.fault_ramp_s)

    # -- diagnostics ------------------------------------------------------------------------

    @property
    def enabled(self) -> bool:
        """The enable state (setting or runtime call)."""
        return self._enabled

    @property
    def last_valid_ns(self) -> int | None:
        """Stamp of the last valid estimate [ns], None before the first."""
        return self._last_valid_ns

    def status(self, now_ns: int) -> SupervisorStatus:
        """Gain, watchdog state and reason text at ``now_ns``."""
        g = self._gain_at(now_ns)
        since = None if self._last_valid_ns is None else (int(now_ns) - self._last_valid_ns)
        tripped = since is not None and since >= round(self.watchdog_s * 1e9)
        if not self._enabled:
            reason = self._disable_reason
        elif self._last_valid_ns is None:
            reason = (
                f'estimate invalid: {self._status_text}'
                if self._last_stamp_ns is not None
                else 'no valid estimate yet'
            )
        elif tripped:
            reason = f'no valid estimate for {(since or 0) / 1e6:.0f} ms'
        elif not self._estimate_ok:
            reason = f'estimate invalid: {self._status_text}'
        elif float(self._envelope(np.array([now_ns]))[0]) < 1.0:
            reason = f'estimate late: none for {(since or 0) / 1e6:.0f} ms'
        elif g < 1.0:
            reason = 'ramping in'
        else:
            reason = 'ok'
        return SupervisorStatus(gain=g, active=g > 0.0, tripped=tripped, reason=reason)
