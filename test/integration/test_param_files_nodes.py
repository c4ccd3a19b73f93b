"""Every node takes its installed parameter file under any node name (the files are keyed ``/**``).

A car with two mounts renames nodes (``-r __node:=front_controller``) or puts them under a
namespace; a file keyed by the default node name would then be dropped without a word. Each
node here is started renamed with its installed file plus one parameter it does not declare,
appended to the same ``ros__parameters``: the node must refuse exactly that one, which shows
that the file reached the renamed node and that every other entry of it is a declared parameter.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from helpers.procs import node_argv, ros_environment

pytestmark = pytest.mark.ros

TOP = Path(__file__).resolve().parents[2]

NODES = [
    ('acm_plant_sim', 'engine_sim', 'engine_sim.yaml'),
    ('acm_plant_sim', 'mount_sim', 'mount_sim.yaml'),
    ('acm_estimator', 'estimator', 'estimator.yaml'),
    ('acm_controller', 'controller', 'controller.yaml'),
    ('acm_controller', 'fxlms_controller', 'fxlms_controller.yaml'),
]


@pytest.mark.parametrize(('pkg', 'exe', 'file'), NODES, ids=[n[1] for n in NODES])
def test_a_renamed_node_takes_its_installed_parameter_file(ros_domain, tmp_path, pkg, exe, file):
    installed = TOP / 'install' / pkg / 'share' / pkg / 'config' / file
    assert installed.is_file(), f'{installed} is not installed (setup.py data_files)'
    text = installed.read_text()
    assert text.count('ros__parameters:') == 1, file
    probe = tmp_path / file
    probe.write_text(text.rstrip('\n') + '\n    not_a_parameter: 1.0\n')
    name = f'front_{exe}'
    r = subprocess.run(
        node_argv(pkg, exe, '-r', f'__node:={name}', '--params-file', str(probe)),
        capture_output=True,
        text=True,
        timeout=60,
        env=ros_environment(),
    )
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert lines == [
        f"{exe}: {name}: unknown parameter 'not_a_parameter' "
        f'(ros2 param list /{name} names them all)'
    ], r.stderr
