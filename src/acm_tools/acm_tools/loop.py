"""The graph's closed loop run in one process on the cores (no middleware): the batch form.

Per 10 ms block, exactly what the nodes do on the sim-time protocol: the
engine core makes the block's pulses and motion; the mount core integrates the
block with the coil command computed after the previous block; the estimator
core processes the block's pulses and gives its estimate re-referenced to the
block end; the controller core (or the FxLMS core, which also gets the block's
load-cell force) computes the command for the next block. The integration
tests show the process graph gives bit-identical traces run to run; this
batch form is what the control benchmark uses to sweep modes and operating
points quickly. The benchmark reads truth (the engine's crank angle) only to
evaluate, never to control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from acm_controller.core.calibration import EolCorrection
from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.fxlms import FxlmsController, FxlmsSettings
from acm_estimator.core.calibration import force_phasor
from acm_estimator.core.estimator import Estimator
from acm_estimator.core.gain_map import GainMap
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothTable
from acm_model.params import ActuatorParams, MountParams, load_actuator_params, load_mount_params
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
from acm_plant_sim.core.hardware import HardwareUnit
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = ['LoopResult', 'feed_coil_sense', 'learn_tooth_table', 'order_levels', 'run_loop']

BLOCK_NS = 10_000_000


@dataclass(frozen=True)
class LoopResult:
    """Traces of one closed-loop run, at the mount's output rate."""

    t_s: np.ndarray  # sample times [s]
    force_n: np.ndarray  # chassis force F_y (load cell) [N]
    actuator_force_n: np.ndarray  # magnetic force f_c [N]
    crank_angle_rad: np.ndarray  # truth cycle angle, unwrapped [rad]
    speed_rpm: np.ndarray  # truth crank speed [rev/min]
    estimates: list  # estimator results (valid ones)
    end_stop_steps: int
    #: Per block (:class:`~acm_plant_sim.core.mount_plant.MountBlock`): both coils' copper
    #: loss [W], the hotter coil's copper [degC] (NaN: the copper has no temperature, the
    #: ideal plant) and the lowest bus voltage at the bridge [V].
    copper_loss_w: np.ndarray = field(default_factory=lambda: np.zeros(0))
    copper_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bus_min_v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: Per block: the highest coil voltage the amplifier commanded [V].
    voltage_peak_v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: The run's cores (``'plant'``, ``'estimator'``, ``'controller'``), for inspection.
    parts: dict = field(default_factory=dict, repr=False)


def learn_tooth_table(
    engine: EngineSettings, *, settings: EstimatorSettings | None = None
) -> ToothTable:
    """The wheel's tooth-pitch errors, learned as a car learns them: in a coast-down.

    Runs engine ``engine``'s wheel (its seed) through the ``coast_down``
    scenario (fuel cut from 4000 rev/min) and lets the estimator learn the
    table in the fuel cut, with the inertia pattern removed and the
    compression ripple regressed out (see acm_estimator.core.tooth_learning).
    """
    sim = EngineSimulator(replace(engine, scenario='coast_down'))
    est = Estimator(settings or EstimatorSettings())
    n = round(engine.coast_down_duration_s * 1e9 / BLOCK_NS)
    for _ in range(n):
        b = sim.advance(sim.time_ns + BLOCK_NS)
        est.process_block(
            b.cas_edge_ns,
            b.cam_edge_ns,
            b.t_start_ns,
            b.t_end_ns,
            load=b.load,
            fuel_cut=b.fuel_cut,
        )
    return est.learner.table()


def feed_coil_sense(ctl, out) -> None:
    """Give a controller core the amplifier's own coil voltages and currents of a block.

    What ``/acm/coil_sense`` carries in the graph; ``out`` is a mount_sim
    :class:`~acm_plant_sim.core.mount_plant.MountBlock`.
    """
    ctl.on_coil_sense(
        out.start_ns,
        out.rate_hz,
        out.voltage_1_v,
        out.voltage_2_v,
        out.current_1_a,
        out.current_2_a,
        active=out.failsafe_steps < len(out.current_1_a),
    )


def run_loop(
    *,
    engine: EngineSettings,
    mode: str,
    enable_at_s: float,
    duration_s: float,
    gain_map: GainMap | None,
    plant_mount: MountParams | None = None,
    supply_voltage_v: float = 13.5,
    controller: ControllerSettings | None = None,
    estimator: EstimatorSettings | None = None,
    tooth_table: ToothTable | None = None,
    block_ns: int = BLOCK_NS,
    fxlms: FxlmsSettings | None = None,
    unit: HardwareUnit | None = None,
    calibration: EolCorrection | None = None,
    temperature: tuple[float, str] | None = None,
) -> LoopResult:
    """Run the closed loop; ``mode`` is flux, shaped, naive, bias, fxlms or off.

    ``block_ns``: the block length [ns] (the graph's ``block_s``); command windows
    shorter than two blocks are lengthened as the controller node does
    (``ControllerSettings.window_for_block``). ``controller`` and ``fxlms``: the
    settings of the controller and of the FxLMS peer (their defaults if omitted).

    ``unit``: the hardware the plant simulates (:mod:`acm_plant_sim.core.hardware`; None:
    the datasheet unit, the ideal model). The plant and the controllers each load the
    datasheet values themselves: no object and no parameter of the plant's truth reaches
    a controller or the estimator (``plant_mount``, a study's override of the plant's mount,
    included).

    ``calibration``: the mount's end-of-line record (:mod:`acm_controller.core.calibration`,
    made on a rig by :mod:`acm_tools.eol`) the feed-forward controller corrects its force
    with; ``temperature``: the controller's mount temperature input, ``(degC, source)``
    (an ECU's value; None: none).
    """
    sim = EngineSimulator(engine)
    plant = MountPlant(
        MountSettings(supply_voltage_v=supply_voltage_v),
        plant_mount or load_mount_params(),
        load_actuator_params(),
        **({} if unit is None else {'unit': unit}),
    )
    # The controllers' own datasheet values (loaded apart from the plant's).
    model_mount = load_mount_params()
    actuator: ActuatorParams = load_actuator_params()
    est = Estimator(estimator or EstimatorSettings(), gain_map=gain_map, tooth_table=tooth_table)
    base = controller or ControllerSettings()
    base = replace(base, window_s=base.window_for_block(block_ns) or base.window_s)
    fx = fxlms or FxlmsSettings()
    fx = replace(fx, window_s=fx.window_for_block(block_ns) or fx.window_s)
    if mode == 'fxlms':
        ctl = FxlmsController(
            replace(fx, enable=False, supply_voltage_v=supply_voltage_v),
            model_mount,
            actuator,
        )
    elif mode != 'off':
        ff = Controller(
            replace(base, mode=mode, enable=False, supply_voltage_v=supply_voltage_v),
            model_mount,
            actuator,
            calibration=calibration,
        )
        if temperature is not None:
            ff.set_temperature(temperature[0], source=temperature[1])
        ctl = ff
    else:
        ctl = None
    enable_ns = round(enable_at_s * 1e9)
    enabled = False
    t, f, fc, th, sp = [], [], [], [], []
    ests, stops = [], 0
    heat: list[tuple[float, float, float, float]] = []
    for _ in range(round(duration_s * 1e9 / block_ns)):
        b = sim.advance(sim.time_ns + block_ns)
        out = plant.advance(
            b.t_start_ns,
            b.t_end_ns,
            x_start_ns=b.displacement_start_ns,
            x_rate_hz=b.displacement_rate_hz,
            x_m=b.displacement_m,
        )
        stops += out.end_stop_steps
        v_peak = max(np.max(np.abs(out.voltage_1_v)), np.max(np.abs(out.voltage_2_v)))
        heat.append(
            (out.copper_loss_w, max(out.copper_temperature_c), out.bus_voltage_min_v, v_peak)
        )
        ts = b.t_start_ns + np.arange(len(out.transmitted_force_n)) * (1e9 / out.rate_hz)
        td = b.displacement_start_ns + np.arange(len(b.crank_angle_rad)) * (
            1e9 / b.displacement_rate_hz
        )
        t.append(ts * 1e-9)
        f.append(out.transmitted_force_n)
        fc.append(out.actuator_force_n)
        th.append(np.interp(ts, td, np.unwrap(b.crank_angle_rad)))
        sp.append(np.interp(ts, td, b.crank_speed_rad_s) * 60 / (2 * math.pi))
        if ctl is not None and not ctl.settings.sense_lag:
            feed_coil_sense(ctl, out)  # (with a sense lag: after the command)
        est.process_block(
            b.cas_edge_ns,
            b.cam_edge_ns,
            b.t_start_ns,
            b.t_end_ns,
            load=b.load,
            fuel_cut=b.fuel_cut,
        )
        r = est.latest_at(b.t_end_ns, max_age_s=0.1)
        if r.valid:
            ests.append(r)
        if ctl is None:
            continue
        if not enabled and b.t_end_ns >= enable_ns:
            ctl.set_enabled(True, now_ns=b.t_end_ns)
            enabled = True
        if mode == 'fxlms':
            st = est.crank_state_at(b.t_end_ns)
            if st.valid:
                ctl.on_crank(
                    b.t_end_ns, st.angle_rad, r.speed_rad_s if r.valid else st.speed_rad_s
                )
            ctl.on_error_block(out.start_ns, out.rate_hz, out.transmitted_force_n)
        else:
            ctl.on_estimate(
                Estimate(
                    r.stamp_ns,
                    r.valid,
                    int(r.status),
                    r.crank_angle_rad,
                    r.speed_rad_s,
                    r.orders,
                    r.amplitude_n,
                    r.phase_rad,
                    r.speed_amplitude_rad_s,
                    r.speed_phase_rad,
                )
            )
        w = ctl.command(b.t_end_ns, now_ns=b.t_end_ns)
        if ctl.settings.sense_lag:
            feed_coil_sense(ctl, out)  # the next command's, as in the graph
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
    return LoopResult(
        np.concatenate(t),
        np.concatenate(f),
        np.concatenate(fc),
        np.concatenate(th),
        np.concatenate(sp),
        ests,
        stops,
        *np.array(heat, dtype=float).reshape(-1, 4).T,
        parts={'plant': plant, 'estimator': est, 'controller': ctl},
    )


def order_levels(
    res: LoopResult, sel: np.ndarray, *, order: float = 2.0, frame_s: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """Order amplitude [N] and mean speed [rev/min] per frame of the selected samples.

    The order is demodulated against the true crank angle, frame by frame,
    so it follows the engine through a run-up.
    """
    idx = np.flatnonzero(sel)
    if len(idx) == 0:
        return np.zeros(0), np.zeros(0)
    rate = 1.0 / (res.t_s[1] - res.t_s[0])
    n = max(int(frame_s * rate), 32)
    amps, rpm = [], []
    for k in range(0, len(idx) - n + 1, n):
        j = idx[k : k + n]
        ph = force_phasor(res.t_s[j] * 1e9, res.force_n[j], res.crank_angle_rad[j], [order])
        amps.append(abs(ph[0]))
        rpm.append(float(np.mean(res.speed_rpm[j])))
    return np.array(amps), np.array(rpm)
