"""The mount model of acm_model.mount: limits, consistency, passivity, reciprocity."""

from __future__ import annotations

import numpy as np
import pytest

from acm_model import mount
from acm_model.params import load_mount_params

FREQS = np.array([0.5, 2.0, 5.0, 10.0, 25.0, 50.0, 100.0, 150.0, 200.0, 400.0])


@pytest.fixture(scope='module')
def params():
    return load_mount_params()


def test_static_limit_is_rubber_plus_fluid_spring(params):
    k0 = mount.driving_point_stiffness(params, 0.0)[0]
    assert k0.imag == pytest.approx(0.0, abs=1e-9)
    assert k0.real == pytest.approx(mount.static_stiffness(params), rel=1e-12)
    # K_r = 160 kN/m plus the fluid path through the soft diaphragm: 184 kN/m.
    assert 1.80e5 < k0.real < 1.88e5


def test_static_limit_of_all_transfer_functions(params):
    r = mount.frequency_response(params, 0.0)
    k0 = mount.static_stiffness(params)
    # Engine and chassis see the same static force, opposite signs (Eqs. 8-9).
    assert r.kxx[0].real == pytest.approx(-k0)
    assert r.kyx[0].real == pytest.approx(k0)
    assert r.kxy[0].real == pytest.approx(k0)
    assert r.kyy[0].real == pytest.approx(-k0)
    # The actuator bears no static load: T_xc and T_yc are nearly zero at DC
    # (zeros near the origin from the soft diaphragm K_t, paper Section 3.2).
    assert abs(r.txc[0]) < 0.1
    assert r.tyc[0] == pytest.approx(-r.txc[0])


def test_closed_forms_equal_state_space(params):
    a = mount.frequency_response(params, FREQS)
    b = mount.frequency_response_state_space(params, FREQS)
    for name in ('kxx', 'kxy', 'kyx', 'kyy', 'txc', 'tyc'):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, err_msg=name)


def _impedance_matrix(r, i):
    """Force applied *on* the mount at (x, y) per unit displacement (x, y)."""
    return -np.array([[r.kxx[i], r.kxy[i]], [r.kyx[i], r.kyy[i]]])


def test_passive_mount_absorbs_energy_at_every_frequency(params):
    f = np.linspace(0.2, 500.0, 600)
    r = mount.frequency_response(params, f)
    for i in range(len(f)):
        h = _impedance_matrix(r, i)
        # Mean power into the mount is (omega/2) q^H Im(H) q for symmetric H.
        assert np.linalg.eigvalsh(h.imag).min() >= -1e-9 * np.abs(h).max()


def test_printed_kyy_violates_passivity(params):
    f = np.linspace(0.2, 500.0, 600)
    r = mount.printed_closed_forms(params, f)
    worst = min(np.linalg.eigvalsh(_impedance_matrix(r, i).imag).min() for i in range(len(f)))
    assert worst < -1e3  # the printed K_yy would make the mount an energy source


def test_transfer_stiffness_is_reciprocal(params):
    r = mount.frequency_response_state_space(params, FREQS)
    np.testing.assert_allclose(r.kxy, r.kyx, rtol=1e-9)


def _runner_per_displacement(params, freqs, which):
    """(x_c - y) per unit x or y, with f_c = 0, from the state-space model."""
    ss = mount.state_space(params)
    s = 2j * np.pi * freqs
    i_xr = mount.OUTPUTS.index('x_r')
    out = []
    for sk in s:
        g = ss.c @ np.linalg.solve(sk * np.eye(4) - ss.a, ss.b) + ss.d
        if which == 'x':
            out.append(g[i_xr, mount.INPUTS.index('x')])
        else:
            out.append(g[i_xr, mount.INPUTS.index('y')] + sk * g[i_xr, mount.INPUTS.index('v_y')])
    return np.array(out)


def test_force_transmissibility_is_reciprocal_with_runner_motion(params):
    r = mount.frequency_response(params, FREQS)
    # Maxwell-Betti: F_x/f_c = X_r/X (the paper's Eq. 27) and F_y/f_c = X_r/Y.
    np.testing.assert_allclose(r.txc, _runner_per_displacement(params, FREQS, 'x'), rtol=1e-9)
    np.testing.assert_allclose(r.tyc, _runner_per_displacement(params, FREQS, 'y'), rtol=1e-9)


def test_printed_tyc_fails_reciprocity(params):
    printed = mount.printed_closed_forms(params, FREQS).tyc
    truth = _runner_per_displacement(params, FREQS, 'y')
    assert np.max(np.abs(printed - truth) / np.abs(truth)) > 0.5


def test_printed_forms_that_are_right(params):
    a = mount.frequency_response(params, FREQS)
    p = mount.printed_closed_forms(params, FREQS)
    for name in ('kxx', 'kxy', 'kyx', 'txc'):
        np.testing.assert_allclose(getattr(p, name), getattr(a, name), rtol=1e-12)


def test_loss_angle_peaks_at_inertia_track_resonance(params):
    f = np.linspace(0.5, 50.0, 2000)
    la = mount.loss_angle_deg(mount.driving_point_stiffness(params, f))
    f_peak = f[np.argmax(la)]
    assert 2.0 < f_peak < 10.0
    assert la.max() > 20.0


def test_runner_compliance_tends_to_eq14_with_damping(params):
    f = np.array([60.0, 100.0, 200.0])
    s = 2j * np.pi * f
    p = params
    eq14 = 1.0 / (
        p.runner_mass_kg * s**2
        + p.actuator_damping_n_s_per_m * s
        + p.actuator_stiffness_n_per_m
        + p.decoupler_area_m2**2 / p.volumetric_compliance_m5_per_n
    )
    np.testing.assert_allclose(mount.runner_compliance(p, f), eq14, rtol=0.02)


def _fit_sine(t, sig, f):
    basis = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    (c, s_), *_ = np.linalg.lstsq(basis, sig, rcond=None)
    return complex(c, -s_)  # sig = Re(A e^{j w t})


@pytest.mark.slow
@pytest.mark.parametrize('freq_hz', [5.0, 20.0, 50.0, 100.0])
@pytest.mark.parametrize('drive', ['x', 'y', 'f_c'])
def test_time_domain_matches_frequency_response(params, freq_hz, drive):
    # 100 kHz: the zero-order hold's half-step delay is then 0.18 deg at 100 Hz.
    dt = 1.0 / 100000.0
    sim = mount.DiscreteMount(params, dt_s=dt)
    n_settle = int(1.2 / dt)  # the track mode (5 Hz, zeta 0.5) decays with tau = 57 ms
    n_fit = round(10 / freq_hz / dt)
    t = np.arange(n_settle + n_fit) * dt
    w = 2 * np.pi * freq_hz
    amp = {'x': 1e-4, 'y': 1e-4, 'f_c': 20.0}[drive]
    u = np.zeros((len(t), 4))
    tm = t
    if drive == 'x':
        u[:, 0] = amp * np.cos(w * tm)
    elif drive == 'y':
        u[:, 1] = amp * np.cos(w * tm)
        u[:, 2] = -amp * w * np.sin(w * tm)
    else:
        u[:, 3] = amp * np.cos(w * tm)
    out = sim.simulate(u)
    r = mount.frequency_response(params, freq_hz)
    expect = {
        'x': (r.kxx[0], r.kyx[0]),
        'y': (r.kxy[0], r.kyy[0]),
        'f_c': (r.txc[0], r.tyc[0]),
    }[drive]
    ts = t[n_settle:]
    for col, h in zip((0, 1), expect, strict=True):
        got = _fit_sine(ts, out[n_settle:, col], freq_hz) / amp
        assert abs(got) == pytest.approx(abs(h), rel=0.01)
        dphase = np.degrees(np.angle(got / h))
        assert abs(dphase) < 0.573  # 1 % of a radian
