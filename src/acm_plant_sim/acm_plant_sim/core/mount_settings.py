"""The mount simulator's settings (mount_sim's ROS parameters): integration, amplifier,
carrier, end stops, fail-safe, chassis and output rate; :mod:`acm_plant_sim.core.mount_plant`
integrates them.
"""

from __future__ import annotations

from dataclasses import dataclass

from acm_model.errors import ParameterError
from acm_model.settings import setting

__all__ = ['MountSettings']


@dataclass(frozen=True)
class MountSettings:
    """Settings of the simulated ACM (``mount_sim``)."""

    integration_rate_hz: float = setting(
        200000.0,
        unit='Hz',
        low=5000.0,
        high=1000000.0,
        description='integration and amplifier loop rate; a block must be whole steps (10 '
        'steps per 20 kHz command sample: the amplifier within 1 us of continuous time; at '
        '20 kHz its 100 Hz force came out 2.6 % short and 0.8 deg early)',
    )
    supply_voltage_v: float = setting(
        13.5, unit='V', low=1.0, high=60.0, description='coil amplifier supply voltage'
    )
    current_loop_bandwidth_hz: float = setting(
        1500.0,
        unit='Hz',
        low=50.0,
        high=5000.0,
        description='bandwidth of the amplifier PI current loop (at the nominal inductance)',
    )
    current_loop_integral_hz: float = setting(
        150.0,
        unit='Hz',
        low=0.0,
        high=2000.0,
        description='corner of the integral part of the current loop (0: proportional only)',
    )
    use_voltage_feedforward: bool = setting(
        True, unit='', description="add the command's voltage feed-forward to the current loop"
    )
    flux_loop_bandwidth_hz: float = setting(
        1500.0,
        unit='Hz',
        low=50.0,
        high=10000.0,
        description='bandwidth of the amplifier flux loop (flux command windows)',
    )
    flux_correction_hz: float = setting(
        2.0,
        unit='Hz',
        low=0.01,
        high=20.0,
        description="natural frequency of the flux estimate's correction by the current "
        'model at the planned gap, which also adapts the resistance estimate (below it the '
        'drive follows the planned currents)',
    )
    coil_resistance_drift: float = setting(
        0.0,
        unit='1',
        low=-0.5,
        high=1.0,
        description='true coil resistance change over resistance_drift_time_s, fraction of R '
        '(copper warming; the amplifier is not told)',
    )
    resistance_drift_time_s: float = setting(
        60.0,
        unit='s',
        low=0.1,
        high=1.0e5,
        description='time over which the coil resistance drifts, linearly from the first block',
    )
    current_sense_offset_a: float = setting(
        0.0,
        unit='A',
        low=-0.2,
        high=0.2,
        description="offset of the amplifier's current measurement (coil_sense and its loops)",
    )
    current_sense_auto_zero: bool = setting(
        True,
        unit='',
        description="a drawn unit's amplifier firmware zeroes its current sensing while idle "
        '(no command or a disabled one, reference at zero, bridge at 0 V): after 20 ms for '
        "the current to decay it averages each coil's reading over 30 ms and subtracts the "
        'mean from every later reading (the offset to within half an ADC LSB); the ideal '
        'plant has no firmware offset to zero',
    )
    dead_time_compensation: bool = setting(
        True,
        unit='',
        description="a drawn unit's amplifier firmware adds the datasheet dead-time error "
        '2 t_d f_pwm (V_s + V_d) (with the sign of the measured current, linear within the '
        "PWM ripple) and the two switches' 2 R_sw i to its duty (nominal values, "
        "hardware.AMPLIFIER_DATASHEET, never the unit's); the ideal plant has no bridge",
    )
    command_rate_hz: float = setting(
        20000.0,
        unit='Hz',
        low=1000.0,
        high=200000.0,
        description='sample rate the amplifier accepts for coil commands (others are rejected)',
    )
    command_horizon_s: float = setting(
        0.1,
        unit='s',
        low=0.005,
        high=1.0,
        description='longest coil command window accepted (longer ones are refused): no '
        'command holds the coils beyond this, the fail-safe takes over when the newest '
        'window runs out',
    )
    failsafe_ramp_s: float = setting(
        0.010,
        unit='s',
        low=0.001,
        high=0.020,
        description='ramp time of the current reference from I_max to zero without a command',
    )
    carrier_frequency_hz: float = setting(
        0.0,
        unit='Hz',
        low=0.0,
        high=10000.0,
        description='inductance-sensing carrier added to both current references (0: off)',
    )
    carrier_amplitude_a: float = setting(
        0.05, unit='A', low=0.0, high=0.5, description='amplitude of the sensing carrier current'
    )
    chassis: str = setting(
        'fixed',
        unit='',
        choices=('fixed', 'mass_spring'),
        description='chassis side: fixed base (exciter test) or a mass-spring-damper',
    )
    chassis_mass_kg: float = setting(
        40.0, unit='kg', low=0.1, high=1.0e4, description='effective chassis mass at the mount'
    )
    chassis_frequency_hz: float = setting(
        35.0, unit='Hz', low=1.0, high=500.0, description='natural frequency of the chassis mode'
    )
    chassis_damping_ratio: float = setting(
        0.05, unit='1', low=0.0, high=1.0, description='damping ratio of the chassis mode'
    )
    output_rate_hz: float = setting(
        20000.0,
        unit='Hz',
        low=1000.0,
        high=200000.0,
        description='sample rate of /lab/* and /acm/coil_sense (divides the integration rate)',
    )

    def validate(self) -> None:
        ratio = self.integration_rate_hz / self.output_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ParameterError(
                f'output_rate_hz = {self.output_rate_hz:g} must divide integration_rate_hz '
                f'= {self.integration_rate_hz:g}'
            )
