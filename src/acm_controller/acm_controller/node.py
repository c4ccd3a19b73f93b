"""``controller`` and ``fxlms_controller``: the ACM controllers as ROS nodes.

``controller`` (sensorless, the paper's method) subscribes ``/acm/harmonic``
and, with ``runner_sensing``, the amplifier's own ``/acm/coil_sense`` (coil
voltages and currents, from which it senses the runner), never ``/lab/*``,
and publishes ``/acm/coil_command`` (the shaped coil currents for the window
ahead) and ``/diagnostics``. It is enabled and
disabled by its ``enable`` parameter, by ``/acm/enable`` (std_msgs/Bool) and
by the service ``acm/set_enabled`` (std_srvs/SetBool, in the node's namespace); the force ramps in
and out over ``ramp_s``, and a watchdog zeroes the currents when no valid
estimate is newer than ``watchdog_s``.

``fxlms_controller`` is the full-sensor peer a user would otherwise pick: it
adapts on the load cell (``/lab/transmitted_force``, the one node allowed to
read ``/lab/*``) with the reference built from ``/engine/crank_state``.

Each command window starts at the end of the block just processed (the next
block the amplifier integrates) and is ``window_s`` long, so windows overlap
and one late message does not starve the amplifier. In sim time the blocks
come from ``/clock``; in wall time from the estimator's crank state.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, replace

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from acm_controller.core import kernels
from acm_controller.core.controller import CommandWindow, Controller, ControllerSettings, Estimate
from acm_controller.core.controller_settings import MIN_WINDOW_BLOCKS
from acm_controller.core.errors import ControllerError
from acm_controller.core.fxlms import FxlmsController, FxlmsSettings
from acm_graph import diagnostics, qos
from acm_graph.msg_arrays import as_f64, f64, oversized
from acm_graph.node_main import run_node
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockGate, BlockSync, ParticipantSettings, tick
from acm_model.errors import ParameterError
from acm_model.settings import setting, settings_from_mapping, settings_to_dict
from acm_msgs.msg import CoilCommand, CoilSense, HarmonicEstimate, SampledSignal

__all__ = ['main', 'main_fxlms']

_MODES = {
    'shaped': CoilCommand.MODE_SHAPED,
    'naive': CoilCommand.MODE_NAIVE,
    'bias': CoilCommand.MODE_BIAS,
    'fxlms': CoilCommand.MODE_FXLMS,
    'flux': CoilCommand.MODE_FLUX,
}


def _stamp(header, t_ns: int) -> None:
    header.stamp.sec = int(t_ns // 1_000_000_000)
    header.stamp.nanosec = int(t_ns % 1_000_000_000)


def command_message(w: CommandWindow, *, now_ns: int, sequence: int) -> CoilCommand:
    """acm_msgs/CoilCommand of a core command window."""
    m = CoilCommand(
        start_time_ns=int(w.start_time_ns),
        sample_rate_hz=float(w.sample_rate_hz),
        sequence=sequence,
        enable=bool(w.enable),
        mode=_MODES.get(w.mode, CoilCommand.MODE_OFF),
        current_1_a=f64(w.current_1_a),
        current_2_a=f64(w.current_2_a),
        voltage_ff_1_v=f64(w.voltage_ff_1_v),
        voltage_ff_2_v=f64(w.voltage_ff_2_v),
        flux_1_wb=f64(w.flux_1_wb),
        flux_2_wb=f64(w.flux_2_wb),
        force_amplitude_n=float(w.force_amplitude_n),
        force_phase_rad=float(w.force_phase_rad),
        saturated=bool(w.saturated),
    )
    _stamp(m.header, now_ns)
    m.header.frame_id = 'acm_actuator'
    return m


class _CommandNode(Node):
    """What both controllers share: block clocking, enable inputs, command output."""

    settings_cls: type = ControllerSettings

    def __init__(self, name: str, inputs: dict[str, int]) -> None:
        super().__init__(name)
        declare_settings(self, self.settings_cls, read_only=False)
        declare_settings(self, ParticipantSettings)
        self.cfg = read_settings(self, self.settings_cls)
        self.pcfg = read_settings(self, ParticipantSettings)
        # The coils' own voltages and currents, for the runner sensing and for the coil
        # resistance the drives plan with (sensed_coil_planning; the batch loop feeds them
        # either way, and a warm coil needs more voltage whether the runner is sensed or not).
        planning = getattr(self.cfg, 'sensed_coil_planning', 'datasheet')
        self.takes_sense = bool(self.cfg.runner_sensing or planning != 'datasheet')
        if self.takes_sense:
            # The sense block comes from mount_sim (or the amplifier): it is waited for, so
            # every run sees the same inputs; sense_lag blocks after its own (1: the previous
            # block's, so that mount_sim and this node compute side by side).
            inputs = {**inputs, qos.TOPICS['coil_sense']: self.cfg.sense_lag}
        self._senses_before_ns = 0  # the sense blocks a command takes start before this [ns]
        t = qos.TOPICS
        self.pub = self.create_publisher(CoilCommand, t['coil_command'], qos.DATA)
        self.sync = BlockSync(self, outputs=[t['coil_command']], inputs=inputs)
        self.gate = BlockGate(
            self, self.sync, process=self._process, settings=self.pcfg, skip_stale=True
        )
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id=name)
        self.gate.diagnostics = self.diag  # says there too what it waits for
        self.sequence = 0
        self.saturated_windows = 0
        self.now_ns = 0
        self._last_tick: int | None = None
        self._pending_enable: list[tuple[bool, str]] = []
        self._window_tried_for_ns: int | None = None  # block length windows were fitted to
        self._last_block_ns: int | None = None  # the previous block's length [ns]
        self._state_said: tuple[bool, str] | None = None  # the output state last logged
        if self.pcfg.sync_blocks:
            self.create_subscription(ClockMsg, t['clock'], self._on_clock, qos.CLOCK)
        self.create_subscription(Bool, t['enable'], self._on_enable_topic, qos.DATA)
        self.create_service(SetBool, qos.ENABLE_SERVICE, self._on_enable_service)
        self._senses: list[CoilSense] = []
        self.refused_messages: dict[str, int] = {}
        self.sense_blocks_used = 0
        if self.takes_sense:
            self.create_subscription(CoilSense, t['coil_sense'], self._on_sense, qos.DATA)
        self.add_on_set_parameters_callback(self._on_parameters)

    # -- blocks ------------------------------------------------------------------
    def _on_clock(self, msg: ClockMsg) -> None:
        tick(self, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def _tick_from(self, t_ns: int) -> None:
        """Wall-time mode: a block ends at ``t_ns`` (from an input's stamp)."""
        if self._last_tick is None:
            self._last_tick = t_ns
        elif t_ns > self._last_tick:
            self.gate.submit(self._last_tick, t_ns)
            self._last_tick = t_ns

    def _process(self, start_ns: int, end_ns: int) -> None:
        self.now_ns = end_ns
        self._fit_window_to_block(end_ns - start_ns)
        for enabled, why in self._pending_enable:
            self.core.set_enabled(enabled, now_ns=end_ns, reason=why)
        self._pending_enable.clear()
        self._senses_before_ns = start_ns if self.cfg.sense_lag else end_ns
        self.consume_inputs(end_ns)
        w = self.core.command(end_ns, now_ns=end_ns)
        self.sequence += 1
        self.pub.publish(command_message(w, now_ns=end_ns, sequence=self.sequence))
        self.sync.published(qos.TOPICS['coil_command'])
        self.saturated_windows += int(w.saturated)
        self._say_state(w, end_ns)
        if self.sequence % self.pcfg.diagnostics_period_blocks == 0:
            self._publish_diagnostics(w)

    def _say_state(self, w: CommandWindow, end_ns: int) -> None:
        """One log line when the output's state changes (its reason, numbers aside)."""
        kind = (w.enable, re.sub(r'[0-9.]+', '#', w.reason))
        if kind != self._state_said:
            self._state_said = kind
            self.get_logger().info(
                f'{end_ns * 1e-9:.3f} s: output {"on" if w.enable else "off"}, {w.reason}'
            )

    def _fit_window_to_block(self, block_ns: int) -> None:
        """Command windows that outlast two blocks (blocks longer than the 10 ms default).

        Through the ``window_s`` parameter (so a parameter read shows it), with one log
        line (``ControllerSettings.window_for_block``). A block length counts once two
        blocks in a row have it: the gap a node sees after its own stop, or after /clock
        messages it lost, is not the time source's block (a controller resumed after 4.5 s
        took a 4480 ms and then a 150 ms gap for blocks, lengthened its windows to 0.375 s
        and fell behind the graph until the run ended without its current).
        """
        seen, self._last_block_ns = self._last_block_ns, block_ns
        if block_ns != seen:
            return
        window_s = self.cfg.window_for_block(block_ns)
        if window_s is None or block_ns == self._window_tried_for_ns:
            return  # (long enough, or refused for this block length: said once)
        self._window_tried_for_ns = block_ns
        old_s = self.cfg.window_s
        (result,) = self.set_parameters([Parameter('window_s', value=window_s)])
        self.get_logger().info(
            f'window_s {old_s:g} s is shorter than {MIN_WINDOW_BLOCKS} blocks of '
            f'{block_ns * 1e-6:g} ms: '
            + (
                f'command windows of {window_s:g} s instead'
                if result.successful
                else f'cannot lengthen the windows ({result.reason})'
            )
        )

    def consume_inputs(self, end_ns: int) -> None:
        raise NotImplementedError

    # -- runner sensing ----------------------------------------------------------
    def _on_sense(self, msg: CoilSense) -> None:
        self.sync.received(qos.TOPICS['coil_sense'])
        problem = oversized(
            msg, ('voltage_1_v', 'voltage_2_v', 'current_1_a', 'current_2_a'), 'samples'
        )
        if problem:
            self._refuse('coil_sense', problem)
        else:
            self._senses.append(msg)
            if not self.pcfg.sync_blocks:
                # Wall time: sense it now, while the estimate of its block is still on the
                # way, so that the command does not wait for it. In sim time the block
                # does the same first (before its estimate): the same order.
                self.consume_senses(int(msg.start_time_ns) + 1)
        self.gate.poll()

    def _refuse(self, topic: str, problem: str) -> None:
        """Count and log a message refused by size; nothing of it is kept.

        Its memory goes back once the callback returns: rclpy's copy with the message,
        the DDS reader's payload by the DYNAMIC history memory policy the project's
        Fast DDS profile gives this node's input readers (src/acm_graph/config/
        fastdds_localhost.xml; with the rmw's default a 5 M-element /acm/harmonic kept
        the controller at 351 MB RSS, issue 29).
        """
        self.refused_messages[topic] = self.refused_messages.get(topic, 0) + 1
        self.get_logger().warn(f'{topic} message refused: {problem}', throttle_duration_sec=5.0)

    def consume_senses(self, end_ns: int) -> None:
        """Give the core the sense blocks that started before ``end_ns``, in time order."""
        later = []
        for m in sorted(self._senses, key=lambda m: int(m.start_time_ns)):
            if int(m.start_time_ns) >= end_ns:
                later.append(m)
                continue
            self.sense_blocks_used += int(
                self.core.on_coil_sense(
                    int(m.start_time_ns),
                    float(m.sample_rate_hz),
                    as_f64(m.voltage_1_v),
                    as_f64(m.voltage_2_v),
                    as_f64(m.current_1_a),
                    as_f64(m.current_2_a),
                    active=int(m.state) == CoilSense.STATE_ACTIVE,
                )
            )
        self._senses = later

    def _planning_coil(self) -> str:
        """The coil resistance and coil constant the drives plan with, and whence."""
        plan = self.core.planning_actuator()
        whence = 'nominal' if plan is self.core.actuator else 'sensed'
        return (
            f'{whence}: R {plan.coil_resistance_ohm:.3f} ohm, '
            f'L0 g0 {plan.flux_constant_h_m * 1e6:.3f} uH m'
        )

    def sensing_diagnostics(self) -> dict[str, object]:
        sen = self.core.sensing
        if sen is None:
            return {}
        return {
            'runner_sensing': 'sensing'
            if self.sense_blocks_used
            else 'no usable /acm/coil_sense yet: prior margin',
            'sense_blocks_used': self.sense_blocks_used,
            'runner_offset_um': f'{sen.offset_m * 1e6:.1f}',
            'runner_deviation_margin_um': f'{sen.deviation_m * 1e6:.1f}',
            'sensed_runner_um': ' '.join(
                f'{k:g}:{abs(z) * 1e6:.1f}' for k, z in zip(sen.orders, sen.runner_m, strict=True)
            ),
            # Driven blocks no free runner fitted whose coil inductance confirmed the
            # runner on a pole face (the margin becomes the travel) ...
            'pole_contact_alarms': sen.alarm_blocks,
            # ... and those without that confirmation, taken as unsensed.
            'unexplained_sense_blocks': sen.unexplained_blocks,
            'planning_coil': self._planning_coil(),
            'sense_blocks_refused': ' '.join(
                f'{k}:{v}' for k, v in sorted(sen.refused_blocks.items())
            )
            or '0',
        }

    def _configuration(self) -> str:
        """The drive, the supply, the runner sensing and what the controller knows of its
        mount, as /diagnostics says it (and acm-report from a bag)."""
        cfg = self.cfg
        use = getattr(cfg, 'sensed_runner_use', 'plan')
        sensing = ('on' if use == 'plan' else f'on ({use})') if cfg.runner_sensing else 'off'
        text = f'{cfg.mode} drive, {cfg.supply_voltage_v:g} V supply, runner sensing {sensing}'
        inputs = getattr(self.core, 'inputs_text', None)
        return f'{text}, {inputs()}' if inputs is not None else text

    def _publish_diagnostics(self, w: CommandWindow) -> None:
        level = diagnostics.OK
        if not w.enable or w.saturated or w.reason not in ('ok', 'ramping in'):
            level = diagnostics.WARN
        values = {
            'configuration': self._configuration(),
            'mode': w.mode,
            'enable': w.enable,
            'reason': w.reason,
            'force_amplitude_n': f'{w.force_amplitude_n:.3f}',
            'force_phase_rad': f'{w.force_phase_rad:.4f}',
            'saturated': w.saturated,
            'saturated_windows': self.saturated_windows,
            'supply_limited': w.supply_limited,
            'force_scale': f'{w.force_scale:.3f}',
            'max_current_1_a': f'{float(np.max(w.current_1_a, initial=0.0)):.3f}',
            'max_current_2_a': f'{float(np.max(w.current_2_a, initial=0.0)):.3f}',
            'windows': self.sequence,
            'deadline_misses': self.gate.deadline_misses,
            'stale_blocks_skipped': self.gate.skipped,
            'refused_messages': ' '.join(
                f'{k}:{v}' for k, v in sorted(self.refused_messages.items())
            )
            or '0',
        }
        values.update(self.extra_diagnostics())
        self.diag.publish(level, w.reason, values, stamp_ns=self.now_ns)

    def extra_diagnostics(self) -> dict[str, object]:
        return self.sensing_diagnostics()

    # -- enable and parameters ---------------------------------------------------
    def _on_enable_topic(self, msg: Bool) -> None:
        self._pending_enable.append((bool(msg.data), 'disabled on /acm/enable'))
        self._mirror_enable(bool(msg.data))

    def _on_enable_service(
        self, request: SetBool.Request, response: SetBool.Response
    ) -> SetBool.Response:
        self._pending_enable.append((bool(request.data), 'disabled by acm/set_enabled'))
        self._mirror_enable(bool(request.data))
        response.success = True
        response.message = 'enabling' if request.data else 'disabling'
        return response

    def _mirror_enable(self, enabled: bool) -> None:
        """Keep the ``enable`` parameter what the topic or the service last asked for.

        (``ros2 param get /controller enable`` then tells the truth; the force itself
        ramps at the next block, as the request says.)
        """
        self._mirroring = True
        try:
            self.set_parameters([Parameter('enable', value=enabled)])
        finally:
            self._mirroring = False
        self.cfg = replace(self.cfg, enable=enabled)

    def _on_parameters(self, params) -> SetParametersResult:
        if getattr(self, '_mirroring', False):
            return SetParametersResult(successful=True)  # the mirror of a request above
        values = settings_to_dict(self.cfg)
        names = set(values)
        if getattr(self, 'core', None) is None or not any(p.name in names for p in params):
            return SetParametersResult(successful=True)  # declarations, or not a core setting
        for p in params:
            if p.name in names:
                v = p.value
                values[p.name] = tuple(v) if isinstance(v, list | tuple) else v
        try:
            new = settings_from_mapping(self.settings_cls, values, self.get_name())
            self.core.apply_settings(new, now_ns=self.now_ns)
        except (ParameterError, ControllerError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.cfg = new
        sense = self.sync.topic(qos.TOPICS['coil_sense'])
        if sense in self.sync.inputs:  # (a new mode or lag: from now on)
            self.sync.inputs[sense] = new.sense_lag
        return SetParametersResult(successful=True)


@dataclass(frozen=True)
class ScheduleSettings:
    """Test-bench schedule of the controller node."""

    enable_at_s: float = setting(
        -1.0,
        unit='s',
        low=-1.0,
        high=1.0e6,
        description='sim time at which to enable the ACM (the paper\'s "off, then on at '
        't = 0"); -1: follow the enable parameter only',
    )


class ControllerNode(_CommandNode):
    """The sensorless model-based feed-forward controller."""

    settings_cls = ControllerSettings

    def __init__(self) -> None:
        t = qos.TOPICS
        # The sense block of a block comes from mount_sim (or the amplifier) in the same
        # block as the estimate: both are waited for, so every run sees the same inputs.
        super().__init__('controller', inputs={t['harmonic']: 0})
        declare_settings(self, ScheduleSettings)
        self.schedule = read_settings(self, ScheduleSettings)
        check_overrides(self)
        self._enable_at_ns = (
            round(self.schedule.enable_at_s * 1e9) if self.schedule.enable_at_s >= 0 else None
        )
        if self._enable_at_ns is not None:
            self.cfg = replace(self.cfg, enable=False)
        self.core = Controller(self.cfg)
        self._estimates: list[HarmonicEstimate] = []
        self.estimates_received = 0
        self.create_subscription(HarmonicEstimate, t['harmonic'], self._on_harmonic, qos.DATA)
        # (not before it sees a publisher of each input: one found late is not waited for,
        # and its first messages are lost to this node)
        self.sync.start_hello(ready=self.sync.inputs_have_publishers)
        self.get_logger().info(
            f'controller ready: mode {self.cfg.mode}, orders {list(self.cfg.orders)}, '
            f'{"enabled" if self.cfg.enable else "disabled"}, window {self.cfg.window_s:g} s '
            f'at {self.cfg.sample_rate_hz:g} Hz; {kernels.status()}'
        )

    def _on_harmonic(self, msg: HarmonicEstimate) -> None:
        self.sync.received(qos.TOPICS['harmonic'])
        self.estimates_received += 1
        problem = oversized(
            msg,
            (
                'order',
                'frequency_hz',
                'amplitude_n',
                'phase_rad',
                'speed_amplitude_rad_s',
                'speed_phase_rad',
                'quality',
            ),
            'orders',
        )
        if problem:
            self._refuse('harmonic', problem)
            self.gate.poll()
            return
        self._estimates.append(msg)
        if not self.pcfg.sync_blocks:
            self._tick_from(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        self.gate.poll()

    def consume_inputs(self, end_ns: int) -> None:
        if self._enable_at_ns is not None and end_ns >= self._enable_at_ns:
            self.core.set_enabled(True, now_ns=self._enable_at_ns)
            self._enable_at_ns = None
        self.consume_senses(self._senses_before_ns)
        keep = []
        for m in sorted(
            self._estimates, key=lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
        ):
            stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            if stamp > end_ns:
                keep.append(m)
                continue
            self.core.on_estimate(
                Estimate(
                    stamp_ns=stamp,
                    valid=bool(m.valid),
                    status=int(m.status),
                    crank_angle_rad=float(m.crank_angle_rad),
                    speed_rad_s=float(m.engine_speed_rad_s),
                    orders=tuple(m.order),
                    amplitude_n=tuple(m.amplitude_n),
                    phase_rad=tuple(m.phase_rad),
                    speed_amplitude_rad_s=tuple(m.speed_amplitude_rad_s),
                    speed_phase_rad=tuple(m.speed_phase_rad),
                )
            )
        self._estimates = keep

    def extra_diagnostics(self) -> dict[str, object]:
        return {'estimates_received': self.estimates_received, **self.sensing_diagnostics()}


class FxlmsNode(_CommandNode):
    """The filtered-x LMS peer with a load cell (reads /lab/transmitted_force)."""

    settings_cls = FxlmsSettings

    def __init__(self) -> None:
        t = qos.TOPICS
        super().__init__(
            'fxlms_controller', inputs={t['transmitted_force']: 0, t['crank_state']: 0}
        )
        check_overrides(self)
        self.core = FxlmsController(self.cfg)
        self._force: list[SampledSignal] = []
        self._crank: list[JointState] = []
        self.create_subscription(SampledSignal, t['transmitted_force'], self._on_force, qos.DATA)
        self.create_subscription(JointState, t['crank_state'], self._on_crank, qos.DATA)
        self.sync.start_hello(ready=self.sync.inputs_have_publishers)
        self.get_logger().info(
            f'fxlms_controller ready: orders {list(self.cfg.orders)}; {kernels.status()}'
        )

    def _on_force(self, msg: SampledSignal) -> None:
        self.sync.received(qos.TOPICS['transmitted_force'])
        self._force.append(msg)
        self.gate.poll()

    def _on_crank(self, msg: JointState) -> None:
        self.sync.received(qos.TOPICS['crank_state'])
        self._crank.append(msg)
        if not self.pcfg.sync_blocks:
            self._tick_from(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        self.gate.poll()

    def consume_inputs(self, end_ns: int) -> None:
        self.consume_senses(self._senses_before_ns)
        for m in self._crank:
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            if (
                m.position
                and m.velocity
                and math.isfinite(m.position[0])
                and math.isfinite(m.velocity[0])
            ):
                self.core.on_crank(t, float(m.position[0]), float(m.velocity[0]))
        self._crank.clear()
        for m in sorted(self._force, key=lambda m: m.start_time_ns):
            self.core.on_error_block(
                int(m.start_time_ns), float(m.sample_rate_hz), np.asarray(m.data, dtype=float)
            )
        self._force.clear()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_controller controller``."""
    return run_node('controller', ControllerNode, args=args, config_errors=(ControllerError,))


def main_fxlms(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_controller fxlms_controller``."""
    return run_node('fxlms_controller', FxlmsNode, args=args, config_errors=(ControllerError,))


if __name__ == '__main__':
    sys.exit(main())
