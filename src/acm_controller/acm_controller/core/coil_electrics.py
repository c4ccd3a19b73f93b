"""The coil electrics of a planned current, step by step (no ROS).

A coil is ``R`` in series with the gap-dependent inductance ``L(g) = Lambda / g``
(:func:`acm_model.actuator.coil_inductance`); with the flux linkage
``lambda = L(g) I`` its voltage is::

    v = R I + d(L(g) I)/dt = R I + L(g) dI/dt + I dL/dg dg/dt

Over one command sample step the flux ODE ``dlambda/dt = v - R lambda / L(g)``
is solved exactly for a held voltage (:func:`coil_step_coefficients`), which
gives the voltage a planned current needs (:func:`coil_step_voltage`) and the
fastest current a voltage limit allows (:func:`plan_voltage_limited`).
"""

from __future__ import annotations

import numpy as np

from acm_controller.core.errors import InputError
from acm_model.actuator import coil_inductance
from acm_model.params import ActuatorParams

__all__ = ['coil_step_coefficients', 'coil_step_voltage', 'plan_voltage_limited']


def coil_step_coefficients(
    actuator: ActuatorParams, gap_m: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """``e = exp(-a dt)`` and ``k = (1 - e) / a`` per step, ``a = R / L(g_mid)``."""
    mid = 0.5 * (gap_m[:-1] + gap_m[1:])
    a = actuator.coil_resistance_ohm / coil_inductance(actuator, mid)
    e = np.exp(-a * dt_s)
    return e, -np.expm1(-a * dt_s) / a


def coil_step_voltage(
    actuator: ActuatorParams,
    current_a: np.ndarray,
    gap_m: np.ndarray,
    *,
    sample_rate_hz: float,
) -> np.ndarray:
    """Voltage that takes a coil exactly from each current sample to the next [V].

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 (R, L_0, g_0).
    current_a : array_like, shape (n + 1,)
        Current samples [A].
    gap_m : array_like, shape (n + 1,)
        Air gap at the same instants [m].
    sample_rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    numpy.ndarray, shape (n,)
        Voltage held over each step [V].

    Notes
    -----
    ``v = R I + L(g) dI/dt + I dL/dg dg/dt`` is ``dlambda/dt = v - (R / L(g)) lambda``
    with ``lambda = L(g) I``; with ``L`` at the step's mid-gap this is solved
    exactly over the step: ``lambda_{k+1} = lambda_k e^{-a h} + v (1 - e^{-a h}) / a``.
    """
    i = np.asarray(current_a, dtype=float)
    g = np.asarray(gap_m, dtype=float)
    if i.shape != g.shape or i.ndim != 1 or i.size < 2:
        raise InputError(f'current and gap need the same shape (n + 1,), got {i.shape}, {g.shape}')
    lam = coil_inductance(actuator, g) * i
    e, k = coil_step_coefficients(actuator, g, 1.0 / sample_rate_hz)
    return (lam[1:] - lam[:-1] * e) / k


def plan_voltage_limited(
    actuator: ActuatorParams,
    current_a: np.ndarray,
    gap_m: np.ndarray,
    *,
    sample_rate_hz: float,
    voltage_limit_v: float,
    initial_current_a: float | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Fastest tracking of a current command within a voltage limit (clipped dead-beat).

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3.
    current_a : array_like, shape (n + 1,)
        Current command [A]; clamped to ``[0, I_max]``.
    gap_m : array_like, shape (n + 1,)
        Air gap [m].
    sample_rate_hz : float
        Sample rate [Hz].
    voltage_limit_v : float
        Largest voltage magnitude [V].
    initial_current_a : float, optional
        Current at the first sample; default the command's first sample.

    Returns
    -------
    current : numpy.ndarray, shape (n + 1,)
        Planned current, reachable within the limit [A].
    voltage : numpy.ndarray, shape (n,)
        Voltage per step that produces it [V], ``|v| <= voltage_limit_v``.
    limited_steps : int
        Steps where the limit was active.
    """
    g = np.asarray(gap_m, dtype=float)
    cmd = np.clip(np.asarray(current_a, dtype=float), 0.0, actuator.max_current_a)
    ind = coil_inductance(actuator, g)
    e, k = coil_step_coefficients(actuator, g, 1.0 / sample_rate_hz)
    vmax = float(voltage_limit_v)
    i0 = float(cmd[0]) if initial_current_a is None else float(initial_current_a)
    lam0 = float(ind[0]) * min(max(i0, 0.0), actuator.max_current_a)
    lam_cmd = ind * cmd
    # Where the limit never acts the plan is dead-beat: every step lands on the
    # command, lambda_{n+1} = L I_cmd. Compute that at once and run the clipped
    # recursion only from the first step that needs more than the limit.
    lam_db = np.concatenate(([lam0], lam_cmd[1:]))
    v_db = (lam_cmd[1:] - lam_db[:-1] * e) / k
    over = np.flatnonzero(np.abs(v_db) > vmax)
    start = int(over[0]) if over.size else len(e)
    out_lam = lam_db[: start + 1].tolist()
    out_v = v_db[:start].tolist()
    if start == len(e):
        return lam_db / ind, v_db, 0
    target = lam_cmd.tolist()
    el, kl = e.tolist(), k.tolist()
    lam = out_lam[-1]
    limited = 0
    for n in range(start, len(el)):
        v = (target[n + 1] - lam * el[n]) / kl[n]
        if v > vmax:
            v = vmax
            limited += 1
        elif v < -vmax:
            v = -vmax
            limited += 1
        lam = lam * el[n] + v * kl[n]
        lam = max(lam, 0.0)
        out_lam.append(lam)
        out_v.append(v)
    return np.asarray(out_lam) / ind, np.asarray(out_v), limited
