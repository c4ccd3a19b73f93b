"""The batch loop's fingerprint: the control figures of the ideal plant.

Refactors of the protocol, the nodes or the plant's hardware model must not change what
the controller does with the ideal plant (the datasheet unit, ``unit=None``). This test
runs the closed idle loop (the flux drive and the paper's shaped current drive, the ACM
on after 2 s) and compares its firing-order and RMS reduction over the last second with
the recorded ones, to 0.01 dB (a digest of the samples would also flag the last bits of
a different CPU's floating point; these figures do not move with those).

A change that means to alter the control (a rule of the drive, the sensing, the
estimator) updates :data:`FIGURES` in the same commit and says there by how much
``acm-bench control`` moved; figures that change without such a commit are a regression.
"""

from __future__ import annotations

import pytest

#: (firing-order, RMS) reduction [dB] of the 1 s frame 2.5-3.5 s, ACM on from 2 s.
FIGURES = {
    'flux': (44.339, 10.238),
    'shaped': (19.318, 10.724),
}

TOLERANCE_DB = 0.01


def loop_figures(mode: str) -> tuple[float, float]:
    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_tools.bench.control import idle_frames
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    res = run_loop(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
        mode=mode,
        enable_at_s=2.0,
        duration_s=3.5,
    )
    r = idle_frames(res, enable_at_s=2.0, settle_s=0.5)
    return r['firing_db_median'], r['rms_db_median']


@pytest.mark.parametrize('mode', sorted(FIGURES))
def test_the_ideal_plants_closed_loop_keeps_its_figures(mode):
    firing, rms = loop_figures(mode)
    want = FIGURES[mode]
    assert abs(firing - want[0]) <= TOLERANCE_DB and abs(rms - want[1]) <= TOLERANCE_DB, (
        f'the {mode} drive on the ideal plant moved: firing order {firing:.3f} dB, RMS '
        f'{rms:.3f} dB against {want[0]:.3f} / {want[1]:.3f} dB; if the change is meant, '
        'update FIGURES and say in the commit by how much acm-bench control moved'
    )
