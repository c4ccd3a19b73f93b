"""The copper resistance from the coils' mean voltage and current (pure core, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_controller.core.coil_resistance import MIN_MEAN_CURRENT_A, CopperResistance
from acm_controller.core.errors import InputError

FS = 20000.0
BLOCK = 200  # samples per 10 ms block


def _block(k: int, r_ohm: float, *, mean_a: float = 1.5, flux_wb=None):
    """Block ``k`` of a coil pulling at 25 Hz whose flux is any bounded function of time."""
    t = (k * BLOCK + np.arange(BLOCK + 1)) / FS
    i = mean_a + np.sin(2 * np.pi * 25.0 * t)
    lam = (flux_wb or (lambda t, i: 0.012 * i))(t, i)
    v = r_ohm * i[:-1] + np.diff(lam) * FS  # R i + d lambda / dt, held over each sample
    return v, i[:-1]


def _saturating(t, i):
    # a flux the datasheet's coil law lacks: leakage, an iron gap, saturation and a drift
    return 0.05 * np.tanh(i / 1.2) + 0.002 * i + 0.004 * np.sin(2 * np.pi * 1.3 * t)


def test_the_resistance_is_the_coils_whatever_the_flux_does():
    est = CopperResistance()
    for k in range(400):  # 4 s
        v, i = _block(k, 4.7, flux_wb=_saturating)
        assert est.update(FS, v, 0.9 * v, i, 0.9 * i)
    r1, r2 = est.resistance_ohm()
    assert r1 == pytest.approx(4.7, rel=0.01)
    assert r2 == pytest.approx(4.7, rel=0.01)


def test_the_estimate_follows_a_warming_coil_within_its_time_constant():
    est = CopperResistance(time_constant_s=1.0, settle_s=0.5, offer_s=1.5)
    for k in range(300):
        v, i = _block(k, 4.0)
        est.update(FS, v, v, i, i)
    assert est.resistance_ohm()[0] == pytest.approx(4.0, rel=0.005)
    for k in range(300, 800):  # 5 s at 4.6 ohm: five time constants
        v, i = _block(k, 4.6)
        est.update(FS, v, v, i, i)
    assert est.resistance_ohm()[0] == pytest.approx(4.6, rel=0.01)


def test_nothing_is_offered_before_settling_nor_for_a_coil_that_hardly_conducts():
    est = CopperResistance(time_constant_s=1.0, settle_s=0.5, offer_s=1.5)
    for k in range(150):
        v, i = _block(k, 4.0)
        lo_v, lo_i = _block(k, 4.0, mean_a=0.0)
        est.update(FS, v, 0.05 * lo_v, i, 0.05 * lo_i)
    assert est.resistance_ohm() is None  # 1.5 s of the 2 s
    for k in range(150, 250):
        v, i = _block(k, 4.0)
        lo_v, lo_i = _block(k, 4.0, mean_a=0.0)
        est.update(FS, v, 0.05 * lo_v, i, 0.05 * lo_i)
    r1, r2 = est.resistance_ohm()
    assert r1 == pytest.approx(4.0, rel=0.01)
    assert math.isnan(r2) and abs(est.mean_current_a()[1]) < MIN_MEAN_CURRENT_A


@pytest.mark.parametrize(
    'block',
    [
        (np.zeros(0),) * 4,
        (np.ones(10), np.ones(9), np.ones(10), np.ones(10)),
        (np.full(10, np.nan), np.ones(10), np.ones(10), np.ones(10)),
        (np.ones((2, 5)),) * 4,
    ],
)
def test_a_malformed_block_is_not_taken(block):
    est = CopperResistance(settle_s=0.0, offer_s=0.0)
    assert not est.update(FS, *block)
    assert not est.update(0.0, *(np.ones(10),) * 4)
    assert est.driven_s == 0.0 and est.resistance_ohm() is None


@pytest.mark.parametrize(
    'kw', [{'time_constant_s': 0.0}, {'settle_s': -1.0}, {'offer_s': math.nan}]
)
def test_bad_settings_are_refused(kw):
    with pytest.raises(InputError):
        CopperResistance(**kw)
