"""The committed bags, read by their log times as `ros2 bag play` and Foxglove read them."""

from __future__ import annotations

from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from acm_bag.typestore import header_stamp_ns

BAGS = sorted(
    p
    for p in (Path(__file__).resolve().parents[2] / 'bags').iterdir()
    if (p / 'metadata.yaml').exists()
)
STAMPED = ('/engine/cas', '/lab/engine_displacement', '/lab/transmitted_force')


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_log_times_span_the_recorded_sim_time(bag):
    assert 'ros_distro: jazzy' in (bag / 'metadata.yaml').read_text()
    with Reader(bag) as r:
        conns = [c for c in r.connections if c.topic in STAMPED]
        assert conns, f'{bag.name}: none of {STAMPED}'
        for c in conns:
            log, stamp = [], []
            for _, t, raw in r.messages(connections=[c]):
                log.append(t)
                stamp.append(header_stamp_ns(raw))
            # One block (10 ms) apart at most: log time is the graph's clock.
            assert abs((log[-1] - log[0]) - (stamp[-1] - stamp[0])) <= 10_000_000, c.topic
            assert all(abs(a - b) <= 10_000_000 for a, b in zip(log, stamp, strict=True))
            assert all(q.reliability is not None for q in c.ext.offered_qos_profiles), c.topic
            assert c.ext.offered_qos_profiles, f'{bag.name} {c.topic}: no offered QoS'


@pytest.mark.parametrize('bag', BAGS, ids=lambda p: p.name)
def test_the_schemas_are_the_installed_msg_files_with_their_comments(bag):
    # As ros2 bag record stores them: a reader that knows nothing of this project sees
    # each field's unit in the schema text.
    from mcap.reader import make_reader

    from acm_bag.typestore import package_msg_dir

    (mcap,) = bag.glob('*.mcap')
    with mcap.open('rb') as f:
        schemas = make_reader(f).get_summary().schemas.values()
    ours = [s for s in schemas if s.name.startswith('acm_msgs/')]
    assert ours
    for s in ours:
        own = (package_msg_dir('acm_msgs') / f'{s.name.rsplit("/", 1)[-1]}.msg').read_text()
        assert s.data.decode().startswith(own), s.name
