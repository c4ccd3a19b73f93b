"""The mount plant's block for a real unit (:mod:`acm_plant_sim.core.hardware`), no ROS.

:func:`_run_block_unit` is the ideal block of :mod:`acm_plant_sim.core.mount_plant`
(same mount discretisation, end stops, chassis, step) with the unit's coil and
amplifier in place of the ideal ones. The amplifier's firmware is the same code and
knows the nominal values only (``l0g0``, ``r_nom``, ``kp``, ``ki``, ``vs``); the unit's
truth arrives in ``hw`` (indices ``HW_*``), its extra state in ``su`` (``SU_*``).

Per coil, with ``g`` the air gap of the step's end:

* **magnetic circuit**: the gap flux linkage of the magnetising current ``i_a`` is
  ``lambda_lin = Lambda_u i_a / (g + g_fe)`` (``Lambda_u`` the unit's pole area, ``g_fe``
  the iron and joints as an equivalent gap), limited smoothly to the saturation flux
  ``lambda_sat = N B_sat A_p``: ``lambda = lambda_lin / (1 + (lambda_lin /
  lambda_sat)^6)^(1/6)``; the force is the gap's Maxwell stress, ``lambda^2 / (2
  Lambda_u)`` per coil (Eq. 13 in the ideal limit);
* **hysteresis**: the magnetising current is ``i_a + p`` with a play ``p`` that moves
  towards ``+-i_c`` (the coercive current) with the sign of the flux change, over a flux
  change of ``L_0 i_c`` (a Dahl-type play; a loop 2 ``i_c`` wide);
* **eddy currents**: a core-loss conductance ``1 / R_fe`` across the magnetising branch
  carries ``e / R_fe`` (``e = dlambda / dt``);
* **leakage**: an inductance ``L_sigma`` in series, with the copper ``R`` and the two
  conducting switches ``2 R_sw``: ``v = (R + 2 R_sw) i + L_sigma di/dt + e``.

The step is backward Euler on these, linearised about the step's start (stiff: the
leakage branch's time constant ``L_sigma / R_fe`` is a few microseconds), with the
motional EMF from the change of gap over the step.

The **amplifier** runs its firmware once a PWM period (``nsub`` steps) on the currents
sampled at the period's start, as measured (``q(gain i + offset)``, ``q`` the ADC's LSB),
and applies the duty it computes over the next period (a one-period digital delay):
the bridge's mean voltage over a period is ``d V_bus - s(i) 2 t_d f_pwm (V_bus + V_d)``
(``d = v_cmd / V_s`` against the nominal supply, ``s`` the current's sign, linear within
the PWM ripple), the bus ``V_bus = V_s - R_supply (d_1 i_1 + d_2 i_2)``. Without PWM
(``nsub`` 1, no delay) the firmware runs every step, as in the ideal block.

Two things of the firmware concern the unit's amplifier (each on with its
:class:`~acm_plant_sim.core.mount_plant.MountSettings` switch, off for the studies of
what they buy):

* **current-sense auto-zero** (``current_sense_auto_zero``): while a coil is idle (no
  valid command or a disabled one, its reference at zero and its measured current
  brought under :data:`IDLE_CURRENT_A`: from power-up until the controller enables, and
  after a fail-safe) the firmware holds its bridge at 0 V (duty 0, the PI integrator
  cleared) instead of regulating the measurement to zero, so the true current decays to
  zero with the coil's L / R. After
  :data:`AUTO_ZERO_SETTLE_S` of idle it averages the raw readings (then the offset,
  quantised) over :data:`AUTO_ZERO_WINDOW_S` and subtracts that estimate from every
  later reading (its loops, its estimates and ``/acm/coil_sense``); each further idle
  window renews it. The residual is the ADC's rounding of the offset, within half an
  LSB (1.2 mA);
* **dead-time compensation** (``dead_time_compensation``): to the voltage its loops
  command (``v``) the firmware adds the datasheet's dead-time error and switch drops,
  ``s(i_m) 2 t_d f_pwm (V_s + V_d) + 2 R_sw i_m`` (``i_m`` the measured current, ``s``
  the plant's sign, linear within the nominal PWM ripple), and sets the duty from the
  sum. Its values are :data:`~acm_plant_sim.core.hardware.AMPLIFIER_DATASHEET`'s, never
  the unit's. Its flux estimate and ``/acm/coil_sense`` carry ``v``, the voltage it means
  the coil to get. Only an amplifier that switches (the ``pwm`` effect on) is
  compensated: the ideal amplifier of a study has no dead time.

The **flux drive** is unipolar, and its firmware keeps it so on a unit whose sensing and
copper are not the datasheet's. At zero flux the flux loop is ``R_hat i_meas`` less the
current model's correction, positive current feedback once ``R_hat`` is over the
copper's ``R`` (by more than about ``1.4 omega_c L``, 0.3 ohm): a cold coil's sensed-current
error ran away, negative, ``R_hat`` with it to its bound, and the bridge held the coil at
-3.2 to -3.4 A, 83 W of copper loss (``draw_unit(2, ambient_c=-20.0)`` after its controller
cut the force to zero flux: 0.1 dB). So in a flux window:

* a sample of zero flux (at most :data:`ZERO_FLUX_WB`) is zero current: the current loop
  holds the coil at zero (from the flux loop's voltage, bumpless), the flux estimate is
  the current model's and ``R_hat`` holds;
* ``R_hat`` learns only while the measured current is over :data:`R_ADAPT_MIN_A`;
* a coil whose measured current is under zero is never driven further down (its voltage
  at least zero), and the flux estimate is never under zero.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from acm_model.errors import ParameterError
from acm_model.params import ActuatorParams
from acm_model.temperature import copper_resistance_factor
from acm_plant_sim.core.hardware import AMPLIFIER_DATASHEET, HardwareUnit
from acm_plant_sim.core.kernels import entry, kernel

if TYPE_CHECKING:
    from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = [
    'AUTO_ZERO_SETTLE_S',
    'AUTO_ZERO_WINDOW_S',
    'HW_SIZE',
    'IDLE_CURRENT_A',
    'R_ADAPT_MIN_A',
    'SU_SIZE',
    'ZERO_FLUX_WB',
    'UnitBlock',
]

# hw: the unit's truth for one block.
HW_LAMBDA = 0  # Lambda_u [H m]
HW_IRON_GAP = 1  # g_fe [m]
HW_LEAKAGE = 2  # L_sigma [H]
HW_CORE_CONDUCTANCE = 3  # 1 / R_fe [S] (0: no eddy currents)
HW_LAMBDA_SAT = 4  # lambda_sat [Wb] (0: no saturation)
HW_COERCIVE = 5  # i_c [A]
HW_PLAY_FLUX = 6  # flux change over which the play settles [Wb]
HW_NSUB = 7  # steps per PWM period [1]
HW_DELAY = 8  # 1: one-period digital delay, 0: none
HW_DEAD = 9  # 2 t_d f_pwm [1]
HW_DIODE = 10  # V_d [V]
HW_SWITCH = 11  # 2 R_sw [ohm]
HW_SUPPLY_R = 12  # R_supply [ohm]
HW_OFFSET = 13  # and 14: current-sense offsets [A]
HW_GAIN = 15  # and 16: current-sense gains [1]
HW_LSB = 17  # current ADC resolution [A] (0: none)
HW_R = 18  # and 19: copper resistance of each coil this block [ohm]
HW_SIGN_BAND = 20  # current over which the dead-time error changes sign [A]
# The firmware's own constants (nominal, AMPLIFIER_DATASHEET; not the unit's truth):
HW_COMP = 21  # 1: dead-time and switch-drop compensation on
HW_COMP_DEAD = 22  # the datasheet's dead-time error 2 t_d f_pwm (V_s + V_d) [V]
HW_COMP_SWITCH = 23  # the datasheet's two switches 2 R_sw [ohm]
HW_COMP_BAND = 24  # measured current over which the compensation changes sign [A]
HW_ZERO = 25  # 1: current-sense auto-zero on
HW_ZERO_SETTLE = 26  # firmware periods idle before the auto-zero averages [1]
HW_ZERO_WINDOW = 27  # firmware periods the auto-zero averages over [1]
HW_SIZE = 28

#: The auto-zero's wait for the idle coil current to decay (L / R about 4.5 ms) [s].
AUTO_ZERO_SETTLE_S = 0.020
#: The auto-zero's averaging window [s].
AUTO_ZERO_WINDOW_S = 0.030
#: Measured current under which a flux window's firmware holds its resistance estimate:
#: near zero current the flux mismatch says nothing about the resistance (a sense offset's
#: residual and the bridge's error dominate it) [A].
R_ADAPT_MIN_A = 0.1
#: A flux window's flux linkage at or under which the firmware holds the coil's current
#: at zero rather than its flux (0.06 mA at the nominal gap) [Wb].
ZERO_FLUX_WB = 1e-6
#: Measured current under which a coil without a command goes idle (its loop first brings
#: it there) [A].
IDLE_CURRENT_A = 0.1

# su: the unit's state between blocks.
SU_IA = 0  # and 1: anhysteretic magnetising currents [A]
SU_PLAY = 2  # and 3: hysteresis plays [A]
SU_LAMBDA = 4  # and 5: gap flux linkages [Wb]
SU_APPLIED = 6  # and 7: firmware voltage applied over the present period [V]
SU_PENDING = 8  # and 9: firmware voltage for the next period [V]
SU_BRIDGE = 10  # and 11: bridge mean voltage over the present period [V]
SU_PHASE = 12  # step within the PWM period
SU_SATURATED = 13  # 1 while the firmware's voltage is at its limit
SU_BUS = 14  # bus voltage of the present period [V]
SU_ZERO = 15  # and 16: the firmware's current-sense offset estimates [A]
SU_ZSUM = 17  # and 18: the auto-zero's sum of raw readings in its window [A]
SU_ZN = 19  # and 20: readings in the window
SU_IDLE = 21  # and 22: firmware periods idle (bridge at 0 V, no command)
SU_PENDING_DUTY = 23  # and 24: duty voltage (with compensation) for the next period [V]
SU_SIZE = 25


@kernel()
def _gap_flux(ia, g, lam_c, g_fe, lam_sat):
    """Gap flux linkage [Wb] of the magnetising current ``ia`` at gap ``g``, and d/d ia."""
    den = g + g_fe
    lin = lam_c * ia / den
    if lam_sat > 0.0:
        q = lin / lam_sat
        q2 = q * q
        q6 = q2 * q2 * q2
        f = (1.0 + q6) ** (-1.0 / 6.0)
        return lin * f, lam_c / den * f / (1.0 + q6)
    return lin, lam_c / den


@kernel()
def _unit_coil_step(i, ia, p, lam_old, v, g, dt, r, lsig, gfe, lam_c, g_fe, lam_sat, ic, lam_w):
    """One backward-Euler step of a unit's coil: new (i, i_a, play, lambda)."""
    lam_s, lm = _gap_flux(ia, g, lam_c, g_fe, lam_sat)
    d0 = lam_s - lam_old  # motional part: the gap changed at the old current
    ls = lsig + dt * r
    b = 1.0 + gfe * lm / dt
    delta = (lsig * i + dt * v - d0 - ls * (ia + p + gfe * d0 / dt)) / (ls * b + lm)
    ia_new = ia + delta
    lam_new, _ = _gap_flux(ia_new, g, lam_c, g_fe, lam_sat)
    dlam = lam_new - lam_old
    i_new = ia_new + p + gfe * dlam / dt
    if ic > 0.0 and dlam != 0.0:
        target = ic if dlam > 0.0 else -ic
        p += (target - p) * min(abs(dlam) / lam_w, 1.0)
    return i_new, ia_new, p, lam_new


@kernel()
def _sense(i, gain, offset, lsb):
    m = gain * i + offset
    if lsb > 0.0:
        m = lsb * math.floor(m / lsb + 0.5)
    return m


@entry()
def _run_block_unit(
    n,
    dt,
    ad,
    bd,
    bd1,
    c,
    d,
    z,
    st,
    su,
    hw,
    x_in,
    ref1,
    ref2,
    vff1,
    vff2,
    valid,
    fmode,
    fl1,
    fl2,
    fd1,
    fd2,
    gp1,
    gp2,
    disabled,
    g0,
    gmin,
    l0g0,
    vs,
    imax,
    kp,
    ki,
    ramp_rate,
    car_a,
    car_w,
    t0,
    travel,
    chassis_dyn,
    m_ch,
    k_ch,
    c_ch,
    kflux,
    wn,
    r_nom,
    out_fy,
    out_fx,
    out_xr,
    out_fc,
    out_i1,
    out_i2,
    out_v1,
    out_v2,
    out_y,
    acc,
):
    # st: as the ideal block's; acc: [sum i1^2, sum i2^2, lowest bus voltage]
    nfs = 0
    nsat = 0
    nstop = 0
    nflux = 0
    w = np.empty(6)
    u = np.empty(4)
    du = np.zeros(4)
    znew = np.empty(4)
    lam_c = hw[HW_LAMBDA]
    g_fe = hw[HW_IRON_GAP]
    lsig = hw[HW_LEAKAGE]
    gfe = hw[HW_CORE_CONDUCTANCE]
    lam_sat = hw[HW_LAMBDA_SAT]
    ic = hw[HW_COERCIVE]
    lam_w = hw[HW_PLAY_FLUX]
    nsub = int(hw[HW_NSUB])
    delay = hw[HW_DELAY] > 0.0
    kdead = hw[HW_DEAD]
    vd = hw[HW_DIODE]
    rsw = hw[HW_SWITCH]
    rsup = hw[HW_SUPPLY_R]
    lsb = hw[HW_LSB]
    band = hw[HW_SIGN_BAND]
    comp = hw[HW_COMP] > 0.0
    vdead_n = hw[HW_COMP_DEAD]
    rsw_n = hw[HW_COMP_SWITCH]
    band_n = hw[HW_COMP_BAND]
    zero = hw[HW_ZERO] > 0.0
    zsettle = hw[HW_ZERO_SETTLE]
    zwindow = hw[HW_ZERO_WINDOW]
    rc1 = hw[HW_R] + rsw
    rc2 = hw[HW_R + 1] + rsw
    dtf = dt * nsub  # the firmware's period
    phase = int(su[SU_PHASE])
    sat_any = su[SU_SATURATED] > 0.0
    vbus_min = acc[2]
    v1 = su[SU_APPLIED]
    v2 = su[SU_APPLIED + 1]
    for k in range(n):
        i1 = st[0]
        i2 = st[1]
        y = st[6]
        vy = st[7]
        xr = z[0] - y
        raw1 = _sense(i1, hw[HW_GAIN], hw[HW_OFFSET], lsb)
        raw2 = _sense(i2, hw[HW_GAIN + 1], hw[HW_OFFSET + 1], lsb)
        im1 = raw1 - su[SU_ZERO]
        im2 = raw2 - su[SU_ZERO + 1]
        flux = valid[k] and fmode[k]
        if flux:
            nflux += 1
        elif not valid[k]:
            nfs += 1
        if phase == 0:
            # -- the firmware, once a period (as the ideal block's, at its period) --
            if flux:
                r1 = min(max(im1, 0.0), imax)
                r2 = min(max(im2, 0.0), imax)
                f1 = 0.0
                f2 = 0.0
            elif valid[k]:
                r1 = min(max(ref1[k], 0.0), imax)
                r2 = min(max(ref2[k], 0.0), imax)
                f1 = vff1[k]
                f2 = vff2[k]
            else:
                r1 = max(st[4] - ramp_rate * dtf, 0.0)
                r2 = max(st[5] - ramp_rate * dtf, 0.0)
                f1 = 0.0
                f2 = 0.0
            st[4] = r1
            st[5] = r2
            # idle (auto-zero): no command or a disabled one, the reference at zero, and
            # the measured current brought under IDLE_CURRENT_A: the bridge at 0 V
            off = disabled[k] or not valid[k]
            quiet1 = su[SU_IDLE] > 0.0 or abs(im1) < IDLE_CURRENT_A
            quiet2 = su[SU_IDLE + 1] > 0.0 or abs(im2) < IDLE_CURRENT_A
            idle1 = zero and off and r1 == 0.0 and quiet1
            idle2 = zero and off and r2 == 0.0 and quiet2
            if car_a > 0.0 and (r1 > 0.0 or valid[k]):
                r1 += car_a * math.sin(car_w * (t0 + k * dt))
            if car_a > 0.0 and (r2 > 0.0 or valid[k]):
                r2 += car_a * math.sin(car_w * (t0 + k * dt))
            if flux:
                # A sample of zero flux is zero current: the current loop holds the coil
                # at zero (from the flux loop's last voltage, bumpless). The flux loop there
                # would be R_hat i_meas less the current model's correction, positive
                # current feedback when R_hat is over the copper's R: with a sensed-current
                # error a cold coil's current ran away (negative, R_hat with it to its bound).
                if fl1[k] > ZERO_FLUX_WB:
                    c1 = st[14] * im1 + fd1[k] + kflux * (fl1[k] - st[8])
                    st[2] = st[14] * im1
                    e1 = 0.0
                else:
                    e1 = -im1
                    c1 = kp * e1 + st[2]
                if fl2[k] > ZERO_FLUX_WB:
                    c2 = st[15] * im2 + fd2[k] + kflux * (fl2[k] - st[9])
                    st[3] = st[15] * im2
                    e2 = 0.0
                else:
                    e2 = -im2
                    c2 = kp * e2 + st[3]
                # The flux drive is unipolar: a coil whose measured current is under zero
                # is never driven further down.
                if im1 < 0.0:
                    c1 = max(c1, 0.0)
                if im2 < 0.0:
                    c2 = max(c2, 0.0)
            else:
                e1 = r1 - im1
                e2 = r2 - im2
                c1 = f1 + kp * e1 + st[2]
                c2 = f2 + kp * e2 + st[3]
            sat1 = c1 > vs or c1 < -vs
            sat2 = c2 > vs or c2 < -vs
            if im1 > imax:
                c1 = -vs
                sat1 = True
            if im2 > imax:
                c2 = -vs
                sat2 = True
            c1 = min(max(c1, -vs), vs)
            c2 = min(max(c2, -vs), vs)
            if idle1:
                c1 = 0.0
                sat1 = False
                e1 = 0.0
                st[2] = 0.0
            if idle2:
                c2 = 0.0
                sat2 = False
                e2 = 0.0
                st[3] = 0.0
            # the duty: the commanded voltage plus the datasheet's dead time and drops
            u1 = c1
            u2 = c2
            if comp:
                if not idle1:
                    u1 += min(max(im1 / band_n, -1.0), 1.0) * vdead_n + rsw_n * im1
                if not idle2:
                    u2 += min(max(im2 / band_n, -1.0), 1.0) * vdead_n + rsw_n * im2
                if u1 > vs or u1 < -vs:
                    sat1 = True
                if u2 > vs or u2 < -vs:
                    sat2 = True
                u1 = min(max(u1, -vs), vs)
                u2 = min(max(u2, -vs), vs)
            if not sat1:
                st[2] += ki * e1 * dtf
            if not sat2:
                st[3] += ki * e2 * dtf
            sat_any = sat1 or sat2
            if delay:
                v1 = su[SU_PENDING]
                v2 = su[SU_PENDING + 1]
                w1 = su[SU_PENDING_DUTY]
                w2 = su[SU_PENDING_DUTY + 1]
                su[SU_PENDING] = c1
                su[SU_PENDING + 1] = c2
                su[SU_PENDING_DUTY] = u1
                su[SU_PENDING_DUTY + 1] = u2
            else:
                v1 = c1
                v2 = c2
                w1 = u1
                w2 = u2
            # the auto-zero: raw readings of an idle coil whose current has decayed
            if zero:
                for j in range(2):
                    if idle1 if j == 0 else idle2:
                        su[SU_IDLE + j] += 1.0
                        if su[SU_IDLE + j] > zsettle:
                            su[SU_ZSUM + j] += raw1 if j == 0 else raw2
                            su[SU_ZN + j] += 1.0
                            if su[SU_ZN + j] >= zwindow:
                                su[SU_ZERO + j] = su[SU_ZSUM + j] / su[SU_ZN + j]
                                su[SU_ZSUM + j] = 0.0
                                su[SU_ZN + j] = 0.0
                    else:
                        su[SU_IDLE + j] = 0.0
                        su[SU_ZSUM + j] = 0.0
                        su[SU_ZN + j] = 0.0
            # the flux and resistance estimates, over the period with what it applies
            e1 = l0g0 * im1 / gp1[k] - st[8]
            e2 = l0g0 * im2 / gp2[k] - st[9]
            st[8] += (v1 - st[14] * im1) * dtf + 1.4 * wn * dtf * e1
            st[9] += (v2 - st[15] * im2) * dtf + 1.4 * wn * dtf * e2
            st[12] += wn * dtf * (im1 - st[12])
            st[13] += wn * dtf * (im2 - st[13])
            if flux:
                # R_hat learns only while the coil is driven by its flux loop and carries
                # a current that tells of its resistance; at zero flux the flux estimate
                # is the current model's (the flux of the current it holds at zero)
                if fl1[k] > ZERO_FLUX_WB:
                    if im1 > R_ADAPT_MIN_A:
                        st[14] -= wn * wn / max(st[12], 0.3) * e1 * dtf
                else:
                    st[8] = l0g0 * im1 / gp1[k]
                if fl2[k] > ZERO_FLUX_WB:
                    if im2 > R_ADAPT_MIN_A:
                        st[15] -= wn * wn / max(st[13], 0.3) * e2 * dtf
                else:
                    st[9] = l0g0 * im2 / gp2[k]
                st[14] = min(max(st[14], 0.5 * r_nom), 2.0 * r_nom)
                st[15] = min(max(st[15], 0.5 * r_nom), 2.0 * r_nom)
                # the flux drive plans unipolar flux: its estimate is never under zero
                st[8] = max(st[8], 0.0)
                st[9] = max(st[9], 0.0)
            # -- the bridge over the period: duty on the nominal supply, the bus sagging
            # with the supply current, the dead time against the current's sign --
            d1 = w1 / vs
            d2 = w2 / vs
            vbus = vs - rsup * (d1 * i1 + d2 * i2)
            vbus_min = min(vbus_min, vbus)
            s1 = min(max(i1 / band, -1.0), 1.0) if band > 0.0 else 0.0
            s2 = min(max(i2 / band, -1.0), 1.0) if band > 0.0 else 0.0
            su[SU_BRIDGE] = d1 * vbus - s1 * kdead * (vbus + vd)
            su[SU_BRIDGE + 1] = d2 * vbus - s2 * kdead * (vbus + vd)
            su[SU_BUS] = vbus
        phase += 1
        if phase >= nsub:
            phase = 0
        if sat_any:
            nsat += 1
        # -- actuator force: the gaps' Maxwell stress from the flux of this step --
        lam1 = su[SU_LAMBDA]
        lam2 = su[SU_LAMBDA + 1]
        fc = (lam1 * lam1 - lam2 * lam2) / (2.0 * lam_c)
        # -- end stops and the mount, as the ideal block --
        u[0] = x_in[k]
        u[1] = y
        u[2] = vy
        u[3] = fc
        du[0] = x_in[k + 1] - x_in[k]
        xr_next = -y
        for b in range(4):
            xr_next += ad[0, b] * z[b] + bd[0, b] * u[b] + bd1[0, b] * du[b]
        if xr_next > travel:
            u[3] = fc + (travel - xr_next) / bd[0, 3]
            nstop += 1
        elif xr_next < -travel:
            u[3] = fc + (-travel - xr_next) / bd[0, 3]
            nstop += 1
        for a in range(6):
            acc_a = 0.0
            for b in range(4):
                acc_a += c[a, b] * z[b] + d[a, b] * u[b]
            w[a] = acc_a
        for a in range(4):
            acc_a = 0.0
            for b in range(4):
                acc_a += ad[a, b] * z[b] + bd[a, b] * u[b] + bd1[a, b] * du[b]
            znew[a] = acc_a
        for a in range(4):
            z[a] = znew[a]
        # -- the unit's coils over the step, at the gaps of its end --
        xr_end = z[0] - y
        g1 = max(g0 - xr_end, gmin)
        g2 = max(g0 + xr_end, gmin)
        st[0], su[SU_IA], su[SU_PLAY], su[SU_LAMBDA] = _unit_coil_step(
            i1, su[SU_IA], su[SU_PLAY], lam1, su[SU_BRIDGE], g1, dt, rc1, lsig, gfe,
            lam_c, g_fe, lam_sat, ic, lam_w,
        )  # fmt: skip
        st[1], su[SU_IA + 1], su[SU_PLAY + 1], su[SU_LAMBDA + 1] = _unit_coil_step(
            i2, su[SU_IA + 1], su[SU_PLAY + 1], lam2, su[SU_BRIDGE + 1], g2, dt, rc2, lsig,
            gfe, lam_c, g_fe, lam_sat, ic, lam_w,
        )  # fmt: skip
        acc[0] += i1 * i1
        acc[1] += i2 * i2
        # -- chassis --
        fy = w[1]
        if chassis_dyn:
            acc_y = (fy - k_ch * y - c_ch * vy) / m_ch
            vy_new = vy + acc_y * dt
            st[6] = y + vy_new * dt
            st[7] = vy_new
        out_fy[k] = fy
        out_fx[k] = w[0]
        out_xr[k] = xr
        out_fc[k] = fc
        out_i1[k] = im1
        out_i2[k] = im2
        out_v1[k] = v1
        out_v2[k] = v2
        out_y[k] = y
    su[SU_APPLIED] = v1
    su[SU_APPLIED + 1] = v2
    su[SU_PHASE] = phase
    su[SU_SATURATED] = 1.0 if sat_any else 0.0
    acc[2] = vbus_min
    return nfs, nsat, nstop, nflux


class UnitBlock:
    """A unit's constants (``hw``), state (``su``) and copper temperature, for
    :class:`~acm_plant_sim.core.mount_plant.MountPlant`, which runs its blocks with
    :meth:`run`.

    Parameters
    ----------
    unit : HardwareUnit
        The unit.
    settings : MountSettings
        The plant's settings (supply, integration step).
    nominal, true : ActuatorParams
        The datasheet actuator (the firmware's) and the unit's (its pole area).
    dt : float
        Integration step [s].
    """

    def __init__(
        self,
        unit: HardwareUnit,
        settings: MountSettings,
        nominal: ActuatorParams,
        true: ActuatorParams,
        dt: float,
    ) -> None:
        s, nom = settings, nominal
        self.unit = unit
        co, am = unit.coil, unit.amplifier
        hw = np.zeros(HW_SIZE)
        hw[HW_LAMBDA] = true.flux_constant_h_m
        hw[HW_IRON_GAP] = co.iron_gap_m
        hw[HW_LEAKAGE] = co.leakage_inductance_h
        hw[HW_CORE_CONDUCTANCE] = 1.0 / co.core_loss_resistance_ohm
        if math.isfinite(co.saturation_flux_density_t):
            hw[HW_LAMBDA_SAT] = (
                true.coil_turns * co.saturation_flux_density_t * (true.pole_area_m2)
            )
        hw[HW_COERCIVE] = co.coercive_current_a
        hw[HW_PLAY_FLUX] = max(true.coil_inductance_h * co.coercive_current_a, 1e-12)
        nsub, delay = 1, 0.0
        if am.pwm_frequency_hz > 0.0:
            per = 1.0 / (am.pwm_frequency_hz * dt)
            nsub, delay = round(per), 1.0
            if abs(per - nsub) > 1e-6 or nsub < 1:
                raise ParameterError(
                    f'pwm_frequency_hz = {am.pwm_frequency_hz:g} is not a whole number of '
                    f'integration steps ({s.integration_rate_hz:g} Hz)'
                )
            # The dead-time error changes sign within the PWM ripple (half its peak-peak).
            hw[HW_SIGN_BAND] = s.supply_voltage_v / (
                8.0 * nom.coil_inductance_h * am.pwm_frequency_hz
            )
        hw[HW_NSUB] = nsub
        hw[HW_DELAY] = delay
        hw[HW_DEAD] = 2.0 * am.dead_time_s * am.pwm_frequency_hz
        hw[HW_DIODE] = am.diode_drop_v
        hw[HW_SWITCH] = 2.0 * am.switch_resistance_ohm
        hw[HW_SUPPLY_R] = am.supply_resistance_ohm
        for j in range(2):
            hw[HW_OFFSET + j] = am.current_sense_offset_a[j] + s.current_sense_offset_a
            hw[HW_GAIN + j] = am.current_sense_gain[j]
        hw[HW_LSB] = am.current_sense_lsb_a
        # The firmware's constants: the datasheet's, never the unit's (``am``).
        ds = AMPLIFIER_DATASHEET
        if s.dead_time_compensation and am.pwm_frequency_hz > 0.0:
            hw[HW_COMP] = 1.0
            hw[HW_COMP_DEAD] = ds.dead_time_voltage_v(s.supply_voltage_v)
            hw[HW_COMP_SWITCH] = 2.0 * ds.switch_resistance_ohm
            hw[HW_COMP_BAND] = s.supply_voltage_v / (
                8.0 * nom.coil_inductance_h * ds.pwm_frequency_hz
            )
        if s.current_sense_auto_zero:
            f_fw = 1.0 / (nsub * dt)  # the firmware's own rate
            hw[HW_ZERO] = 1.0
            hw[HW_ZERO_SETTLE] = round(AUTO_ZERO_SETTLE_S * f_fw)
            hw[HW_ZERO_WINDOW] = round(AUTO_ZERO_WINDOW_S * f_fw)
        self.hw = hw
        #: The unit's state between blocks (``SU_*``).
        self.su = np.zeros(SU_SIZE)
        self.r20 = unit.resistance_20c_ohm(true)
        t0 = unit.initial_copper_c
        self.copper_c = [t0, t0]

    @property
    def current_sense_zero_a(self) -> tuple[float, float]:
        """The firmware's estimate of each coil's current-sense offset [A] (its
        auto-zero's; 0 before the first idle window or without the auto-zero)."""
        return (float(self.su[SU_ZERO]), float(self.su[SU_ZERO + 1]))

    @property
    def copper_temperature_c(self) -> tuple[float, float]:
        """Each coil's copper temperature [degC] (NaN without the thermal effect)."""
        if not self.unit.thermal.enabled:
            return (math.nan, math.nan)
        return (float(self.copper_c[0]), float(self.copper_c[1]))

    def resistance_ohm(self, drift: float) -> tuple[float, float]:
        """Each coil's copper resistance now, times ``drift`` [ohm]."""
        f = copper_resistance_factor
        return (
            self.r20[0] * f(self.copper_c[0]) * drift,
            self.r20[1] * f(self.copper_c[1]) * drift,
        )

    def run(self, plant: MountPlant, start_ns, end_ns, x_in, sched, disabled, out, r_ohm):
        """One block of ``plant`` with this unit, each coil's copper at ``r_ohm`` (``disabled``:
        the steps a disabled command holds, :meth:`CommandSchedule.disabled`); then the
        copper's thermal RC over the block. Returns the step counts, the copper loss [W]
        and the lowest bus voltage [V]."""
        s, nom, hw = plant.settings, plant.firmware_actuator, self.hw
        n = len(x_in) - 1
        fixed = s.chassis == 'fixed'
        ref1, ref2, vff1, vff2, valid, fmode, fl1, fl2, fd1, fd2, gp1, gp2 = sched
        r1, r2 = r_ohm
        hw[HW_R] = r1
        hw[HW_R + 1] = r2
        acc = np.array([0.0, 0.0, math.inf])
        nfs, nsat, nstop, nflux = _run_block_unit(
            n,
            plant.dt,
            plant._dm.ad,
            plant._dm.bd,
            plant._dm.bd1,
            plant._dm.c,
            plant._dm.d,
            plant.z,
            plant.st,
            self.su,
            hw,
            x_in,
            ref1,
            ref2,
            vff1,
            vff2,
            valid,
            fmode,
            fl1,
            fl2,
            fd1,
            fd2,
            gp1,
            gp2,
            disabled,
            plant.actuator.nominal_gap_m,
            plant.actuator.min_gap_m,
            nom.flux_constant_h_m,
            s.supply_voltage_v,
            nom.max_current_a,
            plant.kp,
            plant.ki,
            nom.max_current_a / s.failsafe_ramp_s,
            s.carrier_amplitude_a if s.carrier_frequency_hz > 0 else 0.0,
            2 * math.pi * s.carrier_frequency_hz,
            start_ns * 1e-9,
            plant.actuator.travel_m,
            not fixed,
            s.chassis_mass_kg,
            plant._k_ch,
            plant._c_ch,
            plant.kflux,
            2 * math.pi * s.flux_correction_hz,
            nom.coil_resistance_ohm,
            *out,
            acc,
        )
        p1, p2 = r1 * acc[0] / n, r2 * acc[1] / n
        th = self.unit.thermal
        if th.enabled and th.thermal_resistance_k_per_w > 0.0:
            # Exact for the block's mean loss: T -> T_amb + R_th P with tau = R_th C.
            tau = th.thermal_resistance_k_per_w * th.thermal_capacitance_j_per_k
            decay = math.exp(-(end_ns - start_ns) * 1e-9 / tau)
            for j, p in enumerate((p1, p2)):
                final = self.unit.ambient_c + th.thermal_resistance_k_per_w * p
                self.copper_c[j] = final + (self.copper_c[j] - final) * decay
        return (nfs, nsat, nstop, nflux), p1 + p2, float(acc[2])
