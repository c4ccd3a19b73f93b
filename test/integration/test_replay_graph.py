"""The paper's Section 6 test: vehicle bags replayed through mount_sim, estimator, controller."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

BAGS = Path(__file__).resolve().parents[2] / 'bags'
HELPERS = Path(__file__).resolve().parents[1] / 'helpers'
VEHICLE_TOPICS = (
    '/engine/cas',
    '/engine/cam',
    '/lab/engine_displacement',
    '/vehicle/engine_state',
)


def _replay(spawn, *, tag, bag, enable, wall=False, standard_player=False):
    from sensor_msgs.msg import JointState

    from acm_msgs.msg import SampledSignal

    probe = TestNode(f'probe_{tag}')
    # Both topics observed: the replay does not start before the probe hears them, so the
    # crank angle covers the whole record (a late match once cost the first second of it).
    name = probe.observe(
        {'/lab/transmitted_force': SampledSignal, '/engine/crank_state': JointState}
    )
    ctl = ('-p', 'enable_at_s:=2.0') if enable else ('-p', 'enable:=false')
    wall = wall or standard_player
    mode = ('-p', 'sync_blocks:=false') if wall else ()
    if standard_player:  # as under `ros2 bag play --clock`: the nodes on the bag's time
        mode += ('-p', 'use_sim_time:=true')
    procs = [
        spawn(node_argv('acm_plant_sim', 'mount_sim', *mode), name=f'mount_{tag}'),
        spawn(node_argv('acm_estimator', 'estimator', *mode), name=f'est_{tag}'),
        spawn(node_argv('acm_controller', 'controller', *ctl, *mode), name=f'ctl_{tag}'),
    ]
    if wall:
        # Nobody waits on the wall clock: the probe must hear the nodes before the replay.
        wait_for(
            lambda: all(
                probe.node.count_publishers(t) > 0
                for t in ('/lab/transmitted_force', '/engine/crank_state')
            ),
            timeout=60.0,
            what='the probe matching mount_sim and the estimator',
        )
        time.sleep(0.5)
    argv = [*node_argv('acm_bag', 'replay'), str(BAGS / bag), '--no-progress']
    if standard_player:
        # Only what `ros2 bag play BAG --clock 40 --delay 2 --topics ...` publishes: the
        # recorded messages at their log times and /clock; no block report, no waiting for
        # subscribers (the delay lets the nodes discover the player first).
        argv = [sys.executable, str(HELPERS / 'standard_player.py'), str(BAGS / bag)]
        argv += ['--topics', *VEHICLE_TOPICS, '--clock', '40', '--delay', '2']
    elif wall:
        # As on a vehicle: paced by the wall clock, nobody waits for anybody. replay holds
        # its first message until every topic it publishes has a matched subscriber.
        argv += ['--wall', '--no-clock']
    else:
        argv += ['--participants', 'mount_sim', 'estimator', 'controller', name]
    replay = spawn(argv, name=f'replay_{tag}')
    wait_for(lambda: replay.poll() is not None, timeout=600.0, what='the replay')
    assert replay.wait(5) == 0, replay.tail()
    wait_for(lambda: probe.messages('/lab/transmitted_force'), timeout=10.0, what='forces')
    for p in procs:
        p.stop()
    probe.close()
    msgs = sorted(probe.messages('/lab/transmitted_force'), key=lambda m: m.start_time_ns)
    f = np.concatenate([np.asarray(m.data) for m in msgs])
    t = (
        np.concatenate(
            [m.start_time_ns + np.arange(len(m.data)) * 1e9 / m.sample_rate_hz for m in msgs]
        )
        * 1e-9
    )
    js = [m for m in probe.messages('/engine/crank_state') if math.isfinite(m.position[0])]
    tj = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in js])
    th = np.unwrap(np.array([m.position[0] for m in js]), period=4 * math.pi)
    return t, f, tj, th


def _order_amplitude(t, f, tj, th):
    inside = (t >= tj[0]) & (t <= tj[-1])  # no extrapolated crank angle
    t, f = t[inside], f[inside]
    ang = np.interp(t, tj, th)
    basis = np.column_stack([np.cos(2 * ang), np.sin(2 * ang), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, f, rcond=None)
    return math.hypot(c[0], c[1])


def test_idle_vehicle_bag_replayed_through_the_graph_is_cancelled(spawn):
    t, f, tj, th = _replay(spawn, tag='vidle', bag='vehicle_idle_d', enable=True)
    off = (t > 0.7) & (t < 1.95)
    on = t > 3.0
    a_off = _order_amplitude(t[off], f[off], tj, th)
    a_on = _order_amplitude(t[on], f[on], tj, th)
    db = 20 * math.log10(a_off / a_on)
    print(f'\nreplayed idle bag: firing order {a_off:.1f} N -> {a_on:.2f} N ({db:.1f} dB)')
    assert a_off > 20.0
    assert db > 15.0  # as the simulated closed loop (about 20 dB)


def test_idle_vehicle_bag_on_the_wall_clock_is_cancelled(spawn):
    """The same bag at 1x wall time, the nodes in wall-clock mode (no block protocol)."""
    t, f, tj, th = _replay(spawn, tag='vwall', bag='vehicle_idle_d', enable=True, wall=True)
    off = (t > 0.7) & (t < 1.95)
    on = t > 3.0
    a_off = _order_amplitude(t[off], f[off], tj, th)
    a_on = _order_amplitude(t[on], f[on], tj, th)
    db = 20 * math.log10(a_off / a_on)
    print(
        f'\nidle bag on the wall clock: firing order {a_off:.1f} N -> {a_on:.2f} N ({db:.1f} dB)'
    )
    assert a_off > 20.0
    # 36 dB on a quiet machine; with a core kept busy by another process the commands come
    # later and 12-19 dB remain (acm-bench realtime measures the latency): this checks that
    # the wall-clock graph locks and cancels, not how well.
    assert db > 10.0


def test_idle_vehicle_bag_from_a_standard_player_is_cancelled(spawn):
    """A player that publishes only /clock and the bag's data drives the wall-clock graph.

    The nodes run with ``sync_blocks:=false`` and ``use_sim_time:=true``, as a ROS user
    would start them under ``ros2 bag play --clock``.
    """
    t, f, tj, th = _replay(
        spawn, tag='vstd', bag='vehicle_idle_d', enable=True, standard_player=True
    )
    off = (t > 0.7) & (t < 1.95)
    on = t > 3.0
    assert off.sum() > 0.5 * 20000 and on.sum() > 0.5 * 20000, 'the forces do not cover the bag'
    a_off = _order_amplitude(t[off], f[off], tj, th)
    a_on = _order_amplitude(t[on], f[on], tj, th)
    db = 20 * math.log10(a_off / a_on)
    print(
        f'\nidle bag from a standard player: firing order {a_off:.1f} N -> {a_on:.2f} N '
        f'({db:.1f} dB)'
    )
    assert a_off > 20.0
    # As the project's replay on the wall clock: this checks that the graph locks and
    # cancels without block reports, not how well (a busy core costs latency).
    assert db > 10.0


def test_runup_vehicle_bag_replayed_through_the_graph_is_reduced(spawn):
    t0, f0, tj0, th0 = _replay(spawn, tag='vrun_off', bag='vehicle_runup', enable=False)
    t1, f1, tj1, th1 = _replay(spawn, tag='vrun_on', bag='vehicle_runup', enable=True)
    assert np.array_equal(t0, t1)
    db = []
    for start in np.arange(3.0, 10.0, 0.5):  # frames of 0.5 s from 3 s (ACM on at 2 s)
        m = (t0 >= start) & (t0 < start + 0.5)
        db.append(
            20
            * math.log10(
                _order_amplitude(t0[m], f0[m], tj0, th0) / _order_amplitude(t1[m], f1[m], tj1, th1)
            )
        )
    print(
        f'\nreplayed run-up: firing order reduced {np.mean(db):.1f} dB mean, '
        f'{np.min(db):.1f} dB worst frame'
    )
    assert np.mean(db) > 10.0
