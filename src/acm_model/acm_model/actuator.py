"""Two-coil Maxwell-force actuator (paper Section 4) and the coil electrics (Section 5).

Coil 1 pulls the runner towards +x (its gap is ``g_0 - x_r``), coil 2 towards
-x (gap ``g_0 + x_r``); ``x_r`` is the runner displacement relative to the
base (:data:`acm_model.mount.OUTPUTS` ``x_r``).

Force law (Eq. 13)::

    f_c = k_m I_1^2 / (g_0 - x_r)^2 - k_m I_2^2 / (g_0 + x_r)^2,   k_m = mu_0 N^2 A_p / 4

Coil electrics: flux linkage ``lambda = L(g) I`` with the 1/gap law of an
air-gap magnet, scaled to the measured inductance at the nominal gap::

    L(g) = L_0 g_0 / g,        v = R I + d(L(g) I)/dt = R I + L(g) dI/dt + I dL/dg dg/dt

Finding on Eq. 26: with ``|I_c / V_c| = 1 / (omega_c L)`` its right-hand side
``(1/2) mu_0 N^2 A_p omega_c |I_c/V_c|`` is the air gap ``g`` itself, so the
printed ``x_c = g_0 +- g`` should read ``x_r = +-(g_0 - g)`` (+ for coil 1,
- for coil 2): a runner centred in its gaps must give x_r = 0. The ideal-gap
constant ``mu_0 N^2 A_p / 2`` gives 18 mH at g_0 where Table 3 measured
10 mH, so the in-situ estimate uses the measured constant ``L_0 g_0``
(:func:`gap_from_inductance`), which a calibration can refine.
"""

from __future__ import annotations

import math

import numpy as np

from acm_model.errors import ParameterError
from acm_model.mount import runner_compliance
from acm_model.params import ActuatorParams, MountParams

__all__ = [
    'coil_gaps',
    'coil_inductance',
    'coil_inductance_gap_derivative',
    'gap_from_inductance',
    'ideal_gap_inductance',
    'magnetic_stiffness',
    'magnetic_stiffness_bound',
    'maxwell_force',
    'maxwell_force_scalar',
    'runner_displacement_from_carrier',
    'runner_displacement_harmonic',
    'runner_stiffness_eq14',
]


def coil_gaps(params: ActuatorParams, x_r_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Air gaps of coil 1 and coil 2 for a relative runner displacement [m].

    The gaps are limited below by the end stops (``min_gap_m``).
    """
    x = np.asarray(x_r_m, dtype=float)
    g1 = np.maximum(params.nominal_gap_m - x, params.min_gap_m)
    g2 = np.maximum(params.nominal_gap_m + x, params.min_gap_m)
    return g1, g2


def maxwell_force(
    params: ActuatorParams,
    i1_a: np.ndarray | float,
    i2_a: np.ndarray | float,
    x_r_m: np.ndarray | float,
) -> np.ndarray:
    """Actuator force on the runner, Eq. 13 [N].

    Parameters
    ----------
    params : ActuatorParams
        Table 3 parameters.
    i1_a, i2_a : array_like
        Coil currents [A]. The force depends on I^2, so the sign of a current
        does not matter.
    x_r_m : array_like
        Runner displacement relative to the base [m].

    Returns
    -------
    numpy.ndarray
        Force on the runner, positive towards +x (coil 1) [N].
    """
    g1, g2 = coil_gaps(params, x_r_m)
    km = params.force_constant_n_m2_per_a2
    i1 = np.asarray(i1_a, dtype=float)
    i2 = np.asarray(i2_a, dtype=float)
    return km * i1**2 / g1**2 - km * i2**2 / g2**2


def maxwell_force_scalar(
    force_constant: float, nominal_gap: float, min_gap: float, i1: float, i2: float, x_r: float
) -> float:
    """Eq. 13 for scalars in plain arithmetic, so simulator kernels can compile it (numba).

    Same law and end-stop gap limit as :func:`maxwell_force`, with the constants
    passed in: ``force_constant`` k_m [N m^2/A^2], gaps [m], currents [A].
    """
    g1 = nominal_gap - x_r
    g1 = min_gap if g1 < min_gap else g1
    g2 = nominal_gap + x_r
    g2 = min_gap if g2 < min_gap else g2
    return force_constant * (i1 * i1 / (g1 * g1) - i2 * i2 / (g2 * g2))


def magnetic_stiffness(
    params: ActuatorParams,
    i1_a: np.ndarray | float,
    i2_a: np.ndarray | float,
    x_r_m: np.ndarray | float,
) -> np.ndarray:
    """``d f_c / d x_r`` at fixed currents [N/m]; positive, i.e. a negative spring.

    Notes
    -----
    ``2 k_m I_1^2 / g_1^3 + 2 k_m I_2^2 / g_2^3``. It must stay below the
    runner's restoring stiffness ``K_c + A_c^2 / C_b`` or the runner snaps to
    a pole face: this bounds the bias current of the bias mode.
    """
    g1, g2 = coil_gaps(params, x_r_m)
    km = params.force_constant_n_m2_per_a2
    i1 = np.asarray(i1_a, dtype=float)
    i2 = np.asarray(i2_a, dtype=float)
    return 2.0 * km * i1**2 / g1**3 + 2.0 * km * i2**2 / g2**3


def magnetic_stiffness_bound(
    params: ActuatorParams,
    i1_a: np.ndarray | float,
    i2_a: np.ndarray | float,
    x_r_m: np.ndarray | float,
    deviation_m: float,
) -> np.ndarray:
    """Largest :func:`magnetic_stiffness` for the runner anywhere in ``x_r +- deviation_m`` [N/m].

    Each coil's term ``2 k_m I^2 / g^3`` is convex in ``x_r``, so the largest
    value over the interval is at one of its ends. The controller uses it to
    keep the negative stiffness below its limit for a runner that is not
    exactly where the plan puts it (motion it does not predict: the roll
    mode, cycle-to-cycle variation).
    """
    d = float(deviation_m)
    if not math.isfinite(d) or d < 0.0:
        raise ParameterError(f'runner deviation must be finite and >= 0 m, got {deviation_m!r}')
    x = np.asarray(x_r_m, dtype=float)
    if d == 0.0:
        return magnetic_stiffness(params, i1_a, i2_a, x)
    return np.maximum(magnetic_stiffness(params, i1_a, i2_a, x + d),
                      magnetic_stiffness(params, i1_a, i2_a, x - d))


def coil_inductance(params: ActuatorParams, gap_m: np.ndarray | float) -> np.ndarray:
    """Coil inductance at air gap ``gap_m``: ``L(g) = L_0 g_0 / g`` [H]."""
    g = np.asarray(gap_m, dtype=float)
    return params.coil_inductance_h * params.nominal_gap_m / g


def coil_inductance_gap_derivative(
    params: ActuatorParams, gap_m: np.ndarray | float
) -> np.ndarray:
    """``dL/dg = -L_0 g_0 / g^2`` [H/m]."""
    g = np.asarray(gap_m, dtype=float)
    return -params.coil_inductance_h * params.nominal_gap_m / g**2


def ideal_gap_inductance(params: ActuatorParams, gap_m: np.ndarray | float) -> np.ndarray:
    """Inductance of the ideal air-gap magnet behind Eq. 13, ``mu_0 N^2 A_p / (2 g)`` [H]."""
    g = np.asarray(gap_m, dtype=float)
    return params.permeability_h_per_m * params.coil_turns**2 * params.pole_area_m2 / (2.0 * g)


def gap_from_inductance(
    params: ActuatorParams, inductance_h: np.ndarray | float, *, constant_h_m: float | None = None
) -> np.ndarray:
    """Air gap from a measured inductance, the inverse of :func:`coil_inductance` [m].

    Parameters
    ----------
    params : ActuatorParams
        Table 3 parameters.
    inductance_h : array_like
        Measured inductance [H], > 0.
    constant_h_m : float, optional
        The product ``L g`` [H m]; by default ``L_0 g_0`` of the parameters. An
        in-situ calibration (runner centred, no current) may supply its own.
    """
    ind = np.asarray(inductance_h, dtype=float)
    if np.any(~np.isfinite(ind)) or np.any(ind <= 0.0):
        raise ParameterError('inductance must be finite and > 0 H')
    k = params.coil_inductance_h * params.nominal_gap_m if constant_h_m is None else constant_h_m
    return k / ind


def runner_displacement_from_carrier(
    params: ActuatorParams,
    *,
    carrier_omega_rad_s: float,
    current_amplitude_a: np.ndarray | float,
    voltage_amplitude_v: np.ndarray | float,
    coil: int,
    constant_h_m: float | None = None,
) -> np.ndarray:
    """Runner displacement from a coil's carrier response, corrected Eq. 26 [m].

    Parameters
    ----------
    params : ActuatorParams
        Table 3 parameters.
    carrier_omega_rad_s : float
        Carrier angular frequency omega_c [rad/s].
    current_amplitude_a, voltage_amplitude_v : array_like
        Carrier current and the inductive part of the carrier voltage
        (resistive drop removed) [A], [V].
    coil : int
        1 or 2.
    constant_h_m : float, optional
        See :func:`gap_from_inductance`.

    Notes
    -----
    ``L = |V_c| / (omega_c |I_c|)``, ``g = L_0 g_0 / L`` and ``x_r = g_0 - g``
    for coil 1, ``x_r = g - g_0`` for coil 2 (see the module docstring on the
    printed Eq. 26).
    """
    if coil not in (1, 2):
        raise ParameterError(f'coil must be 1 or 2, got {coil!r}')
    i = np.asarray(current_amplitude_a, dtype=float)
    v = np.asarray(voltage_amplitude_v, dtype=float)
    inductance = v / (carrier_omega_rad_s * i)
    gap = gap_from_inductance(params, inductance, constant_h_m=constant_h_m)
    return params.nominal_gap_m - gap if coil == 1 else gap - params.nominal_gap_m


def runner_stiffness_eq14(mount: MountParams) -> float:
    """Runner restoring stiffness of Eq. 14, ``K_c + A_c^2 / C_b`` [N/m] (track blocked)."""
    return (
        mount.actuator_stiffness_n_per_m
        + mount.decoupler_area_m2**2 / mount.volumetric_compliance_m5_per_n
    )


def runner_displacement_harmonic(
    mount: MountParams, force_amplitude_n: float, freq_hz: float
) -> complex:
    """Complex amplitude of ``x_r`` for a harmonic actuator force (engine and base fixed) [m].

    Uses the full mount dynamics of :func:`acm_model.mount.runner_compliance`,
    damping included; Eq. 15 is its undamped, track-blocked limit. For
    ``f_c = F sin(Omega t + phi)`` the runner moves as
    ``Im(X e^{j(Omega t + phi)})`` with ``X`` the returned value.
    """
    return complex(force_amplitude_n * runner_compliance(mount, freq_hz)[0])
