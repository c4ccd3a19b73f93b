"""Filtered-x LMS full-sensor peer: adapts the actuator force on the measured chassis force.

The comparison the paper argues against: a "full loaded" ACM with a load cell
under the mount. Per engine order k a narrowband filtered-x LMS adapts one
complex weight ``W_k`` (the actuator force phasor) on the reference built
from the crank angle::

    f_c(t) = sum_k Re(W_k e^{j k theta(t)})                 (cos k theta, sin k theta reference)
    e(t)   = F_y(t)                                          measured chassis force
    E_k    = demodulated e over an error block               (least squares on cos, sin)
    W_k   <- (1 - leakage) W_k - mu conj(S_k) E_k / |S_k|^2  normalised step

with the secondary path ``S_k = T_yc(j k w)`` of :func:`acm_model.mount.frequency_response`
evaluated at the current crank speed (speed-scheduled). With ``mu = 1`` and an
exact ``S_k`` one update cancels a steady tone; smaller steps trade speed for
robustness to the loop delay (one to two blocks) and to secondary-path error
(the loop is stable while ``Re(S_k / S_hat_k) > 0`` and the step is small).

The force command goes through the same limits, current shaping and coil
pre-compensation as the feed-forward :class:`~acm_controller.core.controller.Controller`
(the runner motion is predicted as if the weights cancelled the disturbance,
``F_k = -S_k W_k``, see :func:`~acm_controller.core.force.phasors_from_actuator_force`).

The error is demodulated only over blocks during which the output ran at full
gain (no ramp, no watchdog fade), so a disabled controller does not wind up;
when the limits scale the force down, the weights are scaled with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core.controller import (
    CommandCore,
    CommandWindow,
    ControllerSettings,
    zero_command,
)
from acm_controller.core.errors import InputError
from acm_controller.core.force import (
    CrankReference,
    common_period_s,
    phasors_from_actuator_force,
)
from acm_model.errors import ParameterError
from acm_model.mount import frequency_response
from acm_model.params import ActuatorParams, MountParams
from acm_model.settings import setting

__all__ = ['FxlmsController', 'FxlmsSettings', 'demodulate']


@dataclass(frozen=True)
class FxlmsSettings(ControllerSettings):
    """Settings of the FxLMS peer: the controller's plus the adaptation (fxlms_controller.yaml)."""

    step_size: float = setting(
        0.2,
        unit='1',
        low=0.0,
        low_exclusive=True,
        high=1.0,
        description=(
            'normalised LMS step per update (1 = cancel a steady tone in one update with an '
            'exact secondary path)'
        ),
    )
    leakage: float = setting(
        1e-4,
        unit='1',
        low=0.0,
        high=0.1,
        description=(
            'weight leakage per update (forgets weights that the error no longer supports)'
        ),
    )
    max_force_n: float = setting(
        200.0,
        unit='N',
        low=0.0,
        low_exclusive=True,
        high=1e4,
        description='bound on the magnitude of each weight',
    )
    demod_cycles: float = setting(
        0.5,
        unit='1',
        low=0.25,
        high=20.0,
        description=('shortest error record per update, in periods of the lowest cancelled order'),
    )
    min_speed_rad_s: float = setting(
        20.0,
        unit='rad/s',
        low=0.0,
        low_exclusive=True,
        high=2000.0,
        description=('crank speed below which the crank reference counts as invalid'),
    )

    def validate(self) -> None:
        """Cross-field rules; raises :class:`~acm_model.errors.ParameterError`."""
        super().validate()
        if self.leakage >= self.step_size:
            raise ParameterError(
                f'leakage ({self.leakage!r}) must be smaller than step_size ({self.step_size!r})'
            )


def demodulate(orders: np.ndarray, theta_rad: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Per-order phasors ``E_k`` with ``e ~ c + sum_k Re(E_k e^{j k theta})`` (least squares).

    Parameters
    ----------
    orders : array_like
        Engine orders [1].
    theta_rad : array_like
        Crank angle at the samples [rad].
    samples : array_like
        The signal [N].

    Returns
    -------
    numpy.ndarray of complex
        ``E_k`` [N]. A constant offset is fitted and dropped; unlike a plain
        ``2 mean(e e^{-j k theta})`` this is unbiased over a fraction of a period.
    """
    k = np.asarray(orders, dtype=float)
    th = np.asarray(theta_rad, dtype=float)
    cols = [np.ones_like(th)]
    for o in k:
        cols += [np.cos(o * th), np.sin(o * th)]
    a = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(a, np.asarray(samples, dtype=float), rcond=None)
    return coef[1::2] - 1j * coef[2::2]


class FxlmsController(CommandCore[FxlmsSettings]):
    """Streaming narrowband FxLMS controller with the same output path as :class:`Controller`.

    Parameters
    ----------
    settings : FxlmsSettings, optional
        Settings; defaults if omitted.
    mount_params, actuator_params : MountParams, ActuatorParams, optional
        Model parameters (the mount gives the secondary-path estimate); by
        default loaded from the settings' files.

    Notes
    -----
    Call :meth:`on_crank` with the decoded crank state (``/engine/crank_state``),
    :meth:`on_error_block` with each load-cell block (``/lab/transmitted_force``),
    and :meth:`command` once per block for the next window.
    """

    def __init__(
        self,
        settings: FxlmsSettings | None = None,
        mount_params: MountParams | None = None,
        actuator_params: ActuatorParams | None = None,
    ) -> None:
        super().__init__(
            settings if settings is not None else FxlmsSettings(), mount_params, actuator_params
        )
        s = self._settings
        self.orders = np.asarray([float(k) for k in s.orders])
        self.weights = np.zeros(self.orders.size, dtype=complex)
        self.updates = 0
        self.last_error = np.zeros(self.orders.size, dtype=complex)
        self._buf_t: list[np.ndarray] = []
        self._buf_e: list[np.ndarray] = []

    def reset(self) -> None:
        """Forget the weights and the buffered error."""
        self.weights = np.zeros(self.orders.size, dtype=complex)
        self._buf_t, self._buf_e = [], []

    def apply_settings(self, settings: FxlmsSettings, *, now_ns: int) -> None:
        """Switch to new settings at ``now_ns`` (as :meth:`Controller.apply_settings`).

        Weights of orders kept are kept; new orders start from zero.
        """
        super().apply_settings(settings, now_ns=now_ns)

    def _settings_applied(self, old: FxlmsSettings) -> None:
        orders = np.asarray([float(k) for k in self._settings.orders])
        kept = {float(k): w for k, w in zip(self.orders, self.weights, strict=True)}
        self.weights = np.array([kept.get(float(k), 0j) for k in orders], dtype=complex)
        self.last_error = np.zeros(orders.size, dtype=complex)
        self.orders = orders
        self._buf_t, self._buf_e = [], []

    def secondary_path(self, speed_rad_s: float) -> np.ndarray:
        """``S_k = T_yc(j k w)`` of the model at a crank speed [1]."""
        freq = self.orders * float(speed_rad_s) / (2.0 * math.pi)
        return frequency_response(self.mount, freq).tyc

    def on_crank(self, t_ns: int, theta_rad: float, speed_rad_s: float) -> None:
        """Take the crank angle [rad] and speed [rad/s] at ``t_ns`` (the reference signal)."""
        ok = (
            math.isfinite(theta_rad)
            and math.isfinite(speed_rad_s)
            and speed_rad_s >= self._settings.min_speed_rad_s
        )
        self.supervisor.on_estimate(
            int(t_ns), valid=ok, status='OK' if ok else f'crank speed {speed_rad_s!r} rad/s'
        )
        if ok:
            self._crank = CrankReference(int(t_ns), float(theta_rad), float(speed_rad_s))

    def on_error_block(self, start_ns: int, rate_hz: float, samples: np.ndarray) -> bool:
        """Take one block of the measured chassis force F_y [N]; adapt when enough is buffered.

        Parameters
        ----------
        start_ns : int
            Time of the first sample [ns].
        rate_hz : float
            Sample rate [Hz].
        samples : array_like
            Chassis force samples [N]; a block with NaN is skipped.

        Returns
        -------
        bool
            True when the weights were updated.
        """
        e = np.asarray(samples, dtype=float).ravel()
        if not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise InputError(f'error sample rate must be > 0 Hz, got {rate_hz!r}')
        if e.size == 0 or not np.all(np.isfinite(e)) or self._crank is None:
            return False
        t = int(start_ns) + np.round(np.arange(e.size) * (1e9 / rate_hz)).astype(np.int64)
        if float(np.min(self.supervisor.gain(t))) < 0.999:
            self._buf_t, self._buf_e = [], []  # output not fully on: nothing to learn from
            return False
        self._buf_t.append(t)
        self._buf_e.append(e)
        span_s = (int(t[-1]) - int(self._buf_t[0][0])) * 1e-9
        need = self._settings.demod_cycles * common_period_s(self.orders, self._crank.speed_rad_s)
        if span_s < need:
            return False
        times = np.concatenate(self._buf_t)
        err = np.concatenate(self._buf_e)
        self._buf_t, self._buf_e = [], []
        crank = self._crank
        theta = crank.angle_rad + crank.speed_rad_s * (times - crank.stamp_ns) * 1e-9
        big_e = demodulate(self.orders, theta, err)
        s_hat = self.secondary_path(crank.speed_rad_s)
        s = self._settings
        if self._design is not None and self._design.force_scale < 1.0:
            self.weights = self.weights * self._design.force_scale  # anti-windup
        step = s.step_size * np.conj(s_hat) * big_e / (np.abs(s_hat) ** 2 + 1e-12)
        w = (1.0 - s.leakage) * self.weights - step
        mag = np.abs(w)
        over = mag > s.max_force_n
        w[over] *= s.max_force_n / mag[over]
        self.weights = w
        self.last_error = big_e
        self.updates += 1
        return True

    def command(self, window_start_ns: int, *, now_ns: int) -> CommandWindow:
        """Coil commands for the window starting at ``window_start_ns`` (as the Controller's)."""
        s = self._settings
        n, rate = s.n_samples, s.sample_rate_hz
        start = int(window_start_ns)
        times = start + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64)
        gain = self.supervisor.gain(times)
        status = self.supervisor.status(int(now_ns))
        if self._crank is None or not np.any(gain > 0.0):
            reason = status.reason if self._crank is not None else 'no crank reference yet'
            self._last = zero_command(
                start,
                n_samples=n,
                sample_rate_hz=rate,
                mode='fxlms',
                voltages=s.precompensation,
                reason=reason,
            )
            return self._noted(self._last)
        ph = phasors_from_actuator_force(
            self.mount,
            orders=self.orders,
            actuator_n=self.weights,
            speed_rad_s=self._crank.speed_rad_s,
        )
        self._last = self._plan_window(
            ph, start=start, n=n, rate=rate, gain=gain, mode='fxlms', reason=status.reason
        )
        return self._noted(self._last)
