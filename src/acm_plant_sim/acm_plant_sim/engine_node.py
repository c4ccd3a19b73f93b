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
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from acm_graph import diagnostics, qos
from acm_graph.msg_arrays import f64, i64
from acm_graph.node_main import run_node
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockSync
from acm_graph.time_source import TimeSource
from acm_model.errors import ParameterError
from acm_model.settings import setting
from acm_msgs.msg import EngineState, PulseTrain, SampledSignal
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
from acm_plant_sim.time_source_node import TimeSourceSettings, run_time_source

__all__ = ['MountOutputSettings', 'TimeSourceSettings', 'main']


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

    @property
    def end_ns(self) -> int | None:
        """Sim time at which to stop [ns] (None: until interrupted)."""
        return round(self.tcfg.duration_s * 1e9) if self.tcfg.duration_s > 0 else None

    @property
    def time_ns(self) -> int:
        """Sim time simulated so far [ns]."""
        return self.sim.time_ns

    def describe(self) -> str:
        """What it runs, for the start line of the log."""
        return f'scenario {self.ecfg.scenario}'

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


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_plant_sim engine_sim``."""
    return run_node('engine_sim', EngineSimNode, args=args, run=run_time_source)


if __name__ == '__main__':
    sys.exit(main())
