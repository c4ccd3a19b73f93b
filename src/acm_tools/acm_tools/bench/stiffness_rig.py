"""The exciter rig of ``acm-bench stiffness``: the paper's Fig. 17 test on the cores.

The rig (paper Section 6, Fig. 16): a hydraulic test machine moves the
engine side of the ACM harmonically, ``x(t) = X cos(w t)`` with X = 0.1 mm,
the chassis side sits on a force transducer (fixed base), and the dynamic
stiffness is the transmitted force over the displacement, ``|F_y| / X``,
measured with the control off (passive) and on. The paper reports the
controlled stiffness at most 1/4 of the passive one over 20-100 Hz.

Here the exciter drives :class:`acm_plant_sim.core.mount_plant.MountPlant`
(fixed chassis) block by block exactly as :func:`acm_tools.loop.run_loop`
does (10 ms blocks; the command computed after block k applies from the end
of block k), and the controller core is the production
:class:`acm_controller.core.controller.Controller`, unchanged.

The reference the rig provides
------------------------------
There is no engine and so no estimator: the controller is fed what the
rig's controller knows, the excitation signal itself. The exciter is
represented as a virtual crank whose order 2 runs at the excitation
frequency (crank speed ``w / 2``, cycle angle ``theta = w t / 2 mod 4 pi``,
so ``x = X cos(2 theta)``), and the chassis-force harmonic to cancel is the
passive force the **model** predicts for that displacement,

    F = K_yx(j w) X,        K_yx from :func:`acm_model.mount.frequency_response`

(the same model and function the gain map's in-situ path uses,
:func:`acm_estimator.core.calibration.insitu_force_phasor`). It goes to the
controller as an :class:`~acm_controller.core.controller.Estimate` in the
``acm_msgs/HarmonicEstimate`` convention ``F(t) = A cos(2 theta + phi)``,
``A = |F|``, ``phi = arg F``, stamped at each block end. This is the
model-based feed-forward of the paper with the exciter signal as reference;
nothing of the plant (no load cell) is fed back.

Measurement: the transmitted force of the plant (its load cell) is
demodulated at the excitation frequency against the virtual crank angle
(:func:`acm_estimator.core.calibration.force_phasor`) over whole periods
after the mount's transients have settled (inertia-track mode: 56 ms time
constant with Table 2) and the controller's ramp-in is over. Where the
actuator is force-limited (``CommandWindow.saturated``, the
``force_scale`` of I_max or the negative-stiffness limit), the coil voltage
hits the supply, or the runner lands on a pole face (``end_stop_steps``,
"snap"), the result says so; :func:`limiting_factors` names the binding
limit (I_max, the negative-stiffness margin, the supply) with the
controller's own limit search.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.force import anti_vibration_phasors, common_period_s, harmonic_sum
from acm_controller.core.shaping import effective_bias_current, force_scale_limit
from acm_estimator.core.calibration import force_phasor
from acm_model.mount import frequency_response
from acm_model.params import ActuatorParams, MountParams, load_actuator_params, load_mount_params
from acm_plant_sim.core.exciter import passive_force, virtual_crank
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings
from acm_tools.bench.stiffness import (
    DEFAULT_FREQUENCIES_HZ,
    GOAL_RATIO,
    HEADLINE_AMPLITUDE_M,
    PAPER_BAND_HZ,
)
from acm_tools.loop import BLOCK_NS, feed_coil_sense

__all__ = [
    'drive_bound',
    'dynamic_stiffness',
    'limiting_factors',
    'reference_estimate',
    'stiffness_study',
]

_ORDER = 2.0
_AMPLE_SUPPLY_V = 1000.0  # a supply that binds nothing: tells the supply's limit from the coils'


def _crank_speed(freq_hz: float) -> float:
    """Virtual crank speed whose order 2 is at ``freq_hz`` [rad/s]."""
    return virtual_crank(freq_hz, 0)[1]


def reference_estimate(
    mount: MountParams, freq_hz: float, amplitude_m: float, stamp_ns: int
) -> Estimate:
    """The rig's reference at ``stamp_ns``: the model's passive force for ``X cos(w t)``.

    ``F = K_yx(j w) X`` (:func:`acm_model.mount.frequency_response`), on the
    virtual crank ``theta = w t / 2`` in the ``HarmonicEstimate`` convention.
    """
    f = passive_force(mount, freq_hz, amplitude_m)
    theta, speed = virtual_crank(freq_hz, stamp_ns)
    return Estimate(
        int(stamp_ns),
        True,
        'OK',
        theta,
        speed,
        (_ORDER,),
        (abs(f),),
        (math.atan2(f.imag, f.real),),
    )


def _excitation(t_s: np.ndarray, freq_hz: float, amplitude_m: float, ramp_s: float) -> np.ndarray:
    """``X cos(w t)`` faded in with a raised cosine over ``ramp_s`` (no step at t = 0)."""
    env = np.ones_like(t_s)
    if ramp_s > 0:
        r = t_s < ramp_s
        env[r] = 0.5 - 0.5 * np.cos(np.pi * t_s[r] / ramp_s)
    return amplitude_m * env * np.cos(2.0 * np.pi * freq_hz * t_s)


def _rig_phasors(model_mount: MountParams, est: Estimate):
    return anti_vibration_phasors(
        model_mount,
        orders=est.orders,
        amplitude_n=est.amplitude_n,
        phase_rad=est.phase_rad,
        speed_rad_s=est.speed_rad_s,
    )


def drive_bound(
    model_mount: MountParams, actuator: ActuatorParams, est: Estimate, settings: ControllerSettings
) -> dict:
    """The largest actuator force the drive plans without limiting it, for the rig's
    reference: what the drive can make at this frequency on ``settings.supply_voltage_v``.

    The drive's own design (:func:`acm_controller.core.flux_drive.design_flux_drive` for
    ``flux``, :func:`acm_controller.core.drive.design_drive` for the current drives) of the
    request times a factor, the exciter's motion of the engine side unchanged and the runner
    where the plan puts it (no sensed deviation): the largest factor whose design neither
    scales the force down nor misses its fundamental (pre-distortion within 2 %), found by
    bisection, times the requested force. ``limit`` names what binds beyond it (``supply``,
    ``current`` / ``travel`` for the flux drive, ``I_max/stiffness`` for a current drive
    whose design still limits on an ample supply). Diagnosis of the rig only: a shortfall
    of the controlled stiffness where the requirement exceeds this bound is the supply's
    (or the coils'), not the method's.
    """
    from acm_controller.core.drive import design_drive
    from acm_controller.core.flux_drive import design_flux_drive

    ph = _rig_phasors(model_mount, est)
    need = float(abs(ph.actuator_n[0]))

    def fits(factor: float, supply_v: float) -> tuple[bool, str]:
        p = ph.scaled(factor)
        if settings.mode == 'flux':
            d = design_flux_drive(
                actuator,
                p,
                supply_voltage_v=supply_v,
                voltage_margin=settings.flux_voltage_margin,
                travel_margin_m=settings.travel_margin_m,
                sample_rate_hz=settings.sample_rate_hz,
            )
            return not d.saturated, d.limit or 'supply'
        c = design_drive(
            actuator,
            model_mount,
            p,
            options=replace(
                settings.drive_options(), supply_voltage_v=supply_v, runner_deviation_m=0.0
            ),
            sample_rate_hz=settings.sample_rate_hz,
        )
        return not c.saturated, ''

    def design(factor: float) -> tuple[bool, str]:
        ok, why = fits(factor, settings.supply_voltage_v)
        if ok or why:
            return ok, why
        # a current drive: the supply binds when an ample one would fit
        return False, 'supply' if fits(factor, _AMPLE_SUPPLY_V)[0] else 'I_max/stiffness'

    lo, hi, limit = 0.0, 1.0, ''
    while hi < 64.0:
        ok, why = design(hi)
        if not ok:
            limit = why
            break
        lo, hi = hi, 2.0 * hi
    else:
        return {'bound_n': math.inf, 'bound_limit': '', 'bound_factor': math.inf}
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        ok, why = design(mid)
        if ok:
            lo = mid
        else:
            hi, limit = mid, why
    return {'bound_n': lo * need, 'bound_limit': limit, 'bound_factor': lo}


def limiting_factors(
    model_mount: MountParams, actuator: ActuatorParams, est: Estimate, settings: ControllerSettings
) -> dict:
    """Which limit caps the actuator force for the rig's reference (diagnosis only).

    Current drives: runs the controller's own limit search
    (:func:`acm_controller.core.shaping.force_scale_limit`, as
    :func:`acm_controller.core.drive.design_drive` calls it) twice over one
    period: with I_max alone (stiffness limit off) and with I_max and the
    negative-stiffness limit ``stiffness_fraction``. A design scale below both
    is the supply (coil voltage) limit. The flux drive has neither limit (its
    force law has no negative stiffness): both scales are 1, and its bound is
    :func:`drive_bound`'s.
    """
    ph = _rig_phasors(model_mount, est)
    if settings.mode == 'flux':
        return {
            'scale_current_only': 1.0,
            'scale_current_and_stiffness': 1.0,
            'runner_amplitude_m': float(abs(ph.runner_m[0])),
        }
    period = common_period_s(ph.orders, ph.speed_rad_s)
    n = max(math.ceil(period * settings.sample_rate_hz), 32)
    theta = ph.speed_rad_s * period / n * np.arange(n)
    force = harmonic_sum(ph.orders, ph.actuator_n, theta)
    kw = dict(
        mode=settings.mode,
        runner_from_force_m=harmonic_sum(ph.orders, ph.runner_from_force_m, theta),
        bias_current_a=effective_bias_current(
            actuator,
            model_mount,
            requested_a=settings.bias_current_a,
            stiffness_fraction=settings.bias_stiffness_fraction,
        ),
        reference_amplitude_n=float(np.max(np.abs(force))),
    )
    runner = harmonic_sum(ph.orders, ph.runner_m, theta)
    return {
        'scale_current_only': force_scale_limit(
            actuator, model_mount, force, runner, stiffness_fraction=1e9, **kw
        ),
        'scale_current_and_stiffness': force_scale_limit(
            actuator,
            model_mount,
            force,
            runner,
            stiffness_fraction=settings.stiffness_fraction,
            **kw,
        ),
        'runner_amplitude_m': float(abs(ph.runner_m[0])),
    }


def _limits(r: dict) -> str:
    """Names of the binding limits of a row (the flux drive: what its windows name)."""
    if r['mode'] == 'flux':
        return '+'.join(r['window_limits'])
    names = []
    if r['scale_current_only'] < 1 - 1e-6:
        names.append('I_max')
    if r['scale_current_and_stiffness'] < r['scale_current_only'] - 1e-6:
        names.append('stiffness')
    if r['force_scale_min'] < r['scale_current_and_stiffness'] - 5e-3 or r['supply_limited']:
        names.append('supply')
    return '+'.join(names)


def _run(
    *,
    freq_hz: float,
    amplitude_m: float,
    mode: str,
    plant_mount: MountParams,
    model_mount: MountParams,
    actuator: ActuatorParams,
    duration_s: float,
    measure_s: float,
    ramp_s: float,
    supply_voltage_v: float,
    controller: ControllerSettings | None,
) -> dict:
    """One exciter run at one frequency, control ``mode`` ('off' = passive)."""
    settings = MountSettings(supply_voltage_v=supply_voltage_v)
    plant = MountPlant(settings, plant_mount, actuator)
    ctl = None
    if mode != 'off':
        base = controller or ControllerSettings()
        ctl = Controller(
            replace(base, mode=mode, enable=False, supply_voltage_v=supply_voltage_v),
            model_mount,
            actuator,
        )
    dt_ns = plant.dt_ns
    n_blocks = round(duration_s * 1e9 / BLOCK_NS)
    speed = _crank_speed(freq_hz)
    # Whole excitation periods at the end of the run.
    periods = max(1, math.floor(measure_s * freq_hz + 1e-9))
    t_meas_ns = round(duration_s * 1e9) - round(periods / freq_hz * 1e9)
    t_list, f_list, fc_list = [], [], []
    stops = stops_meas = vsat_meas = 0
    saturated = supply_limited = False
    scale_min = 1.0
    cmd_amp = []
    reasons: set[str] = set()
    bound_by: set[str] = set()
    enabled = False
    for k in range(n_blocks):
        t0, t1 = k * BLOCK_NS, (k + 1) * BLOCK_NS
        ts = np.arange(t0, t1 + dt_ns, dt_ns, dtype=np.int64)  # both ends: exact FOH input
        x = _excitation(ts * 1e-9, freq_hz, amplitude_m, ramp_s)
        out = plant.advance(t0, t1, x_start_ns=t0, x_rate_hz=settings.integration_rate_hz, x_m=x)
        stops += out.end_stop_steps
        if t1 > t_meas_ns:
            stops_meas += out.end_stop_steps
            vsat_meas += out.voltage_saturated_steps
        t_list.append(out.start_ns + np.arange(len(out.transmitted_force_n)) * (1e9 / out.rate_hz))
        f_list.append(out.transmitted_force_n)
        fc_list.append(out.actuator_force_n)
        if ctl is None:
            continue
        if not ctl.settings.sense_lag:
            feed_coil_sense(ctl, out)  # /acm/coil_sense in the graph
        # The controller starts once the excitation is fully faded in.
        if not enabled and t1 >= round(ramp_s * 1e9):
            ctl.set_enabled(True, now_ns=t1)
            enabled = True
        ctl.on_estimate(reference_estimate(model_mount, freq_hz, amplitude_m, t1))
        w = ctl.command(t1, now_ns=t1)
        if ctl.settings.sense_lag:
            feed_coil_sense(ctl, out)  # for the next command, as in the graph
        if t1 >= t_meas_ns - BLOCK_NS and t1 < round(duration_s * 1e9):
            # windows that drive the measured interval
            saturated |= bool(w.saturated)
            supply_limited |= bool(w.supply_limited)
            scale_min = min(scale_min, float(w.force_scale))
            cmd_amp.append(float(w.force_amplitude_n))
            reasons.add(w.reason)
            if w.limit:
                bound_by.add(w.limit)
        plant.schedule.offer(
            start_ns=w.start_time_ns,
            rate_hz=w.sample_rate_hz,
            current_1_a=w.current_1_a,
            current_2_a=w.current_2_a,
            voltage_ff_1_v=w.voltage_ff_1_v,
            voltage_ff_2_v=w.voltage_ff_2_v,
            enable=w.enable,
            flux_1_wb=w.flux_1_wb,
            flux_2_wb=w.flux_2_wb,
        )
    t = np.concatenate(t_list)
    sel = t >= t_meas_ns
    theta = speed * t[sel] * 1e-9
    fy = complex(force_phasor(t[sel], np.concatenate(f_list)[sel], theta, [_ORDER])[0])
    fc_all = np.concatenate(fc_list)[sel]
    fc = complex(force_phasor(t[sel], fc_all, theta, [_ORDER])[0])
    harm = force_phasor(t[sel], fc_all, theta, [_ORDER * k for k in range(2, 11)])
    return {
        'actuator_thd': float(np.sqrt(np.sum(np.abs(harm) ** 2)) / max(abs(fc), 1e-300)),
        'force_phasor_n': fy,
        'actuator_phasor_n': fc,
        'periods': periods,
        'end_stop_steps': int(stops),
        'end_stop_steps_measured': int(stops_meas),
        'voltage_saturated_steps_measured': int(vsat_meas),
        'saturated': saturated,
        'supply_limited': supply_limited,
        'force_scale_min': scale_min,
        'commanded_force_n': float(np.mean(cmd_amp)) if cmd_amp else 0.0,
        'reasons': sorted(reasons),
        'window_limits': sorted(bound_by),
    }


def dynamic_stiffness(
    *,
    frequencies_hz: Sequence[float] = DEFAULT_FREQUENCIES_HZ,
    amplitude_m: float = 1e-4,
    mode: str = 'shaped',
    mount: MountParams | None = None,
    duration_s: float = 2.5,
    measure_s: float = 0.4,
    ramp_s: float = 0.1,
    supply_voltage_v: float = 13.5,
    controller: ControllerSettings | None = None,
    passive: dict | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Passive and controlled dynamic stiffness ``|F_y| / X`` per excitation frequency.

    Parameters
    ----------
    frequencies_hz : sequence of float
        Excitation frequencies [Hz] (paper: 20-100 Hz).
    amplitude_m : float
        Displacement amplitude X [m] (paper: 0.1 mm).
    mode : str
        The drive (``flux``, ``shaped``, ``naive``, ``bias``).
    mount : MountParams, optional
        The plant's mount parameters (default Table 2); the controller and the
        reference always use the shipped model (Table 2), as a rig would.
    duration_s, measure_s : float
        Run length per frequency and the final stretch demodulated (whole
        periods) [s]. The controller ramps in over ``ramp_s`` ... ``ramp_s +
        ControllerSettings.ramp_s``; the rest settles the inertia track and lets
        the runner sensing replace its prior margin (``deviation_hold_s``).
    ramp_s : float
        Fade-in of the excitation [s]; the controller is enabled at its end.
    supply_voltage_v : float
        Coil amplifier supply [V].
    controller : ControllerSettings, optional
        Base controller settings (mode, enable and supply are set here).
    passive : dict, optional
        The passive runs by ``(frequency, amplitude, supply)``, filled and reused (one
        passive run serves every drive of a study).
    log : callable
        Progress lines.

    Returns
    -------
    dict
        ``{'settings': {...}, 'rows': [...], 'goal_met': bool}``; each row
        holds the frequency, the model's |K_yx|, the measured passive and
        controlled stiffness [N/m], their ratio and reduction [dB], the
        actuator force (model requirement, commanded, achieved fundamental)
        the total harmonic distortion of the actuator force (harmonics 2 to 10
        of the excitation frequency over the fundamental, RMS sum), the limit
        flags, the drive's bound (:func:`drive_bound`: ``bound_n``, ``bound_limit``)
        and, where the goal is missed, whose the shortfall is (``shortfall``: the
        bound's limit when the requirement exceeds the bound, else ``method``).
    """
    if amplitude_m <= 0 or not math.isfinite(amplitude_m):
        raise ValueError(f'amplitude must be > 0 m, got {amplitude_m!r}')
    if measure_s >= duration_s - ramp_s:
        raise ValueError('measure_s must leave time for the excitation ramp and settling')
    model_mount = load_mount_params()
    plant_mount = mount or model_mount
    actuator = load_actuator_params()
    kw = dict(
        amplitude_m=amplitude_m,
        plant_mount=plant_mount,
        model_mount=model_mount,
        actuator=actuator,
        duration_s=duration_s,
        measure_s=measure_s,
        ramp_s=ramp_s,
        supply_voltage_v=supply_voltage_v,
        controller=controller,
    )
    rows = []
    for f_hz in frequencies_hz:
        f_hz = float(f_hz)
        resp = frequency_response(model_mount, f_hz)
        k_model = complex(resp.kyx[0])
        need = abs(k_model * amplitude_m / complex(resp.tyc[0]))
        base = replace(
            controller or ControllerSettings(), mode=mode, supply_voltage_v=supply_voltage_v
        )
        ref = reference_estimate(model_mount, f_hz, amplitude_m, 0)
        lim = limiting_factors(model_mount, actuator, ref, base)
        bound = drive_bound(model_mount, actuator, ref, base)
        key = (f_hz, amplitude_m, supply_voltage_v)
        off = passive.get(key) if passive is not None else None
        if off is None:
            off = _run(freq_hz=f_hz, mode='off', **kw)
            if passive is not None:
                passive[key] = off
        on = _run(freq_hz=f_hz, mode=mode, **kw)
        k_off = abs(off['force_phasor_n']) / amplitude_m
        k_on = abs(on['force_phasor_n']) / amplitude_m
        ratio = k_on / k_off
        row = {
            'frequency_hz': f_hz,
            'k_model_n_per_m': abs(k_model),
            'k_passive_n_per_m': k_off,
            'k_controlled_n_per_m': k_on,
            'passive_vs_model_pct': 100.0 * (k_off / abs(k_model) - 1.0),
            'ratio': ratio,
            'reduction_db': -20.0 * math.log10(ratio) if ratio > 0 else math.inf,
            'meets_goal': ratio <= GOAL_RATIO,
            'actuator_force_required_n': need,
            'actuator_force_commanded_n': on['commanded_force_n'],
            'actuator_force_achieved_n': abs(on['actuator_phasor_n']),
            'actuator_thd': on['actuator_thd'],
            'force_scale_min': on['force_scale_min'],
            'scale_current_only': lim['scale_current_only'],
            'scale_current_and_stiffness': lim['scale_current_and_stiffness'],
            'runner_amplitude_predicted_m': lim['runner_amplitude_m'],
            'bound_n': bound['bound_n'],
            'bound_limit': bound['bound_limit'],
            'saturated': on['saturated'],
            'supply_limited': on['supply_limited'],
            'voltage_saturated_steps': on['voltage_saturated_steps_measured'],
            'end_stop_steps': on['end_stop_steps'],
            'end_stop_steps_measured': on['end_stop_steps_measured'],
            'periods': on['periods'],
            'reasons': on['reasons'],
            'mode': mode,
            'window_limits': on['window_limits'],
        }
        row['limits'] = _limits(row)
        row['shortfall'] = (
            ''
            if row['meets_goal']
            else (bound['bound_limit'] or 'supply')
            if need > bound['bound_n']
            else 'method'
        )
        rows.append(row)
        log(
            f'  {f_hz:5.0f} Hz  passive {k_off / 1e3:6.1f} kN/m (model {abs(k_model) / 1e3:6.1f})'
            f'  controlled {k_on / 1e3:6.1f} kN/m  ratio {ratio:.3f}'
            f'  ({row["reduction_db"]:.1f} dB)'
        )
    return {
        'settings': {
            'amplitude_m': amplitude_m,
            'mode': mode,
            'duration_s': duration_s,
            'measure_s': measure_s,
            'ramp_s': ramp_s,
            'supply_voltage_v': supply_voltage_v,
            'reference': 'F = K_yx(jw) X, acm_model.mount.frequency_response',
        },
        'rows': rows,
        'goal_ratio': GOAL_RATIO,
        'goal_met': all(r['meets_goal'] for r in rows),
    }


def stiffness_study(
    *,
    modes: Sequence[str],
    amplitudes_m: Sequence[float],
    frequencies_hz: Sequence[float] = DEFAULT_FREQUENCIES_HZ,
    supply_voltage_v: float = 13.5,
    log: Callable[[str], None] = print,
) -> dict:
    """:func:`dynamic_stiffness` for each drive and amplitude, one passive run per point.

    Returns
    -------
    dict
        ``settings``, ``runs`` (one :func:`dynamic_stiffness` result per drive and
        amplitude, in that order, each with its ``settings``), ``goal_ratio``, and the
        headline: the first drive at :data:`~acm_tools.bench.stiffness.HEADLINE_AMPLITUDE_M`
        (else the first amplitude) over the paper's band
        (:data:`~acm_tools.bench.stiffness.PAPER_BAND_HZ`), as ``headline`` (its drive and
        amplitude), ``rows`` and ``goal_met``.
    """
    passive: dict = {}
    runs = []
    for amp in amplitudes_m:
        for mode in modes:
            log(f' {mode} drive, X = {amp * 1e3:g} mm, {supply_voltage_v:g} V:')
            runs.append(
                dynamic_stiffness(
                    frequencies_hz=frequencies_hz,
                    amplitude_m=float(amp),
                    mode=mode,
                    supply_voltage_v=supply_voltage_v,
                    passive=passive,
                    log=log,
                )
            )
    amp = HEADLINE_AMPLITUDE_M if HEADLINE_AMPLITUDE_M in amplitudes_m else amplitudes_m[0]
    head = next(
        r
        for r in runs
        if r['settings']['mode'] == modes[0] and r['settings']['amplitude_m'] == amp
    )
    lo, hi = PAPER_BAND_HZ
    rows = [r for r in head['rows'] if lo <= r['frequency_hz'] <= hi]
    return {
        'settings': {
            'modes': list(modes),
            'amplitudes_m': [float(a) for a in amplitudes_m],
            'frequencies_hz': [float(f) for f in frequencies_hz],
            'supply_voltage_v': supply_voltage_v,
            'reference': head['settings']['reference'],
        },
        'runs': runs,
        'goal_ratio': GOAL_RATIO,
        'headline': {'mode': modes[0], 'amplitude_m': amp},
        'rows': rows,
        'goal_met': bool(rows) and all(r['meets_goal'] for r in rows),
    }
