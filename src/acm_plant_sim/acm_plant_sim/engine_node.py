"""``engine_sim``: the simulated engine and the graph's time source, as a ROS node.

Each block (10 ms by default) it simulates the engine (:mod:`acm_plant_sim.core.engine`)
and publishes ``/engine/cas`` and ``/engine/cam`` (edge times of the 60-2 crank
wheel and the cam), ``/lab/engine_displacement`` (the engine-side mount motion,
the paper's exciter input) and ``/vehicle/engine_state``. In sim time it then
publishes its ``BlockDone`` and ``/clock`` and waits for the participants of
the block protocol (:mod:`acm_graph.sim_sync`), one block behind
(``lead_blocks``): it publishes block k+1 once every participant has answered
block k-1, so the engine and the estimator work on the next block while the
mount and the controller finish this one. Each participant's inputs still gate
its blocks, so the graph runs as fast as its nodes allow and deterministically. With
``real_time: true`` the same blocks are paced to the wall clock instead.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from acm_graph import diagnostics, qos
from acm_graph.msg_arrays import f64, i64
from acm_graph.node_main import run_node, stop_requested
from acm_graph.node_main import spin_once as _spin_once
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockSync
from acm_graph.time_source import TimeSource
from acm_model.errors import ParameterError
from acm_model.settings import setting
from acm_msgs.msg import EngineState, PulseTrain, SampledSignal
from acm_plant_sim.core import kernels
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator

__all__ = ['main']


@dataclass(frozen=True)
class TimeSourceSettings:
    """How engine_sim drives time (beside the engine's own :class:`EngineSettings`)."""

    block_s: float = setting(
        0.01,
        unit='s',
        low=0.001,
        high=0.1,
        description='block length: the time advanced per step of the graph',
    )
    duration_s: float = setting(
        0.0,
        unit='s',
        low=0.0,
        high=1.0e6,
        description='simulated time to run, then stop (0: run until interrupted)',
    )
    real_time: bool = setting(
        False, unit='', description='pace blocks to the wall clock instead of sim time'
    )
    rate_factor: float = setting(
        1.0,
        unit='1',
        low=0.01,
        high=100.0,
        description='in real_time mode, sim seconds per wall second',
    )
    participants: tuple = setting(
        ('auto',),
        unit='',
        description='node names the sim-time source waits for each block; '
        "['auto']: every node of the block protocol found within 5 s of the start (and on "
        "while more appear); ['']: nobody",
    )
    block_timeout_s: float = setting(
        2.0,
        unit='s',
        low=0.01,
        high=60.0,
        description='wall-clock wait for the participants of a block before going on',
    )
    startup_timeout_s: float = setting(
        30.0,
        unit='s',
        low=0.0,
        high=600.0,
        description='wall-clock wait for every participant to appear before the first block',
    )
    settle_s: float = setting(
        0.5,
        unit='s',
        low=0.0,
        high=10.0,
        description='extra wall-clock wait after all participants appeared (DDS matching)',
    )
    lead_blocks: int = setting(
        1,
        unit='1',
        low=0,
        high=1,
        description='blocks the time source runs ahead of its slowest participant: 1 lets '
        'the engine and the estimator compute the next block while the mount and the '
        'controller finish this one (their inputs still gate each block: the same results); '
        '0 waits for every block before the next',
    )
    drop_after_misses: int = setting(
        3,
        unit='1',
        low=1,
        high=1000,
        description='consecutive misses after which a participant is no longer waited for',
    )
    exit_when_done: bool = setting(
        True, unit='', description='exit (code 0) when duration_s has been simulated'
    )
    diagnostics_period_blocks: int = setting(
        10, unit='1', low=1, high=10000, description='publish /diagnostics every this many blocks'
    )

    def validate(self) -> None:
        ns = self.block_s * 1e9
        if abs(ns - round(ns)) > 1e-3:
            raise ParameterError(f'block_s = {self.block_s!r} is not a whole number of ns')


@dataclass(frozen=True)
class MountOutputSettings:
    """Which mounts engine_sim shakes: the engine-side displacement published for each.

    The engine rolls about its torque-roll axis; the roll-front mount (the engine model's, at
    ``mount_lever_arm_m``) moves ``x = -lever phi``. Another mount on the same axis moves
    ``ratio * x``: its lever arm over the front one's, negative on the other side of the axis
    (a rear mount 0.30 m behind it: -0.30 / 0.35 = -0.857).
    """

    mount_namespaces: tuple = setting(
        ('',),
        unit='',
        description="namespace of each mount's ACM ('' the root: lab/engine_displacement; "
        "'/front': /front/lab/engine_displacement)",
    )
    mount_displacement_ratios: tuple = setting(
        (1.0,),
        unit='1',
        description="each mount's displacement over the roll-front mount's, one per namespace "
        '(signed lever-arm ratio; nonzero, within -10 .. 10)',
    )

    def validate(self) -> None:
        names, ratios = self.mount_namespaces, self.mount_displacement_ratios
        if not names:
            raise ParameterError('mount_namespaces: at least one mount')
        if len(ratios) != len(names):
            raise ParameterError(
                f'mount_displacement_ratios has {len(ratios)} entries for '
                f'{len(names)} mount_namespaces'
            )
        if len(set(names)) != len(names):
            raise ParameterError(f'mount_namespaces {list(names)!r}: a namespace twice')
        for n in names:
            if n and not qos.is_namespace(n):
                raise ParameterError(
                    f"mount_namespaces: {n!r} is not a namespace ('' or /name, e.g. /front)"
                )
        for r in ratios:
            if (
                isinstance(r, bool)
                or not isinstance(r, int | float)
                or not (math.isfinite(r) and r != 0.0 and abs(r) <= 10.0)
            ):
                raise ParameterError(
                    f'mount_displacement_ratios: {r!r} must be nonzero, within -10 .. 10'
                )


def _to_time(msg_stamp, t_ns: int) -> None:
    msg_stamp.sec = int(t_ns // 1_000_000_000)
    msg_stamp.nanosec = int(t_ns % 1_000_000_000)


class EngineSimNode(Node):
    """Thin ROS shell around :class:`EngineSimulator`, and the time source."""

    def __init__(self) -> None:
        super().__init__('engine_sim')
        declare_settings(self, EngineSettings)
        declare_settings(self, TimeSourceSettings)
        declare_settings(self, MountOutputSettings)
        self.ecfg = read_settings(self, EngineSettings)
        self.tcfg = read_settings(self, TimeSourceSettings)
        self.mcfg = read_settings(self, MountOutputSettings)
        check_overrides(self)
        self.block_ns = round(self.tcfg.block_s * 1e9)
        self.sim = EngineSimulator(self.ecfg)
        t = qos.TOPICS
        self.pubs = {
            'cas': self.create_publisher(PulseTrain, t['cas'], qos.DATA),
            'cam': self.create_publisher(PulseTrain, t['cam'], qos.DATA),
            'engine_state': self.create_publisher(EngineState, t['engine_state'], qos.DATA),
        }
        # One displacement per mount: (topic, ratio, frame, publisher).
        self.mounts = []
        for ns, ratio in zip(
            self.mcfg.mount_namespaces, self.mcfg.mount_displacement_ratios, strict=True
        ):
            topic = f'{ns}/{t["engine_displacement"]}' if ns else t['engine_displacement']
            frame = f'{ns.strip("/").replace("/", "_")}_mount' if ns else 'roll_front_mount'
            pub = self.create_publisher(SampledSignal, topic, qos.DATA)
            self.mounts.append((topic, float(ratio), frame, pub))
        self.clock_pub = self.create_publisher(Clock, t['clock'], qos.CLOCK)
        outputs = [t['cas'], t['cam'], *(m[0] for m in self.mounts), t['engine_state']]
        self.sync = BlockSync(self, outputs=outputs, inputs={})
        self.source = TimeSource(
            self.sync,
            participants=self.tcfg.participants,
            block_timeout_s=self.tcfg.block_timeout_s,
            drop_after_misses=self.tcfg.drop_after_misses,
        )
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id='engine_sim')
        self.sequence = 0
        self.late_blocks = 0
        self.last_late: list[str] = []

    # -- one block -------------------------------------------------------------
    def publish_block(self, t_offset_ns: int) -> int:
        """Simulate and publish the next block; return its end time on the graph clock."""
        blk = self.sim.advance(self.sim.time_ns + self.block_ns)
        self.sequence += 1
        start = blk.t_start_ns + t_offset_ns
        end = blk.t_end_ns + t_offset_ns
        for key, sensor, edges in (
            ('cas', PulseTrain.SENSOR_CAS, blk.cas_edge_ns),
            ('cam', PulseTrain.SENSOR_CAM, blk.cam_edge_ns),
        ):
            m = PulseTrain(
                sensor=sensor,
                timer_resolution_ns=int(self.ecfg.timer_resolution_ns),
                window_start_ns=start,
                window_end_ns=end,
                sequence=self.sequence,
                edge_time_ns=i64(edges + t_offset_ns),
            )
            if sensor == PulseTrain.SENSOR_CAS:
                m.teeth_per_rev = int(self.sim.wheel.teeth_per_rev)
                m.missing_teeth = int(self.sim.wheel.missing_teeth)
            _to_time(m.header.stamp, end)
            m.header.frame_id = 'crank_wheel' if key == 'cas' else 'camshaft'
            self.pubs[key].publish(m)
            self.sync.published(qos.TOPICS[key])
        for topic, ratio, frame, pub in self.mounts:
            data = blk.displacement_m if ratio == 1.0 else ratio * np.asarray(blk.displacement_m)
            x = SampledSignal(
                start_time_ns=blk.displacement_start_ns + t_offset_ns,
                sample_rate_hz=float(blk.displacement_rate_hz),
                sequence=self.sequence,
                quantity='engine_displacement',
                unit='m',
                data=f64(data),
            )
            _to_time(x.header.stamp, end)
            x.header.frame_id = frame
            pub.publish(x)
            self.sync.published(topic)
        es = EngineState(
            load=float(blk.load),
            throttle=float('nan'),
            gear=int(blk.gear),
            coolant_temperature_k=float(blk.coolant_temperature_k),
            engine_speed_rpm=float(blk.mean_speed_rpm),
            fuel_cut=bool(blk.fuel_cut),
        )
        _to_time(es.header.stamp, end)
        es.header.frame_id = 'ecu'
        self.pubs['engine_state'].publish(es)
        self.sync.published(qos.TOPICS['engine_state'])
        return end

    def publish_clock(self, t_ns: int) -> None:
        c = Clock()
        _to_time(c.clock, t_ns)
        self.clock_pub.publish(c)

    def publish_diagnostics(self, t_ns: int) -> None:
        level = diagnostics.WARN if self.source.deadline_misses else diagnostics.OK
        self.diag.publish(
            level,
            'running',
            {
                'blocks': self.sequence,
                'sim_time_s': f'{t_ns * 1e-9:.3f}',
                'deadline_misses': self.source.deadline_misses,
                'last_late_participants': ' '.join(self.last_late),
                'scenario': self.ecfg.scenario,
            },
            stamp_ns=t_ns,
        )


def _run(node: EngineSimNode, executor) -> None:
    cfg = node.tcfg
    end_ns = round(cfg.duration_s * 1e9) if cfg.duration_s > 0 else None

    def spin_once(timeout_s: float) -> None:
        _spin_once(executor, timeout_s)

    if cfg.real_time:
        offset = (node.get_clock().now().nanoseconds // node.block_ns) * node.block_ns
        wall0 = time.monotonic()
        while not stop_requested() and (end_ns is None or node.sim.time_ns < end_ns):
            t_end = node.publish_block(offset)
            node.sync.done(t_end)
            due = wall0 + (t_end - offset) * 1e-9 / cfg.rate_factor
            while not stop_requested() and time.monotonic() < due:
                spin_once(max(0.0, min(0.005, due - time.monotonic())))
            if node.sequence % cfg.diagnostics_period_blocks == 0:
                node.publish_diagnostics(t_end)
        return

    node.publish_clock(0)
    missing = node.source.wait_startup(
        spin_once, timeout_s=cfg.startup_timeout_s, settle_s=cfg.settle_s
    )
    if missing:
        node.get_logger().warn(
            f'starting without participants {missing}: no hello within {cfg.startup_timeout_s:g} s'
        )
    node.get_logger().info(
        f'engine_sim: scenario {node.ecfg.scenario}, blocks of {cfg.block_s * 1e3:g} ms, '
        f'waiting for {list(node.source.participants) or "nobody"}; {kernels.status()}'
    )

    def wait_for(t_wait: int) -> None:
        late = node.source.wait_block(t_wait, spin_once)
        if late:
            node.late_blocks += 1
            node.last_late = late
            node.get_logger().warn(
                f'block ending {t_wait * 1e-9:.3f} s: no answer from {late}',
                throttle_duration_sec=2.0,
            )

    wall0 = time.monotonic()
    cpu0 = time.process_time()
    ahead: deque[int] = deque()  # blocks published and not yet answered by everybody
    while not stop_requested() and (end_ns is None or node.sim.time_ns < end_ns):
        t_end = node.publish_block(0)
        node.sync.done(t_end)
        node.publish_clock(t_end)
        ahead.append(t_end)
        if len(ahead) > cfg.lead_blocks:
            wait_for(ahead.popleft())
        if node.sequence % cfg.diagnostics_period_blocks == 0:
            node.publish_diagnostics(t_end)
    while ahead and not stop_requested():
        wait_for(ahead.popleft())
    wall = time.monotonic() - wall0
    cpu = time.process_time() - cpu0
    node.publish_diagnostics(node.sim.time_ns)
    node.get_logger().info(
        f'engine_sim: simulated {node.sim.time_ns * 1e-9:.3f} s in {wall:.3f} s wall '
        f'({node.sim.time_ns * 1e-9 / max(wall, 1e-9):.2f}x real time), '
        f'{node.source.deadline_misses} deadline misses, {cpu:.3f} s CPU'
    )


def _run_and_linger(node: EngineSimNode, executor) -> None:
    _run(node, executor)
    if not node.tcfg.exit_when_done:
        while not stop_requested():
            executor.spin_once(timeout_sec=0.1)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_plant_sim engine_sim``."""
    return run_node('engine_sim', EngineSimNode, args=args, run=_run_and_linger)


if __name__ == '__main__':
    sys.exit(main())
