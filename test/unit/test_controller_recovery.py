"""A burst of absurd estimates does not hold the controller down (acm_controller core)."""

from __future__ import annotations

import pytest

from acm_controller.core.controller import Controller, ControllerSettings, Estimate

W_RAD_S = 78.5  # 750 rev/min
BLOCK_NS = 10_000_000


@pytest.mark.parametrize('mode', ['flux', 'shaped'])
def test_the_force_is_back_within_a_second_after_1_3_s_of_estimates_at_1e6_n(mode):
    ctl = Controller(ControllerSettings(mode=mode))
    amplitude = {}
    for k in range(400):
        t = k * BLOCK_NS
        amp = 1e6 if 100 <= k < 230 else 34.0
        ctl.on_estimate(
            Estimate(t, True, 'OK', (W_RAD_S * t * 1e-9) % 12.566, W_RAD_S, (2.0,), (amp,), (0.0,))
        )
        w = ctl.command(t + BLOCK_NS, now_ns=t)
        amplitude[k] = w.force_amplitude_n
        assert float(w.current_1_a.max(initial=0.0)) <= 4.0  # never beyond I_max
    before = amplitude[99]
    assert before > 40.0
    assert amplitude[200] < before  # the absurd request was limited, not obeyed
    assert amplitude[230 + 100] == pytest.approx(before, rel=0.01)  # 1 s after: back


def test_an_order_the_estimator_does_not_give_is_named():
    ctl = Controller(ControllerSettings(orders=(2.0, 4.0), ramp_s=0.0))
    ctl.on_estimate(Estimate(0, True, 'OK', 0.0, W_RAD_S, (2.0,), (34.0,), (0.0,)))
    w = ctl.command(BLOCK_NS, now_ns=0)
    assert w.enable and w.force_amplitude_n > 40.0
    assert 'no order 4 of the orders setting: cancelling 2 only' in w.reason
