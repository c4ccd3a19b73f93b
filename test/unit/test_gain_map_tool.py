"""acm-gain-map's command line: grids and times are checked before anything runs."""

from __future__ import annotations

import pytest

from acm_tools import gain_map_tool


@pytest.mark.parametrize(
    ('text', 'want'),
    [
        ('700:800:50', [700.0, 750.0, 800.0]),
        ('700:790:50', [700.0, 750.0]),
        ('0.1:0.3:0.1', [0.1, 0.2, 0.30000000000000004]),
        ('650,700,900', [650.0, 700.0, 900.0]),
        ('700', [700.0]),
    ],
)
def test_grids_are_parsed(text, want):
    assert gain_map_tool._grid(text, '--rpm-grid') == pytest.approx(want)


@pytest.mark.parametrize(
    ('args', 'needle'),
    [
        (['--rpm-grid', '700:800:0'], 'the step must be > 0'),
        (['--rpm-grid', '700:800:-50'], 'the step must be > 0'),
        (['--rpm-grid', '800:700:50'], 'stop is below start'),
        (['--rpm-grid', '700,650'], 'must increase'),
        (['--rpm-grid', 'a:b:c'], 'numbers'),
        (['--rpm-grid', '1:2'], 'three numbers'),
        (['--load-grid', 'nan,0.2'], 'finite'),
        (['--load-grid', ''], 'numbers'),
        (['--settle', '-1'], '--settle -1: must be >= 0'),
        (['--measure', '0'], '--measure 0: must be > 0'),
    ],
)
def test_bad_grids_and_times_are_one_line_and_exit_2(tmp_path, capsys, args, needle):
    rc = gain_map_tool.main(['record-lab', str(tmp_path / 'lab'), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'lab').exists()  # nothing recorded
