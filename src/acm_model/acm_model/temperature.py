"""How the mount's rubber, fluid and copper change with temperature: the nominal curves.

These are datasheet-class curves (what a mount supplier states for a rubber compound and
a glycol-water fill), shared by the simulated truth, which draws each unit's own curve
around them, and by a controller that is told the mount's temperature (an ECU knows the
coolant and ambient temperature). Each is a factor on the 23 degC value of Tables 2 and 3.

* **Rubber** (natural-rubber blend of an engine mount): dynamic stiffness rises in the cold
  and falls a little when hot, ``k(T) = 1 + a (T_ref - T) + b (T_ref - T)^2`` with the
  stiffness 1.35 times the room value at -20 degC and 0.88 times at +80 degC; the loss
  factor (damping) rises more in the cold (1.6 at -20 degC, 0.85 at +80 degC).
* **Fluid** (ethylene glycol and water): kinematic viscosity about
  ``exp(-0.03 (T - T_ref))``; the inertia track's resistance ``R_t`` has a laminar part
  that follows the viscosity and an inertial part that does not, taken as
  ``R_t(T) = R_t (mu(T) / mu(T_ref))^0.5``.
* **Copper**: ``R(T) = R_20 (1 + 0.00393 (T - 20))`` (annealed copper, IEC 60028).
"""

from __future__ import annotations

import math

from acm_model.params import MountParams

__all__ = [
    'COPPER_TEMPERATURE_COEFFICIENT_PER_K',
    'REFERENCE_TEMPERATURE_C',
    'copper_resistance_factor',
    'fluid_damping_factor',
    'mount_at_temperature',
    'rubber_damping_factor',
    'rubber_stiffness_factor',
]

REFERENCE_TEMPERATURE_C = 23.0
"""Temperature of the Table 2 values [degC]."""

COPPER_TEMPERATURE_COEFFICIENT_PER_K = 0.00393
"""Resistance rise of annealed copper per kelvin, referred to 20 degC [1/K]."""

# k(T) = 1 + a d + b d^2, d = T_ref - T: 1.35 at -20 degC, 0.88 at +80 degC.
_K_LIN, _K_QUAD = 0.005553, 6.032e-5
# Loss factor: 1.6 at -20 degC, 0.85 at +80 degC, same form.
_C_LIN, _C_QUAD = 0.009085, 1.1322e-4
_VISCOSITY_PER_K = 0.03


def rubber_stiffness_factor(temperature_c: float, *, spread: float = 1.0) -> float:
    """Rubber stiffness at ``temperature_c`` relative to 23 degC [1].

    ``spread`` scales the curve's departure from 1 (a unit's compound: 1 is nominal).
    """
    d = REFERENCE_TEMPERATURE_C - float(temperature_c)
    return max(1.0 + spread * (_K_LIN * d + _K_QUAD * d * d), 0.2)


def rubber_damping_factor(temperature_c: float, *, spread: float = 1.0) -> float:
    """Rubber damping (loss factor times stiffness) at ``temperature_c`` over 23 degC's [1]."""
    d = REFERENCE_TEMPERATURE_C - float(temperature_c)
    return max(1.0 + spread * (_C_LIN * d + _C_QUAD * d * d), 0.2)


def fluid_damping_factor(temperature_c: float) -> float:
    """Inertia-track resistance R_t at ``temperature_c`` relative to 23 degC [1]."""
    return math.exp(-0.5 * _VISCOSITY_PER_K * (float(temperature_c) - REFERENCE_TEMPERATURE_C))


def copper_resistance_factor(temperature_c: float) -> float:
    """Copper resistance at ``temperature_c`` relative to 20 degC [1]."""
    return 1.0 + COPPER_TEMPERATURE_COEFFICIENT_PER_K * (float(temperature_c) - 20.0)


def mount_at_temperature(
    mount: MountParams,
    temperature_c: float,
    *,
    stiffness_spread: float = 1.0,
    damping_spread: float = 1.0,
) -> MountParams:
    """The mount ``mount`` (its 23 degC values) at ``temperature_c`` [degC].

    Rubber parts (K_r, K_c, and the chamber wall, whose compliance C_b is the inverse of a
    stiffness) follow :func:`rubber_stiffness_factor`, the runner's rubber damping R_c
    :func:`rubber_damping_factor`, the track's R_t :func:`fluid_damping_factor`.

    >>> from acm_model.params import load_mount_params
    >>> m = load_mount_params()
    >>> mount_at_temperature(m, 23.0) == m
    True
    >>> round(mount_at_temperature(m, -20.0).main_stiffness_n_per_m / m.main_stiffness_n_per_m, 2)
    1.35
    """
    nominal = stiffness_spread == 1.0 and damping_spread == 1.0
    if nominal and float(temperature_c) == REFERENCE_TEMPERATURE_C:
        return mount
    k = rubber_stiffness_factor(temperature_c, spread=stiffness_spread)
    c = rubber_damping_factor(temperature_c, spread=damping_spread)
    return mount.scaled(
        main_stiffness_n_per_m=k,
        actuator_stiffness_n_per_m=k,
        volumetric_compliance_m5_per_n=1.0 / k,
        actuator_damping_n_s_per_m=c,
        track_damping_n_s_per_m=fluid_damping_factor(temperature_c),
    )
