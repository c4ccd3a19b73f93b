"""Drive studies: the force a voltage-limited coil pair makes from the controller's currents.

A benchmark and test helper, not part of a node: it runs the current drive of
:mod:`acm_controller.core.drive` (the paper's shaped, naive and bias
currents, with and without the supply pre-compensation) through the
amplifier's PI current loop of :mod:`acm_model.amplifier` (the same gain law
the simulator's amplifier uses, with :class:`~acm_plant_sim.core.mount_plant.MountSettings`'
defaults), with the runner moving as predicted, and measures the force
fundamental and its distortion. :func:`drive_table` tabulates it for every
mode.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from acm_controller.core.drive import (
    DriveOptions,
    DriveWindow,
    coil_step_coefficients,
    design_drive,
    drive_window,
)
from acm_controller.core.force import (
    CrankReference,
    ForcePhasors,
    phasors_from_actuator_force,
)
from acm_model.actuator import (
    coil_gaps,
    coil_inductance,
    magnetic_stiffness,
    maxwell_force,
    runner_stiffness_eq14,
)
from acm_model.amplifier import current_loop_gains, pi_current_step
from acm_model.params import ActuatorParams, MountParams
from acm_plant_sim.core.mount_plant import MountSettings

__all__ = ['DriveReport', 'drive_table', 'evaluate_drive']

_AMPLIFIER = MountSettings()


@dataclass(frozen=True)
class DriveReport:
    """Force a voltage-limited coil pair actually makes (see :func:`evaluate_drive`).

    Attributes
    ----------
    mode : str
        Shaping mode.
    precompensation : bool
        Whether the pre-compensation of this module was used.
    freq_hz : float
        Force frequency [Hz].
    force_amplitude_n : float
        Requested actuator force amplitude [N].
    amplitude_ratio : float
        ``|fundamental| / requested`` [1].
    phase_error_deg : float
        Phase of the fundamental minus the requested phase [deg].
    thd : float
        Harmonics 2..10 relative to the fundamental (RMS sum) [1].
    peak_voltage_v : float
        Largest amplifier output voltage [V].
    peak_current_a : float
        Largest coil current [A].
    smoothing_n : float
        Parameter b of the split [N].
    stiffness_ratio : float
        Largest magnetic stiffness of the actual currents at the predicted
        gaps, relative to the runner stiffness ``K_c + A_c^2 / C_b`` [1].
    supply_limited, saturated : bool
        As in :class:`DriveDesign`.
    """

    mode: str
    precompensation: bool
    freq_hz: float
    force_amplitude_n: float
    amplitude_ratio: float
    phase_error_deg: float
    thd: float
    peak_voltage_v: float
    peak_current_a: float
    smoothing_n: float
    stiffness_ratio: float
    supply_limited: bool
    saturated: bool


def _simulate_amplifier(
    actuator: ActuatorParams,
    target: ForcePhasors,
    crank: CrankReference,
    win: DriveWindow,
    *,
    rate: float,
    substeps: int,
    supply_v: float,
    bandwidth_hz: float,
    integral_hz: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """PI current loop plus voltage feed-forward, clipped at the supply, on both coils.

    The coil flux is integrated exactly over each step for the step's voltage
    (``dlambda/dt = v - R lambda / L(g)``), ``substeps`` steps per command sample.
    """
    n = win.current_1_a.size
    m = n * substeps
    h = 1.0 / (rate * substeps)
    theta = crank.angle_at(int(win.time_ns[0]), m + 1, rate * substeps)
    runner = target.runner_at(theta)
    g1, g2 = coil_gaps(actuator, runner)
    kp, ki = current_loop_gains(actuator, bandwidth_hz=bandwidth_hz, integral_hz=integral_hz)
    frac = np.arange(m) % substeps / substeps
    idx = np.arange(m) // substeps
    nxt = np.minimum(idx + 1, n - 1)
    peak_v = 0.0
    currents = []
    for cmd, ff, gap in (
        (win.current_1_a, win.voltage_1_v, g1),
        (win.current_2_a, win.voltage_2_v, g2),
    ):
        ref = (cmd[idx] * (1.0 - frac) + cmd[nxt] * frac).tolist()
        vff = (ff[idx] if ff.size else np.zeros(m)).tolist()
        ind = coil_inductance(actuator, gap)
        e, k = coil_step_coefficients(actuator, gap, h)
        ind_l, el, kl = ind.tolist(), e.tolist(), k.tolist()
        i = float(cmd[0])
        lam = ind_l[0] * i
        integral = 0.0
        out = [i]
        for s in range(m):
            v, integral = pi_current_step(
                ref[s], i, vff[s], integral, kp=kp, ki=ki, supply_v=supply_v, dt_s=h
            )
            peak_v = max(peak_v, abs(v))
            lam = max(lam * el[s] + v * kl[s], 0.0)
            i = lam / ind_l[s + 1]
            out.append(i)
        currents.append(np.asarray(out))
    return currents[0], currents[1], runner, theta, peak_v


def evaluate_drive(
    mount: MountParams,
    actuator: ActuatorParams,
    *,
    mode: str,
    force_amplitude_n: float,
    freq_hz: float,
    precompensation: bool = True,
    supply_voltage_v: float = 13.5,
    options: DriveOptions | None = None,
    loop_bandwidth_hz: float = _AMPLIFIER.current_loop_bandwidth_hz,
    loop_integral_hz: float = _AMPLIFIER.current_loop_integral_hz,
    sample_rate_hz: float = 20000.0,
    periods: int = 4,
    substeps: int = 10,
    order: float = 2.0,
) -> DriveReport:
    """Force a voltage-limited coil pair makes for a harmonic request, and its distortion.

    The request is ``f_c = A cos(Omega t)`` in the cancelling situation (the
    engine moves as the chassis harmonic this force cancels requires, see
    :func:`acm_controller.core.force.phasors_from_actuator_force`). The
    commands come from :func:`design_drive` and :func:`drive_window` exactly
    as the controller makes them; each coil's current then follows::

        di/dt = (v - R i - i dL/dg dg/dt) / L(g),   v = PI loop + v_ff, clipped at +-V_s

    (the amplifier's PI current loop of :mod:`acm_model.amplifier`, the
    command interpolated linearly between samples), integrated in flux
    form with ``substeps`` per sample, with the runner moving as predicted.
    Eq. 13 gives the force from the actual currents; its harmonics are taken
    over the last ``periods`` periods (one period settles first).

    Parameters
    ----------
    mount, actuator : MountParams, ActuatorParams
        Tables 2 and 3.
    mode : str
        Shaping mode.
    force_amplitude_n : float
        Requested actuator force amplitude A [N].
    freq_hz : float
        Force frequency [Hz].
    precompensation : bool
        Use the drive's pre-compensation (smooth split, feed-forward, correction).
    supply_voltage_v : float
        Amplifier supply V_s [V].
    options : DriveOptions, optional
        Other options (margin, bias); ``mode``, ``precompensation`` and the
        supply given here take precedence.
    loop_bandwidth_hz, loop_integral_hz : float
        Current-loop crossover and integral corner [Hz] (mount_sim's defaults).
    sample_rate_hz : float
        Command sample rate [Hz].
    periods : int
        Periods analysed.
    substeps : int
        Integration steps per command sample.
    order : float
        Engine order the frequency belongs to [1] (sets the crank speed).

    Returns
    -------
    DriveReport
        Fundamental amplitude ratio and phase error, THD (harmonics 2..10).
    """
    opts = dataclasses.replace(
        options or DriveOptions(),
        mode=mode,
        precompensation=precompensation,
        supply_voltage_v=supply_voltage_v,
    )
    speed = 2.0 * math.pi * freq_hz / order
    phasors = phasors_from_actuator_force(
        mount, orders=[order], actuator_n=[complex(force_amplitude_n)], speed_rad_s=speed
    )
    design = design_drive(actuator, mount, phasors, options=opts, sample_rate_hz=sample_rate_hz)
    crank = CrankReference(0, 0.0, speed)
    per = sample_rate_hz / freq_hz
    n = round((periods + 1) * per)
    win = drive_window(
        actuator,
        mount,
        phasors,
        crank,
        design,
        options=opts,
        start_ns=0,
        sample_rate_hz=sample_rate_hz,
        n_samples=n,
    )
    target = phasors.scaled(design.force_scale)
    i1, i2, runner, theta, peak_v = _simulate_amplifier(
        actuator,
        target,
        crank,
        win,
        rate=sample_rate_hz,
        substeps=substeps,
        supply_v=supply_voltage_v,
        bandwidth_hz=loop_bandwidth_hz,
        integral_hz=loop_integral_hz,
    )
    m = round(periods * per * substeps)
    seg = slice(i1.size - m, i1.size)
    f = maxwell_force(actuator, i1[seg], i2[seg], runner[seg])
    harm = np.array(
        [2.0 * np.mean(f * np.exp(-1j * h * order * theta[seg])) for h in range(1, 11)]
    )
    fund = harm[0] / force_amplitude_n
    thd = float(np.sqrt(np.sum(np.abs(harm[1:]) ** 2)) / max(abs(harm[0]), 1e-300))
    return DriveReport(
        mode=mode,
        precompensation=precompensation,
        freq_hz=float(freq_hz),
        force_amplitude_n=float(force_amplitude_n),
        amplitude_ratio=float(abs(fund)),
        phase_error_deg=math.degrees(cmath.phase(fund)),
        thd=thd,
        peak_voltage_v=peak_v,
        peak_current_a=float(max(np.max(i1), np.max(i2))),
        smoothing_n=design.smoothing_n,
        stiffness_ratio=float(
            np.max(magnetic_stiffness(actuator, i1[seg], i2[seg], runner[seg]))
            / runner_stiffness_eq14(mount)
        ),
        supply_limited=design.supply_limited,
        saturated=design.saturated,
    )


def drive_table(
    mount: MountParams,
    actuator: ActuatorParams,
    *,
    freqs_hz: tuple[float, ...] = (25.0, 50.0, 100.0),
    force_amplitude_n: float = 50.0,
    supply_voltage_v: float = 13.5,
    options: DriveOptions | None = None,
) -> tuple[list[DriveReport], str]:
    """:func:`evaluate_drive` for every mode, with and without pre-compensation, as a table.

    Parameters
    ----------
    mount, actuator : MountParams, ActuatorParams
        Tables 2 and 3.
    freqs_hz : tuple of float
        Frequencies [Hz].
    force_amplitude_n : float
        Requested actuator force amplitude [N].
    supply_voltage_v : float
        Supply [V].
    options : DriveOptions, optional
        Limits and margins (mode, pre-compensation and supply are set per row).

    Returns
    -------
    reports : list of DriveReport
        One per (mode, pre-compensation, frequency).
    text : str
        A plain-text table: amplitude ratio, phase error [deg], THD [%], peak
        amplifier voltage [V], peak magnetic stiffness / runner stiffness.
    """
    rows = [
        ('shaped', False),
        ('shaped', True),
        ('naive', False),
        ('naive', True),
        ('bias', False),
        ('bias', True),
    ]
    reports = []
    lines = [
        f'force fundamental of a {force_amplitude_n:g} N request at {supply_voltage_v:g} V: '
        'amplitude ratio, phase error [deg], THD (2..10), peak V, peak k_mag/K_run',
        f'{"mode":<16}' + ''.join(f'{f:>34g} Hz' for f in freqs_hz),
    ]
    for mode, pre in rows:
        cells = []
        for f in freqs_hz:
            rep = evaluate_drive(
                mount,
                actuator,
                mode=mode,
                force_amplitude_n=force_amplitude_n,
                freq_hz=f,
                precompensation=pre,
                options=options,
                supply_voltage_v=supply_voltage_v,
            )
            reports.append(rep)
            cells.append(
                f'{rep.amplitude_ratio:6.3f} {rep.phase_error_deg:+6.2f} '
                f'{100 * rep.thd:5.1f}% {rep.peak_voltage_v:4.1f}V '
                f'{rep.stiffness_ratio:4.2f}{"*" if rep.saturated else " "}'
            )
        label = f'{mode} {"pre-comp" if pre else "raw"}'
        lines.append(f'{label:<16}' + ''.join(f'{c:>37}' for c in cells))
    lines.append('* = the force was scaled down by a limit (I_max, stiffness) or not corrected')
    return reports, '\n'.join(lines)
