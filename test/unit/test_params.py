"""Parameter files of acm_model: shipped values and one-line errors for bad files."""

from __future__ import annotations

import pytest

from acm_model.errors import ParameterError
from acm_model.params import load_actuator_params, load_mount_params


def test_shipped_tables_load_in_si():
    mp = load_mount_params()
    assert mp.main_stiffness_n_per_m == 1.6e5
    assert mp.piston_area_m2 == pytest.approx(3337e-6)
    ap = load_actuator_params()
    assert ap.coil_turns == 400
    assert ap.max_current_a == 4.0


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(ParameterError, match=r'nope\.yaml: file not found'):
        load_mount_params(tmp_path / 'nope.yaml')


def test_malformed_yaml_is_one_line(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('mount: [unclosed\n')
    with pytest.raises(ParameterError, match='not valid YAML') as info:
        load_mount_params(f)
    assert '\n' not in str(info.value)


def test_a_binary_file_is_one_line(tmp_path):
    f = tmp_path / 'mount.yaml'
    f.write_bytes(bytes([0xBF, 0x00, 0xFF]) * 100)
    for load in (load_mount_params, load_actuator_params):
        with pytest.raises(ParameterError, match=r'mount\.yaml: not a YAML text file') as info:
            load(f)
        assert '\n' not in str(info.value)


def test_missing_and_bad_keys_are_named(tmp_path):
    f = tmp_path / 'm.yaml'
    f.write_text('mount:\n  main_stiffness_n_per_m: 1.0\n')
    with pytest.raises(ParameterError, match="missing key 'volumetric_compliance_m5_per_n'"):
        load_mount_params(f)
    good = load_mount_params().__dict__
    lines = ['mount:'] + [f'  {k}: {v}' for k, v in good.items()]
    lines[1] = '  main_stiffness_n_per_m: -5'
    f.write_text('\n'.join(lines))
    with pytest.raises(ParameterError, match='main_stiffness_n_per_m must be finite and > 0'):
        load_mount_params(f)
    lines[1] = '  main_stiffness_n_per_m: stiff'
    f.write_text('\n'.join(lines))
    with pytest.raises(ParameterError, match="must be a number, got 'stiff'"):
        load_mount_params(f)


def test_min_gap_must_be_below_nominal_gap(tmp_path):
    good = load_actuator_params().__dict__
    lines = ['actuator:'] + [f'  {k}: {v}' for k, v in good.items() if k != 'min_gap_m']
    lines.append('  min_gap_m: 0.002')
    f = tmp_path / 'a.yaml'
    f.write_text('\n'.join(lines))
    with pytest.raises(ParameterError, match='min_gap_m'):
        load_actuator_params(f)
