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
   ``travel_margin_m`` beyond the end stop (``travel``).
4. **Beyond the supply**: where the sine needs more voltage than the planning
   limit, the fluxes are planned as the fastest voltage-limited tracking of
   the split (per sample ``v = clip(R i + (lambda_ref - lambda) / dt)``), and
   the request phasor of each order is pre-distorted (fixed-point iteration
   on this model over one steady-state period) until the force fundamental
   equals the target in amplitude and phase; the price is harmonic
   distortion. At 12 V the idle force (58 N at 25 Hz) needs this, and its
   fundamental comes out right. Where even that cannot reach the target
   (within 2 %), or I_max or the travel bind, the largest force scale that
   fits is found by bisection, and the design names the limit that bound.

The window (:func:`flux_window`) evaluates the same laws at the window's
predicted crank angles: the fluxes for the amplifier, and the planned
currents (the amplifier's low-frequency reference). Like the design, the
currents and the voltage-limited tracking take the runner motion that repeats
with the design period (the model's and the sensed static offset and orders on
that period); the sensed orders off it (half orders, the roll mode) count only
in the travel margin. In the currents they would close a loop: the amplifier
corrects its flux towards the current model at the planned gap, so a sensed
half-order motion in the plan becomes a flux error at that order, a force
error, and more runner motion for the sensing to learn. With the firing and the
4th order at idle that loop diverged (a one-off study in docs/coil_model.md:
force errors up to 47 N, the runner's deviation from its plan growing from 50 to
230 um in 4 s); the window's predicted runner, which the runner sensing
compares with, still holds every sensed order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core import numeric_kernels
from acm_controller.core.force import CrankReference, ForcePhasors, common_period_s, harmonic_sum
from acm_model.actuator import coil_current_from_flux, coil_gaps, flux_for_force
from acm_model.params import ActuatorParams

__all__ = [
    'FLUX_LIMITS',
    'FluxDesign',
    'FluxWindow',
    'design_flux_drive',
    'flux_window',
    'track_voltage_limited',
]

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
        One of :data:`FLUX_LIMITS`: what bound the request ('' when it fits); of a
        scaled-down request, the limit that binds just above the scale found.
    correction : tuple of complex
        Factor per order on the request that makes the fundamental of the
        voltage-limited plan right (1 when the sine fits the supply) [1].
    voltage_limit_v : float
        Planning voltage of the voltage-limited tracking [V]; inf when the sine fits.
    fundamental_error : float
        ``max_k |achieved_k / target_k - 1|`` of the plan [1].
    """

    orders: tuple[float, ...]
    force_scale: float
    hand_over_n: float
    reference_amplitude_n: float
    peak_voltage_v: float
    peak_current_a: float
    min_gap_m: float
    limit: str
    correction: tuple[complex, ...] = ()
    voltage_limit_v: float = math.inf
    fundamental_error: float = 0.0

    @property
    def supply_limited(self) -> bool:
        """True when the fluxes are planned voltage-limited (fundamental pre-distorted)."""
        return math.isfinite(self.voltage_limit_v)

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
        Currents they need at the gaps of the runner motion on the design period
        (see the module docstring), in ``[0, I_max]`` [A].
    voltage_1_v, voltage_2_v : numpy.ndarray
        Coil voltages the plan needs per sample step, ``R i + d lambda / dt`` with the
        current at the step's start [V].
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


def hand_over_needs_reference(
    actuator: ActuatorParams,
    force: np.ndarray,
    gaps: tuple[np.ndarray, np.ndarray],
    dt: float,
    b: float,
) -> tuple[float, float]:
    """Peak voltage [V] and peak current [A] of the split with hand-over ``b``, from the model.

    ``gaps``: the coils' gaps along the planned runner motion (:func:`coil_gaps`) [m].
    The design uses its compiled form (:func:`_needs`,
    :func:`acm_controller.core.numeric_kernels.hand_over_peaks`); this is the reference it
    is tested against.
    """
    l1, l2 = flux_for_force(actuator, force, hand_over_n=b)
    g1, g2 = gaps
    r = actuator.coil_resistance_ohm
    peak_v = 0.0
    peak_i = 0.0
    for lam, g in ((l1, g1), (l2, g2)):
        i = coil_current_from_flux(actuator, lam, g)
        v = r * i[:-1] + np.diff(lam) / dt  # the amplifier's law: R i + dlambda/dt
        peak_v = max(peak_v, float(np.max(np.abs(v))))
        peak_i = max(peak_i, float(np.max(i)))
    return peak_v, peak_i


def _needs(
    actuator: ActuatorParams,
    force: np.ndarray,
    gaps: tuple[np.ndarray, np.ndarray],
    dt: float,
    b: float,
) -> tuple[float, float]:
    """:func:`hand_over_needs_reference` as one compiled loop (the design calls it 20 times)."""
    out = np.empty(2)
    numeric_kernels.hand_over_peaks(
        force,
        gaps[0],
        gaps[1],
        float(dt),
        float(b),
        float(actuator.flux_constant_h_m),
        float(actuator.coil_resistance_ohm),
        out,
    )
    return float(out[0]), float(out[1])


def _best_hand_over(
    actuator: ActuatorParams, force: np.ndarray, runner: np.ndarray, dt: float
) -> tuple[float, float, float]:
    """Hand-over force with the lowest peak voltage: (b [N], peak V, peak A)."""
    peak = float(np.max(np.abs(force)))
    force = np.ascontiguousarray(force, dtype=float)
    g1, g2 = coil_gaps(actuator, runner)  # the same for every b
    gaps = (np.ascontiguousarray(g1, dtype=float), np.ascontiguousarray(g2, dtype=float))
    lo, hi = 0.02 * peak, 1.5 * peak
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1 = _needs(actuator, force, gaps, dt, x1)
    f2 = _needs(actuator, force, gaps, dt, x2)
    for _ in range(18):
        if f1[0] <= f2[0]:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = _needs(actuator, force, gaps, dt, x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = _needs(actuator, force, gaps, dt, x2)
    return (x1, *f1) if f1[0] <= f2[0] else (x2, *f2)


def track_voltage_limited(
    actuator: ActuatorParams,
    reference_wb: np.ndarray,
    gap_m: np.ndarray,
    *,
    dt_s: float,
    voltage_limit_v: float,
    initial_wb: float | None = None,
) -> np.ndarray:
    """Fastest tracking of a flux reference by a coil whose voltage is limited [Wb].

    Per sample step ``v = clip(R i + (lambda_ref[k+1] - lambda[k]) / dt, +-V)``
    with ``i = lambda g / Lambda`` at the step's start; ``lambda`` starts at
    ``initial_wb`` (default the reference's first sample) and stays >= 0.
    Within the limit the result is the reference itself.
    """
    ref = np.ascontiguousarray(reference_wb, dtype=float)
    gap = np.ascontiguousarray(np.broadcast_to(np.asarray(gap_m, dtype=float), ref.shape))
    out = np.empty(ref.size)
    if ref.size:
        numeric_kernels.track_voltage_limited(
            ref,
            gap,
            float(dt_s),
            actuator.coil_resistance_ohm / actuator.flux_constant_h_m,
            float(voltage_limit_v),
            float(ref[0] if initial_wb is None else initial_wb),
            out,
        )
    return out


def _limited_fundamental(
    actuator: ActuatorParams,
    target: ForcePhasors,
    request: np.ndarray,
    theta: np.ndarray,
    n: int,
    dt: float,
    b: float,
    vlim: float,
) -> tuple[np.ndarray, float]:
    """Per-order force fundamental of the voltage-limited plan over the last of 3 periods.

    Returns the achieved phasors and the peak current [A].
    """
    ext = target.speed_rad_s * dt * np.arange(3 * n + 1)
    force = harmonic_sum(target.orders, request, ext)
    runner = target.runner_at(ext, design_period_only=True)
    l1, l2 = flux_for_force(actuator, force, hand_over_n=b)
    g1, g2 = coil_gaps(actuator, runner)
    t1 = track_voltage_limited(actuator, l1, g1, dt_s=dt, voltage_limit_v=vlim)
    t2 = track_voltage_limited(actuator, l2, g2, dt_s=dt, voltage_limit_v=vlim)
    last = slice(2 * n, 3 * n)
    made = (t1[last] ** 2 - t2[last] ** 2) / (2.0 * actuator.flux_constant_h_m)
    ang = ext[last]
    achieved = np.array([2.0 / n * np.sum(made * np.exp(-1j * k * ang)) for k in target.orders])
    peak_i = max(
        float(np.max(coil_current_from_flux(actuator, t1[last], g1[last]))),
        float(np.max(coil_current_from_flux(actuator, t2[last], g2[last]))),
    )
    return achieved, peak_i


def _predistort(
    actuator: ActuatorParams,
    target: ForcePhasors,
    theta: np.ndarray,
    n: int,
    dt: float,
    b: float,
    vlim: float,
) -> tuple[np.ndarray, float, float]:
    """Correction per order that makes the limited plan's fundamental the target's.

    Returns ``(correction, error, peak current)``; the error is
    ``max_k |achieved / target - 1|`` after the iteration.
    """
    want = np.asarray(target.actuator_n, dtype=complex)
    live = np.abs(want) > 1e-9
    corr = np.ones(want.size, dtype=complex)
    err, peak_i = math.inf, 0.0
    for _ in range(6):
        achieved, peak_i = _limited_fundamental(
            actuator, target, want * corr, theta, n, dt, b, vlim
        )
        ratio = np.ones(want.size, dtype=complex)
        ratio[live] = achieved[live] / want[live]
        err = float(np.max(np.abs(ratio[live] - 1.0))) if np.any(live) else 0.0
        if err < 2e-3:
            break
        corr = corr / np.where(np.abs(ratio) > 0.2, ratio, 0.2)
        corr = np.where(np.abs(corr) > 2.0, 2.0 * corr / np.abs(corr), corr)
    return corr, err, peak_i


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

    ones = (1.0 + 0j,) * len(orders)
    limit, b, peak, volts, amps, min_gap = evaluate(1.0)
    if not limit:
        return FluxDesign(orders, 1.0, b, peak, volts, amps, min_gap, '', ones)
    if limit == 'supply':
        # Voltage-limited plan with a pre-distorted fundamental, at full scale if it reaches
        # the target there, else at the largest scale that does (and fits I_max, travel).
        def limited(scale: float) -> tuple[bool, np.ndarray, float, float]:
            target = phasors.scaled(scale)
            corr, err, peak_i = _predistort(actuator, target, theta, n, dt, b, vlim)
            ok = err <= 0.02 and peak_i <= actuator.max_current_a
            return ok, corr, err, peak_i

        ok, corr, err, peak_i = limited(1.0)
        scale = 1.0
        if not ok:
            lo, hi = 0.0, 1.0
            reached: tuple[bool, np.ndarray, float, float] | None = None
            for _ in range(8):
                mid = 0.5 * (lo + hi)
                got = limited(mid)
                if got[0]:
                    lo, reached = mid, got
                else:
                    hi = mid
            if reached is not None:
                scale, (ok, corr, err, peak_i) = lo, reached
        gap_ok = evaluate(scale)[5] >= gap_floor
        if ok and gap_ok:
            t_peak = float(
                np.max(
                    np.abs(harmonic_sum(phasors.orders, phasors.scaled(scale).actuator_n, theta))
                )
            )
            return FluxDesign(
                orders,
                scale,
                b,
                t_peak,
                vlim,
                peak_i,
                evaluate(scale)[5],
                'supply' if scale < 1.0 - 1e-9 else '',
                tuple(complex(c) for c in corr),
                vlim,
                err,
            )
    lo, hi = 0.0, 1.0
    best = (0.0, 0.0, 0.0, 0.0, 0.0, min_gap)
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        res = evaluate(mid)
        if res[0]:
            hi = mid
            limit = res[0]  # what binds just above the scale found (it may not be 1.0's)
        else:
            lo = mid
            best = (mid, *res[1:])
    scale, b, peak, volts, amps, min_gap = best
    return FluxDesign(orders, scale, b, peak, volts, amps, min_gap, limit, ones)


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
    initial_flux_wb: tuple[float, float] | None = None,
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
    initial_flux_wb : (float, float), optional
        Planned fluxes at the first sample (the previous window's), where a
        supply-limited plan starts its tracking; default the reference's.
    """
    n = int(n_samples)
    rate = float(sample_rate_hz)
    g = np.broadcast_to(np.asarray(1.0 if gain is None else gain, dtype=float), (n,))
    g_ext = np.append(g, g[-1])
    target = phasors.scaled(design.force_scale)
    ahead = crank.angle_at(start_ns, n + 1, rate, advance_s=delay_s)
    request = target.actuator_n
    if design.correction and len(design.correction) == len(request):
        request = request * np.asarray(design.correction, dtype=complex)
    force = harmonic_sum(target.orders, request, ahead) * g_ext
    from_force = harmonic_sum(target.orders, target.runner_from_force_m, ahead)
    not_driven = (1.0 - g_ext) * from_force
    runner = target.runner_at(ahead) - not_driven
    # The currents at the runner motion of the design period only (module docstring).
    on_period = target.runner_at(ahead, design_period_only=True) - not_driven
    lam = actuator.flux_constant_h_m
    l1, l2 = flux_for_force(actuator, force, hand_over_n=design.hand_over_n * g_ext)
    g1, g2 = coil_gaps(actuator, on_period)
    if design.supply_limited:
        init = (None, None) if initial_flux_wb is None else initial_flux_wb
        l1 = track_voltage_limited(
            actuator,
            l1,
            g1,
            dt_s=1.0 / rate,
            voltage_limit_v=design.voltage_limit_v,
            initial_wb=init[0],
        )
        l2 = track_voltage_limited(
            actuator,
            l2,
            g2,
            dt_s=1.0 / rate,
            voltage_limit_v=design.voltage_limit_v,
            initial_wb=init[1],
        )
        force = (l1**2 - l2**2) / (2.0 * lam)
    i1 = coil_current_from_flux(actuator, l1, g1)
    i2 = coil_current_from_flux(actuator, l2, g2)
    r = actuator.coil_resistance_ohm
    v1 = r * i1[:-1] + np.diff(l1) * rate
    v2 = r * i2[:-1] + np.diff(l2) * rate
    i_max = actuator.max_current_a
    clipped = int(np.count_nonzero(i1[:n] > i_max) + np.count_nonzero(i2[:n] > i_max))
    return FluxWindow(
        force[:n],
        runner[:n],
        l1[:n],
        l2[:n],
        np.minimum(i1[:n], i_max),
        np.minimum(i2[:n], i_max),
        v1,
        v2,
        clipped,
    )
