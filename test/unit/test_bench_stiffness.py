"""The dynamic-stiffness test of the paper's Fig. 17 on the cores
(acm_tools.bench.stiffness_rig)."""

from __future__ import annotations

import math

import pytest

from acm_model.mount import frequency_response
from acm_model.params import load_mount_params
from acm_tools.bench.stiffness import stiffness_table
from acm_tools.bench.stiffness_rig import dynamic_stiffness, reference_estimate


@pytest.fixture(scope='module')
def result() -> dict:
    return dynamic_stiffness(frequencies_hz=(20.0, 50.0), log=lambda *_: None)


def test_reference_is_the_models_passive_force_on_the_virtual_crank() -> None:
    m = load_mount_params()
    f_hz, x = 50.0, 1e-4
    est = reference_estimate(m, f_hz, x, 123_000_000)
    k = complex(frequency_response(m, f_hz).kyx[0])
    assert est.valid and est.orders == (2.0,)
    assert est.speed_rad_s == pytest.approx(math.pi * f_hz)  # order 2 at 50 Hz
    assert est.amplitude_n[0] == pytest.approx(abs(k) * x)
    # F(t) = A cos(2 theta + phi) with theta = w t / 2: at the stamp it is Re(K X e^{j w t}).
    w = 2 * math.pi * f_hz
    t = 0.123
    f_est = est.amplitude_n[0] * math.cos(2 * est.crank_angle_rad + est.phase_rad[0])
    assert f_est == pytest.approx(
        (k * x * complex(math.cos(w * t), math.sin(w * t))).real, rel=1e-9, abs=1e-9
    )


def test_passive_stiffness_of_the_plant_is_the_models(result: dict) -> None:
    for row in result['rows']:
        # measured: agreement to better than 0.01 % (same model, exact discretisation)
        assert row['k_passive_n_per_m'] == pytest.approx(row['k_model_n_per_m'], rel=0.01)
        assert 2e5 < row['k_passive_n_per_m'] < 5e5  # ~340-350 kN/m with Table 2


def test_control_on_lowers_the_transmitted_force(result: dict) -> None:
    rows = {r['frequency_hz']: r for r in result['rows']}
    # Measured with the shipped settings: 20.9 dB at 20 Hz, 14.3 dB at 50 Hz (force-limited
    # by the negative-stiffness margin, scale 0.91 and 0.81). A working feed-forward with a
    # wrong sign or phase would not reduce at all; 6 dB is a check of function, not a target.
    assert rows[20.0]['reduction_db'] > 6.0
    assert rows[50.0]['reduction_db'] > 6.0
    for r in rows.values():
        assert r['end_stop_steps'] == 0
        assert 0 < r['actuator_force_achieved_n'] <= r['actuator_force_required_n'] * 1.05
    table = stiffness_table(result)
    assert table.count('\n') == 2 + len(rows)  # header, rule, paper row, one per frequency
    assert 'Fig. 17' in table
