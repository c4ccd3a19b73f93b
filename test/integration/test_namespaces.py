"""One ACM under a namespace: ``-r __ns:=/front`` moves all its topics and its service.

The engine's topics (/engine/cas, /engine/cam, /vehicle/engine_state), /clock and the block
protocol stay absolute (one engine, one clock); mount_sim, the estimator and the controller
under /front publish and take /front/acm/..., /front/lab/... and /front/engine/crank_state,
and serve /front/acm/set_enabled. engine_sim's mount displacement is remapped to the front
mount. The run is recorded by a recorder in the root namespace and read back for /front.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

FRONT = ('-r', '__ns:=/front')
ACM_TOPICS = (
    '/front/acm/harmonic',
    '/front/acm/coil_command',
    '/front/acm/coil_sense',
    '/front/lab/transmitted_force',
    '/front/lab/engine_displacement',
    '/front/engine/crank_state',
)


def test_an_acm_under_a_namespace_runs_with_all_its_topics_and_its_service_there(
    spawn, tmp_path: Path
):
    from acm_bag.replay import BagSource
    from acm_tools.report import ReportSettings, analyse_bag

    bag = tmp_path / 'front'
    rec = spawn([*node_argv('acm_bag', 'record'), str(bag), '--all', '--sync'], name='record')
    spawn(node_argv('acm_plant_sim', 'mount_sim', *FRONT), name='mount_front')
    spawn(node_argv('acm_estimator', 'estimator', *FRONT), name='est_front')
    spawn(
        node_argv('acm_controller', 'controller', *FRONT, '-p', 'enable_at_s:=1.0'),
        name='ctl_front',
    )
    probe = TestNode('probe_ns')
    wait_for(
        lambda: (
            ('/front/acm/set_enabled', ['std_srvs/srv/SetBool'])
            in probe.node.get_service_names_and_types()
        ),
        timeout=60.0,
        what='the controller serving /front/acm/set_enabled',
    )
    services = {n for n, _ in probe.node.get_service_names_and_types()}
    assert '/acm/set_enabled' not in services
    probe.close()
    engine = spawn(
        node_argv(
            'acm_plant_sim',
            'engine_sim',
            '-r',
            '/lab/engine_displacement:=/front/lab/engine_displacement',
            '-p',
            'duration_s:=3.0',
            '-p',
            "participants:=['record','front/mount_sim','front/estimator','front/controller']",
        ),
        name='engine',
    )
    wait_for(lambda: engine.poll() is not None, timeout=300.0, what='engine_sim to finish')
    assert engine.wait(5) == 0, engine.tail()
    assert rec.stop() == 0, rec.tail()  # (the bag is closed)
    with BagSource(bag) as src:
        topics = set(src.topics)
    for t in ACM_TOPICS:
        assert t in topics, f'{t} not recorded: {sorted(topics)}'
    root = {t for t in topics if t.startswith(('/acm/', '/lab/')) or t == '/engine/crank_state'}
    assert root == set(), f'ACM topics left in the root namespace: {sorted(root)}'
    assert {'/engine/cas', '/engine/cam', '/vehicle/engine_state'} <= topics
    rep = analyse_bag(bag, ReportSettings(namespace='/front'))
    # The ideal plant at idle under /front cancels as in the root namespace.
    assert rep.order_reduction_db is not None and rep.order_reduction_db > 20.0, rep
