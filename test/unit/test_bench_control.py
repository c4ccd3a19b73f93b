"""acm-bench control: the 60 s idle's per-frame figures (acm_tools.bench.control.idle_frames) on a
synthetic trace with known levels, and its table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acm_tools.bench.control import MODES, idle_frames
from acm_tools.bench.control_tables import LONG_IDLE_KEY, long_idle_table, operating_points
from acm_tools.loop import LoopResult


def _trace(levels, duration_s=20.0, rate_hz=2000.0, stops=0) -> LoopResult:
    """The firing order (25 Hz at 750 rev/min) at ``levels(t)`` [N], nothing else."""
    t = np.arange(round(duration_s * rate_hz)) / rate_hz
    theta = 2 * math.pi * 12.5 * t  # cycle angle: order 2 at 25 Hz
    a = levels(t)
    f = a * np.cos(2 * theta + 0.3)
    z = np.zeros_like(t)
    return LoopResult(t, f, z, theta, z + 750.0, [], stops)


def test_flux_is_first_and_the_long_idle_is_no_operating_point():
    assert MODES[0] == 'flux' and set(MODES) == {'flux', 'shaped', 'naive', 'bias', 'fxlms'}
    res = {'idle D 750 rpm': {}, LONG_IDLE_KEY: {}}
    assert list(operating_points(res)) == ['idle D 750 rpm']


def test_idle_frames_find_median_worst_frame_and_its_time():
    def levels(t):
        a = np.where(t < 3.0, 30.0, 0.3)  # off: 30 N; on: 40 dB down
        a = np.where((t >= 11.0) & (t < 12.0), 3.0, a)  # one frame only 20 dB down
        return np.where((t >= 3.0) & (t < 4.0), 15.0, a)  # settling: not judged

    r = idle_frames(_trace(levels), enable_at_s=3.0, settle_s=1.0, frame_s=1.0)
    assert r['frames'] == 16  # 4-20 s
    assert r['passive_order_n'] == pytest.approx(30.0, rel=1e-3)
    assert r['passive_rms_n'] == pytest.approx(30.0 / math.sqrt(2), rel=1e-2)
    assert r['firing_db_median'] == pytest.approx(40.0, abs=0.05)
    assert r['firing_db_worst'] == pytest.approx(20.0, abs=0.5)
    assert r['worst_frame_s'][0] == pytest.approx(11.0, abs=0.01)
    assert r['worst_frame_s'][1] == pytest.approx(12.0, abs=0.01)
    # A pure firing order: the RMS falls with it.
    assert r['rms_db_median'] == pytest.approx(40.0, abs=0.1)
    assert r['rms_db_worst'] == pytest.approx(20.0, abs=0.5)
    assert len(r['firing_db_frames']) == len(r['frame_start_s']) == 16
    with pytest.raises(ValueError, match='no 1 s frame'):
        idle_frames(_trace(levels, duration_s=4.5), enable_at_s=3.0)


def test_long_idle_table_has_a_row_per_drive_and_says_pole_contact():
    def levels(t):
        return np.where(t < 3.0, 30.0, 0.3)

    idle = {
        'window': {'text': '1 s frames 4-20 s', 'frame_s': 1.0},
        'flux': idle_frames(_trace(levels), enable_at_s=3.0),
        'shaped': idle_frames(_trace(levels, stops=12), enable_at_s=3.0),
    }
    lines = long_idle_table(idle).splitlines()
    assert lines[0].endswith('1 s frames 4-20 s')
    assert lines[4].startswith('| flux | 40.0 / 40.0 |') and lines[4].endswith('| no |')
    assert lines[5].startswith('| shaped |') and lines[5].endswith('| yes, 12 steps |')
