"""Controller settings, their YAML parameter files and the streaming API's contract."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from acm_controller.core.controller import Controller, ControllerSettings, Estimate
from acm_controller.core.fxlms import FxlmsSettings
from acm_model.errors import ParameterError
from acm_model.params import load_actuator_params, load_mount_params
from acm_model.settings import settings_from_mapping

PKG = Path(__file__).resolve().parents[2] / 'src' / 'acm_controller'
W = 2 * math.pi * 1500 / 60


@pytest.mark.parametrize(
    ('cls', 'name', 'node'),
    [
        (ControllerSettings, 'controller.yaml', 'controller'),
        (FxlmsSettings, 'fxlms_controller.yaml', 'fxlms_controller'),
    ],
)
def test_parameter_file_lists_every_setting_with_its_default_and_a_comment(cls, name, node):
    path = PKG / 'config' / name
    params = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    assert list(params) == [f.name for f in dataclasses.fields(cls)]
    assert settings_from_mapping(cls, params, origin=str(path)) == cls()
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        m = re.match(r'^    (\w+): ', line)
        if m:
            commented = '  # ' in line or lines[i - 1].strip().startswith('#')
            assert commented, f'{name}: {m.group(1)} has no unit/meaning comment'


def test_bad_settings_are_named_in_one_line():
    with pytest.raises(ParameterError, match="mode = 'sine' is not allowed: one of flux, shaped"):
        settings_from_mapping(ControllerSettings, {'mode': 'sine'})
    with pytest.raises(ParameterError, match=r'sample_rate_hz = 1000\.0 is out of range'):
        settings_from_mapping(ControllerSettings, {'sample_rate_hz': 1000.0})
    with pytest.raises(ParameterError, match=r'watchdog_ramp_s \(.*\) must not exceed watchdog_s'):
        settings_from_mapping(ControllerSettings, {'watchdog_s': 0.01, 'watchdog_ramp_s': 0.02})
    with pytest.raises(ParameterError, match='orders must list at least one'):
        settings_from_mapping(ControllerSettings, {'orders': []})
    with pytest.raises(ParameterError, match="orders must be numbers > 0, got 'two'"):
        settings_from_mapping(ControllerSettings, {'orders': ['two']})


def test_parameter_files_load_by_path(tmp_path):
    ctl = Controller(ControllerSettings())  # '' = the shipped Tables 2 and 3
    assert ctl.mount == load_mount_params() and ctl.actuator == load_actuator_params()
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(ParameterError, match=r'nope\.yaml: file not found'):
        Controller(ControllerSettings(mount_params_file=str(missing)))


def _estimates(n, *, orders=(2.0, 4.0), amps=(25.0, 6.0)):
    return [
        Estimate(
            k * 10_000_000,
            True,
            'OK',
            (W * k * 0.01) % (4 * math.pi),
            W,
            orders,
            amps,
            (0.3, -1.1),
        )
        for k in range(n)
    ]


def test_batch_run_equals_the_streaming_calls_and_is_deterministic():
    est = _estimates(40)
    batch = Controller().run(est, lead_ns=10_000_000)
    again = Controller().run(est, lead_ns=10_000_000)
    ctl = Controller()
    for e, b, a in zip(est, batch, again, strict=True):
        ctl.on_estimate(e)
        s = ctl.command(e.stamp_ns + 10_000_000, now_ns=e.stamp_ns)
        np.testing.assert_array_equal(s.current_1_a, b.current_1_a)
        np.testing.assert_array_equal(a.current_2_a, b.current_2_a)
        np.testing.assert_array_equal(a.voltage_ff_1_v, b.voltage_ff_1_v)


def test_command_window_fields_follow_the_coil_command_contract():
    settings = ControllerSettings(orders=(2.0,), ramp_s=0.0, mode='shaped')
    ctl = Controller(settings)
    windows = ctl.run(_estimates(30), lead_ns=10_000_000)
    w = windows[-1]
    assert w.start_time_ns == 29 * 10_000_000 + 10_000_000 and w.sample_rate_hz == 20000.0
    assert w.current_1_a.size == w.current_2_a.size == 600  # 30 ms > one 10 ms block
    assert w.voltage_ff_1_v.size == 600 and np.max(np.abs(w.voltage_ff_1_v)) <= 13.5
    # (18 mH at 13.5 V: the sine's zero crossings need more, so the fundamental is pre-distorted.)
    assert w.enable and w.mode == 'shaped' and not w.saturated
    assert w.reason in ('ok', 'supply-limited: fundamental pre-distorted')
    assert w.force_amplitude_n == pytest.approx(abs(ctl.phasors.actuator_n[0]))
    assert w.force_phase_rad == pytest.approx(float(np.angle(ctl.phasors.actuator_n[0])))
    with pytest.raises(ValueError, match='read-only'):
        w.current_1_a[0] = 1.0
    # Orders the settings do not cancel are ignored; no cancelled order at all says so.
    only4 = Controller(ControllerSettings(orders=(6.0,)))
    out = only4.run(_estimates(3), lead_ns=0)[-1]
    assert not out.enable and 'none of the orders' in out.reason
    # Without pre-compensation no feed-forward is sent.
    raw = Controller(ControllerSettings(precompensation=False, mode='shaped')).run(_estimates(3))[
        -1
    ]
    assert raw.voltage_ff_1_v.size == 0 and raw.current_1_a.size == 600
    assert raw.flux_1_wb.size == 0
    # The flux drive (the default) sends fluxes and the currents they need, no feed-forward.
    fw = Controller(ControllerSettings(orders=(2.0,), ramp_s=0.0)).run(_estimates(30))[-1]
    assert fw.mode == 'flux' and fw.flux_1_wb.size == fw.current_1_a.size == 600
    assert fw.voltage_ff_1_v.size == 0 and fw.enable and fw.limit in ('', 'supply')
    assert np.all(fw.flux_1_wb >= 0) and np.all(fw.current_1_a <= 4.0)


def test_an_out_of_order_estimate_is_ignored():
    ctl = Controller()
    est = _estimates(5)
    for e in est:
        ctl.on_estimate(e)
    before = ctl.phasors
    ctl.on_estimate(dataclasses.replace(est[1], amplitude_n=(99.0, 1.0)))
    assert ctl.phasors is before


def test_no_ros_import_in_the_controller_core():
    for path in (PKG / 'acm_controller' / 'core').glob('*.py'):
        text = path.read_text()
        for mod in ('rclpy', 'acm_msgs'):
            assert f'import {mod}' not in text and f'from {mod}' not in text, path


def test_command_windows_outlast_two_blocks():
    s = ControllerSettings()  # 30 ms
    assert s.window_for_block(10_000_000) is None  # 3 blocks of the default 10 ms
    assert s.window_for_block(15_000_000) is None  # exactly 2
    assert s.window_for_block(20_000_000) == pytest.approx(0.05)  # 2.5 blocks
    assert s.window_for_block(0) is None  # a zero-length first block says nothing
    longer = dataclasses.replace(s, window_s=0.08)
    assert longer.window_for_block(40_000_000) is None
    assert FxlmsSettings().window_for_block(20_000_000) == pytest.approx(0.05)


def test_only_the_flux_drive_takes_the_sense_block_a_block_late():
    # The current drives' negative stiffness needs the runner of the block itself.
    assert ControllerSettings().sense_lag == 1  # flux, the default
    assert dataclasses.replace(ControllerSettings(), sense_lag_blocks=0).sense_lag == 0
    for mode in ('shaped', 'naive', 'bias'):
        assert dataclasses.replace(ControllerSettings(), mode=mode).sense_lag == 0
    assert FxlmsSettings().sense_lag == 1  # the FxLMS peer drives the flux too
    with pytest.raises(ParameterError, match='sense_lag_blocks'):
        settings_from_mapping(ControllerSettings, {'sense_lag_blocks': 2}, 'controller')
