"""The streaming feed-forward controller: estimates in, coil command windows out (no ROS).

One :class:`Controller` composes the pieces of this package:

1. :mod:`~acm_controller.core.force`: the actuator force that cancels each
   estimated chassis-force harmonic through T_yc (Eq. 24) and the predicted
   runner motion, as phasors referenced to the crank angle;
2. the drive, chosen once per estimate over a steady-state period:
   :mod:`~acm_controller.core.flux_drive` (mode ``flux``, the default): the
   coils' flux linkages with a smooth hand-over, the force scale within the
   supply, I_max and the runner travel, no negative stiffness to respect; or
   :mod:`~acm_controller.core.shaping` and :mod:`~acm_controller.core.drive`
   (current drive: ``shaped`` = Eqs. 17-18, ``naive``, ``bias``): the force
   scale within I_max and the stiffness limit, the coil current split and
   the voltage feed-forward within the supply;
3. :mod:`~acm_controller.core.supervisor`: enable, ramps and the watchdog,
   applied sample by sample;
4. :mod:`~acm_controller.core.runner_sense`: the runner sensed from the
   amplifier's own coil voltages and currents (:meth:`Controller.on_coil_sense`):
   the runner motion the model misses is learned into the plan, and the
   stiffness limit holds with a margin for what is still missed; the force
   amplitude rises at most ``force_rise_n_per_s``.

Timing: the estimate stamped ``t_s`` carries the crank angle at ``t_s``. A
window starting later (one block of pipeline latency, typically) is phased by
predicting the crank angle forward with the speed, so the latency costs no
phase. Windows are longer than a block (30 ms by default against 10 ms
blocks): the amplifier replaces an older window by a newer one from its start
time on, and a late message leaves it the tail of the previous window, which
the watchdog envelope fades to zero by ``t_v + watchdog_s``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from acm_controller.core.drive import DriveDesign, DriveOptions, design_drive, drive_window
from acm_controller.core.errors import ControllerError, InputError
from acm_controller.core.flux_drive import FluxDesign, design_flux_drive, flux_window
from acm_controller.core.force import (
    MIN_SAMPLE_RATE_HZ,
    CrankReference,
    ForcePhasors,
    anti_vibration_phasors,
)
from acm_controller.core.runner_sense import RunnerSensing
from acm_controller.core.shaping import MODES
from acm_controller.core.supervisor import Supervisor
from acm_model.actuator import runner_stiffness_eq14
from acm_model.errors import ParameterError
from acm_model.params import ActuatorParams, MountParams, load_actuator_params, load_mount_params
from acm_model.settings import setting
from acm_model.status import EstimateStatus

__all__ = [
    'CONTROL_MODES',
    'STATUS_NAMES',
    'CommandCore',
    'CommandWindow',
    'Controller',
    'ControllerSettings',
    'Estimate',
    'build_command',
    'cached_design',
    'design_is_reusable',
    'initial_currents_from',
    'sample_index',
    'zero_command',
]

_DEVIATION_TOL_M = 5e-6
"""A wider sensed stiffness margin by more than this makes a new drive design [m]."""

_DEVIATION_RELAX_M = 5e-6
"""A narrower one by more than this does [m] (fewer designs; the old one is the safer)."""

_ALARM_STIFFNESS = 0.25
"""A driven block no free runner fits alarms (runner on a pole) above this share of K_eq14.

The magnetic stiffness of the block's currents at the nominal gap: where the
magnet pulls with less than a quarter of the runner's restoring stiffness the
fits fail for want of current (the force taken down after an alarm), and
taking those for contact would hold the force down for good."""

CONTROL_MODES = ('flux', *MODES)
"""Drives of the controller: ``flux`` (flux drive) and the current drives of shaping.MODES."""

_LIMIT_NAMES = {'supply': 'the supply voltage', 'current': 'I_max', 'travel': 'the runner travel'}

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
    """

    stamp_ns: int
    valid: bool
    status: str | int = 'OK'
    crank_angle_rad: float = 0.0
    speed_rad_s: float = 0.0
    orders: tuple[float, ...] = ()
    amplitude_n: tuple[float, ...] = ()
    phase_rad: tuple[float, ...] = ()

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
        return ''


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
        for name in ('current_1_a', 'current_2_a', 'voltage_ff_1_v', 'voltage_ff_2_v',
                     'planned_runner_m', 'flux_1_wb', 'flux_2_wb'):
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


def _positive_orders(orders: tuple[float, ...], where: str) -> None:
    if len(orders) == 0:
        raise ParameterError(f'{where}orders must list at least one engine order')
    for k in orders:
        if isinstance(k, bool) or not isinstance(k, int | float) or not math.isfinite(k) or k <= 0:
            raise ParameterError(f'{where}orders must be numbers > 0, got {k!r}')


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of the feed-forward controller (one ROS parameter each, config/controller.yaml)."""

    enable: bool = setting(True, unit='', description=(
        'drive the coils; false ramps the force out over ramp_s and sends zero current'))
    mode: str = setting('flux', unit='', choices=CONTROL_MODES, description=(
        'drive: flux (flux linkage per coil with a smooth hand-over; needs an amplifier '
        'with flux windows) or a current drive: shaped (Eqs. 17-18), naive (half-wave '
        'sine) or bias (bias plus differential current)'))
    orders: tuple = setting((2.0,), unit='1', description=(
        'engine orders to cancel (2 = firing order of an inline 4); others are ignored'))
    window_s: float = setting(0.03, unit='s', low=0.005, high=1.0, description=(
        'length of each command window; longer than a block so windows overlap'))
    sample_rate_hz: float = setting(20000.0, unit='Hz', low=MIN_SAMPLE_RATE_HZ, high=200000.0,
                                    description='sample rate of the command arrays')
    ramp_s: float = setting(0.2, unit='s', low=0.0, high=10.0, description=(
        'ramp time of the force from zero to full and back (enable, disable, recovery)'))
    watchdog_s: float = setting(0.05, unit='s', low=0.001, high=10.0, description=(
        'output is zero when no valid estimate is newer than this'))
    watchdog_ramp_s: float = setting(0.02, unit='s', low=0.0, high=10.0, description=(
        'fade time of the watchdog and of an invalid estimate (<= watchdog_s)'))
    supply_voltage_v: float = setting(13.5, unit='V', low=1.0, high=1000.0,
                                      description='coil amplifier supply voltage')
    precompensation: bool = setting(True, unit='', description=(
        'plan supply-feasible currents and send the voltage feed-forward (shaped mode also '
        'smooths the split and corrects the fundamental)'))
    voltage_margin: float = setting(0.1, unit='1', low=0.0, high=0.5, description=(
        'current drives: fraction of the supply kept free for the amplifier current loop'))
    flux_voltage_margin: float = setting(0.03, unit='1', low=0.0, high=0.5, description=(
        'flux drive: fraction of the supply kept free for the amplifier flux loop (its '
        'feed-forward is exact, so the loop only corrects)'))
    flux_blend_s: float = setting(0.005, unit='s', low=0.0, high=0.02, description=(
        'flux drive: a new window is cross-faded from the previous one over this time '
        '(no flux step where the amplifier switches windows)'))
    travel_margin_m: float = setting(0.3e-3, unit='m', low=0.0, high=1.0e-3, description=(
        'flux drive: the planned runner, anywhere within the sensed deviation of its plan, '
        'stays this far from the end stops'))
    bias_current_a: float = setting(1.5, unit='A', low=0.0, low_exclusive=True, high=100.0,
                                    description='bias current of bias mode (limited, see next)')
    bias_stiffness_fraction: float = setting(0.25, unit='1', low=0.0, low_exclusive=True,
                                             high=0.9, description=(
        'bias mode: magnetic stiffness at the bias point, as a fraction of the runner '
        'stiffness K_c + A_c^2 / C_b'))
    stiffness_fraction: float = setting(1.05, unit='1', low=0.0, low_exclusive=True, high=2.0,
                                        description=(
        'largest magnetic negative stiffness along the waveform, as a fraction of the runner '
        'stiffness K_c + A_c^2 / C_b, with the runner anywhere within the sensed deviation '
        'margin of its plan (without runner sensing: at the plan; 0.65 there)'))
    delay_compensation_s: float = setting(0.0, unit='s', low=0.0, high=0.01, description=(
        'extra group delay compensated (amplifier current-loop lag), on top of the half '
        'command sample of the zero-order hold, which is always compensated; the pipeline '
        'latency is compensated by the crank-angle prediction'))
    runner_sensing: bool = setting(True, unit='', description=(
        'sense the runner from the coils (/acm/coil_sense): learn the runner motion the '
        'model misses and hold the stiffness limit with a margin for the rest'))
    sensed_runner_orders: tuple = setting((0.0, 0.5, 1.0, 1.5, 2.0, 4.0), unit='1', description=(
        'engine orders of the learned runner correction (0 = static offset; multiples of '
        '0.25)'))
    runner_learning_s: float = setting(0.3, unit='s', low=0.01, high=100.0, description=(
        'time constant of the learning of the sensed runner motion'))
    deviation_margin: float = setting(0.8, unit='1', low=0.0, high=10.0, description=(
        'stiffness-limit margin: this times the largest runner motion the plan missed '
        'over deviation_hold_s'))
    deviation_fast_margin: float = setting(1.2, unit='1', low=0.0, high=10.0, description=(
        'stiffness-limit margin: this times the motion the plan missed in the last block '
        '(whichever margin is larger; reacts at once to a transient)'))
    deviation_hold_s: float = setting(1.0, unit='s', low=0.01, high=100.0, description=(
        'sensed time over which that largest missed motion is held'))
    deviation_prior_m: float = setting(150e-6, unit='m', low=0.0, high=1e-3, description=(
        'missed runner motion assumed until the runner has been sensed for deviation_hold_s'))
    force_rise_n_per_s: float = setting(250.0, unit='N/s', low=0.0, low_exclusive=True,
                                        high=1e6, description=(
        'fastest rise of the commanded force amplitude: a request that grows faster (a '
        'tip-in) is followed at this rate, so that the runner sensing keeps up'))
    mount_params_file: str = setting('', unit='', description=(
        "mount parameter YAML (Table 2 layout); '' = the shipped Table 2"))
    actuator_params_file: str = setting('', unit='', description=(
        "actuator parameter YAML (Table 3 layout); '' = the shipped Table 3"))

    def validate(self) -> None:
        """Cross-field rules; raises :class:`~acm_model.errors.ParameterError`."""
        _positive_orders(tuple(self.orders), '')
        sensed = tuple(self.sensed_runner_orders)
        for k in sensed:
            if isinstance(k, bool) or not isinstance(k, int | float) or not math.isfinite(k) \
                    or k < 0 or abs(4 * k - round(4 * k)) > 1e-9:
                raise ParameterError(
                    f'sensed_runner_orders must be multiples of 0.25 and >= 0, got {k!r}')
        if len(set(sensed)) != len(sensed) or len(sensed) > 16:
            raise ParameterError('sensed_runner_orders must be distinct, at most 16')
        if self.watchdog_ramp_s > self.watchdog_s:
            raise ParameterError(
                f'watchdog_ramp_s ({self.watchdog_ramp_s!r} s) must not exceed watchdog_s '
                f'({self.watchdog_s!r} s)')
        if round(self.window_s * self.sample_rate_hz) < 2:
            raise ParameterError(
                f'window_s = {self.window_s!r} s holds fewer than 2 samples at '
                f'{self.sample_rate_hz!r} Hz')

    @property
    def n_samples(self) -> int:
        """Samples per command window."""
        return round(self.window_s * self.sample_rate_hz)

    def drive_options(self) -> DriveOptions:
        """The shaping and drive options of these settings."""
        return DriveOptions(
            mode=self.mode, precompensation=self.precompensation,
            supply_voltage_v=self.supply_voltage_v, voltage_margin=self.voltage_margin,
            bias_current_a=self.bias_current_a,
            bias_stiffness_fraction=self.bias_stiffness_fraction,
            stiffness_fraction=self.stiffness_fraction,
            # The amplifier holds each command sample until the next (zero-order
            # hold, CoilCommand.msg): a group delay of half a sample, compensated
            # here, plus whatever extra lag the settings name.
            delay_s=self.delay_compensation_s + 0.5 / self.sample_rate_hz)


def design_is_reusable(
    old: ForcePhasors, new: ForcePhasors, *, amplitude_tol: float = 0.02,
    speed_tol: float = 0.02, phase_tol_rad: float = 0.01, runner_tol_m: float = 10e-6,
) -> bool:
    """True when a drive design for ``old`` serves ``new`` (same problem, shifted in time).

    The design is invariant to a common time shift (order k rotates by
    ``k alpha``); it is kept when the magnitudes and the speed moved less than
    the tolerances and the sensed runner correction by less than
    ``runner_tol_m`` per order, which saves the per-estimate search when the
    engine runs steadily.
    """
    if old.orders.shape != new.orders.shape or not np.allclose(old.orders, new.orders):
        return False
    if old.sensed_orders.shape != new.sensed_orders.shape or \
            not np.allclose(old.sensed_orders, new.sensed_orders):
        return False
    if new.sensed_runner_m.size and \
            float(np.max(np.abs(new.sensed_runner_m - old.sensed_runner_m))) > runner_tol_m:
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
    actuator: ActuatorParams, mount: MountParams, phasors: ForcePhasors,
    settings: ControllerSettings, *, previous: DriveDesign | None,
    previous_for: ForcePhasors | None, options: DriveOptions | None = None,
) -> DriveDesign:
    """The previous drive design when it still serves ``phasors``, else a new one.

    ``options`` default to the settings' (the controller passes its own with
    the sensed runner margin; it drops ``previous_for`` when that changes).
    """
    if previous is not None and previous_for is not None and \
            design_is_reusable(previous_for, phasors):
        return previous
    return design_drive(actuator, mount, phasors,
                        options=settings.drive_options() if options is None else options,
                        sample_rate_hz=settings.sample_rate_hz, previous=previous)


def zero_command(
    start_ns: int, *, n_samples: int, sample_rate_hz: float, mode: str, voltages: bool,
    reason: str,
) -> CommandWindow:
    """A window of zero currents with ``enable`` false."""
    z = np.zeros(n_samples)
    v = z if voltages else np.zeros(0)
    return CommandWindow(int(start_ns), float(sample_rate_hz), z, z, v, v, False, mode, 0.0, 0.0,
                         False, reason)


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
    dw = drive_window(actuator, mount, phasors, crank, design, options=options,
                      start_ns=start_ns, sample_rate_hz=sample_rate_hz, n_samples=n_samples,
                      gain=gain, initial_currents_a=initial_currents_a)
    c0 = complex(phasors.actuator_n[0]) * design.force_scale
    on = gain > 0.0  # zero current wherever the supervisor says zero, whatever the plan
    notes = [] if reason == 'ok' else [reason]
    if design.force_scale < 1.0 - 1e-9:
        notes.insert(0, f'force limited to {100 * design.force_scale:.0f} % by I_max or the '
                        'stiffness limit')
    if design.supply_limited:
        if design.fundamental_error > 0.02:
            notes.append(f'supply-limited: fundamental {100 * design.fundamental_error:.0f} % '
                         'off')
        else:
            notes.append('supply-limited: fundamental pre-distorted' if design.mode == 'shaped'
                         else 'supply-limited')
    if dw.clipped_samples:
        notes.append(f'{dw.clipped_samples} samples clamped to [0, I_max]')
    return CommandWindow(
        start_time_ns=int(start_ns), sample_rate_hz=float(sample_rate_hz),
        current_1_a=dw.current_1_a * on, current_2_a=dw.current_2_a * on,
        voltage_ff_1_v=dw.voltage_1_v, voltage_ff_2_v=dw.voltage_2_v,
        enable=bool(np.any(on)), mode=mode,
        force_amplitude_n=abs(c0) * float(gain[0]), force_phase_rad=float(np.angle(c0)),
        saturated=dw.saturated, reason='; '.join(notes) or 'ok',
        supply_limited=design.supply_limited, force_scale=design.force_scale,
        split=design.split if design.mode == 'shaped' else '',
        smoothing_n=design.smoothing_n, gain=float(gain[0]), planned_runner_m=dw.runner_m,
        limit='stiffness' if design.force_scale < 1.0 - 1e-9 else
        ('supply' if design.saturated else ''))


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


class CommandCore:
    """What both controllers share: the runner sensing, the design cache, the force slew.

    Subclasses set ``_settings`` (a :class:`ControllerSettings`), ``actuator``,
    ``mount``, ``_crank``, ``_design`` and ``_design_for``, and call
    :meth:`_init_sensing` in their constructor.
    """

    _settings: ControllerSettings
    actuator: ActuatorParams
    mount: MountParams
    _crank: CrankReference | None
    _design: DriveDesign | None
    _design_for: ForcePhasors | None

    _SENSING_FIELDS = ('runner_sensing', 'sensed_runner_orders', 'runner_learning_s',
                       'deviation_margin', 'deviation_fast_margin', 'deviation_hold_s',
                       'deviation_prior_m', 'actuator_params_file')

    def _init_sensing(self) -> None:
        self.sensing = self._new_sensing(self._settings)
        self._flux_design: FluxDesign | None = None
        self._flux_design_for: ForcePhasors | None = None
        self._flux_design_dev = 0.0
        self._design_deviation_m = 0.0
        self._slew: tuple[int, float] | None = None   # (window start [ns], amplitude [N])

    def _reconfigure_sensing(self, old: ControllerSettings) -> None:
        new = self._settings
        if any(getattr(new, f) != getattr(old, f) for f in self._SENSING_FIELDS):
            self.sensing = self._new_sensing(new)

    def _new_sensing(self, s: ControllerSettings) -> RunnerSensing | None:
        if not s.runner_sensing:
            return None
        return RunnerSensing(self.actuator, orders=s.sensed_runner_orders,
                             learning_s=s.runner_learning_s, margin=s.deviation_margin,
                             hold_s=s.deviation_hold_s, prior_m=s.deviation_prior_m,
                             fast_margin=s.deviation_fast_margin,
                             alarm_stiffness_n_per_m=_ALARM_STIFFNESS * runner_stiffness_eq14(
                                 self.mount))

    def on_coil_sense(self, start_ns: int, rate_hz: float, voltage_1_v, voltage_2_v,
                      current_1_a, current_2_a, *, active: bool = True) -> bool:
        """Take one block of the amplifier's own coil voltages and currents.

        With ``runner_sensing`` the sensed runner teaches the runner correction
        and the stiffness margin (:class:`~acm_controller.core.runner_sense.RunnerSensing`);
        ``active`` is False for blocks the amplifier spent idle or in
        fail-safe. Returns True when the block was used.
        """
        if self.sensing is None:
            return False
        return self.sensing.on_sense(start_ns, rate_hz, voltage_1_v, voltage_2_v, current_1_a,
                                     current_2_a, active=active, crank=self._crank)

    def _sensed(self, ph: ForcePhasors) -> ForcePhasors:
        if self.sensing is None:
            return ph
        return ph.with_sensed_runner(self.sensing.orders, self.sensing.runner_m)

    def _options(self) -> DriveOptions:
        opts = self._settings.drive_options()
        if self.sensing is None:
            # Not sensed at all: the margin stays where sensing would start it.
            s = self._settings
            return replace(opts, runner_deviation_m=s.deviation_prior_m * max(
                s.deviation_margin, s.deviation_fast_margin))
        return replace(opts, runner_deviation_m=self.sensing.deviation_m)

    def _slew_factor(self, start_ns: int, amplitude_n: float, gain0: float) -> float:
        """Factor that keeps the commanded force amplitude within ``force_rise_n_per_s``."""
        if self._slew is None or amplitude_n <= 0.0:
            self._slew = (start_ns, amplitude_n * gain0)
            return 1.0
        t0, a0 = self._slew
        allowed = a0 + self._settings.force_rise_n_per_s * max(start_ns - t0, 0) * 1e-9
        factor = min(1.0, allowed / (amplitude_n * max(gain0, 1e-12)))
        self._slew = (start_ns, amplitude_n * gain0 * factor)
        return factor

    def _ensure_design(self, ph: ForcePhasors, options: DriveOptions) -> DriveDesign:
        previous_for = self._design_for
        change = options.runner_deviation_m - self._design_deviation_m
        if change > _DEVIATION_TOL_M or -change > _DEVIATION_RELAX_M:
            previous_for = None   # a wider margin at once; a narrower one in steps
        design = cached_design(self.actuator, self.mount, ph, self._settings,
                               previous=self._design, previous_for=previous_for, options=options)
        if design is not self._design or previous_for is None:
            # A new design: later requests are compared with what it was made for.
            self._design_for = ph
            self._design_deviation_m = options.runner_deviation_m
        self._design = design
        return design

    def _flux_plan(self, ph: ForcePhasors, *, start: int, n: int, rate: float,
                   gain: np.ndarray, mode: str, reason: str) -> CommandWindow:
        """The flux drive's window: sensed, designed (cached), slew-limited, built."""
        s = self._settings
        ph = self._sensed(ph)
        dev = self.sensing.deviation_m if self.sensing is not None else s.deviation_prior_m
        design = self._flux_design
        if design is None or self._flux_design_for is None or \
                not design_is_reusable(self._flux_design_for, ph) or \
                abs(dev - self._flux_design_dev) > 20e-6:
            design = design_flux_drive(
                self.actuator, ph, supply_voltage_v=s.supply_voltage_v,
                voltage_margin=s.flux_voltage_margin, runner_deviation_m=dev,
                travel_margin_m=s.travel_margin_m, sample_rate_hz=s.sample_rate_hz)
            self._flux_design, self._flux_design_for, self._flux_design_dev = design, ph, dev
        cap = 1.0
        if design.saturated:   # a reused limited design: never beyond what it was made for
            a_for = float(np.sum(np.abs(self._flux_design_for.actuator_n)))
            a_now = float(np.sum(np.abs(ph.actuator_n)))
            cap = min(1.0, a_for / a_now) if a_now > 0.0 else 1.0
        gain = gain * cap
        gain = gain * self._slew_factor(start, design.reference_amplitude_n, float(gain[0]))
        fw = flux_window(self.actuator, ph, self._crank, design, start_ns=start,
                         sample_rate_hz=rate, n_samples=n, gain=gain,
                         delay_s=s.delay_compensation_s,
                         initial_flux_wb=self._planned_flux_at(start, rate))
        on = gain > 0.0
        l1, l2, i1, i2 = self._blended(start, rate, fw)
        c0 = complex(ph.actuator_n[0]) * design.force_scale
        notes = [] if reason == 'ok' else [reason]
        if design.saturated:
            notes.insert(0, f'force limited to {100 * design.force_scale:.0f} % by '
                            f'{_LIMIT_NAMES[design.limit]}')
        if design.supply_limited and not design.saturated:
            notes.append('supply-limited: fundamental pre-distorted')
        if fw.clipped_samples:
            notes.append(f'{fw.clipped_samples} planned current samples clamped to I_max')
        empty = np.zeros(0)
        return CommandWindow(
            start_time_ns=int(start), sample_rate_hz=float(rate),
            current_1_a=i1 * on, current_2_a=i2 * on,
            voltage_ff_1_v=empty, voltage_ff_2_v=empty, enable=bool(np.any(on)), mode=mode,
            force_amplitude_n=abs(c0) * float(gain[0]), force_phase_rad=float(np.angle(c0)),
            saturated=design.saturated or fw.clipped_samples > 0,
            reason='; '.join(notes) or 'ok',
            supply_limited=design.limit == 'supply' or design.supply_limited,
            force_scale=design.force_scale, smoothing_n=design.hand_over_n,
            gain=float(gain[0]), planned_runner_m=fw.runner_m,
            flux_1_wb=l1 * on, flux_2_wb=l2 * on, limit=design.limit)

    def _previous_flux_sample(self, start: int, rate: float) -> int | None:
        """Index of ``start`` in the previous window when it is an enabled flux window."""
        prev = self._last
        if prev is None or not prev.enable or prev.flux_1_wb.size == 0 or \
                abs(prev.sample_rate_hz - rate) > 1e-9 * rate:
            return None
        return sample_index(prev, start)

    def _planned_flux_at(self, start: int, rate: float) -> tuple[float, float] | None:
        """The previous flux window's planned fluxes at ``start``, where it covers it."""
        k = self._previous_flux_sample(start, rate)
        if k is None:
            return None
        return float(self._last.flux_1_wb[k]), float(self._last.flux_2_wb[k])

    def _blended(self, start: int, rate: float, fw) -> tuple[np.ndarray, ...]:
        """The window's fluxes and currents, faded in from the previous window's plan.

        The amplifier switches to a newer window at its start; a new estimate or
        design would otherwise step the flux there (a force step: broadband content
        in the chassis force). Over the first ``flux_blend_s`` the new plan is
        cross-faded (raised cosine) from the previous window's samples for the same
        times.
        """
        out = [fw.flux_1_wb, fw.flux_2_wb, fw.current_1_a, fw.current_2_a]
        prev = self._last
        m = round(self._settings.flux_blend_s * rate)
        k0 = self._previous_flux_sample(start, rate)
        if k0 is None or m < 1:
            return tuple(out)
        m = min(m, prev.flux_1_wb.size - k0, out[0].size)
        if m < 1:
            return tuple(out)
        w = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 1) / (m + 1))
        olds = (prev.flux_1_wb, prev.flux_2_wb, prev.current_1_a, prev.current_2_a)
        blended = []
        for new, old in zip(out, olds, strict=True):
            b = np.array(new, dtype=float)
            b[:m] = w * b[:m] + (1.0 - w) * old[k0:k0 + m]
            blended.append(b)
        return tuple(blended)

    def _plan_window(self, ph: ForcePhasors, *, start: int, n: int, rate: float,
                     gain: np.ndarray, mode: str, reason: str) -> CommandWindow:
        """The command window of a request: sensed, designed, slew-limited, built."""
        if self._settings.mode == 'flux':
            return self._flux_plan(ph, start=start, n=n, rate=rate, gain=gain, mode=mode,
                                   reason=reason)
        ph = self._sensed(ph)
        options = self._options()
        design = self._ensure_design(ph, options)
        gain = gain * self._cap_factor(ph, design)
        gain = gain * self._slew_factor(start, design.reference_amplitude_n, float(gain[0]))
        return build_command(
            self.actuator, self.mount, ph, self._crank, design, options=options,
            start_ns=start, sample_rate_hz=rate, n_samples=n, gain=gain, mode=mode,
            reason=reason, initial_currents_a=initial_currents_from(self._last, start))

    def _cap_factor(self, ph: ForcePhasors, design: DriveDesign) -> float:
        """Factor that keeps a reused, limited design within the force it was made for.

        A design is reused while the request moves by less than 2 %; for a
        design at a limit, a request 2 % larger would otherwise be commanded
        2 % beyond it.
        """
        made_for = self._design_for
        if made_for is None or design.force_scale >= 1.0 - 1e-9:
            return 1.0
        a_for = float(np.sum(np.abs(made_for.actuator_n)))
        a_now = float(np.sum(np.abs(ph.actuator_n)))
        return min(1.0, a_for / a_now) if a_now > 0.0 else 1.0

    def _noted(self, window: CommandWindow) -> CommandWindow:
        if window.current_1_a.size and not window.enable:
            self._slew = None
        if self.sensing is not None:
            self.sensing.note_window(window.start_time_ns, window.sample_rate_hz,
                                     window.planned_runner_m)
        return window


class Controller(CommandCore):
    """Streaming model-based feed-forward controller.

    Parameters
    ----------
    settings : ControllerSettings, optional
        Settings; defaults if omitted.
    mount_params, actuator_params : MountParams, ActuatorParams, optional
        Model parameters; by default loaded from the settings' files ('' = Tables 2, 3).

    Examples
    --------
    >>> c = Controller()
    >>> c.on_estimate(Estimate(0, True, 'OK', 0.0, 78.5, (2.0,), (30.0,), (0.0,)))
    >>> w = c.command(10_000_000, now_ns=0)
    >>> w.current_1_a.size, bool(w.enable)
    (600, True)
    """

    def __init__(
        self,
        settings: ControllerSettings | None = None,
        mount_params: MountParams | None = None,
        actuator_params: ActuatorParams | None = None,
    ) -> None:
        self._settings = settings if settings is not None else ControllerSettings()
        self._settings.validate()
        self.mount = mount_params if mount_params is not None else load_mount_params(
            self._settings.mount_params_file or None)
        self.actuator = actuator_params if actuator_params is not None else \
            load_actuator_params(self._settings.actuator_params_file or None)
        s = self._settings
        self.supervisor = Supervisor(enabled=s.enable, ramp_s=s.ramp_s, watchdog_s=s.watchdog_s,
                                     fault_ramp_s=s.watchdog_ramp_s)
        self._crank: CrankReference | None = None
        self._phasors: ForcePhasors | None = None
        self._design: DriveDesign | None = None
        self._design_for: ForcePhasors | None = None
        self._note = 'no valid estimate yet'
        self._last: CommandWindow | None = None
        self._last_estimate: Estimate | None = None
        self._last_stamp_ns: int | None = None
        self._init_sensing()

    @property
    def settings(self) -> ControllerSettings:
        """The settings in use."""
        return self._settings

    @property
    def design(self) -> DriveDesign | None:
        """The drive design of the latest valid estimate (None before one)."""
        return self._design

    @property
    def phasors(self) -> ForcePhasors | None:
        """The anti-vibration phasors of the latest valid estimate."""
        return self._phasors

    def apply_settings(self, settings: ControllerSettings, *, now_ns: int) -> None:
        """Switch to new settings at ``now_ns`` (from a parameter change).

        A change of ``enable`` ramps; a change of the parameter files reloads them.
        """
        settings.validate()
        old, self._settings = self._settings, settings
        if settings.mount_params_file != old.mount_params_file:
            self.mount = load_mount_params(settings.mount_params_file or None)
        if settings.actuator_params_file != old.actuator_params_file:
            self.actuator = load_actuator_params(settings.actuator_params_file or None)
        self.supervisor.reconfigure(ramp_s=settings.ramp_s, watchdog_s=settings.watchdog_s,
                                    fault_ramp_s=settings.watchdog_ramp_s)
        if settings.enable != old.enable:
            self.supervisor.set_enabled(settings.enable, now_ns=now_ns)
        self._reconfigure_sensing(old)
        self._design = self._design_for = None
        self._flux_design = self._flux_design_for = None
        if self._crank is not None and self._last_estimate is not None:
            self._set_phasors(self._last_estimate)

    def set_enabled(self, enabled: bool, *, now_ns: int, reason: str = '') -> None:
        """Runtime enable/disable (a service call); the force ramps over ``ramp_s``."""
        self.supervisor.set_enabled(enabled, now_ns=now_ns,
                                    reason=reason or 'disabled at runtime')

    def _set_phasors(self, est: Estimate) -> None:
        wanted = [float(k) for k in self._settings.orders]
        pick = [i for i, k in enumerate(est.orders)
                if any(abs(float(k) - w) < 1e-6 for w in wanted)]
        self._crank = CrankReference(int(est.stamp_ns), float(est.crank_angle_rad),
                                     float(est.speed_rad_s))
        if not pick:
            self._phasors = None
            self._note = f'estimate has none of the orders {wanted!r}'
            return
        self._phasors = anti_vibration_phasors(
            self.mount, orders=[est.orders[i] for i in pick],
            amplitude_n=[est.amplitude_n[i] for i in pick],
            phase_rad=[est.phase_rad[i] for i in pick], speed_rad_s=est.speed_rad_s)
        absent = [w for w in wanted if not any(abs(float(k) - w) < 1e-6 for k in est.orders)]
        self._note = (f'the estimate has no order {", ".join(f"{k:g}" for k in absent)} of '
                      f'the orders setting: cancelling '
                      f'{", ".join(f"{float(est.orders[i]):g}" for i in pick)} only'
                      if absent else '')

    def on_estimate(self, est: Estimate) -> None:
        """Take a harmonic estimate (valid or not) into account.

        An unusable estimate (invalid, NaN, non-positive speed) ramps the force
        out fast; the watchdog runs from the last valid one.
        """
        problem = est.problem()
        if self._last_stamp_ns is not None and int(est.stamp_ns) < self._last_stamp_ns:
            return  # out of order: keep the newer one
        self._last_stamp_ns = int(est.stamp_ns)
        if not problem:
            try:
                self._set_phasors(est)
            except ControllerError as exc:  # e.g. T_yc vanishing at this speed
                problem = str(exc)
        self.supervisor.on_estimate(est.stamp_ns, valid=not problem, status=problem or 'OK')
        if not problem:
            self._last_estimate = est

    def command(self, window_start_ns: int, *, now_ns: int) -> CommandWindow:
        """Coil commands for the window starting at ``window_start_ns``.

        Parameters
        ----------
        window_start_ns : int
            Time of the first sample [ns] (usually one block after ``now_ns``).
        now_ns : int
            Current time of the node's clock [ns], for the diagnostics.

        Returns
        -------
        CommandWindow
            ``window_s`` of samples at ``sample_rate_hz``; zero currents and
            ``enable`` false when the supervisor holds the output at zero.
        """
        s = self._settings
        n, rate = s.n_samples, s.sample_rate_hz
        start = int(window_start_ns)
        times = start + np.round(np.arange(n) * (1e9 / rate)).astype(np.int64)
        gain = self.supervisor.gain(times)
        status = self.supervisor.status(int(now_ns))
        reason = status.reason
        if self._note and reason in ('ok', 'ramping in'):
            reason = self._note
        if self._phasors is None or self._crank is None or not np.any(gain > 0.0):
            self._last = zero_command(start, n_samples=n, sample_rate_hz=rate, mode=s.mode,
                                      voltages=s.precompensation, reason=reason)
        else:
            self._last = self._plan_window(self._phasors, start=start, n=n, rate=rate,
                                           gain=gain, mode=s.mode, reason=reason)
        return self._noted(self._last)

    def run(self, estimates: Iterable[Estimate], *, lead_ns: int = 10_000_000
            ) -> list[CommandWindow]:
        """Batch form: one window per estimate, starting ``lead_ns`` after its stamp.

        For bag replay and tests without middleware; equivalent to calling
        :meth:`on_estimate` then :meth:`command` with ``now_ns`` = the stamp.
        """
        if lead_ns < 0:
            raise InputError(f'lead must be >= 0 ns, got {lead_ns!r}')
        out = []
        for est in estimates:
            self.on_estimate(est)
            out.append(self.command(int(est.stamp_ns) + int(lead_ns), now_ns=int(est.stamp_ns)))
        return out
