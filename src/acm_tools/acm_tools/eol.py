"""``acm-eol``: the end-of-line calibration of one mount on a test rig, and its record.

The production line measures each mount once, on a rig: the engine side on a shaker
(or held still) and the chassis side on a force sensor. In the simulation that is the
unit's :class:`~acm_plant_sim.core.mount_plant.MountPlant` with a fixed base, its
transmitted force ``F_y`` the rig's load cell (legitimate on a rig, never in the car),
at the rig's temperature. Two stepped-sine measurements:

* **actuator path** (engine side held still): the controller's own command path drives
  the coils. A :class:`~acm_controller.core.controller.Controller` (the car's drive, its
  runner sensing off) is handed a synthetic estimate at the step's frequency, so it plans
  the flux (or current) windows for an actuator force ``C`` through the model,
  ``C = -F / T_yc``; the rig's amplifier runs them exactly as ``run_loop`` does
  (``plant.schedule.offer``). Measured: ``F_y / (T_yc,model C)``, the force gain of the
  coils (pole area, iron gap, leakage, saturation, the drive) times the unit's ``T_yc``
  over the model's (rubber, fluid).
* **passive path** (the shaker, ACM off): ``F_y / (K_yx,model X)`` for a known engine
  displacement ``X``: the unit's passive stiffness over the model's. The controller's
  estimate of the chassis force comes from a gain map made on the model's mount, so the
  unit's passive path scales what really has to be cancelled.

Each measured point is a complex ratio (1 on a unit that is the model);
:func:`acm_controller.core.calibration.fit_path` fits each path smoothly in log
frequency and :func:`acm_controller.core.calibration.record_from_rig` makes the record,
written as commented YAML by :func:`acm_controller.core.calibration.save_record`.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import math
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from acm_controller.core.calibration import (
    CalibrationError,
    EolCorrection,
    record_from_rig,
    save_record,
)
from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_model.mount import frequency_response
from acm_model.params import load_actuator_params, load_mount_params
from acm_model.temperature import mount_at_temperature
from acm_plant_sim.core.hardware import HardwareUnit, draw_unit, ideal_unit
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings
from acm_tools.loop import feed_coil_sense

__all__ = [
    'RIG_FREQUENCIES_HZ',
    'RigPoint',
    'calibrate_unit',
    'main',
    'measure_actuator_path',
    'measure_passive_path',
]

BLOCK_NS = 10_000_000

RIG_FREQUENCIES_HZ = (15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 50.0, 60.0, 70.0, 80.0, 100.0, 120.0)
"""Steps of the stepped sine [Hz]: the firing order (order 2) from 450 to 3600 rev/min,
idle's 25 Hz among them. Not beyond: near 160 Hz the model's T_yc has its zero (the
runner's anti-resonance), where a ratio to the model means nothing and no controller
cancels through the actuator."""

RIG_KNEE_HZ = 45.0
"""Above this frequency the rig asks for less force, ``(RIG_KNEE_HZ / f)^2`` of its
``force_n`` [Hz]: what a warm coil's drive reaches within the supply."""

RIG_ORDER = 2.0
"""The engine order the rig's synthetic estimate carries (the controller's default)."""


@dataclass(frozen=True)
class RigPoint:
    """One step of a stepped sine: the measured ratio to the model at ``frequency_hz``."""

    frequency_hz: float
    ratio: complex  # measured F_y over the model's F_y for the same drive [1]
    drive: complex  # the drive's phasor: C [N] (actuator path) or X [m] (passive path)
    measured_n: complex  # the load cell's phasor [N]


def _phasor(t_s: np.ndarray, y: np.ndarray, f_hz: float, phase0: float = 0.0) -> complex:
    """``Y`` of ``y = Re(Y e^{j (2 pi f t + phase0)})`` over a whole number of periods."""
    n_per = math.floor((t_s[-1] - t_s[0]) * f_hz)
    if n_per < 2:
        raise ValueError(f'{f_hz:g} Hz: fewer than two periods to measure')
    keep = t_s < t_s[0] + n_per / f_hz
    arg = 2 * math.pi * f_hz * t_s[keep] + phase0
    return complex(2.0 * np.mean(y[keep] * np.exp(-1j * arg)))


def _rig_plant(unit: HardwareUnit | None, supply_voltage_v: float = 13.5) -> MountPlant:
    """The rig: the chassis side fixed, the unit's amplifier on the car's bus."""
    return MountPlant(
        MountSettings(chassis='fixed', supply_voltage_v=supply_voltage_v),
        load_mount_params(),
        load_actuator_params(),
        **({} if unit is None else {'unit': unit}),
    )


def measure_actuator_path(
    unit: HardwareUnit | None,
    *,
    frequencies_hz: Sequence[float] = RIG_FREQUENCIES_HZ,
    force_n: float = 50.0,
    rig_temperature_c: float = 23.0,
    settle_s: float = 0.4,
    measure_s: float = 0.4,
    controller: ControllerSettings | None = None,
) -> list[RigPoint]:
    """The actuator path of ``unit`` on the rig, through the controller's command path.

    Per step, the engine side still: a controller (``controller``'s settings, the runner
    sensing off) gets a synthetic estimate of order :data:`RIG_ORDER` at the crank speed
    that puts it at the step's frequency, asking for an actuator force of amplitude
    ``force_n``; after ``settle_s`` the load cell's phasor over ``measure_s`` is set
    against the model's ``T_yc C`` (the model at ``rig_temperature_c``).
    """
    nominal = load_mount_params()
    model_rig = mount_at_temperature(nominal, rig_temperature_c)
    base = replace(controller or ControllerSettings(), runner_sensing=False)
    plant = _rig_plant(unit, base.supply_voltage_v)
    base = replace(base, orders=(RIG_ORDER,), enable=False)
    base = replace(base, window_s=base.window_for_block(BLOCK_NS) or base.window_s)
    # The controller plans with the nominal (23 degC) model, as in the car.
    ctl = Controller(base, nominal, load_actuator_params())
    t_ns = 0
    ctl.set_enabled(True, now_ns=t_ns)
    out_pts = []
    rate_x = 2000.0
    for f in frequencies_hz:
        w = 2 * math.pi * float(f) / RIG_ORDER
        tyc_nom = complex(frequency_response(nominal, float(f)).tyc[0])
        tyc_rig = complex(frequency_response(model_rig, float(f)).tyc[0])
        # above RIG_KNEE_HZ less force, so that the drive stays within the supply of a
        # warm coil (R 4.7 ohm: 22 N at 80 Hz on 13.5 V)
        c = complex(force_n * min(1.0, RIG_KNEE_HZ / float(f)) ** 2)  # C = |C| e^{j 0}
        chassis = -tyc_nom * c  # the estimate the controller cancels with C
        t0_ns = t_ns
        ts, ys, planned = [], [], []
        for _ in range(round((settle_s + measure_s) * 1e9 / BLOCK_NS)):
            end = t_ns + BLOCK_NS
            out = plant.advance(
                t_ns, end, x_start_ns=t_ns, x_rate_hz=rate_x, x_m=np.zeros(round(rate_x / 100))
            )
            feed_coil_sense(ctl, out)
            if (t_ns - t0_ns) * 1e-9 >= settle_s:
                ts.append(
                    out.start_ns + np.arange(len(out.transmitted_force_n)) / out.rate_hz * 1e9
                )
                ys.append(out.transmitted_force_n)
            t_ns = end
            angle = math.fmod(w * (t_ns - t0_ns) * 1e-9, 4 * math.pi)
            ctl.on_estimate(
                Estimate(
                    t_ns,
                    True,
                    'OK',
                    angle,
                    w,
                    (RIG_ORDER,),
                    (abs(chassis),),
                    (math.atan2(chassis.imag, chassis.real),),
                )
            )
            win = ctl.command(t_ns, now_ns=t_ns)
            if (t_ns - t0_ns) * 1e-9 > settle_s:
                planned.append(win.force_amplitude_n * np.exp(1j * win.force_phase_rad))
            plant.schedule.offer(
                start_ns=win.start_time_ns,
                rate_hz=win.sample_rate_hz,
                current_1_a=win.current_1_a,
                current_2_a=win.current_2_a,
                voltage_ff_1_v=win.voltage_ff_1_v,
                voltage_ff_2_v=win.voltage_ff_2_v,
                enable=win.enable,
                flux_1_wb=win.flux_1_wb,
                flux_2_wb=win.flux_2_wb,
            )
        t = (np.concatenate(ts) - t0_ns) * 1e-9
        y = _phasor(t, np.concatenate(ys), float(f))
        # the force the drive planned (the request within the drive's limits)
        c_plan = complex(np.mean(planned))
        if abs(c_plan) < 0.5 * abs(c):
            raise CalibrationError(
                f'{f:g} Hz: the drive planned {abs(c_plan):.3g} N of the {abs(c):.3g} N asked'
            )
        out_pts.append(RigPoint(float(f), y / (tyc_rig * c_plan), c_plan, y))
    return out_pts


def measure_passive_path(
    unit: HardwareUnit | None,
    *,
    frequencies_hz: Sequence[float] = RIG_FREQUENCIES_HZ,
    amplitude_m: float = 1.0e-4,
    rig_temperature_c: float = 23.0,
    settle_s: float = 0.3,
    measure_s: float = 0.3,
) -> list[RigPoint]:
    """The passive path of ``unit`` on the rig: the shaker, the ACM off.

    ``x = amplitude_m cos(2 pi f t)`` on the engine side per step; the load cell's phasor
    over ``measure_s`` (after ``settle_s``) against the model's ``K_yx X`` (the model at
    ``rig_temperature_c``).
    """
    model_rig = mount_at_temperature(load_mount_params(), rig_temperature_c)
    plant = _rig_plant(unit)
    rate_x = 20000.0
    t_ns = 0
    pts = []
    for f in frequencies_hz:
        kyx = complex(frequency_response(model_rig, float(f)).kyx[0])
        t0_ns = t_ns
        ts, ys = [], []
        n_x = round(rate_x * BLOCK_NS * 1e-9)
        for _ in range(round((settle_s + measure_s) * 1e9 / BLOCK_NS)):
            end = t_ns + BLOCK_NS
            tx = (t_ns - t0_ns) * 1e-9 + np.arange(n_x) / rate_x
            # a smooth start: the shaker fades in over the first 50 ms of a step
            x = amplitude_m * np.cos(2 * math.pi * f * tx) * np.minimum(tx / 0.05, 1.0)
            out = plant.advance(t_ns, end, x_start_ns=t_ns, x_rate_hz=rate_x, x_m=x)
            if (t_ns - t0_ns) * 1e-9 >= settle_s:
                ts.append(
                    out.start_ns + np.arange(len(out.transmitted_force_n)) / out.rate_hz * 1e9
                )
                ys.append(out.transmitted_force_n)
            t_ns = end
        t = (np.concatenate(ts) - t0_ns) * 1e-9
        y = _phasor(t, np.concatenate(ys), float(f))
        pts.append(RigPoint(float(f), y / (kyx * amplitude_m), complex(amplitude_m), y))
    return pts


def _commit() -> str:
    try:
        return subprocess.run(
            ['git', 'rev-parse', '--short', 'HEAD'],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


@functools.lru_cache(maxsize=8)
def golden_unit(
    frequencies_hz: tuple[float, ...], mode: str, supply_voltage_v: float = 13.5
) -> tuple[tuple[complex, ...], tuple[complex, ...]]:
    """The rig's golden (reference) unit: the datasheet unit's actuator and passive ratios.

    Measured once per rig and drive (here: the simulator's ideal model, against the model
    at 23 degC). Its actuator ratio is the drive's own shortfall on the unit the
    controller was tuned on (:mod:`acm_controller.core.calibration`, reference unit).
    """
    settings = ControllerSettings(mode=mode, supply_voltage_v=supply_voltage_v)
    act = measure_actuator_path(None, frequencies_hz=frequencies_hz, controller=settings)
    pas = measure_passive_path(None, frequencies_hz=frequencies_hz)
    return tuple(p.ratio for p in act), tuple(p.ratio for p in pas)


def calibrate_unit(
    unit: HardwareUnit | None,
    *,
    rig_temperature_c: float = 23.0,
    frequencies_hz: Sequence[float] = RIG_FREQUENCIES_HZ,
    controller: ControllerSettings | None = None,
    passive: bool = True,
    reference: bool = True,
) -> EolCorrection:
    """The EOL routine of one unit on the rig (both paths, the fit): its correction.

    ``reference``: the ratios are taken over the rig's golden unit's
    (:func:`golden_unit`; False: over the model's alone).
    """
    ctl = controller or ControllerSettings()
    freqs = tuple(float(f) for f in frequencies_hz)
    golden = golden_unit(freqs, ctl.mode, ctl.supply_voltage_v) if reference else None
    mode = ctl.mode
    act = measure_actuator_path(
        unit,
        frequencies_hz=frequencies_hz,
        rig_temperature_c=rig_temperature_c,
        controller=controller,
    )
    pas = (
        measure_passive_path(
            unit, frequencies_hz=frequencies_hz, rig_temperature_c=rig_temperature_c
        )
        if passive
        else None
    )
    label = 'ideal' if unit is None else unit.label
    return record_from_rig(
        frequencies_hz=[p.frequency_hz for p in act],
        actuator_ratio=[p.ratio for p in act],
        passive_ratio=None if pas is None else [p.ratio for p in pas],
        reference_actuator_ratio=None if golden is None else golden[0],
        reference_passive_ratio=None if golden is None else golden[1],
        rig_temperature_c=rig_temperature_c,
        meta={
            'unit': label,
            'rig': 'simulated EOL rig: fixed base, load cell F_y, shaker on the engine side '
            '(acm_tools.eol)',
            'date_utc': datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%dT%H:%M:%SZ'),
            'commit': _commit(),
            'drive': mode,
            'excitation': f'actuator force 50 N up to {RIG_KNEE_HZ:g} Hz, 50 N '
            f'({RIG_KNEE_HZ:g} Hz / f)^2 above, on {ctl.supply_voltage_v:g} V; shaker 0.1 mm',
        },
    )


def idle_run(
    seed: int | None,
    ambient_c: float,
    *,
    calibration: EolCorrection | None = None,
    temperature: tuple[float, str] | None = None,
    controller: ControllerSettings | None = None,
    on_s: float = 10.0,
    enable_at_s: float = 3.0,
) -> dict:
    """Unit ``seed`` at ``ambient_c`` at idle in the batch loop, every effect on.

    With ``calibration`` (its EOL record) and ``temperature`` (the controller's input);
    :func:`acm_tools.bench.control.idle_frames`' figures (median, worst frame).
    """
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.bench.control import idle_frames
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    res = run_loop(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
        mode=(controller or ControllerSettings()).mode,
        controller=controller,
        enable_at_s=enable_at_s,
        duration_s=enable_at_s + on_s,
        unit=None if seed is None else draw_unit(seed, ambient_c=ambient_c),
        calibration=calibration,
        temperature=temperature,
    )
    return idle_frames(res, enable_at_s=enable_at_s)


def main(argv: Sequence[str] | None = None) -> int:
    """``acm-eol --unit SEED --temperature C --out FILE``: calibrate one unit, write its record."""
    p = argparse.ArgumentParser(
        prog='acm-eol',
        description='End-of-line calibration of one simulated mount on a rig with a load cell: '
        "stepped sines through the controller's command path and a shaker, the fitted "
        'correction written as a YAML record the controller loads.',
    )
    p.add_argument(
        '--unit', type=int, default=None, help='seed of the drawn unit (omit: the ideal unit)'
    )
    p.add_argument(
        '--temperature', type=float, default=23.0, help='rig temperature [degC] (default 23)'
    )
    p.add_argument('--mode', default='flux', help='the drive the controller uses (default flux)')
    p.add_argument(
        '--supply',
        type=float,
        default=13.5,
        help="the unit's amplifier supply on the rig, as in the car [V] (default 13.5)",
    )
    p.add_argument('--no-passive', action='store_true', help='skip the shaker (passive path)')
    p.add_argument('--out', required=True, help='record file to write (YAML)')
    a = p.parse_args(argv)
    try:
        if not (math.isfinite(a.temperature) and -40.0 <= a.temperature <= 125.0):
            raise CalibrationError(f'--temperature {a.temperature}: expected -40 to 125 degC')
        if not (math.isfinite(a.supply) and 6.0 <= a.supply <= 60.0):
            raise CalibrationError(f'--supply {a.supply}: expected 6 to 60 V')
        if a.unit is not None and a.unit < 0:
            raise CalibrationError(f'--unit {a.unit}: expected a seed >= 0')
        out = Path(a.out)
        if out.parent and not out.parent.exists():
            raise CalibrationError(f'--out {a.out}: folder {out.parent} does not exist')
        unit = ideal_unit() if a.unit is None else draw_unit(a.unit, ambient_c=a.temperature)
        settings = ControllerSettings(mode=a.mode, supply_voltage_v=a.supply)
        settings.validate()
        rec = calibrate_unit(
            None if a.unit is None else unit,
            rig_temperature_c=a.temperature,
            controller=settings,
            passive=not a.no_passive,
        )
        save_record(rec, out)
    except (CalibrationError, ValueError) as exc:
        print(f'acm-eol: {exc}', file=sys.stderr)
        return 2
    print(f'acm-eol: wrote {out} ({rec.meta.get("unit")}, rig at {a.temperature:g} degC)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
