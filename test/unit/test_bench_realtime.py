"""acm-bench realtime: which commands of a wall-clock run came too late, and bad inputs."""

from __future__ import annotations

import pytest

from acm_tools.bench import main
from acm_tools.bench.realtime import late_commands

MS = 1_000_000
BLOCK = 10 * MS
WALL0 = 1_700_000_000 * 10**9  # wall clock of bag time 0 [ns]


def _run(delays_ms, *, window_blocks=3, lost=()):
    """CAS blocks on time, each command ``delay`` after its block, windows of 3 blocks."""
    cas = {k * BLOCK: WALL0 + k * BLOCK for k in range(1, len(delays_ms) + 1)}
    cmds = [
        (end, end, end + window_blocks * BLOCK, WALL0 + end + round(d * MS))
        for (end, _), d in zip(sorted(cas.items()), delays_ms, strict=True)
        if end // BLOCK not in lost
    ]
    return cas, cmds


def test_commands_within_their_windows_are_on_time():
    cas, cmds = _run([3.0, 6.0, 9.9, 2.0])
    assert late_commands(cas, cmds) == {
        'late': 0,
        'over_one_block': 0,
        'missing': 0,
        'block_ms': 10.0,
    }


def test_a_command_after_the_block_that_needed_it_is_late():
    # Windows of one block: the command of block 3 comes 12 ms after its block, 2 ms after
    # the block running past the window of block 2 had arrived.
    cas, cmds = _run([3.0, 3.0, 12.0, 3.0], window_blocks=1)
    r = late_commands(cas, cmds)
    assert r['late'] == 1 and r['over_one_block'] == 1
    # With windows of three blocks the same delay is covered by the window before.
    r = late_commands(*_run([3.0, 3.0, 12.0, 3.0]))
    assert r['late'] == 0 and r['over_one_block'] == 1


def test_blocks_without_a_command_are_counted():
    cas, cmds = _run([3.0] * 6, lost={3, 4})
    assert late_commands(cas, cmds)['missing'] == 2


def test_a_source_that_falls_behind_the_wall_clock_makes_nothing_late():
    # Each block 0.5 ms later than the one before (the replay drifting): what is late is
    # judged against the arrival of the block that needs the command, not a fixed clock.
    cas, cmds = _run([3.0] * 200, window_blocks=1)
    cas = {end: t + (end // BLOCK) * MS // 2 for end, t in cas.items()}
    cmds = [(s, a, b, t + (s // BLOCK) * MS // 2) for s, a, b, t in cmds]
    assert late_commands(cas, cmds)['late'] == 0


def test_nothing_to_compare_is_an_error():
    with pytest.raises(ValueError, match='no CAS blocks or no commands'):
        late_commands({}, [])


def test_a_missing_bag_or_a_bad_duration_gives_one_line_and_exit_2(tmp_path, capsys):
    assert main(['realtime', str(tmp_path / 'nope'), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'acm-bench: {tmp_path / "nope"}: no such bag']
    assert main(['realtime', '--duration', '0', '--out', str(tmp_path / 'out')]) == 2
    assert 'expected a sim time > 0 s' in capsys.readouterr().err
    assert main(['realtime', '--fifo', '-1', '--out', str(tmp_path / 'out')]) == 2
    assert 'expected a SCHED_FIFO priority' in capsys.readouterr().err
    assert main(['realtime', '--fifo', '500', '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'SCHED_FIFO priority 510 outside 1..99' in err[0]


def test_after_an_empty_window_nothing_is_late():
    cas, cmds = _run([3.0, 3.0, 12.0, 3.0], window_blocks=1)
    stamp, start, _, t = cmds[1]
    cmds[1] = (stamp, start, start, t)  # the ACM disabled: zero current until the next
    assert late_commands(cas, cmds)['late'] == 0
