"""Gain maps built from lab bags that the simulator's node graph recorded.

``acm-gain-map record-lab`` runs engine_sim, mount_sim and ``record --sync``
(in situ also a disabled controller) as real processes; ``acm-gain-map
prebuilt|insitu --bags`` builds the map from the bags. The graph gives the
same numbers as the simulator cores in one process, so the maps from bags
must equal the maps from simulated records; the in-situ map (no lab sensor)
must be near the load cell's.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from helpers.procs import node_argv, ros_environment

pytestmark = pytest.mark.ros

GRID = ['--rpm-grid', '700,800', '--load-grid', '0.2', '--settle', '1.0', '--measure', '1.0']


def _gain_map(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*node_argv('acm_tools', 'acm-gain-map'), *args],
        text=True,
        capture_output=True,
        env=ros_environment(),
        timeout=timeout,
    )


@pytest.fixture(scope='module')
def lab(tmp_path_factory, ros_domain) -> Path:
    """Load-cell and in-situ lab bags of two grid nodes, and one coast-down."""
    top = tmp_path_factory.mktemp('lab')
    for kind, extra in (('cell', []), ('insitu', ['--insitu', '--no-coast-down'])):
        r = _gain_map('record-lab', str(top / kind), *GRID, *extra)
        assert r.returncode == 0, r.stdout + r.stderr
    return top


def _gains(path: Path) -> np.ndarray:
    from acm_estimator.core.gain_map import load_gain_map

    gm = load_gain_map(path)
    return np.array([complex(gm.lookup(rpm, 0.2).gain[0]) for rpm in (700.0, 800.0)])


def test_record_lab_writes_one_bag_per_grid_node_and_a_coast_down(lab):
    assert sorted(p.name for p in (lab / 'cell').iterdir()) == [
        'coast_down',
        'rpm0700_load0.20',
        'rpm0800_load0.20',
    ]
    assert sorted(p.name for p in (lab / 'insitu').iterdir()) == [
        'rpm0700_load0.20',
        'rpm0800_load0.20',
    ]
    for bag in (lab / 'insitu').iterdir():
        assert (bag / 'metadata.yaml').is_file()


def test_prebuilt_map_from_bags_equals_the_map_from_simulated_records(lab, tmp_path):
    r = _gain_map('prebuilt', '--bags', str(lab / 'cell'), '--out', str(tmp_path / 'bag.yaml'))
    assert r.returncode == 0, r.stderr
    assert 'learned from' in (tmp_path / 'bag.yaml').read_text()  # the coast-down was used
    r = _gain_map('prebuilt', *GRID, '--out', str(tmp_path / 'sim.yaml'))
    assert r.returncode == 0, r.stderr
    g_bag, g_sim = _gains(tmp_path / 'bag.yaml'), _gains(tmp_path / 'sim.yaml')
    assert np.all(np.abs(g_bag) > 5.0)  # N/(rad/s): a real gain, not an empty map
    np.testing.assert_allclose(g_bag, g_sim, rtol=1e-3)


def test_insitu_map_from_coil_bags_is_near_the_load_cell_map(lab, tmp_path):
    r = _gain_map('prebuilt', '--bags', str(lab / 'cell'), '--out', str(tmp_path / 'cell.yaml'))
    assert r.returncode == 0, r.stderr
    r = _gain_map(
        'insitu',
        '--bags',
        str(lab / 'insitu'),
        '--coast-down',
        str(lab / 'cell' / 'coast_down'),
        '--out',
        str(tmp_path / 'insitu.yaml'),
    )
    assert r.returncode == 0, r.stderr
    g_cell, g_situ = _gains(tmp_path / 'cell.yaml'), _gains(tmp_path / 'insitu.yaml')
    err = np.abs(g_situ / g_cell - 1)
    phase = np.degrees(np.abs(np.angle(g_situ / g_cell)))
    print(f'\nin situ vs load cell: {np.round(100 * err, 2)} %, {np.round(phase, 2)} deg')
    assert np.all(err < 0.03) and np.all(phase < 2.0)  # measured: 0.4-0.6 %, 0.2-0.3 deg


@pytest.mark.parametrize(
    'case, expect',
    [
        ('vehicle', 'no /lab/transmitted_force in the bag'),
        ('cell_as_insitu', 'no /acm/coil_sense in the bag'),
        ('missing_node', 'no bag for 1 grid node(s): 750 rev/min load 0.20'),
        ('one_speed', 'a map needs at least two'),
        ('twice', 'give one bag per grid node'),
        ('not_a_bag', 'not a bag'),
        ('coast_without_fuel_cut', 'tooth learning'),
    ],
)
def test_bad_calibration_bags_give_one_line_and_exit_2(lab, tmp_path, case, expect):
    cell = lab / 'cell'
    top = Path(__file__).resolve().parents[2]
    args = {
        'vehicle': ['prebuilt', '--bags', str(top / 'bags' / 'vehicle_idle_d')],
        'cell_as_insitu': ['insitu', '--bags', str(cell)],
        'missing_node': ['prebuilt', '--bags', str(cell), '--rpm-grid', '700,750,800'],
        'one_speed': ['prebuilt', '--bags', str(cell / 'rpm0700_load0.20')],
        'twice': [
            'prebuilt',
            '--bags',
            str(cell / 'rpm0700_load0.20'),
            str(cell / 'rpm0700_load0.20'),
        ],
        'not_a_bag': ['prebuilt', '--bags', str(tmp_path)],
        'coast_without_fuel_cut': [
            'prebuilt',
            '--bags',
            str(cell),
            '--coast-down',
            str(cell / 'rpm0700_load0.20'),
        ],
    }[case]
    out = tmp_path / 'map.yaml'
    r = _gain_map(*args, '--out', str(out))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], r.stderr
    assert 'Traceback' not in r.stderr
    assert not out.exists()  # nothing half-written


def test_the_shipped_map_agrees_with_a_map_from_bags(lab, tmp_path):
    """The map the estimator ships (simulated records of the calibration car)
    at the bags' nodes: the same car, so the same gains to its grid's interpolation."""
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file

    r = _gain_map('prebuilt', '--bags', str(lab / 'cell'), '--out', str(tmp_path / 'bag.yaml'))
    assert r.returncode == 0, r.stderr
    shipped = load_gain_map(default_gain_map_file())
    g_ship = np.array([complex(shipped.lookup(rpm, 0.2).gain[0]) for rpm in (700.0, 800.0)])
    g_bag = _gains(tmp_path / 'bag.yaml')
    assert np.all(np.abs(g_bag / g_ship - 1) < 0.02), (g_bag, g_ship)
    assert np.all(np.abs(np.angle(g_bag / g_ship)) < math.radians(1.0))


def test_record_lab_refuses_a_speed_engine_sim_cannot_hold(tmp_path):
    r = _gain_map('record-lab', str(tmp_path / 'x'), '--rpm-grid', '500')
    assert r.returncode == 2 and '600 to 3000' in r.stderr
    assert not (tmp_path / 'x').exists()
