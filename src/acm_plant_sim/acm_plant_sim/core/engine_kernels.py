"""Numba kernels of the engine simulator: RK4 steps of the crank and roll, gas torque.

The inner loop of :class:`acm_plant_sim.core.engine.EngineSimulator`, written
for numba and compiled ahead of time or by the JIT
(:mod:`acm_plant_sim.core.kernels`): :func:`run_steps` integrates the states
``y`` (indices ``Y_*``) over a run of fixed steps, latching each cylinder's
cycle at its compression BDC (:func:`latch_table`) and finding the sensor
edges inside each step (:func:`acm_plant_sim.core.crank_sensors.sensor_step`).
The settings reach the kernels as the float vector ``prm`` (indices ``P_*``,
filled by the simulator). The equations are those of ``docs/engine_model.md``.
"""

from __future__ import annotations

import math

import numpy as np

from acm_plant_sim.core.crank_sensors import SF_CAM_NEXT, SF_EXTRA, SF_REV_BASE, sensor_step
from acm_plant_sim.core.kernels import entry, kernel
from acm_plant_sim.core.scenario import piecewise_constant, piecewise_linear

__all__ = [
    'N_PARAMS',
    'N_STATES',
    'P_A0',
    'P_AREA',
    'P_COV',
    'P_CROLL',
    'P_DA',
    'P_FA',
    'P_FB',
    'P_IROLL',
    'P_IVC',
    'P_J0',
    'P_JMEAN',
    'P_KI',
    'P_KP',
    'P_KROLL',
    'P_L',
    'P_LEVER',
    'P_MREC',
    'P_PCC',
    'P_PHSTD',
    'P_PIM0',
    'P_PIMD',
    'P_R',
    'P_SOB',
    'P_TAU',
    'P_WF',
    'Y_INT',
    'Y_LOAD',
    'Y_PHI',
    'Y_PHID',
    'Y_TH',
    'Y_W',
    'Y_WF1',
    'Y_WF2',
    'latch_table',
    'run_steps',
    'torque_grid',
    'wrap_local',
]

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi

#: Indices of the float parameter vector ``prm`` of the kernels.
(
    P_J0,
    P_MREC,
    P_R,
    P_L,
    P_AREA,
    P_PCC,
    P_FA,
    P_FB,
    P_KP,
    P_KI,
    P_WF,
    P_TAU,
    P_IROLL,
    P_KROLL,
    P_CROLL,
    P_LEVER,
    P_JMEAN,
    P_IVC,
    P_COV,
    P_PHSTD,
    P_SOB,
    P_A0,
    P_DA,
    P_PIM0,
    P_PIMD,
) = range(25)
N_PARAMS = 25
#: Indices of the state vector ``y``: crank angle [rad], speed [rad/s], roll [rad], roll rate
#: [rad/s], the two governor low-passes [rad/s], the governor integral [rad], charge [1].
(Y_TH, Y_W, Y_PHI, Y_PHID, Y_WF1, Y_WF2, Y_INT, Y_LOAD) = range(8)
N_STATES = 8


@entry()
def latch_table(cyl_tab, i, pm, pc, wbd, load, fac, shift, da, k_ivc):
    """Row ``i`` of ``cyl_tab``: closed-cylinder pressure of one cycle [Pa].

    Interpolates the load tables at the latched ``load`` and adds the
    combustion pressure rise scaled by ``fac`` and delayed by ``shift`` [rad].
    """
    na = pm.shape[1]
    nl1 = pm.shape[0] - 1
    v = min(max(load, 0.0), 1.0) * nl1
    m = min(int(v), nl1 - 1)
    fl = v - m
    du = shift / da
    for k in range(k_ivc, na):
        p = (1.0 - fl) * pm[m, k] + fl * pm[m + 1, k]
        w = wbd[k]
        if fac != 0.0 and w > 0.0:
            u = k - du
            j = math.floor(u)
            if j < 0:
                j = 0
                u = 0.0
            elif j > na - 2:
                j = na - 2
                u = float(na - 1)
            f = u - j
            c = (1.0 - fl) * ((1.0 - f) * pc[m, j] + f * pc[m, j + 1]) + fl * (
                (1.0 - f) * pc[m + 1, j] + f * pc[m + 1, j + 1]
            )
            p += fac * w * c
        cyl_tab[i, k] = p


@entry()
def wrap_local(a):
    """Wrap an angle to [-2 pi, 2 pi)."""
    return a - _FOUR_PI * math.floor((a + _TWO_PI) / _FOUR_PI)


@kernel(error_model='numpy', inline='always')
def _gas_torque(theta, load_now, prm, phase, cph, sph, cyl_tab):
    """Gas torque [N m], sum (ds/da)^2 [m^2] and its derivative [m^2/rad] at ``theta``."""
    r = prm[P_R]
    rod = prm[P_L]
    a0 = prm[P_A0]
    da = prm[P_DA]
    ivc = prm[P_IVC]
    na = cyl_tab.shape[1]
    p_im = prm[P_PIM0] + min(max(load_now, 0.0), 1.0) * prm[P_PIMD]
    sth = math.sin(theta)
    cth = math.cos(theta)
    tg = 0.0
    g = 0.0
    dg = 0.0
    for i in range(phase.shape[0]):
        sa = sth * cph[i] - cth * sph[i]
        ca = cth * cph[i] + sth * sph[i]
        root = math.sqrt(rod * rod - r * r * sa * sa)
        ds = r * sa * (1.0 + r * ca / root)
        d2s = (
            r * ca
            + r * r * (ca * ca - sa * sa) / root
            + r * r * r * r * sa * sa * ca * ca / (root * root * root)
        )
        g += ds * ds
        dg += 2.0 * ds * d2s
        a = wrap_local(theta - phase[i])
        if a < ivc:
            p = p_im
        else:
            u = (a - a0) / da
            k = min(math.floor(u), na - 2)
            f = u - k
            p = (1.0 - f) * cyl_tab[i, k] + f * cyl_tab[i, k + 1]
        tg += (p - prm[P_PCC]) * prm[P_AREA] * ds
    return tg, g, dg


@kernel(error_model='numpy', inline='always')
def _rhs(y, dy, prm, phase, cph, sph, cyl_tab, tgm, wt, dwt, lcmd):
    """State derivatives; returns (T_load, w', T_roll).

    ``tgm`` is the mean gas torque of the feed-forward [N m], ``wt`` and
    ``dwt`` the target speed [rad/s] and its slope [rad/s^2], ``lcmd`` the
    commanded load [1].
    """
    w = y[Y_W]
    tg, g, dg = _gas_torque(y[Y_TH], y[Y_LOAD], prm, phase, cph, sph, cyl_tab)
    err = wt - y[Y_WF2]
    tload = (
        tgm
        - (prm[P_FA] + prm[P_FB] * wt)
        - prm[P_JMEAN] * dwt
        - prm[P_KP] * err
        - prm[P_KI] * y[Y_INT]
    )
    jj = prm[P_J0] + prm[P_MREC] * g
    djj = prm[P_MREC] * dg
    wdot = (tg - tload - (prm[P_FA] + prm[P_FB] * w) - 0.5 * djj * w * w) / jj
    troll = -(prm[P_J0] * wdot + tload)
    dy[Y_TH] = w
    dy[Y_W] = wdot
    dy[Y_PHI] = y[Y_PHID]
    dy[Y_PHID] = (troll - prm[P_CROLL] * y[Y_PHID] - prm[P_KROLL] * y[Y_PHI]) / prm[P_IROLL]
    dy[Y_WF1] = prm[P_WF] * (w - y[Y_WF1])
    dy[Y_WF2] = prm[P_WF] * (y[Y_WF1] - y[Y_WF2])
    dy[Y_INT] = err
    dy[Y_LOAD] = (lcmd - y[Y_LOAD]) / prm[P_TAU]
    return tload, wdot, troll


@entry(error_model='numpy')
def run_steps(
    n_steps,
    step0,
    t0_ns,
    h_ns,
    sps,
    y,
    prm,
    phase,
    cph,
    sph,
    cyl_tab,
    pm,
    pc,
    wbd,
    k_ivc,
    tm_mot,
    tm_comb,
    st,
    sv,
    lt,
    lv,
    ft,
    fv,
    prev_alpha,
    cyl_factor,
    normals,
    ev_base,
    ev_count,
    edge_angles,
    pitch,
    sens_f,
    sens_i,
    fault_kind,
    fault_ns,
    fault_end_ns,
    out_theta,
    out_w,
    out_x,
    out_tq,
    out_load,
    cas_step,
    cas_frac,
    cas_id,
    cam_step,
    cam_frac,
    cam_ok,
):
    """Advance ``n_steps`` RK4 steps from ``t0_ns``; fills the outputs, returns the counts.

    The scenario is read once per step at its start: the target speed and
    the load command as value and slope (exact inside a table segment), the
    fuel cut and the feed-forward mean gas torque held over the step.
    """
    h = h_ns * 1e-9
    ns = 0
    n_cas = 0
    n_cam = 0
    sob = prm[P_SOB]
    nl1 = tm_mot.shape[0] - 1
    k1 = np.empty(N_STATES)
    k2 = np.empty(N_STATES)
    k3 = np.empty(N_STATES)
    k4 = np.empty(N_STATES)
    yt = np.empty(N_STATES)
    for n in range(n_steps):
        step_ns = t0_ns + n * h_ns
        t = step_ns * 1e-9
        fuel = 1.0 - piecewise_constant(ft, fv, t)
        # -- new cycle of a cylinder at its compression BDC: latch charge and combustion --
        for i in range(phase.shape[0]):
            a = wrap_local(y[Y_TH] - phase[i])
            if prev_alpha[i] < -math.pi <= a:
                j = 2 * (ev_count[0] - ev_base)
                fac = max(cyl_factor[i] * (1.0 + prm[P_COV] * normals[j]), 0.0) * fuel
                shift = prm[P_PHSTD] * normals[j + 1]
                latch_table(cyl_tab, i, pm, pc, wbd, y[Y_LOAD], fac, shift, prm[P_DA], k_ivc)
                ev_count[0] += 1
            prev_alpha[i] = a
        # -- scenario over the step --
        wt, dwt = piecewise_linear(st, sv, t)
        lc, dlc = piecewise_linear(lt, lv, t)
        v = min(max(y[Y_LOAD], 0.0), 1.0) * nl1
        m = min(int(v), nl1 - 1)
        fl = v - m
        tgm = (
            (1.0 - fl) * tm_mot[m]
            + fl * tm_mot[m + 1]
            + fuel * ((1.0 - fl) * tm_comb[m] + fl * tm_comb[m + 1])
        )
        # -- RK4 --
        _, _, troll = _rhs(y, k1, prm, phase, cph, sph, cyl_tab, tgm, wt, dwt, lc)
        if (step0 + n) % sps == 0:
            out_theta[ns] = y[Y_TH]
            out_w[ns] = y[Y_W]
            out_x[ns] = -prm[P_LEVER] * y[Y_PHI]
            out_tq[ns] = troll
            out_load[ns] = y[Y_LOAD]
            ns += 1
        for q in range(N_STATES):
            yt[q] = y[q] + 0.5 * h * k1[q]
        _rhs(
            yt, k2, prm, phase, cph, sph, cyl_tab, tgm, wt + 0.5 * h * dwt, dwt, lc + 0.5 * h * dlc
        )
        for q in range(N_STATES):
            yt[q] = y[q] + 0.5 * h * k2[q]
        _rhs(
            yt, k3, prm, phase, cph, sph, cyl_tab, tgm, wt + 0.5 * h * dwt, dwt, lc + 0.5 * h * dlc
        )
        for q in range(N_STATES):
            yt[q] = y[q] + h * k3[q]
        _rhs(yt, k4, prm, phase, cph, sph, cyl_tab, tgm, wt + h * dwt, dwt, lc + h * dlc)
        psi0 = y[Y_TH] - sob * y[Y_PHI]
        v0 = y[Y_W] - sob * y[Y_PHID]
        for q in range(N_STATES):
            y[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])
        psi1 = y[Y_TH] - sob * y[Y_PHI]
        v1 = y[Y_W] - sob * y[Y_PHID]
        # -- sensor edges inside the step --
        n_cas, n_cam = sensor_step(
            psi0,
            v0,
            psi1,
            v1,
            h_ns,
            step_ns,
            edge_angles,
            pitch,
            sens_f,
            sens_i,
            fault_kind,
            fault_ns,
            fault_end_ns,
            cas_step,
            cas_frac,
            cas_id,
            n_cas,
            cam_step,
            cam_frac,
            cam_ok,
            n_cam,
        )
        if n_cas < 0 or n_cam < 0:
            return ns, n_cas, n_cam, n + 1
        if y[Y_TH] >= _FOUR_PI:
            y[Y_TH] -= _FOUR_PI
            sens_f[SF_REV_BASE] -= _FOUR_PI
            sens_f[SF_CAM_NEXT] -= _FOUR_PI
            sens_f[SF_EXTRA] -= _FOUR_PI
    return ns, n_cas, n_cam, n_steps


@entry()
def torque_grid(thetas, load, prm, phase, cph, sph, cyl_tab):
    """Gas torque [N m], sum (ds/da)^2 [m^2] and its slope [m^2/rad] at each of ``thetas``.

    ``thetas`` are cycle crank angles [rad], ``load`` the charge [1] of the intake strokes.
    """
    n = thetas.shape[0]
    tg = np.empty(n)
    g = np.empty(n)
    dg = np.empty(n)
    for k in range(n):
        a, b, c = _gas_torque(thetas[k], load, prm, phase, cph, sph, cyl_tab)
        tg[k] = a
        g[k] = b
        dg[k] = c
    return tg, g, dg
