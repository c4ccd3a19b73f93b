"""acm-demo's arguments: what reaches the controller, and bad values refused in one line."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from acm_tools import demo


def _args(**kw) -> argparse.Namespace:
    base = dict(
        mode='flux', supply=13.5, no_runner_sensing=False, calibration=None, temperature=23.0
    )
    return argparse.Namespace(**{**base, **kw})


def test_the_controller_gets_the_supply_and_the_drive():
    got = demo._controller_args(_args(supply=24.0, mode='shaped'))
    assert got == ['-p', 'mode:=shaped', '-p', 'supply_voltage_v:=24.0']


def test_a_drawn_unit_gets_its_record_and_the_ambient_as_ecu_input(tmp_path):
    rec = tmp_path / 'eol_unit3.yaml'
    got = demo._controller_args(_args(calibration=rec, temperature=-20.0, no_runner_sensing=True))
    assert '-p' in got and 'runner_sensing:=false' in got
    assert f'calibration_file:={Path(rec).resolve()}' in got
    assert 'mount_temperature_c:=-20.0' in got
    assert "mount_temperature_source:='ECU ambient'" in got


@pytest.mark.parametrize(
    ('argv', 'says'),
    [
        (['--supply', '100'], '--supply 100: expected 6 to 60 V'),
        (['--unit', '-5'], '--unit -5: expected -1 (ideal) or a seed'),
        (['--temperature', '200'], '--temperature 200: expected -40 to 125 degC'),
    ],
)
def test_bad_values_are_refused_with_one_line(argv, says, capsys, tmp_path):
    assert demo.main([*argv, '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize(
    'argv',
    [
        ['--unit', '3'],
        ['--temperature', '-20'],
        ['--no-eol'],
        ['--no-runner-sensing'],
        ['--baseline'],
        ['--bag-clock', 'wall'],
    ],
)
def test_the_two_mount_scenario_refuses_the_idle_scenarios_options(argv, capsys, tmp_path):
    rc = demo.main(['--scenario', 'two_mounts', *argv, '--out', str(tmp_path / 'out')])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'{argv[0]} goes with --scenario idle only' in err[0], err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize(
    'argv', [['--duration', '10'], ['--on-at', '2'], ['--unit', '1'], ['--baseline']]
)
def test_the_exciter_scenario_runs_its_own_program(argv, capsys, tmp_path):
    rc = demo.main(['--scenario', 'exciter', *argv, '--out', str(tmp_path / 'out')])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'{argv[0]} does not go with --scenario exciter' in err[0], err
    assert not (tmp_path / 'out').exists()
