"""Flux drive: the coils' flux linkages for a force request, within the supply (no ROS).

Under flux drive the amplifier holds each coil's flux linkage ``lambda_k``
(``mount_sim``'s flux windows, ``acm_msgs/CoilCommand`` ``flux_*_wb``), and
the force of the energy-consistent coil (:mod:`acm_model.actuator`) is

    f_c = (lambda_1^2 - lambda_2^2) / (2 Lambda),        Lambda = mu_0 N^2 A_p / 2

whatever the runner does: no negative stiffness, so no stiffness margin and
no force cap from it (the current drive's ``2 f / g`` of
:mod:`acm_controller.core.drive`). The design becomes a closed form:

1. **Split with a smooth hand-over** (:func:`acm_model.actuator.flux_for_force`):
   ``lambda_{1,2}^2 = Lambda (sqrt(f^2 + b^2) +- f)``, ``lambda_1 lambda_2 =
   Lambda b``. The hand-over force ``b`` keeps ``d lambda / dt`` finite at the
   force's zero crossings; it is chosen (golden-section search over one
   period) for the lowest peak coil voltage.
2. **What the coils need**, over one steady-state period of the request at
   the predicted runner motion: the currents ``i_k = lambda_k g_k / Lambda``
   and the voltages ``v_k = R i_k + d lambda_k / dt``.
3. **Limits**: the peak voltage within ``(1 - margin) V_s`` (``supply``), the
   currents within I_max (``current``), and the runner, anywhere within the
   sensed deviation of its prediction, no closer to a pole than
   ``travel_margin_m`` beyond the end stop (``travel``). Where the request
   does not fit, the largest force scale that does is found by bisection,
   and the design names the limit that bound.

The window (:func:`flux_window`) evaluates the same laws at the window's
predicted crank angles: the fluxes for the amplifier, and the planned
currents (the amplifier's low-frequency reference, and what the runner
sensing compares with).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core.force import CrankReference, ForcePhasors, common_period_s, harmonic_sum
from acm_model.actuator import coil_current_from_flux, coil_gaps, flux_for_force
from acm_model.params import ActuatorParams

__all__ = ['FLUX_LIMITS', 'FluxDesign', 'FluxWindow', 'design_flux_drive', 'flux_window']

FLUX_LIMITS = ('', 'supply', 'current', 'travel')
"""What can limit a flux design: nothing, the supply voltage, I_max, the runner travel."""

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class FluxDesign:
    """Steady-state choices of the flux drive for one request.

    Attributes
    ----------
    orders : tuple of float
        Engine orders of the request [1].
    force_scale : float
        Factor on the requested force that fits the limits [1].
    hand_over_n : float
        Hand-over force b of the split [N].
    reference_amplitude_n : float
        Peak of the scaled force over the period [N].
    peak_voltage_v : float
        Peak coil voltage the scaled request needs [V].
    peak_current_a : float
        Peak coil current it needs [A].
    min_gap_m : float
        Smallest air gap of the predicted runner, less the sensed deviation [m].
    limit : str
        One of :data:`FLUX_LIMITS`: what bound the unscaled request ('' when it fits).
    """

    orders: tuple[float, ...]
    force_scale: float
    hand_over_n: float
    reference_amplitude_n: float
    peak_voltage_v: float
    peak_current_a: float
    min_gap_m: float
    limit: str

    @property
    def saturated(self) -> bool:
        """True when the force was scaled down."""
        return self.force_scale < 1.0 - 1e-9


@dataclass(frozen=True)
class FluxWindow:
    """Flux commands of one window (samples as in :class:`~acm_controller.core.drive.DriveWindow`).

    Attributes
    ----------
    force_n : numpy.ndarray
        Intended actuator force, after limits and gain [N].
    runner_m : numpy.ndarray
        Predicted relative runner displacement [m].
    flux_1_wb, flux_2_wb : numpy.ndarray
        Flux-linkage references of coil 1 (+x) and coil 2 (-x) [Wb], >= 0.
    current_1_a, current_2_a : numpy.ndarray
        Currents they need at the predicted gaps, in ``[0, I_max]`` [A].
    voltage_1_v, voltage_2_v : numpy.ndarray
        Coil voltages the plan needs per sample step, ``R i + d lambda / dt`` [V].
    clipped_samples : int
        Samples whose planned current was clamped to I_max.
    """

    force_n: np.ndarray
    runner_m: np.ndarray
    flux_1_wb: np.ndarray
    flux_2_wb: np.ndarray
    current_1_a: np.ndarray
    current_2_a: np.ndarray
    voltage_1_v: np.ndarray
    voltage_2_v: np.ndarray
    clipped_samples: int


def _needs(actuator: ActuatorParams, force: np.ndarray, runner: np.ndarray, dt: float,
           b: float) -> tuple[float, float]:
    """Peak voltage [V] and peak current [A] of the split with hand-over ``b``."""
    l1, l2 = flux_for_force(actuator, force, hand_over_n=b)
    g1, g2 = coil_gaps(actuator, runner)
    r = actuator.coil_resistance_ohm
    peak_v = 0.0
    peak_i = 0.0
    for lam, g in ((l1, g1), (l2, g2)):
        i = coil_current_from_flux(actuator, lam, g)
        v = r * 0.5 * (i[1:] + i[:-1]) + np.diff(lam) / dt
        peak_v = max(peak_v, float(np.max(np.abs(v))))
        peak_i = max(peak_i, float(np.max(i)))
    return peak_v, peak_i


def _best_hand_over(actuator: ActuatorParams, force: np.ndarray, runner: np.ndarray,
                    dt: float) -> tuple[float, float, float]:
    """Hand-over force with the lowest peak voltage: (b [N], peak V, peak A)."""
    peak = float(np.max(np.abs(force)))
    lo, hi = 0.02 * peak, 1.5 * peak
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1 = _needs(actuator, force, runner, dt, x1)
    f2 = _needs(actuator, force, runner, dt, x2)
    for _ in range(18):
        if f1[0] <= f2[0]:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = _needs(actuator, force, runner, dt, x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = _needs(actuator, force, runner, dt, x2)
    return (x1, *f1) if f1[0] <= f2[0] else (x2, *f2)


def design_flux_drive(
    actuator: ActuatorParams,
    phasors: ForcePhasors,
    *,
    supply_voltage_v: float,
    voltage_margin: float,
    runner_deviation_m: float = 0.0,
    travel_margin_m: float = 0.3e-3,
    sample_rate_hz: float = 20000.0,
) -> FluxDesign:
    """Hand-over and force scale of the flux drive over one steady-state period.

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 parameters (Lambda, R, I_max, gaps).
    phasors : ForcePhasors
        The request (per-order actuator force and predicted runner motion).
    supply_voltage_v : float
        Amplifier supply V_s [V].
    voltage_margin : float
        Fraction of the supply kept free for the amplifier's flux loop [1].
    runner_deviation_m : float
        The runner may be this far from its prediction [m] (sensed).
    travel_margin_m : float
        Smallest distance from the runner to the end stop the plan allows [m].
    sample_rate_hz : float
        The period is sampled at least this finely [Hz].

    Returns
    -------
    FluxDesign
        See the module docstring for the method.
    """
    period = common_period_s(phasors.orders, phasors.speed_rad_s)
    n = max(math.ceil(period * sample_rate_hz), 64)
    dt = period / n
    theta = phasors.speed_rad_s * dt * np.arange(n + 1)
    orders = tuple(float(k) for k in phasors.orders)
    vlim = supply_voltage_v * (1.0 - voltage_margin)
    dev = runner_deviation_m + phasors.sensed_envelope_m()
    gap_floor = actuator.min_gap_m + travel_margin_m

    def evaluate(scale: float) -> tuple[str, float, float, float, float, float]:
        target = phasors.scaled(scale)
        force = harmonic_sum(target.orders, target.actuator_n, theta)
        runner = target.runner_at(theta, design_period_only=True)
        g1, g2 = coil_gaps(actuator, runner)
        min_gap = float(min(np.min(g1), np.min(g2))) - dev
        peak = float(np.max(np.abs(force)))
        if peak <= 0.0:
            return '', 0.0, 0.0, 0.0, 0.0, min_gap
        b, volts, amps = _best_hand_over(actuator, force, runner, dt)
        limit = ''
        if volts > vlim:
            limit = 'supply'
        elif amps > actuator.max_current_a:
            limit = 'current'
        elif min_gap < gap_floor:
            limit = 'travel'
        return limit, b, peak, volts, amps, min_gap

    limit, b, peak, volts, amps, min_gap = evaluate(1.0)
    if not limit:
        return FluxDesign(orders, 1.0, b, peak, volts, amps, min_gap, '')
    lo, hi = 0.0, 1.0
    best = (0.0, 0.0, 0.0, 0.0, 0.0, min_gap)
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        got = evaluate(mid)
        if got[0]:
            hi = mid
        else:
            lo = mid
            best = (mid, *got[1:])
    scale, b, peak, volts, amps, min_gap = best
    return FluxDesign(orders, scale, b, peak, volts, amps, min_gap, limit)


def flux_window(
    actuator: ActuatorParams,
    phasors: ForcePhasors,
    crank: CrankReference,
    design: FluxDesign,
    *,
    start_ns: int,
    sample_rate_hz: float,
    n_samples: int,
    gain: np.ndarray | float | None = None,
    delay_s: float = 0.0,
) -> FluxWindow:
    """Flux-linkage commands and the currents they need for one window.

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 parameters.
    phasors : ForcePhasors
        The request for the current estimate.
    crank : CrankReference
        The crank angle and speed the phasors refer to.
    design : FluxDesign
        From :func:`design_flux_drive`.
    start_ns : int
        Time of the first sample [ns].
    sample_rate_hz : float
        Sample rate [Hz].
    n_samples : int
        Number of samples.
    gain : array_like or float, optional
        Supervisor gain per sample in [0, 1]; default 1. The hand-over scales
        with it, so gain 0 is zero flux and zero current.
    delay_s : float
        Group delay to compensate [s] (the amplifier interpolates flux
        samples linearly, which adds none).
    """
    n = int(n_samples)
    rate = float(sample_rate_hz)
    g = np.broadcast_to(np.asarray(1.0 if gain is None else gain, dtype=float), (n,))
    g_ext = np.append(g, g[-1])
    target = phasors.scaled(design.force_scale)
    ahead = crank.angle_at(start_ns, n + 1, rate, advance_s=delay_s)
    force = harmonic_sum(target.orders, target.actuator_n, ahead) * g_ext
    from_force = harmonic_sum(target.orders, target.runner_from_force_m, ahead)
    runner = target.runner_at(ahead) - (1.0 - g_ext) * from_force
    b = design.hand_over_n * g_ext
    lam = actuator.flux_constant_h_m
    root = np.hypot(force, b)
    l1 = np.sqrt(lam * np.maximum(root + force, 0.0))
    l2 = np.sqrt(lam * np.maximum(root - force, 0.0))
    g1, g2 = coil_gaps(actuator, runner)
    i1 = coil_current_from_flux(actuator, l1, g1)
    i2 = coil_current_from_flux(actuator, l2, g2)
    r = actuator.coil_resistance_ohm
    v1 = r * 0.5 * (i1[1:] + i1[:-1]) + np.diff(l1) * rate
    v2 = r * 0.5 * (i2[1:] + i2[:-1]) + np.diff(l2) * rate
    i_max = actuator.max_current_a
    clipped = int(np.count_nonzero(i1[:n] > i_max) + np.count_nonzero(i2[:n] > i_max))
    return FluxWindow(force[:n], runner[:n], l1[:n], l2[:n], np.minimum(i1[:n], i_max),
                      np.minimum(i2[:n], i_max), v1, v2, clipped)
