"""The typestore knows acm_msgs from the installed .msg files, as rosidl built them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore

from acm_bag.errors import UnknownTypeError
from acm_bag.typestore import (
    DEFINITION_DELIMITER,
    bag_typestore,
    ensure_type,
    has_header,
    header_stamp_ns,
    message_class,
    message_definition,
    package_msg_dir,
    project_typestore,
    register_definition,
)

ACM_TYPES = (
    'BlockDone',
    'CoilCommand',
    'CoilSense',
    'EngineState',
    'HarmonicEstimate',
    'PulseTrain',
    'SampledSignal',
)


def test_every_acm_message_is_registered():
    store = project_typestore()
    for name in ACM_TYPES:
        assert f'acm_msgs/msg/{name}' in store.fielddefs
        assert has_header(store, f'acm_msgs/msg/{name}')
    assert not has_header(store, 'rosgraph_msgs/msg/Clock')


@pytest.mark.parametrize('name', ACM_TYPES)
def test_type_hashes_equal_the_ones_rosidl_generated(name):
    """The RIHS01 hash in the bag matches the one rclpy announces (a stale build fails here)."""
    store = project_typestore()
    info = json.loads((package_msg_dir('acm_msgs') / f'{name}.json').read_text())
    want = next(
        h['hash_string'] for h in info['type_hashes'] if h['type_name'] == f'acm_msgs/msg/{name}'
    )
    assert store.hash_rihs01(f'acm_msgs/msg/{name}') == want


def test_a_stored_definition_decodes_without_the_project():
    from rclpy.serialization import serialize_message

    from acm_msgs.msg import PulseTrain

    text, _ = project_typestore().generate_msgdef('acm_msgs/msg/PulseTrain', ros_version=2)
    plain = get_typestore(Stores.ROS2_JAZZY)
    register_definition(plain, 'acm_msgs/msg/PulseTrain', text)
    msg = PulseTrain(sensor=1, window_start_ns=5, window_end_ns=10, edge_time_ns=[6, 7, 8])
    msg.header.stamp.sec = 3
    got = plain.deserialize_cdr(serialize_message(msg), 'acm_msgs/msg/PulseTrain')
    assert list(got.edge_time_ns) == [6, 7, 8]
    assert got.header.stamp.sec == 3


def test_bag_typestore_prefers_the_bags_own_definition():
    old = 'std_msgs/Header header\nint32 value\n'
    store = bag_typestore({'acm_msgs/msg/EngineState': ('ros2msg', old)})
    fields = [f[0] for f in store.fielddefs['acm_msgs/msg/EngineState'][1]]
    assert fields == ['header', 'value']


def test_header_stamp_is_read_from_the_cdr_bytes():
    from rclpy.serialization import serialize_message

    from acm_msgs.msg import SampledSignal

    msg = SampledSignal(data=[1.0, 2.0])
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345
    assert header_stamp_ns(serialize_message(msg)) == 12_000_000_345
    with pytest.raises(ValueError, match='cannot hold'):
        header_stamp_ns(b'\x00\x01\x00\x00')


def test_unknown_types_raise_one_line():
    store = project_typestore()
    with pytest.raises(UnknownTypeError, match=r"'nope_msgs/msg/Thing'.*not installed"):
        ensure_type(store, 'nope_msgs/msg/Thing')
    with pytest.raises(UnknownTypeError, match=r'nope_msgs\.msg\.Thing'):
        message_class('nope_msgs/msg/Thing')
    with pytest.raises(UnknownTypeError, match='not a message type name'):
        message_class('PulseTrain')
    assert message_class('acm_msgs/msg/PulseTrain').__name__ == 'PulseTrain'


def test_installed_msg_files_are_found_through_the_ament_index():
    folder = package_msg_dir('acm_msgs')
    assert isinstance(folder, Path)
    assert {p.stem for p in folder.glob('*.msg')} >= set(ACM_TYPES)


def test_the_schema_text_keeps_the_msg_comments_and_units():
    store = project_typestore()
    text = message_definition(store, 'acm_msgs/msg/HarmonicEstimate')
    own = (package_msg_dir('acm_msgs') / 'HarmonicEstimate.msg').read_text(encoding='utf-8')
    assert text.startswith(own)  # the installed file as it is, comments included
    assert '# Phase convention' in text and '[rad]' in text
    # Nested types follow in rosbag2's layout: delimiter, then MSG: pkg/Type.
    assert f'\n{DEFINITION_DELIMITER}\nMSG: std_msgs/Header\n' in text
    assert text.count('MSG: builtin_interfaces/Time') == 1


def test_the_schema_text_decodes_to_the_same_types_and_hash():
    store = project_typestore()
    for name in ACM_TYPES:
        msgtype = f'acm_msgs/msg/{name}'
        plain = get_typestore(Stores.ROS2_JAZZY)
        register_definition(plain, msgtype, message_definition(store, msgtype))
        assert plain.fielddefs[msgtype] == store.fielddefs[msgtype]
        assert plain.hash_rihs01(msgtype) == store.hash_rihs01(msgtype)


def test_an_unknown_type_has_no_schema_text():
    with pytest.raises(UnknownTypeError, match='acm_msgs/msg/Nope'):
        message_definition(project_typestore(), 'acm_msgs/msg/Nope')


def test_a_message_rosbags_cannot_read_is_read_through_the_installed_type(tmp_path):
    # rosbags rejects a PulseTrain without edges as Fast-CDR 2 writes it (the padding after
    # an empty sequence); a bag reader must still get a CAS dropout window.
    from rclpy.serialization import serialize_message

    from acm_bag.recorder import BagRecorder
    from acm_bag.replay import BagSource
    from acm_msgs.msg import PulseTrain

    raw = serialize_message(PulseTrain(window_start_ns=0, window_end_ns=10_000_000))
    with pytest.raises(Exception, match='size mismatch'):
        project_typestore().deserialize_cdr(raw, 'acm_msgs/msg/PulseTrain')
    rec = BagRecorder(tmp_path / 'bag', typestore=project_typestore())
    rec.open()
    rec.add_topic('/engine/cas', 'acm_msgs/msg/PulseTrain')
    rec.write('/engine/cas', 1, raw)
    rec.close()
    with BagSource(tmp_path / 'bag') as src:
        (m,) = list(src.messages())
        got = src.decode(m)
    assert got.window_end_ns == 10_000_000 and len(got.edge_time_ns) == 0
