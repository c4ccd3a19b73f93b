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
        (['--orders', '2', '2'], 'orders has repeated values'),
        (['--orders', '-1'], 'orders must hold positive multiples of 0.5'),
    ],
)
def test_bad_grids_and_times_are_one_line_and_exit_2(tmp_path, capsys, args, needle):
    rc = gain_map_tool.main(['record-lab', str(tmp_path / 'lab'), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'lab').exists()  # nothing recorded


def _engine_file(tmp_path, body: str):
    path = tmp_path / 'engine.yaml'
    path.write_text(body)
    return path


def test_the_shipped_engine_sim_file_is_the_default_engine():
    from pathlib import Path

    from acm_plant_sim.core.engine import EngineSettings

    shipped = Path(gain_map_tool.__file__).resolve().parents[2] / 'acm_plant_sim'
    shipped = shipped / 'config' / 'engine_sim.yaml'
    assert gain_map_tool.engine_from_params_file(shipped) == EngineSettings()


def test_an_engine_file_sets_the_engine_and_its_time_source_keys_are_not_engine(tmp_path):
    path = _engine_file(
        tmp_path,
        'engine_sim:\n  ros__parameters:\n    stroke_m: 0.0815\n    crank_inertia_kg_m2: 0.13\n'
        '    block_s: 0.01\n    participants: [auto]\n',
    )
    eng = gain_map_tool.engine_from_params_file(path)
    assert (eng.stroke_m, eng.crank_inertia_kg_m2) == (0.0815, 0.13)
    est = gain_map_tool.estimator_settings_for(eng)
    assert (est.stroke_m, est.crank_inertia_kg_m2) == (0.0815, 0.13)


@pytest.mark.parametrize(
    ('body', 'needle'),
    [
        ('engine_sim:\n  ros__parameters:\n    stroke_mm: 81.5\n', "unknown setting 'stroke_mm'"),
        ('engine_sim:\n  ros__parameters:\n    stroke_m: -1.0\n', 'stroke_m = -1.0 is out of'),
        ('mount_sim:\n  ros__parameters: {}\n', 'expected an engine_sim parameter file'),
        ('engine_sim: [1, 2]\n', 'expected an engine_sim parameter file'),
        ('engine_sim:\n  stroke_m: 0.08\n', 'expected ros__parameters under engine_sim'),
    ],
)
def test_bad_engine_files_are_one_line_and_exit_2(tmp_path, capsys, body, needle):
    path = _engine_file(tmp_path, body)
    out = tmp_path / 'map.yaml'
    rc = gain_map_tool.main(['insitu', '--engine-params', str(path), '--out', str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_engine_params_are_refused_with_bags_and_a_missing_file_is_named(tmp_path, capsys):
    rc = gain_map_tool.main(
        ['insitu', '--bags', str(tmp_path), '--engine-params', 'x.yaml', '--out', 'm.yaml']
    )
    assert rc == 2 and 'not with --bags' in capsys.readouterr().err
    rc = gain_map_tool.main(
        ['insitu', '--engine-params', str(tmp_path / 'none.yaml'), '--out', 'm.yaml']
    )
    err = capsys.readouterr().err
    assert rc == 2 and 'none.yaml: file not found' in err and len(err.strip().splitlines()) == 1


def test_compare_names_the_nodes_outside_the_other_map_and_refuses_no_overlap(tmp_path, capsys):
    from acm_estimator.core.gain_map import make_gain_map, save_gain_map

    def write(name, rpm, load, gain):
        g = [[[gain] * len(load) for _ in rpm]]
        path = tmp_path / name
        save_gain_map(make_gain_map([2.0], rpm, load, g), path)
        return str(path)

    a = write('a.yaml', [700.0, 800.0], [0.2, 0.9], 2.0 + 1.0j)
    b = write('b.yaml', [650.0, 850.0], [0.1, 0.5], 2.2 + 1.0j)
    c = write('c.yaml', [1000.0, 1100.0], [0.1, 0.5], 2.0 + 1.0j)
    assert gain_map_tool.main(['compare', '--maps', a, b]) == 0
    out = capsys.readouterr().out
    assert out.count('| outside B |') == 2 and '2 of 4 nodes of A lie outside' in out
    assert 'largest complex difference |G_b - G_a| / |G_a|: 8.9%' in out  # 0.2 / |2 + 1j|
    assert gain_map_tool.main(['compare', '--maps', a, c]) == 2
    err = capsys.readouterr().err
    assert "no grid node of map A lies inside map B's grid" in err
