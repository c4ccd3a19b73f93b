"""Engine simulator core: crankshaft dynamics, gas and inertia torques, engine roll, mount motion.

The engine of the paper's vehicle test (Section 6): a 2.0 l in-line
4-cylinder 4-stroke engine with an automatic transmission, here seen from its
crankshaft and its roll motion. :class:`EngineSimulator` gives what
``engine_sim`` publishes, block by block: the CAS and CAM edge times
(:mod:`acm_plant_sim.core.crank_sensors`), the engine-side displacement x(t)
of the roll-front mount (the paper's LVDT signal and exciter input, Figs. 14
and 18; positive x compresses the mount) and the ECU's state, plus the truth
(crank angle, speed, roll torque) for tests and benchmarks; :func:`simulate`
is its batch form. No ROS here.

``docs/engine_model.md`` describes the model: slider-crank kinematics, the
single-zone cylinder pressure with a Wiebe heat release, the crankshaft's
Lagrangian with the reciprocating inertia torque, the mean-speed governor,
engine roll on the mounts, and the RK4 integration on a global time grid.
Its parts live in

* :mod:`acm_plant_sim.core.engine_settings`: :class:`EngineSettings`, every parameter;
* :mod:`acm_plant_sim.core.cylinder`: the cylinder pressure tables;
* :mod:`acm_plant_sim.core.engine_kernels`: the numba kernels (RK4 steps, gas torque);

and this module re-exports the names callers use (``EngineSettings``,
``cylinder_tables``, the ``GEAR_*`` codes, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_model.engine import slider_crank
from acm_model.errors import ParameterError
from acm_plant_sim.core.crank_sensors import (
    FAULT_KINDS,
    ID_SPURIOUS,
    ID_SUPPRESSED,
    CrankWheel,
    EdgeStamper,
    make_wheel,
    random_streams,
    sensor_initial_state,
)
from acm_plant_sim.core.cylinder import (
    CylinderTables,
    cylinder_pressure,
    cylinder_tables,
    ivc_index,
    trapz_uniform,
)
from acm_plant_sim.core.engine_kernels import (
    N_PARAMS,
    N_STATES,
    P_A0,
    P_AREA,
    P_COV,
    P_CROLL,
    P_DA,
    P_FA,
    P_FB,
    P_IROLL,
    P_IVC,
    P_J0,
    P_JMEAN,
    P_KI,
    P_KP,
    P_KROLL,
    P_L,
    P_LEVER,
    P_MREC,
    P_PCC,
    P_PHSTD,
    P_PIM0,
    P_PIMD,
    P_R,
    P_SOB,
    P_TAU,
    P_WF,
    Y_INT,
    Y_LOAD,
    Y_PHI,
    Y_PHID,
    Y_TH,
    Y_W,
    Y_WF1,
    Y_WF2,
    latch_table,
    run_steps,
    torque_grid,
    wrap_local,
)
from acm_plant_sim.core.engine_settings import EngineSettings, check_settings
from acm_plant_sim.core.scenario import (
    GEAR_DRIVE,
    GEAR_NEUTRAL,
    GEAR_PARK,
    GEAR_REVERSE,
    Scenario,
    build_scenario,
)

__all__ = [
    'CYLINDER_PHASE_DEG',
    'FIRING_ORDER',
    'GEAR_DRIVE',
    'GEAR_NEUTRAL',
    'GEAR_PARK',
    'GEAR_REVERSE',
    'CylinderTables',
    'EngineBlock',
    'EngineSettings',
    'EngineSimulator',
    'cylinder_pressure',
    'cylinder_tables',
    'simulate',
    'slider_crank',
]

#: Firing order of the cylinders (1-based numbers).
FIRING_ORDER = (1, 3, 4, 2)
#: Cycle angle of each cylinder's firing TDC, cylinders 1..4 [deg].
CYLINDER_PHASE_DEG = (0.0, 540.0, 180.0, 360.0)

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi
_RPM = _TWO_PI / 60.0  # rad/s per rev/min


@dataclass(frozen=True, eq=False)
class EngineBlock:
    """What the engine did in one block of time ``[t_start_ns, t_end_ns)``.

    Attributes
    ----------
    t_start_ns, t_end_ns : int
        The block, start inclusive, end exclusive [ns].
    cas_edge_ns : ndarray of int64
        All CAS edge stamps in the block, ascending, multiples of the timer
        resolution [ns].
    cam_edge_ns : ndarray of int64
        All CAM edge stamps in the block, ascending [ns].
    displacement_start_ns : int
        Time of ``displacement_m[0]`` [ns]: the first multiple of the sample
        period at or after ``t_start_ns`` (consecutive blocks continue the
        grid with no gap or overlap).
    displacement_rate_hz : float
        Sample rate [Hz]; sample ``i`` is at ``displacement_start_ns + i * 1e9 / rate``.
    displacement_m : ndarray of float64
        Engine-side displacement x of the roll-front mount [m], positive
        compressing the mount, quasi-static part included.
    load : float
        Cylinder charge (the commanded load after the manifold lag) at the
        block's last sample [1], 0..1.
    gear : int
        Gear code (``GEAR_*``).
    fuel_cut : bool
        Injection cut at the end of the block.
    mean_speed_rpm : float
        Mean crank speed over the block's samples [rev/min].
    coolant_temperature_k : float
        Coolant temperature [K].
    crank_angle_rad : ndarray of float64
        Truth: cycle crank angle of the crankshaft in [0, 4 pi) (wrapped, not
        unwrapped), 0 at cylinder-1 firing TDC [rad]. The sensors see this
        minus the block roll ``phi = -displacement_m / mount_lever_arm_m``
        when ``sensor_on_block``.
    crank_speed_rad_s : ndarray of float64
        Truth: crank angular speed [rad/s].
    roll_torque_nm : ndarray of float64
        Truth: torque on the engine block about the crank axis, positive in
        the crank's sense of rotation, ``-(J0 w' + T_load)`` [N m].
    """

    t_start_ns: int
    t_end_ns: int
    cas_edge_ns: np.ndarray
    cam_edge_ns: np.ndarray
    displacement_start_ns: int
    displacement_rate_hz: float
    displacement_m: np.ndarray
    load: float
    gear: int
    fuel_cut: bool
    mean_speed_rpm: float
    coolant_temperature_k: float
    crank_angle_rad: np.ndarray
    crank_speed_rad_s: np.ndarray
    roll_torque_nm: np.ndarray


class EngineSimulator:
    """Stateful engine simulator: :meth:`advance` returns the next block.

    Parameters
    ----------
    settings : EngineSettings
        All settings, the seed included; the same settings give bit-identical
        blocks, whatever the block lengths.

    Raises
    ------
    ParameterError
        For a setting out of range (one line naming it).

    Examples
    --------
    >>> sim = EngineSimulator(EngineSettings(scenario='idle_d'))
    >>> block = sim.advance(10_000_000)          # the first 10 ms
    >>> len(block.displacement_m)
    100
    """

    _EVENT_CHUNK = 1024  # combustion events drawn at a time
    _MAX_CHUNK_STEPS = 20000  # integration steps per kernel call at most

    def __init__(self, settings: EngineSettings) -> None:
        check_settings(settings)
        s = settings
        self._settings = s
        streams = random_streams(s.seed)
        self._wheel = make_wheel(
            teeth_per_rev=s.wheel_teeth,
            missing_teeth=s.wheel_missing_teeth,
            tooth0_angle_deg=s.tooth0_angle_deg,
            cam_edge_angle_deg=s.cam_edge_angle_deg,
            tooth_error_std_deg=s.tooth_pitch_error_std_deg,
            runout_deg=s.wheel_runout_deg,
            rng=streams['tooth_error'],
        )
        self._cyl_factor = 1.0 + s.cylinder_variation * streams['cylinder'].uniform(-1.0, 1.0, 4)
        self._comb_rng = streams['combustion']
        self._cas_stamper = EdgeStamper(
            s.edge_jitter_std_ns, s.timer_resolution_ns, streams['cas_jitter']
        )
        self._cam_stamper = EdgeStamper(
            s.edge_jitter_std_ns, s.timer_resolution_ns, streams['cam_jitter']
        )
        self._scenario = build_scenario(s)
        self._kt = self._scenario.kernel_tables()
        self._tables = tab = cylinder_tables(s)
        self._phase = np.radians(np.array(CYLINDER_PHASE_DEG))
        self._cph = np.cos(self._phase)
        self._sph = np.sin(self._phase)
        self._tm_mot = 4.0 * tab.mean_motored_torque_nm
        self._tm_comb = float(np.sum(self._cyl_factor)) * tab.mean_combustion_torque_nm
        self._params = self._make_params()
        self._h_ns = int(s.integration_step_ns)
        self._sps = s.displacement_period_ns // self._h_ns
        self._lookahead_ns = max(self._cas_stamper.lookahead_ns, self._cam_stamper.lookahead_ns)
        self._fault_kind = FAULT_KINDS.index(s.fault_kind)
        self._fault_ns = round(s.fault_time_s * 1e9)
        self._fault_end_ns = self._fault_ns + round(s.dropout_duration_s * 1e9)
        # integration state
        self._step = 0  # global index of the next step
        self._t_ns = 0  # block time reached by advance()
        self._y = np.zeros(N_STATES)
        self._cyl_tab = np.zeros((4, self._tables.blowdown.size))
        self._k_ivc = ivc_index(self._tables)
        self._prev_alpha = np.zeros(4)
        self._ev_count = np.zeros(1, dtype=np.int64)
        self._ev_base = 0
        self._normals = np.empty(0)
        self._start_on_periodic_solution()
        psi0 = self._y[Y_TH] - (1.0 if s.sensor_on_block else 0.0) * self._y[Y_PHI]
        self._sens_f, self._sens_i = sensor_initial_state(self._wheel, psi0)
        self._edge_angles = self._wheel.edge_angles_rad()
        # outputs computed ahead of the block end, kept for the next block
        self._pend_cas = np.empty(0, dtype=np.int64)
        self._pend_cam = np.empty(0, dtype=np.int64)
        self._pend_t = np.empty(0, dtype=np.int64)
        self._pend = np.empty((5, 0))

    # -- public --------------------------------------------------------------------------

    @property
    def time_ns(self) -> int:
        """End of the last block returned by :meth:`advance` (0 before the first) [ns]."""
        return self._t_ns

    @property
    def settings(self) -> EngineSettings:
        """The settings the simulator was built with."""
        return self._settings

    @property
    def scenario(self) -> Scenario:
        """The scenario being driven."""
        return self._scenario

    @property
    def wheel(self) -> CrankWheel:
        """The crank wheel, with this seed's tooth errors."""
        return self._wheel

    @property
    def tables(self) -> CylinderTables:
        """The cylinder pressure tables."""
        return self._tables

    @property
    def cylinder_factors(self) -> np.ndarray:
        """Fixed combustion factors of cylinders 1..4 [1]."""
        return self._cyl_factor.copy()

    @property
    def combustion_events(self) -> int:
        """Cylinder cycles started so far (each draws a combustion variation) [1]."""
        return int(self._ev_count[0])

    def advance(self, t_end_ns: int) -> EngineBlock:
        """Simulate from :attr:`time_ns` to ``t_end_ns`` and return that block.

        Parameters
        ----------
        t_end_ns : int
            End of the block, exclusive [ns], >= :attr:`time_ns`.

        Raises
        ------
        ParameterError
            If ``t_end_ns`` lies before the current time.
        """
        t_end_ns = int(t_end_ns)
        t_start_ns = self._t_ns
        if t_end_ns < t_start_ns:
            raise ParameterError(
                f't_end_ns = {t_end_ns} is out of range: allowed >= the simulator time '
                f'{t_start_ns} ns'
            )
        need_ns = t_end_ns + self._lookahead_ns
        n_steps = max(0, -(-(need_ns - self._step * self._h_ns) // self._h_ns))
        while n_steps > 0:  # in chunks, to bound the buffers of a long call
            chunk = min(n_steps, self._MAX_CHUNK_STEPS)
            self._integrate(chunk)
            n_steps -= chunk
        self._t_ns = t_end_ns
        return self._emit(t_start_ns, t_end_ns)

    # -- internals -----------------------------------------------------------------------

    def _make_params(self) -> np.ndarray:
        s = self._settings
        tab = self._tables
        p = np.zeros(N_PARAMS)
        j0 = s.crank_inertia_kg_m2
        theta = np.linspace(0.0, _FOUR_PI, 2880, endpoint=False)
        g = sum(
            slider_crank(theta - ph, tab.crank_radius_m, tab.conrod_length_m)[1] ** 2
            for ph in np.radians(CYLINDER_PHASE_DEG)
        )
        jmean = j0 + s.reciprocating_mass_kg * float(np.mean(g))
        wg = _TWO_PI * s.governor_bandwidth_hz
        wr = _TWO_PI * s.roll_frequency_hz
        p[P_J0] = j0
        p[P_MREC] = s.reciprocating_mass_kg
        p[P_R] = tab.crank_radius_m
        p[P_L] = tab.conrod_length_m
        p[P_AREA] = tab.piston_area_m2
        p[P_PCC] = s.crankcase_pressure_pa
        p[P_FA] = s.friction_torque_nm
        p[P_FB] = s.friction_viscous_nm_s_per_rad
        p[P_KP] = 2.0 * wg * jmean
        p[P_KI] = wg * wg * jmean
        p[P_WF] = _TWO_PI * s.governor_filter_hz
        p[P_TAU] = s.manifold_time_constant_s
        p[P_IROLL] = s.roll_inertia_kg_m2
        p[P_KROLL] = s.roll_inertia_kg_m2 * wr * wr
        p[P_CROLL] = 2.0 * s.roll_damping_ratio * s.roll_inertia_kg_m2 * wr
        p[P_LEVER] = s.mount_lever_arm_m
        p[P_JMEAN] = jmean
        p[P_IVC] = math.radians(s.intake_valve_close_deg)
        p[P_COV] = s.combustion_cov
        p[P_PHSTD] = math.radians(s.combustion_phase_std_deg)
        p[P_SOB] = 1.0 if s.sensor_on_block else 0.0
        p[P_A0] = tab.alpha0_rad
        p[P_DA] = tab.dalpha_rad
        p[P_PIM0] = tab.manifold_pressure_closed_pa
        p[P_PIMD] = tab.manifold_pressure_span_pa
        return p

    def _start_on_periodic_solution(self) -> None:
        """Initial state on the periodic solution at the scenario's start (no transient)."""
        p = self._params
        tab = self._tables
        load0 = self._scenario.load_at(0.0)
        fuel0 = 0.0 if self._scenario.fuel_cut_at(0.0) else 1.0
        w_t = self._scenario.target_speed_rpm(0.0) * _RPM
        for i in range(4):
            latch_table(
                self._cyl_tab,
                i,
                tab.motored_pa,
                tab.combustion_pa,
                tab.blowdown,
                load0,
                float(self._cyl_factor[i] * fuel0),
                0.0,
                tab.dalpha_rad,
                self._k_ivc,
            )
        m = 2880
        theta = np.linspace(0.0, _FOUR_PI, m + 1)
        tg, g, dg = torque_grid(theta, load0, p, self._phase, self._cph, self._sph, self._cyl_tab)
        dth = theta[1] - theta[0]
        t_mean = trapz_uniform(tg, dth) / _FOUR_PI
        de = np.concatenate(([0.0], np.cumsum(0.5 * (tg[1:] + tg[:-1] - 2.0 * t_mean) * dth)))
        jj = p[P_J0] + p[P_MREC] * g
        djj = p[P_MREC] * dg
        e0 = 0.5 * p[P_JMEAN] * w_t**2
        for _ in range(50):
            w = np.sqrt(2.0 * np.maximum(e0 + de, 1e-9) / jj)
            period = trapz_uniform(1.0 / w, dth)
            ratio = (_FOUR_PI / period) / w_t
            e0 /= ratio**2
            if abs(ratio - 1.0) < 1e-13:
                break
        w = np.sqrt(2.0 * (e0 + de) / jj)
        t_load = t_mean - (p[P_FA] + p[P_FB] * w_t)
        wdot = ((tg - t_mean) - 0.5 * djj * w * w) / jj
        troll = -(p[P_J0] * wdot + t_load)
        # roll: harmonic steady state of the periodic roll torque
        tt = np.concatenate(([0.0], np.cumsum(0.5 * (1.0 / w[1:] + 1.0 / w[:-1]) * dth)))
        period = tt[-1]
        nt = 2048
        tu = np.arange(nt) * (period / nt)
        spec = np.fft.rfft(np.interp(tu, tt, troll)) / nt
        om = _TWO_PI / period * np.arange(spec.size)
        h = 1.0 / (p[P_KROLL] - p[P_IROLL] * om**2 + 1j * p[P_CROLL] * om)
        coef = spec * h
        coef[1:] *= 2.0
        if nt % 2 == 0:
            coef[-1] /= 2.0
        phi0 = float(np.real(np.sum(coef)))
        phid0 = float(np.real(np.sum(1j * om * coef)))
        y = self._y
        y[Y_TH] = 0.0
        y[Y_W] = float(w[0])
        y[Y_PHI] = phi0
        y[Y_PHID] = phid0
        y[Y_WF1] = w_t
        y[Y_WF2] = w_t
        y[Y_INT] = 0.0
        y[Y_LOAD] = load0
        self._prev_alpha[:] = [wrap_local(-ph) for ph in self._phase]

    def _ensure_normals(self, n_events: int) -> None:
        used = int(self._ev_count[0]) - self._ev_base
        self._normals = self._normals[2 * used :]
        self._ev_base = int(self._ev_count[0])
        while self._normals.size < 2 * n_events:
            new = self._comb_rng.standard_normal(2 * self._EVENT_CHUNK)
            self._normals = np.concatenate((self._normals, new))

    def _integrate(self, n_steps: int) -> None:
        s = self._settings
        tab = self._tables
        self._ensure_normals(n_steps + 8)
        n_samp = n_steps // self._sps + 2
        out = np.empty((5, n_samp))
        cap = 4 * n_steps + 16
        cas_step = np.empty(cap, dtype=np.int64)
        cas_frac = np.empty(cap)
        cas_id = np.empty(cap, dtype=np.int64)
        cam_step = np.empty(n_steps // 4 + 8, dtype=np.int64)
        cam_frac = np.empty(n_steps // 4 + 8)
        cam_ok = np.empty(n_steps // 4 + 8, dtype=np.int64)
        st, sv, lt, lv, ft, fv = self._kt
        step0 = self._step
        ns, n_cas, n_cam, done = run_steps(
            n_steps,
            step0,
            step0 * self._h_ns,
            self._h_ns,
            self._sps,
            self._y,
            self._params,
            self._phase,
            self._cph,
            self._sph,
            self._cyl_tab,
            tab.motored_pa,
            tab.combustion_pa,
            tab.blowdown,
            self._k_ivc,
            self._tm_mot,
            self._tm_comb,
            st,
            sv,
            lt,
            lv,
            ft,
            fv,
            self._prev_alpha,
            self._cyl_factor,
            self._normals,
            self._ev_base,
            self._ev_count,
            self._edge_angles,
            self._wheel.pitch_rad,
            self._sens_f,
            self._sens_i,
            self._fault_kind,
            self._fault_ns,
            self._fault_end_ns,
            out[0],
            out[1],
            out[2],
            out[3],
            out[4],
            cas_step,
            cas_frac,
            cas_id,
            cam_step,
            cam_frac,
            cam_ok,
        )
        if n_cas < 0 or n_cam < 0 or done != n_steps:
            raise ParameterError(
                f'engine speed too high for integration_step_ns = {s.integration_step_ns}: '
                'edge buffer full'
            )
        self._step += n_steps
        first = -(-step0 // self._sps) * self._sps
        t_samp = (first + self._sps * np.arange(ns, dtype=np.int64)) * self._h_ns
        self._pend_t = np.concatenate((self._pend_t, t_samp))
        self._pend = np.concatenate((self._pend, out[:, :ns]), axis=1)
        ids = cas_id[:n_cas]
        cas = self._cas_stamper.stamp(
            cas_step[:n_cas], cas_frac[:n_cas], jittered=ids != ID_SPURIOUS
        )[ids != ID_SUPPRESSED]
        cam = self._cam_stamper.stamp(cam_step[:n_cam], cam_frac[:n_cam])[cam_ok[:n_cam] != 0]
        self._pend_cas = np.sort(np.concatenate((self._pend_cas, cas)), kind='stable')
        self._pend_cam = np.sort(np.concatenate((self._pend_cam, cam)), kind='stable')

    def _emit(self, t_start_ns: int, t_end_ns: int) -> EngineBlock:
        s = self._settings
        # An edge at t = 0 can be stamped before it by its jitter; the sensors
        # start observing at the first block's start, so such an edge is not seen.
        self._pend_cas = self._pend_cas[np.searchsorted(self._pend_cas, t_start_ns, 'left') :]
        self._pend_cam = self._pend_cam[np.searchsorted(self._pend_cam, t_start_ns, 'left') :]
        kc = int(np.searchsorted(self._pend_cas, t_end_ns, side='left'))
        km = int(np.searchsorted(self._pend_cam, t_end_ns, side='left'))
        ks = int(np.searchsorted(self._pend_t, t_end_ns, side='left'))
        cas, self._pend_cas = self._pend_cas[:kc], self._pend_cas[kc:]
        cam, self._pend_cam = self._pend_cam[:km], self._pend_cam[km:]
        samples, self._pend = self._pend[:, :ks], self._pend[:, ks:]
        self._pend_t = self._pend_t[ks:]
        period = s.displacement_period_ns
        d_start = -(-t_start_ns // period) * period
        t_last = max(t_end_ns - 1, 0) * 1e-9
        if ks:
            mean_rpm = float(np.mean(samples[1])) / _RPM
            load = float(samples[4, -1])
        else:
            mean_rpm = float(self._y[Y_W]) / _RPM
            load = float(self._y[Y_LOAD])
        return EngineBlock(
            t_start_ns=t_start_ns,
            t_end_ns=t_end_ns,
            cas_edge_ns=cas,
            cam_edge_ns=cam,
            displacement_start_ns=int(d_start),
            displacement_rate_hz=float(s.displacement_rate_hz),
            displacement_m=samples[2].copy(),
            load=load,
            gear=int(self._scenario.gear),
            fuel_cut=self._scenario.fuel_cut_at(t_last),
            mean_speed_rpm=mean_rpm,
            coolant_temperature_k=float(s.coolant_temperature_k),
            crank_angle_rad=samples[0].copy(),
            crank_speed_rad_s=samples[1].copy(),
            roll_torque_nm=samples[3].copy(),
        )


def simulate(
    settings: EngineSettings, *, duration_s: float, block_s: float = 0.01
) -> list[EngineBlock]:
    """Batch form: simulate ``duration_s`` in blocks of ``block_s`` from t = 0.

    Parameters
    ----------
    settings : EngineSettings
        All settings, the seed included.
    duration_s : float
        Simulated time [s], > 0.
    block_s : float, optional
        Block length [s] (the last block is cut at ``duration_s``).

    Returns
    -------
    list of EngineBlock
        Consecutive blocks tiling ``[0, duration_s)``.
    """
    if not duration_s > 0.0:
        raise ParameterError(f'duration_s = {duration_s!r} is out of range: allowed > 0 s')
    if not block_s > 0.0:
        raise ParameterError(f'block_s = {block_s!r} is out of range: allowed > 0 s')
    sim = EngineSimulator(settings)
    end_ns = round(duration_s * 1e9)
    blk_ns = max(1, round(block_s * 1e9))
    blocks = []
    t = 0
    while t < end_ns:
        t = min(t + blk_ns, end_ns)
        blocks.append(sim.advance(t))
    return blocks
