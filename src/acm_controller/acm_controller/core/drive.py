"""Coil electrics pre-compensation: shaped currents a voltage-limited amplifier can follow.

The shaped current of Eqs. 17-18 is ``g sqrt(|f|)`` on each half-wave: at
every zero crossing of the force its slope is infinite, which 13.5 V cannot
drive through the coil's 18 mH (the coil's voltage is in
:mod:`acm_controller.core.coil_electrics`). This module plans currents the
supply can follow, so that the force *fundamental* keeps its amplitude and
phase.

Method (:func:`design_drive` once per estimate, then :func:`drive_window`)
--------------------------------------------------------------------------
1. **Smooth split.** Both coils share the force with a parameter ``b`` [N]
   (:mod:`acm_controller.core.shaping`), so that Eq. 13 still gives exactly
   ``f_c`` (no distortion) but the currents are smooth at the force's zero
   crossings. Two splits are searched, over one steady-state period of the
   request at the predicted gaps:

   * ``smooth``: ``I_1^2 / g_1^2 = (sqrt(f^2 + b^2) + f) / (2 k_m)``,
     ``I_2^2 / g_2^2 = (sqrt(f^2 + b^2) - f) / (2 k_m)`` -- the least extra
     current, tried first;
   * ``flux``: a bias flux, ``I_{1,2} / g_{1,2} = (4 b +- f) / (4 sqrt(k_m b))``
     -- sinusoidal coil fluxes, the least voltage at high frequency.

   The first split with a ``b`` that keeps both coils' required voltage within
   ``(1 - margin) V_s`` (and I_max and the stiffness limit) wins, with the
   smallest such ``b`` (geometric search, then bisection): more ``b`` costs
   resistive voltage, heat and negative stiffness.
2. **Voltage feed-forward.** The voltage of each sample step is computed
   exactly for the planned current (the flux ODE ``dlambda/dt = v - R lambda
   / L(g)`` solved over the step) and sent with the currents: the amplifier
   adds it to its current loop, whose own error then stays near zero.
3. **Supply-limited requests.** When no split fits, the split with the lowest
   peak voltage is kept, the margin is given up (the plan may use the whole
   supply), the current is planned as the fastest voltage-limited tracking of
   the shaped command (a clipped dead-beat on the flux), and the request
   phasor of each order is pre-distorted by a complex factor, found by a
   secant iteration on this model, until the fundamental of the force the
   planned trajectory produces (Eq. 13 at the predicted gaps) equals the
   target in amplitude and phase. The price is harmonic distortion: at 100 Hz
   and 50 N an exact sinusoidal force needs about 16 V (flux split; 17 V
   smooth), and the pre-distorted one has about 10 % THD at 13.5 V
   (``acm_tools.drive_study.drive_table``). Where even that cannot reach the target (12 V,
   100 Hz, 50 N) the design says ``saturated`` and the fundamental falls short.

The planned trajectory never asks for more than the planning voltage, so an
amplifier that adds the feed-forward follows it with its current loop idle:
within the supply the result does not depend on the loop gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from acm_controller.core.coil_electrics import (
    coil_step_coefficients,
    coil_step_voltage,
    plan_voltage_limited,
)
from acm_controller.core.errors import InputError
from acm_controller.core.force import (
    CrankReference,
    ForcePhasors,
    common_period_s,
    harmonic_sum,
)
from acm_controller.core.shaping import (
    MODES,
    effective_bias_current,
    force_scale_limit,
    shape_currents,
    split_currents,
)
from acm_model.actuator import (
    coil_gaps,
    coil_inductance,
    magnetic_stiffness_bound,
    maxwell_force,
    runner_stiffness_eq14,
)
from acm_model.params import ActuatorParams, MountParams

__all__ = [
    'DriveDesign',
    'DriveOptions',
    'DriveWindow',
    'design_drive',
    'drive_window',
]

_CORRECTION_TOL = 3e-3
_MAX_CORRECTION_STEPS = 10


@dataclass(frozen=True)
class DriveOptions:
    """How force requests become coil commands (the controller's settings, in one value).

    Attributes
    ----------
    mode : str
        Current shaping mode, one of :data:`acm_controller.core.shaping.MODES`.
    precompensation : bool
        Plan supply-feasible currents with voltage feed-forward (this module);
        False sends the raw shaped currents and no feed-forward.
    supply_voltage_v : float
        Amplifier supply V_s [V].
    voltage_margin : float
        Fraction of the supply kept free for the amplifier's current loop [1].
    bias_current_a : float
        Requested bias current of ``bias`` mode [A].
    bias_stiffness_fraction : float
        Magnetic stiffness allowed at the bias point, fraction of the runner's [1].
    stiffness_fraction : float
        Largest magnetic stiffness along the waveform, fraction of the runner's [1].
    delay_s : float
        Extra group delay to compensate (amplifier current-loop lag) [s].
    runner_deviation_m : float
        The stiffness limit holds with the runner anywhere within this distance
        of its prediction [m] (the controller sets it from the sensed runner;
        the sensed orders off the design period add their amplitude to it).
    """

    mode: str = 'shaped'
    precompensation: bool = True
    supply_voltage_v: float = 13.5
    voltage_margin: float = 0.1
    bias_current_a: float = 1.5
    bias_stiffness_fraction: float = 0.25
    stiffness_fraction: float = 0.8
    delay_s: float = 0.0
    runner_deviation_m: float = 0.0

    @property
    def voltage_limit_v(self) -> float:
        """Voltage the planned currents may use, ``(1 - margin) V_s`` [V]."""
        return self.supply_voltage_v * (1.0 - self.voltage_margin)


@dataclass(frozen=True)
class DriveDesign:
    """Steady-state choices for one estimate: force scale, smoothing, fundamental correction.

    Attributes
    ----------
    mode : str
        Shaping mode.
    orders : tuple of float
        Engine orders the correction applies to [1].
    force_scale : float
        Factor on the requested force that fits I_max and the stiffness limit [1].
    split : str
        ``'smooth'`` or ``'flux'`` (see :mod:`acm_controller.core.shaping`).
    smoothing_n : float
        Parameter b of the split [N] (0 without pre-compensation: Eqs. 17-18).
    correction : tuple of complex
        Factor per order on the request phasor that makes the force
        fundamental of the supply-limited trajectory right [1] (1 when the
        supply suffices).
    reference_amplitude_n : float
        Peak of the scaled request, the amplitude ``naive`` mode sizes for [N].
    bias_current_a : float
        Bias current of ``bias`` mode after its limits [A].
    required_voltage_v : float
        Peak coil voltage the exact (unlimited) waveform needs [V].
    planning_voltage_v : float
        Voltage the planned currents may use [V]: ``(1 - margin) V_s``, or the
        whole supply when the request is supply-limited.
    supply_limited : bool
        True when no split fits ``(1 - margin) V_s``.
    saturated : bool
        True when the force was scaled down or the fundamental could not be
        corrected within 2 %.
    fundamental_error : float
        ``max_k |achieved_k / target_k - 1|`` of the planned trajectory [1].
    """

    mode: str
    orders: tuple[float, ...]
    force_scale: float
    split: str
    smoothing_n: float
    correction: tuple[complex, ...]
    reference_amplitude_n: float
    bias_current_a: float
    required_voltage_v: float
    planning_voltage_v: float
    supply_limited: bool
    saturated: bool
    fundamental_error: float


@dataclass(frozen=True)
class DriveWindow:
    """Coil commands for one window.

    Attributes
    ----------
    time_ns : numpy.ndarray of int64
        Sample times [ns].
    crank_angle_rad : numpy.ndarray
        Predicted 720-deg crank angle at the sample times [rad].
    force_n : numpy.ndarray
        Intended actuator force the currents are shaped for, after limits
        and gain (at ``t + delay``) [N].
    runner_m : numpy.ndarray
        Predicted relative runner displacement for that force [m].
    current_1_a, current_2_a : numpy.ndarray
        Coil current commands in ``[0, I_max]`` [A].
    voltage_1_v, voltage_2_v : numpy.ndarray
        Voltage feed-forward per sample step [V]; empty without pre-compensation.
    saturated : bool
        The design or this window limited the force.
    supply_limited : bool
        The planned voltage hit the planning limit in this window.
    clipped_samples : int
        Samples clamped to ``[0, I_max]``.
    """

    time_ns: np.ndarray
    crank_angle_rad: np.ndarray
    force_n: np.ndarray
    runner_m: np.ndarray
    current_1_a: np.ndarray
    current_2_a: np.ndarray
    voltage_1_v: np.ndarray
    voltage_2_v: np.ndarray
    saturated: bool
    supply_limited: bool
    clipped_samples: int


def _period_grid(phasors: ForcePhasors, rate: float) -> tuple[np.ndarray, float, int]:
    period = common_period_s(phasors.orders, phasors.speed_rad_s)
    n = max(math.ceil(period * rate), 32)
    dt = period / n
    theta = phasors.speed_rad_s * dt * np.arange(2 * n + 1)
    return theta, dt, n


@dataclass(frozen=True)
class _CoilSteps:
    """Per-step flux coefficients of both coils over a fixed runner trajectory."""

    ind1: np.ndarray
    e1: np.ndarray
    k1: np.ndarray
    ind2: np.ndarray
    e2: np.ndarray
    k2: np.ndarray

    @classmethod
    def of(cls, actuator: ActuatorParams, runner: np.ndarray, rate: float) -> _CoilSteps:
        g1, g2 = coil_gaps(actuator, runner)
        e1, k1 = coil_step_coefficients(actuator, g1, 1.0 / rate)
        e2, k2 = coil_step_coefficients(actuator, g2, 1.0 / rate)
        return cls(coil_inductance(actuator, g1), e1, k1, coil_inductance(actuator, g2), e2, k2)

    def peak_voltage(self, i1: np.ndarray, i2: np.ndarray) -> float:
        lam1, lam2 = self.ind1 * i1, self.ind2 * i2
        v1 = (lam1[1:] - lam1[:-1] * self.e1) / self.k1
        v2 = (lam2[1:] - lam2[:-1] * self.e2) / self.k2
        return max(float(np.max(np.abs(v1))), float(np.max(np.abs(v2))))


def _split_voltage(
    actuator: ActuatorParams,
    force: np.ndarray,
    runner: np.ndarray,
    split: str,
    b: float,
    steps: _CoilSteps,
    k_limit: float,
    deviation_m: float,
) -> tuple[float, bool, bool]:
    """Peak required voltage of a split over one period; whether it fits I_max; and k_limit."""
    i1, i2 = split_currents(actuator, force, runner, split=split, smoothing_n=b)
    fits_current = max(float(np.max(i1)), float(np.max(i2))) <= actuator.max_current_a
    fits_stiffness = (
        float(np.max(magnetic_stiffness_bound(actuator, i1, i2, runner, deviation_m))) <= k_limit
    )
    return steps.peak_voltage(i1, i2), fits_current, fits_stiffness


def _required_voltage(
    actuator: ActuatorParams,
    mount: MountParams,
    mode: str,
    force: np.ndarray,
    runner: np.ndarray,
    rate: float,
    *,
    bias_a: float,
    reference_n: float,
) -> float:
    sc = shape_currents(
        actuator,
        mount,
        force,
        runner,
        mode=mode,
        force_scale=1.0,
        bias_current_a=max(bias_a, 1e-9),
        bias_stiffness_fraction=0.999,
        stiffness_fraction=1e9,
        reference_amplitude_n=reference_n,
    )
    g1, g2 = coil_gaps(actuator, runner)
    v1 = coil_step_voltage(actuator, sc.current_1_a, g1, sample_rate_hz=rate)
    v2 = coil_step_voltage(actuator, sc.current_2_a, g2, sample_rate_hz=rate)
    return max(float(np.max(np.abs(v1))), float(np.max(np.abs(v2))))


def _choose_split(
    actuator: ActuatorParams,
    mount: MountParams,
    force: np.ndarray,
    runner: np.ndarray,
    rate: float,
    options: DriveOptions,
    previous: DriveDesign | None,
) -> tuple[str, float, float, bool]:
    """The split and its smallest b within the planning voltage.

    Returns ``(split, b, peak voltage, supply_limited)``. The smooth split
    (least current) is tried first, then the flux split (least voltage); when
    neither fits, the candidate with the lowest peak voltage is returned. A
    previous design's choice is checked first (a few evaluations instead of
    a search).
    """
    peak = float(np.max(np.abs(force)))
    limit = options.voltage_limit_v
    steps = _CoilSteps.of(actuator, runner, rate)
    k_limit = options.stiffness_fraction * runner_stiffness_eq14(mount) * (1.0 + 1e-9)
    floors = {'smooth': 0.0, 'flux': 0.25 * peak}

    def fits(split: str, b: float) -> tuple[bool, float]:
        volts, ok_i, ok_k = _split_voltage(
            actuator, force, runner, split, b, steps, k_limit, options.runner_deviation_m
        )
        return volts <= limit and ok_i and ok_k, volts

    def smallest(split: str, lo: float, hi: float) -> tuple[str, float, float, bool]:
        # hi fits, lo does not (or is the floor): bisect.
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            if fits(split, mid)[0]:
                hi = mid
            else:
                lo = mid
        return split, hi, fits(split, hi)[1], False

    if previous is not None and previous.mode == 'shaped' and previous.smoothing_n > 0.0:
        split, b = previous.split, max(previous.smoothing_n, floors[previous.split])
        ok_b, volts = fits(split, b)
        if previous.supply_limited and not ok_b:
            return split, b, volts, True
        smooth_excluded = split == 'flux' and not any(
            fits('smooth', peak * q)[0] for q in (0.1, 0.3, 1.0)
        )
        if not previous.supply_limited and (split == 'smooth' or smooth_excluded):
            if ok_b:
                below = max(b / 1.05, floors[split])
                if below >= b:
                    return split, b, volts, False
                if not fits(split, below)[0]:
                    return smallest(split, below, b)
            else:
                for _ in range(6):
                    above = b * 1.1
                    if fits(split, above)[0]:
                        return smallest(split, b, above)
                    b = above
    candidates = []
    for split, grid in (
        ('smooth', peak * np.geomspace(1e-3, 5.0, 40)),
        ('flux', peak * np.geomspace(0.25, 2.0, 24)),
    ):
        results = [
            _split_voltage(
                actuator,
                force,
                runner,
                split,
                float(b),
                steps,
                k_limit,
                options.runner_deviation_m,
            )
            for b in grid
        ]
        for j, (volts, ok_i, ok_k) in enumerate(results):
            if ok_i and ok_k and volts <= limit:
                if j == 0:
                    return split, float(grid[0]), volts, False
                return smallest(split, float(grid[j - 1]), float(grid[j]))
        # Supply-limited candidates need only fit I_max: the stiffness limit is then met by
        # scaling the (pre-distorted) request down in design_drive.
        candidates += [
            (volts, split, float(b))
            for (volts, ok_i, _), b in zip(results, grid, strict=True)
            if ok_i
        ]
    if not candidates:
        return 'smooth', 0.0, math.inf, True
    volts, split, b = min(candidates)
    return split, b, volts, True


def _planned_fundamental(
    actuator: ActuatorParams,
    mount: MountParams,
    target: ForcePhasors,
    request: np.ndarray,
    theta: np.ndarray,
    n: int,
    dt: float,
    split: str,
    b: float,
    limit_v: float,
    options: DriveOptions,
) -> tuple[np.ndarray, float]:
    """Per-order force fundamental of the voltage-limited plan of a request, and its I_max fit."""
    force = harmonic_sum(target.orders, request, theta)
    runner = target.runner_at(theta, design_period_only=True)
    sc = shape_currents(
        actuator,
        mount,
        force,
        runner,
        mode='shaped',
        smoothing_n=b,
        split=split,
        force_scale=1.0,
        stiffness_fraction=options.stiffness_fraction,
    )
    g1, g2 = coil_gaps(actuator, runner)
    rate = 1.0 / dt
    i1, _, _ = plan_voltage_limited(
        actuator, sc.current_1_a, g1, sample_rate_hz=rate, voltage_limit_v=limit_v
    )
    i2, _, _ = plan_voltage_limited(
        actuator, sc.current_2_a, g2, sample_rate_hz=rate, voltage_limit_v=limit_v
    )
    seg = slice(n, 2 * n)
    f = maxwell_force(actuator, i1[seg], i2[seg], runner[seg])
    comps = np.array([2.0 * np.mean(f * np.exp(-1j * k * theta[seg])) for k in target.orders])
    fit = force_scale_limit(
        actuator,
        mount,
        force[:n],
        runner[:n],
        mode='shaped',
        runner_from_force_m=np.zeros(n),
        smoothing_n=b,
        split=split,
        stiffness_fraction=options.stiffness_fraction,
        runner_deviation_m=options.runner_deviation_m,
    )
    return comps, fit


def _correct_fundamental(
    actuator: ActuatorParams,
    mount: MountParams,
    target: ForcePhasors,
    theta: np.ndarray,
    n: int,
    dt: float,
    split: str,
    b: float,
    limit_v: float,
    options: DriveOptions,
    start: np.ndarray,
) -> tuple[np.ndarray, float, float]:
    """Secant iteration (in log) on the request phasors: (correction, error, request fit)."""
    goal = target.actuator_n
    live = np.abs(goal) > 1e-9 * max(float(np.max(np.abs(goal))), 1e-300)
    z = np.log(start.astype(complex))
    z_prev = y_prev = None
    err = math.inf
    fit = 1.0
    for _ in range(_MAX_CORRECTION_STEPS):
        comps, fit = _planned_fundamental(
            actuator, mount, target, goal * np.exp(z), theta, n, dt, split, b, limit_v, options
        )
        ratio = np.where(live, comps / np.where(live, goal, 1.0), 1.0)
        err = float(np.max(np.abs(ratio - 1.0)))
        if err < _CORRECTION_TOL:
            break
        y = np.log(ratio.astype(complex))
        step = y.copy()
        if z_prev is not None:
            dz = z - z_prev
            with np.errstate(divide='ignore', invalid='ignore'):
                slope = np.where(np.abs(dz) > 1e-9, (y - y_prev) / dz, 1.0)
            bad = ~np.isfinite(slope) | (slope.real < 0.1) | (np.abs(slope) > 3.0)
            slope = np.where(bad, 1.0, slope)
            step = y / slope
        z_prev, y_prev = z, y
        z = z - step
        z = np.clip(z.real, -0.7, 0.7) + 1j * np.clip(z.imag, -math.pi / 3, math.pi / 3)
    return np.exp(z), err, fit


def design_drive(
    actuator: ActuatorParams,
    mount: MountParams,
    phasors: ForcePhasors,
    *,
    options: DriveOptions,
    sample_rate_hz: float = 20000.0,
    previous: DriveDesign | None = None,
) -> DriveDesign:
    """Choose force scale, split, smoothing force and fundamental correction over one period.

    Parameters
    ----------
    actuator, mount : ActuatorParams, MountParams
        Tables 3 and 2.
    phasors : ForcePhasors
        The request (per-order actuator force and predicted runner motion).
    options : DriveOptions
        Mode, supply and limits.
    sample_rate_hz : float
        Command sample rate [Hz]; the period is sampled at least this finely.
    previous : DriveDesign, optional
        Design for the previous estimate; its correction warm-starts the iteration.

    Returns
    -------
    DriveDesign
        See the module docstring for the method.
    """
    if options.mode not in MODES:
        raise InputError(f'current shaping mode {options.mode!r} is not one of {", ".join(MODES)}')
    theta, dt, n = _period_grid(phasors, sample_rate_hz)
    one = slice(0, n + 1)
    # Sensed runner motion that does not repeat with the period is bounded, not planned.
    options = replace(
        options, runner_deviation_m=options.runner_deviation_m + phasors.sensed_envelope_m()
    )
    force = harmonic_sum(phasors.orders, phasors.actuator_n, theta)
    runner = phasors.runner_at(theta, design_period_only=True)
    from_force = harmonic_sum(phasors.orders, phasors.runner_from_force_m, theta)
    orders = tuple(float(k) for k in phasors.orders)
    ones = (1.0 + 0j,) * len(orders)
    bias = effective_bias_current(
        actuator,
        mount,
        requested_a=options.bias_current_a,
        stiffness_fraction=options.bias_stiffness_fraction,
    )
    peak = float(np.max(np.abs(force)))
    vlim = options.voltage_limit_v
    if peak <= 0.0:
        return DriveDesign(
            options.mode, orders, 1.0, 'smooth', 0.0, ones, 0.0, bias, 0.0, vlim, False, False, 0.0
        )
    scale = force_scale_limit(
        actuator,
        mount,
        force[:n],
        runner[:n],
        mode=options.mode,
        runner_from_force_m=from_force[:n],
        bias_current_a=bias,
        reference_amplitude_n=peak,
        stiffness_fraction=options.stiffness_fraction,
        runner_deviation_m=options.runner_deviation_m,
    )
    rate = 1.0 / dt
    if (
        previous is not None
        and previous.saturated
        and previous.orders == orders
        and options.mode == 'shaped'
        and options.precompensation
        and previous.force_scale > 1e-6
        and abs(previous.reference_amplitude_n / previous.force_scale / peak - 1.0) < 0.1
    ):
        # Start near what the previous design could make for about the same request (it
        # may grow by 2 % per design). A request that changed by more (a burst of bad
        # estimates ending) gets a fresh design: the old scale would hold it down for good.
        scale = min(scale, 1.02 * previous.reference_amplitude_n / peak)
    target = phasors.scaled(scale)
    t_force = scale * force
    t_runner = target.runner_at(theta, design_period_only=True)
    if options.mode != 'shaped' or not options.precompensation:
        volts = _required_voltage(
            actuator,
            mount,
            options.mode,
            t_force[one],
            t_runner[one],
            rate,
            bias_a=bias,
            reference_n=scale * peak,
        )
        limited = volts > vlim
        return DriveDesign(
            options.mode,
            orders,
            scale,
            'smooth',
            0.0,
            ones,
            scale * peak,
            bias,
            volts,
            options.supply_voltage_v if limited else vlim,
            limited,
            scale < 1.0 - 1e-9,
            0.0,
        )
    correction = np.ones(len(orders), dtype=complex)
    if previous is not None and previous.orders == orders and previous.mode == 'shaped':
        correction = np.asarray(previous.correction, dtype=complex)
    err = 0.0
    for _ in range(8):
        split, b, volts, limited = _choose_split(
            actuator, mount, t_force[one], t_runner[one], rate, options, previous
        )
        if not limited:
            correction = np.ones(len(orders), dtype=complex)
            err = 0.0
            break
        # No split fits the margin: use the whole supply and pre-distort the request.
        vlim = options.supply_voltage_v
        correction, err, fit = _correct_fundamental(
            actuator, mount, target, theta, n, dt, split, b, vlim, options, correction
        )
        if fit >= 1.0 and err <= 0.02:
            break
        # Beyond what the supply can make, or the pre-distorted request exceeds I_max or the
        # stiffness limit: shrink the target in steps and choose the split again for it.
        scale *= min(max(fit, 0.9), 0.999) if err <= 0.02 else 0.9
        if err > 0.02:
            correction = np.ones(len(orders), dtype=complex)
        target = phasors.scaled(scale)
        t_force = scale * force
        t_runner = target.runner_at(theta, design_period_only=True)
        previous = None
    saturated = scale < 1.0 - 1e-9 or err > 0.02
    return DriveDesign(
        'shaped',
        orders,
        scale,
        split,
        b,
        tuple(complex(c) for c in correction),
        scale * peak,
        bias,
        volts,
        vlim,
        limited,
        saturated,
        err,
    )


def drive_window(
    actuator: ActuatorParams,
    mount: MountParams,
    phasors: ForcePhasors,
    crank: CrankReference,
    design: DriveDesign,
    *,
    options: DriveOptions,
    start_ns: int,
    sample_rate_hz: float,
    n_samples: int,
    gain: np.ndarray | float | None = None,
    initial_currents_a: tuple[float, float] | None = None,
) -> DriveWindow:
    """Coil current commands and voltage feed-forward for one window.

    Parameters
    ----------
    actuator, mount : ActuatorParams, MountParams
        Tables 3 and 2.
    phasors : ForcePhasors
        The request for the current estimate.
    crank : CrankReference
        The crank angle and speed the phasors refer to.
    design : DriveDesign
        From :func:`design_drive` for these phasors.
    options : DriveOptions
        Mode, supply and limits (as given to :func:`design_drive`).
    start_ns : int
        Time of the first sample [ns].
    sample_rate_hz : float
        Sample rate [Hz].
    n_samples : int
        Number of samples.
    gain : array_like or float, optional
        Supervisor gain per sample in [0, 1]; default 1.
    initial_currents_a : (float, float), optional
        Coil currents at the first sample, when known from the previous
        window's plan; default the command's first sample.

    Returns
    -------
    DriveWindow
        Currents in ``[0, I_max]`` (and, with pre-compensation, the voltage
        feed-forward of each sample step, within ``(1 - margin) V_s``).
    """
    n = int(n_samples)
    rate = float(sample_rate_hz)
    g = np.broadcast_to(np.asarray(1.0 if gain is None else gain, dtype=float), (n,))
    g_ext = np.append(g, g[-1])
    target = phasors.scaled(design.force_scale)
    request = target.actuator_n * np.asarray(design.correction, dtype=complex)
    ahead = crank.angle_at(start_ns, n + 1, rate, advance_s=options.delay_s)
    force = harmonic_sum(target.orders, request, ahead)
    runner = target.runner_at(ahead)
    from_force = harmonic_sum(target.orders, target.runner_from_force_m, ahead)
    sc = shape_currents(
        actuator,
        mount,
        force,
        runner,
        mode=options.mode,
        runner_from_force_m=from_force,
        gain=g_ext,
        smoothing_n=design.smoothing_n,
        split=design.split,
        bias_current_a=options.bias_current_a,
        bias_stiffness_fraction=options.bias_stiffness_fraction,
        stiffness_fraction=options.stiffness_fraction,
        reference_amplitude_n=design.reference_amplitude_n,
        force_scale=1.0,
    )
    x = runner - (1.0 - g_ext) * from_force
    intended = harmonic_sum(target.orders, target.actuator_n, ahead) * g_ext
    supply_limited = False
    if options.precompensation:
        g1, g2 = coil_gaps(actuator, x)
        init = (None, None) if initial_currents_a is None else initial_currents_a
        i1, v1, l1 = plan_voltage_limited(
            actuator,
            sc.current_1_a,
            g1,
            sample_rate_hz=rate,
            voltage_limit_v=design.planning_voltage_v,
            initial_current_a=init[0],
        )
        i2, v2, l2 = plan_voltage_limited(
            actuator,
            sc.current_2_a,
            g2,
            sample_rate_hz=rate,
            voltage_limit_v=design.planning_voltage_v,
            initial_current_a=init[1],
        )
        i1, i2 = i1[:n], i2[:n]
        supply_limited = (l1 + l2) > 0
    else:
        i1, i2 = sc.current_1_a[:n], sc.current_2_a[:n]
        v1 = v2 = np.zeros(0)
    i_max = actuator.max_current_a
    return DriveWindow(
        time_ns=int(start_ns) + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64),
        crank_angle_rad=np.mod(crank.angle_at(start_ns, n, rate), 4.0 * math.pi),
        force_n=intended[:n],
        runner_m=x[:n],
        current_1_a=np.clip(i1, 0.0, i_max),
        current_2_a=np.clip(i2, 0.0, i_max),
        voltage_1_v=v1,
        voltage_2_v=v2,
        saturated=bool(design.saturated or sc.clipped_samples > 0),
        supply_limited=supply_limited,
        clipped_samples=sc.clipped_samples,
    )
