"""The installed launch files start a graph that runs, with parameters every node takes.

Two parts, both with the real nodes over DDS:

* each node of each launch file is started with the parameters the file gives it (its
  installed file and the inline values, typed as ``launch`` types them) plus one parameter no
  node declares: the node must refuse exactly that one, so every other name is declared and
  every value is one it takes (a misspelt or out-of-range parameter in a launch file fails
  here, with the node's own line);
* ``acm-launch`` runs each file to its end (the time source's exit shuts the launch down)
  and the recorded bag shows the ACM cancelling the firing order.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from acm_bag.replay import BagSource
from acm_tools.launch_files import Workspace, check, find_launch_file
from helpers.layouts import layout_problems
from helpers.procs import node_argv, ros_environment

pytestmark = pytest.mark.ros

TOP = Path(__file__).resolve().parents[2]
WS = Workspace(tuple(sorted(p for p in (TOP / 'install').iterdir() if p.is_dir())))
GIVEN = {
    'idle_closed_loop.launch.xml': {},
    'vehicle_bag_replay.launch.xml': {'bag': str(TOP / 'bags' / 'vehicle_idle_d')},
    'two_mounts.launch.xml': {},
    'bag_play_graph.launch.xml': {},
}
CASES = [
    (file, node.full_name)
    for file, given in GIVEN.items()
    for node in check(find_launch_file('acm_bringup', file, WS), given, WS)
    if node.parameters
]


@pytest.mark.parametrize(
    ('file', 'name'), CASES, ids=[f'{f.split(".")[0]}-{n.strip("/")}' for f, n in CASES]
)
def test_every_parameter_a_launch_file_gives_is_one_the_node_takes(
    ros_domain, tmp_path, file, name
):
    nodes = check(find_launch_file('acm_bringup', file, WS), GIVEN[file], WS)
    node = next(n for n in nodes if n.full_name == name)
    count = iter(range(100))

    def write(block: dict) -> Path:
        f = tmp_path / f'inline_{next(count)}.yaml'
        f.write_text(yaml.safe_dump({'/**': {'ros__parameters': block}}))
        return f

    probe = write({'not_a_parameter': 1.0})
    argv = node_argv(node.pkg, node.exec, *node.ros_args(write), '--params-file', str(probe))
    r = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=ros_environment())
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    who = node.exec if node.name == node.exec else f'{node.exec}: {node.name}'  # (its words)
    assert lines == [
        f"{who}: unknown parameter 'not_a_parameter' (ros2 param list {name} names them all)"
    ], r.stderr


def _launch_and_report(tmp_path: Path, file: str, *given: str, namespace: str = '') -> dict:
    launcher = TOP / 'install' / 'acm_tools' / 'lib' / 'acm_tools' / 'acm-launch'
    bag = tmp_path / 'run'
    r = subprocess.run(
        [
            sys.executable,
            str(launcher),
            'acm_bringup',
            file,
            *given,
            '--logs',
            str(tmp_path / 'logs'),
        ],
        capture_output=True,
        text=True,
        timeout=240,
        env=ros_environment(),
    )
    logs = '\n'.join(
        f'--- {p.name}\n{p.read_text()[-1500:]}' for p in (tmp_path / 'logs').glob('*.log')
    )
    assert r.returncode == 0, r.stdout + r.stderr + logs
    assert 'ended the launch' in r.stdout, r.stdout
    report = TOP / 'install' / 'acm_tools' / 'lib' / 'acm_tools' / 'acm-report'
    out = tmp_path / 'report'
    ns = ['--namespace', namespace] if namespace else []
    rr = subprocess.run(
        [sys.executable, str(report), str(bag), '--out', str(out), *ns],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert rr.returncode == 0, rr.stdout + rr.stderr
    return json.loads((out / 'report.json').read_text())


def test_the_idle_launch_runs_the_closed_loop_to_its_end_and_records_it(ros_domain, tmp_path):
    rep = _launch_and_report(
        tmp_path,
        'idle_closed_loop.launch.xml',
        f'bag:={tmp_path / "run"}',
        # (mount_sim builds its lab outputs only once a reader has matched: on a loaded
        # machine the recorder's lab force began at 0.85 s of sim time once, which left
        # no whole ACM-off frame before a switch-on at 1 s)
        'duration_s:=4.0',
        'enable_at_s:=2.0',
    )
    # The ideal plant at idle: the ACM takes the firing order down by well over 20 dB.
    assert rep['order_reduction_db'] > 20.0, rep['order_reduction_db']
    # The shipped viewer layouts find every topic and field they plot in the recorded bag.
    with BagSource(tmp_path / 'run') as bag:
        topics = {t: v.msgtype for t, v in bag.topics.items()}
        assert layout_problems(topics, bag.typestore.fielddefs) == []


def test_the_replay_launch_plays_a_vehicle_bag_through_the_graph_and_records_it(
    ros_domain, tmp_path
):
    rep = _launch_and_report(
        tmp_path,
        'vehicle_bag_replay.launch.xml',
        f'bag:={TOP / "bags" / "vehicle_idle_d"}',
        f'out_bag:={tmp_path / "run"}',
        'enable_at_s:=2.0',
    )
    assert rep['order_reduction_db'] > 20.0, rep['order_reduction_db']


def test_the_two_mount_demo_cancels_both_mounts_of_one_engine(ros_domain, tmp_path):
    # acm-demo's two-mount scenario runs two_mounts.launch.xml through acm-launch, then
    # reports each mount from the one bag.
    demo = TOP / 'install' / 'acm_tools' / 'lib' / 'acm_tools' / 'acm-demo'
    out = tmp_path / 'demo'
    r = subprocess.run(
        [
            sys.executable,
            str(demo),
            '--scenario',
            'two_mounts',
            '--duration',
            '3',
            '--on-at',
            '1',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=ros_environment(),
    )
    logs = '\n'.join(
        f'--- {p.name}\n{p.read_text()[-1500:]}' for p in (out / 'logs').glob('*.log')
    )
    assert r.returncode == 0, r.stdout + r.stderr + logs
    assert 'ended the launch' in r.stdout, r.stdout
    front = json.loads((out / 'report_front' / 'report.json').read_text())
    rear = json.loads((out / 'report_rear' / 'report.json').read_text())
    assert front['order_reduction_db'] > 20.0, front['order_reduction_db']
    # The rear mount moves -0.857 times the front one: its force is that much smaller ...
    assert rear['order_off_n'] == pytest.approx(0.857 * front['order_off_n'], rel=0.05)
    # ... and its ACM cancels it as well.
    assert rear['order_reduction_db'] > 20.0, rear['order_reduction_db']
