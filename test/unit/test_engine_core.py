"""The engine simulator core of acm_plant_sim: crank dynamics, roll, CAS/CAM edges, scenarios."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from acm_model.errors import ParameterError
from acm_model.settings import settings_from_mapping
from acm_plant_sim.core.crank_sensors import (
    hermite_crossing,
    hermite_value,
    make_wheel,
    random_streams,
)
from acm_plant_sim.core.engine import (
    CYLINDER_PHASE_DEG,
    GEAR_DRIVE,
    EngineSettings,
    EngineSimulator,
    cylinder_pressure,
    cylinder_tables,
    simulate,
    slider_crank,
)

TOP = Path(__file__).resolve().parents[2]
YAML_FILE = TOP / 'src' / 'acm_plant_sim' / 'config' / 'engine_sim.yaml'
RPM = 2.0 * math.pi / 60.0
QUIET = {'combustion_cov': 0.0, 'combustion_phase_std_deg': 0.0, 'cylinder_variation': 0.0}


# -- helpers ---------------------------------------------------------------------------------


def _cat(blocks, name):
    return np.concatenate([getattr(b, name) for b in blocks])


def _sample_times_ns(blocks):
    return np.concatenate(
        [
            b.displacement_start_ns
            + np.round(np.arange(b.displacement_m.size) * 1e9 / b.displacement_rate_hz).astype(
                np.int64
            )
            for b in blocks
        ]
    )


def _orders(theta_wrapped, signal):
    """Amplitude spectrum of ``signal`` against engine order, from an integer number of cycles."""
    th = np.unwrap(theta_wrapped, period=4.0 * math.pi)
    th = th - th[0]
    cycles = int(th[-1] // (4.0 * math.pi))
    grid = np.linspace(0.0, cycles * 4.0 * math.pi, cycles * 720, endpoint=False)
    spec = 2.0 * np.abs(np.fft.rfft(np.interp(grid, th, signal))) / grid.size
    order = np.arange(spec.size) / (2.0 * cycles)
    return order, spec


def _at_order(order, spec, k):
    return float(spec[np.argmin(np.abs(order - k))])


def _sensed_angle(blocks, t_ns, lever_m):
    """Truth angle the block-mounted sensor sees at ``t_ns``: Hermite theta plus roll."""
    ts = _sample_times_ns(blocks)
    th = np.unwrap(_cat(blocks, 'crank_angle_rad'), period=4.0 * math.pi)
    w = _cat(blocks, 'crank_speed_rad_s')
    x = _cat(blocks, 'displacement_m')
    i = np.searchsorted(ts, t_ns, side='right') - 1
    h = (ts[i + 1] - ts[i]) * 1e-9
    s = (t_ns - ts[i]) / (ts[i + 1] - ts[i])
    theta = np.array(
        [
            hermite_value(th[k], w[k], th[k + 1], w[k + 1], hk, sk)
            for k, hk, sk in zip(i, h, s, strict=True)
        ]
    )
    return theta + (x[i] + s * (x[i + 1] - x[i])) / lever_m


@pytest.fixture(scope='module')
def idle_run():
    settings = EngineSettings(scenario='idle_d')
    return settings, simulate(settings, duration_s=1.5)


# -- crank speed and roll ----------------------------------------------------------------------


def test_firing_order_dominates_idle_speed_ripple_at_a_realistic_amplitude(idle_run):
    _, blocks = idle_run
    order, spec = _orders(_cat(blocks, 'crank_angle_rad'), _cat(blocks, 'crank_speed_rad_s'))
    firing = _at_order(order, spec, 2.0)
    others = [_at_order(order, spec, k) for k in (0.5, 1.0, 1.5, 2.5, 3.0, 4.0, 6.0)]
    assert firing > 3.0 * max(others)
    # paper Fig. 13(c): a few rad/s, about +-20 rev/min at 750 rev/min idle in D
    assert 1.2 < firing < 4.0
    assert 10.0 < firing / RPM < 35.0
    assert abs(np.mean([b.mean_speed_rpm for b in blocks]) - 750.0) < 10.0
    assert all(b.gear == GEAR_DRIVE and not b.fuel_cut for b in blocks)


def test_speed_ripple_at_3000_rpm_is_about_one_rad_per_s():
    blocks = simulate(EngineSettings(scenario='steady', steady_speed_rpm=3000.0), duration_s=0.4)
    order, spec = _orders(_cat(blocks, 'crank_angle_rad'), _cat(blocks, 'crank_speed_rad_s'))
    assert 0.4 < _at_order(order, spec, 2.0) < 2.0


def test_idle_mount_displacement_at_firing_order_is_near_0_1_mm(idle_run):
    _, blocks = idle_run
    x = _cat(blocks, 'displacement_m')
    order, spec = _orders(_cat(blocks, 'crank_angle_rad'), x)
    assert 0.08e-3 < _at_order(order, spec, 2.0) < 0.12e-3
    # the quasi-static part: the drive torque reaction compresses the mount (positive x)
    assert np.mean(x) > 0.0


def test_inertia_second_order_torque_grows_with_rpm_squared():
    def second_order_roll_torque(rpm, mass_kg):
        s = EngineSettings(
            scenario='coast_down',
            coast_down_start_rpm=rpm,
            coast_down_end_rpm=rpm - 1.0,
            coast_down_duration_s=3600.0,
            reciprocating_mass_kg=mass_kg,
        )
        blocks = simulate(s, duration_s=0.3)
        w = _cat(blocks, 'crank_speed_rad_s').mean()
        order, spec = _orders(_cat(blocks, 'crank_angle_rad'), _cat(blocks, 'roll_torque_nm'))
        return _at_order(order, spec, 2.0), w

    t_hi, w_hi = second_order_roll_torque(4000.0, 0.6)
    t_lo, w_lo = second_order_roll_torque(2000.0, 0.6)
    # leading term of the reciprocating inertia torque of an in-line four: 2 m r^2 w^2
    slope = (t_hi - t_lo) / (w_hi**2 - w_lo**2)
    assert slope == pytest.approx(2.0 * 0.6 * 0.043**2, rel=0.05)
    assert t_hi / t_lo > 3.5
    # without reciprocating mass the motored 2nd order does not grow with speed
    m_hi, _ = second_order_roll_torque(4000.0, 0.0)
    m_lo, _ = second_order_roll_torque(2000.0, 0.0)
    assert m_hi == pytest.approx(m_lo, rel=0.03)
    assert m_hi < 0.1 * t_hi


def test_coast_down_has_no_combustion():
    s = EngineSettings(scenario='coast_down', reciprocating_mass_kg=0.0, **QUIET)
    sim = EngineSimulator(s)
    blocks = [sim.advance(k * 10_000_000) for k in range(1, 41)]
    assert all(b.fuel_cut for b in blocks)
    order, spec = _orders(_cat(blocks, 'crank_angle_rad'), _cat(blocks, 'roll_torque_nm'))
    measured = _at_order(order, spec, 2.0)

    # 2nd-order gas torque of four motored (and, for contrast, fired) cylinders at load 0
    tab = sim.tables
    theta = np.linspace(0.0, 4.0 * math.pi, 2880, endpoint=False)

    def gas_second_order(factor):
        torque = np.zeros_like(theta)
        for ph in np.radians(CYLINDER_PHASE_DEG):
            a = theta - ph
            p = cylinder_pressure(tab, a, 0.0, combustion_factor=factor)
            ds = slider_crank(a, tab.crank_radius_m, tab.conrod_length_m)[1]
            torque += (p - s.crankcase_pressure_pa) * tab.piston_area_m2 * ds
        return 2.0 * abs(np.fft.rfft(torque)[4]) / theta.size

    assert measured == pytest.approx(gas_second_order(0.0), rel=0.1)
    assert gas_second_order(1.0) > 2.0 * measured
    # motored: the vehicle drives the engine, so the block is pushed forwards on average
    assert np.mean(_cat(blocks, 'roll_torque_nm')) > 0.0


def test_pressure_model_gives_realistic_peaks_and_imep():
    tab = cylinder_tables(EngineSettings())
    idle = int(np.argmin(np.abs(tab.loads - 0.2)))
    assert 60e5 < tab.peak_pressure_pa[-1] < 80e5  # full load
    assert 10e5 < tab.gross_imep_pa[-1] < 15e5
    assert 8e5 < tab.peak_pressure_pa[idle] < 20e5  # idle in D
    assert 2e5 < tab.gross_imep_pa[idle] < 4.5e5


def test_runup_reaches_its_end_speed_on_time():
    s = EngineSettings(scenario='runup')
    blocks = simulate(s, duration_s=10.5, block_s=0.1)
    rpm = {round(b.t_end_ns * 1e-9, 1): b.mean_speed_rpm for b in blocks}
    assert rpm[5.0] == pytest.approx(1900.0, rel=0.02)
    assert rpm[10.0] == pytest.approx(3000.0, rel=0.01)
    assert rpm[10.5] == pytest.approx(3000.0, rel=0.01)


def test_tip_in_shifts_the_quasi_static_displacement_by_the_torque_step():
    s = EngineSettings(scenario='tip_in', tip_in_time_s=0.5, **QUIET)
    sim = EngineSimulator(s)
    blocks = [sim.advance(k * 50_000_000) for k in range(1, 31)]
    t = _sample_times_ns(blocks) * 1e-9
    x = _cat(blocks, 'displacement_m')
    before = x[(t > 0.2) & (t < 0.5)].mean()
    after = x[t > 1.2].mean()
    tab = sim.tables
    torque = (
        4.0 * tab.mean_motored_torque_nm
        + np.sum(sim.cylinder_factors) * tab.mean_combustion_torque_nm
    )
    d_torque = np.interp(0.8, tab.loads, torque) - np.interp(0.15, tab.loads, torque)
    k_roll = s.roll_inertia_kg_m2 * (2.0 * math.pi * s.roll_frequency_hz) ** 2
    assert after - before == pytest.approx(s.mount_lever_arm_m * d_torque / k_roll, rel=0.05)
    assert blocks[-1].load == pytest.approx(0.8, abs=0.01)


# -- sensors ---------------------------------------------------------------------------------


def test_crank_wheel_gives_58_edges_per_revolution_and_a_triple_gap():
    s = EngineSettings(scenario='steady')
    blocks = simulate(s, duration_s=0.4)
    edges = _cat(blocks, 'cas_edge_ns')
    assert np.all(np.diff(edges) > 0) and np.all(edges % s.timer_resolution_ns == 0)
    revs = np.ptp(np.unwrap(_cat(blocks, 'crank_angle_rad'), period=4.0 * math.pi)) / (2 * math.pi)
    assert abs(edges.size - 58 * revs) <= 2
    dt = np.diff(edges).astype(float)
    ratio = dt[1:] / dt[:-1]
    gaps = np.flatnonzero(ratio > 2.0)
    assert np.all(np.abs(ratio[gaps] - 3.0) < 0.2)
    assert np.all(np.diff(gaps) == 58)
    # the edge after each gap is tooth 0, at revolution angle 270 deg (90 deg before TDC)
    after_gap = edges[gaps + 2]
    angle = np.degrees(_sensed_angle(blocks, after_gap, s.mount_lever_arm_m)) % 360.0
    assert np.all(np.abs(angle - 270.0) < 0.3)


def test_edge_angles_match_the_wheel_and_the_cam_edge_sits_at_630_deg():
    s = EngineSettings(scenario='idle_d', edge_jitter_std_ns=0.0, timer_resolution_ns=1)
    sim = EngineSimulator(s)
    blocks = [sim.advance(k * 10_000_000) for k in range(1, 51)]
    cam = _cat(blocks, 'cam_edge_ns')
    theta = np.unwrap(_cat(blocks, 'crank_angle_rad'), period=4.0 * math.pi)
    cycles = np.ptp(theta) / (4.0 * math.pi)
    assert abs(cam.size - cycles) <= 1
    cam_angle = np.degrees(_sensed_angle(blocks, cam, s.mount_lever_arm_m)) % 720.0
    assert np.all(np.abs(cam_angle - 630.0) < 0.05 * 0.1)
    cas = _cat(blocks, 'cas_edge_ns')[5:-5]
    angle = np.degrees(_sensed_angle(blocks, cas, s.mount_lever_arm_m)) % 360.0
    wheel = np.degrees(sim.wheel.edge_angles_rad()) % 360.0
    err = np.abs((angle[:, None] - wheel[None, :] + 180.0) % 360.0 - 180.0).min(axis=1)
    assert err.max() < 0.005
    # the nominal angles (no tooth error) are measurably off: the errors are in the timing
    nominal = np.degrees(sim.wheel.nominal_edge_angles_rad()) % 360.0
    err_nom = np.abs((angle[:, None] - nominal[None, :] + 180.0) % 360.0 - 180.0).min(axis=1)
    assert err_nom.max() > 0.05


def test_edge_time_is_the_root_of_the_cubic_hermite_inside_a_step():
    # a cubic angle history is reproduced exactly by the Hermite interpolant of its end points
    h = 50e-6

    def angle(t):
        return 300.0 * t + 4.0e4 * t**2 - 3.0e8 * t**3

    def speed(t):
        return 300.0 + 8.0e4 * t - 9.0e8 * t**2

    for frac in (0.01, 0.37, 0.5, 0.93):
        s = hermite_crossing(angle(0.0), speed(0.0), angle(h), speed(h), h, angle(frac * h))
        assert s == pytest.approx(frac, abs=1e-11)
        linear = angle(frac * h) / angle(h)
        assert abs(linear - frac) > 1e-5 or frac == 0.5


def test_sensors_see_the_block_roll():
    on = EngineSettings(scenario='idle_d', edge_jitter_std_ns=0.0, timer_resolution_ns=1)
    off = dataclasses.replace(on, sensor_on_block=False)
    e_on = _cat(simulate(on, duration_s=0.2), 'cas_edge_ns')
    e_off = _cat(simulate(off, duration_s=0.2), 'cas_edge_ns')
    # roll of about 0.03 deg at 4500 deg/s: several microseconds of timing
    shift = np.abs(e_on[:100] - e_off[:100])
    assert 1000 < shift.max() < 50_000


def test_tooth_errors_are_fixed_per_seed_and_differ_between_seeds():
    a = EngineSimulator(EngineSettings(seed=7)).wheel.tooth_error_rad
    b = EngineSimulator(EngineSettings(seed=7)).wheel.tooth_error_rad
    c = EngineSimulator(EngineSettings(seed=8)).wheel.tooth_error_rad
    d = EngineSimulator(
        EngineSettings(seed=7, edge_jitter_std_ns=2000.0, combustion_cov=0.05)
    ).wheel.tooth_error_rad
    assert a.size == 58
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, d)  # the wheel has its own random stream
    assert not np.allclose(a, c)
    assert 0.03 < np.degrees(a).std() < 0.07


def test_jitter_and_timer_quantisation_are_applied():
    base = EngineSettings(scenario='steady', edge_jitter_std_ns=0.0, timer_resolution_ns=1)
    ref = _cat(simulate(base, duration_s=0.2), 'cas_edge_ns')
    jit = _cat(
        simulate(dataclasses.replace(base, edge_jitter_std_ns=500.0), duration_s=0.2),
        'cas_edge_ns',
    )
    q = _cat(
        simulate(dataclasses.replace(base, timer_resolution_ns=4000), duration_s=0.2),
        'cas_edge_ns',
    )
    assert np.std(jit - ref) == pytest.approx(500.0, rel=0.15)
    assert np.all(q % 4000 == 0)
    assert np.all((ref - q >= 0) & (ref - q < 4000))


@pytest.mark.parametrize('kind', ['missed_tooth', 'extra_edge', 'dropout'])
def test_each_fault_kind_shows_up_as_it_should(kind):
    clean = EngineSettings(scenario='steady', fault_time_s=0.1, dropout_duration_s=0.09)
    faulty = dataclasses.replace(clean, fault_kind=kind)
    ref_b = simulate(clean, duration_s=0.3)
    bad_b = simulate(faulty, duration_s=0.3)
    ref, bad = _cat(ref_b, 'cas_edge_ns'), _cat(bad_b, 'cas_edge_ns')
    ref_cam, bad_cam = _cat(ref_b, 'cam_edge_ns'), _cat(bad_b, 'cam_edge_ns')
    t_fault = 100_000_000
    tooth_ns = 700_000  # one tooth pitch at 1500 rev/min is 667 us
    if kind == 'missed_tooth':
        assert bad.size == ref.size - 1
        lost = np.setdiff1d(ref, bad)
        assert lost.size == 1 and t_fault - 5000 <= lost[0] < t_fault + tooth_ns
        np.testing.assert_array_equal(np.delete(ref, np.searchsorted(ref, lost[0])), bad)
        np.testing.assert_array_equal(ref_cam, bad_cam)
    elif kind == 'extra_edge':
        assert bad.size == ref.size + 1
        extra = np.setdiff1d(bad, ref)
        assert extra.size == 1 and t_fault - 5000 <= extra[0] < t_fault + 2 * tooth_ns
        k = int(np.searchsorted(ref, extra[0]))
        # half a pitch after a tooth: nearly half way in time between the neighbours
        assert 0.4 < (extra[0] - ref[k - 1]) / (ref[k] - ref[k - 1]) < 0.6
        np.testing.assert_array_equal(np.delete(bad, np.searchsorted(bad, extra[0])), ref)
        np.testing.assert_array_equal(ref_cam, bad_cam)
    else:
        t_end = t_fault + 90_000_000  # holds one cam edge (one per 80 ms)

        def outside(e):
            return e[(e < t_fault - 5000) | (e > t_end + 5000)]

        assert np.count_nonzero((ref >= t_fault) & (ref < t_end)) > 40
        assert not np.any((bad >= t_fault + 5000) & (bad < t_end - 5000))
        np.testing.assert_array_equal(outside(ref), outside(bad))
        assert np.any((ref_cam >= t_fault) & (ref_cam < t_end))
        assert not np.any((bad_cam >= t_fault) & (bad_cam < t_end))
        np.testing.assert_array_equal(outside(ref_cam), outside(bad_cam))


# -- determinism, blocks, settings -------------------------------------------------------------


def test_same_settings_give_bit_identical_blocks():
    s = EngineSettings(scenario='tip_in', tip_in_time_s=0.05, seed=3)
    a = simulate(s, duration_s=0.15)
    b = simulate(s, duration_s=0.15)
    for name in ('cas_edge_ns', 'cam_edge_ns', 'displacement_m', 'crank_speed_rad_s'):
        np.testing.assert_array_equal(_cat(a, name), _cat(b, name))
    c = simulate(dataclasses.replace(s, seed=4), duration_s=0.15)
    assert not np.array_equal(_cat(a, 'displacement_m'), _cat(c, 'displacement_m'))


@pytest.mark.parametrize('jitter_ns', [500.0, 20_000.0])
def test_output_does_not_depend_on_how_time_is_cut_into_blocks(jitter_ns):
    # a large jitter moves many stamps across block ends: they must still land in one place
    s = EngineSettings(scenario='runup', runup_duration_s=1.0, edge_jitter_std_ns=jitter_ns)
    a = simulate(s, duration_s=1.0, block_s=0.01)
    b = simulate(s, duration_s=1.0, block_s=0.02)
    sim = EngineSimulator(s)
    rng = np.random.default_rng(0)
    cuts = np.unique(np.concatenate((rng.integers(1, 1_000_000_000, 60), [1_000_000_000])))
    c = [sim.advance(int(t)) for t in cuts]
    assert len(a) == 100 and len(b) == 50
    for name in (
        'cas_edge_ns',
        'cam_edge_ns',
        'displacement_m',
        'crank_angle_rad',
        'crank_speed_rad_s',
        'roll_torque_nm',
    ):
        np.testing.assert_array_equal(_cat(a, name), _cat(b, name))
        np.testing.assert_array_equal(_cat(a, name), _cat(c, name))
    for blocks in (a, b, c):
        # samples tile the blocks on one global grid, no gap, no overlap
        t = _sample_times_ns(blocks)
        np.testing.assert_array_equal(t, np.arange(t.size) * 100_000)
        for blk in blocks:
            assert blk.t_start_ns <= blk.displacement_start_ns
            assert np.all((blk.cas_edge_ns >= blk.t_start_ns) & (blk.cas_edge_ns < blk.t_end_ns))
        assert all(p.t_end_ns == q.t_start_ns for p, q in itertools.pairwise(blocks))
    assert sim.time_ns == 1_000_000_000


@pytest.mark.parametrize(
    ('values', 'name'),
    [
        ({'steady_speed_rpm': 5000.0}, 'steady_speed_rpm'),
        ({'scenario': 'drag_race'}, 'scenario'),
        ({'fault_kind': 'sparks'}, 'fault_kind'),
        ({'timer_resolution_ns': 0}, 'timer_resolution_ns'),
        ({'displacement_rate_hz': 12000.0}, 'displacement_rate_hz'),
        ({'runup_start_rpm': 3000.0, 'runup_end_rpm': 2000.0}, 'runup_end_rpm'),
        ({'coast_down_end_rpm': 4500.0}, 'coast_down_end_rpm'),
        ({'conrod_length_m': 0.08}, 'conrod_length_m'),
    ],
)
def test_settings_out_of_range_raise_parameter_error_naming_the_setting(values, name):
    with pytest.raises(ParameterError, match=name) as info:
        settings_from_mapping(EngineSettings, values, 'engine_sim')
    assert '\n' not in str(info.value)


def test_directly_built_bad_settings_are_refused_by_the_simulator():
    with pytest.raises(ParameterError, match=r'bore_m = 1\.0 is out of range'):
        EngineSimulator(EngineSettings(bore_m=1.0))
    sim = EngineSimulator(EngineSettings())
    sim.advance(5_000_000)
    with pytest.raises(ParameterError, match='t_end_ns'):
        sim.advance(4_000_000)


def test_shipped_parameter_file_lists_every_setting_with_its_default_and_a_comment():
    doc = yaml.safe_load(YAML_FILE.read_text())
    params = doc['/**']['ros__parameters']
    fields = {f.name: f.default for f in dataclasses.fields(EngineSettings)}
    # the node may keep its own (time-source) parameters in the same file
    assert {k: params[k] for k in fields if k in params} == fields
    settings_from_mapping(EngineSettings, {k: params[k] for k in fields}, str(YAML_FILE))
    for line in YAML_FILE.read_text().splitlines():
        key = line.strip().split(':')[0]
        if key in fields:
            assert '#' in line, line


def test_shipped_parameter_file_lists_the_time_source_settings_too():
    from acm_plant_sim.engine_node import TimeSourceSettings

    params = yaml.safe_load(YAML_FILE.read_text())['/**']['ros__parameters']
    for f in dataclasses.fields(TimeSourceSettings):
        want = list(f.default) if isinstance(f.default, tuple) else f.default
        assert params[f.name] == want, f.name


@pytest.mark.parametrize('rpm', [750.0, 1500.0, 3000.0])
def test_every_edge_lies_in_its_block_window_even_at_the_start(rpm):
    # At 3000 rev/min with seed 1 the jitter once stamped the first edge at -1 us.
    sim = EngineSimulator(EngineSettings(scenario='steady', steady_speed_rpm=rpm, seed=1))
    for _ in range(20):
        blk = sim.advance(sim.time_ns + 10_000_000)
        for edges in (blk.cas_edge_ns, blk.cam_edge_ns):
            assert np.all(edges >= blk.t_start_ns) and np.all(edges < blk.t_end_ns)


# -- crank wheel run-out ------------------------------------------------------------------------
def _runout_wheel(runout_deg: float, seed: int = 4):
    return make_wheel(
        teeth_per_rev=60,
        missing_teeth=2,
        tooth0_angle_deg=270.0,
        cam_edge_angle_deg=630.0,
        tooth_error_std_deg=0.05,
        runout_deg=runout_deg,
        rng=random_streams(seed)['tooth_error'],
    )


def test_runout_adds_a_once_per_revolution_sine_of_its_amplitude():
    plain, rough = _runout_wheel(0.0), _runout_wheel(0.2)
    extra = rough.tooth_error_rad - plain.tooth_error_rad
    psi = plain.nominal_edge_angles_rad()
    # least squares: extra = a cos psi + b sin psi + c
    basis = np.column_stack([np.cos(psi), np.sin(psi), np.ones(psi.size)])
    coef, *_ = np.linalg.lstsq(basis, extra, rcond=None)
    assert math.degrees(math.hypot(coef[0], coef[1])) == pytest.approx(0.2, rel=1e-9)
    np.testing.assert_allclose(basis @ coef, extra, atol=1e-12)
    assert abs(rough.tooth_error_rad.mean()) < 1e-15


def test_no_runout_by_default_and_the_wheel_stays_the_same():
    assert EngineSettings().wheel_runout_deg == 0.0
    sim = EngineSimulator(EngineSettings(seed=4))
    np.testing.assert_array_equal(sim.wheel.tooth_error_rad, _runout_wheel(0.0).tooth_error_rad)
    rough = EngineSimulator(EngineSettings(seed=4, wheel_runout_deg=0.1))
    assert np.max(np.abs(rough.wheel.tooth_error_rad - sim.wheel.tooth_error_rad)) > math.radians(
        0.05
    )


@pytest.mark.parametrize(
    ('names', 'ratios', 'message'),
    [
        (['/front', '/rear'], [1.0], 'has 1 entries for 2 mount_namespaces'),
        (['/front', '/front'], [1.0, -0.9], 'a namespace twice'),
        (['front'], [1.0], "'front' is not a namespace"),
        (['/front', '/rear'], [1.0, 0.0], 'must be nonzero'),
        (['/front', '/rear'], [1.0, 12.0], 'must be nonzero, within -10 .. 10'),
    ],
)
def test_the_mounts_engine_sim_shakes_are_checked(names, ratios, message):
    from acm_plant_sim.engine_node import MountOutputSettings

    mapping = {'mount_namespaces': tuple(names), 'mount_displacement_ratios': tuple(ratios)}
    with pytest.raises(ParameterError, match=message):
        settings_from_mapping(MountOutputSettings, mapping, 'engine_sim')


def test_the_shipped_parameter_file_lists_the_mounts_engine_sim_shakes():
    from acm_plant_sim.engine_node import MountOutputSettings

    params = yaml.safe_load(YAML_FILE.read_text())['/**']['ros__parameters']
    for f in dataclasses.fields(MountOutputSettings):
        assert params[f.name] == list(f.default), f.name
