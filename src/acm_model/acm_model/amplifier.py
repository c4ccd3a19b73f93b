"""The coil amplifier's current loop: one gain law for the simulator and the drive studies.

An H-bridge on the supply ``V_s`` drives each coil; in a current window it
closes a PI loop on the measured current and adds the command's voltage
feed-forward::

    v = clip(v_ff + K_p (i_cmd - i) + K_i integral(i_cmd - i) dt, -V_s, V_s)
    K_p = 2 pi f_bw L(g_0)      [V/A]      (loop crossover f_bw at the nominal gap)
    K_i = 2 pi f_i K_p          [V/(A s)]  (integral corner f_i; 0: proportional only)

The integral stops while the output is clipped (anti-windup). The
simulator's 200 kHz kernel (:mod:`acm_plant_sim.core.mount_plant`) and the
drive studies (:mod:`acm_tools.drive_study`) both take their gains from
:func:`current_loop_gains`.

Examples
--------
>>> from acm_model.params import load_actuator_params
>>> kp, ki = current_loop_gains(load_actuator_params(), bandwidth_hz=1500.0, integral_hz=150.0)
>>> round(kp, 1), round(ki)
(169.3, 159546)
"""

from __future__ import annotations

import math

from acm_model.params import ActuatorParams

__all__ = ['current_loop_gains', 'pi_current_step']


def current_loop_gains(
    actuator: ActuatorParams, *, bandwidth_hz: float, integral_hz: float
) -> tuple[float, float]:
    """PI gains ``(K_p [V/A], K_i [V/(A s)])`` of the current loop.

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 (its inductance at the nominal gap sets the crossover).
    bandwidth_hz : float
        Loop crossover ``f_bw`` at the nominal gap [Hz].
    integral_hz : float
        Corner of the integral part ``f_i`` [Hz]; 0 gives a proportional loop.
    """
    kp = 2.0 * math.pi * bandwidth_hz * actuator.coil_inductance_h
    return kp, 2.0 * math.pi * integral_hz * kp


def pi_current_step(
    i_cmd_a: float,
    i_a: float,
    v_ff_v: float,
    integral_v: float,
    *,
    kp: float,
    ki: float,
    supply_v: float,
    dt_s: float,
) -> tuple[float, float]:
    """One step of the loop: the output voltage [V] and the new integral term [V].

    Parameters
    ----------
    i_cmd_a, i_a : float
        Commanded and measured current [A].
    v_ff_v : float
        Voltage feed-forward of the command [V].
    integral_v : float
        Integral term before the step [V].
    kp, ki : float
        Gains from :func:`current_loop_gains`.
    supply_v : float
        Supply ``V_s`` [V]; the output is clipped to ``+-V_s``.
    dt_s : float
        Step [s].

    Examples
    --------
    >>> pi_current_step(1.0, 0.5, 2.0, 0.0, kp=10.0, ki=100.0, supply_v=13.5, dt_s=1e-3)
    (7.0, 0.05)
    >>> pi_current_step(3.0, 0.0, 0.0, 0.0, kp=10.0, ki=100.0, supply_v=13.5, dt_s=1e-3)
    (13.5, 0.0)
    """
    e = i_cmd_a - i_a
    v = v_ff_v + kp * e + integral_v
    if -supply_v <= v <= supply_v:
        return v, integral_v + ki * e * dt_s
    return (supply_v if v > 0.0 else -supply_v), integral_v
