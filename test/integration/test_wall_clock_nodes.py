"""A wall-clock node sends its BlockDone but does not listen to the others' (nobody waits)."""

from __future__ import annotations

import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

DONE = '/sim/block_done'


def _nodes(infos) -> set[str]:
    return {i.node_name for i in infos}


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
