"""GraphRunner's nodes end with the tool that started them, however it ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import psutil
import pytest

from helpers.procs import ros_environment, wait_for

pytestmark = pytest.mark.ros

TOOL = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from acm_tools.graph_runner import GraphRunner
    runner = GraphRunner(Path(sys.argv[1]))
    node = runner.start('acm_plant_sim', 'mount_sim')
    print(node.proc.pid, flush=True)
    time.sleep(600)
    """
)


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM])
def test_the_nodes_of_a_killed_tool_do_not_stay_on_the_domain(tmp_path, ros_domain, sig):
    tool = subprocess.Popen(
        [sys.executable, '-c', TOOL, str(tmp_path / 'logs')],
        stdout=subprocess.PIPE,
        text=True,
        env=ros_environment(),
    )
    try:
        node_pid = int(tool.stdout.readline())
        node = psutil.Process(node_pid)
        assert node.is_running()
        os.kill(tool.pid, sig)  # no chance to stop its nodes (SIGTERM: the default action)
        tool.wait(timeout=10)
        wait_for(
            lambda: not node.is_running() or node.status() == psutil.STATUS_ZOMBIE,
            timeout=15.0,
            what='the orphaned mount_sim to end',
        )
    finally:
        tool.kill()
        with_node = [p for p in psutil.process_iter(['pid']) if p.info['pid'] == node_pid]
        for p in with_node:
            p.kill()


def test_a_node_listens_on_the_loopback_interface_only(spawn):
    # env.sh's Fast DDS profile: UDP on 127.0.0.1 only; no socket on the
    # machine's external addresses or on 0.0.0.0 (the multicast group of discovery
    # is joined on loopback).
    from helpers.procs import node_argv

    node = spawn(node_argv('acm_plant_sim', 'mount_sim'), name='mount_sockets')
    wait_for(lambda: 'mount_sim ready' in node.output(), timeout=30.0, what='mount_sim')
    proc = psutil.Process(node.proc.pid)
    wait_for(lambda: proc.net_connections(kind='udp'), timeout=10.0, what='its sockets')
    addresses = {c.laddr.ip for c in proc.net_connections(kind='udp')}
    assert addresses <= {'127.0.0.1', '239.255.0.1'}, addresses
