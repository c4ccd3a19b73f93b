"""Cylinder pressure of the simulated engine, tabulated against crank angle and load.

:func:`cylinder_tables` evaluates the single-zone model of
``docs/engine_model.md`` (gas exchange at the manifold pressure, polytropic
compression and expansion, a Wiebe heat release, blowdown to the exhaust
pressure) once per settings on a 0.1 deg crank-angle grid over the 4-stroke
cycle and 21 loads. The simulator latches one cycle of each cylinder from
these tables (:func:`acm_plant_sim.core.engine_kernels.latch_table`);
:func:`cylinder_pressure` gives the same pressure to Python callers. No ROS here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from acm_model.engine import slider_crank
from acm_plant_sim.core.engine_kernels import latch_table

if TYPE_CHECKING:
    from acm_plant_sim.core.engine_settings import EngineSettings

__all__ = ['CylinderTables', 'cylinder_pressure', 'cylinder_tables', 'ivc_index', 'trapz_uniform']

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi
_R_AIR = 287.05  # specific gas constant of air [J/(kg K)]
_TABLE_STEP_DEG = 0.1  # crank-angle step of the pressure tables [deg]
_N_LOADS = 21  # load grid points of the pressure tables, 0..1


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
    """Tabulate the cylinder pressure model (``docs/engine_model.md``) for ``settings``.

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
            s.manifold_pressure_wot_pa - s.manifold_pressure_closed_pa
        )
        poly = np.where(closed, p_im * (v_ivc / vol) ** k, p_im)
        pm = np.where(alpha >= evo, p_exh + (poly - p_exh) * wbd, poly)
        # exhaust stroke ends at TDC (alpha = 2 pi == -2 pi): gas exchange
        pm = np.where(alpha < ivc, p_im, pm)
        motored[m] = pm
        frac = s.heat_release_fraction_low_load + load * (
            s.heat_release_fraction_full_load - s.heat_release_fraction_low_load
        )
        q = (
            s.fuel_energy_per_air_mass_j_per_kg
            * frac
            * s.volumetric_efficiency
            * p_im
            * vd
            / (_R_AIR * s.intake_temperature_k)
        )
        soc = math.radians(
            s.combustion_start_low_load_deg
            + load * (s.combustion_start_full_load_deg - s.combustion_start_low_load_deg)
        )
        dur = math.radians(
            s.burn_duration_low_load_deg
            + load * (s.burn_duration_full_load_deg - s.burn_duration_low_load_deg)
        )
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
        mean_mot[m] = trapz_uniform((pm - s.crankcase_pressure_pa) * dvol, dalpha) / _FOUR_PI
        mean_comb[m] = trapz_uniform(pc * wbd * dvol, dalpha) / _FOUR_PI
        imep[m] = trapz_uniform(np.where(gross, p_tot * dvol, 0.0), dalpha) / vd
    return CylinderTables(
        alpha0_rad=-_TWO_PI,
        dalpha_rad=float(dalpha),
        loads=loads,
        motored_pa=motored,
        combustion_pa=comb,
        blowdown=wbd,
        mean_motored_torque_nm=mean_mot,
        mean_combustion_torque_nm=mean_comb,
        piston_area_m2=area,
        crank_radius_m=r,
        conrod_length_m=rod,
        intake_valve_close_rad=ivc,
        manifold_pressure_closed_pa=s.manifold_pressure_closed_pa,
        manifold_pressure_span_pa=s.manifold_pressure_wot_pa - s.manifold_pressure_closed_pa,
        peak_pressure_pa=peak,
        gross_imep_pa=imep,
    )


def trapz_uniform(y: np.ndarray, dx: float) -> float:
    """Trapezoidal integral of samples ``y`` on a uniform grid of step ``dx``."""
    return float(dx * (np.sum(y) - 0.5 * (y[0] + y[-1])))


def cylinder_pressure(
    tables: CylinderTables,
    alpha_rad: np.ndarray,
    load: float,
    *,
    combustion_factor: float = 1.0,
    phase_shift_rad: float = 0.0,
    intake_load: float | None = None,
) -> np.ndarray:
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
    k_ivc = ivc_index(tables)
    latch_table(
        row,
        0,
        tables.motored_pa,
        tables.combustion_pa,
        tables.blowdown,
        float(load),
        float(combustion_factor),
        float(phase_shift_rad),
        tables.dalpha_rad,
        k_ivc,
    )
    closed = np.interp(a, tables.alpha0_rad + tables.dalpha_rad * np.arange(row.shape[1]), row[0])
    li = float(load if intake_load is None else intake_load)
    p_im = tables.manifold_pressure_closed_pa + li * tables.manifold_pressure_span_pa
    return np.where(a < tables.intake_valve_close_rad, p_im, closed)


def _wrap_local_np(a: np.ndarray) -> np.ndarray:
    return a - _FOUR_PI * np.floor((a + _TWO_PI) / _FOUR_PI)


def ivc_index(tables: CylinderTables) -> int:
    """First table index whose next point lies at or after the intake valve closing."""
    k = math.floor((tables.intake_valve_close_rad - tables.alpha0_rad) / tables.dalpha_rad)
    return max(k - 1, 0)
