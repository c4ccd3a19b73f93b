"""What the feed-forward controller and the FxLMS peer share (no ROS).

:class:`CommandCore` holds the model parameters, the supervisor, the runner
sensing, the drive design cache and the force slew, plans each command
window with the chosen drive (flux or current) and applies settings changes.
A controller derives from it and adds how it gets its force phasors.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Generic, TypeVar

import numpy as np

from acm_controller.core.coil_resistance import CopperResistance
from acm_controller.core.command import (
    CommandWindow,
    build_command,
    cached_design,
    design_is_reusable,
    initial_currents_from,
    sample_index,
)
from acm_controller.core.controller_settings import ControllerSettings
from acm_controller.core.drive import DriveDesign, DriveOptions
from acm_controller.core.errors import ControllerError
from acm_controller.core.flux_drive import FluxDesign, design_flux_drive, flux_window
from acm_controller.core.force import (
    CrankReference,
    ForcePhasors,
)
from acm_controller.core.runner_sense import RunnerSensing
from acm_controller.core.supervisor import Supervisor
from acm_model.actuator import runner_stiffness_eq14
from acm_model.params import ActuatorParams, MountParams, load_actuator_params, load_mount_params

__all__ = ['CommandCore']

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

_COIL_BOUND = 0.5
"""The planner takes a fitted coil resistance and coil constant within this share of nominal."""

_COIL_DEADBAND = 0.005
"""The planner keeps its coil values while the fitted ones stay within this share of them.

(The fit's last digits move block by block; the shaped drive's idle figure on the ideal
plant moved by 1.8 dB with a resistance 1e-5 off nominal, as its design choices flip.)"""

_COIL_REDESIGN = 0.02
"""A planning R or C that moved by more than this share since a design makes a new one."""

S = TypeVar('S', bound=ControllerSettings)
"""The settings type of a controller."""

_LIMIT_NAMES = {'supply': 'the supply voltage', 'current': 'I_max', 'travel': 'the runner travel'}


class CommandCore(Generic[S]):
    """What both controllers share: the runner sensing, the design cache, the force slew.

    Parameters
    ----------
    settings : ControllerSettings
        Validated here.
    mount_params, actuator_params : MountParams, ActuatorParams or None
        Model parameters; None loads them from the settings' files ('' = Tables 2, 3).
    """

    def __init__(
        self,
        settings: S,
        mount_params: MountParams | None,
        actuator_params: ActuatorParams | None,
    ) -> None:
        settings.validate()
        self._settings = settings
        self.mount = (
            mount_params
            if mount_params is not None
            else load_mount_params(settings.mount_params_file or None)
        )
        self.actuator = (
            actuator_params
            if actuator_params is not None
            else load_actuator_params(settings.actuator_params_file or None)
        )
        self.supervisor = Supervisor(
            enabled=settings.enable,
            ramp_s=settings.ramp_s,
            watchdog_s=settings.watchdog_s,
            fault_ramp_s=settings.watchdog_ramp_s,
        )
        self._crank: CrankReference | None = None
        self._design: DriveDesign | None = None
        self._design_for: ForcePhasors | None = None
        self._last: CommandWindow | None = None
        self._init_sensing()

    @property
    def settings(self) -> S:
        """The settings in use."""
        return self._settings

    def apply_settings(self, settings: S, *, now_ns: int) -> None:
        """Switch to new settings at ``now_ns`` (from a parameter change).

        A change of ``enable`` ramps; a change of the parameter files reloads
        them; the drive designs are made again. A controller adds its own part
        in :meth:`_settings_applied`.
        """
        settings.validate()
        old, self._settings = self._settings, settings
        if settings.mount_params_file != old.mount_params_file:
            self.mount = load_mount_params(settings.mount_params_file or None)
        if settings.actuator_params_file != old.actuator_params_file:
            self.actuator = load_actuator_params(settings.actuator_params_file or None)
        self.supervisor.reconfigure(
            ramp_s=settings.ramp_s,
            watchdog_s=settings.watchdog_s,
            fault_ramp_s=settings.watchdog_ramp_s,
        )
        if settings.enable != old.enable:
            self.supervisor.set_enabled(settings.enable, now_ns=now_ns)
        self._reconfigure_sensing(old)
        self._design = self._design_for = None
        self._flux_design = self._flux_design_for = None
        self._settings_applied(old)

    def _settings_applied(self, old: S) -> None:
        """What a controller does after :meth:`apply_settings` (nothing here)."""

    def set_enabled(self, enabled: bool, *, now_ns: int, reason: str = '') -> None:
        """Runtime enable/disable (a service call); the force ramps over ``ramp_s``."""
        self.supervisor.set_enabled(enabled, now_ns=now_ns, reason=reason or 'disabled at runtime')

    _flux_design: FluxDesign | None
    _flux_design_for: ForcePhasors | None

    _SENSING_FIELDS = (
        'runner_sensing',
        'sensed_runner_use',
        'sensed_runner_orders',
        'flux_sensed_runner_orders',
        'mode',
        'runner_learning_s',
        'deviation_margin',
        'deviation_fast_margin',
        'deviation_hold_s',
        'deviation_prior_m',
        'contact_gap_m',
        'sensing_settle_fits',
        'actuator_params_file',
    )

    def _init_sensing(self) -> None:
        self.sensing = self._new_sensing(self._settings)
        #: Each coil's copper resistance from its mean voltage and current.
        self.copper = CopperResistance(inductance_h=self.actuator.coil_inductance_h)
        self._plan_act: tuple[ActuatorParams, ActuatorParams] | None = None  # (nominal, plan)
        self._design_act: ActuatorParams | None = None  # what the current drive's design used
        self._flux_design_act: ActuatorParams | None = None  # and the flux drive's
        self._flux_design = None
        self._flux_design_for = None
        self._flux_design_dev = 0.0
        self._design_deviation_m = 0.0
        self._slew: tuple[int, float] | None = None  # (window start [ns], amplitude [N])

    def _reconfigure_sensing(self, old: ControllerSettings) -> None:
        new = self._settings
        if any(getattr(new, f) != getattr(old, f) for f in self._SENSING_FIELDS):
            self.sensing = self._new_sensing(new)

    def _new_sensing(self, s: ControllerSettings) -> RunnerSensing | None:
        if not s.runner_sensing:
            return None
        return RunnerSensing(
            self.actuator,
            orders=s.learned_runner_orders,
            learning_s=s.runner_learning_s,
            margin=s.deviation_margin,
            hold_s=s.deviation_hold_s,
            prior_m=s.deviation_prior_m,
            fast_margin=s.deviation_fast_margin,
            alarm_stiffness_n_per_m=_ALARM_STIFFNESS * runner_stiffness_eq14(self.mount),
            contact_gap_m=s.contact_gap_m,
            settle_fits=s.sensing_settle_fits if s.mode == 'flux' else 0,
        )

    def planning_actuator(self) -> ActuatorParams:
        """The actuator parameters the drives plan with.

        The datasheet's, but with the coils' sensed resistance (``sensed_coil_planning``
        'resistance' or 'both': the larger coil's, from its mean voltage over its mean
        current, :class:`~acm_controller.core.coil_resistance.CopperResistance`, once
        settled) and, with 'both' and a converged runner sensing
        (:meth:`~acm_controller.core.runner_sense.RunnerSensing.sensed_coil`), its fitted
        coil constant (``Lambda = L_0 g_0``, through the pole area), each bounded to
        :data:`_COIL_BOUND` of nominal: a warm coil needs more voltage, a larger pole
        area less flux for the same force. (The gap fit's own resistance is no planning
        input: on a unit whose iron or leakage the coil law lacks the fit is refused as
        often as not, and its resistance with it.) The coil constant is not the default: under
        the flux drive the gap fit's constant wanders (0.85 of nominal on a unit whose
        true one is 1.03, in most idle runs with a coil effect), and planning with it
        cost 0.6-8 dB where the resistance alone lost nothing (issue 30).
        """
        act = self.actuator
        use = self._settings.sensed_coil_planning
        r_nom, c_nom = act.coil_resistance_ohm, act.flux_constant_h_m
        r, c = r_nom, c_nom
        sensed_r = self.copper.resistance_ohm() if use != 'datasheet' else None
        fitted = self.sensing.sensed_coil() if use == 'both' and self.sensing else None
        if sensed_r is None and fitted is None:
            self._plan_act = None
            return act
        lo, hi = 1.0 - _COIL_BOUND, 1.0 + _COIL_BOUND
        finite = [x for x in sensed_r or () if math.isfinite(x)]
        if finite:
            r = float(np.clip(max(finite), lo * r_nom, hi * r_nom))
        if fitted is not None:
            c = float(np.clip(fitted[1], lo * c_nom, hi * c_nom))
        plan = self._plan_act
        current = plan[1] if plan is not None and plan[0] is act else act
        if (
            abs(r / current.coil_resistance_ohm - 1.0) <= _COIL_DEADBAND
            and abs(c / current.flux_constant_h_m - 1.0) <= _COIL_DEADBAND
        ):
            return current  # (the datasheet's itself while the fit agrees with it)
        sensed = replace(act, coil_resistance_ohm=r, pole_area_m2=act.pole_area_m2 * c / c_nom)
        self._plan_act = (act, sensed)
        return sensed

    @staticmethod
    def _coil_moved(a: ActuatorParams | None, b: ActuatorParams) -> bool:
        """True when ``b``'s R or Lambda is more than :data:`_COIL_REDESIGN` from ``a``'s."""
        if a is None:
            return True
        return (
            abs(b.coil_resistance_ohm / a.coil_resistance_ohm - 1.0) > _COIL_REDESIGN
            or abs(b.flux_constant_h_m / a.flux_constant_h_m - 1.0) > _COIL_REDESIGN
        )

    def on_coil_sense(
        self,
        start_ns: int,
        rate_hz: float,
        voltage_1_v,
        voltage_2_v,
        current_1_a,
        current_2_a,
        *,
        active: bool = True,
    ) -> bool:
        """Take one block of the amplifier's own coil voltages and currents.

        With ``runner_sensing`` the sensed runner teaches the runner correction
        and the stiffness margin (:class:`~acm_controller.core.runner_sense.RunnerSensing`);
        ``active`` is False for blocks the amplifier spent idle or in
        fail-safe. Returns True when the block was used.
        """
        if active:
            self.copper.update(rate_hz, voltage_1_v, voltage_2_v, current_1_a, current_2_a)
        if self.sensing is None:
            return False
        return self.sensing.on_sense(
            start_ns,
            rate_hz,
            voltage_1_v,
            voltage_2_v,
            current_1_a,
            current_2_a,
            active=active,
            crank=self._crank,
        )

    def _monitoring(self) -> bool:
        return self._settings.sensed_runner_use == 'monitor'

    def _unsensed_deviation_m(self) -> float:
        """The margin of a plan without runner sensing [m]: where sensing would start it."""
        s = self._settings
        return s.deviation_prior_m * max(s.deviation_margin, s.deviation_fast_margin)

    def _sensed(self, ph: ForcePhasors) -> ForcePhasors:
        if self.sensing is None or self._monitoring():
            return ph
        return ph.with_sensed_runner(self.sensing.orders, self.sensing.runner_m)

    def _options(self) -> DriveOptions:
        opts = self._settings.drive_options()
        if self.sensing is None:
            # Not sensed at all: the margin stays where sensing would start it.
            return replace(opts, runner_deviation_m=self._unsensed_deviation_m())
        if self._monitoring():
            return replace(
                opts,
                runner_deviation_m=max(self._unsensed_deviation_m(), self.sensing.alarm_hold_m),
            )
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

    def _ensure_design(
        self, ph: ForcePhasors, options: DriveOptions, actuator: ActuatorParams
    ) -> DriveDesign:
        previous_for = self._design_for
        change = options.runner_deviation_m - self._design_deviation_m
        if change > _DEVIATION_TOL_M or -change > _DEVIATION_RELAX_M:
            previous_for = None  # a wider margin at once; a narrower one in steps
        if self._coil_moved(self._design_act, actuator):
            previous_for = None
        design = cached_design(
            actuator,
            self.mount,
            ph,
            self._settings,
            previous=self._design,
            previous_for=previous_for,
            options=options,
        )
        if design is not self._design or previous_for is None:
            # A new design: later requests are compared with what it was made for.
            self._design_for = ph
            self._design_deviation_m = options.runner_deviation_m
            self._design_act = actuator
        self._design = design
        return design

    def _flux_plan(
        self,
        ph: ForcePhasors,
        *,
        crank: CrankReference,
        start: int,
        n: int,
        rate: float,
        gain: np.ndarray,
        mode: str,
        reason: str,
    ) -> CommandWindow:
        """The flux drive's window: sensed, designed (cached), slew-limited, built."""
        s = self._settings
        ph = self._sensed(ph)
        act = self.planning_actuator()
        if self.sensing is None:
            dev = s.deviation_prior_m
        elif self._monitoring():
            dev = max(s.deviation_prior_m, self.sensing.alarm_hold_m)
        else:
            dev = self.sensing.deviation_m
        design = self._flux_design
        if (
            design is None
            or self._flux_design_for is None
            or not design_is_reusable(self._flux_design_for, ph)
            or abs(dev - self._flux_design_dev) > 20e-6
            or self._coil_moved(self._flux_design_act, act)
        ):
            design = design_flux_drive(
                act,
                ph,
                supply_voltage_v=s.supply_voltage_v,
                voltage_margin=s.flux_voltage_margin,
                runner_deviation_m=dev,
                travel_margin_m=s.travel_margin_m,
                sample_rate_hz=s.sample_rate_hz,
            )
            self._flux_design, self._flux_design_for, self._flux_design_dev = design, ph, dev
            self._flux_design_act = act
        cap = 1.0
        if design.saturated:  # a reused limited design: never beyond what it was made for
            a_for = float(np.sum(np.abs(self._flux_design_for.actuator_n)))
            a_now = float(np.sum(np.abs(ph.actuator_n)))
            cap = min(1.0, a_for / a_now) if a_now > 0.0 else 1.0
        gain = gain * cap
        gain = gain * self._slew_factor(start, design.reference_amplitude_n, float(gain[0]))
        fw = flux_window(
            act,
            ph,
            crank,
            design,
            start_ns=start,
            sample_rate_hz=rate,
            n_samples=n,
            gain=gain,
            delay_s=s.delay_compensation_s,
            initial_flux_wb=self._planned_flux_at(start, rate),
        )
        on = gain > 0.0
        l1, l2, i1, i2 = self._blended(start, rate, fw)
        c0 = complex(ph.actuator_n[0]) * design.force_scale
        notes = [] if reason == 'ok' else [reason]
        if design.saturated:
            notes.insert(
                0,
                f'force limited to {100 * design.force_scale:.0f} % by '
                f'{_LIMIT_NAMES[design.limit]}',
            )
        if design.supply_limited and not design.saturated:
            notes.append('supply-limited: fundamental pre-distorted')
        if fw.clipped_samples:
            notes.append(f'{fw.clipped_samples} planned current samples clamped to I_max')
        empty = np.zeros(0)
        return CommandWindow(
            start_time_ns=int(start),
            sample_rate_hz=float(rate),
            current_1_a=i1 * on,
            current_2_a=i2 * on,
            voltage_ff_1_v=empty,
            voltage_ff_2_v=empty,
            enable=bool(np.any(on)),
            mode=mode,
            force_amplitude_n=abs(c0) * float(gain[0]),
            force_phase_rad=float(np.angle(c0)),
            saturated=design.saturated or fw.clipped_samples > 0,
            reason='; '.join(notes) or 'ok',
            supply_limited=design.limit == 'supply' or design.supply_limited,
            force_scale=design.force_scale,
            smoothing_n=design.hand_over_n,
            gain=float(gain[0]),
            planned_runner_m=fw.runner_m,
            flux_1_wb=l1 * on,
            flux_2_wb=l2 * on,
            limit=design.limit,
        )

    def _previous_flux_sample(self, start: int, rate: float) -> tuple[CommandWindow, int] | None:
        """The previous window and the index of ``start`` in it, if an enabled flux window."""
        prev = self._last
        if (
            prev is None
            or not prev.enable
            or prev.flux_1_wb.size == 0
            or abs(prev.sample_rate_hz - rate) > 1e-9 * rate
        ):
            return None
        k = sample_index(prev, start)
        return None if k is None else (prev, k)

    def _planned_flux_at(self, start: int, rate: float) -> tuple[float, float] | None:
        """The previous flux window's planned fluxes at ``start``, where it covers it."""
        found = self._previous_flux_sample(start, rate)
        if found is None:
            return None
        prev, k = found
        return float(prev.flux_1_wb[k]), float(prev.flux_2_wb[k])

    def _blended(self, start: int, rate: float, fw) -> tuple[np.ndarray, ...]:
        """The window's fluxes and currents, faded in from the previous window's plan.

        The amplifier switches to a newer window at its start; a new estimate or
        design would otherwise step the flux there (a force step: broadband content
        in the chassis force). Over the first ``flux_blend_s`` the new plan is
        cross-faded (raised cosine) from the previous window's samples for the same
        times.
        """
        out = [fw.flux_1_wb, fw.flux_2_wb, fw.current_1_a, fw.current_2_a]
        m = round(self._settings.flux_blend_s * rate)
        found = self._previous_flux_sample(start, rate)
        if found is None or m < 1:
            return tuple(out)
        prev, k0 = found
        m = min(m, prev.flux_1_wb.size - k0, out[0].size)
        if m < 1:
            return tuple(out)
        w = 0.5 - 0.5 * np.cos(np.pi * (np.arange(m) + 1) / (m + 1))
        olds = (prev.flux_1_wb, prev.flux_2_wb, prev.current_1_a, prev.current_2_a)
        blended = []
        for new, old in zip(out, olds, strict=True):
            b = np.array(new, dtype=float)
            b[:m] = w * b[:m] + (1.0 - w) * old[k0 : k0 + m]
            blended.append(b)
        return tuple(blended)

    def _plan_window(
        self,
        ph: ForcePhasors,
        *,
        start: int,
        n: int,
        rate: float,
        gain: np.ndarray,
        mode: str,
        reason: str,
    ) -> CommandWindow:
        """The command window of a request: sensed, designed, slew-limited, built."""
        crank = self._crank
        if crank is None:
            raise ControllerError('a command window needs a crank reference')
        if self._settings.mode == 'flux':
            return self._flux_plan(
                ph, crank=crank, start=start, n=n, rate=rate, gain=gain, mode=mode, reason=reason
            )
        ph = self._sensed(ph)
        options = self._options()
        act = self.planning_actuator()
        design = self._ensure_design(ph, options, act)
        gain = gain * self._cap_factor(ph, design)
        gain = gain * self._slew_factor(start, design.reference_amplitude_n, float(gain[0]))
        return build_command(
            act,
            self.mount,
            ph,
            crank,
            design,
            options=options,
            start_ns=start,
            sample_rate_hz=rate,
            n_samples=n,
            gain=gain,
            mode=mode,
            reason=reason,
            initial_currents_a=initial_currents_from(self._last, start),
        )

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
            self.sensing.note_window(
                window.start_time_ns, window.sample_rate_hz, window.planned_runner_m
            )
        return window
