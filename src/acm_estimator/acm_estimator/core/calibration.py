"""Building the gain map: per operating point, force harmonic over crank-speed harmonic (no ROS).

The gain map ``G_k(rpm, load)`` turns the crank-speed harmonic ``S_k`` that the
estimator measures from the pulses into the chassis-force harmonic ``F_k``
that the controller must cancel (paper Eqs. 19-25: both follow the engine's
torque, so their ratio is a property of the powertrain and the mount at that
speed). Both phasors use the estimator's convention ``A cos(k theta + phi)``
with ``theta`` the cycle crank angle, so the gain is ``G_k = F_k / S_k``.

Two ways to get ``F_k`` at an operating point:

* **pre-built** (production practice): from a lab record that also holds the
  chassis force of the load cell: :func:`force_phasor` demodulates it
  against the crank angle decoded from the same record's pulses;
* **in situ** (the paper's third contribution): from the coil amplifier's
  own voltages and currents: the carrier the amplifier injects gives each
  coil's inductance and so the runner displacement (Eq. 26,
  :func:`runner_displacement_from_sense`); the model turns the runner's
  firing-order motion into the engine-side displacement (Eq. 27:
  ``X_r = T_xc X`` with the actuator passive) and that into the chassis
  force (``F = K_yx X``): :func:`insitu_force_phasor`. No lab sensor at all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acm_model import actuator as act
from acm_model import mount as mnt
from acm_model.params import ActuatorParams, MountParams

__all__ = [
    'OperatingPoint',
    'force_phasor',
    'gains_from_points',
    'insitu_force_phasor',
    'mean_speed_phasor',
    'runner_displacement_from_sense',
]


@dataclass(frozen=True)
class OperatingPoint:
    """Measured phasors of one steady operating point.

    Attributes
    ----------
    rpm, load : float
        Mean speed [rev/min] and load [1].
    orders : tuple of float
        Engine orders [1].
    speed_phasor : tuple of complex
        Crank-speed harmonic per order [rad/s].
    force_phasor : tuple of complex
        Chassis-force harmonic per order [N].
    """

    rpm: float
    load: float
    orders: tuple[float, ...]
    speed_phasor: tuple[complex, ...]
    force_phasor: tuple[complex, ...]

    @property
    def gain(self) -> np.ndarray:
        """``F_k / S_k`` per order [N/(rad/s)]."""
        return np.asarray(self.force_phasor) / np.asarray(self.speed_phasor)


def force_phasor(
    t_ns: np.ndarray, force_n: np.ndarray, crank_angle_rad: np.ndarray, orders: Sequence[float]
) -> np.ndarray:
    """Harmonics ``F_k`` with ``F(t) ~ sum_k |F_k| cos(k theta(t) + arg F_k)`` [N].

    Parameters
    ----------
    t_ns : numpy.ndarray
        Sample times [ns] (only used to check the lengths).
    force_n : numpy.ndarray
        Force samples [N].
    crank_angle_rad : numpy.ndarray
        Cycle crank angle at each sample [rad] (unwrapped or not).
    orders : sequence of float
        Engine orders.

    Notes
    -----
    A least-squares fit of ``cos(k theta)`` and ``sin(k theta)`` for all orders
    together plus a mean and a linear trend, so it stays right when the
    samples do not span whole cycles exactly.
    """
    t = np.asarray(t_ns, dtype=float)
    f = np.asarray(force_n, dtype=float)
    th = np.asarray(crank_angle_rad, dtype=float)
    if not (len(t) == len(f) == len(th)) or len(f) < 4 * len(orders) + 4:
        raise ValueError('force, times and angles must have the same, sufficient length')
    tn = (t - t.mean()) / max(np.ptp(t), 1.0)
    cols = [np.ones_like(tn), tn]
    for k in orders:
        cols += [np.cos(k * th), np.sin(k * th)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), f, rcond=None)
    # a cos + b sin = Re((a - j b) e^{j k theta})
    return np.array([complex(coef[2 + 2 * i], -coef[3 + 2 * i]) for i in range(len(orders))])


def mean_speed_phasor(amplitudes: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """Complex mean of crank-speed harmonic estimates, per order [rad/s].

    ``amplitudes`` and ``phases`` have shape (n_estimates, n_orders).
    """
    a = np.asarray(amplitudes, dtype=float)
    p = np.asarray(phases, dtype=float)
    return np.mean(a * np.exp(1j * p), axis=0)


def gains_from_points(
    points: Sequence[OperatingPoint], rpm_grid: Sequence[float], load_grid: Sequence[float]
) -> np.ndarray:
    """Arrange measured points on the grid: gains of shape (orders, rpm, load).

    Every grid node must have exactly one point (matched to 1 rev/min and
    0.01 load).
    """
    if not points:
        raise ValueError('no operating points')
    orders = points[0].orders
    g = np.full((len(orders), len(rpm_grid), len(load_grid)), np.nan, dtype=complex)
    for pt in points:
        i = int(np.argmin(np.abs(np.asarray(rpm_grid) - pt.rpm)))
        j = int(np.argmin(np.abs(np.asarray(load_grid) - pt.load)))
        if abs(rpm_grid[i] - pt.rpm) > 1.0 or abs(load_grid[j] - pt.load) > 0.01:
            raise ValueError(f'point at {pt.rpm:g} rev/min, load {pt.load:g} is off the grid')
        g[:, i, j] = pt.gain
    if np.any(~np.isfinite(g)):
        raise ValueError('some grid nodes have no operating point')
    return g


def runner_displacement_from_sense(
    actuator: ActuatorParams,
    *,
    voltage_v: np.ndarray,
    current_a: np.ndarray,
    rate_hz: float,
    carrier_hz: float,
    coil: int,
    window: int | None = None,
) -> np.ndarray:
    """Runner displacement from one coil's sampled voltage and current (Eq. 26) [m].

    The carrier components of voltage and current are demodulated over a
    sliding window of whole carrier periods; the inductive part of the
    voltage (the resistive drop removed) over the current gives
    ``omega_c L``, so ``L``, the gap and ``x_r`` (corrected Eq. 26 in
    :func:`acm_model.actuator.runner_displacement_from_carrier`).

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3.
    voltage_v, current_a : numpy.ndarray
        The amplifier's own samples of the coil [V], [A].
    rate_hz : float
        Their sample rate [Hz].
    carrier_hz : float
        The injected carrier frequency [Hz].
    coil : int
        1 or 2.
    window : int, optional
        Demodulation window [samples]; default 2 carrier periods.

    Returns
    -------
    numpy.ndarray
        ``x_r`` per sample [m] (edge samples use the nearest full window).
    """
    v = np.asarray(voltage_v, dtype=float)
    i = np.asarray(current_a, dtype=float)
    n = len(v)
    per = rate_hz / carrier_hz
    win = int(window or round(2 * per))
    t = np.arange(n) / rate_hz
    ref = np.exp(-2j * np.pi * carrier_hz * t)
    kernel = np.ones(win) / win

    def demod(x: np.ndarray) -> np.ndarray:
        # remove the slow part (the drive current, the firing order) first
        slow = np.convolve(x, kernel, mode='same')
        return 2.0 * np.convolve((x - slow) * ref, kernel, mode='same')

    vc = demod(v)
    ic = demod(i)
    # The amplifier reports the voltage it applied over each sample interval
    # and the current at the interval's start: the voltage is centred half a
    # sample later (18 deg of a 2 kHz carrier at 20 kHz), and a held average.
    half_step = np.pi * carrier_hz / rate_hz
    vc = vc * np.exp(-1j * half_step) / np.sinc(carrier_hz / rate_hz)
    # v = R i + L di/dt (+ motional EMF, slow): carrier part jw L I_c + R I_c
    half = win // 2
    if n > 2 * win:
        for x in (vc, ic):
            x[:half] = x[half]
            x[-half:] = x[-half - 1]
    i_amp = np.abs(ic)
    ok = i_amp > 1e-9
    z = np.where(ok, vc / np.where(ok, ic, 1.0), np.nan)
    # carrier voltage = (R + j w L) I_c: the inductive part is Im(z) |I_c|
    v_ind = np.abs(z.imag) * i_amp
    out = np.full(n, np.nan)
    out[ok] = act.runner_displacement_from_carrier(
        actuator,
        carrier_omega_rad_s=2 * np.pi * carrier_hz,
        current_amplitude_a=i_amp[ok],
        voltage_amplitude_v=v_ind[ok],
        coil=coil,
    )
    return out


def insitu_force_phasor(
    mount: MountParams, runner_phasor_m: np.ndarray, orders: Sequence[float], speed_rad_s: float
) -> np.ndarray:
    """Chassis-force harmonics from the runner's harmonics, through the model [N].

    With the actuator passive (carrier only) and the base fixed, the runner
    follows the engine side as ``X_r = T_xc X`` (Eq. 27 is T_xc, by
    reciprocity) and the chassis force is ``F = K_yx X``, so
    ``F = K_yx / T_xc X_r``.
    """
    out = []
    for k, xr in zip(orders, np.asarray(runner_phasor_m), strict=True):
        f_hz = k * speed_rad_s / (2 * math.pi)
        r = mnt.frequency_response(mount, f_hz)
        out.append(complex(r.kyx[0] / r.txc[0] * xr))
    return np.array(out)
