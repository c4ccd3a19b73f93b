"""acm-bench messages between two real processes: every message sent is taken and costed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers.procs import ros_environment

pytestmark = pytest.mark.ros


def test_every_type_is_sent_taken_and_costed(tmp_path, ros_domain):
    r = subprocess.run(
        [
            sys.executable,
            '-m',
            'acm_tools.bench',
            'messages',
            '--count',
            '50',
            '--out',
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        env=ros_environment(),
        timeout=240,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads((tmp_path / 'messages.json').read_text())
    cases = {c['case']: c for c in res['cases']}
    assert set(cases) == {'BlockDone', 'PulseTrain', 'SampledSignal', 'CoilCommand'}
    for c in cases.values():
        assert c['sent'] == 50 and c['received'] == 50, c
        assert c['publish_us'] > 0 and c['take_us'] > 0 and c['build_us'] > 0, c
    assert f'results in {tmp_path / "messages.json"}' in r.stdout
