"""Settings of the feed-forward controller (the ``controller`` node's parameters)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from acm_controller.core.drive import DriveOptions
from acm_controller.core.force import (
    MIN_SAMPLE_RATE_HZ,
)
from acm_controller.core.shaping import MODES
from acm_model.errors import ParameterError
from acm_model.settings import setting

__all__ = [
    'CONTROL_MODES',
    'MIN_WINDOW_BLOCKS',
    'SENSED_COIL_PLANNING',
    'SENSED_RUNNER_USE',
    'WINDOW_BLOCKS',
    'ControllerSettings',
]

SENSED_COIL_PLANNING = ('datasheet', 'resistance', 'both')
"""What of the sensed coil the drives plan with (``sensed_coil_planning``)."""

SENSED_RUNNER_USE = ('plan', 'monitor')
"""What the runner sensing gives the plan (``sensed_runner_use``)."""

CONTROL_MODES = ('flux', *MODES)
"""Drives of the controller: ``flux`` (flux drive) and the current drives of shaping.MODES."""

MIN_WINDOW_BLOCKS = 2
"""Blocks a command window must outlast [1] (:meth:`ControllerSettings.window_for_block`)."""

WINDOW_BLOCKS = 2.5
"""The length given to a window that does not [blocks]."""


def _positive_orders(orders: tuple[float, ...], where: str) -> None:
    if len(orders) == 0:
        raise ParameterError(f'{where}orders must list at least one engine order')
    for k in orders:
        if isinstance(k, bool) or not isinstance(k, int | float) or not math.isfinite(k) or k <= 0:
            raise ParameterError(f'{where}orders must be numbers > 0, got {k!r}')


@dataclass(frozen=True)
class ControllerSettings:
    """Settings of the feed-forward controller (one ROS parameter each, config/controller.yaml)."""

    enable: bool = setting(
        True,
        unit='',
        description=(
            'drive the coils; false ramps the force out over ramp_s and sends zero current'
        ),
    )
    mode: str = setting(
        'flux',
        unit='',
        choices=CONTROL_MODES,
        description=(
            'drive: flux (flux linkage per coil with a smooth hand-over; needs an amplifier '
            'with flux windows) or a current drive: shaped (Eqs. 17-18), naive (half-wave '
            'sine) or bias (bias plus differential current)'
        ),
    )
    orders: tuple = setting(
        (2.0,),
        unit='1',
        description=(
            'engine orders to cancel (2 = firing order of an inline 4); others are ignored'
        ),
    )
    window_s: float = setting(
        0.03,
        unit='s',
        low=0.005,
        high=1.0,
        description=('length of each command window; longer than a block so windows overlap'),
    )
    sample_rate_hz: float = setting(
        20000.0,
        unit='Hz',
        low=MIN_SAMPLE_RATE_HZ,
        high=200000.0,
        description='sample rate of the command arrays',
    )
    ramp_s: float = setting(
        0.2,
        unit='s',
        low=0.0,
        high=10.0,
        description=(
            'ramp time of the force from zero to full and back (enable, disable, recovery)'
        ),
    )
    watchdog_s: float = setting(
        0.05,
        unit='s',
        low=0.001,
        high=10.0,
        description=('output is zero when no valid estimate is newer than this'),
    )
    watchdog_ramp_s: float = setting(
        0.02,
        unit='s',
        low=0.0,
        high=10.0,
        description=('fade time of the watchdog and of an invalid estimate (<= watchdog_s)'),
    )
    supply_voltage_v: float = setting(
        13.5, unit='V', low=1.0, high=1000.0, description='coil amplifier supply voltage'
    )
    precompensation: bool = setting(
        True,
        unit='',
        description=(
            'plan supply-feasible currents and send the voltage feed-forward (shaped mode also '
            'smooths the split and corrects the fundamental)'
        ),
    )
    voltage_margin: float = setting(
        0.1,
        unit='1',
        low=0.0,
        high=0.5,
        description=(
            'current drives: fraction of the supply kept free for the amplifier current loop'
        ),
    )
    flux_voltage_margin: float = setting(
        0.03,
        unit='1',
        low=0.0,
        high=0.5,
        description=(
            'flux drive: fraction of the supply kept free for the amplifier flux loop (its '
            'feed-forward is exact, so the loop only corrects)'
        ),
    )
    flux_blend_s: float = setting(
        0.005,
        unit='s',
        low=0.0,
        high=0.02,
        description=(
            'flux drive: a new window is cross-faded from the previous one over this time '
            '(no flux step where the amplifier switches windows)'
        ),
    )
    travel_margin_m: float = setting(
        0.3e-3,
        unit='m',
        low=0.0,
        high=1.0e-3,
        description=(
            'flux drive: the planned runner, anywhere within the sensed deviation of its plan, '
            'stays this far from the end stops'
        ),
    )
    bias_current_a: float = setting(
        1.5,
        unit='A',
        low=0.0,
        low_exclusive=True,
        high=100.0,
        description='bias current of bias mode (limited, see next)',
    )
    bias_stiffness_fraction: float = setting(
        0.25,
        unit='1',
        low=0.0,
        low_exclusive=True,
        high=0.9,
        description=(
            'bias mode: magnetic stiffness at the bias point, as a fraction of the runner '
            'stiffness K_c + A_c^2 / C_b'
        ),
    )
    stiffness_fraction: float = setting(
        1.05,
        unit='1',
        low=0.0,
        low_exclusive=True,
        high=2.0,
        description=(
            'largest magnetic negative stiffness along the waveform, as a fraction of the runner '
            'stiffness K_c + A_c^2 / C_b, with the runner anywhere within the sensed deviation '
            'margin of its plan (without runner sensing: at the plan; 0.65 there)'
        ),
    )
    delay_compensation_s: float = setting(
        0.0,
        unit='s',
        low=0.0,
        high=0.01,
        description=(
            'extra group delay compensated (amplifier current-loop lag), on top of the half '
            'command sample of the zero-order hold, which is always compensated; the pipeline '
            'latency is compensated by the crank-angle prediction'
        ),
    )
    crank_ripple: bool = setting(
        True,
        unit='',
        description=(
            "flux drive: predict the crank angle over the window with the crank's own speed "
            "ripple at the estimator's orders (its speed harmonics), not along the mean speed "
            'alone (the current drives keep the mean-speed line their margins were set with)'
        ),
    )
    runner_sensing: bool = setting(
        True,
        unit='',
        description=(
            'sense the runner from the coils (/acm/coil_sense): learn the runner motion the '
            'model misses and hold the stiffness limit with a margin for the rest'
        ),
    )
    sense_lag_blocks: int = setting(
        1,
        unit='1',
        low=0,
        high=1,
        description=(
            'sim time, flux drive: blocks between a coil-sense block and the first command '
            'that uses it; 1 lets mount_sim and the controller compute a block side by side '
            '(0: the command waits for the sense block of its own block, as the current '
            'drives always do)'
        ),
    )
    sensed_runner_use: str = setting(
        'plan',
        unit='',
        choices=SENSED_RUNNER_USE,
        description=(
            'what the runner sensing gives the plan: plan (the learned runner motion and a '
            'margin from what the plan missed) or monitor (nothing but its pole-contact alarm: '
            'the whole travel as margin while an alarm is held; otherwise the plan is the one '
            'without runner sensing)'
        ),
    )
    sensed_runner_orders: tuple = setting(
        (0.0, 0.5, 1.0, 1.5, 2.0, 4.0),
        unit='1',
        description=(
            'current drives: engine orders of the learned runner correction (0 = static '
            'offset; multiples of 0.25)'
        ),
    )
    flux_sensed_runner_orders: tuple = setting(
        (),
        unit='1',
        description=(
            'flux drive: engine orders of the learned runner correction (none: the sensing '
            'gives the flux plan its margin and pole-contact alarm, no learned motion; the '
            "flux drive's force does not depend on the runner, and at the orders it drives "
            "the sensed runner carries the coil law's own error)"
        ),
    )
    runner_learning_s: float = setting(
        0.3,
        unit='s',
        low=0.01,
        high=100.0,
        description=('time constant of the learning of the sensed runner motion'),
    )
    deviation_margin: float = setting(
        0.8,
        unit='1',
        low=0.0,
        high=10.0,
        description=(
            'stiffness-limit margin: this times the largest runner motion the plan missed '
            'over deviation_hold_s'
        ),
    )
    deviation_fast_margin: float = setting(
        1.2,
        unit='1',
        low=0.0,
        high=10.0,
        description=(
            'stiffness-limit margin: this times the motion the plan missed in the last block '
            '(whichever margin is larger; reacts at once to a transient)'
        ),
    )
    deviation_hold_s: float = setting(
        1.0,
        unit='s',
        low=0.01,
        high=100.0,
        description=('sensed time over which that largest missed motion is held'),
    )
    deviation_prior_m: float = setting(
        150e-6,
        unit='m',
        low=0.0,
        high=1e-3,
        description=(
            'missed runner motion assumed until the runner has been sensed for deviation_hold_s'
        ),
    )
    contact_gap_m: float = setting(
        0.25e-3,
        unit='m',
        low=0.0,
        high=1.5e-3,
        description=(
            'runner sensing: a driven block no free runner fits is the runner on a pole only '
            'when a coil inductance says its gap is below this (incremental inductance above '
            'L_0 g_0 / contact_gap_m) and the other coil agrees (the gaps add up to 2 g_0): '
            'the margin then becomes the whole travel; otherwise the block counts as '
            'unsensed (0: no such test, every strong refused block alarms)'
        ),
    )
    sensing_settle_fits: int = setting(
        5,
        unit='1',
        low=0,
        high=1000,
        description=(
            "flux drive: fitted blocks after each restart of the coils' flux integration "
            'that count as unsensed, not as missed runner motion (a fresh fit starts from '
            'the centred runner; the contact test still applies; the current drives take '
            'every block)'
        ),
    )
    sensed_coil_planning: str = setting(
        'resistance',
        unit='',
        choices=SENSED_COIL_PLANNING,
        description=(
            'plan with what the coils sense (within 50 % of nominal): resistance (the coil '
            "resistance, from the coils' mean voltage and current, with or without runner "
            "sensing), both (also the runner sensing's fitted coil constant L_0 g_0, once "
            'converged; under flux drive it wanders by 10-15 %) or datasheet (neither)'
        ),
    )
    force_rise_n_per_s: float = setting(
        250.0,
        unit='N/s',
        low=0.0,
        low_exclusive=True,
        high=1e6,
        description=(
            'fastest rise of the commanded force amplitude: a request that grows faster (a '
            'tip-in) is followed at this rate, so that the runner sensing keeps up'
        ),
    )
    mount_params_file: str = setting(
        '',
        unit='',
        description=("mount parameter YAML (Table 2 layout); '' = the shipped Table 2"),
    )
    actuator_params_file: str = setting(
        '',
        unit='',
        description=("actuator parameter YAML (Table 3 layout); '' = the shipped Table 3"),
    )
    calibration_file: str = setting(
        '',
        unit='',
        description=(
            "the mount's end-of-line calibration record (YAML written by acm-eol); '' = none "
            '(the nominal model)'
        ),
    )
    mount_temperature_source: str = setting(
        '',
        unit='',
        description=(
            "where mount_temperature_c comes from (e.g. 'ECU coolant', 'ECU ambient'); '' = no "
            'temperature input (the record is taken at its rig temperature)'
        ),
    )
    mount_temperature_c: float = setting(
        23.0,
        unit='degC',
        low=-40.0,
        high=125.0,
        description='mount temperature input (used when mount_temperature_source is set)',
    )

    def validate(self) -> None:
        """Cross-field rules; raises :class:`~acm_model.errors.ParameterError`."""
        _positive_orders(tuple(self.orders), '')
        for name in ('sensed_runner_orders', 'flux_sensed_runner_orders'):
            sensed = tuple(getattr(self, name))
            for k in sensed:
                if (
                    isinstance(k, bool)
                    or not isinstance(k, int | float)
                    or not math.isfinite(k)
                    or k < 0
                    or abs(4 * k - round(4 * k)) > 1e-9
                ):
                    raise ParameterError(f'{name} must be multiples of 0.25 and >= 0, got {k!r}')
            if len(set(sensed)) != len(sensed) or len(sensed) > 16:
                raise ParameterError(f'{name} must be distinct, at most 16')
        if self.watchdog_ramp_s > self.watchdog_s:
            raise ParameterError(
                f'watchdog_ramp_s ({self.watchdog_ramp_s!r} s) must not exceed watchdog_s '
                f'({self.watchdog_s!r} s)'
            )
        if round(self.window_s * self.sample_rate_hz) < 2:
            raise ParameterError(
                f'window_s = {self.window_s!r} s holds fewer than 2 samples at '
                f'{self.sample_rate_hz!r} Hz'
            )

    @property
    def learned_runner_orders(self) -> tuple:
        """The orders the runner sensing learns at in this ``mode`` [1].

        >>> ControllerSettings().learned_runner_orders
        ()
        >>> ControllerSettings(mode='shaped').learned_runner_orders
        (0.0, 0.5, 1.0, 1.5, 2.0, 4.0)
        """
        if self.mode == 'flux':
            return tuple(self.flux_sensed_runner_orders)
        return tuple(self.sensed_runner_orders)

    @property
    def n_samples(self) -> int:
        """Samples per command window."""
        return round(self.window_s * self.sample_rate_hz)

    @property
    def sense_lag(self) -> int:
        """Blocks between a sense block and the first command that uses it [1].

        ``sense_lag_blocks`` for the flux drive; 0 for the current drives, whose
        negative stiffness needs the runner of the block itself: a block older, a tip-in
        at 800 rev/min put the shaped drive's runner on the poles
        (``test_controller_pull_in.py``).
        """
        return self.sense_lag_blocks if self.mode == 'flux' else 0

    def window_for_block(self, block_ns: int) -> float | None:
        """A longer ``window_s`` for blocks of ``block_ns`` [ns], or None when it suffices.

        A window starts at the end of the block just processed and must hold until the
        next one arrives, a block later, with a block to spare for one late message:
        :data:`MIN_WINDOW_BLOCKS` blocks. A shorter one becomes :data:`WINDOW_BLOCKS`
        blocks [s] (the default 30 ms over 10 ms blocks is 3).
        """
        if block_ns <= 0 or self.window_s * 1e9 >= MIN_WINDOW_BLOCKS * block_ns:
            return None
        return round(WINDOW_BLOCKS * block_ns * 1e-9, 6)

    def drive_options(self) -> DriveOptions:
        """The shaping and drive options of these settings."""
        return DriveOptions(
            mode=self.mode,
            precompensation=self.precompensation,
            supply_voltage_v=self.supply_voltage_v,
            voltage_margin=self.voltage_margin,
            bias_current_a=self.bias_current_a,
            bias_stiffness_fraction=self.bias_stiffness_fraction,
            stiffness_fraction=self.stiffness_fraction,
            # The amplifier holds each command sample until the next (zero-order
            # hold, CoilCommand.msg): a group delay of half a sample, compensated
            # here, plus whatever extra lag the settings name.
            delay_s=self.delay_compensation_s + 0.5 / self.sample_rate_hz,
        )
