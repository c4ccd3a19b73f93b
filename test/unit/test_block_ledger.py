"""The sim-time block protocol's rules (acm_graph.block_ledger), with a fake clock.

Each test scripts what a node hears (reports, hellos, input messages) and when, and checks
what its ledger decides: no DDS, no ROS, no wall clock.
"""

from __future__ import annotations

import pytest

from acm_graph.block_ledger import (
    BEAT_S,
    HELLO_BLOCK_NS,
    MAX_DUE_BLOCKS,
    SILENT_S,
    SOURCE_SILENT_S,
    STALLED_S,
    GateLedger,
    Ledger,
    SourceLedger,
    UpstreamRecord,
)

MS = 1_000_000
BLOCK = 10 * MS
TIMEOUT_S = 2.0


def end(k: int) -> int:
    """End of block ``k`` [ns] (block 1 ends at 10 ms)."""
    return k * BLOCK


class Graph:
    """Who publishes what (the adapter reads the ROS graph for it)."""

    def __init__(self, **topics: list[str]) -> None:
        self.topics = {t.replace('_', '/'): list(p) for t, p in topics.items()}

    def __call__(self, topic: str, refresh: bool) -> list[str]:
        return self.topics.get(topic, [])


def mount_sim(now: float = 0.0, drop_after: int = 3, **kw) -> tuple[Ledger, GateLedger]:
    """A mount_sim-like participant: displacement from the engine (lag 0), coil command
    from the controller (lag 1)."""
    led = Ledger('/mount_sim', outputs=['/force'], inputs={'/disp': 0, '/coil': 1}, now=now)
    gate = GateLedger(
        led, wait=True, block_timeout_s=TIMEOUT_S, drop_after_misses=drop_after, **kw
    )
    return led, gate


GRAPH = Graph(_disp=['/engine'], _coil=['/controller'])


def report(led: Ledger, node: str, k: int, now: float, **counts: int) -> None:
    """``node`` reports block ``k`` with cumulative ``counts`` per topic."""
    topics = [f'/{t}' for t in counts]
    led.hear(node, end(k), topics, list(counts.values()), now)


def hello(led: Ledger, node: str, now: float) -> None:
    led.hear(node, HELLO_BLOCK_NS, [], [], now)


def run_block(led, gate, k, now, *, disp=True, coil=True):
    """The engine and the controller deliver and report block ``k`` (the controller's
    command for block k-1) in the usual way; the gate is submitted block ``k``."""
    if disp:
        led.received('/disp')
        report(led, '/engine', k, now, disp=k)
    if coil and k > 1:
        led.received('/coil')
        report(led, '/controller', k - 1, now, coil=k - 1)
    gate.submit(end(k - 1), end(k), now)


# -- records ---------------------------------------------------------------------------


def test_reports_are_kept_in_block_order_whatever_order_they_come_in():
    rec = UpstreamRecord()
    for k in (3, 1, 2, 5, 4, 2):
        rec.add(end(k), {'/t': k})
    assert [e for e, _ in rec.done] == [end(k) for k in (1, 2, 3, 4, 5)]
    assert rec.counts_at(end(2)) == {'/t': 2}
    assert rec.last_end() == end(5)
    assert not rec.passed(end(3))
    rec2 = UpstreamRecord()
    rec2.add(end(4), {})
    assert rec2.passed(end(3)) and not rec2.passed(end(4)) and not rec2.passed(end(5))


def test_a_report_that_comes_after_a_later_one_counts_for_its_block():
    led, gate = mount_sim()
    engine_only = Graph(_disp=['/engine'])
    led.received('/disp')
    report(led, '/engine', 1, 0.0, disp=1)
    gate.submit(0, end(1), 0.0)
    assert gate.step(0.0, engine_only).kind == 'process'
    report(led, '/engine', 3, 0.01, disp=3)  # block 3's report before block 2's
    report(led, '/engine', 2, 0.011, disp=2)
    gate.submit(end(1), end(2), 0.012)
    assert led.missing(end(2), BLOCK, engine_only) == ['*:/disp (1/2)']  # (block 2's counts)
    led.received('/disp')
    step = gate.step(0.013, engine_only)
    assert (step.kind, step.end_ns, step.missing) == ('process', end(2), ())


def test_a_nodes_own_reports_are_not_recorded():
    led, _ = mount_sim()
    assert not led.hear('/mount_sim', end(1), ['/force'], [1], 0.0)
    assert '/mount_sim' not in led.upstream


# -- completeness ----------------------------------------------------------------------


def test_data_before_the_report_and_the_report_before_the_data_both_complete_a_block():
    led, gate = mount_sim()
    gate.submit(0, end(1), 0.0)
    led.received('/disp')  # data first
    assert gate.step(0.001, GRAPH).kind == 'wait'
    report(led, '/engine', 1, 0.002, disp=1)
    assert gate.step(0.002, GRAPH).kind == 'process'
    gate.submit(end(1), end(2), 0.01)
    report(led, '/engine', 2, 0.011, disp=2)  # report first
    report(led, '/controller', 1, 0.011, coil=1)
    assert gate.step(0.012, GRAPH).kind == 'wait'
    assert led.missing(end(2), BLOCK, GRAPH) == ['*:/disp (1/2)', '*:/coil (0/1)']
    led.received('/disp')
    assert gate.step(0.013, GRAPH).kind == 'wait'
    led.received('/coil')
    assert gate.step(0.014, GRAPH).kind == 'process'


def test_a_lagged_input_before_the_first_block_is_complete_and_outsiders_are_not_waited_for():
    led, gate = mount_sim()
    led.received('/disp')
    report(led, '/engine', 1, 0.0, disp=1)
    gate.submit(0, end(1), 0.0)  # coil of block 0: before the run
    assert gate.step(0.0, GRAPH).kind == 'process'
    nobody = Graph(_disp=['/engine'])  # (the controller is not a participant)
    led.received('/disp')
    report(led, '/engine', 2, 0.01, disp=2)
    gate.submit(end(1), end(2), 0.01)
    assert gate.step(0.01, nobody).kind == 'process'


def test_a_lost_report_is_not_waited_for_once_a_later_one_came():
    led, gate = mount_sim()
    for _ in range(3):
        led.received('/disp')
    report(led, '/engine', 1, 0.0, disp=1)
    report(led, '/engine', 3, 0.02, disp=3)  # block 2's report lost
    gate.submit(0, end(1), 0.0)
    gate.submit(end(1), end(2), 0.01)
    gate.submit(end(2), end(3), 0.02)
    assert led.upstream['/engine'].passed(end(2))
    kinds = []
    for _ in range(3):
        step = gate.step(0.03, Graph(_disp=['/engine']))
        kinds.append((step.kind, step.missing))
    assert kinds == [('process', ())] * 3
    assert gate.deadline_misses == 0


# -- late joiners ------------------------------------------------------------------------


def test_a_late_joiner_absorbs_what_was_published_before_it_subscribed_once():
    led, gate = mount_sim()
    # The engine published 5 displacement blocks before this node subscribed.
    led.received('/disp')
    report(led, '/engine', 6, 0.0, disp=6)
    gate.submit(end(5), end(6), 0.0)
    engine_only = Graph(_disp=['/engine'])
    t = 0.0
    while (step := gate.step(t, engine_only)).kind == 'wait':
        hello(led, '/engine', t)  # (alive: a timeout, not a death)
        t += 0.02
    assert step.kind == 'process' and step.missing == ('*:/disp (1/6)',)
    assert t == pytest.approx(TIMEOUT_S, abs=0.03)
    assert led.have('/disp') == 6
    # From then on the counts are strict again.
    report(led, '/engine', 7, t, disp=7)
    gate.submit(end(6), end(7), t)
    assert gate.step(t + 0.001, engine_only).kind == 'wait'
    led.received('/disp')
    assert gate.step(t + 0.002, engine_only).kind == 'process'


def test_an_upstream_node_not_heard_of_yet_is_waited_for():
    led, gate = mount_sim()
    gate.submit(0, end(1), 0.0)
    assert led.missing(end(1), BLOCK, GRAPH, first_block_end_ns=end(1)) == ['/engine:/disp']
    assert gate.step(0.1, GRAPH).kind == 'wait'


# -- the dead, the stopped, and those that wait for them -----------------------------------


def killed_controller_graph(now=0.0):
    """mount_sim has run 10 blocks with the engine and the controller; block 11's
    command never comes: the controller died at ``now``."""
    led, gate = mount_sim(now)
    t = now
    for k in range(1, 11):
        run_block(led, gate, k, t)
        led.awake(t)
        assert gate.step(t, GRAPH).kind == 'process'
        t += 0.01
    return led, gate, t


def test_a_killed_peer_is_taken_for_dead_after_its_silence_and_not_waited_for_again():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    t0 = t
    while True:
        led.awake(t)
        hello(led, '/engine', t)  # (the engine is alive)
        step = gate.step(t, GRAPH)
        if step.kind != 'wait':
            break
        t += 0.02
    assert step.kind == 'process'
    assert step.missing == ('/controller:/coil',) and step.dead == ('/controller',)
    assert SILENT_S < t - t0 < SILENT_S + 0.1  # its silence, not the 2 s timeout
    assert led.upstream['/controller'].dropped
    run_block(led, gate, 12, t + 0.01, coil=False)
    led.awake(t + 0.01)
    assert gate.step(t + 0.01, GRAPH).kind == 'process'  # at once


def test_a_message_lost_after_its_report_is_absorbed_once_its_publisher_is_silent():
    # The controller reported block 10 (the report reached this node), then its command of
    # block 10 was lost (killed: a sample not yet delivered dies with its writer; or it is
    # idle and the sample left the history while this node was stopped).
    led, gate, t = killed_controller_graph()
    report(led, '/controller', 10, t, coil=10)
    run_block(led, gate, 11, t, coil=False)
    t0 = t
    while True:
        led.awake(t)
        hello(led, '/engine', t)
        step = gate.step(t, GRAPH)
        if step.kind != 'wait':
            break
        t += 0.02
    assert step.kind == 'process' and step.missing == () and step.dead == ()
    assert SILENT_S < t - t0 < SILENT_S + 0.1  # its silence, not the 2 s timeout
    assert gate.deadline_misses == 0 and led.have('/coil') == 10
    assert not led.upstream['/controller'].dropped  # (not taken for dead for it)


def test_a_peer_that_beats_while_it_waits_is_not_taken_for_dead():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    t0 = t
    while t - t0 < TIMEOUT_S - 0.05:
        led.awake(t)
        if round((t - t0) / 0.02) % round(BEAT_S / 0.02) == 0:
            hello(led, '/controller', t)  # it waits for somebody itself
        assert gate.step(t, GRAPH).kind == 'wait'
        t += 0.02
    while (step := gate.step(t, GRAPH)).kind == 'wait':
        t += 0.02
    assert step.dead == () and step.missing == ('/controller:/coil',)  # the timeout
    assert not led.upstream['/controller'].dropped  # one miss of drop_after_misses = 3


def test_a_node_that_times_out_drop_after_misses_times_in_a_row_is_dropped():
    led, gate, t = killed_controller_graph()
    for k in (11, 12, 13):
        run_block(led, gate, k, t, coil=False)
        while (step := gate.step(t, GRAPH)).kind == 'wait':
            hello(led, '/controller', t)
            led.awake(t)
            t += 0.02
        assert step.missing == ('/controller:/coil',) and step.dead == ()
    assert led.upstream['/controller'].dropped and gate.deadline_misses == 3


def test_a_stopped_peer_that_resumes_takes_part_again_with_a_recent_report():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    while gate.step(t, GRAPH).kind == 'wait':
        led.awake(t)
        t += 0.02
    assert led.upstream['/controller'].dropped
    for k in (12, 13, 14):
        run_block(led, gate, k, t, coil=False)
        assert gate.step(t, GRAPH).kind == 'process'  # (not waited for)
        t += 0.01
    # SIGCONT: its report of the block it was at (10) keeps it dropped: it catches up.
    led.received('/coil')
    report(led, '/controller', 10, t, coil=10)
    assert led.upstream['/controller'].dropped
    # It caught up: its report of the block before this node's current one (the lag).
    for k in (11, 12, 13):
        led.received('/coil')
        report(led, '/controller', k, t, coil=k)
    assert not led.upstream['/controller'].dropped
    run_block(led, gate, 15, t, coil=False)
    assert gate.step(t, GRAPH).kind == 'wait'  # waited for again: its block 14
    led.received('/coil')
    report(led, '/controller', 14, t + 0.001, coil=14)
    assert gate.step(t + 0.001, GRAPH).kind == 'process'


def test_the_time_source_drops_only_the_dead_not_a_participant_that_waits_for_it():
    src = Ledger('/engine', outputs=['/disp'], inputs={}, now=0.0)
    source = SourceLedger(
        src,
        participants=['/mount_sim', '/controller', '/probe'],
        block_timeout_s=TIMEOUT_S,
        drop_after_misses=3,
    )
    assert source.missing_hellos() == ['/mount_sim', '/controller', '/probe']
    t = 0.0
    for k in range(1, 6):
        for p in source.participants:
            report(src, p, k, t)
        assert source.verdict(end(k), t, t) == []
        t += 0.01
    # The controller dies; mount_sim and the probe wait for it, and beat.
    since = t
    while (late := source.verdict(end(6), since, t)) is None:
        src.awake(t, catch_up=False)
        if round((t - since) / 0.01) % round(BEAT_S / 0.01) == 0:
            hello(src, '/mount_sim', t)
            hello(src, '/probe', t)
        t += 0.01
    assert SOURCE_SILENT_S < t - since < SOURCE_SILENT_S + 0.05
    assert late == ['/mount_sim', '/controller', '/probe']
    assert src.upstream['/controller'].dropped
    assert not src.upstream['/mount_sim'].dropped and not src.upstream['/probe'].dropped
    # Their gates drop the dead one and answer: the next block waits for them only.
    assert source.pending(end(6)) == ['/mount_sim', '/probe']
    for p in ('/mount_sim', '/probe'):
        report(src, p, 6, t)
    assert source.verdict(end(6), since, t) == []


def test_the_time_source_takes_back_a_resumed_participant_that_lags_and_waits_for_it():
    """A controller stopped for a while, then slower than the graph without it: the time
    source takes it back with its first report after the drop (up to MAX_DUE_BLOCKS behind),
    so the graph waits for it and it catches up; a late report of the block it was dropped
    at does not."""
    src = Ledger('/engine', outputs=['/disp'], inputs={}, now=0.0)
    source = SourceLedger(
        src,
        participants=['/mount_sim', '/controller'],
        block_timeout_s=TIMEOUT_S,
        drop_after_misses=3,
    )
    t = 0.0
    for k in range(1, 6):
        src.at_block(end(k))
        for p in source.participants:
            report(src, p, k, t)
        assert source.verdict(end(k), t, t) == []
        t += 0.01
    # SIGSTOP at block 6: silent, dropped once the silence is long enough.
    src.at_block(end(6))
    since = t
    while (late := source.verdict(end(6), since, t)) is None:
        src.awake(t, catch_up=False)
        hello(src, '/mount_sim', t)
        t += 0.01
    assert late == ['/mount_sim', '/controller']  # (mount_sim waits for it, and beats)
    assert src.upstream['/controller'].dropped and not src.upstream['/mount_sim'].dropped
    report(src, '/mount_sim', 6, t)
    for k in range(7, 40):  # the graph runs on without it
        src.at_block(end(k))
        report(src, '/mount_sim', k, t)
        assert source.verdict(end(k), t, t) == []
        t += 0.005
    # SIGCONT: a late report of the block it was stopped at brings nothing back.
    report(src, '/controller', 6, t)
    assert src.upstream['/controller'].dropped
    # It computes the newest block it has (skip_stale), 2 behind the source: taken back.
    report(src, '/controller', 37, t)
    assert not src.upstream['/controller'].dropped
    src.at_block(end(40))
    report(src, '/mount_sim', 40, t)
    assert source.pending(end(40)) == ['/controller']  # waited for again: the pace is its
    assert source.verdict(end(40), t, t + 0.1) is None
    # Three blocks or more behind is not following yet.
    src2 = Ledger('/engine', outputs=['/disp'], inputs={}, now=0.0)
    s2 = SourceLedger(src2, participants=['/c'], block_timeout_s=TIMEOUT_S, drop_after_misses=1)
    src2.at_block(end(1))
    report(src2, '/c', 1, 0.0)
    src2.at_block(end(2))
    assert s2.verdict(end(2), 0.0, 10.0) == ['/c'] and src2.upstream['/c'].dropped
    for k in range(3, 20):
        src2.at_block(end(k))
    report(src2, '/c', 16, 10.0)
    assert src2.upstream['/c'].dropped
    report(src2, '/c', 17, 10.0)
    assert not src2.upstream['/c'].dropped


def test_the_time_source_waits_the_timeout_for_an_alive_participant_and_never_drops_it():
    src = Ledger('/engine', outputs=['/disp'], inputs={}, now=0.0)
    source = SourceLedger(
        src, participants=['/estimator'], block_timeout_s=TIMEOUT_S, drop_after_misses=1
    )
    t = 0.0
    for k in (1, 2, 3):
        since = t
        while (late := source.verdict(end(k), since, t)) is None:
            src.awake(t, catch_up=False)
            hello(src, '/estimator', t)
            t += 0.05
        assert late == ['/estimator'] and t - since >= TIMEOUT_S
    assert source.deadline_misses == 3 and not src.upstream['/estimator'].dropped


# -- a node that was away ----------------------------------------------------------------


def test_time_a_node_was_away_is_nobodys_silence():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t)  # everything of block 11 arrived ...
    # ... but this node was stopped (SIGSTOP) for 3 s before it could look.
    t_stop = t
    t += 3.0
    led.awake(t)
    assert led.silent_for('/controller', t) == pytest.approx(0.0, abs=STALLED_S)
    assert led.dead_among(['/controller', '/engine'], t_stop, SILENT_S, t) == set()
    assert gate.step(t, GRAPH).kind == 'process'


def test_a_node_whose_own_loop_is_late_takes_nobody_for_dead():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    late = t + SILENT_S + STALLED_S  # (its poll timer did not run meanwhile)
    assert led.dead_among(['/controller'], t, SILENT_S, late) == set()
    assert gate.step(late, GRAPH).kind == 'wait'


def test_after_a_stop_a_node_not_heard_of_since_gets_as_long_again_to_be_heard():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    t += 1.5  # stopped 1.5 s; the controller's messages of meanwhile are still queued
    led.awake(t)
    for _ in range(int(1.0 / 0.02)):
        t += 0.02
        led.awake(t)
        assert gate.step(t, GRAPH).kind == 'wait'  # (not taken for dead within 1.5 s)
    led.received('/coil')
    report(led, '/controller', 10, t, coil=10)
    assert gate.step(t, GRAPH).kind == 'process'


def test_a_short_stall_after_a_stop_keeps_the_second_chance_of_the_stop():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    t += 1.5  # stopped 1.5 s right after the controller was heard
    led.awake(t)
    for _ in range(10):
        t += 0.02
        led.awake(t)
    t += 0.3  # then starved once for 0.3 s
    led.awake(t)
    for _ in range(30):  # still within the 1.5 s it has to be heard
        t += 0.02
        led.awake(t)
        assert gate.step(t, GRAPH).kind == 'wait'


def test_short_stalls_after_a_stop_do_not_prolong_its_catching_up():
    led, gate, t = killed_controller_graph()
    run_block(led, gate, 11, t, coil=False)
    stop = SILENT_S + 0.1
    t += stop  # stopped (a little longer than SILENT_S) right after the controller was last heard
    led.awake(t)
    t0, turns = t, 0
    while (step := gate.step(t, GRAPH)).kind == 'wait':
        turns += 1
        t += 0.3 if turns % 5 == 0 else 0.02  # starved again and again
        led.awake(t)
        assert t - t0 < 20.0
    assert step.dead == ('/controller',)
    # Its silence in this node's awake time (0.08 s of every 0.38 s) once the stop's
    # catching up is over, not the 2 s timeout, nor for as long as the stalls go on.
    assert stop < t - t0 < stop + SILENT_S / 0.08 * 0.38


def test_a_peer_already_silent_when_this_node_stopped_gets_no_second_chance():
    led, gate, t = killed_controller_graph()  # (the controller was last heard at t - 0.01)
    for _ in range(22):  # 0.44 s: nothing due
        t += 0.02
        led.awake(t)
    run_block(led, gate, 11, t, coil=False)
    for _ in range(8):  # the block waits 0.16 s; the controller silent 0.6 s by then
        t += 0.02
        led.awake(t)
        assert gate.step(t, GRAPH).kind == 'wait'
    t += 1.0  # this node stopped for 1 s
    led.awake(t)
    t0 = t
    while (step := gate.step(t, GRAPH)).kind == 'wait':
        t += 0.02
        led.awake(t)
    assert step.dead == ('/controller',)
    # The rest of its own wait (0.5 s less the 0.16 s), not 1 s more of catching up: the
    # controller was silent before the stop, it has nothing queued.
    assert t - t0 < SILENT_S - 0.16 + 0.05


def test_a_resumed_node_behind_the_graph_does_not_wait_for_what_left_the_history():
    led, gate = mount_sim()
    engine_only = Graph(_disp=['/engine'])
    for k in (1, 2, 3):
        led.received('/disp')
        report(led, '/engine', k, 0.01 * k, disp=k)
        gate.submit(end(k - 1), end(k), 0.01 * k)
        led.awake(0.01 * k)
        assert gate.step(0.01 * k, engine_only).kind == 'process'
    # Stopped for 4 s: the engine went on to block 300 and the DDS history (depth 10)
    # kept its last 10 displacement blocks; this node's /clock queue kept 3 ticks.
    for k in range(4, 301):
        report(led, '/engine', k, 0.03 + 0.01 * k, disp=k)
    for _ in range(10):
        led.received('/disp')
    t = 4.05
    led.awake(t)
    gate.submit(end(3), end(4), t)
    step = gate.step(t + GateLedger.QUICK_S + 0.01, engine_only)
    assert step.kind == 'process' and step.missing == ()  # no timeout, no miss
    assert gate.deadline_misses == 0


def test_a_real_time_node_left_behind_skips_the_stale_blocks_and_computes_the_newest():
    led = Ledger('/controller', outputs=['/coil'], inputs={'/cas': 0}, now=0.0)
    gate = GateLedger(
        led, wait=True, block_timeout_s=TIMEOUT_S, drop_after_misses=3, skip_stale=True
    )
    cas = Graph(_cas=['/engine'])
    for k in range(1, 8):
        led.received('/cas')
        report(led, '/engine', k, 0.0, cas=k)
        gate.submit(end(k - 1), end(k), 0.0)
    kinds = [gate.step(0.0, cas).kind for _ in range(7)]
    assert kinds == ['skip'] * (7 - MAX_DUE_BLOCKS) + ['process'] * MAX_DUE_BLOCKS
    assert gate.skipped == 7 - MAX_DUE_BLOCKS
    # A block longer than two: ticks were lost while it was stopped.
    led.received('/cas')
    report(led, '/engine', 50, 0.1, cas=8)
    gate.submit(end(7), end(50), 0.1)
    assert gate.resync and gate.step(0.1, cas).kind == 'process'


def test_in_wall_time_every_block_is_processed_at_once():
    led = Ledger('/controller', outputs=['/coil'], inputs={'/cas': 0}, now=0.0)
    gate = GateLedger(led, wait=False, block_timeout_s=TIMEOUT_S, drop_after_misses=3)
    gate.submit(0, end(1), 0.0)
    assert gate.step(0.0, Graph(_cas=['/engine'])).kind == 'process'
    assert gate.step(0.0, Graph()).kind == 'idle'


# -- what goes out ------------------------------------------------------------------------


def test_reports_carry_cumulative_counts_and_a_waiting_node_beats_every_beat_period():
    led = Ledger('/estimator', outputs=['/harmonic', '/gain'], inputs={}, now=0.0)
    led.published('/harmonic')
    led.published('/gain', 2)
    assert led.report(0.0) == (1, [1, 2])
    led.published('/harmonic')
    assert led.report(0.01) == (2, [2, 2])
    assert not led.beat_due(0.01 + BEAT_S / 2)
    assert led.beat_due(0.01 + BEAT_S)
    assert not led.beat_due(0.01 + 1.5 * BEAT_S)
