"""The acm-model console script: Fig. 8 files and one-line errors."""

from __future__ import annotations

import csv
import shutil
import subprocess

import numpy as np


def _run(*args, cwd=None):
    exe = shutil.which('acm-model')
    assert exe, 'acm-model is not on PATH: run `make setup`'
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


def test_bode_writes_csv_and_png_with_sensible_curves(tmp_path):
    r = _run('bode', '--out', str(tmp_path / 'm'))
    assert r.returncode == 0, r.stderr
    png = tmp_path / 'm' / 'fig8_frequency_response.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with (tmp_path / 'm' / 'fig8_frequency_response.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    f = np.array([float(r['freq_hz']) for r in rows])
    k = np.array([float(r['stiffness_n_per_m']) for r in rows])
    la = np.array([float(r['loss_angle_deg']) for r in rows])
    assert f[0] == 1.0 and f[-1] == 200.0
    assert 1.8e5 < k[0] < 1.9e5  # near the static stiffness at 1 Hz
    assert 2.0 < f[np.argmax(la)] < 10.0  # loss-angle peak at a few Hz
    assert 'static stiffness 184.0 kN/m' in r.stdout


def test_bad_parameter_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('mount: {main_stiffness_n_per_m: 1}\n')
    r = _run('--mount', str(bad), 'bode', '--out', str(tmp_path / 'x'))
    assert r.returncode == 2
    assert r.stderr.count('\n') == 1
    assert 'bad.yaml: missing key' in r.stderr
    assert 'Traceback' not in r.stderr


def test_bad_frequency_range_is_refused(tmp_path):
    r = _run('bode', '--fmin', '10', '--fmax', '5', '--out', str(tmp_path))
    assert r.returncode == 2 and '--fmin' in r.stderr


def test_too_many_points_are_refused_before_any_work(tmp_path):
    r = _run('bode', '--points', '100000000', '--out', str(tmp_path / 'x'))
    assert r.returncode == 2 and '--points must be from 2 to 100000' in r.stderr, r.stderr
    assert not (tmp_path / 'x').exists()


def test_a_binary_parameter_file_is_one_line_and_exit_2(tmp_path):
    junk = tmp_path / 'junk.yaml'
    junk.write_bytes(bytes(range(128, 256)) * 8)
    for flag in ('--mount', '--actuator'):
        r = _run(flag, str(junk), 'info')
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().splitlines() == [
            f'acm-model: {junk}: not a YAML text file (byte 0x80 at offset 0 is not UTF-8)'
        ]
