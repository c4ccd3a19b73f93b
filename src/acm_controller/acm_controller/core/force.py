"""Anti-vibration force phasors and their time-domain synthesis (paper Eq. 24, Section 3.2).

The estimator reports, per engine order k, the chassis-force harmonic the
engine sends through the mount,

    F(t) = A_k cos(k theta(t) + phi_k) = Re(F_k e^{j k theta(t)}),   F_k = A_k e^{j phi_k},

with theta the 720-deg cycle crank angle predicted from the estimate's stamp,
``theta(t) = theta_s + w (t - t_s)``. Every phasor of this module is referenced
to ``e^{j k theta(t)}``: at constant speed ``k theta(t) = Omega_k t + const`` with
``Omega_k = k w``, so the mount's transfer functions at ``j Omega_k`` act on these
phasors as on ordinary time phasors, and the phase stays valid however late
the command window starts (the time of flight is the crank-angle prediction).

Actuator force that cancels the chassis harmonic (Eq. 24, base fixed)::

    F_y = F_k + T_yc(j Omega_k) C_k = 0     =>     C_k = -F_k / T_yc(j Omega_k)

with T_yc from :func:`acm_model.mount.frequency_response` (the printed T_yc of
Eq. 11 is misprinted; acm_model's is derived again from Eqs. 1-6).

With an end-of-line record of the unit (:mod:`acm_controller.core.calibration`) the
force is ``C_k`` times the record's ``c(f_k)``: the unit's passive path over the model's
(the estimate is the model's) over its actuator path's (force gain and T_yc) over the
model's. The runner prediction takes the model's compliance for the corrected force, at
the mount's temperature when the controller has a temperature input (``runner_mount``:
in the cold the stiffer runner spring and rubber move less); the engine motion ``X``
stays the model's ``F_k / K_yx``, since the estimate is the model's reading of the crank.

Predicted relative runner displacement (needed by the current shaping, Eqs.
17-18)::

    X_k   = F_k / K_yx(j Omega_k)                       engine-side displacement
    x_r,k = T_xc(j Omega_k) X_k + H_c(j Omega_k) C_k    (Eq. 27 is T_xc, by reciprocity)

where H_c is :func:`acm_model.mount.runner_compliance` (Eq. 14 with the runner
damping R_c and the inertia track; Eq. 15 is its undamped, blocked-track limit).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Protocol

import numpy as np

from acm_controller.core import numeric_kernels
from acm_controller.core.errors import InputError
from acm_model.mount import frequency_response, runner_compliance
from acm_model.params import MountParams

__all__ = [
    'MIN_SAMPLE_RATE_HZ',
    'CrankReference',
    'ForceCorrection',
    'ForcePhasors',
    'ForceWaveform',
    'anti_vibration_phasors',
    'common_period_s',
    'harmonic_sum',
    'phasors_from_actuator_force',
    'synthesize',
]

MIN_SAMPLE_RATE_HZ = 5000.0
"""Lowest command sample rate the controller accepts [Hz] (the paper's dSPACE ran at 5 kHz)."""

CYCLE_RAD = 4.0 * math.pi
"""One 4-stroke cycle of crank angle [rad] (720 deg)."""


class ForceCorrection(Protocol):
    """A per-unit correction of the actuator force (an EOL record,
    :class:`acm_controller.core.calibration.EolCorrection`): the factor on ``C_k``."""

    def at(self, frequency_hz: float) -> complex:
        """The complex factor on the model's actuator force at ``frequency_hz`` [1]."""
        ...


@dataclass(frozen=True)
class CrankReference:
    """Crank angle and speed at one stamp, the reference for every phasor.

    Attributes
    ----------
    stamp_ns : int
        Time the angle refers to [ns].
    angle_rad : float
        720-deg cycle crank angle at the stamp [rad], 0 at cylinder-1 TDC of firing.
    speed_rad_s : float
        Mean crank speed [rad/s], > 0.
    ripple_orders : tuple of float
        Orders of the crank's own speed ripple the prediction follows [1] (empty: none).
    ripple_rad_s : tuple of complex
        The ripple per order, ``w(theta) = w + sum_k |S_k| cos(k theta + arg S_k)`` [rad/s]
        (the estimator's crank-speed harmonics, ``speed_amplitude_rad_s`` and
        ``speed_phase_rad``).
    """

    stamp_ns: int
    angle_rad: float
    speed_rad_s: float
    ripple_orders: tuple = ()
    ripple_rad_s: tuple = ()

    def angle_at(
        self, start_ns: int, n_samples: int, sample_rate_hz: float, *, advance_s: float = 0.0
    ) -> np.ndarray:
        """Predicted crank angle at ``start_ns + i / rate`` [rad].

        ``theta_s + w tau`` (``tau = t - t_s``) plus, with a ripple, the angle it adds:
        ``d theta / dt = w + sum_k |S_k| cos(k theta + arg S_k)`` integrated along the
        mean-speed line, ``sum_k |S_k| / (k w) (sin(k theta_lin + arg S_k) - sin(k
        theta_s + arg S_k))``. At idle the firing order's ripple moves the crank up to
        0.8 deg off the line: a phase modulation of the firing order's command that puts
        about a tenth of the 4th order's force into it at the wrong phase.
        The angle is not wrapped (phasor products only need ``k theta`` mod 2 pi).
        ``advance_s`` evaluates the prediction that much later (delay compensation).
        """
        offset_s = (int(start_ns) - int(self.stamp_ns)) * 1e-9 + advance_s
        t = offset_s + np.arange(int(n_samples)) / float(sample_rate_hz)
        line = self.angle_rad + self.speed_rad_s * t
        if not self.ripple_orders:
            return line
        out = line.copy()
        for k, s in zip(self.ripple_orders, self.ripple_rad_s, strict=True):
            a, p = abs(s), float(np.angle(s))
            at_stamp = math.sin(k * self.angle_rad + p)
            out += a / (k * self.speed_rad_s) * (np.sin(k * line + p) - at_stamp)
        return out


@dataclass(frozen=True)
class ForcePhasors:
    """Per-order phasors of the anti-vibration problem, all referenced to ``e^{j k theta}``.

    Attributes
    ----------
    orders : numpy.ndarray
        Engine orders k [1] (2 = firing order of an inline 4).
    speed_rad_s : float
        Mean crank speed w [rad/s].
    freq_hz : numpy.ndarray
        ``k w / (2 pi)`` [Hz].
    chassis_n : numpy.ndarray of complex
        F_k, chassis-force harmonic to cancel [N].
    actuator_n : numpy.ndarray of complex
        C_k, actuator force on the runner [N].
    engine_m : numpy.ndarray of complex
        X_k, engine-side mount displacement [m].
    runner_m : numpy.ndarray of complex
        Relative runner displacement x_r [m], both contributions.
    runner_from_force_m : numpy.ndarray of complex
        The part ``H_c C_k`` of ``runner_m`` that scales with the actuator force [m].
    sensed_orders : numpy.ndarray
        Orders of the sensed runner correction [1]; 0 is the static offset.
    sensed_runner_m : numpy.ndarray of complex
        Runner motion the coils sensed beyond the model's prediction, per
        sensed order, referenced like the others (order 0: the real part is
        the offset) [m]. Empty until the controller has sensed the runner.
    """

    orders: np.ndarray
    speed_rad_s: float
    freq_hz: np.ndarray
    chassis_n: np.ndarray
    actuator_n: np.ndarray
    engine_m: np.ndarray
    runner_m: np.ndarray
    runner_from_force_m: np.ndarray
    sensed_orders: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sensed_runner_m: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))

    def runner_at(self, angle_rad: np.ndarray, *, design_period_only: bool = False) -> np.ndarray:
        """Predicted runner motion x_r at crank angles [m]: the model's plus the sensed part.

        ``design_period_only`` keeps only the sensed orders that repeat with
        the controlled orders' common period (the static offset among them);
        :meth:`sensed_envelope_m` bounds the others.
        """
        out = harmonic_sum(self.orders, self.runner_m, angle_rad)
        if self.sensed_orders.size:
            keep = (
                self._on_design_period()
                if design_period_only
                else np.ones(self.sensed_orders.size, dtype=bool)
            )
            if np.any(keep):
                out = out + harmonic_sum(
                    self.sensed_orders[keep], self.sensed_runner_m[keep], angle_rad
                )
        return out

    def sensed_envelope_m(self) -> float:
        """Largest motion of the sensed orders off the design period, ``sum |Z_k|`` [m]."""
        if not self.sensed_orders.size:
            return 0.0
        off = ~self._on_design_period()
        return float(np.sum(np.abs(self.sensed_runner_m[off])))

    def _on_design_period(self) -> np.ndarray:
        base = 2.0 * math.pi / (common_period_s(self.orders, self.speed_rad_s) * self.speed_rad_s)
        ratio = self.sensed_orders / base
        return np.abs(ratio - np.round(ratio)) < 1e-6

    def with_sensed_runner(self, orders: np.ndarray, runner_m: np.ndarray) -> ForcePhasors:
        """The same problem with a sensed runner correction (see the attributes)."""
        k = np.asarray(orders, dtype=float)
        z = np.asarray(runner_m, dtype=complex)
        if (
            k.shape != z.shape
            or k.ndim != 1
            or not (np.all(np.isfinite(k)) and np.all(np.isfinite(z)))
        ):
            raise InputError('sensed runner orders and phasors must be finite, of one length')
        return replace(self, sensed_orders=k, sensed_runner_m=z)

    def scaled(self, factor: float) -> ForcePhasors:
        """The same problem with the actuator force (and its runner motion) times ``factor``.

        The engine-side motion is imposed by the engine and does not scale: a
        force limited by the coils leaves part of the harmonic uncancelled.
        """
        fixed = self.runner_m - self.runner_from_force_m
        return ForcePhasors(
            self.orders,
            self.speed_rad_s,
            self.freq_hz,
            self.chassis_n,
            self.actuator_n * factor,
            self.engine_m,
            fixed + self.runner_from_force_m * factor,
            self.runner_from_force_m * factor,
            self.sensed_orders,
            self.sensed_runner_m,
        )


@dataclass(frozen=True)
class ForceWaveform:
    """Time-domain samples of the actuator force request over one command window.

    Attributes
    ----------
    time_ns : numpy.ndarray of int64
        Sample times [ns]; sample i at ``start + i / rate``.
    time_s : numpy.ndarray
        The same times relative to the window start [s].
    crank_angle_rad : numpy.ndarray
        Predicted 720-deg cycle crank angle at the sample times, in [0, 4 pi) [rad].
    force_n : numpy.ndarray
        Actuator force f_c the coils must produce [N] (delay-compensated, see
        :func:`synthesize`).
    runner_m : numpy.ndarray
        Predicted relative runner displacement x_r at the same instants [m].
    runner_from_force_m : numpy.ndarray
        The part of ``runner_m`` proportional to the actuator force [m].
    """

    time_ns: np.ndarray
    time_s: np.ndarray
    crank_angle_rad: np.ndarray
    force_n: np.ndarray
    runner_m: np.ndarray
    runner_from_force_m: np.ndarray


def _as_orders(orders: Sequence[float] | np.ndarray) -> np.ndarray:
    k = np.atleast_1d(np.asarray(orders, dtype=float))
    if k.ndim != 1 or k.size == 0 or not np.all(np.isfinite(k)) or np.any(k <= 0.0):
        raise InputError(f'engine orders must be finite and > 0, got {list(np.ravel(k))!r}')
    return k


def _check_speed(speed_rad_s: float) -> float:
    w = float(speed_rad_s)
    if not math.isfinite(w) or w <= 0.0:
        raise InputError(f'crank speed must be finite and > 0 rad/s, got {speed_rad_s!r}')
    return w


def _assemble(
    mount: MountParams,
    orders: np.ndarray,
    speed: float,
    chassis: np.ndarray | None,
    actuator: np.ndarray | None,
    correction: ForceCorrection | None = None,
    runner_mount: MountParams | None = None,
) -> ForcePhasors:
    freq = orders * speed / (2.0 * math.pi)
    resp = frequency_response(mount, freq)
    tyc = resp.tyc
    if not np.all(np.isfinite(tyc)) or np.any(tyc == 0.0):
        raise InputError(f'T_yc vanishes at {freq.tolist()!r} Hz: no actuator force can cancel')
    if actuator is None:
        if chassis is None:
            raise InputError('a chassis or an actuator force is needed')
        actuator = -chassis / tyc
        if correction is not None:  # the unit's EOL correction (module notes)
            gain = np.array([complex(correction.at(float(f))) for f in freq])
            if not np.all(np.isfinite(gain)) or np.any(gain == 0.0):
                raise InputError(f'the force correction is unusable at {freq.tolist()!r} Hz')
            actuator = actuator * gain
    elif chassis is None:
        chassis = -tyc * actuator
    engine = chassis / resp.kyx
    if runner_mount is None or runner_mount == mount:
        runner_mount, txc = mount, resp.txc
    else:
        txc = frequency_response(runner_mount, freq).txc
    from_force = runner_compliance(runner_mount, freq) * actuator
    runner = txc * engine + from_force
    return ForcePhasors(orders, speed, freq, chassis, actuator, engine, runner, from_force)


def anti_vibration_phasors(
    mount: MountParams,
    *,
    orders: Sequence[float],
    amplitude_n: Sequence[float],
    phase_rad: Sequence[float],
    speed_rad_s: float,
    correction: ForceCorrection | None = None,
    runner_mount: MountParams | None = None,
) -> ForcePhasors:
    """Actuator force that cancels the estimated chassis-force harmonics, Eq. 24.

    Parameters
    ----------
    mount : MountParams
        Mount parameters (Table 2).
    orders : sequence of float
        Engine orders k [1], > 0.
    amplitude_n, phase_rad : sequence of float
        Chassis-force harmonic ``A_k cos(k theta + phi_k)`` per order [N], [rad].
    speed_rad_s : float
        Mean crank speed w [rad/s], > 0.
    correction : ForceCorrection, optional
        The unit's correction (its EOL record): ``C_k`` times ``correction.at(f_k)``.
    runner_mount : MountParams, optional
        The mount the runner prediction takes (``T_xc`` and ``H_c``; default ``mount``):
        the controller gives its model at the mount's temperature input. The force
        (``T_yc``, ``K_yx``) stays with ``mount``, whose errors the correction carries.

    Returns
    -------
    ForcePhasors
        ``C_k = -F_k / T_yc(j k w)`` (times the correction) and the predicted engine and
        runner motion.

    Notes
    -----
    With the base fixed, ``F_y = K_yx X + T_yc f_c`` (Eq. 9), and the engine's
    own contribution ``K_yx X`` is the estimated harmonic, so ``X = F / K_yx``.
    """
    k = _as_orders(orders)
    amp = np.asarray(amplitude_n, dtype=float).ravel()
    phi = np.asarray(phase_rad, dtype=float).ravel()
    if amp.shape != k.shape or phi.shape != k.shape:
        raise InputError(
            f'one amplitude and one phase per order: {k.size} orders, '
            f'{amp.size} amplitudes, {phi.size} phases'
        )
    if not (np.all(np.isfinite(amp)) and np.all(np.isfinite(phi))) or np.any(amp < 0.0):
        raise InputError(
            f'amplitudes must be finite and >= 0 N and phases finite, got '
            f'{amp.tolist()!r}, {phi.tolist()!r}'
        )
    return _assemble(
        mount, k, _check_speed(speed_rad_s), amp * np.exp(1j * phi), None, correction, runner_mount
    )


def phasors_from_actuator_force(
    mount: MountParams,
    *,
    orders: Sequence[float] | np.ndarray,
    actuator_n: Sequence[complex] | np.ndarray,
    speed_rad_s: float,
) -> ForcePhasors:
    """The anti-vibration problem for a given actuator force (the FxLMS weights, a bench test).

    The chassis harmonic is taken as the one this force cancels,
    ``F_k = -T_yc C_k``, so the predicted runner motion includes the engine
    motion that goes with it (see :func:`anti_vibration_phasors`).

    Parameters
    ----------
    mount : MountParams
        Mount parameters.
    orders : sequence of float
        Engine orders [1].
    actuator_n : sequence of complex
        ``C_k``: ``f_c(t) = Re(C_k e^{j k theta})`` [N].
    speed_rad_s : float
        Mean crank speed [rad/s].
    """
    k = _as_orders(orders)
    c = np.asarray(actuator_n, dtype=complex).ravel()
    if c.shape != k.shape or not np.all(np.isfinite(c)):
        raise InputError(f'one finite actuator phasor per order expected, got {c.tolist()!r}')
    return _assemble(mount, k, _check_speed(speed_rad_s), None, c)


def harmonic_sum(orders: np.ndarray, phasors: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """``sum_k Re(Z_k e^{j k theta})`` at the given crank angles."""
    theta = np.asarray(angle_rad, dtype=float)
    k = np.ascontiguousarray(np.atleast_1d(orders), dtype=float)
    z = np.ascontiguousarray(np.atleast_1d(phasors), dtype=complex)
    if k.shape != z.shape or k.ndim != 1:
        raise InputError(f'one phasor per order expected, got {k.size} orders, {z.size} phasors')
    out = np.empty(theta.size)
    numeric_kernels.harmonic_sum(k, z, np.ascontiguousarray(theta.ravel()), out)
    return out.reshape(theta.shape)


def common_period_s(orders: Sequence[float] | np.ndarray, speed_rad_s: float) -> float:
    """Period of the sum of the orders' harmonics at a crank speed [s].

    Orders are taken as multiples of 1/4 (half orders occur in 4-stroke
    engines); the period is ``2 pi / (gcd(orders) w)``.
    """
    k = _as_orders(orders)
    fr = [Fraction(float(o)).limit_denominator(4) for o in k]
    num = 0
    den = 1
    for f in fr:
        den = den * f.denominator // math.gcd(den, f.denominator)
    for f in fr:
        num = math.gcd(num, f.numerator * (den // f.denominator))
    gcd_order = num / den
    return 2.0 * math.pi / (gcd_order * _check_speed(speed_rad_s))


def synthesize(
    phasors: ForcePhasors,
    crank: CrankReference,
    *,
    start_ns: int,
    sample_rate_hz: float = 20000.0,
    duration_s: float = 0.03,
    n_samples: int | None = None,
    delay_s: float = 0.0,
) -> ForceWaveform:
    """Sample the actuator force request and the predicted runner motion over a window.

    Parameters
    ----------
    phasors : ForcePhasors
        Per-order phasors (all orders are summed).
    crank : CrankReference
        Crank angle and speed the phasors refer to (the estimate's stamp).
    start_ns : int
        Time of the first sample [ns]; may be later than the estimate's stamp.
    sample_rate_hz : float
        Sample rate [Hz], >= 5 kHz.
    duration_s : float
        Window length [s]; ``round(duration_s * rate)`` samples.
    n_samples : int, optional
        Number of samples, overriding ``duration_s``.
    delay_s : float
        Group delay to compensate [s], >= 0 (the amplifier's current-loop
        lag): sample i carries the request for ``t_i + delay_s``.

    Returns
    -------
    ForceWaveform
        Times, predicted crank angle (at the sample times), force and runner motion.
    """
    rate = float(sample_rate_hz)
    if not math.isfinite(rate) or rate < MIN_SAMPLE_RATE_HZ:
        raise InputError(
            f'sample rate must be >= {MIN_SAMPLE_RATE_HZ:g} Hz, got {sample_rate_hz!r}'
        )
    if not math.isfinite(delay_s) or delay_s < 0.0:
        raise InputError(f'delay compensation must be finite and >= 0 s, got {delay_s!r}')
    n = round(duration_s * rate) if n_samples is None else int(n_samples)
    if n < 1:
        raise InputError(f'a window needs at least one sample, got duration {duration_s!r} s')
    theta = crank.angle_at(start_ns, n, rate)
    ahead = crank.angle_at(start_ns, n, rate, advance_s=delay_s)
    i = np.arange(n)
    time_ns = int(start_ns) + np.round(i * (1e9 / rate)).astype(np.int64)
    return ForceWaveform(
        time_ns=time_ns,
        time_s=i / rate,
        crank_angle_rad=np.mod(theta, CYCLE_RAD),
        force_n=harmonic_sum(phasors.orders, phasors.actuator_n, ahead),
        runner_m=phasors.runner_at(ahead),
        runner_from_force_m=harmonic_sum(phasors.orders, phasors.runner_from_force_m, ahead),
    )
