"""Actuator force law (Eq. 13), coil electrics and Eq. 26 in acm_model.actuator."""

from __future__ import annotations

import numpy as np
import pytest

from acm_model import actuator
from acm_model.errors import ParameterError
from acm_model.params import load_actuator_params, load_mount_params


@pytest.fixture(scope='module')
def ap():
    return load_actuator_params()


def test_force_at_centre_is_k_m_i2_over_g2(ap):
    km = 4e-7 * np.pi * 400**2 * 268e-6 / 4
    f = actuator.maxwell_force(ap, 4.0, 0.0, 0.0)
    assert f == pytest.approx(km * 16 / 1.5e-3**2, rel=1e-9)
    assert 90.0 < f < 100.0  # about 96 N at I_max


def test_coils_pull_in_opposite_directions_and_balance(ap):
    assert actuator.maxwell_force(ap, 2.0, 2.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert actuator.maxwell_force(ap, 0.0, 2.0, 0.0) < 0.0
    # Closing coil 1's gap (x_r > 0) increases its pull: negative stiffness.
    assert actuator.maxwell_force(ap, 2.0, 0.0, 0.2e-3) > actuator.maxwell_force(ap, 2.0, 0.0, 0)


def test_magnetic_stiffness_is_the_force_gradient(ap):
    x, h = 0.3e-3, 1e-8
    num = actuator.maxwell_force(ap, 3.0, 1.0, x + h) - actuator.maxwell_force(ap, 3.0, 1.0, x - h)
    assert actuator.magnetic_stiffness(ap, 3.0, 1.0, x) == pytest.approx(num / (2 * h), rel=1e-5)


def test_end_stops_limit_the_gap(ap):
    g1, g2 = actuator.coil_gaps(ap, 5e-3)
    assert g1 == pytest.approx(ap.min_gap_m)
    assert g2 == pytest.approx(ap.nominal_gap_m + 5e-3)
    assert np.isfinite(actuator.maxwell_force(ap, 4.0, 0.0, 5e-3))


def test_inductance_follows_the_gap_and_inverts(ap):
    assert actuator.coil_inductance(ap, ap.nominal_gap_m) == pytest.approx(0.01796, rel=1e-3)
    gaps = np.array([0.5e-3, 1.0e-3, 1.5e-3, 2.5e-3])
    back = actuator.gap_from_inductance(ap, actuator.coil_inductance(ap, gaps))
    np.testing.assert_allclose(back, gaps, rtol=1e-12)
    dl = actuator.coil_inductance_gap_derivative(ap, 1e-3)
    num = actuator.coil_inductance(ap, 1e-3 + 1e-9) - actuator.coil_inductance(ap, 1e-3 - 1e-9)
    assert dl == pytest.approx(num / 2e-9, rel=1e-5)


def test_the_coil_model_is_the_ideal_gap_magnet_of_eq13(ap):
    # One constant: the inductance is Eq. 26's mu_0 N^2 A_p / (2 g), 18 mH at g_0, whose
    # co-energy gives Eq. 13's force; Table 3's measured 10 mH is kept for reference only.
    assert actuator.ideal_gap_inductance(ap, ap.nominal_gap_m) == pytest.approx(0.01796, rel=1e-3)
    g0 = ap.nominal_gap_m
    assert ap.coil_inductance_h == pytest.approx(actuator.ideal_gap_inductance(ap, g0))
    assert ap.measured_inductance_h == pytest.approx(0.010)
    g = np.array([0.6e-3, 1.5e-3, 2.2e-3])
    i = np.array([0.5, 2.0, 3.5])
    # Force from the co-energy W'(i, g) = L(g) i^2 / 2 at constant current, by differences.
    h = 1e-9
    w = [0.5 * actuator.coil_inductance(ap, g + s) * i**2 for s in (h, -h)]
    assert np.allclose(
        -(w[0] - w[1]) / (2 * h), actuator.maxwell_force(ap, i, 0.0, g0 - g), rtol=1e-6
    )
    lam = actuator.coil_flux_linkage(ap, i, g)
    assert np.allclose(actuator.coil_current_from_flux(ap, lam, g), i)
    km = ap.force_constant_n_m2_per_a2
    assert np.allclose(actuator.flux_force(ap, lam, 0.0), km * i**2 / g**2)
    assert np.allclose(actuator.magnetic_energy(ap, i, g), lam**2 * g / (2 * ap.flux_constant_h_m))


@pytest.mark.parametrize('b', [0.0, 5.0, 30.0])
def test_flux_split_makes_the_force_exactly_and_hands_over_smoothly(ap, b):
    f = 60.0 * np.sin(np.linspace(0.0, 4 * np.pi, 801))
    l1, l2 = actuator.flux_for_force(ap, f, hand_over_n=b)
    assert np.all(l1 >= 0) and np.all(l2 >= 0)
    np.testing.assert_allclose(actuator.flux_force(ap, l1, l2), f, atol=1e-9)
    np.testing.assert_allclose(l1 * l2, ap.flux_constant_h_m * b, rtol=1e-9, atol=1e-15)
    steps = np.max(np.abs(np.diff(l1)))
    if b > 0:  # smooth: no step larger than the sine's own slope would give
        assert steps < 0.004
    with pytest.raises(ParameterError, match='hand-over force'):
        actuator.flux_for_force(ap, f, hand_over_n=-1.0)


def test_an_old_parameter_file_with_coil_inductance_gets_one_line(tmp_path):
    from acm_model.params import default_actuator_file, load_actuator_params

    text = (
        default_actuator_file().read_text().replace('measured_inductance_h', 'coil_inductance_h')
    )
    path = tmp_path / 'old.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError, match='coil_inductance_h is no longer a parameter'):
        load_actuator_params(path)


@pytest.mark.parametrize('x_r', [-0.4e-3, 0.0, 0.25e-3])
def test_eq26_recovers_runner_displacement_from_both_coils(ap, x_r):
    w = 2 * np.pi * 2000.0
    g1, g2 = actuator.coil_gaps(ap, x_r)
    i_c = 0.05
    v1 = w * actuator.coil_inductance(ap, g1) * i_c
    v2 = w * actuator.coil_inductance(ap, g2) * i_c
    kw = {'carrier_omega_rad_s': w, 'current_amplitude_a': i_c}
    x1 = actuator.runner_displacement_from_carrier(ap, voltage_amplitude_v=v1, coil=1, **kw)
    x2 = actuator.runner_displacement_from_carrier(ap, voltage_amplitude_v=v2, coil=2, **kw)
    assert x1 == pytest.approx(x_r, abs=1e-12)
    assert x2 == pytest.approx(x_r, abs=1e-12)


def test_runner_harmonic_includes_damping():
    mp = load_mount_params()
    x = actuator.runner_displacement_harmonic(mp, 50.0, 100.0)
    eq15 = 50.0 / (actuator.runner_stiffness_eq14(mp) - (2 * np.pi * 100) ** 2 * mp.runner_mass_kg)
    # Same order as Eq. 15 but lagging by the damping's phase.
    assert 0.7 < abs(x) / abs(eq15) < 1.1
    assert np.angle(x) < -0.1
