"""The simulated ACM core (acm_plant_sim.core.mount_plant) against acm_model."""

from __future__ import annotations

import numpy as np
import pytest

from acm_model import actuator, mount
from acm_model.errors import ParameterError
from acm_model.params import load_actuator_params, load_mount_params
from acm_plant_sim.core.mount_plant import CommandSchedule, MountPlant, MountSettings

BLOCK_NS = 10_000_000
RATE = 20000.0


@pytest.fixture(scope='module')
def params():
    return load_mount_params(), load_actuator_params()


def _run(plant, seconds, x_of_t, command_of_block=None):
    out = []
    n = round(BLOCK_NS * RATE / 1e9)
    for b in range(round(seconds / (BLOCK_NS * 1e-9))):
        s = b * BLOCK_NS
        t = (s + np.arange(n) * (1e9 / RATE)) * 1e-9
        if command_of_block is not None:
            command_of_block(plant, s)
        out.append(plant.advance(s, s + BLOCK_NS, x_start_ns=s, x_rate_hz=RATE, x_m=x_of_t(t)))
    return out


def _cat(blocks, name):
    return np.concatenate([getattr(b, name) for b in blocks])


def _phasor(t, sig, f):
    basis = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    (c, s), *_ = np.linalg.lstsq(basis, sig, rcond=None)
    return complex(c, -s)


def _thd(t, sig, f, n_harm=10):
    fund = abs(_phasor(t, sig, f))
    harm = np.sqrt(sum(abs(_phasor(t, sig, k * f)) ** 2 for k in range(2, n_harm + 1)))
    return harm / fund


@pytest.mark.parametrize('freq_hz', [5.0, 20.0, 50.0, 100.0])
def test_passive_mount_matches_model_frequency_response(params, freq_hz):
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)
    amp = 1e-4
    blocks = _run(plant, 1.5, lambda t: amp * np.cos(2 * np.pi * freq_hz * t))
    t = np.arange(len(_cat(blocks, 'transmitted_force_n'))) / RATE
    m = t > 0.8
    r = mount.frequency_response(mp, freq_hz)
    for name, h in (('transmitted_force_n', r.kyx[0]), ('engine_force_n', r.kxx[0])):
        got = _phasor(t[m], _cat(blocks, name)[m], freq_hz) / amp
        assert abs(got) == pytest.approx(abs(h), rel=0.02), name
        assert abs(np.degrees(np.angle(got / h))) < 2.0, name
    assert np.all(_cat(blocks, 'current_1_a') == 0.0)


def _command(plant, start_ns, i1, i2, *, n=600):
    t = (start_ns + np.arange(n) * (1e9 / RATE)) * 1e-9
    plant.schedule.offer(
        start_ns=start_ns,
        rate_hz=RATE,
        current_1_a=i1(t),
        current_2_a=i2(t),
        voltage_ff_1_v=[],
        voltage_ff_2_v=[],
        enable=True,
    )


def _force_thd(params, mode, freq_hz, force_n):
    mp, ap = params
    km = ap.force_constant_n_m2_per_a2
    g0 = ap.nominal_gap_m
    w = 2 * np.pi * freq_hz
    xr = actuator.runner_displacement_harmonic(mp, force_n, freq_hz)

    def f_des(t):
        return force_n * np.sin(w * t)

    def x_pred(t):
        return np.imag(xr * np.exp(1j * w * t))

    if mode == 'shaped':  # Eqs. 17-18 with the damped runner motion

        def i1(t):
            return np.sqrt(np.maximum(f_des(t), 0) / km) * (g0 - x_pred(t))

        def i2(t):
            return np.sqrt(np.maximum(-f_des(t), 0) / km) * (g0 + x_pred(t))
    else:  # naive: half-wave sine currents, peak set for the peak force at the nominal gap
        ipk = np.sqrt(force_n / km) * g0

        def i1(t):
            return ipk * np.maximum(np.sin(w * t), 0)

        def i2(t):
            return ipk * np.maximum(-np.sin(w * t), 0)

    # A 60 V supply and a fast current loop: this test looks at the force law
    # and the runner motion, not at the supply limit.
    plant = MountPlant(
        MountSettings(supply_voltage_v=60.0, current_loop_bandwidth_hz=4000.0), mp, ap
    )
    blocks = _run(plant, 1.2, lambda t: 0 * t, lambda p, s: _command(p, s, i1, i2))
    t = np.arange(len(_cat(blocks, 'actuator_force_n'))) / RATE
    m = t > 0.6  # after the inertia-track transient (5 Hz, tau 57 ms)
    thd = _thd(t[m], _cat(blocks, 'actuator_force_n')[m], freq_hz)
    return thd, _cat(blocks, 'current_1_a'), sum(b.end_stop_steps for b in blocks)


@pytest.mark.parametrize('freq_hz', [25.0, 50.0, 100.0])
def test_shaped_current_force_has_much_lower_distortion_than_naive(params, freq_hz):
    thd_naive, _, _ = _force_thd(params, 'naive', freq_hz, 25.0)
    thd_shaped, i1, stops = _force_thd(params, 'shaped', freq_hz, 25.0)
    print(f'\nforce THD at {freq_hz:g} Hz, 25 N: naive {thd_naive:.1%}, shaped {thd_shaped:.2%}')
    assert thd_naive > 0.15  # a half-wave sine current gives a squared, rectified force
    assert thd_shaped < 0.01
    assert i1.max() <= 4.0 and stops == 0


def test_naive_current_beyond_pull_in_snaps_runner_to_the_pole_and_shaped_does_not(params):
    # Quasi-static pull-in of f = F0 g0^2 / (g0 - x)^2 against the runner
    # stiffness K: no equilibrium once F0 > 4 K g0 / 27 (about 32 N here).
    _, _, stops_naive = _force_thd(params, 'naive', 25.0, 40.0)
    _, _, stops_shaped = _force_thd(params, 'shaped', 25.0, 40.0)
    assert stops_naive > 100
    assert stops_shaped == 0


def test_failsafe_ramps_currents_to_zero_within_20_ms(params):
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)

    def cmd(p, s):
        if s < 50 * BLOCK_NS:  # commands stop after 0.5 s; the last window ends 30 ms later
            _command(p, s, lambda t: 1.5 + 0 * t, lambda t: 1.0 + 0 * t)

    blocks = _run(plant, 0.7, lambda t: 0 * t, cmd)
    i1 = _cat(blocks, 'current_1_a')
    t = np.arange(len(i1)) / RATE
    assert i1[(t > 0.3) & (t < 0.5)].min() > 1.45
    expiry = 0.5 + 600 / RATE - BLOCK_NS * 1e-9  # end of the last window
    after = t > expiry + 0.020
    assert np.abs(i1[after]).max() < 1e-3
    assert np.abs(_cat(blocks, 'current_2_a')[after]).max() < 1e-3
    assert sum(b.failsafe_steps for b in blocks) > 0


def test_schedule_rejects_bad_commands_and_clamps_currents():
    s = CommandSchedule(rate_hz=RATE, max_current_a=4.0)
    ok = dict(start_ns=0, rate_hz=RATE, voltage_ff_1_v=[], voltage_ff_2_v=[], enable=True)
    assert not s.offer(current_1_a=[1.0, np.nan], current_2_a=[0.0, 0.0], **ok)
    assert 'NaN' in s.last_reject_reason
    assert not s.offer(current_1_a=[1.0, 1.0], current_2_a=[0.0], **ok)
    bad_rate = dict(ok, rate_hz=10000.0)
    assert not s.offer(current_1_a=[1.0], current_2_a=[0.0], **bad_rate)
    assert 'sample rate' in s.last_reject_reason
    assert s.offer(current_1_a=[9.0, 2.0], current_2_a=[0.0, -1.0], **ok)
    assert s.rejected == 3 and s.clamped_samples == 2
    i1, i2, _, _, valid, *_ = s.sample(np.array([0.0, 50_000.0, 100_000.0]))
    np.testing.assert_allclose(i1, [4.0, 2.0, 0.0])
    np.testing.assert_allclose(i2, [0.0, 0.0, 0.0])
    assert valid.tolist() == [True, True, False]


def test_newer_window_replaces_older_from_its_start():
    s = CommandSchedule(rate_hz=RATE, max_current_a=4.0)
    kw = dict(rate_hz=RATE, voltage_ff_1_v=[], voltage_ff_2_v=[], enable=True)
    s.offer(start_ns=0, current_1_a=[1.0] * 10, current_2_a=[0.0] * 10, **kw)
    s.offer(start_ns=200_000, current_1_a=[2.0] * 2, current_2_a=[0.0] * 2, **kw)
    i1, _, _, _, valid, *_ = s.sample(np.arange(8) * 50_000.0)
    np.testing.assert_allclose(i1, [1, 1, 1, 1, 2, 2, 0, 0])
    assert valid.tolist() == [True] * 6 + [False] * 2


def test_a_newer_current_window_replaces_an_older_flux_windows_references_too():
    # flux references, slopes and planned gaps belong to the window that commands them:
    # from a newer window's start on they are its own, the nominal gap outside flux windows
    s = CommandSchedule(rate_hz=RATE, max_current_a=4.0, nominal_gap_m=1e-3)
    kw = dict(rate_hz=RATE, voltage_ff_1_v=[], voltage_ff_2_v=[], enable=True)
    ramp = [0.01 + 0.001 * k for k in range(10)]
    s.offer(
        start_ns=0,
        current_1_a=[1.0] * 10,
        current_2_a=[1.0] * 10,
        flux_1_wb=ramp,
        flux_2_wb=ramp,
        **kw,
    )
    s.offer(start_ns=200_000, current_1_a=[2.0] * 2, current_2_a=[0.0] * 2, **kw)
    i1, _, _, _, valid, flux, l1, _, dl1, _, gp1, _ = s.sample(np.arange(8) * 50_000.0)
    np.testing.assert_allclose(i1, [1, 1, 1, 1, 2, 2, 0, 0])
    assert valid.tolist() == [True] * 6 + [False] * 2
    assert flux.tolist() == [True] * 4 + [False] * 4
    assert np.all(l1[:4] > 0) and np.all(dl1[:4] > 0)
    np.testing.assert_array_equal(l1[4:], 0.0)  # past the flux window's reign: no reference
    np.testing.assert_array_equal(dl1[4:], 0.0)
    assert np.all(gp1[:4] != 1e-3)
    np.testing.assert_array_equal(gp1[4:], 1e-3)
    # once a newer window starts before the sampled span, the older ones leave nothing
    s.offer(start_ns=400_000, current_1_a=[3.0] * 4, current_2_a=[0.0] * 4, **kw)
    i1, *_ = s.sample(400_000 + np.arange(5) * 50_000.0)
    np.testing.assert_allclose(i1, [3, 3, 3, 3, 0])


def test_the_compiled_lookup_equals_its_numpy_reference_bit_for_bit():
    # Random overlapping windows: current and flux, disabled ones, starts off the step grid.
    rng = np.random.default_rng(7)
    for case in range(40):
        s = CommandSchedule(
            rate_hz=RATE, max_current_a=4.0, max_flux_wb=0.05, nominal_gap_m=1e-3,
            gap_range_m=(2e-4, 2e-3), flux_constant_h_m=4e-5,
        )  # fmt: skip
        for _ in range(int(rng.integers(1, 5))):
            n = int(rng.integers(1, 700))
            flux = rng.uniform(-0.01, 0.06, n) if rng.random() < 0.6 else ()
            s.offer(
                start_ns=int(rng.integers(0, 40_000_000)),
                rate_hz=RATE,
                current_1_a=rng.uniform(-1.0, 5.0, n),
                current_2_a=rng.uniform(-1.0, 5.0, n),
                voltage_ff_1_v=rng.uniform(-10, 10, n) if rng.random() < 0.5 else (),
                voltage_ff_2_v=rng.uniform(-10, 10, n) if rng.random() < 0.5 else (),
                enable=bool(rng.random() < 0.85),
                flux_1_wb=flux,
                flux_2_wb=flux[::-1] if len(flux) else (),
            )
        t = int(rng.integers(0, 40_000_000)) + np.arange(200, dtype=np.int64) * 50_000
        got, ref = s.sample(t), s.sample_reference(t)
        for k, (a, b) in enumerate(zip(got, ref, strict=True)):
            assert a.dtype == b.dtype and np.array_equal(a, b), (case, k)


def test_block_must_continue_and_be_whole_steps(params):
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)
    x = np.zeros(200)
    plant.advance(0, BLOCK_NS, x_start_ns=0, x_rate_hz=RATE, x_m=x)
    with pytest.raises(ParameterError, match='simulator is at'):
        plant.advance(2 * BLOCK_NS, 3 * BLOCK_NS, x_start_ns=0, x_rate_hz=RATE, x_m=x)
    with pytest.raises(ParameterError, match='multiple of the step'):
        plant.advance(BLOCK_NS, BLOCK_NS + 12_345, x_start_ns=0, x_rate_hz=RATE, x_m=x)
    with pytest.raises(ParameterError, match='not finite'):
        plant.advance(BLOCK_NS, 2 * BLOCK_NS, x_start_ns=0, x_rate_hz=RATE, x_m=x * np.nan)


def test_mass_spring_chassis_moves_and_changes_the_force(params):
    mp, ap = params
    fixed = MountPlant(MountSettings(), mp, ap)
    soft = MountPlant(MountSettings(chassis='mass_spring'), mp, ap)
    x = lambda t: 1e-4 * np.sin(2 * np.pi * 30 * t)  # noqa: E731 - near the chassis mode
    bf = _run(fixed, 0.8, x)
    bs = _run(soft, 0.8, x)
    assert np.abs(_cat(bs, 'chassis_displacement_m')).max() > 1e-6
    assert np.all(_cat(bf, 'chassis_displacement_m') == 0)
    assert not np.allclose(_cat(bf, 'transmitted_force_n'), _cat(bs, 'transmitted_force_n'))


def test_scalar_force_law_equals_model(params):
    _, ap = params
    xs = np.linspace(-2e-3, 2e-3, 41)
    vec = actuator.maxwell_force(ap, 2.5, 1.5, xs)
    sca = [
        actuator.maxwell_force_scalar(
            ap.force_constant_n_m2_per_a2, ap.nominal_gap_m, ap.min_gap_m, 2.5, 1.5, x
        )
        for x in xs
    ]
    np.testing.assert_allclose(vec, sca, rtol=1e-12)


def _flux_command(plant, start_ns, ap, force_of_t, *, hand_over_n, n=600, runner_of_t=None):
    t = (start_ns + np.arange(n) * (1e9 / RATE)) * 1e-9
    f = force_of_t(t)
    l1, l2 = actuator.flux_for_force(ap, f, hand_over_n=hand_over_n)
    g1, g2 = actuator.coil_gaps(ap, 0.0 if runner_of_t is None else runner_of_t(t))
    plant.schedule.offer(
        start_ns=start_ns,
        rate_hz=RATE,
        current_1_a=actuator.coil_current_from_flux(ap, l1, g1),
        current_2_a=actuator.coil_current_from_flux(ap, l2, g2),
        voltage_ff_1_v=[],
        voltage_ff_2_v=[],
        enable=True,
        flux_1_wb=l1,
        flux_2_wb=l2,
    )


def test_energy_balance_of_the_coils_and_runner_within_one_percent(params):
    # Supply energy = copper loss + mechanical work on the runner + stored field energy,
    # over a driven run with the engine shaking the mount (the coil model is
    # energy-consistent: the force is the co-energy's, the inductance Lambda / g).
    mp, ap = params
    plant = MountPlant(MountSettings(output_rate_hz=200000.0), mp, ap)
    w = 2 * np.pi * 25.0

    def cmd(p, s):
        _flux_command(p, s, ap, lambda t: 50.0 * np.sin(w * t), hand_over_n=15.0)

    blocks = _run(plant, 0.6, lambda t: 1e-4 * np.sin(w * t + 0.3), cmd)
    dt = 1.0 / 200000.0
    i1, i2 = _cat(blocks, 'current_1_a'), _cat(blocks, 'current_2_a')
    v1, v2 = _cat(blocks, 'voltage_1_v'), _cat(blocks, 'voltage_2_v')
    xr, fc = _cat(blocks, 'runner_displacement_m'), _cat(blocks, 'actuator_force_n')
    g1, g2 = actuator.coil_gaps(ap, xr)
    supply = np.sum(v1[:-1] * 0.5 * (i1[:-1] + i1[1:]) + v2[:-1] * 0.5 * (i2[:-1] + i2[1:])) * dt
    copper = (
        ap.coil_resistance_ohm
        * np.sum(0.5 * (i1[:-1] ** 2 + i1[1:] ** 2) + 0.5 * (i2[:-1] ** 2 + i2[1:] ** 2))
        * dt
    )
    work = np.sum(0.5 * (fc[:-1] + fc[1:]) * np.diff(xr))
    energy = actuator.magnetic_energy
    stored = (
        energy(ap, i1[-1], g1[-1])
        + energy(ap, i2[-1], g2[-1])
        - energy(ap, i1[0], g1[0])
        - energy(ap, i2[0], g2[0])
    )
    assert supply > 1.0 and abs(work) > 1e-3
    assert copper + work + stored == pytest.approx(supply, rel=0.01)


@pytest.mark.parametrize(
    'drift, offset_a, tol', [(0.0, 0.0, 0.03), (0.2, 0.01, 0.08), (-0.2, -0.01, 0.08)]
)
def test_flux_amplifier_makes_the_force_whatever_the_resistance_and_the_runner(
    params, drift, offset_a, tol
):
    # A flux window: the force fundamental comes out as commanded, with the engine moving
    # the runner (the plan knows the force's share of the runner motion, not the engine's:
    # 2.6 % of the force), the coil resistance drifting by +-20 % in 10 s (some 10 times
    # faster than copper warms) and a current sense offset of 10 mA.
    mp, ap = params
    s = MountSettings(
        coil_resistance_drift=drift, resistance_drift_time_s=10.0, current_sense_offset_a=offset_a
    )
    plant = MountPlant(s, mp, ap)
    w = 2 * np.pi * 25.0
    force = 55.0
    # The runner motion the window plans: the force's (engine held), the engine's share missed.
    xr = actuator.runner_displacement_harmonic(mp, force, 25.0)

    def cmd(p, st):
        _flux_command(
            p,
            st,
            ap,
            lambda t: force * np.sin(w * t),
            hand_over_n=20.0,
            runner_of_t=lambda t: np.imag(xr * np.exp(1j * w * t)),
        )

    blocks = _run(plant, 4.0, lambda t: 1e-4 * np.sin(w * t + 0.3), cmd)
    fc = _cat(blocks, 'actuator_force_n')
    t = np.arange(fc.size) / RATE
    m = t > 3.0
    got = _phasor(t[m], fc[m], 25.0)
    want = _phasor(t[m], force * np.sin(w * t[m]), 25.0)
    assert abs(got / want) == pytest.approx(1.0, abs=tol)
    assert abs(np.degrees(np.angle(got / want))) < 1.0
    r_hat = blocks[-1].resistance_estimate_ohm
    r_true = plant.true_resistance_ohm(4_000_000_000)
    assert r_hat[0] == pytest.approx(r_true, rel=0.02)
    assert r_hat[1] == pytest.approx(r_true, rel=0.02)
    assert sum(b.flux_steps for b in blocks) == sum(b.current_1_a.size for b in blocks) * 10


def test_flux_window_ends_in_the_fail_safe_ramp_to_zero_current(params):
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)
    w = 2 * np.pi * 25.0

    def cmd(p, s):
        if s < 200_000_000:
            _flux_command(p, s, ap, lambda t: 40.0 * np.sin(w * t), hand_over_n=20.0, n=200)

    blocks = _run(plant, 0.3, lambda t: 0.0 * t, cmd)
    i1 = _cat(blocks, 'current_1_a')
    t = np.arange(i1.size) / RATE
    assert np.max(i1[t < 0.2]) > 0.5
    assert np.all(i1[t > 0.22] == pytest.approx(0.0, abs=1e-6))
    assert np.all(_cat(blocks, 'current_2_a')[t > 0.22] == pytest.approx(0.0, abs=1e-6))


def test_a_disabled_command_after_a_flux_window_takes_the_currents_to_zero_at_once(params):
    # The controller's "output off": a disabled command right after flux windows. The
    # current loop takes over with nothing held in its integrators: below 1 mA within
    # 2 ms, no tail through zero (before: -4 mA decaying over a millisecond).
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)
    w = 2 * np.pi * 25.0
    off_ns = 200_000_000 - 2_500_000  # within a block, mid-swing

    def cmd(p, s):
        if s < 200_000_000:
            _flux_command(p, s, ap, lambda t: 10.0 * np.sin(w * t), hand_over_n=5.0, n=200)
        if s == 190_000_000:
            p.schedule.offer(
                start_ns=off_ns,
                rate_hz=RATE,
                current_1_a=np.zeros(400),
                current_2_a=np.zeros(400),
                voltage_ff_1_v=[],
                voltage_ff_2_v=[],
                enable=False,
            )

    blocks = _run(plant, 0.22, lambda t: 0.0 * t, cmd)
    i1, i2 = _cat(blocks, 'current_1_a'), _cat(blocks, 'current_2_a')
    t = np.arange(i1.size) / RATE
    on = t < off_ns * 1e-9
    assert max(np.abs(i1[on][-40:]).max(), np.abs(i2[on][-40:]).max()) > 0.3
    after = (t > off_ns * 1e-9 + 0.002) & (t < 0.2175)
    assert after.any()
    assert np.abs(i1[after]).max() < 1e-3 and np.abs(i2[after]).max() < 1e-3
    assert min(i1[t > off_ns * 1e-9].min(), i2[t > off_ns * 1e-9].min()) > -1e-4  # no tail


def test_a_command_beyond_the_horizon_is_refused_and_the_coils_go_to_zero(params):
    # 500 s at 3 A from a stray publisher: refused before its samples are copied; the
    # fail-safe ramps the last valid command's current to zero when that window ends.
    mp, ap = params
    plant = MountPlant(MountSettings(), mp, ap)
    ok = plant.schedule.offer(
        start_ns=0,
        rate_hz=RATE,
        current_1_a=np.full(600, 1.0),
        current_2_a=np.zeros(600),
        voltage_ff_1_v=[],
        voltage_ff_2_v=[],
        enable=True,
    )
    huge = np.full(round(500 * RATE), 3.0)
    bad = plant.schedule.offer(
        start_ns=10_000_000,
        rate_hz=RATE,
        current_1_a=huge,
        current_2_a=huge,
        voltage_ff_1_v=[],
        voltage_ff_2_v=[],
        enable=True,
    )
    assert ok and not bad and 'command horizon' in plant.schedule.last_reject_reason
    blocks = _run(plant, 0.1, lambda t: 0.0 * t)
    i1 = _cat(blocks, 'current_1_a')
    t = np.arange(i1.size) / RATE
    assert np.max(i1[t < 0.03]) > 0.9
    assert np.all(np.abs(i1[t > 0.05]) < 1e-6)
