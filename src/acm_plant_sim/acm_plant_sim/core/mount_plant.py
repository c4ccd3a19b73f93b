"""The simulated ACM: hydraulic mount, two-coil actuator, coil amplifier, lab sensors.

Physics comes from :mod:`acm_model` (one model, one place): the linear mount
of Eqs. 1-6 as its exact discretisation (:class:`acm_model.mount.DiscreteMount`,
first-order hold on the displacements, zero-order hold on the actuator force),
the actuator force of Eq. 13 (:func:`acm_model.actuator.maxwell_force_scalar`,
compiled here with numba) with the runner displacement of the current step,
and the energy-consistent coil of :mod:`acm_model.actuator` (``lambda =
Lambda i / g``, ``L(g) = Lambda / g``). This module adds what only a simulator
needs:

* the **coil amplifier**, an H-bridge limited to +-V_supply with two ways to
  drive each coil, chosen by each command window:

  - **current** windows: a digital PI current loop at the integration rate
    with optional voltage feed-forward and a current limit of I_max on the
    reference;
  - **flux** windows: the amplifier holds the coil's flux linkage. It knows
    the flux without a sensor, integrating its own ``v - R_hat i_meas`` per
    step. Integration alone drifts (the coil's R warms, the current sense
    has an offset), so the estimate is corrected towards the current model
    ``Lambda i_meas / g_plan`` with a proportional leak, and the same
    mismatch adapts ``R_hat`` (integral action): a second-order correction
    at ``flux_correction_hz`` (2 Hz, damping 0.7). The gap of that current
    model is the one the window plans (``Lambda i_plan / lambda_ref``, its
    planned currents and fluxes): the runner's motion correlates with the
    current, and the nominal gap would bias the mean flux high at the idle
    force. Below the correction's frequency the amplifier follows the
    planned currents, above it
    the fluxes. The loop is ``v = R_hat i_meas + dlambda_ref/dt
    + K (lambda_ref - lambda_hat)`` with ``K = 2 pi flux_loop_bandwidth_hz``,
    the reference interpolated linearly between command samples. A coil
    current beyond I_max drives -V_supply;

  the coil current is integrated exactly over each step for the held
  voltage (``L di/dt = v - (R + dL/dt) i``, so the motional EMF of the moving
  runner is included), with the coil's true resistance (which may drift,
  ``coil_resistance_drift``) and a current sense offset
  (``current_sense_offset_a``) the amplifier does not know;
* an optional **carrier** added to each coil's current reference (a small
  sine at a few kHz), so the inductance and from it the gap can be measured
  from the amplifier's own voltage and current (Eq. 26);
* **end stops**: the pole faces (with a shim of ``min_gap``) stop the runner
  at ``+-(g_0 - min_gap)``: a hard, inelastic contact solved exactly per step
  (the contact force is whatever lands the runner on the stop), so a runner
  that snaps to a pole under too much bias stays there, as a real one does;
* the **fail-safe**: where no valid command covers a step, the current
  reference ramps to zero from the present current at ``I_max /
  failsafe_ramp_s`` (4 A to 0 in 10 ms by default, so the coil current is
  zero well within 20 ms), in either drive;
* the **chassis**: fixed (the paper's exciter test) or a mass-spring-damper
  moved by the transmitted force;
* a **unit** of real hardware (:class:`~acm_plant_sim.core.hardware.HardwareUnit`,
  ``MountPlant(..., unit=...)``) as the truth: the plant builds its own mount and
  actuator from the nominal ones through the unit and integrates the unit's coil
  (iron gap, saturation, leakage, eddy currents, hysteresis), amplifier (PWM with dead
  time and drops, bus sag, current-sense offset, gain and LSB) and copper temperature
  (:mod:`acm_plant_sim.core.hardware_kernel`); the amplifier's firmware keeps the
  nominal values, zeroes its current sensing while idle (``current_sense_auto_zero``)
  and compensates the datasheet's dead time and switch drops
  (``dead_time_compensation``). A unit whose coil, amplifier and copper are ideal runs
  the ideal block (with the unit's mount), bit for bit.

Time is integer nanoseconds. The integration step must divide the block.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from acm_model.actuator import maxwell_force_scalar
from acm_model.amplifier import current_loop_gains
from acm_model.errors import ParameterError
from acm_model.mount import INPUTS, DiscreteMount
from acm_model.params import ActuatorParams, MountParams
from acm_plant_sim.core import hardware_kernel as hk
from acm_plant_sim.core.command_schedule import CommandSchedule
from acm_plant_sim.core.hardware import AmplifierTruth, CoilTruth, HardwareUnit
from acm_plant_sim.core.kernels import entry, kernel
from acm_plant_sim.core.mount_settings import MountSettings

__all__ = ['CommandSchedule', 'MountBlock', 'MountPlant', 'MountSettings', 'resample_linear']

_force = kernel()(maxwell_force_scalar)


@dataclass(frozen=True)
class MountBlock:
    """Outputs of one block, sampled at ``rate_hz`` from ``start_ns``.

    Forces, displacements and currents are the values at the sample times;
    the coil voltages are the mean terminal voltage over each sample period
    (what an integrating sense ADC of the H-bridge reads), so that voltage
    and current samples obey the coil equation over the period when the
    integration runs faster than the output. With a unit's block the currents are
    what the amplifier measures (the unit's offset, gain and LSB, less its auto-zero's
    estimate) and the voltages what it commands (duty times its nominal supply, less
    its dead-time compensation): it does not see its bridge's dead time, drops and bus
    sag.
    """

    start_ns: int
    rate_hz: float
    transmitted_force_n: np.ndarray  # F_y, chassis side (load cell) [N]
    engine_force_n: np.ndarray  # F_x, force on the engine [N]
    runner_displacement_m: np.ndarray  # x_r relative to the base [m]
    actuator_force_n: np.ndarray  # f_c, Eq. 13 (magnetic force only) [N]
    current_1_a: np.ndarray
    current_2_a: np.ndarray
    voltage_1_v: np.ndarray
    voltage_2_v: np.ndarray
    chassis_displacement_m: np.ndarray  # y [m]
    failsafe_steps: int  # steps of the block without a valid command
    voltage_saturated_steps: int  # steps with a coil voltage at the supply limit
    end_stop_steps: int  # steps with the runner on an end stop
    flux_steps: int = 0  # steps driven by a flux window
    resistance_estimate_ohm: tuple = (math.nan, math.nan)  # the amplifier's R_hat per coil
    #: Each coil's copper at the block's end [degC] (NaN: the copper has no temperature,
    #: the ideal plant or a unit without the thermal effect).
    copper_temperature_c: tuple = (math.nan, math.nan)
    #: Both coils' copper loss over the block, ``R i^2`` of the true currents [W].
    copper_loss_w: float = math.nan
    #: Lowest bus voltage at the bridge over the block [V] (the supply when ideal).
    bus_voltage_min_v: float = math.nan


@entry()
def _run_block(
    n,
    dt,
    ad,
    bd,
    bd1,
    c,
    d,
    z,
    st,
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
    km,
    g0,
    gmin,
    l0g0,
    r_coil,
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
    r_true,
    i_off,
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
):
    # st: [i1, i2, int1, int2, ref_last1, ref_last2, y, vy,
    #      lam_hat1, lam_hat2, (unused), (unused), ibar1, ibar2, r_hat1, r_hat2]
    nfs = 0
    nsat = 0
    nstop = 0
    nflux = 0
    w = np.empty(6)
    u = np.empty(4)
    du = np.zeros(4)
    znew = np.empty(4)
    for k in range(n):
        i1 = st[0]
        i2 = st[1]
        y = st[6]
        vy = st[7]
        xr = z[0] - y
        vr = z[2] - vy
        im1 = i1 + i_off
        im2 = i2 + i_off
        flux = valid[k] and fmode[k]
        # -- amplifier references (fail-safe ramp without a valid command) --
        if flux:
            # Flux windows: the fail-safe starts from the present current, and the PI
            # integrators hold the resistive voltage, so a hand-over to the current loop
            # does not kick.
            r1 = min(max(im1, 0.0), imax)
            r2 = min(max(im2, 0.0), imax)
            f1 = 0.0
            f2 = 0.0
            nflux += 1
        elif valid[k]:
            r1 = min(max(ref1[k], 0.0), imax)
            r2 = min(max(ref2[k], 0.0), imax)
            f1 = vff1[k]
            f2 = vff2[k]
        else:
            r1 = max(st[4] - ramp_rate * dt, 0.0)
            r2 = max(st[5] - ramp_rate * dt, 0.0)
            f1 = 0.0
            f2 = 0.0
            nfs += 1
        st[4] = r1
        st[5] = r2
        if car_a > 0.0 and (r1 > 0.0 or valid[k]):
            r1 += car_a * math.sin(car_w * (t0 + k * dt))
        if car_a > 0.0 and (r2 > 0.0 or valid[k]):
            r2 += car_a * math.sin(car_w * (t0 + k * dt))
        # -- PI current loops with feed-forward, or the flux loops; H-bridge +-vs --
        if flux:
            v1 = st[14] * im1 + fd1[k] + kflux * (fl1[k] - st[8])
            v2 = st[15] * im2 + fd2[k] + kflux * (fl2[k] - st[9])
            st[2] = st[14] * im1
            st[3] = st[15] * im2
            e1 = 0.0
            e2 = 0.0
        else:
            if r1 == 0.0 and r2 == 0.0 and f1 == 0.0 and f2 == 0.0:
                # Zero current asked of both coils (a disabled command, the end of the
                # fail-safe ramp): the integrators hold nothing, or the resistive voltage
                # they held for the last current drives a 1 ms tail through zero.
                st[2] = 0.0
                st[3] = 0.0
            e1 = r1 - im1
            e2 = r2 - im2
            v1 = f1 + kp * e1 + st[2]
            v2 = f2 + kp * e2 + st[3]
        sat1 = v1 > vs or v1 < -vs
        sat2 = v2 > vs or v2 < -vs
        if i1 > imax:
            v1 = -vs
            sat1 = True
        if i2 > imax:
            v2 = -vs
            sat2 = True
        v1 = min(max(v1, -vs), vs)
        v2 = min(max(v2, -vs), vs)
        if not sat1:
            st[2] += ki * e1 * dt
        if not sat2:
            st[3] += ki * e2 * dt
        if sat1 or sat2:
            nsat += 1
        # -- the amplifier's flux estimate (both drives) and, in flux windows, its
        # resistance estimate: the flux integral leaks towards the current model at the
        # planned gap (P), and the mismatch adapts R_hat (I): a second-order correction
        # at wn, so that the mean current follows the plan and R_hat the coil's R --
        e1 = l0g0 * im1 / gp1[k] - st[8]
        e2 = l0g0 * im2 / gp2[k] - st[9]
        st[8] += (v1 - st[14] * im1) * dt + 1.4 * wn * dt * e1
        st[9] += (v2 - st[15] * im2) * dt + 1.4 * wn * dt * e2
        st[12] += wn * dt * (im1 - st[12])
        st[13] += wn * dt * (im2 - st[13])
        if flux:
            st[14] -= wn * wn / max(st[12], 0.3) * e1 * dt
            st[15] -= wn * wn / max(st[13], 0.3) * e2 * dt
            st[14] = min(max(st[14], 0.5 * r_nom), 2.0 * r_nom)
            st[15] = min(max(st[15], 0.5 * r_nom), 2.0 * r_nom)
        # -- actuator force with the runner position of this step --
        fc = _force(km, g0, gmin, i1, i2, xr)
        # -- hard end stops (pole faces with a shim): where the runner would
        # pass the stop during the step, the net force on it (coils plus
        # contact) is the one that lands it exactly on the stop --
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
        # -- mount: outputs at the step start, then advance --
        for a in range(6):
            acc = 0.0
            for b in range(4):
                acc += c[a, b] * z[b] + d[a, b] * u[b]
            w[a] = acc
        for a in range(4):
            acc = 0.0
            for b in range(4):
                acc += ad[a, b] * z[b] + bd[a, b] * u[b] + bd1[a, b] * du[b]
            znew[a] = acc
        for a in range(4):
            z[a] = znew[a]
        # -- coil electrics, exact for the held voltage over the step --
        g1 = max(g0 - xr, gmin)
        g2 = max(g0 + xr, gmin)
        l1 = l0g0 / g1
        l2 = l0g0 / g2
        ldot1 = l0g0 / (g1 * g1) * vr  # dL1/dt = -L0g0/g1^2 * dg1/dt, dg1/dt = -vr
        ldot2 = -l0g0 / (g2 * g2) * vr
        st[0] = _coil_step(i1, v1, r_true + ldot1, l1, dt)
        st[1] = _coil_step(i2, v2, r_true + ldot2, l2, dt)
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
    return nfs, nsat, nstop, nflux


@kernel()
def _coil_step(i, v, r_eff, ind, dt):
    a = r_eff * dt / ind
    if abs(a) < 1e-9:
        return i + (v - r_eff * i) * dt / ind
    i_inf = v / r_eff
    return i_inf + (i - i_inf) * math.exp(-a)


def resample_linear(
    t_ns: np.ndarray,
    sample_start_ns: int,
    rate_hz: float,
    samples: np.ndarray,
    prev_tail: tuple[float, float] | None,
) -> np.ndarray:
    """Linear interpolation of a sampled block at times ``t_ns``.

    Before the first sample the previous block's last sample (``prev_tail``:
    time, value) is used; past the last sample the last two samples are
    extrapolated linearly (at most one sample interval).
    """
    ts = sample_start_ns + np.arange(len(samples)) * (1e9 / rate_hz)
    vals = np.asarray(samples, dtype=float)
    if prev_tail is not None:
        ts = np.concatenate(([prev_tail[0]], ts))
        vals = np.concatenate(([prev_tail[1]], vals))
    if len(ts) == 1:
        return np.full(len(t_ns), vals[0])
    out = np.interp(t_ns, ts, vals)
    beyond = t_ns > ts[-1]
    if np.any(beyond):
        slope = (vals[-1] - vals[-2]) / (ts[-1] - ts[-2])
        out[beyond] = vals[-1] + slope * (t_ns[beyond] - ts[-1])
    return out


class MountPlant:
    """The ACM simulator core: one call per block.

    Parameters
    ----------
    settings : MountSettings
        Simulator settings.
    mount : MountParams
        Mount parameters (Table 2 layout).
    actuator : ActuatorParams
        Actuator parameters (Table 3 layout).
    unit : HardwareUnit, optional
        The hardware simulated (None: the ideal model, the datasheet unit). With a unit,
        ``mount`` and ``actuator`` are the nominal values: the plant builds its own truth
        from them (:meth:`HardwareUnit.true_mount`, :meth:`HardwareUnit.true_actuator`,
        fresh objects in :attr:`mount` and :attr:`actuator`) and keeps a copy of the
        nominal actuator for the amplifier's firmware (:attr:`firmware_actuator`); the
        caller's objects are neither kept nor changed.
    """

    def __init__(
        self,
        settings: MountSettings,
        mount: MountParams,
        actuator: ActuatorParams,
        *,
        unit: HardwareUnit | None = None,
    ) -> None:
        self.settings = settings
        self.unit = unit
        if unit is None:
            self.mount = mount
            self.actuator = actuator
            #: The nominal actuator the amplifier's firmware works with.
            self.firmware_actuator = actuator
        else:
            self.mount = dataclasses.replace(unit.true_mount(mount))
            self.actuator = dataclasses.replace(unit.true_actuator(actuator))
            self.firmware_actuator = dataclasses.replace(actuator)
        actuator = self.firmware_actuator
        self.dt_ns = round(1e9 / settings.integration_rate_hz)
        if abs(self.dt_ns - 1e9 / settings.integration_rate_hz) > 1e-6:
            raise ParameterError(
                f'integration_rate_hz = {settings.integration_rate_hz:g} gives a step that is not '
                'a whole number of nanoseconds'
            )
        self.dt = self.dt_ns * 1e-9
        fixed = settings.chassis == 'fixed'
        foh = ('x', 'y', 'v_y') if fixed else ('x',)
        self._dm = DiscreteMount(self.mount, dt_s=self.dt, foh_inputs=foh)
        assert INPUTS == ('x', 'y', 'v_y', 'f_c')
        self.z = np.zeros(4)
        self.st = np.zeros(16)
        self.st[14:16] = actuator.coil_resistance_ohm
        self.schedule = CommandSchedule(
            rate_hz=settings.command_rate_hz,
            max_current_a=actuator.max_current_a,
            max_flux_wb=actuator.flux_constant_h_m
            * actuator.max_current_a
            / actuator.nominal_gap_m,
            flux_constant_h_m=actuator.flux_constant_h_m,
            gap_range_m=(actuator.min_gap_m, 2 * actuator.nominal_gap_m - actuator.min_gap_m),
            nominal_gap_m=actuator.nominal_gap_m,
            horizon_s=settings.command_horizon_s,
        )
        self.kp, self.ki = current_loop_gains(
            actuator,
            bandwidth_hz=settings.current_loop_bandwidth_hz,
            integral_hz=settings.current_loop_integral_hz,
        )
        self.kflux = 2 * math.pi * settings.flux_loop_bandwidth_hz
        self._t_first_ns: int | None = None
        self._x_tail: tuple[float, float] | None = None  # (time [ns], displacement [m])
        self.time_ns: int | None = None
        w = 2 * math.pi * settings.chassis_frequency_hz
        self._k_ch = settings.chassis_mass_kg * w * w
        self._c_ch = 2 * settings.chassis_damping_ratio * settings.chassis_mass_kg * w
        # The unit's own block when its coil, amplifier or copper is not ideal.
        self._unit: hk.UnitBlock | None = None
        if unit is not None and not (
            unit.coil == CoilTruth()
            and unit.amplifier == AmplifierTruth()
            and not unit.thermal.enabled
        ):
            self._unit = hk.UnitBlock(
                unit, settings, self.firmware_actuator, self.actuator, self.dt
            )

    @property
    def unit_block(self) -> bool:
        """True when the plant runs the unit's block (:mod:`.hardware_kernel`)."""
        return self._unit is not None

    @property
    def copper_temperature_c(self) -> tuple[float, float]:
        """Each coil's copper temperature [degC] (NaN: not modelled)."""
        if self._unit is None:
            return (math.nan, math.nan)
        return self._unit.copper_temperature_c

    def coil_resistance_ohm(self, t_ns: int) -> tuple[float, float]:
        """Each simulated coil's resistance for the block at ``t_ns`` [ohm] (the unit's
        copper at its temperature, with the drift of the settings)."""
        r = self.true_resistance_ohm(t_ns)
        if self._unit is None:
            return (r, r)
        return self._unit.resistance_ohm(r / self.actuator.coil_resistance_ohm)

    @property
    def current_sense_zero_a(self) -> tuple[float, float]:
        """The amplifier firmware's current-sense offset estimates [A] (its auto-zero's,
        with a unit's block; 0 on the ideal plant, which has no auto-zero)."""
        if self._unit is None:
            return (0.0, 0.0)
        return self._unit.current_sense_zero_a

    @property
    def coil_currents_a(self) -> tuple[float, float]:
        """Present coil currents [A]."""
        return float(self.st[0]), float(self.st[1])

    @property
    def resistance_estimate_ohm(self) -> tuple[float, float]:
        """The amplifier's present coil resistance estimates [ohm]."""
        return float(self.st[14]), float(self.st[15])

    @property
    def flux_estimate_wb(self) -> tuple[float, float]:
        """The amplifier's present flux-linkage estimates [Wb]."""
        return float(self.st[8]), float(self.st[9])

    def true_resistance_ohm(self, t_ns: int) -> float:
        """The simulated coils' resistance at ``t_ns`` (with the drift) [ohm]."""
        s = self.settings
        t0 = self._t_first_ns if self._t_first_ns is not None else t_ns
        age = max(t_ns - t0, 0) * 1e-9
        return self.actuator.coil_resistance_ohm * (
            1.0 + s.coil_resistance_drift * min(age / s.resistance_drift_time_s, 1.0)
        )

    def advance(
        self, start_ns: int, end_ns: int, *, x_start_ns: int, x_rate_hz: float, x_m: np.ndarray
    ) -> MountBlock:
        """Integrate ``[start_ns, end_ns)`` driven by engine displacement samples.

        Parameters
        ----------
        start_ns, end_ns : int
            The block [ns]; its length must be a whole number of steps.
        x_start_ns : int
            Time of ``x_m[0]`` [ns].
        x_rate_hz : float
            Sample rate of ``x_m`` [Hz].
        x_m : numpy.ndarray
            Engine-side displacement samples [m] (NaN samples are refused).
        """
        if self.time_ns is not None and start_ns != self.time_ns:
            raise ParameterError(f'block starts at {start_ns} ns, simulator is at {self.time_ns}')
        span = end_ns - start_ns
        if span <= 0 or span % self.dt_ns:
            raise ParameterError(
                f'block length {span} ns is not a positive multiple of the step {self.dt_ns} ns'
            )
        x_m = np.asarray(x_m, dtype=float)
        if len(x_m) == 0 or not np.all(np.isfinite(x_m)):
            raise ParameterError('engine displacement block is empty or not finite')
        n = span // self.dt_ns
        t_steps = start_ns + np.arange(n + 1, dtype=np.int64) * self.dt_ns
        x_in = resample_linear(t_steps.astype(float), x_start_ns, x_rate_hz, x_m, self._x_tail)
        self._x_tail = (x_start_ns + (len(x_m) - 1) * 1e9 / x_rate_hz, float(x_m[-1]))
        if self._t_first_ns is None:
            self._t_first_ns = start_ns
        (ref1, ref2, vff1, vff2, valid, fmode, fl1, fl2, fd1, fd2, gp1, gp2) = (
            self.schedule.sample(t_steps[:-1])
        )
        if not self.settings.use_voltage_feedforward:
            vff1 = np.zeros(n)
            vff2 = np.zeros(n)
        s = self.settings
        out = [np.empty(n) for _ in range(9)]
        fixed = s.chassis == 'fixed'
        if self.unit_block:
            return self._advance_unit(
                start_ns,
                end_ns,
                n,
                x_in,
                (ref1, ref2, vff1, vff2, valid, fmode, fl1, fl2, fd1, fd2, gp1, gp2),
                self.schedule.disabled(t_steps[:-1]),
                out,
            )
        nfs, nsat, nstop, nflux = _run_block(
            n,
            self.dt,
            self._dm.ad,
            self._dm.bd,
            self._dm.bd1,
            self._dm.c,
            self._dm.d,
            self.z,
            self.st,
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
            self.actuator.force_constant_n_m2_per_a2,
            self.actuator.nominal_gap_m,
            self.actuator.min_gap_m,
            self.actuator.flux_constant_h_m,
            self.actuator.coil_resistance_ohm,
            s.supply_voltage_v,
            self.actuator.max_current_a,
            self.kp,
            self.ki,
            self.actuator.max_current_a / s.failsafe_ramp_s,
            s.carrier_amplitude_a if s.carrier_frequency_hz > 0 else 0.0,
            2 * math.pi * s.carrier_frequency_hz,
            start_ns * 1e-9,
            self.actuator.travel_m,
            not fixed,
            s.chassis_mass_kg,
            self._k_ch,
            self._c_ch,
            self.true_resistance_ohm(start_ns),
            s.current_sense_offset_a,
            self.kflux,
            2 * math.pi * s.flux_correction_hz,
            self.actuator.coil_resistance_ohm,
            *out,
        )
        r = self.true_resistance_ohm(start_ns)
        loss = r * float(
            np.mean((out[4] - s.current_sense_offset_a) ** 2)
            + np.mean((out[5] - s.current_sense_offset_a) ** 2)
        )
        return self._block(
            start_ns,
            end_ns,
            n,
            out,
            (nfs, nsat, nstop, nflux),
            (math.nan, math.nan),
            loss,
            s.supply_voltage_v,
        )

    def _advance_unit(self, start_ns, end_ns, n, x_in, sched, disabled, out) -> MountBlock:
        """One block of the unit's kernel, then the copper's thermal RC over the block."""
        assert self._unit is not None
        r = self.coil_resistance_ohm(start_ns)
        counts, loss_w, bus_v = self._unit.run(
            self, start_ns, end_ns, x_in, sched, disabled, out, r
        )
        return self._block(
            start_ns, end_ns, n, out, counts, self.copper_temperature_c, loss_w, bus_v
        )

    def _block(self, start_ns, end_ns, n, out, counts, copper_c, loss_w, bus_v) -> MountBlock:
        s = self.settings
        nfs, nsat, nstop, nflux = counts
        self.time_ns = end_ns
        self.schedule.forget_before(end_ns)
        dec = round(s.integration_rate_hz / s.output_rate_hz)
        fy, fx, xr, fc, i1, i2, _, _, y = (a[::dec].copy() for a in out)
        if n % dec == 0:
            v1, v2 = (a.reshape(-1, dec).mean(axis=1) for a in out[6:8])
        else:  # a block that is not whole output periods: the held voltage at the sample
            v1, v2 = (a[::dec].copy() for a in out[6:8])
        return MountBlock(
            start_ns,
            s.output_rate_hz,
            fy,
            fx,
            xr,
            fc,
            i1,
            i2,
            v1,
            v2,
            y,
            int(nfs),
            int(nsat),
            int(nstop),
            int(nflux),
            self.resistance_estimate_ohm,
            copper_c,
            float(loss_w),
            float(bus_v),
        )
