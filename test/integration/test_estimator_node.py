"""The estimator node on its own: fed pulse trains over DDS, checked on /acm/harmonic.

A probe publishes the CAS, CAM and engine state of a synthetic 1500 rev/min
engine with a known firing-order speed harmonic (edges from
``test/unit/synthetic_engine.py``, independent of engine_sim) block by block
to an ``estimator`` process in wall time (``sync_blocks:=false``), with bad
blocks in between: edges out of time order, a duplicated edge, a 100 ms
dropout, and a second run at an impossible speed. The estimate must be right
where the input is good, invalid (never wrong-but-valid) where it is not, and
every fault counted in /diagnostics; bad gain-map files stop the node at
start with one line naming the file.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers.procs import TestNode, node_argv, ros_environment, wait_for

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'unit'))
from synthetic_engine import SyntheticEngine, firing_speed, tooth_errors

pytestmark = pytest.mark.ros

BLOCK_NS = 10_000_000
AMP_RAD_S = 2.0  # firing-order speed harmonic fed in
PHASE_RAD = 0.7


def _edges(rpm: float, revs: float):
    eng = SyntheticEngine.from_speed(
        firing_speed(rpm, {2.0: (AMP_RAD_S, PHASE_RAD), 4.0: (0.6, -1.0)}),
        theta_start=1.0,
        theta_end=1.0 + revs * 2 * math.pi,
    )
    cas, _ang, cam = eng.edges(errors_rad=tooth_errors(1), seed=3)
    return cas, cam, int(eng.t_end_s * 1e9)


def _feed(probe, pubs, cas, cam, t_end_ns, *, tamper=lambda k, a: a, cas_first=False, lost_cam=()):
    from acm_msgs.msg import EngineState, PulseTrain

    pub_cas, pub_cam, pub_state = pubs
    t0 = (int(cas[0]) // BLOCK_NS) * BLOCK_NS
    for k, ws in enumerate(range(t0, t_end_ns - BLOCK_NS, BLOCK_NS)):
        we = ws + BLOCK_NS
        a = tamper(k, cas[np.searchsorted(cas, ws) : np.searchsorted(cas, we)])
        b = cam[np.searchsorted(cam, ws) : np.searchsorted(cam, we)]
        st = EngineState(load=0.3, gear=1, engine_speed_rpm=math.nan)
        st.header.stamp.sec, st.header.stamp.nanosec = divmod(we, 1_000_000_000)
        pub_state.publish(st)
        order = [(pub_cam, b, PulseTrain.SENSOR_CAM), (pub_cas, a, PulseTrain.SENSOR_CAS)]
        for pub, edges, sensor in order[::-1] if cas_first else order:
            if sensor == PulseTrain.SENSOR_CAM and k in lost_cam:
                continue
            m = PulseTrain(
                sensor=sensor,
                timer_resolution_ns=1000,
                window_start_ns=ws,
                window_end_ns=we,
                sequence=k + 1,
                edge_time_ns=[int(v) for v in edges],
            )
            if sensor == PulseTrain.SENSOR_CAS:
                m.teeth_per_rev, m.missing_teeth = 60, 2
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(we, 1_000_000_000)
            pub.publish(m)
            time.sleep(0.002)  # either order: the block is due once both are in
    return t0


def _probe(tag):
    from diagnostic_msgs.msg import DiagnosticArray

    from acm_graph import qos
    from acm_msgs.msg import EngineState, HarmonicEstimate, PulseTrain

    probe = TestNode(f'probe_est_{tag}')
    probe.subscribe(HarmonicEstimate, '/acm/harmonic', qos.DATA)
    probe.subscribe(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
    pubs = (
        probe.node.create_publisher(PulseTrain, '/engine/cas', qos.DATA),
        probe.node.create_publisher(PulseTrain, '/engine/cam', qos.DATA),
        probe.node.create_publisher(EngineState, '/vehicle/engine_state', qos.DATA),
    )
    return probe, pubs


def _start(spawn, tag, pubs):
    est = spawn(
        node_argv(
            'acm_estimator',
            'estimator',
            '-p',
            'sync_blocks:=false',
            '-p',
            'diagnostics_period_blocks:=10',
        ),
        name=f'est_{tag}',
    )
    wait_for(
        lambda: all(p.get_subscription_count() > 0 for p in pubs),
        timeout=30.0,
        what='the estimator subscribing',
    )
    time.sleep(0.5)
    return est


def _stamp(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def _last_diag(probe):
    vals = {}
    for arr in probe.messages('/diagnostics'):
        for s in arr.status:
            if 'estimator' in s.name:
                vals = {kv.key: kv.value for kv in s.values}
    return vals


def test_estimator_node_tracks_good_pulses_and_flags_bad_ones(spawn):
    probe, pubs = _probe('good')
    try:
        est = _start(spawn, 'good', pubs)
        cas, cam, t_end = _edges(1500.0, revs=75)  # 3 s
        bad = {120: 'out_of_order', 160: 'duplicate', **{k: 'dropout' for k in range(200, 210)}}

        def tamper(k, a):
            kind = bad.get(k)
            if kind == 'out_of_order' and a.size > 4:
                a = a.copy()
                a[1], a[2] = a[2], a[1]
            elif kind == 'duplicate' and a.size > 4:
                a = np.insert(a, 2, a[2])
            elif kind == 'dropout':
                a = a[:0]
            return a

        t0 = _feed(probe, pubs, cas, cam, t_end, tamper=tamper)
        n_blocks = (t_end - BLOCK_NS - t0) // BLOCK_NS
        wait_for(
            lambda: len(probe.messages('/acm/harmonic')) >= n_blocks,
            timeout=30.0,
            what='one estimate per block',
        )
        wait_for(
            lambda: int(_last_diag(probe).get('blocks', 0)) >= 10 * (n_blocks // 10),
            timeout=10.0,
            what='the last diagnostics',
        )
        assert est.poll() is None, est.tail()  # alive through all of it
    finally:
        probe.close()
    h = sorted(probe.messages('/acm/harmonic'), key=_stamp)
    block = {(_stamp(m) - t0) // BLOCK_NS - 1: m for m in h}
    good = [block[k] for k in range(60, 118) if k in block]
    assert good and all(m.valid for m in good), [m.status for m in good]
    amp = np.array([m.speed_amplitude_rad_s[0] for m in good])
    assert np.median(amp) == pytest.approx(AMP_RAD_S, rel=0.03)
    assert np.median([m.engine_speed_rpm for m in good]) == pytest.approx(1500.0, abs=3.0)
    assert all(math.isfinite(m.amplitude_n[0]) and m.amplitude_n[0] > 0 for m in good)
    # out of order: invalid at once, valid again after resynchronising
    assert not block[120].valid
    assert any(block[k].valid for k in range(121, 160) if k in block)
    # the duplicated edge is dropped with the lock kept
    assert block[160].valid
    # the 100 ms dropout: invalid during it, valid again well after it
    assert not any(block[k].valid for k in range(202, 210) if k in block)
    assert all(block[k].valid for k in range(250, n_blocks) if k in block)
    diag = _last_diag(probe)
    assert int(diag['fault_out_of_order']) >= 1, diag
    assert int(diag['fault_duplicate']) >= 1, diag
    assert int(diag['fault_dropout']) >= 1, diag
    assert int(diag['valid_estimates']) < int(diag['estimates_published'])


def test_wall_time_estimator_takes_cas_before_cam_and_goes_on_without_a_lost_cam_block(spawn):
    """On the wall clock a CAS block waits for the cam block of its window (a cam edge
    must not be missed), and one whose cam block never comes goes at the next CAS block."""
    probe, pubs = _probe('casfirst')
    lost = set(range(100, 130, 3))  # ten cam blocks lost (those with a cam edge kept below)
    try:
        _start(spawn, 'casfirst', pubs)
        cas, cam, t_end = _edges(1500.0, revs=50)  # 2 s
        t0 = (int(cas[0]) // BLOCK_NS) * BLOCK_NS
        cam_blocks = {(int(c) - t0) // BLOCK_NS for c in cam}
        lost -= cam_blocks  # losing the block with the cam edge is a real cam fault
        t0 = _feed(probe, pubs, cas, cam, t_end, cas_first=True, lost_cam=lost)
        n_blocks = (t_end - BLOCK_NS - t0) // BLOCK_NS
        wait_for(
            lambda: len(probe.messages('/acm/harmonic')) >= n_blocks - 1,
            timeout=30.0,
            what='an estimate for every block but the last',
        )
    finally:
        probe.close()
    h = sorted(probe.messages('/acm/harmonic'), key=_stamp)
    block = {(_stamp(m) - t0) // BLOCK_NS - 1: m for m in h}
    assert len(block) == len(h)  # one estimate per block, none twice
    good = [block[k] for k in range(60, n_blocks - 1) if k in block]
    assert len(good) >= n_blocks - 62 and all(m.valid for m in good), [
        m.status for m in good if not m.valid
    ]
    amp = np.array([m.speed_amplitude_rad_s[0] for m in good])
    assert np.median(amp) == pytest.approx(AMP_RAD_S, rel=0.03)


def test_estimator_node_refuses_an_impossible_speed(spawn):
    probe, pubs = _probe('fast')
    try:
        _start(spawn, 'fast', pubs)
        cas, cam, t_end = _edges(8000.0, revs=100)  # 0.75 s at 8000 rev/min
        _feed(probe, pubs, cas, cam, t_end)
        wait_for(
            lambda: len(probe.messages('/acm/harmonic')) >= 60, timeout=30.0, what='estimates'
        )
        wait_for(
            lambda: int(_last_diag(probe).get('fault_speed_out_of_range', 0)) >= 1,
            timeout=10.0,
            what='the out-of-range count in /diagnostics',
        )
    finally:
        probe.close()
    h = probe.messages('/acm/harmonic')
    assert not any(m.valid for m in h)
    from acm_msgs.msg import HarmonicEstimate

    assert h[-1].status == HarmonicEstimate.STATUS_OUT_OF_RANGE


@pytest.mark.parametrize(
    'text, what',
    [
        ('gain_map: [1, 2', 'map.yaml'),
        (None, 'map.yaml'),  # a grid that is not increasing
    ],
)
def test_bad_gain_map_file_stops_the_node_with_one_line(tmp_path, ros_domain, text, what):
    path = tmp_path / 'map.yaml'
    if text is None:
        shipped = (
            Path(__file__).resolve().parents[2]
            / 'src'
            / 'acm_estimator'
            / 'acm_estimator'
            / 'data'
            / 'gain_map.yaml'
        )
        text = shipped.read_text().replace('rpm_grid: [600.0, 650.0', 'rpm_grid: [650.0, 600.0')
        assert 'rpm_grid: [650.0, 600.0' in text
    path.write_text(text)
    r = subprocess.run(
        node_argv('acm_estimator', 'estimator', '-p', f'gain_map_file:={path}'),
        capture_output=True,
        text=True,
        timeout=60,
        env=ros_environment(),
    )
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and what in lines[0], r.stderr
    assert 'Traceback' not in r.stderr
