"""Every acm_msgs type crosses DDS between two real rclpy processes intact."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from helpers.procs import wait_for

HELPER = Path(__file__).resolve().parents[1] / 'helpers' / 'publish_all_msgs.py'

pytestmark = pytest.mark.ros


def _fields(msg):
    out = {}
    for name in msg.get_fields_and_field_types():
        if name == 'header':
            continue
        value = getattr(msg, name)
        is_array = hasattr(value, '__len__') and not isinstance(value, str)
        out[name] = list(value) if is_array else value
    return out


def test_each_message_type_round_trips_between_processes(spawn, rclpy_node):
    sys.path.insert(0, str(HELPER.parent))
    import publish_all_msgs

    expected = publish_all_msgs.build()
    for name, msg in expected.items():
        rclpy_node.subscribe(type(msg), f'/smoke/{name}')
    spawn([sys.executable, str(HELPER)], name='smoke_publisher')
    for name in expected:
        wait_for(
            lambda n=name: rclpy_node.messages(f'/smoke/{n}'), timeout=20.0, what=f'/smoke/{name}'
        )
    for name, sent in expected.items():
        got = rclpy_node.messages(f'/smoke/{name}')[-1]
        assert got.header.frame_id == 'smoke'
        assert got.header.stamp.sec > 0
        assert _fields(got) == _fields(sent), name
