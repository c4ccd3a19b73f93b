"""Engine kinematics that the simulator and the estimator share (no ROS).

The slider-crank of each cylinder and from it the crank train's angle-dependent
inertia: the engine simulator integrates the crankshaft with it
(``acm_plant_sim.core.engine``), the estimator removes the inertia's speed
ripple with it when it learns the tooth-pitch errors
(``acm_estimator.core.tooth_learning``). One formula, one place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ['INLINE4_THROWS_RAD', 'crank_train_inertia', 'slider_crank']

INLINE4_THROWS_RAD = (0.0, math.pi, math.pi, 0.0)
"""Crank throw of each cylinder of an inline 4 (firing order 1-3-4-2), from cylinder 1 [rad]."""


def slider_crank(
    alpha_rad: np.ndarray | float,
    crank_radius_m: float,
    conrod_length_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact slider-crank kinematics of one cylinder.

    Parameters
    ----------
    alpha_rad : array_like
        Crank angle from the cylinder's TDC [rad].
    crank_radius_m : float
        Crank radius r, half the stroke [m].
    conrod_length_m : float
        Con-rod length l [m].

    Returns
    -------
    s, ds, d2s : numpy.ndarray
        Piston travel from TDC [m], ds/dalpha [m/rad], d2s/dalpha2 [m/rad^2].

    Notes
    -----
    ``s = r (1 - cos a) + l - sqrt(l^2 - r^2 sin^2 a)``.
    """
    a = np.asarray(alpha_rad, dtype=np.float64)
    r = crank_radius_m
    rod = conrod_length_m
    sa = np.sin(a)
    ca = np.cos(a)
    root = np.sqrt(rod * rod - r * r * sa * sa)
    s = r * (1.0 - ca) + rod - root
    ds = r * sa * (1.0 + r * ca / root)
    d2s = r * ca + r * r * (ca * ca - sa * sa) / root + r**4 * sa * sa * ca * ca / root**3
    return s, ds, d2s


def crank_train_inertia(
    angle_rad: np.ndarray | float,
    *,
    crank_radius_m: float,
    conrod_length_m: float,
    reciprocating_mass_kg: float,
    rotating_inertia_kg_m2: float,
    throws_rad: Sequence[float] = INLINE4_THROWS_RAD,
) -> np.ndarray:
    """Angle-dependent inertia of the crank train, ``J0 + m_rec sum_i (ds_i/dtheta)^2`` [kg m^2].

    Parameters
    ----------
    angle_rad : array_like
        Crank angle, 0 at cylinder-1 TDC [rad].
    crank_radius_m, conrod_length_m : float
        Crank radius and con-rod length [m].
    reciprocating_mass_kg : float
        Reciprocating mass per cylinder [kg].
    rotating_inertia_kg_m2 : float
        Rotating inertia J0 [kg m^2].
    throws_rad : sequence of float
        Crank throw of each cylinder [rad].
    """
    th = np.asarray(angle_rad, dtype=float)
    total = np.zeros(th.shape)
    for throw in throws_rad:
        ds = slider_crank(th - throw, crank_radius_m, conrod_length_m)[1]
        total = total + ds * ds
    return rotating_inertia_kg_m2 + reciprocating_mass_kg * total
