"""engine_sim's crank wheel: the once-per-revolution run-out option."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_plant_sim.core.crank_sensors import make_wheel, random_streams
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator


def _wheel(runout_deg: float, seed: int = 4):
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
    plain, rough = _wheel(0.0), _wheel(0.2)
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
    np.testing.assert_array_equal(sim.wheel.tooth_error_rad, _wheel(0.0).tooth_error_rad)
    rough = EngineSimulator(EngineSettings(seed=4, wheel_runout_deg=0.1))
    assert np.max(np.abs(rough.wheel.tooth_error_rad - sim.wheel.tooth_error_rad)) > math.radians(
        0.05
    )
