"""Replay's core: the bag cut into the blocks it was recorded in, deterministically."""

from __future__ import annotations

import pytest

from acm_bag.errors import BagError, MissingTopicError
from acm_bag.replay import (
    VEHICLE_TOPICS,
    BagSource,
    BlockAssembler,
    WallPacer,
    iter_blocks,
    parse_remaps,
    progress_line,
    select_topics,
)
from helpers.bags import make_bag

MS = 1_000_000


@pytest.fixture(scope='module')
def full_bag(tmp_path_factory):
    return make_bag(tmp_path_factory.mktemp('replay_core') / 'full', duration_s=1.0, on_at_s=0.5)


def test_assembler_groups_by_windows_and_tolerates_disorder():
    asm = BlockAssembler(lookahead_blocks=2)
    out = []
    # Windows (0, 10], (10, 20], ... arrive with their data; one message comes late.
    for k in range(6):
        asm.add_window(k * 10 * MS, (k + 1) * 10 * MS)
        asm.add((k + 1) * 10 * MS, f'cas{k}')
        if k == 2:
            asm.add(15 * MS, 'late-but-in-lookahead')
        out += asm.ready()
    out += asm.finish()
    assert [b.end_ns for b in out] == [10 * MS * (k + 1) for k in range(6)]
    assert out[1].messages == ('cas1', 'late-but-in-lookahead')
    assert asm.late == 0
    assert all(b.messages[0] == f'cas{b.index}' for b in out)


def test_assembler_counts_a_message_later_than_its_closed_block():
    asm = BlockAssembler(lookahead_blocks=0)
    asm.add_window(0, 10)
    asm.add(10, 'a')
    blocks = asm.ready()
    asm.add(5, 'too late')
    asm.add_window(10, 20)
    blocks += asm.finish()
    assert [b.messages for b in blocks] == [('a',), ('too late',)]
    assert asm.late == 1


def test_assembler_fixed_grid():
    asm = BlockAssembler(block_ns=10, lookahead_blocks=1)
    for stamp in (3, 10, 11, 40):
        asm.add(stamp, stamp)
    blocks = asm.ready() + asm.finish()
    assert [(b.start_ns, b.end_ns, b.messages) for b in blocks] == [
        (0, 10, (3, 10)),
        (10, 20, (11,)),
        (20, 30, ()),
        (30, 40, (40,)),
    ]
    with pytest.raises(BagError, match='must be positive'):
        BlockAssembler(block_ns=0)


def test_default_topics_are_the_vehicle_bag_topics(full_bag):
    with BagSource(full_bag) as src:
        assert select_topics(src.topics) == list(VEHICLE_TOPICS)
        assert select_topics(src.topics, ['/lab/transmitted_force']) == ['/lab/transmitted_force']
        with pytest.raises(MissingTopicError, match='no /nope in the bag'):
            select_topics(src.topics, ['/nope'])
        with pytest.raises(BagError, match='/clock cannot be replayed'):
            select_topics(src.topics, ['/clock'])
    with pytest.raises(MissingTopicError, match='none of the vehicle-bag topics'):
        select_topics({}, None, bag='b')


def test_blocks_of_a_bag_are_its_cas_windows_in_order(full_bag):
    with BagSource(full_bag) as src:
        topics = select_topics(src.topics)
        asm = BlockAssembler()
        blocks = list(iter_blocks(src, topics, assembler=asm))
        again = list(iter_blocks(src, topics))
        grid = list(iter_blocks(src, topics, block_ns=10 * MS))
    assert len(blocks) == 100 and asm.late == 0
    assert [(b.start_ns, b.end_ns) for b in blocks] == [
        (k * 10 * MS, (k + 1) * 10 * MS) for k in range(100)
    ]
    assert all([m.topic for m in b.messages] == list(VEHICLE_TOPICS) for b in blocks)
    key = [[(m.topic, m.data) for m in b.messages] for b in blocks]
    assert key == [[(m.topic, m.data) for m in b.messages] for b in again]
    assert key == [[(m.topic, m.data) for m in b.messages] for b in grid]


def test_start_and_duration_cut_the_blocks(full_bag):
    with BagSource(full_bag) as src:
        blocks = list(iter_blocks(src, ['/engine/cas'], start_s=0.2, duration_s=0.3))
    assert blocks[0].start_ns == 200 * MS
    assert blocks[-1].end_ns == 500 * MS
    assert len(blocks) == 30


def test_remaps_parse_and_refuse_bad_items():
    assert parse_remaps(['/a:=/b', '/c/d:=/e']) == {'/a': '/b', '/c/d': '/e'}
    with pytest.raises(BagError, match="--remap 'a:=b'"):
        parse_remaps(['a:=b'])
    with pytest.raises(BagError, match='FROM:=TO'):
        parse_remaps(['/a=/b'])


def test_wall_pacer_spreads_blocks_by_the_rate():
    pacer = WallPacer(2.0)
    assert pacer.delay_s(10 * MS, 100.0) == 0.0
    assert pacer.delay_s(1010 * MS, 100.0) == pytest.approx(0.5)
    assert pacer.delay_s(1010 * MS, 101.0) == 0.0
    with pytest.raises(BagError, match='--rate 0'):
        WallPacer(0)


def test_progress_line():
    line = progress_line(
        t_ns=5_000_000_000, t0_ns=0, t_end_ns=10_000_000_000, blocks=500, wall_s=2.5
    )
    assert '50.0 %' in line and '500 blocks' in line and '2.00x' in line
    assert '\n' not in line
