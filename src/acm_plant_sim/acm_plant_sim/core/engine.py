"""Engine simulator core: crankshaft dynamics, gas and inertia torques, engine roll, mount motion.

The engine of the paper's vehicle test (Section 6): a 2.0 l in-line
4-cylinder 4-stroke engine with an automatic transmission, here seen from its
crankshaft and its roll motion. The simulator gives what ``engine_sim``
publishes: the CAS and CAM edge times (:mod:`acm_plant_sim.core.crank_sensors`),
the engine-side displacement x(t) of the roll-front mount (the paper's LVDT
signal and exciter input, Figs. 14 and 18) and the ECU's state, plus the
truth (crank angle, speed, roll torque) for tests and benchmarks. No ROS here.

Model
-----
**Slider-crank kinematics** (exact), per cylinder with local crank angle
``a`` (0 at its firing TDC), crank radius ``r = stroke / 2`` and con-rod
length ``l``::

    s(a)      = r (1 - cos a) + l - sqrt(l^2 - r^2 sin^2 a)     piston travel from TDC
    ds/da     = r sin a (1 + r cos a / sqrt(l^2 - r^2 sin^2 a))

Cylinder ``i`` of firing order 1-3-4-2 has ``a_i = theta - theta_i`` with
``theta_i`` = 0, 540, 180, 360 deg for cylinders 1, 2, 3, 4 (one firing every
180 deg: the firing order is the 2nd engine order).

**Cylinder pressure** (single zone): intake at the manifold pressure ``p_im``
until the intake valve closes (``intake_valve_close_deg``), polytropic
compression and expansion with exponent ``k``, a Wiebe heat release
``x_b = 1 - exp(-a_w ((a - a_soc) / d)^(m + 1))`` whose pressure rise is the
exact solution of ``dp/da = -k p V'/V + (k - 1) Q x_b' / V``::

    p(a) = p_mot(a) + f p_c(a),   p_c(a) = (k - 1) V^-k  int_soc^a V^(k-1) Q dx_b

then blowdown from the exhaust valve opening (a cosine blend to the exhaust
pressure over ``blowdown_duration_deg``) and the exhaust stroke at
``exhaust_pressure_pa``. The load (0..1) sets ``p_im`` between closed
throttle and wide open; the apparent heat released per cycle is
``Q = e_air x_hr eta_v p_im V_d / (R T_im)`` (fuel energy per kg of air,
heat-release fraction, volumetric efficiency); ``x_hr``, combustion start
and burn duration are linear in load (idle retarded and slow). Defaults give
a gross IMEP of about 3.4 bar at idle in D (load 0.2, peak pressure about
13 bar) and about 13 bar at full load (peak about 63 bar, 205 N m
indicated). With fuel cut ``f = 0``: the engine is motored.

``f`` is latched per cylinder at its compression BDC:
``f = c_i (1 + cov n)`` with fixed cylinder-to-cylinder factors ``c_i``
(uniform in ``1 +- cylinder_variation``) and a fresh standard normal ``n``
per combustion event (cycle-to-cycle variation, coefficient of variation
``combustion_cov`` of the combustion pressure rise); the burn is also
delayed by ``combustion_phase_std_deg n'``. The charge (load) is latched at
the same moment. Pressures are tabulated once against crank angle (0.1 deg)
and load (21 points); at each latch the cylinder's own closed-cylinder
table for that cycle is interpolated from them, and the kernel reads it
linearly in angle.

**Gas torque** ``T_gas = sum_i (p_i - p_crankcase) A_piston ds_i/da``.

**Crankshaft** (exact Lagrangian of crank plus reciprocating masses ``m``,
``J(theta) = J0 + m sum_i (ds_i/da)^2``)::

    J(theta) w' + 0.5 J'(theta) w^2 = T_gas(theta) - T_load - T_fric,   T_fric = a_f + b_f w

The ``0.5 J' w^2`` term is the reciprocating inertia torque: 2nd order
(``-2 m r^2 w^2 sin 2 theta`` to first approximation) and its 4th and 6th
orders, growing with rpm^2. ``J0`` holds crank, flywheel or flexplate,
torque-converter impeller and the rotating share of the con-rods. The
con-rod's own rotary inertia (the "third mass") is neglected.

**Load**: a slow governor (the vehicle, dynamometer or idle-speed control)
makes the mean speed follow the scenario without touching the firing-order
ripple: the speed is low-passed twice at ``governor_filter_hz``, and::

    T_load = T_gas,mean(load) - T_fric(w_target) - J_mean w_target'
             - K_p (w_target - w_f) - K_i int (w_target - w_f) dt

with ``K_p = 2 zeta w_g J_mean``, ``K_i = w_g^2 J_mean`` (zeta = 1,
``w_g = 2 pi governor_bandwidth_hz``). The cylinder charge follows the
commanded load with the intake-manifold lag ``manifold_time_constant_s``.

**Engine roll** about the torque-roll axis, ``phi`` positive in the crank's
sense of rotation. The con-rods put ``T_gas + T_inertia`` on the crank; its
reaction on the block, with the internal friction and the load taken out
through the transmission, is ``T_roll = -(J0 w' + T_load)``::

    I_roll phi'' + c_roll phi' + k_roll phi = T_roll

with ``k_roll = I_roll (2 pi roll_frequency_hz)^2`` and
``c_roll = 2 roll_damping_ratio sqrt(k_roll I_roll)``. The roll-front mount
sits ``mount_lever_arm_m`` from the roll axis, placed so that drive torque
compresses it: ``x = -mount_lever_arm_m phi``, **positive x compresses the
mount**. ``x`` includes the quasi-static part (the mean reaction of the
drive torque over ``k_roll``): a tip-in moves it by a fraction of a
millimetre. The default roll inertia and lever arm give about 0.1 mm
firing-order amplitude at 750 rev/min idle in D, the paper's test level.
Not modelled: the gearbox multiplication of the quasi-static reaction (it
would scale the static offset, not the firing harmonic), the 2nd-order free
vertical force of the reciprocating masses (cancelled by balance shafts on
2.0 l in-line fours), crankshaft torsion.

**Sensors** are fixed to the block (``sensor_on_block``): they see
``theta - phi``, so the engine roll (about 0.02 deg at idle) is part of
what the estimator measures, as on a car.

**Integration**: classical RK4 with a fixed step (``integration_step_ns``,
50 us) on the states ``(theta, w, phi, phi', w_f1, w_f2, int e, load_f)``,
in numba kernels. Everything is on a global time grid: steps at multiples of
the step, displacement samples at multiples of the sample period, random
deviates indexed by event and edge counters, so the output does not depend
on how time is cut into blocks. The engine starts on its periodic solution
at the scenario's initial speed and load (energy method for the crank, the
harmonic steady state for the roll), so there is no start transient beyond
that of the cycle-to-cycle variation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from acm_model.engine import slider_crank
from acm_model.errors import ParameterError
from acm_model.settings import setting, setting_info
from acm_plant_sim.core.crank_sensors import (
    FAULT_KINDS,
    ID_SPURIOUS,
    ID_SUPPRESSED,
    SF_CAM_NEXT,
    SF_EXTRA,
    SF_REV_BASE,
    CrankWheel,
    EdgeStamper,
    make_wheel,
    random_streams,
    sensor_initial_state,
    sensor_step,
)
from acm_plant_sim.core.kernels import entry, kernel
from acm_plant_sim.core.scenario import (
    GEAR_DRIVE,
    GEAR_NEUTRAL,
    GEAR_PARK,
    GEAR_REVERSE,
    SCENARIOS,
    Scenario,
    build_scenario,
    piecewise_constant,
    piecewise_linear,
)

__all__ = [
    'CYLINDER_PHASE_DEG',
    'FIRING_ORDER',
    'GEAR_DRIVE',
    'GEAR_NEUTRAL',
    'GEAR_PARK',
    'GEAR_REVERSE',
    'CylinderTables',
    'EngineBlock',
    'EngineSettings',
    'EngineSimulator',
    'cylinder_pressure',
    'cylinder_tables',
    'simulate',
    'slider_crank',
]

#: Firing order of the cylinders (1-based numbers).
FIRING_ORDER = (1, 3, 4, 2)
#: Cycle angle of each cylinder's firing TDC, cylinders 1..4 [deg].
CYLINDER_PHASE_DEG = (0.0, 540.0, 180.0, 360.0)

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi
_RPM = _TWO_PI / 60.0
_R_AIR = 287.05                 # specific gas constant of air [J/(kg K)]
_TABLE_STEP_DEG = 0.1           # crank-angle step of the pressure tables [deg]
_N_LOADS = 21                   # load grid points of the pressure tables, 0..1


@dataclass(frozen=True)
class EngineSettings:
    """Settings of the simulated engine (``engine_sim``); every field is a ROS parameter.

    See the module notes for the model; ``config/engine_sim.yaml`` lists the
    same fields with comments.
    """

    # -- scenario ---------------------------------------------------------------------------
    scenario: str = setting(
        'idle_d', unit='', choices=SCENARIOS,
        description='driving scenario: idle_d, steady, runup, tip_in or coast_down')
    seed: int = setting(
        1, unit='1', low=0, high=2**31 - 1,
        description='seed of every random stream (tooth errors, cylinders, combustion, jitter)')
    idle_speed_rpm: float = setting(
        750.0, unit='rev/min', low=500.0, high=1500.0, description='idle_d: mean idle speed')
    idle_load: float = setting(
        0.2, unit='1', low=0.0, high=1.0,
        description='idle_d: load in D (cylinder charge, 0 closed throttle .. 1 wide open)')
    steady_speed_rpm: float = setting(
        1500.0, unit='rev/min', low=600.0, high=3000.0,
        description='steady and tip_in: mean speed held')
    steady_load: float = setting(
        0.3, unit='1', low=0.0, high=1.0, description='steady: load')
    runup_start_rpm: float = setting(
        800.0, unit='rev/min', low=500.0, high=6500.0, description='runup: speed at t = 0')
    runup_end_rpm: float = setting(
        3000.0, unit='rev/min', low=500.0, high=6500.0,
        description='runup: speed reached at runup_duration_s, then held')
    runup_duration_s: float = setting(
        10.0, unit='s', low=0.1, high=3600.0, description='runup: duration of the linear sweep')
    runup_load: float = setting(
        0.4, unit='1', low=0.0, high=1.0, description='runup: load during the sweep')
    tip_in_load_before: float = setting(
        0.15, unit='1', low=0.0, high=1.0, description='tip_in: load before the step')
    tip_in_load_after: float = setting(
        0.8, unit='1', low=0.0, high=1.0, description='tip_in: load after the step')
    tip_in_time_s: float = setting(
        1.0, unit='s', low=0.0, high=3600.0, description='tip_in: time of the load step')
    coast_down_start_rpm: float = setting(
        4000.0, unit='rev/min', low=1000.0, high=6500.0,
        description='coast_down: speed at t = 0 (fuel cut, closed throttle throughout)')
    coast_down_end_rpm: float = setting(
        1200.0, unit='rev/min', low=500.0, high=6500.0,
        description='coast_down: speed reached at coast_down_duration_s, then held (motored)')
    coast_down_duration_s: float = setting(
        10.0, unit='s', low=0.1, high=3600.0, description='coast_down: duration of the fall')
    gear: int = setting(
        1, unit='1', low=-2, high=9,
        description='gear reported by steady, runup, tip_in, coast_down (-2 P, -1 R, 0 N, 1 D, '
                    '2..9 manual); idle_d is always D')
    coolant_temperature_k: float = setting(
        363.15, unit='K', low=230.0, high=400.0, description='coolant temperature reported')
    # -- geometry and masses --------------------------------------------------------------------
    bore_m: float = setting(0.086, unit='m', low=0.04, high=0.15, description='cylinder bore')
    stroke_m: float = setting(
        0.086, unit='m', low=0.04, high=0.15, description='piston stroke (4 x 0.5 l = 2.0 l)')
    conrod_length_m: float = setting(
        0.1435, unit='m', low=0.05, high=0.4, description='con-rod length, centre to centre')
    compression_ratio: float = setting(
        10.5, unit='1', low=6.0, high=20.0, description='geometric compression ratio')
    reciprocating_mass_kg: float = setting(
        0.6, unit='kg', low=0.0, high=3.0,
        description='reciprocating mass per cylinder: piston, rings, pin, small-end share of rod')
    crank_inertia_kg_m2: float = setting(
        0.2, unit='kg m^2', low=0.02, high=2.0,
        description='J0: crank, flexplate, torque-converter impeller, rotating share of rods')
    # -- gas exchange ---------------------------------------------------------------------------
    manifold_pressure_closed_pa: float = setting(
        20000.0, unit='Pa', low=5000.0, high=100000.0,
        description='intake manifold pressure at load 0 (closed throttle, overrun)')
    manifold_pressure_wot_pa: float = setting(
        98000.0, unit='Pa', low=30000.0, high=300000.0,
        description='intake manifold pressure at load 1 (wide open throttle)')
    manifold_time_constant_s: float = setting(
        0.1, unit='s', low=0.001, high=2.0,
        description='lag of the cylinder charge behind the commanded load (manifold filling)')
    exhaust_pressure_pa: float = setting(
        105000.0, unit='Pa', low=80000.0, high=300000.0,
        description='pressure during the exhaust stroke')
    crankcase_pressure_pa: float = setting(
        100000.0, unit='Pa', low=50000.0, high=150000.0,
        description='crankcase pressure under the pistons')
    intake_valve_close_deg: float = setting(
        -140.0, unit='deg', low=-175.0, high=-90.0,
        description='intake valve closing, crank angle from firing TDC (-140: 40 deg ABDC)')
    exhaust_valve_open_deg: float = setting(
        130.0, unit='deg', low=90.0, high=180.0,
        description='exhaust valve opening, crank angle from firing TDC (130: 50 deg BBDC)')
    blowdown_duration_deg: float = setting(
        60.0, unit='deg', low=1.0, high=120.0,
        description='crank angle over which the cylinder blows down to the exhaust pressure')
    # -- combustion -----------------------------------------------------------------------------
    polytropic_exponent: float = setting(
        1.3, unit='1', low=1.05, high=1.4,
        description='polytropic exponent of compression and expansion (wall heat loss included)')
    volumetric_efficiency: float = setting(
        0.95, unit='1', low=0.3, high=1.3,
        description='trapped air relative to p_im V_d / (R T_im)')
    intake_temperature_k: float = setting(
        320.0, unit='K', low=230.0, high=400.0, description='charge temperature at intake')
    fuel_energy_per_air_mass_j_per_kg: float = setting(
        2.99e6, unit='J/kg', low=0.0, high=4.0e6,
        description='fuel energy per kg of trapped air: LHV / AFR (gasoline 44e6 / 14.7)')
    heat_release_fraction_low_load: float = setting(
        0.62, unit='1', low=0.0, high=1.0,
        description='apparent heat release / fuel energy at load 0 (wall heat loss, retard)')
    heat_release_fraction_full_load: float = setting(
        0.88, unit='1', low=0.0, high=1.0,
        description='apparent heat release / fuel energy at load 1')
    combustion_start_low_load_deg: float = setting(
        -10.0, unit='deg', low=-60.0, high=30.0,
        description='start of combustion at load 0, crank angle from firing TDC (retarded idle)')
    combustion_start_full_load_deg: float = setting(
        -18.0, unit='deg', low=-60.0, high=30.0,
        description='start of combustion at load 1, crank angle from firing TDC')
    burn_duration_low_load_deg: float = setting(
        60.0, unit='deg', low=10.0, high=120.0, description='Wiebe burn duration at load 0')
    burn_duration_full_load_deg: float = setting(
        48.0, unit='deg', low=10.0, high=120.0, description='Wiebe burn duration at load 1')
    wiebe_efficiency: float = setting(
        5.0, unit='1', low=1.0, high=10.0,
        description='Wiebe parameter a (burnt fraction 1 - exp(-a) at the end of the duration)')
    wiebe_exponent: float = setting(
        2.0, unit='1', low=0.5, high=5.0, description='Wiebe form factor m')
    combustion_cov: float = setting(
        0.015, unit='1', low=0.0, high=0.3,
        description='cycle-to-cycle coefficient of variation of the combustion pressure rise')
    combustion_phase_std_deg: float = setting(
        1.0, unit='deg', low=0.0, high=10.0,
        description='cycle-to-cycle standard deviation of the combustion phasing')
    cylinder_variation: float = setting(
        0.03, unit='1', low=0.0, high=0.3,
        description='fixed cylinder-to-cylinder combustion factors, uniform in 1 +- this')
    # -- friction and load governor -------------------------------------------------------------
    friction_torque_nm: float = setting(
        13.0, unit='N m', low=0.0, high=200.0,
        description='friction torque a_f of T_fric = a_f + b_f w (FMEP-like, accessories incl.)')
    friction_viscous_nm_s_per_rad: float = setting(
        0.04, unit='N m s/rad', low=0.0, high=1.0, description='friction slope b_f')
    governor_bandwidth_hz: float = setting(
        0.5, unit='Hz', low=0.02, high=2.0,
        description='natural frequency of the mean-speed governor (keep well below firing)')
    governor_filter_hz: float = setting(
        4.0, unit='Hz', low=0.2, high=20.0,
        description='corner of the two low-passes on the speed the governor sees')
    # -- engine roll and mount ------------------------------------------------------------------
    roll_inertia_kg_m2: float = setting(
        12.0, unit='kg m^2', low=0.5, high=200.0,
        description='powertrain inertia about the torque-roll axis')
    roll_frequency_hz: float = setting(
        10.0, unit='Hz', low=2.0, high=40.0, description='roll natural frequency on the mounts')
    roll_damping_ratio: float = setting(
        0.1, unit='1', low=0.0, high=1.0, description='damping ratio of the roll mode')
    mount_lever_arm_m: float = setting(
        0.35, unit='m', low=0.01, high=2.0,
        description='distance of the roll-front mount from the roll axis (x = -lever phi)')
    sensor_on_block: bool = setting(
        True, unit='', description='CAS and CAM fixed to the rolling block: they see theta - phi')
    # -- crank wheel, cam and sensor timer ------------------------------------------------------
    wheel_teeth: int = setting(
        60, unit='1', low=12, high=180, description='tooth pitches per revolution incl. the gap')
    wheel_missing_teeth: int = setting(
        2, unit='1', low=1, high=4, description='teeth removed for the reference gap')
    tooth0_angle_deg: float = setting(
        270.0, unit='deg', low=0.0, high=360.0,
        description='crank revolution angle of the first tooth edge after the gap')
    cam_edge_angle_deg: float = setting(
        630.0, unit='deg', low=0.0, high=720.0,
        description='cycle angle of the cam edge (630: 90 deg before cylinder-1 firing TDC)')
    tooth_pitch_error_std_deg: float = setting(
        0.05, unit='deg', low=0.0, high=0.5,
        description='standard deviation of the fixed per-tooth edge angle error')
    timer_resolution_ns: int = setting(
        1000, unit='ns', low=1, high=100000,
        description='sensor timer resolution: edge stamps are floored to multiples of it')
    edge_jitter_std_ns: float = setting(
        500.0, unit='ns', low=0.0, high=100000.0,
        description='standard deviation of the Gaussian edge timing jitter')
    # -- faults ---------------------------------------------------------------------------------
    fault_kind: str = setting(
        'none', unit='', choices=FAULT_KINDS,
        description='sensor fault injected once: none, missed_tooth, extra_edge, dropout')
    fault_time_s: float = setting(
        1.0, unit='s', low=0.0, high=1.0e6, description='time of the sensor fault')
    dropout_duration_s: float = setting(
        0.05, unit='s', low=0.0, high=1.0e3,
        description='dropout: time without any CAS or CAM edge')
    # -- outputs and integration ----------------------------------------------------------------
    displacement_rate_hz: float = setting(
        10000.0, unit='Hz', low=100.0, high=1.0e6,
        description='sample rate of the mount displacement and of the truth signals')
    integration_step_ns: int = setting(
        50000, unit='ns', low=1000, high=200000,
        description='fixed RK4 step; must divide the displacement sample period')

    def validate(self) -> None:
        """Cross-field rules, one :class:`ParameterError` line naming the setting."""
        period = 1e9 / self.displacement_rate_hz
        if abs(period - round(period)) > 1e-6 or round(period) % self.integration_step_ns:
            raise ParameterError(
                f'displacement_rate_hz = {self.displacement_rate_hz:g} is not allowed: its '
                f'period must be a whole multiple of integration_step_ns = '
                f'{self.integration_step_ns} ns')
        r = 0.5 * self.stroke_m
        if self.conrod_length_m < 2.0 * r:
            raise ParameterError(
                f'conrod_length_m = {self.conrod_length_m:g} is out of range: allowed >= '
                f'stroke_m = {self.stroke_m:g} m')
        if self.manifold_pressure_wot_pa <= self.manifold_pressure_closed_pa:
            raise ParameterError(
                f'manifold_pressure_wot_pa = {self.manifold_pressure_wot_pa:g} is out of range: '
                f'allowed > manifold_pressure_closed_pa = {self.manifold_pressure_closed_pa:g} Pa')
        if self.runup_end_rpm <= self.runup_start_rpm:
            raise ParameterError(
                f'runup_end_rpm = {self.runup_end_rpm:g} is out of range: allowed > '
                f'runup_start_rpm = {self.runup_start_rpm:g} rev/min')
        if self.coast_down_end_rpm >= self.coast_down_start_rpm:
            raise ParameterError(
                f'coast_down_end_rpm = {self.coast_down_end_rpm:g} is out of range: allowed < '
                f'coast_down_start_rpm = {self.coast_down_start_rpm:g} rev/min')
        if self.wheel_missing_teeth > self.wheel_teeth - 2:
            raise ParameterError(
                f'wheel_missing_teeth = {self.wheel_missing_teeth} is out of range: allowed <= '
                f'wheel_teeth - 2 = {self.wheel_teeth - 2}')
        for name in ('combustion_start_low_load_deg', 'combustion_start_full_load_deg'):
            dur = (self.burn_duration_low_load_deg if 'low' in name
                   else self.burn_duration_full_load_deg)
            start = getattr(self, name)
            if start <= self.intake_valve_close_deg or start + dur >= self.exhaust_valve_open_deg:
                raise ParameterError(
                    f'{name} = {start:g} is out of range: the burn must lie between '
                    f'intake_valve_close_deg = {self.intake_valve_close_deg:g} and '
                    f'exhaust_valve_open_deg = {self.exhaust_valve_open_deg:g} deg '
                    f'(burn duration {dur:g} deg)')
        top_rpm = max(self.idle_speed_rpm, self.steady_speed_rpm, self.runup_start_rpm,
                      self.runup_end_rpm, self.coast_down_start_rpm)
        step_deg = top_rpm * 6.0 * self.integration_step_ns * 1e-9
        if step_deg > 5.0:
            raise ParameterError(
                f'integration_step_ns = {self.integration_step_ns} is out of range: allowed <= '
                f'{int(5.0 / (top_rpm * 6.0e-9))} ns at {top_rpm:g} rev/min (5 deg per step)')

    @property
    def displacement_period_ns(self) -> int:
        """Sample period of the displacement output [ns]."""
        return round(1e9 / self.displacement_rate_hz)


def _check_settings(settings: EngineSettings) -> None:
    """Range checks of every field (for settings built directly, not from a mapping)."""
    for f in dataclasses.fields(settings):
        info = setting_info(EngineSettings, f.name)
        v = getattr(settings, f.name)
        if info.choices is not None and v not in info.choices:
            raise ParameterError(f'{f.name} = {v!r} is not allowed: {info.range_text()}')
        if isinstance(v, bool) or not isinstance(v, int | float):
            continue
        bad = ((info.low is not None and v < info.low)
               or (info.high is not None and v > info.high) or not math.isfinite(v))
        if bad:
            unit = f' {info.unit}' if info.unit not in ('', '1') else ''
            raise ParameterError(
                f'{f.name} = {v!r} is out of range: allowed {info.range_text()}{unit}')
    settings.validate()


# ------------------------------------------------------------------------------------------
# Kinematics and cylinder pressure tables
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CylinderTables:
    """Pressure of one cylinder against its crank angle and the load.

    Attributes
    ----------
    alpha0_rad, dalpha_rad : float
        Grid: ``alpha_k = alpha0 + k dalpha``, from -2 pi to 2 pi inclusive [rad].
    loads : ndarray
        Load grid, 0..1 [1].
    motored_pa : ndarray, shape (n_loads, n_alpha)
        Pressure without combustion: gas exchange, compression, expansion,
        blowdown [Pa].
    combustion_pa : ndarray, shape (n_loads, n_alpha)
        Pressure rise of the nominal combustion, before blowdown [Pa].
    blowdown : ndarray, shape (n_alpha,)
        Weight of the closed-cylinder pressure during blowdown, 1 before the
        exhaust valve opens, 0 once blown down [1].
    mean_motored_torque_nm, mean_combustion_torque_nm : ndarray, shape (n_loads,)
        Cycle-mean gas torque of one cylinder, motored and per unit
        combustion factor [N m].
    piston_area_m2, crank_radius_m, conrod_length_m : float
        Geometry [m^2, m, m].
    intake_valve_close_rad : float
        Intake valve closing from firing TDC [rad]; before it the cylinder
        is at the manifold pressure of the current load.
    manifold_pressure_closed_pa, manifold_pressure_span_pa : float
        Manifold pressure at load 0 and its rise to load 1 [Pa].
    peak_pressure_pa, gross_imep_pa : ndarray, shape (n_loads,)
        Nominal peak pressure and gross IMEP (compression and expansion
        strokes) with combustion [Pa].
    """

    alpha0_rad: float
    dalpha_rad: float
    loads: np.ndarray
    motored_pa: np.ndarray
    combustion_pa: np.ndarray
    blowdown: np.ndarray
    mean_motored_torque_nm: np.ndarray
    mean_combustion_torque_nm: np.ndarray
    piston_area_m2: float
    crank_radius_m: float
    conrod_length_m: float
    intake_valve_close_rad: float
    manifold_pressure_closed_pa: float
    manifold_pressure_span_pa: float
    peak_pressure_pa: np.ndarray
    gross_imep_pa: np.ndarray


def cylinder_tables(settings: EngineSettings) -> CylinderTables:
    """Tabulate the cylinder pressure model (module notes) for ``settings``.

    Parameters
    ----------
    settings : EngineSettings
        Geometry, gas exchange and combustion settings.
    """
    s = settings
    r = 0.5 * s.stroke_m
    rod = s.conrod_length_m
    area = 0.25 * math.pi * s.bore_m**2
    vd = area * s.stroke_m
    vc = vd / (s.compression_ratio - 1.0)
    k = s.polytropic_exponent
    n = round(720.0 / _TABLE_STEP_DEG)
    alpha = np.linspace(-_TWO_PI, _TWO_PI, n + 1)
    dalpha = alpha[1] - alpha[0]
    pos, ds, _ = slider_crank(alpha, r, rod)
    vol = vc + area * pos
    dvol = area * ds
    ivc = math.radians(s.intake_valve_close_deg)
    evo = math.radians(s.exhaust_valve_open_deg)
    bd = math.radians(s.blowdown_duration_deg)
    closed = alpha >= ivc
    # blowdown weight: 1 before EVO, cosine down to 0 over the blowdown angle
    u = np.clip((alpha - evo) / bd, 0.0, 1.0)
    wbd = 0.5 * (1.0 + np.cos(math.pi * u))
    v_ivc = vc + area * float(slider_crank(np.array([ivc]), r, rod)[0][0])
    loads = np.linspace(0.0, 1.0, _N_LOADS)
    motored = np.empty((_N_LOADS, n + 1))
    comb = np.empty((_N_LOADS, n + 1))
    peak = np.empty(_N_LOADS)
    imep = np.empty(_N_LOADS)
    mean_mot = np.empty(_N_LOADS)
    mean_comb = np.empty(_N_LOADS)
    p_exh = s.exhaust_pressure_pa
    gross = (alpha >= -math.pi) & (alpha <= math.pi)
    for m, load in enumerate(loads):
        p_im = s.manifold_pressure_closed_pa + load * (
            s.manifold_pressure_wot_pa - s.manifold_pressure_closed_pa)
        poly = np.where(closed, p_im * (v_ivc / vol) ** k, p_im)
        pm = np.where(alpha >= evo, p_exh + (poly - p_exh) * wbd, poly)
        # exhaust stroke ends at TDC (alpha = 2 pi == -2 pi): gas exchange
        pm = np.where(alpha < ivc, p_im, pm)
        motored[m] = pm
        frac = s.heat_release_fraction_low_load + load * (
            s.heat_release_fraction_full_load - s.heat_release_fraction_low_load)
        q = (s.fuel_energy_per_air_mass_j_per_kg * frac * s.volumetric_efficiency * p_im * vd
             / (_R_AIR * s.intake_temperature_k))
        soc = math.radians(s.combustion_start_low_load_deg + load * (
            s.combustion_start_full_load_deg - s.combustion_start_low_load_deg))
        dur = math.radians(s.burn_duration_low_load_deg + load * (
            s.burn_duration_full_load_deg - s.burn_duration_low_load_deg))
        z = np.clip((alpha - soc) / dur, 0.0, None)
        xb = 1.0 - np.exp(-s.wiebe_efficiency * z ** (s.wiebe_exponent + 1.0))
        dq = q * np.gradient(xb, dalpha)
        integrand = vol ** (k - 1.0) * dq
        cum = np.concatenate(([0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * dalpha)))
        pc = (k - 1.0) * cum / vol**k
        pc = np.where(alpha < soc, 0.0, pc)
        comb[m] = pc
        p_tot = pm + pc * wbd
        peak[m] = float(np.max(p_tot))
        mean_mot[m] = _trapz((pm - s.crankcase_pressure_pa) * dvol, dalpha) / _FOUR_PI
        mean_comb[m] = _trapz(pc * wbd * dvol, dalpha) / _FOUR_PI
        imep[m] = _trapz(np.where(gross, p_tot * dvol, 0.0), dalpha) / vd
    return CylinderTables(
        alpha0_rad=-_TWO_PI, dalpha_rad=float(dalpha), loads=loads, motored_pa=motored,
        combustion_pa=comb, blowdown=wbd, mean_motored_torque_nm=mean_mot,
        mean_combustion_torque_nm=mean_comb, piston_area_m2=area, crank_radius_m=r,
        conrod_length_m=rod, intake_valve_close_rad=ivc,
        manifold_pressure_closed_pa=s.manifold_pressure_closed_pa,
        manifold_pressure_span_pa=s.manifold_pressure_wot_pa - s.manifold_pressure_closed_pa,
        peak_pressure_pa=peak, gross_imep_pa=imep,
    )


def _trapz(y: np.ndarray, dx: float) -> float:
    return float(dx * (np.sum(y) - 0.5 * (y[0] + y[-1])))


def cylinder_pressure(tables: CylinderTables, alpha_rad: np.ndarray, load: float, *,
                      combustion_factor: float = 1.0, phase_shift_rad: float = 0.0,
                      intake_load: float | None = None) -> np.ndarray:
    """Cylinder pressure, exactly as the simulator computes it.

    Parameters
    ----------
    tables : CylinderTables
        From :func:`cylinder_tables`.
    alpha_rad : array_like
        Crank angle from the cylinder's firing TDC, wrapped into [-2 pi, 2 pi) [rad].
    load : float
        Load latched for this cycle at the compression BDC [1], 0..1.
    combustion_factor : float, optional
        Scale of the combustion pressure rise [1]; 0 = motored (fuel cut).
    phase_shift_rad : float, optional
        Delay of the burn [rad] (cycle-to-cycle phasing variation).
    intake_load : float, optional
        Current load during the intake stroke (before the intake valve
        closes) [1]; ``load`` if not given.

    Returns
    -------
    ndarray
        Absolute pressure [Pa].
    """
    a = _wrap_local_np(np.asarray(alpha_rad, dtype=np.float64))
    row = np.empty((1, tables.blowdown.size))
    k_ivc = _ivc_index(tables)
    _latch_table(row, 0, tables.motored_pa, tables.combustion_pa, tables.blowdown, float(load),
                 float(combustion_factor), float(phase_shift_rad), tables.dalpha_rad, k_ivc)
    closed = np.interp(a, tables.alpha0_rad + tables.dalpha_rad * np.arange(row.shape[1]),
                       row[0])
    li = float(load if intake_load is None else intake_load)
    p_im = tables.manifold_pressure_closed_pa + li * tables.manifold_pressure_span_pa
    return np.where(a < tables.intake_valve_close_rad, p_im, closed)


def _wrap_local_np(a: np.ndarray) -> np.ndarray:
    return a - _FOUR_PI * np.floor((a + _TWO_PI) / _FOUR_PI)


def _ivc_index(tables: CylinderTables) -> int:
    """First table index whose next point lies at or after the intake valve closing."""
    k = math.floor((tables.intake_valve_close_rad - tables.alpha0_rad) / tables.dalpha_rad)
    return max(k - 1, 0)


# ------------------------------------------------------------------------------------------
# Numba kernels
# ------------------------------------------------------------------------------------------

# indices of the float parameter vector of the kernel
(P_J0, P_MREC, P_R, P_L, P_AREA, P_PCC, P_FA, P_FB, P_KP, P_KI, P_WF, P_TAU, P_IROLL,
 P_KROLL, P_CROLL, P_LEVER, P_JMEAN, P_IVC, P_COV, P_PHSTD, P_SOB, P_A0, P_DA, P_PIM0,
 P_PIMD) = range(25)
_N_PARAMS = 25
# state vector
(Y_TH, Y_W, Y_PHI, Y_PHID, Y_WF1, Y_WF2, Y_INT, Y_LOAD) = range(8)
_N_STATES = 8


@entry()
def _latch_table(cyl_tab, i, pm, pc, wbd, load, fac, shift, da, k_ivc):
    """Row ``i`` of ``cyl_tab``: closed-cylinder pressure of one cycle [Pa].

    Interpolates the load tables at the latched ``load`` and adds the
    combustion pressure rise scaled by ``fac`` and delayed by ``shift`` [rad].
    """
    na = pm.shape[1]
    nl1 = pm.shape[0] - 1
    v = min(max(load, 0.0), 1.0) * nl1
    m = min(int(v), nl1 - 1)
    fl = v - m
    du = shift / da
    for k in range(k_ivc, na):
        p = (1.0 - fl) * pm[m, k] + fl * pm[m + 1, k]
        w = wbd[k]
        if fac != 0.0 and w > 0.0:
            u = k - du
            j = math.floor(u)
            if j < 0:
                j = 0
                u = 0.0
            elif j > na - 2:
                j = na - 2
                u = float(na - 1)
            f = u - j
            c = ((1.0 - fl) * ((1.0 - f) * pc[m, j] + f * pc[m, j + 1])
                 + fl * ((1.0 - f) * pc[m + 1, j] + f * pc[m + 1, j + 1]))
            p += fac * w * c
        cyl_tab[i, k] = p


@entry()
def _wrap_local(a):
    """Wrap an angle to [-2 pi, 2 pi)."""
    return a - _FOUR_PI * math.floor((a + _TWO_PI) / _FOUR_PI)


@kernel(error_model='numpy', inline='always')
def _gas_torque(theta, load_now, prm, phase, cph, sph, cyl_tab):
    """Gas torque [N m], sum (ds/da)^2 [m^2] and its derivative [m^2/rad] at ``theta``."""
    r = prm[P_R]
    rod = prm[P_L]
    a0 = prm[P_A0]
    da = prm[P_DA]
    ivc = prm[P_IVC]
    na = cyl_tab.shape[1]
    p_im = prm[P_PIM0] + min(max(load_now, 0.0), 1.0) * prm[P_PIMD]
    sth = math.sin(theta)
    cth = math.cos(theta)
    tg = 0.0
    g = 0.0
    dg = 0.0
    for i in range(phase.shape[0]):
        sa = sth * cph[i] - cth * sph[i]
        ca = cth * cph[i] + sth * sph[i]
        root = math.sqrt(rod * rod - r * r * sa * sa)
        ds = r * sa * (1.0 + r * ca / root)
        d2s = (r * ca + r * r * (ca * ca - sa * sa) / root
               + r * r * r * r * sa * sa * ca * ca / (root * root * root))
        g += ds * ds
        dg += 2.0 * ds * d2s
        a = _wrap_local(theta - phase[i])
        if a < ivc:
            p = p_im
        else:
            u = (a - a0) / da
            k = min(math.floor(u), na - 2)
            f = u - k
            p = (1.0 - f) * cyl_tab[i, k] + f * cyl_tab[i, k + 1]
        tg += (p - prm[P_PCC]) * prm[P_AREA] * ds
    return tg, g, dg


@kernel(error_model='numpy', inline='always')
def _rhs(y, dy, prm, phase, cph, sph, cyl_tab, tgm, wt, dwt, lcmd):
    """State derivatives; returns (T_load, w', T_roll).

    ``tgm`` is the mean gas torque of the feed-forward [N m], ``wt`` and
    ``dwt`` the target speed [rad/s] and its slope [rad/s^2], ``lcmd`` the
    commanded load [1].
    """
    w = y[Y_W]
    tg, g, dg = _gas_torque(y[Y_TH], y[Y_LOAD], prm, phase, cph, sph, cyl_tab)
    err = wt - y[Y_WF2]
    tload = (tgm - (prm[P_FA] + prm[P_FB] * wt) - prm[P_JMEAN] * dwt
             - prm[P_KP] * err - prm[P_KI] * y[Y_INT])
    jj = prm[P_J0] + prm[P_MREC] * g
    djj = prm[P_MREC] * dg
    wdot = (tg - tload - (prm[P_FA] + prm[P_FB] * w) - 0.5 * djj * w * w) / jj
    troll = -(prm[P_J0] * wdot + tload)
    dy[Y_TH] = w
    dy[Y_W] = wdot
    dy[Y_PHI] = y[Y_PHID]
    dy[Y_PHID] = (troll - prm[P_CROLL] * y[Y_PHID] - prm[P_KROLL] * y[Y_PHI]) / prm[P_IROLL]
    dy[Y_WF1] = prm[P_WF] * (w - y[Y_WF1])
    dy[Y_WF2] = prm[P_WF] * (y[Y_WF1] - y[Y_WF2])
    dy[Y_INT] = err
    dy[Y_LOAD] = (lcmd - y[Y_LOAD]) / prm[P_TAU]
    return tload, wdot, troll


@entry(error_model='numpy')
def _run(
    n_steps, step0, t0_ns, h_ns, sps,
    y, prm, phase, cph, sph, cyl_tab, pm, pc, wbd, k_ivc, tm_mot, tm_comb,
    st, sv, lt, lv, ft, fv, prev_alpha, cyl_factor, normals, ev_base, ev_count,
    edge_angles, pitch, sens_f, sens_i, fault_kind, fault_ns, fault_end_ns,
    out_theta, out_w, out_x, out_tq, out_load,
    cas_step, cas_frac, cas_id, cam_step, cam_frac, cam_ok,
):
    """Advance ``n_steps`` RK4 steps from ``t0_ns``; fills the outputs, returns the counts.

    The scenario is read once per step at its start: the target speed and
    the load command as value and slope (exact inside a table segment), the
    fuel cut and the feed-forward mean gas torque held over the step.
    """
    h = h_ns * 1e-9
    ns = 0
    n_cas = 0
    n_cam = 0
    sob = prm[P_SOB]
    nl1 = tm_mot.shape[0] - 1
    k1 = np.empty(_N_STATES)
    k2 = np.empty(_N_STATES)
    k3 = np.empty(_N_STATES)
    k4 = np.empty(_N_STATES)
    yt = np.empty(_N_STATES)
    for n in range(n_steps):
        step_ns = t0_ns + n * h_ns
        t = step_ns * 1e-9
        fuel = 1.0 - piecewise_constant(ft, fv, t)
        # -- new cycle of a cylinder at its compression BDC: latch charge and combustion --
        for i in range(phase.shape[0]):
            a = _wrap_local(y[Y_TH] - phase[i])
            if prev_alpha[i] < -math.pi <= a:
                j = 2 * (ev_count[0] - ev_base)
                fac = max(cyl_factor[i] * (1.0 + prm[P_COV] * normals[j]), 0.0) * fuel
                shift = prm[P_PHSTD] * normals[j + 1]
                _latch_table(cyl_tab, i, pm, pc, wbd, y[Y_LOAD], fac, shift, prm[P_DA], k_ivc)
                ev_count[0] += 1
            prev_alpha[i] = a
        # -- scenario over the step --
        wt, dwt = piecewise_linear(st, sv, t)
        lc, dlc = piecewise_linear(lt, lv, t)
        v = min(max(y[Y_LOAD], 0.0), 1.0) * nl1
        m = min(int(v), nl1 - 1)
        fl = v - m
        tgm = (1.0 - fl) * tm_mot[m] + fl * tm_mot[m + 1] + fuel * (
            (1.0 - fl) * tm_comb[m] + fl * tm_comb[m + 1])
        # -- RK4 --
        _, _, troll = _rhs(y, k1, prm, phase, cph, sph, cyl_tab, tgm, wt, dwt, lc)
        if (step0 + n) % sps == 0:
            out_theta[ns] = y[Y_TH]
            out_w[ns] = y[Y_W]
            out_x[ns] = -prm[P_LEVER] * y[Y_PHI]
            out_tq[ns] = troll
            out_load[ns] = y[Y_LOAD]
            ns += 1
        for q in range(_N_STATES):
            yt[q] = y[q] + 0.5 * h * k1[q]
        _rhs(yt, k2, prm, phase, cph, sph, cyl_tab, tgm, wt + 0.5 * h * dwt, dwt,
             lc + 0.5 * h * dlc)
        for q in range(_N_STATES):
            yt[q] = y[q] + 0.5 * h * k2[q]
        _rhs(yt, k3, prm, phase, cph, sph, cyl_tab, tgm, wt + 0.5 * h * dwt, dwt,
             lc + 0.5 * h * dlc)
        for q in range(_N_STATES):
            yt[q] = y[q] + h * k3[q]
        _rhs(yt, k4, prm, phase, cph, sph, cyl_tab, tgm, wt + h * dwt, dwt, lc + h * dlc)
        psi0 = y[Y_TH] - sob * y[Y_PHI]
        v0 = y[Y_W] - sob * y[Y_PHID]
        for q in range(_N_STATES):
            y[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])
        psi1 = y[Y_TH] - sob * y[Y_PHI]
        v1 = y[Y_W] - sob * y[Y_PHID]
        # -- sensor edges inside the step --
        n_cas, n_cam = sensor_step(psi0, v0, psi1, v1, h_ns, step_ns, edge_angles, pitch,
                                   sens_f, sens_i, fault_kind, fault_ns, fault_end_ns,
                                   cas_step, cas_frac, cas_id, n_cas, cam_step, cam_frac,
                                   cam_ok, n_cam)
        if n_cas < 0 or n_cam < 0:
            return ns, n_cas, n_cam, n + 1
        if y[Y_TH] >= _FOUR_PI:
            y[Y_TH] -= _FOUR_PI
            sens_f[SF_REV_BASE] -= _FOUR_PI
            sens_f[SF_CAM_NEXT] -= _FOUR_PI
            sens_f[SF_EXTRA] -= _FOUR_PI
    return ns, n_cas, n_cam, n_steps


@entry()
def _torque_grid(thetas, load, prm, phase, cph, sph, cyl_tab):
    n = thetas.shape[0]
    tg = np.empty(n)
    g = np.empty(n)
    dg = np.empty(n)
    for k in range(n):
        a, b, c = _gas_torque(thetas[k], load, prm, phase, cph, sph, cyl_tab)
        tg[k] = a
        g[k] = b
        dg[k] = c
    return tg, g, dg


# ------------------------------------------------------------------------------------------
# Simulator
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class EngineBlock:
    """What the engine did in one block of time ``[t_start_ns, t_end_ns)``.

    Attributes
    ----------
    t_start_ns, t_end_ns : int
        The block, start inclusive, end exclusive [ns].
    cas_edge_ns : ndarray of int64
        All CAS edge stamps in the block, ascending, multiples of the timer
        resolution [ns].
    cam_edge_ns : ndarray of int64
        All CAM edge stamps in the block, ascending [ns].
    displacement_start_ns : int
        Time of ``displacement_m[0]`` [ns]: the first multiple of the sample
        period at or after ``t_start_ns`` (consecutive blocks continue the
        grid with no gap or overlap).
    displacement_rate_hz : float
        Sample rate [Hz]; sample ``i`` is at ``displacement_start_ns + i * 1e9 / rate``.
    displacement_m : ndarray of float64
        Engine-side displacement x of the roll-front mount [m], positive
        compressing the mount, quasi-static part included.
    load : float
        Cylinder charge (the commanded load after the manifold lag) at the
        block's last sample [1], 0..1.
    gear : int
        Gear code (``GEAR_*``).
    fuel_cut : bool
        Injection cut at the end of the block.
    mean_speed_rpm : float
        Mean crank speed over the block's samples [rev/min].
    coolant_temperature_k : float
        Coolant temperature [K].
    crank_angle_rad : ndarray of float64
        Truth: cycle crank angle of the crankshaft in [0, 4 pi) (wrapped, not
        unwrapped), 0 at cylinder-1 firing TDC [rad]. The sensors see this
        minus the block roll ``phi = -displacement_m / mount_lever_arm_m``
        when ``sensor_on_block``.
    crank_speed_rad_s : ndarray of float64
        Truth: crank angular speed [rad/s].
    roll_torque_nm : ndarray of float64
        Truth: torque on the engine block about the crank axis, positive in
        the crank's sense of rotation, ``-(J0 w' + T_load)`` [N m].
    """

    t_start_ns: int
    t_end_ns: int
    cas_edge_ns: np.ndarray
    cam_edge_ns: np.ndarray
    displacement_start_ns: int
    displacement_rate_hz: float
    displacement_m: np.ndarray
    load: float
    gear: int
    fuel_cut: bool
    mean_speed_rpm: float
    coolant_temperature_k: float
    crank_angle_rad: np.ndarray
    crank_speed_rad_s: np.ndarray
    roll_torque_nm: np.ndarray


class EngineSimulator:
    """Stateful engine simulator: :meth:`advance` returns the next block.

    Parameters
    ----------
    settings : EngineSettings
        All settings, the seed included; the same settings give bit-identical
        blocks, whatever the block lengths.

    Raises
    ------
    ParameterError
        For a setting out of range (one line naming it).

    Examples
    --------
    >>> sim = EngineSimulator(EngineSettings(scenario='idle_d'))
    >>> block = sim.advance(10_000_000)          # the first 10 ms
    >>> len(block.displacement_m)
    100
    """

    _EVENT_CHUNK = 1024         # combustion events drawn at a time
    _MAX_CHUNK_STEPS = 20000    # integration steps per kernel call at most

    def __init__(self, settings: EngineSettings) -> None:
        _check_settings(settings)
        s = settings
        self._settings = s
        streams = random_streams(s.seed)
        self._wheel = make_wheel(
            teeth_per_rev=s.wheel_teeth, missing_teeth=s.wheel_missing_teeth,
            tooth0_angle_deg=s.tooth0_angle_deg, cam_edge_angle_deg=s.cam_edge_angle_deg,
            tooth_error_std_deg=s.tooth_pitch_error_std_deg, rng=streams['tooth_error'])
        self._cyl_factor = 1.0 + s.cylinder_variation * streams['cylinder'].uniform(-1.0, 1.0, 4)
        self._comb_rng = streams['combustion']
        self._cas_stamper = EdgeStamper(s.edge_jitter_std_ns, s.timer_resolution_ns,
                                        streams['cas_jitter'])
        self._cam_stamper = EdgeStamper(s.edge_jitter_std_ns, s.timer_resolution_ns,
                                        streams['cam_jitter'])
        self._scenario = build_scenario(s)
        self._kt = self._scenario.kernel_tables()
        self._tables = tab = cylinder_tables(s)
        self._phase = np.radians(np.array(CYLINDER_PHASE_DEG))
        self._cph = np.cos(self._phase)
        self._sph = np.sin(self._phase)
        self._tm_mot = 4.0 * tab.mean_motored_torque_nm
        self._tm_comb = float(np.sum(self._cyl_factor)) * tab.mean_combustion_torque_nm
        self._params = self._make_params()
        self._h_ns = int(s.integration_step_ns)
        self._sps = s.displacement_period_ns // self._h_ns
        self._lookahead_ns = max(self._cas_stamper.lookahead_ns, self._cam_stamper.lookahead_ns)
        self._fault_kind = FAULT_KINDS.index(s.fault_kind)
        self._fault_ns = round(s.fault_time_s * 1e9)
        self._fault_end_ns = self._fault_ns + round(s.dropout_duration_s * 1e9)
        # integration state
        self._step = 0                       # global index of the next step
        self._t_ns = 0                       # block time reached by advance()
        self._y = np.zeros(_N_STATES)
        self._cyl_tab = np.zeros((4, self._tables.blowdown.size))
        self._k_ivc = _ivc_index(self._tables)
        self._prev_alpha = np.zeros(4)
        self._ev_count = np.zeros(1, dtype=np.int64)
        self._ev_base = 0
        self._normals = np.empty(0)
        self._start_on_periodic_solution()
        psi0 = self._y[Y_TH] - (1.0 if s.sensor_on_block else 0.0) * self._y[Y_PHI]
        self._sens_f, self._sens_i = sensor_initial_state(self._wheel, psi0)
        self._edge_angles = self._wheel.edge_angles_rad()
        # outputs computed ahead of the block end, kept for the next block
        self._pend_cas = np.empty(0, dtype=np.int64)
        self._pend_cam = np.empty(0, dtype=np.int64)
        self._pend_t = np.empty(0, dtype=np.int64)
        self._pend = np.empty((5, 0))

    # -- public --------------------------------------------------------------------------

    @property
    def time_ns(self) -> int:
        """End of the last block returned by :meth:`advance` (0 before the first) [ns]."""
        return self._t_ns

    @property
    def settings(self) -> EngineSettings:
        """The settings the simulator was built with."""
        return self._settings

    @property
    def scenario(self) -> Scenario:
        """The scenario being driven."""
        return self._scenario

    @property
    def wheel(self) -> CrankWheel:
        """The crank wheel, with this seed's tooth errors."""
        return self._wheel

    @property
    def tables(self) -> CylinderTables:
        """The cylinder pressure tables."""
        return self._tables

    @property
    def cylinder_factors(self) -> np.ndarray:
        """Fixed combustion factors of cylinders 1..4 [1]."""
        return self._cyl_factor.copy()

    @property
    def combustion_events(self) -> int:
        """Cylinder cycles started so far (each draws a combustion variation) [1]."""
        return int(self._ev_count[0])

    def advance(self, t_end_ns: int) -> EngineBlock:
        """Simulate from :attr:`time_ns` to ``t_end_ns`` and return that block.

        Parameters
        ----------
        t_end_ns : int
            End of the block, exclusive [ns], >= :attr:`time_ns`.

        Raises
        ------
        ParameterError
            If ``t_end_ns`` lies before the current time.
        """
        t_end_ns = int(t_end_ns)
        t_start_ns = self._t_ns
        if t_end_ns < t_start_ns:
            raise ParameterError(
                f't_end_ns = {t_end_ns} is out of range: allowed >= the simulator time '
                f'{t_start_ns} ns')
        need_ns = t_end_ns + self._lookahead_ns
        n_steps = max(0, -(-(need_ns - self._step * self._h_ns) // self._h_ns))
        while n_steps > 0:              # in chunks, to bound the buffers of a long call
            chunk = min(n_steps, self._MAX_CHUNK_STEPS)
            self._integrate(chunk)
            n_steps -= chunk
        self._t_ns = t_end_ns
        return self._emit(t_start_ns, t_end_ns)

    # -- internals -----------------------------------------------------------------------

    def _make_params(self) -> np.ndarray:
        s = self._settings
        tab = self._tables
        p = np.zeros(_N_PARAMS)
        j0 = s.crank_inertia_kg_m2
        theta = np.linspace(0.0, _FOUR_PI, 2880, endpoint=False)
        g = sum(slider_crank(theta - ph, tab.crank_radius_m, tab.conrod_length_m)[1] ** 2
                for ph in np.radians(CYLINDER_PHASE_DEG))
        jmean = j0 + s.reciprocating_mass_kg * float(np.mean(g))
        wg = _TWO_PI * s.governor_bandwidth_hz
        wr = _TWO_PI * s.roll_frequency_hz
        p[P_J0] = j0
        p[P_MREC] = s.reciprocating_mass_kg
        p[P_R] = tab.crank_radius_m
        p[P_L] = tab.conrod_length_m
        p[P_AREA] = tab.piston_area_m2
        p[P_PCC] = s.crankcase_pressure_pa
        p[P_FA] = s.friction_torque_nm
        p[P_FB] = s.friction_viscous_nm_s_per_rad
        p[P_KP] = 2.0 * wg * jmean
        p[P_KI] = wg * wg * jmean
        p[P_WF] = _TWO_PI * s.governor_filter_hz
        p[P_TAU] = s.manifold_time_constant_s
        p[P_IROLL] = s.roll_inertia_kg_m2
        p[P_KROLL] = s.roll_inertia_kg_m2 * wr * wr
        p[P_CROLL] = 2.0 * s.roll_damping_ratio * s.roll_inertia_kg_m2 * wr
        p[P_LEVER] = s.mount_lever_arm_m
        p[P_JMEAN] = jmean
        p[P_IVC] = math.radians(s.intake_valve_close_deg)
        p[P_COV] = s.combustion_cov
        p[P_PHSTD] = math.radians(s.combustion_phase_std_deg)
        p[P_SOB] = 1.0 if s.sensor_on_block else 0.0
        p[P_A0] = tab.alpha0_rad
        p[P_DA] = tab.dalpha_rad
        p[P_PIM0] = tab.manifold_pressure_closed_pa
        p[P_PIMD] = tab.manifold_pressure_span_pa
        return p

    def _start_on_periodic_solution(self) -> None:
        """Initial state on the periodic solution at the scenario's start (no transient)."""
        p = self._params
        tab = self._tables
        load0 = self._scenario.load_at(0.0)
        fuel0 = 0.0 if self._scenario.fuel_cut_at(0.0) else 1.0
        w_t = self._scenario.target_speed_rpm(0.0) * _RPM
        for i in range(4):
            _latch_table(self._cyl_tab, i, tab.motored_pa, tab.combustion_pa, tab.blowdown,
                         load0, float(self._cyl_factor[i] * fuel0), 0.0, tab.dalpha_rad,
                         self._k_ivc)
        m = 2880
        theta = np.linspace(0.0, _FOUR_PI, m + 1)
        tg, g, dg = _torque_grid(theta, load0, p, self._phase, self._cph, self._sph,
                                 self._cyl_tab)
        dth = theta[1] - theta[0]
        t_mean = _trapz(tg, dth) / _FOUR_PI
        de = np.concatenate(([0.0], np.cumsum(0.5 * (tg[1:] + tg[:-1] - 2.0 * t_mean) * dth)))
        jj = p[P_J0] + p[P_MREC] * g
        djj = p[P_MREC] * dg
        e0 = 0.5 * p[P_JMEAN] * w_t**2
        for _ in range(50):
            w = np.sqrt(2.0 * np.maximum(e0 + de, 1e-9) / jj)
            period = _trapz(1.0 / w, dth)
            ratio = (_FOUR_PI / period) / w_t
            e0 /= ratio**2
            if abs(ratio - 1.0) < 1e-13:
                break
        w = np.sqrt(2.0 * (e0 + de) / jj)
        t_load = t_mean - (p[P_FA] + p[P_FB] * w_t)
        wdot = ((tg - t_mean) - 0.5 * djj * w * w) / jj
        troll = -(p[P_J0] * wdot + t_load)
        # roll: harmonic steady state of the periodic roll torque
        tt = np.concatenate(([0.0], np.cumsum(0.5 * (1.0 / w[1:] + 1.0 / w[:-1]) * dth)))
        period = tt[-1]
        nt = 2048
        tu = np.arange(nt) * (period / nt)
        spec = np.fft.rfft(np.interp(tu, tt, troll)) / nt
        om = _TWO_PI / period * np.arange(spec.size)
        h = 1.0 / (p[P_KROLL] - p[P_IROLL] * om**2 + 1j * p[P_CROLL] * om)
        coef = spec * h
        coef[1:] *= 2.0
        if nt % 2 == 0:
            coef[-1] /= 2.0
        phi0 = float(np.real(np.sum(coef)))
        phid0 = float(np.real(np.sum(1j * om * coef)))
        y = self._y
        y[Y_TH] = 0.0
        y[Y_W] = float(w[0])
        y[Y_PHI] = phi0
        y[Y_PHID] = phid0
        y[Y_WF1] = w_t
        y[Y_WF2] = w_t
        y[Y_INT] = 0.0
        y[Y_LOAD] = load0
        self._prev_alpha[:] = [_wrap_local(-ph) for ph in self._phase]

    def _ensure_normals(self, n_events: int) -> None:
        used = int(self._ev_count[0]) - self._ev_base
        self._normals = self._normals[2 * used:]
        self._ev_base = int(self._ev_count[0])
        while self._normals.size < 2 * n_events:
            new = self._comb_rng.standard_normal(2 * self._EVENT_CHUNK)
            self._normals = np.concatenate((self._normals, new))

    def _integrate(self, n_steps: int) -> None:
        s = self._settings
        tab = self._tables
        self._ensure_normals(n_steps + 8)
        n_samp = n_steps // self._sps + 2
        out = np.empty((5, n_samp))
        cap = 4 * n_steps + 16
        cas_step = np.empty(cap, dtype=np.int64)
        cas_frac = np.empty(cap)
        cas_id = np.empty(cap, dtype=np.int64)
        cam_step = np.empty(n_steps // 4 + 8, dtype=np.int64)
        cam_frac = np.empty(n_steps // 4 + 8)
        cam_ok = np.empty(n_steps // 4 + 8, dtype=np.int64)
        st, sv, lt, lv, ft, fv = self._kt
        step0 = self._step
        ns, n_cas, n_cam, done = _run(
            n_steps, step0, step0 * self._h_ns, self._h_ns, self._sps,
            self._y, self._params, self._phase, self._cph, self._sph, self._cyl_tab,
            tab.motored_pa, tab.combustion_pa, tab.blowdown, self._k_ivc,
            self._tm_mot, self._tm_comb, st, sv, lt, lv, ft, fv,
            self._prev_alpha, self._cyl_factor,
            self._normals, self._ev_base, self._ev_count,
            self._edge_angles, self._wheel.pitch_rad, self._sens_f, self._sens_i,
            self._fault_kind, self._fault_ns, self._fault_end_ns,
            out[0], out[1], out[2], out[3], out[4],
            cas_step, cas_frac, cas_id, cam_step, cam_frac, cam_ok,
        )
        if n_cas < 0 or n_cam < 0 or done != n_steps:
            raise ParameterError(
                f'engine speed too high for integration_step_ns = {s.integration_step_ns}: '
                'edge buffer full')
        self._step += n_steps
        first = -(-step0 // self._sps) * self._sps
        t_samp = (first + self._sps * np.arange(ns, dtype=np.int64)) * self._h_ns
        self._pend_t = np.concatenate((self._pend_t, t_samp))
        self._pend = np.concatenate((self._pend, out[:, :ns]), axis=1)
        ids = cas_id[:n_cas]
        cas = self._cas_stamper.stamp(cas_step[:n_cas], cas_frac[:n_cas],
                                      jittered=ids != ID_SPURIOUS)[ids != ID_SUPPRESSED]
        cam = self._cam_stamper.stamp(cam_step[:n_cam], cam_frac[:n_cam])[cam_ok[:n_cam] != 0]
        self._pend_cas = np.sort(np.concatenate((self._pend_cas, cas)), kind='stable')
        self._pend_cam = np.sort(np.concatenate((self._pend_cam, cam)), kind='stable')

    def _emit(self, t_start_ns: int, t_end_ns: int) -> EngineBlock:
        s = self._settings
        # An edge at t = 0 can be stamped before it by its jitter; the sensors
        # start observing at the first block's start, so such an edge is not seen.
        self._pend_cas = self._pend_cas[np.searchsorted(self._pend_cas, t_start_ns, 'left'):]
        self._pend_cam = self._pend_cam[np.searchsorted(self._pend_cam, t_start_ns, 'left'):]
        kc = int(np.searchsorted(self._pend_cas, t_end_ns, side='left'))
        km = int(np.searchsorted(self._pend_cam, t_end_ns, side='left'))
        ks = int(np.searchsorted(self._pend_t, t_end_ns, side='left'))
        cas, self._pend_cas = self._pend_cas[:kc], self._pend_cas[kc:]
        cam, self._pend_cam = self._pend_cam[:km], self._pend_cam[km:]
        samples, self._pend = self._pend[:, :ks], self._pend[:, ks:]
        self._pend_t = self._pend_t[ks:]
        period = s.displacement_period_ns
        d_start = -(-t_start_ns // period) * period
        t_last = max(t_end_ns - 1, 0) * 1e-9
        if ks:
            mean_rpm = float(np.mean(samples[1])) / _RPM
            load = float(samples[4, -1])
        else:
            mean_rpm = float(self._y[Y_W]) / _RPM
            load = float(self._y[Y_LOAD])
        return EngineBlock(
            t_start_ns=t_start_ns, t_end_ns=t_end_ns, cas_edge_ns=cas, cam_edge_ns=cam,
            displacement_start_ns=int(d_start), displacement_rate_hz=float(s.displacement_rate_hz),
            displacement_m=samples[2].copy(), load=load, gear=int(self._scenario.gear),
            fuel_cut=self._scenario.fuel_cut_at(t_last), mean_speed_rpm=mean_rpm,
            coolant_temperature_k=float(s.coolant_temperature_k),
            crank_angle_rad=samples[0].copy(), crank_speed_rad_s=samples[1].copy(),
            roll_torque_nm=samples[3].copy(),
        )


def simulate(settings: EngineSettings, *, duration_s: float,
             block_s: float = 0.01) -> list[EngineBlock]:
    """Batch form: simulate ``duration_s`` in blocks of ``block_s`` from t = 0.

    Parameters
    ----------
    settings : EngineSettings
        All settings, the seed included.
    duration_s : float
        Simulated time [s], > 0.
    block_s : float, optional
        Block length [s] (the last block is cut at ``duration_s``).

    Returns
    -------
    list of EngineBlock
        Consecutive blocks tiling ``[0, duration_s)``.
    """
    if not duration_s > 0.0:
        raise ParameterError(f'duration_s = {duration_s!r} is out of range: allowed > 0 s')
    if not block_s > 0.0:
        raise ParameterError(f'block_s = {block_s!r} is out of range: allowed > 0 s')
    sim = EngineSimulator(settings)
    end_ns = round(duration_s * 1e9)
    blk_ns = max(1, round(block_s * 1e9))
    blocks = []
    t = 0
    while t < end_ns:
        t = min(t + blk_ns, end_ns)
        blocks.append(sim.advance(t))
    return blocks
