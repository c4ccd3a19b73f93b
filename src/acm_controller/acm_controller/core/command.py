"""Controller inputs and outputs: the estimate, the command window, their helpers (no ROS).

:class:`Estimate` mirrors ``acm_msgs/HarmonicEstimate``; :class:`CommandWindow`
is one ``acm_msgs/CoilCommand``: the coil currents or flux linkages a
controller plans for the amplifier over a window that starts at its
``start_time_ns``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from acm_controller.core.controller_settings import ControllerSettings
from acm_controller.core.drive import DriveDesign, DriveOptions, design_drive, drive_window
from acm_controller.core.force import (
    CrankReference,
    ForcePhasors,
)
from acm_model.params import ActuatorParams, MountParams
from acm_model.status import EstimateStatus

__all__ = [
    'STATUS_NAMES',
    'CommandWindow',
    'Estimate',
    'build_command',
    'cached_design',
    'design_is_reusable',
    'initial_currents_from',
    'sample_index',
    'zero_command',
]

STATUS_NAMES = tuple(s.name for s in sorted(EstimateStatus))
"""Names of ``acm_msgs/HarmonicEstimate`` ``STATUS_*`` codes, by code."""


@dataclass(frozen=True)
class Estimate:
    """One harmonic estimate (mirrors ``acm_msgs/HarmonicEstimate``).

    Attributes
    ----------
    stamp_ns : int
        Time the estimate refers to [ns].
    valid : bool
        True only when every field may be used.
    status : str or int
        Status name (``'OK'``, ``'SYNCING'``, ...) or ``STATUS_*`` code.
    crank_angle_rad : float
        720-deg cycle crank angle at the stamp [rad], 0..4 pi.
    speed_rad_s : float
        Mean crank speed [rad/s].
    orders : tuple of float
        Engine orders [1].
    amplitude_n, phase_rad : tuple of float
        Chassis-force harmonic per order, ``A_k cos(k theta + phi_k)`` [N], [rad].
    speed_amplitude_rad_s, speed_phase_rad : tuple of float
        Crank-speed harmonic per order, the same convention [rad/s], [rad]; empty when
        the estimator does not send them (then the crank prediction has no ripple).
    """

    stamp_ns: int
    valid: bool
    status: str | int = 'OK'
    crank_angle_rad: float = 0.0
    speed_rad_s: float = 0.0
    orders: tuple[float, ...] = ()
    amplitude_n: tuple[float, ...] = ()
    phase_rad: tuple[float, ...] = ()
    speed_amplitude_rad_s: tuple[float, ...] = ()
    speed_phase_rad: tuple[float, ...] = ()

    @property
    def status_name(self) -> str:
        """The status as a name (codes are mapped with :data:`STATUS_NAMES`)."""
        if isinstance(self.status, str):
            return self.status
        code = int(self.status)
        return STATUS_NAMES[code] if 0 <= code < len(STATUS_NAMES) else f'STATUS_{code}'

    def problem(self) -> str:
        """Why this estimate cannot be used, or ``''`` when it can."""
        if not self.valid:
            return self.status_name
        if not (math.isfinite(self.crank_angle_rad) and math.isfinite(self.speed_rad_s)):
            return 'non-finite crank angle or speed'
        if self.speed_rad_s <= 0.0:
            return f'crank speed {self.speed_rad_s!r} rad/s'
        n = len(self.orders)
        if len(self.amplitude_n) != n or len(self.phase_rad) != n:
            return 'orders, amplitudes and phases differ in length'
        values = [*self.orders, *self.amplitude_n, *self.phase_rad]
        if not all(math.isfinite(v) for v in values):
            return 'non-finite amplitude or phase'
        if any(a < 0.0 for a in self.amplitude_n) or any(k <= 0.0 for k in self.orders):
            return 'negative amplitude or order'
        ripple = (self.speed_amplitude_rad_s, self.speed_phase_rad)
        if any(len(r) not in (0, n) for r in ripple) or len(ripple[0]) != len(ripple[1]):
            return 'speed harmonics and orders differ in length'
        if not all(math.isfinite(v) for v in (*ripple[0], *ripple[1])):
            return 'non-finite speed harmonic'
        if any(a < 0.0 for a in ripple[0]):
            return 'negative speed harmonic'
        return ''

    def speed_ripple(self) -> tuple[tuple[float, ...], tuple[complex, ...]]:
        """``(orders, S_k)``: the crank-speed harmonics as phasors [rad/s] (empty: none)."""
        if not self.speed_amplitude_rad_s:
            return (), ()
        return tuple(float(k) for k in self.orders), tuple(
            a * complex(math.cos(p), math.sin(p))
            for a, p in zip(self.speed_amplitude_rad_s, self.speed_phase_rad, strict=True)
        )


@dataclass(frozen=True)
class CommandWindow:
    """Coil commands for an upcoming window (mirrors ``acm_msgs/CoilCommand``).

    Attributes
    ----------
    start_time_ns : int
        Time of the first sample [ns]; sample i at ``start + i / rate``.
    sample_rate_hz : float
        Sample rate [Hz].
    current_1_a, current_2_a : numpy.ndarray
        Coil 1 (+x) and coil 2 (-x) current commands, in ``[0, I_max]`` [A].
    voltage_ff_1_v, voltage_ff_2_v : numpy.ndarray
        Voltage feed-forward per sample step [V]; empty without pre-compensation.
    enable : bool
        False: the amplifier must drive zero current.
    mode : str
        ``flux``, ``shaped``, ``naive``, ``bias`` or ``fxlms``.
    force_amplitude_n : float
        Amplitude of the intended actuator force fundamental (first cancelled
        order, after limits, times the gain at the first sample) [N].
    force_phase_rad : float
        Its phase, ``f_c = A cos(k theta + phase)`` with theta the crank angle [rad].
    saturated : bool
        The request was limited by I_max, the stiffness limit or the supply.
    reason : str
        Diagnostics: why the output is what it is.
    supply_limited : bool
        No split fitted the supply margin (fundamental pre-distorted, see drive).
    force_scale : float
        Factor the request was scaled by to fit the limits [1].
    split : str
        Coil split of ``shaped`` mode (``smooth`` or ``flux``), ``''`` otherwise.
    smoothing_n : float
        Its parameter b [N].
    gain : float
        Supervisor gain at the first sample [1].
    planned_runner_m : numpy.ndarray
        Runner motion x_r the window plans for, per sample [m] (not sent to the
        amplifier; the runner sensing compares it with the sensed runner);
        empty for a zero window.
    flux_1_wb, flux_2_wb : numpy.ndarray
        Flux-linkage references of a flux window [Wb] (the currents are then
        the planned ones); empty for a current window.
    limit : str
        What limited the force: '' or ``supply``, ``current``, ``travel``,
        ``stiffness`` (current drive: I_max or the stiffness limit).
    """

    start_time_ns: int
    sample_rate_hz: float
    current_1_a: np.ndarray
    current_2_a: np.ndarray
    voltage_ff_1_v: np.ndarray
    voltage_ff_2_v: np.ndarray
    enable: bool
    mode: str
    force_amplitude_n: float
    force_phase_rad: float
    saturated: bool
    reason: str
    supply_limited: bool = False
    force_scale: float = 1.0
    split: str = ''
    smoothing_n: float = 0.0
    gain: float = 0.0
    planned_runner_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    flux_1_wb: np.ndarray = field(default_factory=lambda: np.zeros(0))
    flux_2_wb: np.ndarray = field(default_factory=lambda: np.zeros(0))
    limit: str = ''

    def __post_init__(self) -> None:
        for name in (
            'current_1_a',
            'current_2_a',
            'voltage_ff_1_v',
            'voltage_ff_2_v',
            'planned_runner_m',
            'flux_1_wb',
            'flux_2_wb',
        ):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def end_time_ns(self) -> int:
        """Time just after the last sample [ns]."""
        return self.start_time_ns + round(self.current_1_a.size * 1e9 / self.sample_rate_hz)

    def sample_times_ns(self) -> np.ndarray:
        """Sample times [ns] (int64)."""
        i = np.arange(self.current_1_a.size)
        return self.start_time_ns + np.round(i * (1e9 / self.sample_rate_hz)).astype(np.int64)


def _same_orders(a: np.ndarray, b: np.ndarray) -> bool:
    """The same orders (to rounding; the usual case, identical arrays, is decided at once)."""
    if a.shape != b.shape:
        return False
    return bool(np.array_equal(a, b) or np.allclose(a, b))


def design_is_reusable(
    old: ForcePhasors,
    new: ForcePhasors,
    *,
    amplitude_tol: float = 0.02,
    speed_tol: float = 0.02,
    phase_tol_rad: float = 0.01,
    runner_tol_m: float = 10e-6,
) -> bool:
    """True when a drive design for ``old`` serves ``new`` (same problem, shifted in time).

    The design is invariant to a common time shift (order k rotates by
    ``k alpha``); it is kept when the magnitudes and the speed moved less than
    the tolerances and the sensed runner correction by less than
    ``runner_tol_m`` per order, which saves the per-estimate search when the
    engine runs steadily.
    """
    if not _same_orders(old.orders, new.orders):
        return False
    if not _same_orders(old.sensed_orders, new.sensed_orders):
        return False
    if (
        new.sensed_runner_m.size
        and float(np.max(np.abs(new.sensed_runner_m - old.sensed_runner_m))) > runner_tol_m
    ):
        return False
    if abs(new.speed_rad_s / old.speed_rad_s - 1.0) > speed_tol:
        return False
    a_old, a_new = np.abs(old.actuator_n), np.abs(new.actuator_n)
    if np.any(np.abs(a_new - a_old) > amplitude_tol * max(float(np.max(a_old)), 1e-12)):
        return False
    live = (a_old > 0) & (a_new > 0)
    if np.count_nonzero(live) <= 1:
        return True
    ratio = new.actuator_n[live] / old.actuator_n[live]
    k = old.orders[live]
    alpha = np.angle(ratio[0]) / k[0]
    resid = np.angle(ratio * np.exp(-1j * k * alpha))
    return bool(np.all(np.abs(resid) < phase_tol_rad))


def cached_design(
    actuator: ActuatorParams,
    mount: MountParams,
    phasors: ForcePhasors,
    settings: ControllerSettings,
    *,
    previous: DriveDesign | None,
    previous_for: ForcePhasors | None,
    options: DriveOptions | None = None,
) -> DriveDesign:
    """The previous drive design when it still serves ``phasors``, else a new one.

    ``options`` default to the settings' (the controller passes its own with
    the sensed runner margin; it drops ``previous_for`` when that changes).
    """
    if (
        previous is not None
        and previous_for is not None
        and design_is_reusable(previous_for, phasors)
    ):
        return previous
    return design_drive(
        actuator,
        mount,
        phasors,
        options=settings.drive_options() if options is None else options,
        sample_rate_hz=settings.sample_rate_hz,
        previous=previous,
    )


def zero_command(
    start_ns: int,
    *,
    n_samples: int,
    sample_rate_hz: float,
    mode: str,
    voltages: bool,
    reason: str,
) -> CommandWindow:
    """A window of zero currents with ``enable`` false."""
    z = np.zeros(n_samples)
    v = z if voltages else np.zeros(0)
    return CommandWindow(
        int(start_ns), float(sample_rate_hz), z, z, v, v, False, mode, 0.0, 0.0, False, reason
    )


def build_command(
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
    gain: np.ndarray,
    mode: str,
    reason: str,
    initial_currents_a: tuple[float, float] | None = None,
) -> CommandWindow:
    """One :class:`CommandWindow` from a design (shared by the controller and the FxLMS peer)."""
    dw = drive_window(
        actuator,
        mount,
        phasors,
        crank,
        design,
        options=options,
        start_ns=start_ns,
        sample_rate_hz=sample_rate_hz,
        n_samples=n_samples,
        gain=gain,
        initial_currents_a=initial_currents_a,
    )
    c0 = complex(phasors.actuator_n[0]) * design.force_scale
    on = gain > 0.0  # zero current wherever the supervisor says zero, whatever the plan
    notes = [] if reason == 'ok' else [reason]
    if design.force_scale < 1.0 - 1e-9:
        notes.insert(
            0, f'force limited to {100 * design.force_scale:.0f} % by I_max or the stiffness limit'
        )
    if design.supply_limited:
        if design.fundamental_error > 0.02:
            notes.append(f'supply-limited: fundamental {100 * design.fundamental_error:.0f} % off')
        else:
            notes.append(
                'supply-limited: fundamental pre-distorted'
                if design.mode == 'shaped'
                else 'supply-limited'
            )
    if dw.clipped_samples:
        notes.append(f'{dw.clipped_samples} samples clamped to [0, I_max]')
    return CommandWindow(
        start_time_ns=int(start_ns),
        sample_rate_hz=float(sample_rate_hz),
        current_1_a=dw.current_1_a * on,
        current_2_a=dw.current_2_a * on,
        voltage_ff_1_v=dw.voltage_1_v,
        voltage_ff_2_v=dw.voltage_2_v,
        enable=bool(np.any(on)),
        mode=mode,
        force_amplitude_n=abs(c0) * float(gain[0]),
        force_phase_rad=float(np.angle(c0)),
        saturated=dw.saturated,
        reason='; '.join(notes) or 'ok',
        supply_limited=design.supply_limited,
        force_scale=design.force_scale,
        split=design.split if design.mode == 'shaped' else '',
        smoothing_n=design.smoothing_n,
        gain=float(gain[0]),
        planned_runner_m=dw.runner_m,
        limit='stiffness'
        if design.force_scale < 1.0 - 1e-9
        else ('supply' if design.saturated else ''),
    )


def initial_currents_from(
    window: CommandWindow | None, start_ns: int
) -> tuple[float, float] | None:
    """Planned currents of an earlier window at ``start_ns``, when it covers that sample."""
    if window is None or window.current_1_a.size == 0 or not window.enable:
        return None
    i = sample_index(window, start_ns)
    if i is None:
        return None
    return float(window.current_1_a[i]), float(window.current_2_a[i])


def sample_index(window: CommandWindow, t_ns: int) -> int | None:
    """Index of the sample of ``window`` at ``t_ns``, when one lies exactly there."""
    pos = (int(t_ns) - window.start_time_ns) * window.sample_rate_hz / 1e9
    i = round(pos)
    if abs(pos - i) > 1e-6 or not 0 <= i < window.current_1_a.size:
        return None
    return i
