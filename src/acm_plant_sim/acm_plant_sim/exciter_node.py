"""``exciter_sim``: the exciter rig of the paper's Fig. 17 and the graph's time source.

Instead of an engine, a hydraulic exciter moves the engine side of the mount in a
stepped sine (:mod:`acm_plant_sim.core.exciter`): each block (10 ms by default) it
publishes ``lab/engine_displacement`` (mount_sim's input, its chassis fixed as on the
rig) and, in place of the estimator, the rig's reference on ``acm/harmonic``: the
passive chassis force of that displacement on the datasheet mount, on a virtual crank
whose order 2 is the excitation. The controller cancels it as it would the engine's
firing harmonic, without a load cell; ``/lab/transmitted_force`` is the rig's force
transducer. With ``sweeps: 2`` the frequencies run twice, for the ACM off and then on
(the controller's ``enable_at_s`` at the sweep's length, which the start line of the log
gives): ``acm-report`` reads the dynamic stiffness of both from the bag.

Time, participants and the block protocol as engine_sim (:mod:`acm_plant_sim.time_source_node`);
``duration_s: 0`` runs the whole program.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from acm_graph import diagnostics, qos
from acm_graph.msg_arrays import f64
from acm_graph.node_main import run_node
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockSync
from acm_graph.time_source import TimeSource
from acm_model.errors import ParameterError
from acm_model.params import load_mount_params
from acm_msgs.msg import HarmonicEstimate, SampledSignal
from acm_plant_sim.core.exciter import ORDER, ExciterProgram, ExciterSettings
from acm_plant_sim.time_source_node import TimeSourceSettings, run_time_source

__all__ = ['RATE_HZ', 'main']

RATE_HZ = 20000.0
"""Sample rate of the displacement [Hz] (engine_sim's default)."""


def _to_time(msg_stamp, t_ns: int) -> None:
    msg_stamp.sec = int(t_ns // 1_000_000_000)
    msg_stamp.nanosec = int(t_ns % 1_000_000_000)


class ExciterSimNode(Node):
    """Thin ROS shell around :class:`ExciterProgram`, and the time source."""

    def __init__(self) -> None:
        super().__init__('exciter_sim')
        declare_settings(self, ExciterSettings)
        declare_settings(self, TimeSourceSettings)
        self.xcfg = read_settings(self, ExciterSettings)
        self.tcfg = read_settings(self, TimeSourceSettings)
        check_overrides(self)
        self.program = ExciterProgram(self.xcfg)
        self.block_ns = round(self.tcfg.block_s * 1e9)
        period_ns = 1e9 / RATE_HZ
        if self.block_ns % round(period_ns):
            raise ParameterError(
                f'block_s = {self.tcfg.block_s:g} is not a whole number of the '
                f'displacement samples ({RATE_HZ:g} Hz)'
            )
        self._samples = self.block_ns // round(period_ns)
        self._model = load_mount_params()  # the rig's belief: the datasheet mount (Table 2)
        length_ns = round(self.program.length_s * 1e9)
        cut_ns = round(self.tcfg.duration_s * 1e9)
        self.end_ns = min(length_ns, cut_ns) if cut_ns > 0 else length_ns
        self.time_ns = 0
        self.sequence = 0
        self.late_blocks = 0
        self.last_late: list[str] = []
        t = qos.TOPICS
        self.topics = (t['engine_displacement'], t['harmonic'])
        self.pub_x = self.create_publisher(SampledSignal, self.topics[0], qos.DATA)
        self.pub_h = self.create_publisher(HarmonicEstimate, self.topics[1], qos.DATA)
        self.clock_pub = self.create_publisher(Clock, t['clock'], qos.CLOCK)
        self.sync = BlockSync(self, outputs=list(self.topics), inputs={})
        self.source = TimeSource(
            self.sync,
            participants=self.tcfg.participants,
            block_timeout_s=self.tcfg.block_timeout_s,
            drop_after_misses=self.tcfg.drop_after_misses,
        )
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id='exciter_sim')

    def describe(self) -> str:
        """What it runs, for the start line of the log."""
        x = self.xcfg
        freqs = ', '.join(f'{f:g}' for f in x.frequencies_hz)
        second = (
            f'; ACM off in the first sweep, on from {self.program.sweep_s:g} s (the '
            "controller's enable_at_s)"
            if x.sweeps == 2
            else ''
        )
        return (
            f'exciter stepped sine {x.amplitude_m * 1e3:g} mm at [{freqs}] Hz, '
            f'{x.dwell_s:g} s each, {x.sweeps} sweep(s) of {self.program.sweep_s:g} s{second}'
        )

    # -- one block -------------------------------------------------------------
    def publish_block(self, t_offset_ns: int) -> int:
        """Publish the next block's displacement and reference; its end on the graph clock."""
        t0 = self.time_ns
        t1 = t0 + self.block_ns
        self.sequence += 1
        ts = (t0 + (1e9 / RATE_HZ) * np.arange(self._samples)) * 1e-9
        x = SampledSignal(
            start_time_ns=t0 + t_offset_ns,
            sample_rate_hz=RATE_HZ,
            sequence=self.sequence,
            quantity='engine_displacement',
            unit='m',
            data=f64(self.program.displacement(ts)),
        )
        _to_time(x.header.stamp, t1 + t_offset_ns)
        x.header.frame_id = 'exciter'
        self.pub_x.publish(x)
        self.sync.published(self.topics[0])
        theta, speed, f_hz, amp, phase = self.program.reference(self._model, t1)
        h = HarmonicEstimate(
            valid=True,
            status=HarmonicEstimate.STATUS_OK,
            crank_angle_rad=theta,
            engine_speed_rad_s=speed,
            engine_speed_rpm=speed * 60.0 / (2.0 * math.pi),
            load=float('nan'),
            window_s=self.tcfg.block_s,
            order=[ORDER],
            frequency_hz=[f_hz],
            amplitude_n=[amp],
            phase_rad=[phase],
            speed_amplitude_rad_s=[],  # (a steady virtual crank: no speed ripple)
            speed_phase_rad=[],
            quality=[1.0],
        )
        _to_time(h.header.stamp, t1 + t_offset_ns)
        h.header.frame_id = 'exciter'
        self.pub_h.publish(h)
        self.sync.published(self.topics[1])
        self.time_ns = t1
        return t1 + t_offset_ns

    def publish_clock(self, t_ns: int) -> None:
        c = Clock()
        _to_time(c.clock, t_ns)
        self.clock_pub.publish(c)

    def publish_diagnostics(self, t_ns: int) -> None:
        level = diagnostics.WARN if self.source.deadline_misses else diagnostics.OK
        sweep, f_hz, _ = self.program.step_at(t_ns * 1e-9)
        self.diag.publish(
            level,
            'running',
            {
                'blocks': self.sequence,
                'sim_time_s': f'{t_ns * 1e-9:.3f}',
                'deadline_misses': self.source.deadline_misses,
                'last_late_participants': ' '.join(self.last_late),
                'frequency_hz': f'{f_hz:g}',
                'sweep': sweep + 1,
            },
            stamp_ns=t_ns,
        )


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_plant_sim exciter_sim``."""
    return run_node('exciter_sim', ExciterSimNode, args=args, run=run_time_source)


if __name__ == '__main__':
    sys.exit(main())
