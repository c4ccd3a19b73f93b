"""``estimator``: the sensorless firing-harmonic estimator as a ROS node.

Subscribes ``/engine/cas``, ``/engine/cam`` and ``/vehicle/engine_state`` only
(never ``/lab/*``: the sensorless rule); publishes ``/acm/harmonic`` (the
chassis-force harmonics to cancel, through the gain map), ``/engine/crank_state``
(the decoded crankshaft as a sensor_msgs/JointState) and ``/diagnostics``. The
method lives in :mod:`acm_estimator.core`; this module only converts messages.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from importlib import resources

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from acm_estimator.core.decoder import Status
from acm_estimator.core.errors import EstimatorError
from acm_estimator.core.estimator import Estimator, HarmonicResult, pulse_block_problem
from acm_estimator.core.gain_map import load_gain_map
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import load_tooth_table, save_tooth_table
from acm_graph import diagnostics, qos
from acm_graph.node_main import run_node
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockGate, BlockSync, ParticipantSettings, is_read
from acm_model.errors import ParameterError
from acm_model.settings import setting
from acm_msgs.msg import EngineState, HarmonicEstimate, PulseTrain

__all__ = ['default_gain_map_file', 'main']


def default_gain_map_file() -> str:
    """The gain map shipped with the package (pre-built from the simulator's lab bags)."""
    return str(resources.files('acm_estimator') / 'data' / 'gain_map.yaml')


@dataclass(frozen=True)
class NodeSettings:
    """ROS-side settings of the estimator (beside :class:`EstimatorSettings`)."""

    gain_map_file: str = setting(
        'default',
        unit='',
        description="gain map YAML; 'default': the shipped map; '': none (force fields NaN)",
    )
    gain_map_scale: float = setting(
        1.0,
        unit='1',
        low=-10.0,
        high=10.0,
        description='signed factor on the gain map: this mount moves that many times the '
        "map's mount (lever-arm ratio on the roll axis; -0.857: a rear mount 0.30 m behind "
        'it); not 0',
    )
    tooth_table_file: str = setting(
        '', unit='', description='tooth-pitch error table to load at start ("" for none)'
    )
    learned_table_out: str = setting(
        '', unit='', description='file to write each tooth table learned in a fuel cut ("": no)'
    )
    publish: str = setting(
        'every_block',
        unit='',
        choices=('every_block', 'every_window'),
        description='every_block: one estimate per block, the newest window re-referenced to '
        'the block end (fresh crank angle); every_window: one per analysis window (180 deg)',
    )
    max_age_s: float = setting(
        0.1,
        unit='s',
        low=0.0,
        high=10.0,
        description='every_block: newest window older than this gives an invalid estimate',
    )

    def validate(self) -> None:
        if self.gain_map_scale == 0.0:
            raise ParameterError('gain_map_scale = 0.0: a mount that does not move has no force')


def _stamp(header, t_ns: int) -> None:
    header.stamp.sec = int(t_ns // 1_000_000_000)
    header.stamp.nanosec = int(t_ns % 1_000_000_000)


class EstimatorNode(Node):
    """Thin ROS shell around :class:`Estimator`."""

    def __init__(self) -> None:
        super().__init__('estimator')
        declare_settings(self, EstimatorSettings)
        declare_settings(self, NodeSettings)
        declare_settings(self, ParticipantSettings)
        self.cfg = read_settings(self, EstimatorSettings)
        self.ncfg = read_settings(self, NodeSettings)
        self.pcfg = read_settings(self, ParticipantSettings)
        check_overrides(self)
        map_file = self.ncfg.gain_map_file
        if map_file == 'default':
            map_file = default_gain_map_file()
        gain_map = load_gain_map(map_file) if map_file else None
        if gain_map is not None and self.ncfg.gain_map_scale != 1.0:
            gain_map = replace(gain_map, gain=gain_map.gain * self.ncfg.gain_map_scale)
        table = (
            load_tooth_table(self.ncfg.tooth_table_file) if self.ncfg.tooth_table_file else None
        )
        self.core = Estimator(self.cfg, gain_map=gain_map, tooth_table=table)
        t = qos.TOPICS
        self.pub_h = self.create_publisher(HarmonicEstimate, t['harmonic'], qos.DATA)
        self.pub_js = self.create_publisher(JointState, t['crank_state'], qos.DATA)
        self.sync = BlockSync(
            self,
            outputs=[t['harmonic'], t['crank_state']],
            inputs={t['cas']: 0, t['cam']: 0, t['engine_state']: 0},
        )
        self.gate = BlockGate(self, self.sync, process=self._process, settings=self.pcfg)
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id='acm_estimator')
        self.gate.diagnostics = self.diag  # says there too what it waits for
        self._cas: dict[int, PulseTrain] = {}
        self._cam: dict[int, PulseTrain] = {}
        self._load = math.nan
        self._fuel_cut = False
        self.bad_blocks = 0
        self.refused_messages: dict[str, int] = {}
        self._cas_end: int | None = None
        self._submitted: set[int] = set()  # wall time: CAS blocks already due (window ends)
        self._cam_end: int | None = None
        self.blocks = 0
        self.published = 0
        self.valid_published = 0
        self._tables_saved = 0
        self._last_status = Status.NO_SIGNAL
        self.create_subscription(PulseTrain, t['cas'], self._on_cas, qos.DATA)
        self.create_subscription(PulseTrain, t['cam'], self._on_cam, qos.DATA)
        self.create_subscription(EngineState, t['engine_state'], self._on_state, qos.DATA)
        self.sync.start_hello(ready=lambda: self.count_publishers(t['cas']) > 0)
        self.get_logger().info(
            f'estimator ready: orders {list(self.cfg.orders)}, gain map '
            f'{map_file or "none"}, tooth table {self.ncfg.tooth_table_file or "none"}'
        )

    # -- inputs ----------------------------------------------------------------
    def _on_cas(self, msg: PulseTrain) -> None:
        self.sync.received(qos.TOPICS['cas'])
        start, end = int(msg.window_start_ns), int(msg.window_end_ns)
        problem = pulse_block_problem(
            start, end, len(msg.edge_time_ns), previous_end_ns=self._cas_end
        )
        if problem:
            self._refuse('cas', problem)
            return
        self._cas_end = end
        self._cas[end] = msg
        if self.pcfg.sync_blocks:
            self.gate.submit(start, end)  # the gate waits for the block's cam and state
        else:
            self._submit_wall(end)

    def _on_cam(self, msg: PulseTrain) -> None:
        self.sync.received(qos.TOPICS['cam'])
        start, end = int(msg.window_start_ns), int(msg.window_end_ns)
        problem = pulse_block_problem(
            start, end, len(msg.edge_time_ns), previous_end_ns=self._cam_end
        )
        if problem:
            self._refuse('cam', problem)
            return
        self._cam_end = end
        self._cam[end] = msg
        if self.pcfg.sync_blocks:
            self.gate.poll()
        else:
            self._submit_wall(end)

    def _submit_wall(self, end_ns: int) -> None:
        """Wall time: a CAS block is due once the cam block of the same window is in too.

        Nobody waits on the wall clock, but the two sensors' blocks of one window come
        from the same capture (ECU or replay) one after the other: taking the CAS block
        alone would miss the cam edge its window holds. A CAS block whose cam block has
        not come by the time the next CAS block arrives goes without it (a lost cam
        block costs one block of delay, never a stall).
        """
        for end in sorted(k for k in self._cas if k not in self._submitted):
            if end > end_ns:
                break
            if end not in self._cam and end == self._cas_end:
                break  # the newest CAS block: its cam block may still come
            self._submitted.add(end)
            self.gate.submit(int(self._cas[end].window_start_ns), end)
        self._submitted.intersection_update(self._cas)

    def _refuse(self, stream: str, problem: str) -> None:
        self.refused_messages[stream] = self.refused_messages.get(stream, 0) + 1
        self.get_logger().warn(
            f'/engine/{stream} message refused: {problem}', throttle_duration_sec=5.0
        )

    def _on_state(self, msg: EngineState) -> None:
        self.sync.received(qos.TOPICS['engine_state'])
        self._load = float(msg.load)
        self._fuel_cut = bool(msg.fuel_cut)
        self.gate.poll()

    # -- one block -------------------------------------------------------------
    def _process(self, start_ns: int, end_ns: int) -> None:
        cas = self._cas.pop(end_ns, None)
        cam = self._cam.pop(end_ns, None)
        for old in [k for k in self._cam if k < end_ns]:
            del self._cam[old]
        self.blocks += 1
        cas_edges = np.asarray(cas.edge_time_ns, dtype=np.int64) if cas else np.zeros(0, np.int64)
        cam_edges = np.asarray(cam.edge_time_ns, dtype=np.int64) if cam else np.zeros(0, np.int64)
        if cas is None or cam is None:
            self.bad_blocks += 1
        learned_before = self.core.tables_learned
        results = self.core.process_block(
            cas_edges, cam_edges, start_ns, end_ns, load=self._load, fuel_cut=self._fuel_cut
        )
        if self.ncfg.publish == 'every_block':
            results = [self.core.latest_at(end_ns, max_age_s=self.ncfg.max_age_s)]
        for r in results:
            self.pub_h.publish(self._to_msg(r))
            self.sync.published(qos.TOPICS['harmonic'])
            self.published += 1
            self.valid_published += int(r.valid)
            self._last_status = r.status
        if not results:
            self._last_status = self.core.status
        if is_read(self.pub_js):  # the crank decoding, for views and load-cell controllers
            self._publish_crank_state(end_ns)
        if self.core.tables_learned > learned_before and self.ncfg.learned_table_out:
            save_tooth_table(self.core.tooth_table, self.ncfg.learned_table_out)
            self._tables_saved += 1
            self.get_logger().info(
                f'tooth table learned and saved to {self.ncfg.learned_table_out}'
            )
        if self.blocks % self.pcfg.diagnostics_period_blocks == 0:
            self._publish_diagnostics(end_ns)

    def _publish_crank_state(self, end_ns: int) -> None:
        st = self.core.crank_state_at(end_ns)
        js = JointState(name=['crankshaft'])
        _stamp(js.header, end_ns)
        js.header.frame_id = 'engine'
        js.position = [float(st.angle_rad) if st.valid else math.nan]
        js.velocity = [float(st.speed_rad_s) if st.valid else math.nan]
        js.effort = [math.nan]
        self.pub_js.publish(js)
        self.sync.published(qos.TOPICS['crank_state'])

    def _to_msg(self, r: HarmonicResult) -> HarmonicEstimate:
        m = HarmonicEstimate(
            valid=bool(r.valid),
            status=int(r.status),
            crank_angle_rad=float(r.crank_angle_rad),
            engine_speed_rad_s=float(r.speed_rad_s),
            engine_speed_rpm=float(r.speed_rpm),
            load=float(r.load),
            window_s=float(r.window_s),
            order=[float(v) for v in r.orders],
            frequency_hz=[float(v) for v in r.frequency_hz],
            amplitude_n=[float(v) for v in r.amplitude_n],
            phase_rad=[float(v) for v in r.phase_rad],
            speed_amplitude_rad_s=[float(v) for v in r.speed_amplitude_rad_s],
            speed_phase_rad=[float(v) for v in r.speed_phase_rad],
            quality=[float(v) for v in r.quality],
        )
        if m.valid and not all(math.isfinite(a) for a in m.amplitude_n):
            # Without a gain map there is no force to cancel: not usable downstream.
            m.valid = False
            m.status = HarmonicEstimate.STATUS_OUTSIDE_MAP
        _stamp(m.header, r.stamp_ns)
        m.header.frame_id = 'engine'
        return m

    def _publish_diagnostics(self, t_ns: int) -> None:
        status = Status(self._last_status)
        level = diagnostics.OK if status == Status.OK else diagnostics.WARN
        faults = self.core.fault_counts
        values = {
            'status': status.name,
            'blocks': self.blocks,
            'estimates_published': self.published,
            'valid_estimates': self.valid_published,
            'blocks_missing_cas_or_cam': self.bad_blocks,
            'refused_messages': ' '.join(
                f'{k}:{v}' for k, v in sorted(self.refused_messages.items())
            )
            or '0',
            'tooth_tables_learned': self.core.tables_learned,
            'deadline_misses': self.gate.deadline_misses,
        }
        values.update({f'fault_{k}': v for k, v in faults.items()})
        self.diag.publish(level, f'estimator {status.name}', values, stamp_ns=t_ns)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_estimator estimator``."""
    return run_node('estimator', EstimatorNode, args=args, config_errors=(EstimatorError,))


if __name__ == '__main__':
    sys.exit(main())
