"""Synthetic bags of the whole graph, with known answers, for tests and measurements.

``python -m acm_bag.synth OUT [--duration S] [--rpm A[:B]] [--on-at S] ...``
writes a rosbag2 bag (MCAP storage; sqlite3 on request, for the bad-input
tests) with the graph's topics at the graph's rates: per 10 ms block
``/clock``, ``/engine/cas`` (60-2 wheel), ``/engine/cam``, ``/vehicle/engine_state``,
``/engine/crank_state``, ``/acm/harmonic``, ``/acm/coil_command``,
``/acm/coil_sense``, ``/lab/engine_displacement`` (10 kHz),
``/lab/transmitted_force``, ``/lab/engine_force``, ``/lab/runner_displacement``
(20 kHz), ``/sim/block_done``, and ``/diagnostics`` every tenth block; or only
the vehicle-bag topics. No ROS middleware is involved: messages are
serialized with the rosbags typestore of :mod:`acm_bag.typestore`.

The signals have closed forms, so a report can be checked against them. The
crank speed ramps linearly from ``rpm_start`` to ``rpm_end``; the crank angle
(720 deg cycle, 0 at cylinder-1 TDC) is its integral from 0. The chassis force
is ``F(t) = A(t) cos(2 theta(t) + phase) + A4 cos(4 theta(t) + phase4) + noise``
with ``A = force_amplitude_n`` before ``on_at_s`` and ``A 10**(-reduction_db/20)``
from then on (the ACM switched on); the 4th order ``A4`` likewise with
``order4_reduction_db`` (default 0: unchanged). The harmonic estimates are exact
(amplitude ``A`` and ``phase`` of the force to cancel, in the phase convention of
HarmonicEstimate.msg; the 4th order's too with ``estimate_order4``), and the first enabled coil
command starts at the first block end at or after ``on_at_s``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from acm_bag.errors import BagError, OutputExistsError
from acm_bag.recorder import BagRecorder
from acm_bag.typestore import message_definition, project_typestore

__all__ = ['ALL_TOPICS', 'SynthSettings', 'crank_angle_rad', 'main', 'write_synthetic_bag']

#: topic -> type of a full synthetic bag (vehicle topics first).
ALL_TOPICS = {
    '/engine/cas': 'acm_msgs/msg/PulseTrain',
    '/engine/cam': 'acm_msgs/msg/PulseTrain',
    '/lab/engine_displacement': 'acm_msgs/msg/SampledSignal',
    '/vehicle/engine_state': 'acm_msgs/msg/EngineState',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/engine/crank_state': 'sensor_msgs/msg/JointState',
    '/acm/harmonic': 'acm_msgs/msg/HarmonicEstimate',
    '/acm/coil_command': 'acm_msgs/msg/CoilCommand',
    '/acm/coil_sense': 'acm_msgs/msg/CoilSense',
    '/lab/transmitted_force': 'acm_msgs/msg/SampledSignal',
    '/lab/engine_force': 'acm_msgs/msg/SampledSignal',
    '/lab/runner_displacement': 'acm_msgs/msg/SampledSignal',
    '/sim/block_done': 'acm_msgs/msg/BlockDone',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}
_VEHICLE = ('/engine/cas', '/engine/cam', '/lab/engine_displacement', '/vehicle/engine_state')

_TEETH, _MISSING, _TIMER_NS = 60, 2, 1000


@dataclass(frozen=True)
class SynthSettings:
    """The scenario of a synthetic bag (units in the names)."""

    duration_s: float = 20.0
    block_s: float = 0.01
    rpm_start: float = 750.0
    rpm_end: float = 750.0
    force_amplitude_n: float = 60.0  # firing-order (2nd) force amplitude, ACM off [N]
    phase_rad: float = 0.7  # its phase, HarmonicEstimate convention [rad]
    order4_amplitude_n: float = 6.0  # 4th-order force amplitude, ACM off [N]
    order4_phase_rad: float = 1.1  # its phase, HarmonicEstimate convention [rad]
    order4_reduction_db: float = 0.0  # 4th-order reduction when on (0: not controlled) [dB]
    estimate_order4: bool = False  # /acm/harmonic estimates the 4th order too
    on_at_s: float | None = 10.0  # ACM switched on (None: never) [s]
    reduction_db: float = 20.0  # firing-order reduction when on [dB]
    noise_n: float = 0.5  # white force noise, standard deviation [N]
    force_rate_hz: float = 20000.0  # /lab/* force and /acm/coil_sense sample rate [Hz]
    displacement_rate_hz: float = 10000.0  # /lab/engine_displacement sample rate [Hz]
    vehicle_only: bool = False  # only the vehicle-bag topics
    seed: int = 1
    start_ns: int = 0  # graph time of the first block start [ns]

    def validate(self) -> None:
        block_ns = self.block_s * 1e9
        for name, rate in (
            ('force_rate_hz', self.force_rate_hz),
            ('displacement_rate_hz', self.displacement_rate_hz),
        ):
            per_block = self.block_s * rate
            if abs(per_block - round(per_block)) > 1e-6 or per_block < 1:
                raise BagError(f'{name} = {rate:g} does not give whole samples per block')
        if abs(block_ns - round(block_ns)) > 1e-3 or not self.duration_s > 0:
            raise BagError(f'block_s = {self.block_s!r} / duration_s = {self.duration_s!r}')
        if not (self.rpm_start > 0 and self.rpm_end > 0):
            raise BagError('rpm must be positive')


def crank_angle_rad(t_s: np.ndarray, cfg: SynthSettings) -> np.ndarray:
    """Crank angle (unwrapped) at graph times ``t_s`` after the first block start [rad]."""
    w0 = cfg.rpm_start * 2 * math.pi / 60
    w1 = cfg.rpm_end * 2 * math.pi / 60
    alpha = (w1 - w0) / cfg.duration_s
    return w0 * t_s + 0.5 * alpha * t_s * t_s


def _speed(t_s, cfg: SynthSettings):
    w0 = cfg.rpm_start * 2 * math.pi / 60
    return w0 + (cfg.rpm_end - cfg.rpm_start) * 2 * math.pi / 60 * t_s / cfg.duration_s


def _angle_to_time(angle: np.ndarray, cfg: SynthSettings) -> np.ndarray:
    """Inverse of :func:`crank_angle_rad` [s]."""
    w0 = cfg.rpm_start * 2 * math.pi / 60
    alpha = (cfg.rpm_end - cfg.rpm_start) * 2 * math.pi / 60 / cfg.duration_s
    if abs(alpha) < 1e-12:
        return angle / w0
    return (-w0 + np.sqrt(w0 * w0 + 2 * alpha * angle)) / alpha


def _force(t_s: np.ndarray, cfg: SynthSettings, rng: np.random.Generator) -> np.ndarray:
    theta = crank_angle_rad(t_s, cfg)
    amp = np.full_like(t_s, cfg.force_amplitude_n)
    if cfg.on_at_s is not None:
        amp[t_s >= cfg.on_at_s] *= 10 ** (-cfg.reduction_db / 20)
    amp4 = np.full_like(t_s, cfg.order4_amplitude_n)
    if cfg.on_at_s is not None:
        amp4[t_s >= cfg.on_at_s] *= 10 ** (-cfg.order4_reduction_db / 20)
    f = amp * np.cos(2 * theta + cfg.phase_rad) + amp4 * np.cos(4 * theta + cfg.order4_phase_rad)
    if cfg.noise_n > 0:
        f = f + rng.normal(0.0, cfg.noise_n, size=t_s.shape)
    return f


class _Builder:
    def __init__(self, store) -> None:
        self.store = store
        self.types = store.types

    def header(self, t_ns: int, frame: str = ''):
        return self.types['std_msgs/msg/Header'](
            stamp=self.types['builtin_interfaces/msg/Time'](
                sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000
            ),
            frame_id=frame,
        )

    def signal(self, t_end, start_ns, rate, seq, quantity, unit, data, frame):
        return self.types['acm_msgs/msg/SampledSignal'](
            header=self.header(t_end, frame),
            start_time_ns=start_ns,
            sample_rate_hz=rate,
            sequence=seq,
            quantity=quantity,
            unit=unit,
            data=np.asarray(data, dtype=np.float64),
        )


def write_synthetic_bag(
    path: Path | str, cfg: SynthSettings, *, storage: str = 'mcap'
) -> dict[str, int]:
    """Write the bag; return the message count per topic.

    Raises
    ------
    OutputExistsError
        ``path`` exists.
    BagError
        Inconsistent settings.
    """
    cfg.validate()
    path = Path(path)
    if path.exists():
        raise OutputExistsError(f'{path}: exists already')
    store = project_typestore()
    b = _Builder(store)
    types = b.types
    rng = np.random.default_rng(cfg.seed)
    topics = {t: ty for t, ty in ALL_TOPICS.items() if not cfg.vehicle_only or t in _VEHICLE}
    block_ns = round(cfg.block_s * 1e9)
    n_blocks = round(cfg.duration_s / cfg.block_s)
    nf = round(cfg.block_s * cfg.force_rate_hz)
    nx = round(cfg.block_s * cfg.displacement_rate_hz)
    counts = dict.fromkeys(topics, 0)
    # All crank edges of the run, in graph time [ns], quantized to the sensor timer.
    total_angle = float(crank_angle_rad(np.array([cfg.duration_s]), cfg)[0])
    pitch = 2 * math.pi / _TEETH
    n_idx = np.arange(0, int(total_angle / pitch) + 1)
    n_idx = n_idx[(n_idx % _TEETH) < _TEETH - _MISSING]
    cas_ns = (
        cfg.start_ns
        + (_angle_to_time(n_idx * pitch, cfg) * 1e9 // _TIMER_NS).astype(np.int64) * _TIMER_NS
    )
    cam_angles = 0.5 + 4 * math.pi * np.arange(0, int(total_angle / (4 * math.pi)) + 1)
    cam_ns = (
        cfg.start_ns
        + (_angle_to_time(cam_angles, cfg) * 1e9 // _TIMER_NS).astype(np.int64) * _TIMER_NS
    )
    on_ns = None if cfg.on_at_s is None else cfg.start_ns + round(cfg.on_at_s * 1e9)
    if storage == 'mcap':
        sink = BagRecorder(path, typestore=store, writer_name='acm_bag.synth')
        sink.open()
        for t, ty in topics.items():
            sink.add_topic(t, ty)
        write = sink.write
    else:
        sink = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
        sink.open()
        conns = {
            t: sink.add_connection(
                t, ty, msgdef=message_definition(store, ty), rihs01=store.hash_rihs01(ty)
            )
            for t, ty in topics.items()
        }

        def write(topic, t_log, data):
            sink.write(conns[topic], t_log, data)

    def put(topic, t_log, msg):
        if topic in topics:
            write(topic, t_log, bytes(store.serialize_cdr(msg, topics[topic])))
            counts[topic] += 1

    try:
        for k in range(n_blocks):
            s_ns = cfg.start_ns + k * block_ns
            e_ns = s_ns + block_ns
            seq = k + 1
            t_log = s_ns  # received while /clock still showed the block start
            for topic, edges, sensor in (('/engine/cas', cas_ns, 0), ('/engine/cam', cam_ns, 1)):
                sel = edges[(edges >= s_ns) & (edges < e_ns)]
                put(
                    topic,
                    t_log,
                    types['acm_msgs/msg/PulseTrain'](
                        header=b.header(e_ns, 'crank_wheel' if sensor == 0 else 'camshaft'),
                        sensor=sensor,
                        teeth_per_rev=_TEETH if sensor == 0 else 0,
                        missing_teeth=_MISSING if sensor == 0 else 0,
                        timer_resolution_ns=_TIMER_NS,
                        window_start_ns=s_ns,
                        window_end_ns=e_ns,
                        sequence=seq,
                        edge_time_ns=sel.astype(np.int64),
                        edge_polarity=np.zeros(0, np.uint8),
                    ),
                )
            tx = (k * block_ns + np.arange(nx) * (1e9 / cfg.displacement_rate_hz)) * 1e-9
            x = 1e-4 * np.cos(2 * crank_angle_rad(tx, cfg) + 0.2)
            put(
                '/lab/engine_displacement',
                t_log,
                b.signal(
                    e_ns,
                    s_ns,
                    cfg.displacement_rate_hz,
                    seq,
                    'engine_displacement',
                    'm',
                    x,
                    'roll_front_mount',
                ),
            )
            t_mid = (k + 0.5) * cfg.block_s
            rpm = float(_speed(np.array(t_mid), cfg)) * 60 / (2 * math.pi)
            put(
                '/vehicle/engine_state',
                t_log,
                types['acm_msgs/msg/EngineState'](
                    header=b.header(e_ns, 'ecu'),
                    load=0.25,
                    throttle=float('nan'),
                    gear=1,
                    coolant_temperature_k=358.15,
                    engine_speed_rpm=rpm,
                    fuel_cut=False,
                ),
            )
            if cfg.vehicle_only:
                continue
            put(
                '/clock',
                t_log,
                types['rosgraph_msgs/msg/Clock'](
                    clock=types['builtin_interfaces/msg/Time'](
                        sec=e_ns // 10**9, nanosec=e_ns % 10**9
                    )
                ),
            )
            t_end_s = (k + 1) * cfg.block_s
            theta_end = float(crank_angle_rad(np.array(t_end_s), cfg))
            w_end = float(_speed(np.array(t_end_s), cfg))
            put(
                '/engine/crank_state',
                t_log,
                types['sensor_msgs/msg/JointState'](
                    header=b.header(e_ns, 'crankshaft'),
                    name=['crankshaft'],
                    position=np.array([theta_end % (4 * math.pi)]),
                    velocity=np.array([w_end]),
                    effort=np.zeros(0),
                ),
            )
            f2 = 2 * w_end / (2 * math.pi)
            n_orders = 2 if cfg.estimate_order4 else 1
            put(
                '/acm/harmonic',
                t_log,
                types['acm_msgs/msg/HarmonicEstimate'](
                    header=b.header(e_ns, 'estimator'),
                    valid=True,
                    status=0,
                    crank_angle_rad=theta_end % (4 * math.pi),
                    engine_speed_rad_s=w_end,
                    engine_speed_rpm=w_end * 60 / (2 * math.pi),
                    load=0.25,
                    window_s=0.16,
                    order=np.array([2.0, 4.0][:n_orders]),
                    frequency_hz=np.array([f2, 2 * f2][:n_orders]),
                    amplitude_n=np.array(
                        [cfg.force_amplitude_n, cfg.order4_amplitude_n][:n_orders]
                    ),
                    phase_rad=np.array([cfg.phase_rad, cfg.order4_phase_rad][:n_orders]),
                    speed_amplitude_rad_s=np.array([1.0, 0.1][:n_orders]),
                    speed_phase_rad=np.array([0.0, 0.0][:n_orders]),
                    quality=np.array([1.0, 1.0][:n_orders]),
                ),
            )
            enable = on_ns is not None and e_ns >= on_ns
            tc = np.arange(2 * nf) / cfg.force_rate_hz
            i1 = (
                (2.0 * np.maximum(0.0, np.sin(2 * math.pi * f2 * tc)))
                if enable
                else np.zeros(2 * nf)
            )
            put(
                '/acm/coil_command',
                t_log,
                types['acm_msgs/msg/CoilCommand'](
                    header=b.header(e_ns, 'controller'),
                    start_time_ns=e_ns,
                    sample_rate_hz=cfg.force_rate_hz,
                    sequence=seq,
                    enable=enable,
                    mode=1 if enable else 0,
                    current_1_a=i1,
                    current_2_a=i1[::-1].copy(),
                    voltage_ff_1_v=np.zeros(0),
                    voltage_ff_2_v=np.zeros(0),
                    flux_1_wb=np.zeros(0),
                    flux_2_wb=np.zeros(0),
                    force_amplitude_n=cfg.force_amplitude_n if enable else 0.0,
                    force_phase_rad=cfg.phase_rad + math.pi,
                    saturated=False,
                ),
            )
            tf = (k * block_ns + np.arange(nf) * (1e9 / cfg.force_rate_hz)) * 1e-9
            force = _force(tf, cfg, rng)
            v = 12.0 * np.sin(2 * math.pi * f2 * tf)
            put(
                '/acm/coil_sense',
                t_log,
                types['acm_msgs/msg/CoilSense'](
                    header=b.header(e_ns, 'amplifier'),
                    start_time_ns=s_ns,
                    sample_rate_hz=cfg.force_rate_hz,
                    sequence=seq,
                    state=0 if enable else 1,
                    supply_voltage_v=13.5,
                    carrier_frequency_hz=0.0,
                    voltage_1_v=v,
                    voltage_2_v=-v,
                    current_1_a=np.abs(v) / 6,
                    current_2_a=np.abs(v) / 6,
                ),
            )
            put(
                '/lab/transmitted_force',
                t_log,
                b.signal(
                    e_ns,
                    s_ns,
                    cfg.force_rate_hz,
                    seq,
                    'transmitted_force',
                    'N',
                    force,
                    'load_cell',
                ),
            )
            put(
                '/lab/engine_force',
                t_log,
                b.signal(
                    e_ns, s_ns, cfg.force_rate_hz, seq, 'engine_force', 'N', 3 * force, 'engine'
                ),
            )
            put(
                '/lab/runner_displacement',
                t_log,
                b.signal(
                    e_ns,
                    s_ns,
                    cfg.force_rate_hz,
                    seq,
                    'runner_displacement',
                    'm',
                    force * 1e-6,
                    'runner',
                ),
            )
            put(
                '/sim/block_done',
                t_log,
                types['acm_msgs/msg/BlockDone'](
                    header=b.header(e_ns),
                    node='/mount_sim',
                    block_end_ns=e_ns,
                    sequence=seq,
                    topics=['/lab/transmitted_force'],
                    published=np.array([seq], np.uint64),
                ),
            )
            if k % 10 == 9:
                kv = types['diagnostic_msgs/msg/KeyValue'](key='blocks', value=str(seq))
                put(
                    '/diagnostics',
                    t_log,
                    types['diagnostic_msgs/msg/DiagnosticArray'](
                        header=b.header(e_ns),
                        status=[
                            types['diagnostic_msgs/msg/DiagnosticStatus'](
                                level=0,
                                name='/mount_sim',
                                message='running',
                                hardware_id='synth',
                                values=[kv],
                            )
                        ],
                    ),
                )
    finally:
        sink.close()
    return counts


def main(args: list[str] | None = None) -> int:
    """``python -m acm_bag.synth OUT [options]``."""
    argv = list(sys.argv[1:] if args is None else args)
    p = argparse.ArgumentParser(
        prog='python -m acm_bag.synth', description='Write a synthetic bag of the ACM graph.'
    )
    p.add_argument('out', type=Path)
    p.add_argument('--duration', type=float, default=20.0, metavar='S')
    p.add_argument(
        '--rpm',
        default='750',
        metavar='A[:B]',
        help='crank speed, or a linear run-up from A to B [rev/min]',
    )
    p.add_argument(
        '--on-at',
        type=float,
        default=10.0,
        metavar='S',
        help='ACM switched on at S seconds (negative: never)',
    )
    p.add_argument('--reduction-db', type=float, default=20.0, metavar='DB')
    p.add_argument('--amplitude', type=float, default=60.0, metavar='N')
    p.add_argument('--noise', type=float, default=0.5, metavar='N')
    p.add_argument('--vehicle-only', action='store_true')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    p.add_argument('--seed', type=int, default=1)
    ns = p.parse_args(argv)
    try:
        a, _, b = ns.rpm.partition(':')
        rpm0 = float(a)
        rpm1 = float(b) if b else rpm0
    except ValueError:
        print(f'synth: --rpm {ns.rpm!r} is not A or A:B', file=sys.stderr)
        return 2
    cfg = SynthSettings(
        duration_s=ns.duration,
        rpm_start=rpm0,
        rpm_end=rpm1,
        on_at_s=ns.on_at if ns.on_at >= 0 else None,
        reduction_db=ns.reduction_db,
        force_amplitude_n=ns.amplitude,
        noise_n=ns.noise,
        vehicle_only=ns.vehicle_only,
        seed=ns.seed,
    )
    try:
        counts = write_synthetic_bag(ns.out, cfg, storage=ns.storage)
    except BagError as exc:
        print(f'synth: {exc}', file=sys.stderr)
        return 2
    print(f'synth: {ns.out}: {sum(counts.values())} messages on {len(counts)} topics')
    return 0


if __name__ == '__main__':
    sys.exit(main())
