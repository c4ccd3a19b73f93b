"""Gain map file and interpolation, settings, and the force output of the Estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_engine import TWO_PI, SyntheticEngine, firing_speed, run_through

from acm_estimator.core import (
    Estimator,
    EstimatorSettings,
    EstimatorSettingsError,
    GainMapError,
    Status,
    load_gain_map,
    make_gain_map,
    save_gain_map,
)
from acm_model.errors import ParameterError
from acm_model.settings import setting_info, settings_from_mapping

RPM_GRID = [700.0, 1000.0, 1500.0, 2200.0, 3000.0]
LOAD_GRID = [0.0, 0.5, 1.0]


def _bilinear_gain(order: float, rpm: np.ndarray, load: np.ndarray) -> np.ndarray:
    """A gain that is bilinear in (rpm, load) in its real and imaginary parts."""
    return (1.0 + 0.01 * rpm + 3.0 * load + 0.002 * rpm * load) * order + 1j * (
        -2.0 + 0.004 * rpm - 5.0 * load + 0.001 * rpm * load
    )


def _map(orders=(2.0, 4.0), rpm_grid=RPM_GRID, load_grid=LOAD_GRID):
    r, q = np.meshgrid(rpm_grid, load_grid, indexing='ij')
    gains = np.array([_bilinear_gain(k, r, q) for k in orders])
    return make_gain_map(
        orders,
        rpm_grid,
        load_grid,
        gains,
        metadata={'made_by': 'test', 'scenario': 'synthetic', 'seed': 3},
    )


def test_round_trip_keeps_values_metadata_and_header(tmp_path):
    gm = _map()
    f = tmp_path / 'map.yaml'
    save_gain_map(gm, f, header='calibrated by the unit test\n# second line')
    text = f.read_text()
    assert text.startswith('# ACM gain map')
    assert '# calibrated by the unit test\n# second line\n' in text
    back = load_gain_map(f)
    assert back.orders == (2.0, 4.0)
    np.testing.assert_array_equal(back.rpm_grid, gm.rpm_grid)
    np.testing.assert_array_equal(back.load_grid, gm.load_grid)
    np.testing.assert_array_equal(back.gain, gm.gain)
    assert back.metadata == {'made_by': 'test', 'scenario': 'synthetic', 'seed': 3}
    assert back.source == str(f)


def test_bilinear_interpolation_is_exact_for_a_bilinear_gain():
    gm = _map()
    rng = np.random.default_rng(1)
    for rpm, load in zip(rng.uniform(700, 3000, 50), rng.uniform(0, 1, 50), strict=True):
        look = gm.lookup(rpm, load)
        assert look.inside and not look.clamped
        np.testing.assert_allclose(
            look.gain, [_bilinear_gain(k, rpm, load) for k in (2, 4)], rtol=1e-12
        )
    look = gm.lookup(1500.0, 0.5, orders=(4.0, 6.0, 2.0))
    assert look.gain[0] == _bilinear_gain(4.0, 1500.0, 0.5)
    assert np.isnan(look.gain[1])  # order 6 is not in the map
    assert look.gain[2] == _bilinear_gain(2.0, 1500.0, 0.5)


def test_outside_the_grid_clamps_within_the_margin_then_reports_outside():
    gm = _map()
    edge = gm.lookup(3000.0, 1.0).gain
    look = gm.lookup(3080.0, 1.04, rpm_margin=100.0, load_margin=0.05)
    assert look.inside and look.clamped
    np.testing.assert_array_equal(look.gain, edge)
    for rpm, load in ((3101.0, 0.5), (599.0, 0.5), (1500.0, -0.06), (1500.0, 1.06)):
        look = gm.lookup(rpm, load, rpm_margin=100.0, load_margin=0.05)
        assert not look.inside and np.all(np.isnan(look.gain))
    assert not gm.lookup(1500.0, math.nan).inside  # load unknown, several loads
    one = _map(load_grid=[0.3])
    assert one.lookup(1500.0, math.nan).inside  # one load: the load does not matter
    np.testing.assert_allclose(
        one.lookup(1250.0, 0.9, load_margin=1.0).gain[0], _bilinear_gain(2.0, 1250.0, 0.3)
    )


def test_phase_step_between_grid_points_is_reported():
    _r, _q = np.meshgrid(RPM_GRID, LOAD_GRID, indexing='ij')
    gains = np.exp(1j * np.radians(10.0) * np.arange(5))[None, :, None] * np.ones((1, 5, 3))
    gm = make_gain_map([2.0], RPM_GRID, LOAD_GRID, gains)
    assert math.degrees(gm.max_phase_step_rad) == pytest.approx(10.0)


def _write(tmp_path, text):
    f = tmp_path / 'bad_map.yaml'
    f.write_text(text)
    return f


GOOD = """gain_map:
  orders: [2.0]
  rpm_grid: [700, 1500, 3000]
  load_grid: [0.5]
  gains:
    - order: 2.0
      gain_real: [[1.0], [2.0], [3.0]]
      gain_imag: [[0.0], [0.5], [1.0]]
  metadata: {made_by: hand}
"""


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        (None, r'file not found'),
        (('gain_map:\n', 'gain_map: [\n'), r'not valid YAML'),
        (('gain_map:', 'gain_mop:'), r"expected a top-level mapping 'gain_map'"),
        (('  rpm_grid: [700, 1500, 3000]\n', ''), r"missing key 'rpm_grid'"),
        (('  orders:', '  colour: red\n  orders:'), r"unknown key 'colour'"),
        (
            ('[700, 1500, 3000]', '[700, 3000, 1500]'),
            r'rpm_grid must be strictly increasing \(got 1500 after 3000\)',
        ),
        (('[700, 1500, 3000]', '[700, 700, 3000]'), r'rpm_grid must be strictly increasing'),
        (('load_grid: [0.5]', 'load_grid: [0.5, 0.2]'), r'load_grid must be strictly increasing'),
        (('[[1.0], [2.0], [3.0]]', '[[1.0], [2.0]]'), r'gain_real must be a list of 3 rows'),
        (
            ('[[1.0], [2.0], [3.0]]', '[[1.0], [2.0, 4.0], [3.0]]'),
            r'gain_real\[1\] must be a list of 1 numbers',
        ),
        (('[[0.0], [0.5], [1.0]]', '[[0.0], [big], [1.0]]'), r"must hold numbers, got 'big'"),
        (('[[0.0], [0.5], [1.0]]', '[[0.0], [.nan], [1.0]]'), r'must hold finite numbers'),
        (('    - order: 2.0', '    - order: 4.0'), r'gains\[0\]\.order is 4\.0, orders\[0\] is 2'),
        (('  orders: [2.0]', '  orders: [2.0, 4.0]'), r'one entry per order \(2\)'),
        (('      gain_imag: [[0.0], [0.5], [1.0]]\n', ''), r"gains\[0\] is missing 'gain_imag'"),
        (('[700, 1500, 3000]', '[0, 1500, 3000]'), r'rpm_grid must be positive'),
    ],
)
def test_bad_files_raise_one_line_naming_the_file(tmp_path, change, message):
    if change is None:
        f = tmp_path / 'bad_map.yaml'
    else:
        assert change[0] in GOOD
        f = _write(tmp_path, GOOD.replace(*change))
    with pytest.raises(GainMapError, match=message) as info:
        load_gain_map(f)
    text = str(info.value)
    assert '\n' not in text and text.startswith(str(f))


def test_hand_written_file_loads(tmp_path):
    gm = load_gain_map(_write(tmp_path, GOOD))
    assert gm.lookup(1100.0, 0.5).gain[0] == pytest.approx(1.5 + 0.25j)
    assert gm.metadata == {'made_by': 'hand'}


# ----------------------------------------------------------------------------- settings
def test_settings_have_units_ranges_and_cross_checks():
    assert setting_info(EstimatorSettings, 'window_deg').unit == 'deg'
    s = settings_from_mapping(EstimatorSettings, {'average_windows': 8, 'orders': [2, 4]})
    assert s.average_windows == 8 and s.fit_orders == (2.0, 4.0, 6.0, 8.0)
    with pytest.raises(ParameterError, match='max_rpm = 50000 is out of range'):
        settings_from_mapping(EstimatorSettings, {'max_rpm': 50000})
    with pytest.raises(EstimatorSettingsError, match=r'min_rpm .* must be below max_rpm'):
        settings_from_mapping(EstimatorSettings, {'min_rpm': 5000.0, 'max_rpm': 4000.0})
    with pytest.raises(ParameterError, match='not a whole number of firing periods'):
        settings_from_mapping(EstimatorSettings, {'window_deg': 300.0})
    with pytest.raises(EstimatorSettingsError, match=r'positive multiples of 0\.5'):
        EstimatorSettings(orders=(2.0, -4.0)).validate()
    with pytest.raises(EstimatorSettingsError, match='must bracket'):
        EstimatorSettings(gap_ratio_min=3.1).validate()


# ----------------------------------------------------------------------------- force output
def _engine(rpm: float, seconds: float = 1.0):
    eng = SyntheticEngine.from_speed(
        firing_speed(rpm, {2.0: (2.0, 0.7)}),
        theta_start=1.0,
        theta_end=1.0 + seconds * rpm / 60 * TWO_PI,
    )
    cas, _, cam = eng.edges(seed=1)
    return eng, cas, cam


def test_force_is_the_gain_times_the_speed_phasor(tmp_path):
    f = tmp_path / 'map.yaml'
    save_gain_map(_map(), f)
    est = Estimator(gain_map=load_gain_map(f))
    eng, cas, cam = _engine(1800.0)
    res, _ = run_through(
        est, cas, cam, t_start_ns=int(cas[0]), t_end_ns=int(eng.t_end_s * 1e9), load=0.4
    )
    ok = [r for r in res if r.valid]
    assert len(ok) > 40
    for r in ok:
        g = _bilinear_gain(2.0, r.speed_rpm, 0.4)
        s = r.speed_amplitude_rad_s[0] * np.exp(1j * r.speed_phase_rad[0])
        assert r.amplitude_n[0] == pytest.approx(abs(g * s), rel=1e-9)
        assert r.phase_rad[0] == pytest.approx(np.angle(g * s), abs=1e-9)
        assert r.load == 0.4 and r.status == Status.OK


def test_outside_the_map_the_force_is_invalid():
    est = Estimator(gain_map=_map(rpm_grid=[700.0, 1000.0, 1200.0]))
    eng, cas, cam = _engine(1800.0, 0.5)
    res, _ = run_through(
        est, cas, cam, t_start_ns=int(cas[0]), t_end_ns=int(eng.t_end_s * 1e9), load=0.4
    )
    windows = [r for r in res if r.window_s > 0]
    assert windows and all(r.status == Status.OUTSIDE_MAP and not r.valid for r in windows)
    assert all(math.isnan(r.amplitude_n[0]) for r in windows)
    assert all(math.isfinite(r.speed_amplitude_rad_s[0]) for r in windows)
