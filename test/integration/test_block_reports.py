"""Who hears a participant's block reports (BlockDone), checked from the ROS graph.

Each participant reports on its own topic, ``/sim/block_done/<node>``; only the nodes
that take one of its output topics (and the time source) subscribe to it. A wall-clock
node sends its reports but listens to nobody's (nobody waits).
"""

from __future__ import annotations

import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

DONE = '/sim/block_done'


def _nodes(infos) -> set[str]:
    return {i.node_name for i in infos}


def _readers(node, topic: str) -> set[str]:
    return _nodes(node.get_subscriptions_info_by_topic(topic))


def _writers(node, topic: str) -> set[str]:
    return _nodes(node.get_publishers_info_by_topic(topic))


def test_a_wall_clock_controller_publishes_block_done_without_subscribing(spawn):
    wall = spawn(
        node_argv('acm_controller', 'controller', '-p', 'sync_blocks:=false'), name='ctl_wall'
    )
    sim = spawn(node_argv('acm_estimator', 'estimator'), name='est_sim')
    probe = TestNode('probe_wall_done')
    try:
        node = probe.node
        wait_for(
            lambda: {'controller', 'estimator'} <= _nodes(node.get_publishers_info_by_topic(DONE)),
            timeout=30.0,
            what='both BlockDone writers',
        )
        # the sim-time estimator listens (it waits for its upstream); the controller does not
        wait_for(
            lambda: 'estimator' in _nodes(node.get_subscriptions_info_by_topic(DONE)),
            timeout=10.0,
            what="the estimator's BlockDone reader",
        )
        assert 'controller' not in _nodes(node.get_subscriptions_info_by_topic(DONE))
        assert wall.poll() is None, wall.tail()
        assert sim.poll() is None, sim.tail()
    finally:
        probe.close()


def test_a_participant_hears_the_reports_of_its_upstream_publishers_only(spawn):
    est = spawn(node_argv('acm_estimator', 'estimator'), name='est_reports')
    ctl = spawn(node_argv('acm_controller', 'controller'), name='ctl_reports')
    probe = TestNode('probe_reports')
    try:
        node = probe.node
        # the controller takes /acm/harmonic from the estimator: it subscribes to its reports
        wait_for(
            lambda: 'controller' in _readers(node, f'{DONE}/estimator'),
            timeout=30.0,
            what="the controller's reader of the estimator's reports",
        )
        # (the probe may discover the controller's reader before the estimator's writer)
        wait_for(
            lambda: 'estimator' in _writers(node, f'{DONE}/estimator'),
            timeout=10.0,
            what="the estimator's report writer",
        )
        # the estimator takes nothing the controller publishes: it does not hear its reports
        wait_for(
            lambda: 'controller' in _writers(node, f'{DONE}/controller'),
            timeout=10.0,
            what="the controller's report writer",
        )
        assert 'estimator' not in _readers(node, f'{DONE}/controller')
        # both say hello on the shared topic, where every participant listens
        assert {'controller', 'estimator'} <= _readers(node, DONE)
        assert est.poll() is None, est.tail()
        assert ctl.poll() is None, ctl.tail()
    finally:
        probe.close()


def test_a_controller_without_runner_sensing_still_takes_the_coil_sense(spawn):
    # The drives plan with the coils' sensed resistance whether the runner is sensed or not
    # (sensed_coil_planning: resistance); only 'datasheet' leaves the coil sense unread.
    with_r = spawn(
        node_argv('acm_controller', 'controller', '-p', 'runner_sensing:=false'),
        name='ctl_unsensed',
    )
    without = spawn(
        node_argv(
            'acm_controller',
            'controller',
            '-r',
            '__node:=ctl_datasheet',
            '-p',
            'runner_sensing:=false',
            '-p',
            'sensed_coil_planning:=datasheet',
        ),
        name='ctl_datasheet',
    )
    probe = TestNode('probe_coil_sense')
    try:
        node = probe.node
        wait_for(
            lambda: 'controller' in _readers(node, '/acm/coil_sense'),
            timeout=30.0,
            what="the unsensed controller's coil-sense reader",
        )
        wait_for(
            lambda: (
                'ctl_datasheet' in _nodes(node.get_publishers_info_by_topic('/acm/coil_command'))
            ),
            timeout=30.0,
            what="the other controller's command writer",
        )
        assert 'ctl_datasheet' not in _readers(node, '/acm/coil_sense')
        assert with_r.poll() is None, with_r.tail()
        assert without.poll() is None, without.tail()
    finally:
        probe.close()
