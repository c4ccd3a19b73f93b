"""Bags for the bag-tool tests: synthetic good ones, and every kind of bad one.

Each ``make_*`` function writes into a folder it is given and returns the path
a tool is pointed at.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

__all__ = [
    'BAD_INPUTS',
    'decode_all_mcap',
    'make_bad',
    'make_bag',
    'mcap_file',
    'strip_cdr_padding',
]


def make_bag(path: Path, **settings) -> Path:
    """A synthetic bag (see :mod:`acm_bag.synth`) with the given settings."""
    from acm_bag.synth import SynthSettings, write_synthetic_bag

    storage = settings.pop('storage', 'mcap')
    write_synthetic_bag(path, SynthSettings(**settings), storage=storage)
    return path


def mcap_file(bag: Path) -> Path:
    return next(bag.glob('*.mcap'))


def _unknown_type_bag(path: Path, topic: str) -> Path:
    """A bag whose ``topic`` has a type no installed package defines (defined in the bag)."""
    from rosbags.typesys import get_types_from_msg

    from acm_bag.recorder import BagRecorder
    from acm_bag.typestore import project_typestore

    store = project_typestore()
    store.register(
        get_types_from_msg('std_msgs/Header header\nfloat64[] data\n', 'foo_msgs/msg/Signal')
    )
    rec = BagRecorder(path, typestore=store)
    rec.open()
    rec.add_topic(topic, 'foo_msgs/msg/Signal')
    t = store.types
    for k in range(20):
        msg = t['foo_msgs/msg/Signal'](
            header=t['std_msgs/msg/Header'](
                stamp=t['builtin_interfaces/msg/Time'](sec=0, nanosec=(k + 1) * 10_000_000),
                frame_id='',
            ),
            data=np.arange(10.0),
        )
        rec.write(topic, k * 10_000_000, bytes(store.serialize_cdr(msg, 'foo_msgs/msg/Signal')))
    rec.close()
    return path


#: Kinds of bad input every tool must refuse with one line and exit code 2.
BAD_INPUTS = (
    'missing',
    'not_a_bag',
    'sqlite3',
    'truncated',
    'corrupt',
    'garbage_mcap',
    'no_topics',
    'unknown_type',
)


def make_bad(kind: str, root: Path, good: Path) -> Path:
    """A bad input of ``kind`` under ``root``; ``good`` is a complete full-graph bag to spoil."""
    root.mkdir(parents=True, exist_ok=True)
    if kind == 'missing':
        return root / 'no_such_bag'
    if kind == 'not_a_bag':
        d = root / 'just_a_folder'
        d.mkdir()
        (d / 'notes.txt').write_text('hello\n')
        return d
    if kind == 'sqlite3':
        return make_bag(root / 'sqlite_bag', duration_s=0.2, vehicle_only=True, storage='sqlite3')
    if kind == 'truncated':
        d = root / 'truncated_bag'
        shutil.copytree(good, d)
        f = mcap_file(d)
        with f.open('r+b') as fh:
            fh.truncate(f.stat().st_size // 2)
        return d
    if kind == 'corrupt':
        d = root / 'corrupt_bag'
        shutil.copytree(good, d)
        f = mcap_file(d)
        with f.open('r+b') as fh:
            fh.seek(int(f.stat().st_size * 0.4))
            fh.write(b'\xff' * 64)
        return d
    if kind == 'garbage_mcap':
        d = root / 'garbage_bag'
        shutil.copytree(good, d)
        mcap_file(d).write_bytes(os.urandom(4096))
        return d
    if kind == 'no_topics':
        # A bag of ROS types that holds none of the topics the tools need.
        from acm_bag.recorder import BagRecorder
        from acm_bag.typestore import project_typestore

        store = project_typestore()
        d = root / 'other_topics_bag'
        rec = BagRecorder(d, typestore=store)
        rec.open()
        rec.add_topic('/chatter', 'std_msgs/msg/String')
        for k in range(5):
            rec.write(
                '/chatter',
                k,
                bytes(
                    store.serialize_cdr(
                        store.types['std_msgs/msg/String'](data=f'hello {k}'),
                        'std_msgs/msg/String',
                    )
                ),
            )
        rec.close()
        return d
    if kind == 'unknown_type':
        return _unknown_type_bag(root / 'unknown_type_bag', '/lab/transmitted_force')
    raise KeyError(kind)


def strip_cdr_padding(data: bytes, reference: bytes) -> bytes:
    """``data`` without the up to 3 zero bytes rmw pads a re-published message with."""
    if (
        len(data) > len(reference)
        and len(data) - len(reference) < 4
        and not any(data[len(reference) :])
    ):
        return data[: len(reference)]
    return data


def decode_all_mcap(path: Path) -> dict[str, list]:
    """Every message of an MCAP file decoded by mcap + mcap_ros2 (no project code), per topic."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(decoded)
    return out
