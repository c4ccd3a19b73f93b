"""The exciter rig's program: the stepped sine in time and the rig's reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_model.errors import ParameterError
from acm_model.mount import frequency_response
from acm_model.params import load_mount_params
from acm_plant_sim.core.exciter import ExciterProgram, ExciterSettings, virtual_crank


def _program(**kw) -> ExciterProgram:
    base = dict(frequencies_hz=(20.0, 50.0), amplitude_m=1e-4, dwell_s=1.0, fade_s=0.2)
    return ExciterProgram(ExciterSettings(**{**base, **kw}))


def test_each_step_holds_its_frequency_at_the_amplitude_between_its_fades():
    p = _program()
    assert (p.sweep_s, p.length_s) == (2.0, 4.0)
    t = np.arange(0.0, p.length_s, 1.0 / 20000.0)
    x = p.displacement(t)
    for k, f in enumerate((20.0, 50.0, 20.0, 50.0)):
        sel = (t >= k + 0.25) & (t < k + 0.75)
        tau = t[sel] - k
        np.testing.assert_allclose(x[sel], 1e-4 * np.cos(2 * np.pi * f * tau), atol=1e-12)
    # raised-cosine fades: no step at a step's edges, nothing after the program
    assert np.max(np.abs(np.diff(x))) < 1e-4 * 2 * np.pi * 50.0 / 20000.0 * 1.01
    assert np.all(p.displacement(np.array([4.0, 5.0])) == 0.0)


def test_the_reference_is_the_passive_force_on_the_virtual_crank():
    mount = load_mount_params()
    p = _program()
    t_ns = 2_500_000_000  # second sweep, 20 Hz, 0.5 s into the step
    theta, speed, f, amp, phase = p.reference(mount, t_ns)
    want = complex(frequency_response(mount, 20.0).kyx[0]) * 1e-4
    assert f == 20.0 and speed == pytest.approx(2 * np.pi * 20.0 / 2)
    assert amp == pytest.approx(abs(want)) and phase == pytest.approx(np.angle(want))
    assert theta == pytest.approx(math.fmod(speed * 0.5, 4 * math.pi))
    # The force it stands for, Re(F e^{j 2 theta}), is K_yx times the displacement's phasor:
    # x = X cos(2 theta) at the same instant.
    x = p.displacement(np.array([t_ns * 1e-9]))[0]
    assert x == pytest.approx(1e-4 * math.cos(2 * theta), abs=1e-15)
    # faded out at a step's edge, zero after the program
    assert p.reference(mount, 3_000_000_000)[3] == pytest.approx(0.0, abs=1e-12)
    assert p.reference(mount, 4_000_000_000)[3] == 0.0


def test_the_stiffness_rig_uses_the_same_virtual_crank():
    from acm_tools.bench.stiffness_rig import reference_estimate

    mount = load_mount_params()
    est = reference_estimate(mount, 40.0, 1e-4, 123_456_789)
    theta, speed = virtual_crank(40.0, 123_456_789)
    assert (est.crank_angle_rad, est.speed_rad_s) == (theta, speed)


@pytest.mark.parametrize(
    ('kw', 'says'),
    [
        ({'frequencies_hz': ()}, 'at least one frequency'),
        ({'frequencies_hz': (20.0, 2000.0)}, '2000.0 is not a frequency'),
        ({'fade_s': 0.6}, 'less than half of dwell_s'),
    ],
)
def test_bad_programs_are_refused_naming_the_setting(kw, says):
    with pytest.raises(ParameterError, match=says):
        _program(**kw)
