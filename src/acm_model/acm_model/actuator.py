"""Two-coil Maxwell-force actuator (paper Section 4) and the coil electrics (Section 5).

Coil 1 pulls the runner towards +x (its gap is ``g_0 - x_r``), coil 2 towards
-x (gap ``g_0 + x_r``); ``x_r`` is the runner displacement relative to the
base (:data:`acm_model.mount.OUTPUTS` ``x_r``).

Force law (Eq. 13)::

    f_c = k_m I_1^2 / (g_0 - x_r)^2 - k_m I_2^2 / (g_0 + x_r)^2,   k_m = mu_0 N^2 A_p / 4

Coil electrics, energy-consistent: one constant ``Lambda = mu_0 N^2 A_p / 2``
(:attr:`~acm_model.params.ActuatorParams.flux_constant_h_m`, 2.69e-5 H m for
Table 3) gives the flux linkage, the inductance, the stored energy and the
force of each coil::

    lambda = Lambda i / g,        L(g) = Lambda / g   (17.96 mH at g_0)
    W = lambda^2 g / (2 Lambda) = L(g) i^2 / 2,       v = R i + d lambda / dt
    f = -dW/dg at constant lambda = lambda^2 / (2 Lambda) = (Lambda / 2) i^2 / g^2

so the co-energy force *is* Eq. 13 (``k_m = Lambda / 2``), and every joule the
amplifier puts in is copper loss, mechanical work on the runner or stored
field energy (tested). Table 3's measured 10 mH is not this inductance: an
ideal-gap magnet with the table's N, A_p and g_0 has 17.96 mH, and leakage
would only add to it, so the smaller figure must be a small-signal value at
the measuring frequency (eddy currents in solid iron). Eq. 13's force (the
paper's model, whose current shaping it validates in Figs. 10-11) and Eq. 26
(which uses ``mu_0 N^2 A_p / 2`` itself) agree on Lambda, so the model keeps
Lambda and not the 10 mH (docs/coil_model.md).

Two drives follow from the same law. Under **current drive** the force
``k_m i^2 / g^2`` has a negative stiffness ``2 f / g`` (:func:`magnetic_stiffness`).
Under **flux drive** (the amplifier holds lambda) the force
``lambda^2 / (2 Lambda)`` does not depend on the gap at all: no negative
stiffness, the runner keeps its passive dynamics at any force
(:func:`flux_force`, :func:`flux_for_force`).

Finding on Eq. 26: with ``|I_c / V_c| = 1 / (omega_c L)`` its right-hand side
``(1/2) mu_0 N^2 A_p omega_c |I_c/V_c|`` is the air gap ``g`` itself, so the
printed ``x_c = g_0 +- g`` should read ``x_r = +-(g_0 - g)`` (+ for coil 1,
- for coil 2): a runner centred in its gaps must give x_r = 0.
"""

from __future__ import annotations

import math

import numpy as np

from acm_model.errors import ParameterError
from acm_model.mount import runner_compliance
from acm_model.params import ActuatorParams, MountParams

__all__ = [
    'coil_current_from_flux',
    'coil_flux_linkage',
    'coil_gaps',
    'coil_inductance',
    'coil_inductance_gap_derivative',
    'flux_for_force',
    'flux_force',
    'gap_from_inductance',
    'ideal_gap_inductance',
    'magnetic_energy',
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
    return np.maximum(
        magnetic_stiffness(params, i1_a, i2_a, x + d),
        magnetic_stiffness(params, i1_a, i2_a, x - d),
    )


def coil_inductance(params: ActuatorParams, gap_m: np.ndarray | float) -> np.ndarray:
    """Coil inductance at air gap ``gap_m``: ``L(g) = Lambda / g`` [H]."""
    g = np.asarray(gap_m, dtype=float)
    return params.flux_constant_h_m / g


def coil_flux_linkage(
    params: ActuatorParams, current_a: np.ndarray | float, gap_m: np.ndarray | float
) -> np.ndarray:
    """Flux linkage of a coil, ``lambda = Lambda i / g`` [Wb]."""
    return (
        params.flux_constant_h_m
        * np.asarray(current_a, dtype=float)
        / np.asarray(gap_m, dtype=float)
    )


def coil_current_from_flux(
    params: ActuatorParams, flux_wb: np.ndarray | float, gap_m: np.ndarray | float
) -> np.ndarray:
    """Current carrying flux linkage ``flux_wb`` at gap ``gap_m``, ``lambda g / Lambda`` [A]."""
    return (
        np.asarray(flux_wb, dtype=float)
        * np.asarray(gap_m, dtype=float)
        / params.flux_constant_h_m
    )


def magnetic_energy(
    params: ActuatorParams, current_a: np.ndarray | float, gap_m: np.ndarray | float
) -> np.ndarray:
    """Field energy stored in one coil's gap, ``L(g) i^2 / 2 = lambda^2 g / (2 Lambda)`` [J]."""
    i = np.asarray(current_a, dtype=float)
    return 0.5 * coil_inductance(params, gap_m) * i * i


def flux_force(
    params: ActuatorParams, flux_1_wb: np.ndarray | float, flux_2_wb: np.ndarray | float
) -> np.ndarray:
    """Actuator force of the two coils' flux linkages, ``(l_1^2 - l_2^2) / (2 Lambda)`` [N].

    The same force as :func:`maxwell_force` (Eq. 13) for the currents that
    carry these fluxes, written in the variable a flux amplifier holds: it
    does not depend on the runner position.
    """
    l1 = np.asarray(flux_1_wb, dtype=float)
    l2 = np.asarray(flux_2_wb, dtype=float)
    return (l1 * l1 - l2 * l2) / (2.0 * params.flux_constant_h_m)


def flux_for_force(
    params: ActuatorParams,
    force_n: np.ndarray | float,
    *,
    hand_over_n: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray]:
    """Both coils' flux linkages for a force, handed over smoothly at its zero crossings [Wb].

    Parameters
    ----------
    params : ActuatorParams
        Table 3 parameters.
    force_n : array_like
        Actuator force on the runner, positive towards coil 1 [N].
    hand_over_n : array_like
        Hand-over force ``b`` [N], >= 0, scalar or one per force sample: each coil keeps a flux of
        ``sqrt(Lambda b)`` while the other one takes over. 0 gives the paper's
        unipolar split (coil 1 for f > 0, coil 2 for f < 0).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``lambda_1, lambda_2 >= 0`` with ``lambda_1 lambda_2 = Lambda b`` and
        :func:`flux_force` = ``force_n`` exactly.

    Notes
    -----
    ``lambda_1^2 - lambda_2^2 = 2 Lambda f`` and ``lambda_1 lambda_2 = Lambda b``
    give ``lambda_{1,2}^2 = Lambda (sqrt(f^2 + b^2) +- f)``: smooth in time
    wherever f is, so ``d lambda / dt`` stays finite through the zero
    crossings, where the unipolar ``sqrt(|f|)`` needs an unbounded voltage.
    """
    b = np.asarray(hand_over_n, dtype=float)
    if not np.all(np.isfinite(b)) or np.any(b < 0.0):
        raise ParameterError(f'hand-over force must be finite and >= 0 N, got {hand_over_n!r}')
    f = np.asarray(force_n, dtype=float)
    lam = params.flux_constant_h_m
    root = np.hypot(f, b)
    return np.sqrt(lam * np.maximum(root + f, 0.0)), np.sqrt(lam * np.maximum(root - f, 0.0))


def coil_inductance_gap_derivative(
    params: ActuatorParams, gap_m: np.ndarray | float
) -> np.ndarray:
    """``dL/dg = -Lambda / g^2`` [H/m]."""
    g = np.asarray(gap_m, dtype=float)
    return -params.flux_constant_h_m / g**2


def ideal_gap_inductance(params: ActuatorParams, gap_m: np.ndarray | float) -> np.ndarray:
    """Inductance of the ideal air-gap magnet behind Eq. 13, ``mu_0 N^2 A_p / (2 g)`` [H].

    The coil model's own (:func:`coil_inductance`), computed from the
    constants directly.
    """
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
        The product ``L g`` [H m]; by default Lambda of the parameters. An
        in-situ calibration (runner centred, no current) may supply its own.
    """
    ind = np.asarray(inductance_h, dtype=float)
    if np.any(~np.isfinite(ind)) or np.any(ind <= 0.0):
        raise ParameterError('inductance must be finite and > 0 H')
    k = params.flux_constant_h_m if constant_h_m is None else constant_h_m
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
    ``L = |V_c| / (omega_c |I_c|)``, ``g = Lambda / L`` and ``x_r = g_0 - g``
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
