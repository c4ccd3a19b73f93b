"""Settings of the simulated engine: every field of ``engine_sim`` with its unit and range.

:class:`EngineSettings` holds the scenario, the engine's geometry and masses,
gas exchange, combustion, friction and the mean-speed governor, engine roll
and mount, crank wheel and sensor timer, the injected sensor fault and the
integration step; each field is one ROS parameter of ``engine_sim`` (declared
from its :func:`acm_model.settings.setting` metadata). :func:`check_settings`
range-checks settings built directly. What the fields mean physically is in
``docs/engine_model.md``. No ROS here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from acm_model.errors import ParameterError
from acm_model.settings import setting, setting_info
from acm_plant_sim.core.crank_sensors import FAULT_KINDS
from acm_plant_sim.core.scenario import SCENARIOS

__all__ = ['EngineSettings', 'check_settings']


@dataclass(frozen=True)
class EngineSettings:
    """Settings of the simulated engine (``engine_sim``); every field is a ROS parameter.

    ``docs/engine_model.md`` describes the model the fields belong to;
    ``config/engine_sim.yaml`` lists the same fields with comments.
    """

    # -- scenario ---------------------------------------------------------------------------
    scenario: str = setting(
        'idle_d',
        unit='',
        choices=SCENARIOS,
        description='driving scenario: idle_d, steady, runup, tip_in or coast_down',
    )
    seed: int = setting(
        1,
        unit='1',
        low=0,
        high=2**31 - 1,
        description='seed of every random stream (tooth errors, cylinders, combustion, jitter)',
    )
    idle_speed_rpm: float = setting(
        750.0, unit='rev/min', low=500.0, high=1500.0, description='idle_d: mean idle speed'
    )
    idle_load: float = setting(
        0.2,
        unit='1',
        low=0.0,
        high=1.0,
        description='idle_d: load in D (cylinder charge, 0 closed throttle .. 1 wide open)',
    )
    steady_speed_rpm: float = setting(
        1500.0,
        unit='rev/min',
        low=600.0,
        high=3000.0,
        description='steady and tip_in: mean speed held',
    )
    steady_load: float = setting(0.3, unit='1', low=0.0, high=1.0, description='steady: load')
    runup_start_rpm: float = setting(
        800.0, unit='rev/min', low=500.0, high=6500.0, description='runup: speed at t = 0'
    )
    runup_end_rpm: float = setting(
        3000.0,
        unit='rev/min',
        low=500.0,
        high=6500.0,
        description='runup: speed reached at runup_duration_s, then held',
    )
    runup_duration_s: float = setting(
        10.0, unit='s', low=0.1, high=3600.0, description='runup: duration of the linear sweep'
    )
    runup_load: float = setting(
        0.4, unit='1', low=0.0, high=1.0, description='runup: load during the sweep'
    )
    tip_in_load_before: float = setting(
        0.15, unit='1', low=0.0, high=1.0, description='tip_in: load before the step'
    )
    tip_in_load_after: float = setting(
        0.8, unit='1', low=0.0, high=1.0, description='tip_in: load after the step'
    )
    tip_in_time_s: float = setting(
        1.0, unit='s', low=0.0, high=3600.0, description='tip_in: time of the load step'
    )
    coast_down_start_rpm: float = setting(
        4000.0,
        unit='rev/min',
        low=1000.0,
        high=6500.0,
        description='coast_down: speed at t = 0 (fuel cut, closed throttle throughout)',
    )
    coast_down_end_rpm: float = setting(
        1200.0,
        unit='rev/min',
        low=500.0,
        high=6500.0,
        description='coast_down: speed reached at coast_down_duration_s, then held (motored)',
    )
    coast_down_duration_s: float = setting(
        10.0, unit='s', low=0.1, high=3600.0, description='coast_down: duration of the fall'
    )
    gear: int = setting(
        1,
        unit='1',
        low=-2,
        high=9,
        description='gear reported by steady, runup, tip_in, coast_down (-2 P, -1 R, 0 N, 1 D, '
        '2..9 manual); idle_d is always D',
    )
    coolant_temperature_k: float = setting(
        363.15, unit='K', low=230.0, high=400.0, description='coolant temperature reported'
    )
    # -- geometry and masses --------------------------------------------------------------------
    bore_m: float = setting(0.086, unit='m', low=0.04, high=0.15, description='cylinder bore')
    stroke_m: float = setting(
        0.086, unit='m', low=0.04, high=0.15, description='piston stroke (4 x 0.5 l = 2.0 l)'
    )
    conrod_length_m: float = setting(
        0.1435, unit='m', low=0.05, high=0.4, description='con-rod length, centre to centre'
    )
    compression_ratio: float = setting(
        10.5, unit='1', low=6.0, high=20.0, description='geometric compression ratio'
    )
    reciprocating_mass_kg: float = setting(
        0.6,
        unit='kg',
        low=0.0,
        high=3.0,
        description='reciprocating mass per cylinder: piston, rings, pin, small-end share of rod',
    )
    crank_inertia_kg_m2: float = setting(
        0.2,
        unit='kg m^2',
        low=0.02,
        high=2.0,
        description='J0: crank, flexplate, torque-converter impeller, rotating share of rods',
    )
    # -- gas exchange ---------------------------------------------------------------------------
    manifold_pressure_closed_pa: float = setting(
        20000.0,
        unit='Pa',
        low=5000.0,
        high=100000.0,
        description='intake manifold pressure at load 0 (closed throttle, overrun)',
    )
    manifold_pressure_wot_pa: float = setting(
        98000.0,
        unit='Pa',
        low=30000.0,
        high=300000.0,
        description='intake manifold pressure at load 1 (wide open throttle)',
    )
    manifold_time_constant_s: float = setting(
        0.1,
        unit='s',
        low=0.001,
        high=2.0,
        description='lag of the cylinder charge behind the commanded load (manifold filling)',
    )
    exhaust_pressure_pa: float = setting(
        105000.0,
        unit='Pa',
        low=80000.0,
        high=300000.0,
        description='pressure during the exhaust stroke',
    )
    crankcase_pressure_pa: float = setting(
        100000.0,
        unit='Pa',
        low=50000.0,
        high=150000.0,
        description='crankcase pressure under the pistons',
    )
    intake_valve_close_deg: float = setting(
        -140.0,
        unit='deg',
        low=-175.0,
        high=-90.0,
        description='intake valve closing, crank angle from firing TDC (-140: 40 deg ABDC)',
    )
    exhaust_valve_open_deg: float = setting(
        130.0,
        unit='deg',
        low=90.0,
        high=180.0,
        description='exhaust valve opening, crank angle from firing TDC (130: 50 deg BBDC)',
    )
    blowdown_duration_deg: float = setting(
        60.0,
        unit='deg',
        low=1.0,
        high=120.0,
        description='crank angle over which the cylinder blows down to the exhaust pressure',
    )
    # -- combustion -----------------------------------------------------------------------------
    polytropic_exponent: float = setting(
        1.3,
        unit='1',
        low=1.05,
        high=1.4,
        description='polytropic exponent of compression and expansion (wall heat loss included)',
    )
    volumetric_efficiency: float = setting(
        0.95,
        unit='1',
        low=0.3,
        high=1.3,
        description='trapped air relative to p_im V_d / (R T_im)',
    )
    intake_temperature_k: float = setting(
        320.0, unit='K', low=230.0, high=400.0, description='charge temperature at intake'
    )
    fuel_energy_per_air_mass_j_per_kg: float = setting(
        2.99e6,
        unit='J/kg',
        low=0.0,
        high=4.0e6,
        description='fuel energy per kg of trapped air: LHV / AFR (gasoline 44e6 / 14.7)',
    )
    heat_release_fraction_low_load: float = setting(
        0.62,
        unit='1',
        low=0.0,
        high=1.0,
        description='apparent heat release / fuel energy at load 0 (wall heat loss, retard)',
    )
    heat_release_fraction_full_load: float = setting(
        0.88,
        unit='1',
        low=0.0,
        high=1.0,
        description='apparent heat release / fuel energy at load 1',
    )
    combustion_start_low_load_deg: float = setting(
        -10.0,
        unit='deg',
        low=-60.0,
        high=30.0,
        description='start of combustion at load 0, crank angle from firing TDC (retarded idle)',
    )
    combustion_start_full_load_deg: float = setting(
        -18.0,
        unit='deg',
        low=-60.0,
        high=30.0,
        description='start of combustion at load 1, crank angle from firing TDC',
    )
    burn_duration_low_load_deg: float = setting(
        60.0, unit='deg', low=10.0, high=120.0, description='Wiebe burn duration at load 0'
    )
    burn_duration_full_load_deg: float = setting(
        48.0, unit='deg', low=10.0, high=120.0, description='Wiebe burn duration at load 1'
    )
    wiebe_efficiency: float = setting(
        5.0,
        unit='1',
        low=1.0,
        high=10.0,
        description='Wiebe parameter a (burnt fraction 1 - exp(-a) at the end of the duration)',
    )
    wiebe_exponent: float = setting(
        2.0, unit='1', low=0.5, high=5.0, description='Wiebe form factor m'
    )
    combustion_cov: float = setting(
        0.015,
        unit='1',
        low=0.0,
        high=0.3,
        description='cycle-to-cycle coefficient of variation of the combustion pressure rise',
    )
    combustion_phase_std_deg: float = setting(
        1.0,
        unit='deg',
        low=0.0,
        high=10.0,
        description='cycle-to-cycle standard deviation of the combustion phasing',
    )
    cylinder_variation: float = setting(
        0.03,
        unit='1',
        low=0.0,
        high=0.3,
        description='fixed cylinder-to-cylinder combustion factors, uniform in 1 +- this',
    )
    # -- friction and load governor -------------------------------------------------------------
    friction_torque_nm: float = setting(
        13.0,
        unit='N m',
        low=0.0,
        high=200.0,
        description='friction torque a_f of T_fric = a_f + b_f w (FMEP-like, accessories incl.)',
    )
    friction_viscous_nm_s_per_rad: float = setting(
        0.04, unit='N m s/rad', low=0.0, high=1.0, description='friction slope b_f'
    )
    governor_bandwidth_hz: float = setting(
        0.5,
        unit='Hz',
        low=0.02,
        high=2.0,
        description='natural frequency of the mean-speed governor (keep well below firing)',
    )
    governor_filter_hz: float = setting(
        4.0,
        unit='Hz',
        low=0.2,
        high=20.0,
        description='corner of the two low-passes on the speed the governor sees',
    )
    # -- engine roll and mount ------------------------------------------------------------------
    roll_inertia_kg_m2: float = setting(
        12.0,
        unit='kg m^2',
        low=0.5,
        high=200.0,
        description='powertrain inertia about the torque-roll axis',
    )
    roll_frequency_hz: float = setting(
        10.0, unit='Hz', low=2.0, high=40.0, description='roll natural frequency on the mounts'
    )
    roll_damping_ratio: float = setting(
        0.1, unit='1', low=0.0, high=1.0, description='damping ratio of the roll mode'
    )
    mount_lever_arm_m: float = setting(
        0.35,
        unit='m',
        low=0.01,
        high=2.0,
        description='distance of the roll-front mount from the roll axis (x = -lever phi)',
    )
    sensor_on_block: bool = setting(
        True, unit='', description='CAS and CAM fixed to the rolling block: they see theta - phi'
    )
    # -- crank wheel, cam and sensor timer ------------------------------------------------------
    wheel_teeth: int = setting(
        60, unit='1', low=12, high=180, description='tooth pitches per revolution incl. the gap'
    )
    wheel_missing_teeth: int = setting(
        2, unit='1', low=1, high=4, description='teeth removed for the reference gap'
    )
    tooth0_angle_deg: float = setting(
        270.0,
        unit='deg',
        low=0.0,
        high=360.0,
        description='crank revolution angle of the first tooth edge after the gap',
    )
    cam_edge_angle_deg: float = setting(
        630.0,
        unit='deg',
        low=0.0,
        high=720.0,
        description='cycle angle of the cam edge (630: 90 deg before cylinder-1 firing TDC)',
    )
    tooth_pitch_error_std_deg: float = setting(
        0.05,
        unit='deg',
        low=0.0,
        high=0.5,
        description='standard deviation of the fixed per-tooth edge angle error',
    )
    wheel_runout_deg: float = setting(
        0.0,
        unit='deg',
        low=0.0,
        high=0.5,
        description='once-per-revolution edge angle error of an eccentric wheel '
        '(amplitude; phase drawn with the tooth errors), added to them',
    )
    timer_resolution_ns: int = setting(
        1000,
        unit='ns',
        low=1,
        high=100000,
        description='sensor timer resolution: edge stamps are floored to multiples of it',
    )
    edge_jitter_std_ns: float = setting(
        500.0,
        unit='ns',
        low=0.0,
        high=100000.0,
        description='standard deviation of the Gaussian edge timing jitter',
    )
    # -- faults ---------------------------------------------------------------------------------
    fault_kind: str = setting(
        'none',
        unit='',
        choices=FAULT_KINDS,
        description='sensor fault injected once: none, missed_tooth, extra_edge, dropout',
    )
    fault_time_s: float = setting(
        1.0, unit='s', low=0.0, high=1.0e6, description='time of the sensor fault'
    )
    dropout_duration_s: float = setting(
        0.05,
        unit='s',
        low=0.0,
        high=1.0e3,
        description='dropout: time without any CAS or CAM edge',
    )
    # -- outputs and integration ----------------------------------------------------------------
    displacement_rate_hz: float = setting(
        10000.0,
        unit='Hz',
        low=100.0,
        high=1.0e6,
        description='sample rate of the mount displacement and of the truth signals',
    )
    integration_step_ns: int = setting(
        50000,
        unit='ns',
        low=1000,
        high=200000,
        description='fixed RK4 step; must divide the displacement sample period',
    )

    def validate(self) -> None:
        """Cross-field rules, one :class:`ParameterError` line naming the setting."""
        period = 1e9 / self.displacement_rate_hz
        if abs(period - round(period)) > 1e-6 or round(period) % self.integration_step_ns:
            raise ParameterError(
                f'displacement_rate_hz = {self.displacement_rate_hz:g} is not allowed: its '
                f'period must be a whole multiple of integration_step_ns = '
                f'{self.integration_step_ns} ns'
            )
        r = 0.5 * self.stroke_m
        if self.conrod_length_m < 2.0 * r:
            raise ParameterError(
                f'conrod_length_m = {self.conrod_length_m:g} is out of range: allowed >= '
                f'stroke_m = {self.stroke_m:g} m'
            )
        if self.manifold_pressure_wot_pa <= self.manifold_pressure_closed_pa:
            raise ParameterError(
                f'manifold_pressure_wot_pa = {self.manifold_pressure_wot_pa:g} is out of range: '
                f'allowed > manifold_pressure_closed_pa = {self.manifold_pressure_closed_pa:g} Pa'
            )
        if self.runup_end_rpm <= self.runup_start_rpm:
            raise ParameterError(
                f'runup_end_rpm = {self.runup_end_rpm:g} is out of range: allowed > '
                f'runup_start_rpm = {self.runup_start_rpm:g} rev/min'
            )
        if self.coast_down_end_rpm >= self.coast_down_start_rpm:
            raise ParameterError(
                f'coast_down_end_rpm = {self.coast_down_end_rpm:g} is out of range: allowed < '
                f'coast_down_start_rpm = {self.coast_down_start_rpm:g} rev/min'
            )
        if self.wheel_missing_teeth > self.wheel_teeth - 2:
            raise ParameterError(
                f'wheel_missing_teeth = {self.wheel_missing_teeth} is out of range: allowed <= '
                f'wheel_teeth - 2 = {self.wheel_teeth - 2}'
            )
        for name in ('combustion_start_low_load_deg', 'combustion_start_full_load_deg'):
            dur = (
                self.burn_duration_low_load_deg
                if 'low' in name
                else self.burn_duration_full_load_deg
            )
            start = getattr(self, name)
            if start <= self.intake_valve_close_deg or start + dur >= self.exhaust_valve_open_deg:
                raise ParameterError(
                    f'{name} = {start:g} is out of range: the burn must lie between '
                    f'intake_valve_close_deg = {self.intake_valve_close_deg:g} and '
                    f'exhaust_valve_open_deg = {self.exhaust_valve_open_deg:g} deg '
                    f'(burn duration {dur:g} deg)'
                )
        top_rpm = max(
            self.idle_speed_rpm,
            self.steady_speed_rpm,
            self.runup_start_rpm,
            self.runup_end_rpm,
            self.coast_down_start_rpm,
        )
        step_deg = top_rpm * 6.0 * self.integration_step_ns * 1e-9
        if step_deg > 5.0:
            raise ParameterError(
                f'integration_step_ns = {self.integration_step_ns} is out of range: allowed <= '
                f'{int(5.0 / (top_rpm * 6.0e-9))} ns at {top_rpm:g} rev/min (5 deg per step)'
            )

    @property
    def displacement_period_ns(self) -> int:
        """Sample period of the displacement output [ns]."""
        return round(1e9 / self.displacement_rate_hz)


def check_settings(settings: EngineSettings) -> None:
    """Range checks of every field, then the cross-field rules of :meth:`EngineSettings.validate`.

    For settings built directly, not from a mapping (``settings_from_mapping``
    checks those as it reads them).

    Raises
    ------
    ParameterError
        For the first setting out of range (one line naming it and its bad value).
    """
    for f in dataclasses.fields(settings):
        info = setting_info(EngineSettings, f.name)
        v = getattr(settings, f.name)
        if info.choices is not None and v not in info.choices:
            raise ParameterError(f'{f.name} = {v!r} is not allowed: {info.range_text()}')
        if isinstance(v, bool) or not isinstance(v, int | float):
            continue
        bad = (
            (info.low is not None and v < info.low)
            or (info.high is not None and v > info.high)
            or not math.isfinite(v)
        )
        if bad:
            unit = f' {info.unit}' if info.unit not in ('', '1') else ''
            raise ParameterError(
                f'{f.name} = {v!r} is out of range: allowed {info.range_text()}{unit}'
            )
    settings.validate()
