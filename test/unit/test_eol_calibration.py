"""The end-of-line calibration: its fit, its record, the rig, and the controller using it.

Pure cores (:mod:`acm_controller.core.calibration`) with synthetic data; the simulated
rig (:mod:`acm_tools.eol`) on the ideal unit and on a drawn one.
"""

from __future__ import annotations

import cmath
import dataclasses
import math

import numpy as np
import pytest

from acm_controller.core.calibration import (
    CalibrationError,
    EolCorrection,
    fit_path,
    load_record,
    record_from_rig,
    record_text,
    save_record,
    temperature_only,
)
from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.force import anti_vibration_phasors
from acm_model.mount import frequency_response
from acm_model.params import load_mount_params
from acm_model.settings import setting
from acm_plant_sim.core.hardware import draw_unit
from acm_tools import eol

STEPS = (15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0, 120.0)


def _synthetic_actuator(f):
    """A smooth force gain and T_yc mismatch: 0.8, 6 deg, a first-order roll-off."""
    return 0.8 * cmath.exp(0.1j) / (1 + 1j * f / 400.0)


def _synthetic_passive(f):
    return 1.05 * cmath.exp(-0.02j * f / 50.0)


def _record(**kw) -> EolCorrection:
    args = dict(
        frequencies_hz=STEPS,
        actuator_ratio=[_synthetic_actuator(f) for f in STEPS],
        passive_ratio=[_synthetic_passive(f) for f in STEPS],
        rig_temperature_c=23.0,
        meta={'unit': 'synthetic', 'rig': 'test', 'date_utc': 'now', 'commit': 'x'},
    )
    args.update(kw)
    return record_from_rig(**args)


def test_the_fit_recovers_a_known_correction():
    fit = fit_path(STEPS, [_synthetic_actuator(f) for f in STEPS])
    for f in np.geomspace(15.0, 120.0, 37):
        want = _synthetic_actuator(f)
        assert abs(fit.at(f) - want) / abs(want) < 0.002, f
    # outside the steps the edge's value holds
    assert fit.at(5.0) == pytest.approx(fit.at(15.0))
    assert fit.at(500.0) == pytest.approx(fit.at(120.0))
    c = _record()
    for f in (17.0, 33.0, 77.0):
        assert abs(c.at(f) - _synthetic_passive(f) / _synthetic_actuator(f)) < 0.003


def test_the_fit_refuses_a_broken_rig():
    with pytest.raises(CalibrationError, match='outside'):
        fit_path(STEPS, [10.0] * len(STEPS))
    with pytest.raises(CalibrationError, match='increasing'):
        fit_path((20.0, 15.0), (1.0, 1.0))
    with pytest.raises(CalibrationError, match='not smooth'):
        _record(actuator_ratio=[1.0 if i % 2 else 0.5 for i in range(len(STEPS))])


def test_the_record_round_trips(tmp_path):
    c = _record()
    path = tmp_path / 'eol.yaml'
    save_record(c, path)
    text = path.read_text()
    assert text.startswith('# ACM end-of-line calibration record')
    for key in ('rig_temperature_c', 'frequency_hz', 'actuator_ratio_real', 'passive_phase_rad'):
        assert key in text
    back = load_record(path)
    assert back.meta == c.meta and back.rig_temperature_c == 23.0
    assert back.frequencies_hz == c.frequencies_hz
    for f in (15.0, 26.0, 64.0, 120.0, 300.0):
        assert abs(back.at(f) - c.at(f)) < 1e-5


@pytest.mark.parametrize(
    ('edit', 'match'),
    [
        (lambda t: 'other: 1\n', 'no eol_calibration'),
        (lambda t: t.replace('acm-eol/1', 'acm-eol/9'), 'format'),
        (lambda t: t.replace('rig_temperature_c: 23.0', 'rig_temperature_c: hot'), 'rig_temp'),
        (lambda t: t.replace('frequency_hz: [15.0,', 'frequency_hz: [.nan,'), 'not finite'),
        (lambda t: t.replace('actuator_ratio_real: [', 'actuator_ratio_real: [9, '), 'one value'),
        (lambda t: t.replace('actuator_log_magnitude: [', 'actuator_log_magnitude: [1, '), 'fit'),
        (lambda t: t + '  : [\n', 'not valid YAML'),
    ],
)
def test_a_bad_record_is_refused_with_one_line(tmp_path, edit, match):
    path = tmp_path / 'bad.yaml'
    path.write_text(edit(record_text(_record())))
    with pytest.raises(CalibrationError, match=match) as exc:
        load_record(path)
    msg = str(exc.value)
    assert '\n' not in msg and msg.startswith(str(path))


def test_a_missing_record_is_refused():
    with pytest.raises(CalibrationError, match='file not found'):
        load_record('/nonexistent/eol.yaml')


def test_the_controller_multiplies_its_force_by_the_correction():
    mount = load_mount_params()
    c = _record()
    kw = dict(orders=[2.0], amplitude_n=[30.0], phase_rad=[0.4], speed_rad_s=78.54)
    plain = anti_vibration_phasors(mount, **kw)
    fixed = anti_vibration_phasors(mount, correction=c, **kw)
    f = float(plain.freq_hz[0])
    assert fixed.actuator_n[0] == pytest.approx(plain.actuator_n[0] * c.at(f))
    assert np.allclose(fixed.engine_m, plain.engine_m)  # the estimate's engine motion
    ctl = Controller(calibration=c)
    ctl.on_estimate(Estimate(0, True, 'OK', 0.0, 78.54, (2.0,), (30.0,), (0.4,)))
    assert ctl.phasors is not None
    assert ctl.phasors.actuator_n[0] == pytest.approx(fixed.actuator_n[0])


def test_the_controller_says_what_it_knows_beyond_the_datasheet():
    ctl = Controller(calibration=_record())
    assert ctl.inputs_text() == (
        'end-of-line record of synthetic (rig at 23 degC), no temperature input'
    )
    ctl.set_temperature(-20.0, source='ECU ambient')
    assert ctl.inputs_text().endswith('temperature input -20 degC (ECU ambient)')
    bare = Controller()
    bare.set_temperature(80.0, source='ECU coolant')
    assert bare.inputs_text() == 'no end-of-line record, temperature input 80 degC (ECU coolant)'


def test_the_temperature_input_carries_the_model():
    mount = load_mount_params()
    c = _record().with_model(mount)
    f = 25.0
    assert c.at_temperature(23.0, source='ECU ambient').at(f) == pytest.approx(c.at(f))
    cold = c.at_temperature(-20.0, source='ECU coolant')
    m_cold = __import__('acm_model.temperature', fromlist=['x']).mount_at_temperature(mount, -20)
    r0, rt = frequency_response(mount, f), frequency_response(m_cold, f)
    carry = rt.kyx[0] / r0.kyx[0] * r0.tyc[0] / rt.tyc[0]
    assert cold.at(f) == pytest.approx(c.at(f) * carry)
    assert 'ECU coolant' in cold.describe()
    with pytest.raises(CalibrationError, match='where it comes from'):
        c.at_temperature(-20.0, source='')
    with pytest.raises(CalibrationError, match='expected -40 to 125'):
        c.at_temperature(300.0, source='ECU')
    only = temperature_only(mount, -20.0, source='ECU ambient')
    assert only.at(f) == pytest.approx(carry)
    ctl = Controller()
    ctl.set_temperature(-20.0, source='ECU ambient')
    assert ctl.correction is not None and ctl.correction.at(f) == pytest.approx(carry)
    ctl.set_temperature(None)
    assert ctl.correction is None


def test_the_runner_is_predicted_with_the_mount_at_the_temperature_input():
    from acm_model.mount import runner_compliance
    from acm_model.temperature import mount_at_temperature

    mount = load_mount_params()
    est = Estimate(0, True, 'OK', 0.3, 2 * math.pi * 750 / 60, (2.0,), (60.0,), (0.4,))
    ctl = Controller()
    ctl.on_estimate(est)
    room = ctl.phasors
    ctl.set_temperature(-20.0, source='ECU ambient')
    cold = ctl.phasors
    # the force carries the temperature through the correction, the runner through the rubber
    assert cold.actuator_n[0] == pytest.approx(room.actuator_n[0] * ctl.correction.at(25.0))
    m_cold = mount_at_temperature(mount, -20.0)
    f = cold.freq_hz
    from_force = runner_compliance(m_cold, f) * cold.actuator_n
    assert cold.runner_from_force_m == pytest.approx(from_force)
    txc = frequency_response(m_cold, f).txc
    assert cold.runner_m == pytest.approx(txc * cold.engine_m + cold.runner_from_force_m)
    assert cold.engine_m == pytest.approx(room.engine_m)  # the estimate's, through the model
    # the stiffer cold rubber moves less for the same force
    assert abs(cold.runner_from_force_m[0] / cold.actuator_n[0]) < 0.9 * abs(
        room.runner_from_force_m[0] / room.actuator_n[0]
    )
    ctl.set_temperature(None)
    assert ctl.phasors.runner_m == pytest.approx(room.runner_m)


def test_on_the_ideal_unit_the_correction_is_one():
    steps = (20.0, 25.0, 40.0, 80.0)
    # against the model alone: the drive's own shortfall, a per cent or two
    raw = eol.calibrate_unit(None, frequencies_hz=steps, reference=False)
    for f in (20.0, 25.0, 33.0, 50.0, 80.0):
        assert abs(raw.at(f) - 1.0) < 0.05, (f, raw.at(f))
    for r in raw.passive_ratio:
        assert abs(r - 1.0) < 0.002
    # against the rig's golden unit (the datasheet unit): exactly 1, the ideal plant unaffected
    c = eol.calibrate_unit(None, frequencies_hz=steps)
    for f in (20.0, 25.0, 33.0, 50.0, 80.0):
        assert abs(c.at(f) - 1.0) < 1e-9, (f, c.at(f))


def test_on_a_drawn_unit_the_corrected_model_predicts_the_rig_better():
    unit = draw_unit(1, ambient_c=23.0)
    c = eol.calibrate_unit(unit, frequencies_hz=(15.0, 25.0, 40.0, 60.0, 80.0))
    # fresh steps between the calibration's: the load cell against both predictions
    for p in eol.measure_actuator_path(unit, frequencies_hz=(20.0, 33.0, 50.0)):
        tyc = complex(frequency_response(load_mount_params(), p.frequency_hz).tyc[0])
        model = tyc * p.drive
        corrected = model * c.actuator.at(p.frequency_hz)
        # (at least twice as close to the load cell as the model alone; 0.26 of the model's
        # error at 20 Hz, between the calibration's 15 and 25 Hz, with c0267c9's firmware)
        assert abs(p.measured_n - corrected) < 0.5 * abs(p.measured_n - model), p
    assert abs(c.at(25.0)) > 1.1  # the unit's coils and rubber give less than the model


def test_the_command_writes_a_record_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / 'ideal.yaml'
    assert eol.main(['--temperature', '23', '--out', str(out)]) == 0
    rec = load_record(out)
    assert rec.meta['unit'] == 'ideal' and abs(rec.at(25.0) - 1.0) < 0.05
    capsys.readouterr()
    assert eol.main(['--temperature', '400', '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('acm-eol: --temperature') and '\n' not in err
    assert eol.main(['--unit', '0', '--out', str(tmp_path / 'no' / 'x.yaml')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    assert eol.main(['--supply', '200', '--out', str(out)]) == 2
    assert capsys.readouterr().err.strip() == 'acm-eol: --supply 200.0: expected 6 to 60 V'
    assert math.isfinite(rec.rig_temperature_c)


@dataclasses.dataclass(frozen=True)
class _SettingsWithRecord(ControllerSettings):
    """The settings as the integration adds them (see the report of this change)."""

    calibration_file: str = setting('', unit='', description='EOL record')
    mount_temperature_source: str = setting('', unit='', description='source')
    mount_temperature_c: float = setting(23.0, unit='degC', description='input')


def test_the_controller_takes_the_record_and_the_temperature_from_its_settings(tmp_path):
    path = tmp_path / 'eol.yaml'
    save_record(_record(), path)
    ctl = Controller(_SettingsWithRecord(calibration_file=str(path)))
    assert ctl.correction is not None
    assert ctl.correction.at(25.0) == pytest.approx(load_record(path).at(25.0))
    assert Controller(_SettingsWithRecord()).correction is None
    hot = _SettingsWithRecord(
        calibration_file=str(path), mount_temperature_source='ECU coolant', mount_temperature_c=80
    )
    ctl.apply_settings(hot, now_ns=0)
    assert ctl.correction is not None and ctl.correction.temperature_c == 80.0
    assert 'ECU coolant' in ctl.correction.describe()
    with pytest.raises(CalibrationError, match='file not found'):
        Controller(_SettingsWithRecord(calibration_file=str(tmp_path / 'none.yaml')))
