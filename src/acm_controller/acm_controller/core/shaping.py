"""Coil current shaping: from an actuator force request to two coil currents (paper Section 4).

Eq. 13 gives the force of the two facing coils, with coil 1 pulling the
runner to +x across the gap ``g_1 = g_0 - x_r`` and coil 2 to -x across
``g_2 = g_0 + x_r``::

    f_c = k_m I_1^2 / g_1^2 - k_m I_2^2 / g_2^2,     k_m = mu_0 N^2 A_p / 4

Modes
-----
``shaped``
    Eqs. 17-18 generalised to any force waveform ``f_c(t)``::

        I_1 = g_1(t) sqrt(max(f_c, 0) / k_m),   I_2 = g_2(t) sqrt(max(-f_c, 0) / k_m)

    with the gaps from the predicted runner motion x_r(t) of
    :mod:`acm_controller.core.force` (runner damping and inertia track
    included, not only Eq. 15). The printed half-period windows of Eqs. 17-18
    read ``0 <= t + 2 n pi <= pi``; they mean the phase ``Omega t + phi``: coil 1
    carries the positive half-waves of the force, coil 2 the negative ones.
    Two smooth splits keep the force exactly ``f_c`` but let both coils carry
    current, so that a supply can drive them (:mod:`acm_controller.core.drive`
    chooses between them and their parameter ``b`` [N]):

    * ``split='smooth'``: ``I_1^2 / g_1^2 = (sqrt(f^2 + b^2) + f) / (2 k_m)``,
      ``I_2^2 / g_2^2 = (sqrt(f^2 + b^2) - f) / (2 k_m)`` (``b = 0``: Eqs. 17-18);
    * ``split='flux'``: a bias flux, ``I_1 / g_1 = (4 b + f) / (4 sqrt(k_m b))``,
      ``I_2 / g_2 = (4 b - f) / (4 sqrt(k_m b))``, with b raised to ``|f| / 4``
      where it is smaller: the flux of each coil is sinusoidal for a
      sinusoidal force, which needs the least voltage at high frequency.
``naive``
    What an engineer who ignores Eq. 13 would do: the current follows the
    force, ``I_1 = c max(f_c, 0)``, ``I_2 = c max(-f_c, 0)``. For a sine of
    amplitude A the force at the nominal gap is then
    ``(k_m c^2 A^2 / g_0^2) sin|sin|``, whose fundamental is ``8 / (3 pi)`` of
    its peak; ``c`` is chosen so that this fundamental equals A, which makes
    the comparison with ``shaped`` fair (same fundamental at the nominal gap,
    the distortion is what differs: 20 % third harmonic and more).
``bias``
    Bias plus differential current, ``I_1 = I_b + i_d``, ``I_2 = I_b - i_d``,
    linear at the nominal gap: ``f = 4 k_m I_b i_d / g_0^2``. The bias adds a
    magnetic negative stiffness ``4 k_m I_b^2 / g_0^3``
    (:func:`acm_model.actuator.magnetic_stiffness`), so ``I_b`` is limited to
    keep it a fraction (default 1/4) of the runner stiffness
    ``K_c + A_c^2 / C_b`` (:func:`acm_model.actuator.runner_stiffness_eq14`).

Limits
------
Every current is clamped to ``[0, I_max]``. When a request needs more than
I_max at the predicted gaps, or would make the magnetic negative stiffness
(:func:`acm_model.actuator.magnetic_stiffness`, ``2 f_1 / g_1 + 2 f_2 / g_2``
for the coil forces f_i) exceed ``stiffness_fraction`` of the runner
stiffness ``K_c + A_c^2 / C_b`` at any instant (beyond that the open-loop
runner is parametrically unstable and snaps to a pole face: in the time-domain
mount simulation the ``shaped`` mode is stable at 0.77 and unstable at 1.3 of
it), the force amplitude is scaled down by one factor for the whole waveform,
keeping its shape and phase, and the result is flagged ``saturated``.

The stiffness limit can hold with a margin: with ``runner_deviation_m`` it
holds for the runner anywhere within that distance of its prediction
(:func:`acm_model.actuator.magnetic_stiffness_bound`). The current shaping
compensates the gap the prediction gives, so motion the prediction contains
meets no negative stiffness; motion it misses (roll, cycle-to-cycle
variation) does, amplified by ``1 / (1 - k_mag / K)``, and near the limit
that is what pulls the runner onto a pole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core.errors import InputError
from acm_model.actuator import (
    coil_gaps,
    magnetic_stiffness,
    magnetic_stiffness_bound,
    runner_stiffness_eq14,
)
from acm_model.params import ActuatorParams, MountParams

__all__ = [
    'MODES',
    'NAIVE_FUNDAMENTAL_FACTOR',
    'SPLITS',
    'ShapedCurrents',
    'effective_bias_current',
    'force_scale_limit',
    'max_bias_current',
    'naive_current_amplitude',
    'shape_currents',
    'split_currents',
]

MODES = ('shaped', 'naive', 'bias')
"""Current shaping modes."""

NAIVE_FUNDAMENTAL_FACTOR = 8.0 / (3.0 * math.pi)
"""Fundamental of ``sin|sin|`` relative to its peak [1] (the naive mode's force shape)."""

_TOL = 1e-9


@dataclass(frozen=True)
class ShapedCurrents:
    """Coil currents for a force request, with what the limits did.

    Attributes
    ----------
    mode : str
        One of :data:`MODES`.
    current_1_a, current_2_a : numpy.ndarray
        Coil currents, clamped to ``[0, I_max]`` [A].
    force_scale : float
        Factor (<= 1) the force request was scaled by to fit the limits [1].
    saturated : bool
        True when the request was scaled down or any sample was clamped.
    clipped_samples : int
        Samples where a current had to be clamped to ``[0, I_max]``.
    bias_current_a : float
        Bias current used in ``bias`` mode (after its stiffness limit) [A], else 0.
    smoothing_n : float
        Parameter b of the ``shaped`` split [N] (0: Eqs. 17-18 exactly).
    split : str
        ``'smooth'`` or ``'flux'`` (``shaped`` mode), see the module docstring.
    """

    mode: str
    current_1_a: np.ndarray
    current_2_a: np.ndarray
    force_scale: float
    saturated: bool
    clipped_samples: int
    bias_current_a: float
    smoothing_n: float
    split: str = 'smooth'


SPLITS = ('smooth', 'flux')
"""Ways of sharing a ``shaped`` force between the two coils."""


def max_bias_current(
    actuator: ActuatorParams, mount: MountParams, *, stiffness_fraction: float
) -> float:
    """Largest bias current whose magnetic stiffness is a given fraction of the runner's [A].

    Parameters
    ----------
    actuator, mount : ActuatorParams, MountParams
        Tables 3 and 2.
    stiffness_fraction : float
        Allowed ``k_mag / (K_c + A_c^2 / C_b)`` at the bias point [1], in (0, 1).

    Notes
    -----
    At the nominal gap with ``I_1 = I_2 = I_b`` the magnetic stiffness is
    ``4 k_m I_b^2 / g_0^3``, so ``I_b = sqrt(fraction K_run / k_mag(1 A))``.
    """
    if not 0.0 < stiffness_fraction < 1.0:
        raise InputError(f'stiffness fraction must be in (0, 1), got {stiffness_fraction!r}')
    per_a2 = float(magnetic_stiffness(actuator, 1.0, 1.0, 0.0))
    return math.sqrt(stiffness_fraction * runner_stiffness_eq14(mount) / per_a2)


def effective_bias_current(
    actuator: ActuatorParams,
    mount: MountParams,
    *,
    requested_a: float,
    stiffness_fraction: float,
) -> float:
    """Bias current of ``bias`` mode: the request, within the stiffness limit and I_max [A]."""
    if not math.isfinite(requested_a) or requested_a <= 0.0:
        raise InputError(f'bias current must be finite and > 0 A, got {requested_a!r}')
    limit = max_bias_current(actuator, mount, stiffness_fraction=stiffness_fraction)
    return min(float(requested_a), limit, actuator.max_current_a)


def naive_current_amplitude(actuator: ActuatorParams, force_amplitude_n: float) -> float:
    """Peak current of the ``naive`` half-wave sine for a force fundamental at the nominal gap [A].

    ``I_a = g_0 sqrt(A / (k_m 8 / (3 pi)))``: the force ``(k_m I_a^2 / g_0^2) sin|sin|``
    then has fundamental amplitude ``A``.
    """
    if not math.isfinite(force_amplitude_n) or force_amplitude_n < 0.0:
        raise InputError(f'force amplitude must be finite and >= 0 N, got {force_amplitude_n!r}')
    km = actuator.force_constant_n_m2_per_a2
    return actuator.nominal_gap_m * math.sqrt(force_amplitude_n / (km * NAIVE_FUNDAMENTAL_FACTOR))


def _finite(name: str, value: np.ndarray | float) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = float(arr[~np.isfinite(arr)].ravel()[0])
        raise InputError(f'{name} must be finite, got {bad!r}')
    return arr


def _raw_currents(
    actuator: ActuatorParams,
    mode: str,
    force: np.ndarray,
    runner: np.ndarray,
    *,
    smoothing_n: float | np.ndarray,
    bias_a: float,
    reference_n: float,
    split: str = 'smooth',
) -> tuple[np.ndarray, np.ndarray]:
    km = actuator.force_constant_n_m2_per_a2
    if mode == 'shaped' and split == 'flux':
        g1, g2 = coil_gaps(actuator, runner)
        # Where 4 b < |f| the bias flux cannot carry the force: b grows to |f| / 4 there,
        # which is Eqs. 17-18 (one coil off), so the force stays exact.
        b = np.maximum(np.maximum(smoothing_n, 0.25 * np.abs(force)), 1e-300)
        root = 4.0 * np.sqrt(km * b)
        return (
            g1 * np.maximum(4.0 * b + force, 0.0) / root,
            g2 * np.maximum(4.0 * b - force, 0.0) / root,
        )
    if mode == 'shaped':
        g1, g2 = coil_gaps(actuator, runner)
        total = np.hypot(force, smoothing_n)
        i1 = g1 * np.sqrt(np.maximum(total + force, 0.0) / (2.0 * km))
        i2 = g2 * np.sqrt(np.maximum(total - force, 0.0) / (2.0 * km))
        return i1, i2
    if mode == 'naive':
        if reference_n <= 0.0:
            return np.zeros_like(force), np.zeros_like(force)
        c = naive_current_amplitude(actuator, reference_n) / reference_n
        return c * np.maximum(force, 0.0), c * np.maximum(-force, 0.0)
    if mode == 'bias':
        i_d = force * actuator.nominal_gap_m**2 / (4.0 * km * bias_a)
        return bias_a + i_d, bias_a - i_d
    raise InputError(f'current shaping mode {mode!r} is not one of {", ".join(MODES)}')


def split_currents(
    actuator: ActuatorParams,
    force_n: np.ndarray,
    runner_m: np.ndarray,
    *,
    split: str = 'smooth',
    smoothing_n: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Unclamped ``shaped`` currents of a split, without checks or limits [A].

    The fast kernel of :func:`shape_currents` for searches over ``b``; see the
    module docstring for the formulas. Currents may exceed I_max.
    """
    if split not in SPLITS:
        raise InputError(f'split {split!r} is not one of {", ".join(SPLITS)}')
    return _raw_currents(
        actuator,
        'shaped',
        np.asarray(force_n, dtype=float),
        np.asarray(runner_m, dtype=float),
        smoothing_n=smoothing_n,
        bias_a=0.0,
        reference_n=0.0,
        split=split,
    )


def _feasible(
    actuator: ActuatorParams,
    mount: MountParams,
    mode: str,
    force: np.ndarray,
    runner: np.ndarray,
    from_force: np.ndarray,
    scale: float,
    *,
    smoothing_n: float,
    bias_a: float,
    reference_n: float,
    stiffness_fraction: float,
    split: str,
    runner_deviation_m: float = 0.0,
) -> bool:
    x = runner - (1.0 - scale) * from_force
    i1, i2 = _raw_currents(
        actuator,
        mode,
        scale * force,
        x,
        smoothing_n=smoothing_n,
        bias_a=bias_a,
        reference_n=scale * reference_n,
        split=split,
    )
    imax = actuator.max_current_a * (1.0 + _TOL)
    if max(float(np.max(i1)), float(np.max(i2))) > imax:
        return False
    if min(float(np.min(i1)), float(np.min(i2))) < -_TOL * actuator.max_current_a:
        return False
    return bool(
        np.max(magnetic_stiffness_bound(actuator, i1, i2, x, runner_deviation_m))
        <= stiffness_fraction * runner_stiffness_eq14(mount) * (1.0 + _TOL)
    )


def force_scale_limit(
    actuator: ActuatorParams,
    mount: MountParams,
    force_n: np.ndarray,
    runner_m: np.ndarray,
    *,
    mode: str = 'shaped',
    runner_from_force_m: np.ndarray | None = None,
    smoothing_n: float = 0.0,
    split: str = 'smooth',
    bias_current_a: float = 1.5,
    reference_amplitude_n: float | None = None,
    stiffness_fraction: float = 0.8,
    runner_deviation_m: float = 0.0,
) -> float:
    """Largest factor (<= 1) on a force request that the coils can produce within the limits.

    Parameters
    ----------
    actuator, mount : ActuatorParams, MountParams
        Tables 3 and 2.
    force_n, runner_m : array_like
        Force request f_c(t) [N] and predicted runner motion x_r(t) [m].
    mode : str
        One of :data:`MODES`.
    runner_from_force_m : array_like, optional
        The part of ``runner_m`` proportional to the force (it shrinks with
        the scale); by default all of it.
    smoothing_n : float
        Parameter b of the ``shaped`` split [N].
    split : str
        ``'smooth'`` or ``'flux'``.
    bias_current_a : float
        Bias current of ``bias`` mode, already within its limits [A].
    reference_amplitude_n : float, optional
        Amplitude the ``naive`` current is sized for [N]; default ``max |f_c|``.
    stiffness_fraction : float
        Largest magnetic negative stiffness along the waveform at the
        predicted gaps (:func:`acm_model.actuator.magnetic_stiffness`), as a
        fraction of the runner stiffness ``K_c + A_c^2 / C_b`` [1].
    runner_deviation_m : float
        The limit holds with the runner anywhere within this distance of
        ``runner_m`` (:func:`acm_model.actuator.magnetic_stiffness_bound`) [m].

    Returns
    -------
    float
        Scale in [0, 1]: 1 when the request fits. Found by bisection; the
        force at the returned scale fits (currents within ``[0, I_max]``).
    """
    force = _finite('force request', force_n)
    runner = np.broadcast_to(_finite('runner displacement', runner_m), force.shape)
    from_force = (
        runner
        if runner_from_force_m is None
        else np.broadcast_to(_finite('runner displacement', runner_from_force_m), force.shape)
    )
    ref = (
        float(np.max(np.abs(force), initial=0.0))
        if reference_amplitude_n is None
        else float(reference_amplitude_n)
    )

    def feasible(scale: float) -> bool:
        return _feasible(
            actuator,
            mount,
            mode,
            force,
            runner,
            from_force,
            scale,
            smoothing_n=smoothing_n,
            bias_a=bias_current_a,
            reference_n=ref,
            stiffness_fraction=stiffness_fraction,
            split=split,
            runner_deviation_m=runner_deviation_m,
        )

    if feasible(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-6 * hi:
            break
    return lo


def shape_currents(
    actuator: ActuatorParams,
    mount: MountParams,
    force_n: np.ndarray,
    runner_m: np.ndarray,
    *,
    mode: str = 'shaped',
    runner_from_force_m: np.ndarray | None = None,
    gain: np.ndarray | float | None = None,
    smoothing_n: float = 0.0,
    split: str = 'smooth',
    bias_current_a: float = 1.5,
    bias_stiffness_fraction: float = 0.25,
    stiffness_fraction: float = 0.8,
    reference_amplitude_n: float | None = None,
    force_scale: float | None = None,
    runner_deviation_m: float = 0.0,
) -> ShapedCurrents:
    """Coil currents that make the requested actuator force (Eqs. 13, 17-18 generalised).

    Parameters
    ----------
    actuator, mount : ActuatorParams, MountParams
        Tables 3 and 2 (the mount gives the runner stiffness for the limits).
    force_n : array_like
        Requested actuator force f_c(t) on the runner [N], finite.
    runner_m : array_like
        Predicted relative runner displacement x_r(t) at the same instants [m].
    mode : str
        ``'shaped'``, ``'naive'`` or ``'bias'`` (see the module docstring).
    runner_from_force_m : array_like, optional
        The part of ``runner_m`` proportional to the force [m]; it scales with
        the force when a limit or the gain reduces it. Default: all of it.
    gain : array_like or float, optional
        Supervisor gain per sample in [0, 1] (ramps); the force is multiplied
        by it in every mode (in ``naive`` and ``bias`` the currents scale with
        ``sqrt(gain)``, which makes the force scale with ``gain``). Default 1.
    smoothing_n : float
        Parameter b of the ``shaped`` split [N], >= 0 (it scales with the gain).
    split : str
        ``'smooth'`` (default; with ``b = 0`` exactly Eqs. 17-18) or ``'flux'``.
    bias_current_a : float
        Requested bias current of ``bias`` mode [A]; limited by
        :func:`effective_bias_current`.
    bias_stiffness_fraction : float
        Magnetic stiffness allowed at the bias point, fraction of the runner's [1].
    stiffness_fraction : float
        Largest magnetic stiffness along the waveform, fraction of the runner's [1].
    reference_amplitude_n : float, optional
        Amplitude ``naive`` mode sizes its current for [N]; default ``max |f_c|``.
    force_scale : float, optional
        Use this scale instead of computing :func:`force_scale_limit` (the
        controller computes it once per estimate over a steady-state period).
    runner_deviation_m : float
        Margin of the stiffness limit for runner motion the prediction misses [m]
        (see :func:`force_scale_limit`).

    Returns
    -------
    ShapedCurrents
        Currents in ``[0, I_max]`` and the saturation report.

    Raises
    ------
    InputError
        For a non-finite request, runner motion or gain, or an unknown mode.
    """
    if mode not in MODES:
        raise InputError(f'current shaping mode {mode!r} is not one of {", ".join(MODES)}')
    force = np.atleast_1d(_finite('force request', force_n))
    runner = np.broadcast_to(_finite('runner displacement', runner_m), force.shape)
    from_force = (
        runner
        if runner_from_force_m is None
        else np.broadcast_to(_finite('runner displacement', runner_from_force_m), force.shape)
    )
    g = np.broadcast_to(_finite('gain', 1.0 if gain is None else gain), force.shape)
    if np.any(g < 0.0) or np.any(g > 1.0):
        raise InputError('gain must be within [0, 1]')
    if not math.isfinite(smoothing_n) or smoothing_n < 0.0:
        raise InputError(f'smoothing force must be finite and >= 0 N, got {smoothing_n!r}')
    if split not in SPLITS:
        raise InputError(f'split {split!r} is not one of {", ".join(SPLITS)}')
    bias = (
        effective_bias_current(
            actuator, mount, requested_a=bias_current_a, stiffness_fraction=bias_stiffness_fraction
        )
        if mode == 'bias'
        else 0.0
    )
    ref = (
        float(np.max(np.abs(force), initial=0.0))
        if reference_amplitude_n is None
        else float(reference_amplitude_n)
    )
    if force_scale is None:
        scale = force_scale_limit(
            actuator,
            mount,
            force,
            runner,
            mode=mode,
            runner_from_force_m=from_force,
            smoothing_n=smoothing_n,
            split=split,
            bias_current_a=max(bias, _TOL),
            reference_amplitude_n=ref,
            stiffness_fraction=stiffness_fraction,
            runner_deviation_m=runner_deviation_m,
        )
    else:
        scale = float(force_scale)
        if not 0.0 <= scale <= 1.0:
            raise InputError(f'force scale must be within [0, 1], got {force_scale!r}')
    if mode == 'shaped':
        eff = scale * g
        x = runner - (1.0 - eff) * from_force
        i1, i2 = _raw_currents(
            actuator,
            mode,
            eff * force,
            x,
            smoothing_n=smoothing_n * g,
            bias_a=bias,
            reference_n=ref,
            split=split,
        )
    else:
        x = runner - (1.0 - scale) * from_force
        i1, i2 = _raw_currents(
            actuator, mode, scale * force, x, smoothing_n=0.0, bias_a=bias, reference_n=scale * ref
        )
        root = np.sqrt(g)
        i1, i2 = i1 * root, i2 * root
    imax = actuator.max_current_a
    bad = (i1 > imax * (1 + _TOL)) | (i2 > imax * (1 + _TOL)) | (i1 < -_TOL) | (i2 < -_TOL)
    clipped = int(np.count_nonzero(bad))
    return ShapedCurrents(
        mode=mode,
        current_1_a=np.clip(i1, 0.0, imax),
        current_2_a=np.clip(i2, 0.0, imax),
        force_scale=scale,
        saturated=bool(scale < 1.0 - 1e-9 or clipped > 0),
        clipped_samples=clipped,
        bias_current_a=bias,
        smoothing_n=float(smoothing_n) if mode == 'shaped' else 0.0,
        split=split,
    )
