"""Driving scenarios of the simulated engine: target mean speed, load, gear, fuel cut versus time.

A scenario is a handful of breakpoint tables, evaluated the same way in
Python (:meth:`Scenario.target_speed_rpm` ...) and inside the compiled
integration kernel (:func:`piecewise_linear`, :func:`piecewise_constant`), so a
test reads exactly what the engine was asked to do.

Scenarios (``EngineSettings.scenario``)
---------------------------------------
``idle_d``
    Idle in drive: ``idle_speed_rpm`` at ``idle_load``, gear D (the
    torque-converter drag of a vehicle held on the brakes). The paper's
    test case (Figs. 13, 14 and 18).
``steady``
    ``steady_speed_rpm`` at ``steady_load`` in ``gear``.
``runup``
    Linear speed sweep from ``runup_start_rpm`` at t = 0 to ``runup_end_rpm``
    at ``runup_duration_s`` at ``runup_load``, then held.
``tip_in``
    ``steady_speed_rpm`` held, load ``tip_in_load_before`` stepping to
    ``tip_in_load_after`` at ``tip_in_time_s`` (the cylinder charge follows
    with the intake-manifold lag of the engine model).
``coast_down``
    Overrun with fuel cut and closed throttle (load 0): speed falls linearly
    from ``coast_down_start_rpm`` at t = 0 to ``coast_down_end_rpm`` at
    ``coast_down_duration_s``, then held, still motored (no combustion at
    any time).

The target speed is the *mean* speed the engine's load governor steers to
(see :mod:`acm_plant_sim.core.engine`); the firing-order ripple rides on it.

Table semantics
---------------
Breakpoints ``(t_i, v_i)`` are ascending in time; two breakpoints at the same
time make a step. Before the first breakpoint the first value holds, after
the last the last value holds; in between the value is linear in time
(:func:`piecewise_linear`) or held from the breakpoint on
(:func:`piecewise_constant`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from acm_model.errors import ParameterError
from acm_plant_sim.core.kernels import entry, kernel

if TYPE_CHECKING:
    from acm_plant_sim.core.engine_settings import EngineSettings

__all__ = [
    'GEAR_DRIVE',
    'GEAR_NEUTRAL',
    'GEAR_PARK',
    'GEAR_REVERSE',
    'SCENARIOS',
    'Scenario',
    'build_scenario',
    'piecewise_constant',
    'piecewise_linear',
]

#: Gear codes, as ``acm_msgs/EngineState`` (values 2..9: manual gears).
GEAR_PARK = -2
GEAR_REVERSE = -1
GEAR_NEUTRAL = 0
GEAR_DRIVE = 1

#: The scenario names ``EngineSettings.scenario`` accepts.
SCENARIOS = ('idle_d', 'steady', 'runup', 'tip_in', 'coast_down')

_RPM = 2.0 * math.pi / 60.0


@kernel()
def _last_at_or_before(times: np.ndarray, t: float) -> int:
    """Index of the last breakpoint with ``times[i] <= t`` (-1 if none)."""
    i = -1
    for k in range(times.shape[0]):
        if times[k] <= t:
            i = k
        else:
            break
    return i


@entry()
def piecewise_linear(times: np.ndarray, values: np.ndarray, t: float) -> tuple[float, float]:
    """Value and slope of a piecewise-linear breakpoint table at time ``t``.

    Parameters
    ----------
    times : ndarray
        Breakpoint times, ascending (equal neighbours make a step) [s].
    values : ndarray
        Values at the breakpoints [any unit].
    t : float
        Evaluation time [s].

    Returns
    -------
    value : float
        Interpolated value, held constant outside the table.
    slope : float
        Its time derivative [unit/s] (0 outside the table and at a step).
    """
    i = _last_at_or_before(times, t)
    if i < 0:
        return values[0], 0.0
    if i >= times.shape[0] - 1:
        return values[times.shape[0] - 1], 0.0
    dt = times[i + 1] - times[i]
    slope = (values[i + 1] - values[i]) / dt
    return values[i] + slope * (t - times[i]), slope


@entry()
def piecewise_constant(times: np.ndarray, values: np.ndarray, t: float) -> float:
    """Value of a piecewise-constant table at ``t``: ``values[i]`` holds from ``times[i]`` on.

    Parameters
    ----------
    times : ndarray
        Breakpoint times, ascending [s].
    values : ndarray
        Values [any unit]; before ``times[0]`` the first value holds.
    t : float
        Evaluation time [s].
    """
    i = _last_at_or_before(times, t)
    return values[max(i, 0)]


def _table(points: tuple[tuple[float, float], ...], what: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([p[0] for p in points], dtype=np.float64)
    v = np.array([p[1] for p in points], dtype=np.float64)
    if t.size == 0 or np.any(np.diff(t) < 0.0) or not np.all(np.isfinite(t)):
        raise ParameterError(f'scenario {what} breakpoints must be finite and ascending in time')
    return t, v


@dataclass(frozen=True)
class Scenario:
    """What the engine is asked to do, as breakpoint tables (see the module notes).

    Attributes
    ----------
    name : str
        One of :data:`SCENARIOS` (or a user's own name).
    gear : int
        Gear code reported with every block (``GEAR_*``).
    speed_points : tuple of (float, float)
        ``(t [s], mean speed [rev/min])``, piecewise linear.
    load_points : tuple of (float, float)
        ``(t [s], load [1])``, piecewise linear: the throttle-commanded
        cylinder charge, 0 closed throttle to 1 wide open.
    fuel_cut_points : tuple of (float, bool)
        ``(t [s], fuel cut)``, piecewise constant.
    """

    name: str
    gear: int
    speed_points: tuple[tuple[float, float], ...]
    load_points: tuple[tuple[float, float], ...]
    fuel_cut_points: tuple[tuple[float, bool], ...] = ((0.0, False),)

    def __post_init__(self) -> None:
        _, speed = _table(self.speed_points, 'speed')
        _, load = _table(self.load_points, 'load')
        _table(tuple((t, float(v)) for t, v in self.fuel_cut_points), 'fuel cut')
        if np.any(speed <= 0.0):
            raise ParameterError(f'scenario {self.name}: target speeds must be > 0 rev/min')
        if np.any((load < 0.0) | (load > 1.0)):
            raise ParameterError(f'scenario {self.name}: loads must be within 0..1')

    def kernel_tables(self) -> tuple[np.ndarray, ...]:
        """Tables for the integration kernel.

        Returns
        -------
        tuple of ndarray
            ``(speed_t [s], speed [rad/s], load_t [s], load [1],
            fuel_t [s], fuel_cut [0/1])``, all float64.
        """
        st, sv = _table(self.speed_points, 'speed')
        lt, lv = _table(self.load_points, 'load')
        ft, fv = _table(tuple((t, float(v)) for t, v in self.fuel_cut_points), 'fuel cut')
        return st, sv * _RPM, lt, lv, ft, fv

    def target_speed_rpm(self, t_s: float) -> float:
        """Target mean speed at ``t_s`` [s], in rev/min."""
        st, sv = _table(self.speed_points, 'speed')
        return float(piecewise_linear(st, sv, float(t_s))[0])

    def target_acceleration_rpm_per_s(self, t_s: float) -> float:
        """Slope of the target mean speed at ``t_s`` [s], in rev/min per s."""
        st, sv = _table(self.speed_points, 'speed')
        return float(piecewise_linear(st, sv, float(t_s))[1])

    def load_at(self, t_s: float) -> float:
        """Commanded load at ``t_s`` [s], fraction of full load [1]."""
        lt, lv = _table(self.load_points, 'load')
        return float(piecewise_linear(lt, lv, float(t_s))[0])

    def fuel_cut_at(self, t_s: float) -> bool:
        """Whether injection is cut at ``t_s`` [s]."""
        ft, fv = _table(tuple((t, float(v)) for t, v in self.fuel_cut_points), 'fuel cut')
        return bool(piecewise_constant(ft, fv, float(t_s)) > 0.5)


def build_scenario(settings: EngineSettings) -> Scenario:
    """The :class:`Scenario` named by ``settings.scenario``, with its settings filled in.

    Parameters
    ----------
    settings : EngineSettings
        Engine settings; reads ``scenario`` and that scenario's fields.

    Raises
    ------
    ParameterError
        For an unknown scenario name.
    """
    s = settings
    name = s.scenario
    if name == 'idle_d':
        return Scenario(name, GEAR_DRIVE, ((0.0, s.idle_speed_rpm),), ((0.0, s.idle_load),))
    if name == 'steady':
        return Scenario(name, s.gear, ((0.0, s.steady_speed_rpm),), ((0.0, s.steady_load),))
    if name == 'runup':
        return Scenario(
            name,
            s.gear,
            ((0.0, s.runup_start_rpm), (s.runup_duration_s, s.runup_end_rpm)),
            ((0.0, s.runup_load),),
        )
    if name == 'tip_in':
        return Scenario(
            name,
            s.gear,
            ((0.0, s.steady_speed_rpm),),
            (
                (0.0, s.tip_in_load_before),
                (s.tip_in_time_s, s.tip_in_load_before),
                (s.tip_in_time_s, s.tip_in_load_after),
            ),
        )
    if name == 'coast_down':
        return Scenario(
            name,
            s.gear,
            ((0.0, s.coast_down_start_rpm), (s.coast_down_duration_s, s.coast_down_end_rpm)),
            ((0.0, 0.0),),
            ((0.0, True),),
        )
    raise ParameterError(f'scenario = {name!r} is not allowed: one of {", ".join(SCENARIOS)}')
