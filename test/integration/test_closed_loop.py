"""The whole graph closed loop: engine_sim, mount_sim, estimator, controller as processes."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

BLOCK_S = 0.01


def _start_graph(
    spawn,
    *,
    tag,
    duration_s,
    controller_args=(),
    engine_args=(),
    topics=None,
    controller='controller',
):
    from diagnostic_msgs.msg import DiagnosticArray

    from acm_graph import qos
    from acm_msgs.msg import CoilSense, HarmonicEstimate, SampledSignal

    probe = TestNode(f'probe_{tag}')
    # The estimates are observed through the protocol too: a plain reader that matched the
    # estimator late missed every estimate of a 0.9 s run (20 ms blocks at 4x real time).
    topics = topics or {
        '/lab/transmitted_force': SampledSignal,
        '/acm/coil_sense': CoilSense,
        '/acm/harmonic': HarmonicEstimate,
    }
    name = probe.observe(topics)
    if '/acm/harmonic' not in topics:
        probe.subscribe(HarmonicEstimate, '/acm/harmonic', qos.DATA)
    probe.subscribe(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
    procs = {
        'mount_sim': spawn(node_argv('acm_plant_sim', 'mount_sim'), name=f'mount_{tag}'),
        'estimator': spawn(node_argv('acm_estimator', 'estimator'), name=f'est_{tag}'),
        controller: spawn(
            node_argv('acm_controller', controller, *controller_args), name=f'ctl_{tag}'
        ),
    }
    plist = ','.join(f"'{p}'" for p in (*procs, name))
    procs['engine_sim'] = spawn(
        node_argv(
            'acm_plant_sim',
            'engine_sim',
            '-p',
            f'duration_s:={duration_s}',
            '-p',
            f'participants:=[{plist}]',
            '-p',
            'settle_s:=1.0',
            *engine_args,
        ),
        name=f'engine_{tag}',
    )
    return probe, procs


def _series(msgs, field):
    msgs = sorted(msgs, key=lambda m: m.start_time_ns)
    y = np.concatenate([np.asarray(getattr(m, field)) for m in msgs])
    t = (
        np.concatenate(
            [
                m.start_time_ns + np.arange(len(getattr(m, field))) * 1e9 / m.sample_rate_hz
                for m in msgs
            ]
        )
        * 1e-9
    )
    return t, y


def _line_amplitude(t, y, f_hz):
    basis = np.column_stack(
        [np.cos(2 * np.pi * f_hz * t), np.sin(2 * np.pi * f_hz * t), np.ones_like(t), t - t.mean()]
    )
    c, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return math.hypot(c[0], c[1])


def _last_diag(probe, node):
    vals = {}
    for arr in probe.messages('/diagnostics'):
        for s in arr.status:
            if s.name.endswith('/' + node):
                vals = {kv.key: kv.value for kv in s.values}
    return vals


def _idle_run(spawn, *, tag, blocks, engine_args=()):
    """3.5 s of idle with the controller on from 1.5 s, to the end; the probe's force.

    Returns the probe, the processes, the load cell's force [N], its masks off and on,
    the estimated firing frequency [Hz] and the firing-order amplitudes off (0.7-1.45 s)
    and on (from 2.5 s) [N].
    """
    probe, procs = _start_graph(
        spawn,
        tag=tag,
        duration_s=3.5,
        controller_args=('-p', 'enable_at_s:=1.5'),
        engine_args=engine_args,
    )
    wait_for(
        lambda: procs['engine_sim'].poll() is not None, timeout=300.0, what='engine_sim to finish'
    )
    assert procs['engine_sim'].wait(5) == 0
    wait_for(
        lambda: len(probe.messages('/lab/transmitted_force')) >= blocks,
        timeout=30.0,
        what='all blocks',
    )
    probe.close()
    t, f = _series(probe.messages('/lab/transmitted_force'), 'data')
    est = [m for m in probe.messages('/acm/harmonic') if m.valid]
    f_fire = float(np.median([m.frequency_hz[0] for m in est]))
    off = (t > 0.7) & (t < 1.45)
    on = t > 2.5
    a_off = _line_amplitude(t[off], f[off], f_fire)
    a_on = _line_amplitude(t[on], f[on], f_fire)
    return probe, procs, f, (off, on), f_fire, a_off, a_on


def test_idle_closed_loop_cancels_the_firing_order(spawn):
    probe, procs, f, (off, on), f_fire, a_off, a_on = _idle_run(spawn, tag='idle', blocks=350)
    db = 20 * math.log10(a_off / a_on)
    rms_db = 20 * math.log10(np.std(f[off]) / np.std(f[on]))
    print(
        f'\nidle closed loop: firing order {a_off:.1f} N -> {a_on:.2f} N ({db:.1f} dB), '
        f'RMS {rms_db:.1f} dB'
    )
    assert 24.5 < f_fire < 25.5
    assert a_off > 20.0  # the engine really shakes the mount at idle
    # The goal is 30 dB. The flux drive has no force cap at idle (35-38 dB over 60 s in the
    # benchmarks); the current drive's pull-in limit had capped it near 20 dB.
    assert db > 28.0
    assert rms_db > 6.0
    assert '0 deadline misses' in procs['engine_sim'].output()
    # The controller sensed the runner from the amplifier's coil_sense over DDS.
    diag = _last_diag(probe, 'controller')
    assert int(diag['sense_blocks_used']) > 100, diag
    assert 0.0 < float(diag['runner_deviation_margin_um']) < 500.0, diag
    assert int(diag['pole_contact_alarms']) == 0, diag  # idle never puts the runner on a pole


def test_twenty_ms_blocks_close_the_loop_with_longer_command_windows(spawn):
    # block_s 0.02 halves the messages per simulated second (about 1.7x the speed of the
    # graph); the controller lengthens its 30 ms windows to 2.5 blocks.
    _, procs, _, _, _, a_off, a_on = _idle_run(
        spawn, tag='blk20', blocks=175, engine_args=('-p', 'block_s:=0.02')
    )
    db = 20 * math.log10(a_off / a_on)
    print(f'\n20 ms blocks: firing order {db:.1f} dB')
    assert 'blocks of 20 ms' in procs['engine_sim'].output()
    assert 'command windows of 0.05 s instead' in procs['controller'].output()
    assert '0 deadline misses' in procs['engine_sim'].output()
    assert db > 28.0


def test_estimator_and_controller_never_subscribe_to_lab_topics(spawn):
    probe, procs = _start_graph(spawn, tag='rule', duration_s=0.3)
    node = probe.node

    def subs(name):
        try:
            return {t for t, _ in node.get_subscriber_names_and_types_by_node(name, '/')}
        except Exception:
            return set()

    def discovered():
        est, ctl = subs('estimator'), subs('controller')
        # every subscription of both nodes is discovered once their inputs are
        done = {'/engine/cas', '/engine/cam', '/vehicle/engine_state'} <= est and {
            '/acm/harmonic',
            '/acm/coil_sense',
            '/clock',
            '/acm/enable',
        } <= ctl
        return (est, ctl) if done else None

    try:
        est_topics, ctl_topics = wait_for(discovered, timeout=30.0, what='the graph')
        wait_for(lambda: procs['engine_sim'].poll() is not None, timeout=120.0, what='the end')
        est_topics |= subs('estimator')
        ctl_topics |= subs('controller')
    finally:
        probe.close()
    assert not [t for t in est_topics | ctl_topics if t.startswith('/lab/')]


def _assert_only_taken_for_dead(probe, procs, dead):
    """No gate took a node for dead but ``dead``: one that waited for it in turn says it is
    alive while it waits (the probe, which waits for mount_sim, included)."""
    taken = [
        (name, set(m.group(1).split(', ')))
        for name, proc in procs.items()
        for m in re.finditer(r', (/\S+(?:, /\S+)*) silent for', proc.output())
    ]
    assert all(nodes == {dead} for _, nodes in taken), taken
    gate = probe.observer.gate
    probe_missed = gate.last_missing if gate.deadline_misses else []
    assert all(m.startswith(dead + ':') for m in probe_missed), probe_missed


def test_killed_estimator_brings_coil_currents_to_zero_within_50_ms(spawn):
    from acm_msgs.msg import CoilSense, HarmonicEstimate

    probe, procs = _start_graph(
        spawn,
        tag='kill',
        duration_s=2.5,
        controller_args=('-p', 'enable_at_s:=0.5'),
        # (observed: the time source then never runs ahead of the estimates it has)
        topics={'/acm/coil_sense': CoilSense, '/acm/harmonic': HarmonicEstimate},
    )
    procs['estimator'].expected_exit = True

    def sim_time():
        h = probe.messages('/acm/harmonic')
        return h[-1].header.stamp.sec + h[-1].header.stamp.nanosec * 1e-9 if h else 0.0

    wait_for(lambda: sim_time() > 1.2, timeout=120.0, what='1.2 s of sim time')
    procs['estimator'].kill()
    wait_for(
        lambda: procs['engine_sim'].poll() is not None,
        timeout=300.0,
        what='engine_sim to finish without the estimator',
    )
    probe.close()
    # Its silence tells the graph the estimator is gone: the time source drops it at the
    # first block it misses (no timeout per block until drop_after_misses), and the
    # controller, which waits for its estimates, likewise.
    misses = re.search(r'(\d+) deadline misses', procs['engine_sim'].output())
    assert misses and int(misses.group(1)) == 1, procs['engine_sim'].tail()
    _assert_only_taken_for_dead(probe, procs, '/estimator')
    last_valid = max(
        m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        for m in probe.messages('/acm/harmonic')
        if m.valid
    )
    t, i1 = _series(probe.messages('/acm/coil_sense'), 'current_1_a')
    _, i2 = _series(probe.messages('/acm/coil_sense'), 'current_2_a')
    print(f'\nlast valid estimate {last_valid:.3f} s, coil sense up to {t.max():.3f} s')
    before = (t > last_valid - 0.2) & (t < last_valid)
    assert np.abs(i1[before]).max() > 0.5  # the ACM was working
    # The controller turns the output off 50 ms after the last valid estimate it had: its
    # log names the block. The estimator's last message may reach the controller and not
    # this probe (the kill lands at any moment): one block of the probe's ignorance.
    off = re.search(r'(\d+\.\d+) s: output off, no valid estimate', procs['controller'].output())
    assert off, procs['controller'].tail()
    off_s = float(off.group(1))
    assert off_s <= last_valid + 0.050 + BLOCK_S + 1e-9, (off_s, last_valid)
    # From there the amplifier drives the currents to zero (a time constant of about
    # 0.1 ms): below 1 mA within 2 ms.
    after = t > off_s + 0.002
    assert after.any()
    assert np.abs(i1[after]).max() < 1e-3 and np.abs(i2[after]).max() < 1e-3


def test_closed_loop_repeats_bit_identically(spawn):
    """Twice the same run, once with engine_sim waiting for every block before the next
    (lead_blocks 0) and once a block ahead (the default): the same bits."""
    traces = []
    for tag, lead in (('rep_a', 0), ('rep_b', 1)):
        probe, procs = _start_graph(
            spawn,
            tag=tag,
            duration_s=1.5,
            controller_args=('-p', 'enable_at_s:=0.5'),
            engine_args=('-p', f'lead_blocks:={lead}'),
        )
        wait_for(
            lambda p=procs: p['engine_sim'].poll() is not None,
            timeout=300.0,
            what='engine_sim to finish',
        )
        wait_for(
            lambda p=probe: len(p.messages('/lab/transmitted_force')) >= 150,
            timeout=30.0,
            what='all blocks',
        )
        probe.close()
        for name in ('mount_sim', 'estimator', 'controller'):
            procs[name].stop()
        traces.append(_series(probe.messages('/lab/transmitted_force'), 'data')[1])
    assert len(traces[0]) == len(traces[1]) == 150 * 200
    assert np.abs(traces[0]).max() > 10.0
    assert np.array_equal(traces[0], traces[1])


def test_fxlms_peer_with_its_load_cell_cancels_in_the_graph(spawn):
    probe, procs = _start_graph(
        spawn,
        tag='fx',
        duration_s=3.5,
        controller='fxlms_controller',
        controller_args=('-p', 'enable:=true'),
    )
    wait_for(
        lambda: procs['engine_sim'].poll() is not None, timeout=300.0, what='engine_sim to finish'
    )
    wait_for(
        lambda: len(probe.messages('/lab/transmitted_force')) >= 350,
        timeout=30.0,
        what='all blocks',
    )
    probe.close()
    t, f = _series(probe.messages('/lab/transmitted_force'), 'data')
    f_fire = float(
        np.median([m.frequency_hz[0] for m in probe.messages('/acm/harmonic') if m.valid])
    )
    # Reference: the same engine with the mount passive is the plant test's 34 N;
    # here the peer adapts from t = 0, so compare the start with the end.
    a_start = _line_amplitude(t[(t > 0.1) & (t < 0.5)], f[(t > 0.1) & (t < 0.5)], f_fire)
    a_end = _line_amplitude(t[t > 2.5], f[t > 2.5], f_fire)
    print(
        f'\nfxlms in the graph: {a_start:.1f} N -> {a_end:.2f} N '
        f'({20 * math.log10(a_start / a_end):.1f} dB)'
    )
    assert a_start > 20.0
    assert 20 * math.log10(a_start / a_end) > 15.0


def _currents(probe):
    t, i1 = _series(probe.messages('/acm/coil_sense'), 'current_1_a')
    _, i2 = _series(probe.messages('/acm/coil_sense'), 'current_2_a')
    return t, np.maximum(np.abs(i1), np.abs(i2))


def test_cas_dropout_invalidates_ramps_down_and_recovers(spawn):
    probe, procs = _start_graph(
        spawn,
        tag='drop',
        duration_s=4.0,
        controller_args=('-p', 'enable_at_s:=0.5'),
        engine_args=(
            '-p',
            'fault_kind:=dropout',
            '-p',
            'fault_time_s:=2.0',
            '-p',
            'dropout_duration_s:=0.2',
        ),
    )
    wait_for(lambda: procs['engine_sim'].poll() is not None, timeout=300.0, what='the run')
    wait_for(
        lambda: len(probe.messages('/acm/coil_sense')) >= 400, timeout=30.0, what='all blocks'
    )
    probe.close()
    h = probe.messages('/acm/harmonic')
    stamp = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in h])
    valid = np.array([m.valid for m in h])
    assert valid[(stamp > 1.5) & (stamp < 2.0)].all()
    assert not valid[(stamp > 2.06) & (stamp < 2.2)].any()  # flagged within a few teeth
    assert valid[stamp > 3.2].all()  # resynchronised after the pulses return
    t, i = _currents(probe)
    assert i[(t > 1.5) & (t < 2.0)].max() > 0.5
    assert i[(t > 2.15) & (t < 2.2)].max() < 1e-3  # ramped out within 50 ms + one block
    assert i[t > 3.6].max() > 0.5  # and back


def test_killed_controller_leaves_the_amplifier_to_fail_safe(spawn):
    from acm_msgs.msg import CoilSense

    probe, procs = _start_graph(
        spawn,
        tag='kctl',
        duration_s=2.5,
        controller_args=('-p', 'enable_at_s:=0.5'),
        topics={'/acm/coil_sense': CoilSense},
    )
    procs['controller'].expected_exit = True

    def sim_time():
        s = probe.messages('/acm/coil_sense')
        return (s[-1].start_time_ns * 1e-9) if s else 0.0

    wait_for(lambda: sim_time() > 1.2, timeout=120.0, what='1.2 s of sim time')
    procs['controller'].kill()
    wait_for(lambda: procs['engine_sim'].poll() is not None, timeout=300.0, what='the run')
    probe.close()
    sense = sorted(probe.messages('/acm/coil_sense'), key=lambda m: m.start_time_ns)
    t, i = _currents(probe)
    # The last command window ends 30 ms after it started; the amplifier then
    # ramps to zero within 20 ms. The failsafe state marks the blocks.
    fs = [
        m.start_time_ns * 1e-9
        for m in sense
        if m.state == CoilSense.STATE_FAILSAFE and m.start_time_ns > 1.0e9
    ]
    assert fs, 'the amplifier never entered its fail-safe'
    _assert_only_taken_for_dead(probe, procs, '/controller')
    first_fs = min(fs)
    assert i[(t > first_fs - 0.3) & (t < first_fs - 0.05)].max() > 0.5
    assert i[t > first_fs + 0.010 + 0.020].max() < 1e-3


def test_a_paused_controller_costs_one_miss_and_takes_part_again(spawn):
    import signal
    import time

    from acm_msgs.msg import CoilSense

    probe, procs = _start_graph(
        spawn,
        tag='pause',
        duration_s=20.0,
        controller_args=('-p', 'enable_at_s:=0.5'),
        topics={'/acm/coil_sense': CoilSense},
    )

    def sim_time():
        s = probe.messages('/acm/coil_sense')
        return (s[-1].start_time_ns * 1e-9) if s else 0.0

    wait_for(lambda: sim_time() > 1.2, timeout=120.0, what='1.2 s of sim time')
    procs['controller'].signal(signal.SIGSTOP)
    paused_at = sim_time()
    # longer than a block timeout and the time source's 1.75 s of silence (SOURCE_SILENT_S):
    # the graph must not wait for it
    time.sleep(4.0)
    moved = sim_time() - paused_at
    print(f'\nsim time moved {moved:.2f} s from {paused_at:.2f} s while stopped')
    procs['controller'].signal(signal.SIGCONT)
    wait_for(lambda: procs['engine_sim'].poll() is not None, timeout=300.0, what='the run')
    probe.close()
    # Its silence: the stopped controller is dropped at the first block it misses, and the
    # graph goes on without it (the amplifier falls back to its fail-safe), while mount_sim,
    # which waits for it, says it is alive; otherwise every block waited the 2 s timeout for
    # it and sim time stood still.
    assert moved > 0.5, (
        f'sim time moved {moved:.2f} s in 4 s while the controller was stopped\n'
        + procs['engine_sim'].tail()
    )
    # The drop is one miss (not one timeout per block); once it runs again it is not
    # waited for until it has caught up, which on a loaded machine may cost a few more.
    misses = re.search(r'(\d+) deadline misses', procs['engine_sim'].output())
    assert misses and int(misses.group(1)) <= 5, procs['engine_sim'].tail()
    _assert_only_taken_for_dead(probe, procs, '/controller')
    # Once it runs again it takes part again: the coils carry the ACM's current at the end.
    t, i = _currents(probe)
    # A resumed controller first waits out the block timeout for an estimate it lost while
    # stopped, then catches up; 12 s runs left it too little time in 2 of 12 runs.
    assert paused_at + moved < 19.0, 'the pause outlasted the run: nothing left to check'
    assert i[t > 19.5].max() > 0.5
