"""The controller refuses out-of-range and read-only parameter updates with a reason, over DDS."""

from __future__ import annotations

import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros


def _set(probe, name, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    client = probe.node.create_client(SetParameters, '/controller/set_parameters')
    wait_for(lambda: client.service_is_ready(), timeout=30.0, what='the parameter service')
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    fut = client.call_async(req)
    wait_for(fut.done, timeout=10.0, what='the parameter reply')
    return fut.result().results[0]


def _get(probe, name):
    from rcl_interfaces.srv import GetParameters

    client = probe.node.create_client(GetParameters, '/controller/get_parameters')
    wait_for(lambda: client.service_is_ready(), timeout=30.0, what='the parameter service')
    fut = client.call_async(GetParameters.Request(names=[name]))
    wait_for(fut.done, timeout=10.0, what='the parameter reply')
    return fut.result().values[0]


def test_out_of_range_updates_are_refused_with_a_reason_and_good_ones_apply(spawn):
    ctl = spawn(
        node_argv('acm_controller', 'controller', '-p', 'sync_blocks:=false'), name='ctl_params'
    )
    probe = TestNode('probe_params')
    try:
        r = _set(probe, 'stiffness_fraction', 5.0)
        assert not r.successful and 'stiffness_fraction' in r.reason, r.reason
        assert _get(probe, 'stiffness_fraction').double_value == pytest.approx(1.05)
        r = _set(probe, 'mode', 'sideways')
        assert not r.successful and 'mode' in r.reason, r.reason
        r = _set(probe, 'sample_rate_hz', 1000.0)  # below the 5 kHz the amplifier needs
        assert not r.successful and 'sample_rate_hz' in r.reason, r.reason
        # A setting read only at start-up is refused, not accepted and ignored.
        r = _set(probe, 'sync_blocks', True)
        assert not r.successful and 'read-only' in r.reason, r.reason
        assert _get(probe, 'sync_blocks').bool_value is False
        r = _set(probe, 'mode', 'naive')
        assert r.successful, r.reason
        assert _get(probe, 'mode').string_value == 'naive'
        assert ctl.poll() is None, ctl.tail()
    finally:
        probe.close()


def test_the_enable_parameter_follows_the_set_enabled_service(spawn):
    from std_srvs.srv import SetBool

    ctl = spawn(
        node_argv('acm_controller', 'controller', '-p', 'sync_blocks:=false'), name='ctl_enable'
    )
    probe = TestNode('probe_enable')
    try:
        assert _get(probe, 'enable').bool_value is True
        client = probe.node.create_client(SetBool, '/acm/set_enabled')
        wait_for(lambda: client.service_is_ready(), timeout=30.0, what='/acm/set_enabled')
        fut = client.call_async(SetBool.Request(data=False))
        wait_for(fut.done, timeout=10.0, what='the service reply')
        assert fut.result().success
        assert _get(probe, 'enable').bool_value is False
        assert ctl.poll() is None, ctl.tail()
    finally:
        probe.close()
