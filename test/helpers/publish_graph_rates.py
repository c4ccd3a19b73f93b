"""Test helper process: publishes the graph's topics at the graph's rates, with counts.

Every ``--period-s`` (10 ms, one block) it publishes one message on each of the
topics of :data:`TOPICS` (``/diagnostics`` every tenth block), with the QoS
profiles of :mod:`acm_graph.qos`, for ``--duration`` seconds of wall time. The
content of message ``k`` of a topic is :func:`build(topic, k)`, so a test can
rebuild every message it expects. It starts once each publisher has a
subscription (the recorder), waits until every message is acknowledged, and
writes the per-topic counts as JSON to ``--counts``.

Usage: ``python publish_graph_rates.py --duration 3 --counts counts.json``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from acm_graph import qos
from acm_msgs.msg import (
    BlockDone,
    CoilCommand,
    CoilSense,
    EngineState,
    HarmonicEstimate,
    PulseTrain,
    SampledSignal,
)

BLOCK_NS = 10_000_000

#: topic -> message type, one message per block each (diagnostics: every 10th block).
TOPICS = {
    '/clock': Clock,
    '/engine/cas': PulseTrain,
    '/engine/cam': PulseTrain,
    '/vehicle/engine_state': EngineState,
    '/engine/crank_state': JointState,
    '/acm/harmonic': HarmonicEstimate,
    '/acm/coil_command': CoilCommand,
    '/acm/coil_sense': CoilSense,
    '/lab/engine_displacement': SampledSignal,
    '/lab/transmitted_force': SampledSignal,
    '/lab/engine_force': SampledSignal,
    '/lab/runner_displacement': SampledSignal,
    '/sim/block_done': BlockDone,
    '/diagnostics': DiagnosticArray,
}


def _stamp(msg_stamp, t_ns: int) -> None:
    msg_stamp.sec = t_ns // 1_000_000_000
    msg_stamp.nanosec = t_ns % 1_000_000_000


def _wave(k: int, n: int, scale: float) -> list[float]:
    return [scale * math.sin(0.01 * (k * n + i)) for i in range(n)]


def build(topic: str, k: int):
    """Message ``k`` (from 0) of ``topic``: fixed content, block ``k`` of 10 ms."""
    start, end = k * BLOCK_NS, (k + 1) * BLOCK_NS
    if topic == '/clock':
        m = Clock()
        _stamp(m.clock, end)
        return m
    if topic in ('/engine/cas', '/engine/cam'):
        cas = topic == '/engine/cas'
        m = PulseTrain(
            sensor=PulseTrain.SENSOR_CAS if cas else PulseTrain.SENSOR_CAM,
            teeth_per_rev=60 if cas else 0,
            missing_teeth=2 if cas else 0,
            timer_resolution_ns=1000,
            window_start_ns=start,
            window_end_ns=end,
            sequence=k + 1,
            edge_time_ns=[start + j * 1_333_000 for j in range(7 if cas else k % 2)],
        )
    elif topic == '/vehicle/engine_state':
        m = EngineState(
            load=0.25,
            throttle=float('nan'),
            gear=EngineState.GEAR_DRIVE,
            coolant_temperature_k=358.15,
            engine_speed_rpm=750.0 + k,
            fuel_cut=bool(k % 7 == 0),
        )
    elif topic == '/engine/crank_state':
        m = JointState(name=['crankshaft'], position=[0.1 * k], velocity=[78.5], effort=[])
    elif topic == '/acm/harmonic':
        m = HarmonicEstimate(
            valid=k > 3,
            status=0 if k > 3 else 2,
            crank_angle_rad=0.01 * k,
            engine_speed_rad_s=78.54,
            engine_speed_rpm=750.0,
            load=0.25,
            window_s=0.16,
            order=[2.0],
            frequency_hz=[25.0],
            amplitude_n=[30.0 + k],
            phase_rad=[0.5],
            speed_amplitude_rad_s=[2.0],
            speed_phase_rad=[0.1],
            quality=[0.9],
        )
    elif topic == '/acm/coil_command':
        m = CoilCommand(
            start_time_ns=end,
            sample_rate_hz=20000.0,
            sequence=k + 1,
            enable=k >= 50,
            mode=CoilCommand.MODE_SHAPED,
            current_1_a=_wave(k, 400, 2.0),
            current_2_a=_wave(k + 1, 400, 2.0),
            force_amplitude_n=40.0,
            force_phase_rad=0.3,
        )
    elif topic == '/acm/coil_sense':
        m = CoilSense(
            start_time_ns=start,
            sample_rate_hz=20000.0,
            sequence=k + 1,
            state=0,
            supply_voltage_v=13.5,
            carrier_frequency_hz=0.0,
            voltage_1_v=_wave(k, 200, 12.0),
            voltage_2_v=_wave(k + 2, 200, 12.0),
            current_1_a=_wave(k + 3, 200, 2.0),
            current_2_a=_wave(k + 4, 200, 2.0),
        )
    elif topic.startswith('/lab/'):
        n = 100 if topic == '/lab/engine_displacement' else 200
        m = SampledSignal(
            start_time_ns=start,
            sample_rate_hz=n * 100.0,
            sequence=k + 1,
            quantity=topic.rsplit('/', 1)[1],
            unit='N' if 'force' in topic else 'm',
            data=_wave(k, n, 50.0),
        )
    elif topic == '/sim/block_done':
        m = BlockDone(
            node='/publisher',
            block_end_ns=end,
            sequence=k + 1,
            topics=['/lab/transmitted_force'],
            published=[k + 1],
        )
    elif topic == '/diagnostics':
        m = DiagnosticArray()
        m.status = [
            DiagnosticStatus(
                level=DiagnosticStatus.OK,
                name='/publisher',
                message='running',
                hardware_id='test',
                values=[KeyValue(key='blocks', value=str(k))],
            )
        ]
    else:
        raise KeyError(topic)
    _stamp(m.header.stamp, end)
    m.header.frame_id = 'test'
    return m


def _profile(topic: str):
    if topic == '/clock':
        return qos.CLOCK
    if topic == '/diagnostics':
        return qos.DIAGNOSTICS
    if topic == '/sim/block_done':
        return qos.SYNC
    return qos.DATA


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument('--duration', type=float, default=3.0)
    p.add_argument('--period-s', type=float, default=0.01)
    p.add_argument('--counts', default=None)
    p.add_argument('--wait-s', type=float, default=30.0)
    ns, ros_args = p.parse_known_args(argv)
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node('graph_rate_publisher')
    pubs = {t: node.create_publisher(cls, t, _profile(t)) for t, cls in TOPICS.items()}
    counts = dict.fromkeys(TOPICS, 0)
    try:
        deadline = time.monotonic() + ns.wait_s
        while any(pub.get_subscription_count() == 0 for pub in pubs.values()):
            if time.monotonic() > deadline:
                print('publisher: no subscriber for every topic', file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)  # let the matching settle on the reliable channels
        blocks = round(ns.duration / ns.period_s)
        t0 = time.monotonic()
        for k in range(blocks):
            for topic, pub in pubs.items():
                if topic == '/diagnostics' and k % 10:
                    continue
                idx = k // 10 if topic == '/diagnostics' else k
                pub.publish(build(topic, idx))
                counts[topic] += 1
            delay = t0 + (k + 1) * ns.period_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        ack_deadline = time.monotonic() + 5.0  # a killed subscriber never acknowledges
        for pub in pubs.values():
            left = max(0.05, ack_deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        print(
            f'publisher: {sum(counts.values())} messages in {time.monotonic() - t0:.2f} s',
            flush=True,
        )
        if ns.counts:
            with open(ns.counts, 'w', encoding='utf-8') as f:
                json.dump(counts, f)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A SIGINT between two publishes shuts the context down under the loop: the next
        # publish fails with an RCLError. That is the stop the test asked for.
        if rclpy.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
