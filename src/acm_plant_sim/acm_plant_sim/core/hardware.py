"""One simulated unit of real hardware: what the datasheet does not say (no ROS).

The controller and the estimator know the nominal datasheet values (Tables 2 and 3,
:mod:`acm_model.params`) and what they calibrate or adapt themselves. A real unit
differs: its coil has iron, joints, leakage and eddy currents, its amplifier switches
with dead time and measures its current with an offset, its copper warms, its rubber is
stiffer in the cold. :class:`HardwareUnit` describes one such unit, the truth the
simulator (:class:`~acm_plant_sim.core.mount_plant.MountPlant`) integrates and no
controller ever receives; :func:`draw_unit` draws one from the tolerance distributions
of :data:`POPULATION` (seeded), at an ambient temperature. ``docs/hardware.md`` gives
each effect's size and source and what it costs the controllers.

Every effect can be switched off on its own (:meth:`HardwareUnit.only`,
:meth:`HardwareUnit.without`, names in :data:`EFFECTS`), for studies of one effect at a
time; :func:`ideal_unit` is the datasheet unit itself (the simulator then runs the
ideal model exactly as before).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from acm_model.errors import ParameterError
from acm_model.params import ActuatorParams, MountParams
from acm_model.temperature import (
    REFERENCE_TEMPERATURE_C,
    copper_resistance_factor,
    mount_at_temperature,
)

__all__ = [
    'AMPLIFIER_DATASHEET',
    'EFFECTS',
    'POPULATION',
    'AmplifierDatasheet',
    'AmplifierTruth',
    'CoilTruth',
    'HardwareUnit',
    'MountTruth',
    'ThermalTruth',
    'draw_unit',
    'ideal_unit',
]


@dataclass(frozen=True)
class CoilTruth:
    """The two coils and their magnetic circuit, as built.

    Attributes
    ----------
    flux_constant_scale : float
        Lambda of the unit over the datasheet's (pole area, fringing) [1].
    iron_gap_m : float
        Reluctance of the iron path and its joints, as an equivalent air gap added to each
        coil's gap [m] (0: ideal iron).
    leakage_inductance_h : float
        Inductance of the flux that links the coil without crossing the gap [H].
    core_loss_resistance_ohm : float
        Eddy currents in the solid iron, as a resistance across the magnetising branch
        [ohm] (inf: laminated, no eddy currents).
    saturation_flux_density_t : float
        Gap flux density the iron limits the flux to [T]: the gap's flux density is
        ``B_lin / (1 + (B_lin / B_sat)^6)^(1/6)`` of the unsaturated ``B_lin`` (0.89
        ``B_sat`` at ``B_lin = B_sat``, 2 % short at 0.72 ``B_sat``) (inf: no saturation).
    coercive_current_a : float
        Hysteresis: the coercive magnetomotive force over the turns [A] (0: none).
    resistance_scale : tuple of float
        Each coil's copper resistance at 20 degC over the datasheet's [1].
    """

    flux_constant_scale: float = 1.0
    iron_gap_m: float = 0.0
    leakage_inductance_h: float = 0.0
    core_loss_resistance_ohm: float = math.inf
    saturation_flux_density_t: float = math.inf
    coercive_current_a: float = 0.0
    resistance_scale: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True)
class AmplifierTruth:
    """The H-bridge amplifier and its current sensing, as built.

    Attributes
    ----------
    pwm_frequency_hz : float
        Switching frequency [Hz]; the duty is computed once a period from the samples
        of its start (a one-period digital delay) (0: continuous, ideal).
    dead_time_s : float
        Dead time of each half-bridge [s]: a voltage error ``2 t_d f_pwm (V_bus + V_d)``
        against the current's sign.
    diode_drop_v : float
        Body-diode forward drop conducting during the dead time [V].
    switch_resistance_ohm : float
        On-resistance of one switch [ohm] (two in the coil's path).
    supply_resistance_ohm : float
        Battery and harness resistance [ohm]: the bus sags with the current drawn.
    current_sense_offset_a : tuple of float
        Each coil's current-measurement offset [A] (the shunt amplifier's, as it comes
        out of the ADC: the firmware's auto-zero removes it to within the ADC's LSB, see
        :class:`AmplifierDatasheet`).
    current_sense_gain : tuple of float
        Each coil's current-measurement gain [1].
    current_sense_lsb_a : float
        Current ADC resolution [A] (0: not quantised).
    """

    pwm_frequency_hz: float = 0.0
    dead_time_s: float = 0.0
    diode_drop_v: float = 0.0
    switch_resistance_ohm: float = 0.0
    supply_resistance_ohm: float = 0.0
    current_sense_offset_a: tuple[float, float] = (0.0, 0.0)
    current_sense_gain: tuple[float, float] = (1.0, 1.0)
    current_sense_lsb_a: float = 0.0


@dataclass(frozen=True)
class AmplifierDatasheet:
    """The amplifier's datasheet: the nominal values its firmware is written for.

    The firmware inside the plant (:mod:`acm_plant_sim.core.hardware_kernel`) compensates
    the bridge's dead time and switch drops with these values, never with a unit's
    (:class:`AmplifierTruth`). They are the centres of the population's ranges
    (:data:`POPULATION`): the PWM frequency the firmware sets, the gate driver's dead time,
    a MOSFET's body-diode drop and hot on-resistance.

    Attributes
    ----------
    pwm_frequency_hz : float
        Switching frequency [Hz].
    dead_time_s : float
        Dead time of each half-bridge [s].
    diode_drop_v : float
        Body-diode forward drop [V].
    switch_resistance_ohm : float
        On-resistance of one switch [ohm].
    current_sense_lsb_a : float
        Current ADC resolution [A].
    """

    pwm_frequency_hz: float = 20000.0
    dead_time_s: float = 0.6e-6
    diode_drop_v: float = 0.75
    switch_resistance_ohm: float = 0.02
    current_sense_lsb_a: float = 10.0 / 4096

    def dead_time_voltage_v(self, supply_v: float) -> float:
        """The dead time's mean voltage error at ``supply_v`` [V]: ``2 t_d f_pwm (V_s + V_d)``
        (the bridge's model, :mod:`acm_plant_sim.core.hardware_kernel`)."""
        return 2.0 * self.dead_time_s * self.pwm_frequency_hz * (supply_v + self.diode_drop_v)


#: The amplifier's nominal values (what the firmware knows).
AMPLIFIER_DATASHEET = AmplifierDatasheet()


@dataclass(frozen=True)
class ThermalTruth:
    """The coils' copper temperature.

    Attributes
    ----------
    thermal_resistance_k_per_w : float
        From the copper of one coil to the ambient [K/W] (0: the copper keeps its
        initial temperature).
    thermal_capacitance_j_per_k : float
        Heat capacity of one coil with its potting [J/K].
    initial_rise_k : float
        Copper above the ambient at the start (the engine bay, earlier running) [K].
    enabled : bool
        Whether the copper has a temperature at all (False: the datasheet's resistance,
        copper at 20 degC).
    """

    enabled: bool = False
    thermal_resistance_k_per_w: float = 0.0
    thermal_capacitance_j_per_k: float = 200.0
    initial_rise_k: float = 0.0


@dataclass(frozen=True)
class MountTruth:
    """The rubber and fluid of the unit.

    Attributes
    ----------
    stiffness_scale : float
        The rubber parts (K_r, 1/C_b) at 23 degC over the datasheet's [1].
    runner_spring_scale : float
        The runner's spring K_c at 23 degC over the datasheet's [1].
    damping_scale : float
        The runner's rubber damping R_c at 23 degC over the datasheet's [1].
    compound_spread : float
        How much more (> 1) or less this compound changes with temperature than the
        nominal curve (:func:`acm_model.temperature.rubber_stiffness_factor`) [1].
    temperature_dependent : bool
        Whether the rubber and the fluid follow the ambient temperature (False: the
        23 degC values).
    """

    stiffness_scale: float = 1.0
    runner_spring_scale: float = 1.0
    damping_scale: float = 1.0
    compound_spread: float = 1.0
    temperature_dependent: bool = False


#: Effect names and the fields (``part.field``) each sets; the rest of the unit is ideal
#: when :meth:`HardwareUnit.only` keeps one.
EFFECTS: dict[str, tuple[str, ...]] = {
    'pole_area': ('coil.flux_constant_scale',),
    'iron_gap': ('coil.iron_gap_m',),
    'leakage': ('coil.leakage_inductance_h',),
    'eddy': ('coil.core_loss_resistance_ohm',),
    'saturation': ('coil.saturation_flux_density_t',),
    'hysteresis': ('coil.coercive_current_a',),
    'coil_resistance': ('coil.resistance_scale',),
    'pwm': (
        'amplifier.pwm_frequency_hz',
        'amplifier.dead_time_s',
        'amplifier.diode_drop_v',
        'amplifier.switch_resistance_ohm',
    ),
    'supply': ('amplifier.supply_resistance_ohm',),
    'sense_offset': ('amplifier.current_sense_offset_a',),
    'sense_gain': ('amplifier.current_sense_gain',),
    'sense_quantisation': ('amplifier.current_sense_lsb_a',),
    'thermal': (
        'thermal.enabled',
        'thermal.thermal_resistance_k_per_w',
        'thermal.initial_rise_k',
    ),
    'rubber_spread': (
        'mount.stiffness_scale',
        'mount.runner_spring_scale',
        'mount.damping_scale',
        'mount.compound_spread',
    ),
    'temperature': ('mount.temperature_dependent',),
}


@dataclass(frozen=True)
class HardwareUnit:
    """One unit of the ACM as built, at its ambient temperature.

    Attributes
    ----------
    label : str
        Names the unit (``'ideal'``, ``'seed 7'``).
    ambient_c : float
        Ambient temperature of the mount and the coils [degC].
    coil, amplifier, thermal, mount
        The parts (:class:`CoilTruth`, :class:`AmplifierTruth`, :class:`ThermalTruth`,
        :class:`MountTruth`).
    """

    label: str = 'ideal'
    ambient_c: float = REFERENCE_TEMPERATURE_C
    coil: CoilTruth = field(default_factory=CoilTruth)
    amplifier: AmplifierTruth = field(default_factory=AmplifierTruth)
    thermal: ThermalTruth = field(default_factory=ThermalTruth)
    mount: MountTruth = field(default_factory=MountTruth)

    # -- the truth the simulator integrates -----------------------------------------
    @property
    def is_ideal(self) -> bool:
        """True when the unit is the datasheet's (the simulator's ideal model)."""
        m = self.mount
        return (
            self.coil == CoilTruth()
            and self.amplifier == AmplifierTruth()
            and not self.thermal.enabled
            and dataclasses.replace(m, compound_spread=1.0, temperature_dependent=False)
            == MountTruth()
            and (not m.temperature_dependent or self.ambient_c == REFERENCE_TEMPERATURE_C)
        )

    def true_mount(self, nominal: MountParams) -> MountParams:
        """The unit's mount (rubber spread, at its temperature) from the datasheet's."""
        m = self.mount
        out = nominal.scaled(
            main_stiffness_n_per_m=m.stiffness_scale,
            volumetric_compliance_m5_per_n=1.0 / m.stiffness_scale,
            actuator_stiffness_n_per_m=m.runner_spring_scale,
            actuator_damping_n_s_per_m=m.damping_scale,
        )
        if m.temperature_dependent:
            out = mount_at_temperature(out, self.ambient_c, stiffness_spread=m.compound_spread)
        return out

    def true_actuator(self, nominal: ActuatorParams) -> ActuatorParams:
        """The unit's actuator: its pole area (Lambda) from the datasheet's.

        Resistances are per coil and thermal: :meth:`resistance_20c_ohm`.
        """
        return dataclasses.replace(
            nominal, pole_area_m2=nominal.pole_area_m2 * self.coil.flux_constant_scale
        )

    def resistance_20c_ohm(self, nominal: ActuatorParams) -> tuple[float, float]:
        """Each coil's copper resistance at 20 degC [ohm]."""
        r = nominal.coil_resistance_ohm
        return (r * self.coil.resistance_scale[0], r * self.coil.resistance_scale[1])

    @property
    def initial_copper_c(self) -> float:
        """Copper temperature at the start [degC] (20 without the thermal effect)."""
        if not self.thermal.enabled:
            return 20.0
        return self.ambient_c + self.thermal.initial_rise_k

    def resistance_ohm(self, nominal: ActuatorParams, copper_c: float) -> tuple[float, float]:
        """Each coil's resistance with its copper at ``copper_c`` [ohm]."""
        f = copper_resistance_factor(copper_c)
        r1, r2 = self.resistance_20c_ohm(nominal)
        return (r1 * f, r2 * f)

    # -- one effect at a time ----------------------------------------------------------
    def only(self, effects: Iterable[str]) -> HardwareUnit:
        """This unit with every effect but ``effects`` (names of :data:`EFFECTS`) ideal."""
        keep = _check_effects(effects)
        return self.without(set(EFFECTS) - keep)

    def without(self, effects: Iterable[str]) -> HardwareUnit:
        """This unit with ``effects`` (names of :data:`EFFECTS`) made ideal."""
        ideal = ideal_unit()
        out = self
        for name in _check_effects(effects):
            for path in EFFECTS[name]:
                out = _set(out, path, _get(ideal, path))
        return out

    def describe(self) -> dict:
        """The unit as plain data (for reports and bags' metadata)."""
        return dataclasses.asdict(self)


def ideal_unit() -> HardwareUnit:
    """The datasheet unit at 23 degC: the simulator's ideal model."""
    return HardwareUnit()


def _check_effects(effects: Iterable[str]) -> set[str]:
    names = {str(e) for e in effects}
    bad = sorted(names - set(EFFECTS))
    if bad:
        raise ParameterError(
            f'unknown hardware effect {", ".join(bad)} (known: {", ".join(EFFECTS)})'
        )
    return names


def _get(unit: HardwareUnit, path: str):
    obj = unit
    for part in path.split('.'):
        obj = getattr(obj, part)
    return obj


def _set(unit: HardwareUnit, path: str, value) -> HardwareUnit:
    parts = path.split('.')
    if len(parts) == 1:
        return dataclasses.replace(unit, **{parts[0]: value})
    sub = getattr(unit, parts[0])
    return dataclasses.replace(unit, **{parts[0]: dataclasses.replace(sub, **{parts[1]: value})})


@dataclass(frozen=True)
class Tolerance:
    """One drawn quantity: ``kind`` 'normal' (mean, sd, clipped to [low, high]) or
    'uniform' (low, high); ``source`` says where the figure comes from."""

    kind: str
    a: float
    b: float
    low: float = -math.inf
    high: float = math.inf
    source: str = ''

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == 'normal':
            return float(np.clip(rng.normal(self.a, self.b), self.low, self.high))
        return float(rng.uniform(self.a, self.b))


#: The tolerance distributions a unit is drawn from (``docs/hardware.md`` has the table
#: and the reasoning behind each figure).
POPULATION: dict[str, Tolerance] = {
    'coil.flux_constant_scale': Tolerance(
        'normal', 1.0, 0.05, 0.85, 1.15, 'pole area, shim and fringing: machining +-0.05 mm'
    ),
    'coil.iron_gap_m': Tolerance(
        'uniform', 0.02e-3, 0.08e-3, source='solid-iron path and two joints, 0.02-0.1 mm'
    ),
    'coil.leakage_inductance_h': Tolerance(
        'uniform', 0.5e-3, 2.0e-3, source='leakage 3-11 % of the 18 mH gap inductance'
    ),
    'coil.core_loss_resistance_ohm': Tolerance(
        'uniform', 20.0, 130.0, source='solid iron: eddy time constant L/R_fe 0.14-0.9 ms'
    ),
    'coil.saturation_flux_density_t': Tolerance(
        'uniform', 0.75, 0.95, source='yoke necks at 1.0-1.4 T while the gap is at 0.54 T'
    ),
    'coil.coercive_current_a': Tolerance(
        'uniform', 0.015, 0.075, source='soft iron, 5-30 A-turns coercive over 400 turns'
    ),
    'coil.resistance_scale': Tolerance(
        'normal', 1.0, 0.02, 0.94, 1.06, source='magnet wire and winding, +-2 % (1 sigma)'
    ),
    'amplifier.pwm_frequency_hz': Tolerance('uniform', 20000.0, 20000.0, source='20 kHz PWM'),
    'amplifier.dead_time_s': Tolerance(
        'uniform', 0.2e-6, 1.0e-6, source='automotive gate drivers, 0.2-1 us'
    ),
    'amplifier.diode_drop_v': Tolerance('uniform', 0.6, 0.9, source='MOSFET body diode'),
    'amplifier.switch_resistance_ohm': Tolerance(
        'uniform', 0.01, 0.03, source='automotive MOSFET R_ds(on) when hot'
    ),
    'amplifier.supply_resistance_ohm': Tolerance(
        'uniform', 0.02, 0.10, source='battery internal resistance and harness'
    ),
    'amplifier.current_sense_offset_a': Tolerance(
        'normal', 0.0, 0.015, -0.05, 0.05, source='shunt amplifier offset (auto-zeroed)'
    ),
    'amplifier.current_sense_gain': Tolerance(
        'normal', 1.0, 0.007, 0.98, 1.02, source='shunt 0.5 % and amplifier gain, +-2 % worst'
    ),
    'amplifier.current_sense_lsb_a': Tolerance(
        'uniform', 10.0 / 4096, 10.0 / 4096, source='12-bit ADC over +-5 A'
    ),
    'thermal.thermal_resistance_k_per_w': Tolerance(
        'uniform', 2.0, 4.0, source='potted coil to housing and air, 2-4 K/W'
    ),
    'thermal.thermal_capacitance_j_per_k': Tolerance(
        'uniform', 150.0, 300.0, source='copper and potting of one coil'
    ),
    'thermal.initial_rise_k': Tolerance(
        'uniform', 10.0, 40.0, source='engine bay and earlier running above the ambient'
    ),
    'mount.stiffness_scale': Tolerance(
        'normal', 1.0, 0.06, 0.85, 1.15, source='rubber hardness +-5 Shore A: +-15 % worst'
    ),
    'mount.runner_spring_scale': Tolerance(
        'normal', 1.0, 0.06, 0.85, 1.15, source='runner rubber spring, as the main rubber'
    ),
    'mount.damping_scale': Tolerance(
        'normal', 1.0, 0.1, 0.7, 1.3, source='rubber loss factor spread'
    ),
    'mount.compound_spread': Tolerance(
        'normal', 1.0, 0.15, 0.6, 1.4, source='batch-to-batch temperature behaviour'
    ),
}

#: Quantities drawn per coil (two values).
_PER_COIL = {
    'coil.resistance_scale',
    'amplifier.current_sense_offset_a',
    'amplifier.current_sense_gain',
}


def draw_unit(seed: int, *, ambient_c: float = REFERENCE_TEMPERATURE_C) -> HardwareUnit:
    """Unit number ``seed`` of the population (:data:`POPULATION`) at ``ambient_c`` [degC].

    The same seed gives the same unit at every temperature (its parts do not change with
    the weather; their behaviour does).

    >>> u = draw_unit(3, ambient_c=-20.0)
    >>> u == draw_unit(3, ambient_c=-20.0), u.coil == draw_unit(3, ambient_c=80.0).coil
    (True, True)
    """
    if not -40.0 <= float(ambient_c) <= 125.0:
        raise ParameterError(f'ambient_c = {ambient_c:g} degC is outside -40 to 125 degC')
    rng = np.random.default_rng([int(seed), 0xACA])
    unit = HardwareUnit(
        label=f'seed {int(seed)}',
        ambient_c=float(ambient_c),
        thermal=ThermalTruth(enabled=True),
        mount=MountTruth(temperature_dependent=True),
    )
    for path, tol in POPULATION.items():
        if path in _PER_COIL:
            value: object = (tol.draw(rng), tol.draw(rng))
        else:
            value = tol.draw(rng)
        unit = _set(unit, path, value)
    return unit
