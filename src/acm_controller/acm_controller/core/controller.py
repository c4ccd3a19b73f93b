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

from collections.abc import Iterable

import numpy as np

from acm_controller.core.calibration import EolCorrection, load_record, temperature_only
from acm_controller.core.command import (
    STATUS_NAMES,
    CommandWindow,
    Estimate,
    build_command,
    cached_design,
    design_is_reusable,
    initial_currents_from,
    sample_index,
    zero_command,
)
from acm_controller.core.command_core import CommandCore
from acm_controller.core.controller_settings import CONTROL_MODES, ControllerSettings
from acm_controller.core.drive import DriveDesign
from acm_controller.core.errors import ControllerError, InputError
from acm_controller.core.force import (
    CrankReference,
    ForcePhasors,
    anti_vibration_phasors,
)
from acm_model.params import ActuatorParams, MountParams
from acm_model.temperature import mount_at_temperature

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


class Controller(CommandCore[ControllerSettings]):
    """Streaming model-based feed-forward controller.

    Parameters
    ----------
    settings : ControllerSettings, optional
        Settings; defaults if omitted.
    mount_params, actuator_params : MountParams, ActuatorParams, optional
        Model parameters; by default loaded from the settings' files ('' = Tables 2, 3).
    calibration : EolCorrection, optional
        The mount's end-of-line record (:mod:`~acm_controller.core.calibration`): the
        actuator force is corrected by it. Without one, a ``calibration_file`` setting
        (if the settings have it and it is not '') is loaded.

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
        *,
        calibration: EolCorrection | None = None,
    ) -> None:
        super().__init__(
            settings if settings is not None else ControllerSettings(),
            mount_params,
            actuator_params,
        )
        path = str(getattr(self._settings, 'calibration_file', '') or '')
        if calibration is None and path:
            calibration = load_record(path)
        self._calibration = calibration
        self._temperature: tuple[float, str] | None = None
        self._correction: EolCorrection | None = None
        self._runner_model: MountParams | None = None  # the mount at the temperature input
        self._update_correction()
        self._phasors: ForcePhasors | None = None
        self._note = 'no valid estimate yet'
        self._last_estimate: Estimate | None = None
        self._last_stamp_ns: int | None = None

    @property
    def design(self) -> DriveDesign | None:
        """The drive design of the latest valid estimate (None before one)."""
        return self._design

    @property
    def phasors(self) -> ForcePhasors | None:
        """The anti-vibration phasors of the latest valid estimate."""
        return self._phasors

    @property
    def correction(self) -> EolCorrection | None:
        """The force correction in use (the EOL record, carried to the temperature input)."""
        return self._correction

    def inputs_text(self) -> str:
        """What the controller knows of its mount beyond the datasheet, in a few words.

        >>> Controller().inputs_text()
        'no end-of-line record, no temperature input'
        """
        rec = self._calibration
        parts = [
            'no end-of-line record'
            if rec is None
            else f'end-of-line record of {rec.meta.get("unit", "a unit")} '
            f'(rig at {rec.rig_temperature_c:g} degC)'
        ]
        c = self._correction
        if c is not None and c.temperature_c is not None:
            parts.append(f'temperature input {c.temperature_c:g} degC ({c.temperature_source})')
        else:
            parts.append('no temperature input')
        return ', '.join(parts)

    def set_temperature(self, temperature_c: float | None, *, source: str = '') -> None:
        """The mount's temperature input [degC] and where it comes from (None: none).

        An ECU knows the coolant and the ambient temperature: with this input the EOL
        record (or, without one, the model) is carried to that temperature through the
        nominal curves of :mod:`acm_model.temperature`. It takes precedence over the
        settings' ``mount_temperature_c`` / ``mount_temperature_source`` (if they exist);
        None returns to them.
        """
        self._temperature = None if temperature_c is None else (float(temperature_c), source)
        self._update_correction()
        if self._crank is not None and self._last_estimate is not None:
            self._set_phasors(self._last_estimate)

    def _settings_temperature(self) -> tuple[float, str] | None:
        """The settings' temperature input (``mount_temperature_c`` when the settings have
        a non-empty ``mount_temperature_source``), else None."""
        source = str(getattr(self._settings, 'mount_temperature_source', '') or '')
        if not source:
            return None
        return float(getattr(self._settings, 'mount_temperature_c', 23.0)), source

    def _update_correction(self) -> None:
        t = self._temperature if self._temperature is not None else self._settings_temperature()
        # The runner's prediction follows the rubber and the fluid at the temperature input
        # (the nominal curves); the force correction carries the record, not the runner.
        self._runner_model = None if t is None else mount_at_temperature(self.mount, t[0])
        if self._calibration is not None:
            c = self._calibration.with_model(self.mount)
            self._correction = c if t is None else c.at_temperature(t[0], source=t[1])
        elif t is not None:
            self._correction = temperature_only(self.mount, t[0], source=t[1])
        else:
            self._correction = None

    def _settings_applied(self, old: ControllerSettings) -> None:
        path = str(getattr(self._settings, 'calibration_file', '') or '')
        if path != str(getattr(old, 'calibration_file', '') or ''):
            self._calibration = load_record(path) if path else None
        self._update_correction()
        if self._crank is not None and self._last_estimate is not None:
            self._set_phasors(self._last_estimate)

    def _set_phasors(self, est: Estimate) -> None:
        wanted = [float(k) for k in self._settings.orders]
        pick = [
            i for i, k in enumerate(est.orders) if any(abs(float(k) - w) < 1e-6 for w in wanted)
        ]
        # The flux drive only: the current drives' stiffness margins were set along the
        # mean-speed line (with the ripple the shaped drive touched a pole in 1 of 35 cases
        # of acm-bench pullin, 700 rev/min at load 0.4, 2 ms).
        ripple = (
            est.speed_ripple()
            if self._settings.crank_ripple and self._settings.mode == 'flux'
            else ((), ())
        )
        self._crank = CrankReference(
            int(est.stamp_ns), float(est.crank_angle_rad), float(est.speed_rad_s), *ripple
        )
        if not pick:
            self._phasors = None
            self._note = f'estimate has none of the orders {wanted!r}'
            return
        self._phasors = anti_vibration_phasors(
            self.mount,
            orders=[est.orders[i] for i in pick],
            amplitude_n=[est.amplitude_n[i] for i in pick],
            phase_rad=[est.phase_rad[i] for i in pick],
            speed_rad_s=est.speed_rad_s,
            correction=self._correction,
            runner_mount=self._runner_model,
        )
        absent = [w for w in wanted if not any(abs(float(k) - w) < 1e-6 for k in est.orders)]
        self._note = (
            f'the estimate has no order {", ".join(f"{k:g}" for k in absent)} of '
            f'the orders setting: cancelling '
            f'{", ".join(f"{float(est.orders[i]):g}" for i in pick)} only'
            if absent
            else ''
        )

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
            self._last = zero_command(
                start,
                n_samples=n,
                sample_rate_hz=rate,
                mode=s.mode,
                voltages=s.precompensation,
                reason=reason,
            )
        else:
            self._last = self._plan_window(
                self._phasors, start=start, n=n, rate=rate, gain=gain, mode=s.mode, reason=reason
            )
        return self._noted(self._last)

    def run(
        self, estimates: Iterable[Estimate], *, lead_ns: int = 10_000_000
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
