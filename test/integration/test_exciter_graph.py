"""The exciter test of the paper's Fig. 17 in the process graph: ``acm-demo --scenario exciter``.

exciter_sim (the rig and the time source), mount_sim, the controller and the recorder as
processes over DDS, from ``exciter.launch.xml`` through ``acm-launch``; then ``acm-report``
reads the dynamic stiffness off (first sweep) and on (second sweep) from the bag.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from acm_tools.report.frf import model_transfer
from helpers.procs import ros_environment

pytestmark = pytest.mark.ros

TOP = Path(__file__).resolve().parents[2]


def test_the_exciter_demo_measures_the_dynamic_stiffness_off_and_on(ros_domain, tmp_path):
    demo = TOP / 'install' / 'acm_tools' / 'lib' / 'acm_tools' / 'acm-demo'
    out = tmp_path / 'demo'
    r = subprocess.run(
        [sys.executable, str(demo), '--scenario', 'exciter', '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        env=ros_environment(),
    )
    logs = '\n'.join(
        f'--- {p.name}\n{p.read_text()[-1500:]}' for p in (out / 'logs').glob('*.log')
    )
    assert r.returncode == 0, r.stdout + r.stderr + logs
    assert 'exciter_sim ended the launch' in r.stdout, r.stdout
    rep = json.loads((out / 'report' / 'report.json').read_text())
    rows = {row['frequency_hz']: row for row in rep['stiffness_at_peaks']}
    # exciter_sim.yaml's steps, each found in both sweeps
    assert sorted(rows) == [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0], rows
    for f, row in rows.items():
        # ACM off, the chassis fixed: the measured stiffness is the mount's own K_yx (the
        # ideal unit is the datasheet's), read where the displacement is clean.
        assert row['off_n_per_m'] == pytest.approx(float(model_transfer([f])[0]), rel=0.05), f
        assert row['coherence_off'] > 0.99, row
    # The ACM takes it to a quarter or less where the supply allows it (20-40 Hz at 0.1 mm
    # on 13.5 V, docs/exciter.md).
    for f in (20.0, 30.0, 40.0):
        assert rows[f]['ratio'] < 0.25, rows[f]
    assert 'dynamic stiffness on / off at the displacement peaks: 20 Hz' in r.stdout, r.stdout
